"""One plant and one servo as one generated loop: the offline engine's hot path.

Most cells are one plant driven by one feedback block at T_y that reads a streamed
feedforward (000 Fig. 2.1: ``u = u_o + C_2[z] (y_o - y)``). Stepped block by block, a
tick of such a loop costs four Python calls (``measure``, ``step``, the servo's law,
``advance``) with their argument passing and list building, which cost more than the
arithmetic (``stagecell bench --block-path`` measures the difference).
:func:`compile_servo_loop` writes the whole tick as one straight-line loop body instead:
the plant's ``C`` and ``[A_s B_s]`` and each loop's ``[[C, D], [A, B]]``
(:func:`stage_cell.blocks.servo.loop_matrix`) as literal coefficients over local
variables, between the chunks of the feedforward.

Bit for bit the same run: every expression is the one
:func:`stage_cell.core.straightline.row_expression` generates for the blocks, in the same
order (output, noise then quantization, errors, the law, ``u_o + feedback``, the ZOH step),
so the samples equal those of :meth:`_PlantLoop.step_at` (``test_fused_loop`` compares both
paths; the ROS cell, which steps the blocks, gives the same samples). The loop reads and
writes the blocks' state directly, as their second implementation. A cell the loop does not
cover (dead time, disturbances, friction, a surface, an observer in the servo, a lead or a
target stream) keeps the block path.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from stage_cell.blocks.feedback import FeedbackBlock
from stage_cell.blocks.plant import PlantBlock
from stage_cell.blocks.servo import ServoBlock, loop_errors, loop_matrix
from stage_cell.core.straightline import define, row_expression

_ROUNDER = 1.5 * 2.0**52
_ROUNDABLE = 2.0**51


def rounded_expression(name: str) -> str:
    """``round(name)`` as a float expression: half to even, as :meth:`PlantBlock.measure` rounds.

    Without making an int: adding and subtracting 1.5 * 2**52 rounds any ``|v| < 2**51`` to an
    integer exactly, ties to even (the sum lies where the spacing of doubles is 1, and the
    constant is even); larger values and NaN go to ``round`` itself.
    """
    return f"(({name} + {_ROUNDER!r}) - {_ROUNDER!r} if {-_ROUNDABLE!r} < {name} < {_ROUNDABLE!r} else round({name}))"


def fusable(plant: Any, controller: Any) -> bool:
    """Whether :func:`compile_servo_loop` covers this plant and its one controller."""
    if type(plant) is not PlantBlock or type(controller) is not FeedbackBlock:
        return False
    servo = controller.servo
    return (
        not plant.modifies_input and not plant.truth.surface
        and type(servo) is ServoBlock and servo.observer is None and servo.velocity_estimate is None
        and controller.has_feedforward and not controller.lead_ticks and not controller.has_target
        and servo.n_inputs == plant.n_inputs and bool(servo.loops)
    )


def _source(plant: PlantBlock, controller: FeedbackBlock) -> str:
    servo = controller.servo
    n_x, n_u, n = plant.n_states, plant.n_inputs, controller.period_ticks
    x = [f"x{j}" for j in range(n_x)]
    u = [f"u{j}" for j in range(n_u)]
    f = [f"f{j}" for j in range(n_u)]
    lines = [
        "def fused_servo_loop(start, stop, x, c, first, ff_inputs, ff_nominal, states_append, inputs_append,",
        "                     measured_append, log_append, rng_normal):",
        f"    {', '.join(x)}, = state = x",
    ]
    controller_states = []
    for index, loop in enumerate(servo.loops):
        names = [f"c{index}_{j}" for j in range(loop.controller.n_states)]
        controller_states.append(names)
        if names:
            lines.append(f"    {', '.join(names)}, = c[{index}]")
    if n == 1:  # the feedforward rows of each tick alongside the ticks
        lines += ["    a, b = start - first, stop - first",
                  "    for k, nominal, row in zip(range(start, stop), ff_nominal[a:b], ff_inputs[a:b]):"]
    else:
        lines += [f"    for k in range(start, stop, {n}):",
                  "        i = k - first",
                  "        nominal = ff_nominal[i]"]
    lines += [
        # PlantBlock.measure: C x, then the noise, then the quantization, in that order
        f"        y = [{', '.join(row_expression(row, x) for row in plant.output_matrix)}]",
    ]
    for output, std in plant._noise:
        lines.append(f"        y[{output}] += {std!r} * float(rng_normal())")
    for output, step in plant._quantization:
        lines += [f"        v = y[{output}] / {step!r}", f"        y[{output}] = {rounded_expression('v')} * {step!r}"]
    lines.append("        measured_append(y)")
    # ServoBlock.step: each loop's [u; x[k+1]] from [x[k]; e[k]], summed into the feedback from 0.0
    summed: set[int] = set()
    for index, loop in enumerate(servo.loops):
        errors = [f"e{index}_{j}" for j in range(loop.controller.n_inputs)]
        for name, (i, k) in zip(errors, loop_errors(loop), strict=True):
            lines.append(f"        {name} = nominal[{i}] - y[{k}]")
        rows = ", ".join(row_expression(row, controller_states[index] + errors) for row in loop_matrix(loop))
        targets = ", ".join([f"o{index}", *controller_states[index]])
        lines.append(f"        {targets}, = ({rows},)")
        target = f"f{loop.input_index}"
        # the first term as ServoBlock.step's 0.0 + o (which turns -0.0 into 0.0), then +=
        operation = "+=" if loop.input_index in summed else "= 0.0 +"
        lines.append(f"        {target} {operation} o{index}")
        summed.add(loop.input_index)
    lines += [f"        f{j} = 0.0" for j in range(n_u) if j not in summed]
    lines.append(f"        log_append([{', '.join(f)}])")
    # u = u_o + feedback over the block, then PlantBlock.advance: x[k+1] = [A_s B_s] [x[k]; u[k]]
    body = [*(f"{u[j]} = row[{j}] + {f[j]}" for j in range(n_u)),
            "states_append(state)",
            f"inputs_append(({', '.join(u)},))",
            # one tuple per tick: the next state, recorded at the next tick
            f"{', '.join(x)}, = state = ({', '.join(row_expression(row, x + u) for row in plant.step_matrix)},)"]
    if n == 1:
        lines += [f"        {line}" for line in body]
    else:
        lines.append(f"        for row in ff_inputs[i:i + {n}]:")
        lines += [f"            {line}" for line in body]
    # PlantBlock.advance's check after each block: a NaN or inf anywhere in the state
    states_out = ", ".join(f"({', '.join(s)},)" if s else "()" for s in controller_states)
    lines += [
        f"        total = {' + '.join(x)}",
        "        if total - total != 0.0:",
        "            return k, None, None, None",
        f"    return k + {n}, state, [{states_out}], [{', '.join(f)}]",
    ]
    return "\n".join(lines) + "\n"


def compile_servo_loop(plant: PlantBlock, controller: FeedbackBlock) -> Callable[..., tuple]:
    """The generated loop over the ticks of ``plant`` driven by ``controller`` (see the module docstring).

    ``f(start, stop, x, c, first, ff_inputs, ff_nominal, states_append, inputs_append,
    measured_append, log_append, rng_normal)`` runs the controller's ticks ``start, start +
    n_y, ... < stop`` and returns ``(next tick, plant state, loop states, last feedback)``;
    at a non-finite state it returns the block's first tick and ``None`` for the last two.
    Generated from the blocks' matrices (floats) and fixed text only.
    """
    if not fusable(plant, controller):
        raise ValueError("compile_servo_loop: this plant and controller need the block path")
    return define(_source(plant, controller), "fused_servo_loop", "<fused_servo_loop>")


def run_fused(plant: PlantBlock, controller: FeedbackBlock, chain: Any, total: int, states: list, inputs: list,
              measured: list, log: list) -> None:
    """Run ticks ``0 .. total - 1`` of the loop, pulling feedforward chunks from ``chain`` as they are needed.

    Leaves the plant, the controller and its servo as the block path would (state, tick,
    next tick, loop states, last feedback). A non-finite state raises the ``ValueError``
    :meth:`PlantBlock.advance` raises, with the plant's state as before that block.
    """
    loop = compile_servo_loop(plant, controller)
    servo, n = controller.servo, controller.period_ticks
    x = plant.state
    c = [fused[1] for fused in servo._fused]
    feedback = servo.last_feedback
    rng_normal = plant._rng.standard_normal
    k = 0
    while k < total:
        controller.next_tick = k  # a new chunk trims the ticks served so far
        while controller.feedforward_end < k + n:
            chain.next_chunk()
        stop = min(total, controller.feedforward_end - n + 1)
        k, x_next, c_next, feedback_next = loop(
            k, stop, x, c, controller._first, controller._inputs, controller._nominal,
            states.append, inputs.append, measured.append, log.append, rng_normal)
        if feedback_next is None:
            # as if the block path had stopped in PlantBlock.advance at the block of tick k
            plant._x, plant.tick = states[len(states) - n], k
            bad = inputs[len(inputs) - n:]
            del states[len(states) - n:], inputs[len(inputs) - n:], measured[-1], log[-1]
            raise ValueError(f"non-finite plant input or state in ticks {k} .. {k + n - 1}: inputs {bad}")
        x, c, feedback = x_next, c_next, feedback_next
    plant._x, plant.tick = x, k
    controller.next_tick = k
    for fused, state in zip(servo._fused, c, strict=True):
        fused[1] = state
    servo.last_feedback = feedback
