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
so the samples equal those of :meth:`stage_cell.engine.lockstep.PlantLoop.step_at` (``test_fused_loop`` compares both
paths on every shipped scenario; the ROS cell, which steps the blocks, gives the same samples).

The loop is written only from what the blocks declare: the plant's
:meth:`~stage_cell.blocks.plant.PlantBlock.linear_step` (``C``, ``[A_s B_s]``, the noise and
quantization in the order it measures, its normal draw) and the controller's
:meth:`~stage_cell.blocks.feedback.FeedbackBlock.linear_law` (each loop's matrix, errors, input
and state count); it takes the state over and hands it back through their public state
(``state`` / ``set_state``, ``loop_states``, ``last_feedback``) and reads the feedforward rows
the controller holds. A block whose tick is not such a straight line (dead time, disturbances,
friction, a surface, an observer, a velocity estimate, a lead or a target stream, or whatever
it gets later) declares ``None`` itself, and its cell keeps the block path.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from stage_cell.blocks.plant import LinearStep
from stage_cell.blocks.servo import ABSENT, LinearLaw, error_expression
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


def declared_steps(plant: Any, controller: Any) -> tuple[LinearStep, LinearLaw] | None:
    """The plant's :class:`LinearStep` and the controller's :class:`LinearLaw` if both declare one and they fit.

    They fit when the law's inputs are the plant's and the controller's (one controller driving
    every input, its input rows going to the plant as they are) and every loop reads a plant
    output and drives one of those inputs. ``None`` otherwise.
    """
    step, law = plant.linear_step(), controller.linear_law()
    if step is None or law is None:
        return None
    n_u, n_y = step.n_inputs, step.n_outputs
    fits = law.n_inputs == n_u == controller.n_inputs and all(
        0 <= loop.input_index < n_u and all(0 <= measured < n_y or measured == ABSENT for _, measured in loop.errors)
        for loop in law.loops
    )
    return (step, law) if fits else None


def fusable(plant: Any, controller: Any) -> bool:
    """Whether both blocks declare a straight-line step and their shapes agree (:func:`declared_steps`)."""
    return declared_steps(plant, controller) is not None


def _source(step: LinearStep, law: LinearLaw, n: int) -> str:
    n_x, n_u = step.n_states, step.n_inputs
    x = [f"x{j}" for j in range(n_x)]
    u = [f"u{j}" for j in range(n_u)]
    f = [f"f{j}" for j in range(n_u)]
    lines = [
        "def fused_servo_loop(start, stop, x, c, first, ff_inputs, ff_nominal, states_append, inputs_append,",
        "                     measured_append, log_append, rng_normal):",
        f"    {', '.join(x)}, = state = x",
    ]
    controller_states = []
    for index, loop in enumerate(law.loops):
        names = [f"c{index}_{j}" for j in range(loop.n_states)]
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
        f"        y = [{', '.join(row_expression(row, x) for row in step.output_matrix)}]",
    ]
    for output, std in step.noise:
        lines.append(f"        y[{output}] += {std!r} * float(rng_normal())")
    for output, quantum in step.quantization:
        lines += [f"        v = y[{output}] / {quantum!r}",
                  f"        y[{output}] = {rounded_expression('v')} * {quantum!r}"]
    lines.append("        measured_append(y)")
    # ServoBlock.step: each loop's [u; x[k+1]] from [x[k]; e[k]], summed into the feedback from 0.0
    summed: set[int] = set()
    for index, loop in enumerate(law.loops):
        errors = [f"e{index}_{j}" for j in range(len(loop.errors))]
        for name, (i, k) in zip(errors, loop.errors, strict=True):
            lines.append(f"        {name} = {error_expression(i, k, 'y')}")
        rows = ", ".join(row_expression(row, controller_states[index] + errors) for row in loop.matrix)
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
            f"{', '.join(x)}, = state = ({', '.join(row_expression(row, x + u) for row in step.step_matrix)},)"]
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


def _declared_or_raise(plant: Any, controller: Any) -> tuple[LinearStep, LinearLaw]:
    declared = declared_steps(plant, controller)
    if declared is None:
        raise ValueError("compile_servo_loop: this plant and controller need the block path")
    return declared


def compile_servo_loop(plant: Any, controller: Any) -> Callable[..., tuple]:
    """The generated loop over the ticks of ``plant`` driven by ``controller`` (see the module docstring).

    ``f(start, stop, x, c, first, ff_inputs, ff_nominal, states_append, inputs_append,
    measured_append, log_append, rng_normal)`` runs the controller's ticks ``start, start +
    n_y, ... < stop`` and returns ``(next tick, plant state, loop states, last feedback)``;
    at a non-finite state it returns the block's first tick and ``None`` for the last two.
    Generated from the blocks' declared matrices (floats) and fixed text only; ``ValueError``
    unless :func:`fusable`.
    """
    step, law = _declared_or_raise(plant, controller)
    return define(_source(step, law, controller.period_ticks), "fused_servo_loop", "<fused_servo_loop>")


def run_fused(plant: Any, controller: Any, chain: Any, total: int, states: list, inputs: list,
              measured: list, log: list) -> None:
    """Run ticks ``0 .. total - 1`` of the loop, pulling feedforward chunks from ``chain`` as they are needed.

    Leaves the plant, the controller and its servo as the block path would (state, tick,
    next tick, loop states, last feedback). A non-finite state raises the ``ValueError``
    :meth:`PlantBlock.advance` raises, with the plant's state as before that block.
    """
    step, law = _declared_or_raise(plant, controller)
    n = controller.period_ticks
    loop = define(_source(step, law, n), "fused_servo_loop", "<fused_servo_loop>")
    x = plant.state
    c = list(controller.loop_states)
    feedback = controller.last_feedback
    rng_normal = step.standard_normal
    k = 0
    while k < total:
        controller.next_tick = k  # a new chunk trims the ticks served so far
        while controller.feedforward_end < k + n:
            chain.next_chunk()
        stop = min(total, controller.feedforward_end - n + 1)
        k, x_next, c_next, feedback_next = loop(
            k, stop, x, c, controller.feedforward_start, controller.feedforward_inputs,
            controller.feedforward_nominal, states.append, inputs.append, measured.append, log.append, rng_normal)
        if feedback_next is None:
            # as if the block path had stopped in PlantBlock.advance at the block of tick k
            plant.set_state(states[len(states) - n], k)
            bad = inputs[len(inputs) - n:]
            del states[len(states) - n:], inputs[len(inputs) - n:], measured[-1], log[-1]
            raise ValueError(f"non-finite plant input or state in ticks {k} .. {k + n - 1}: inputs {bad}")
        x, c, feedback = x_next, c_next, feedback_next
    plant.set_state(x, k)
    controller.next_tick = k
    controller.loop_states = c
    controller.last_feedback = feedback
