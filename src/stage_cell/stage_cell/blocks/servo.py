"""Servo (feedback) block: feedback at T_y on y_o - y, plus the feedforward, to the plant.

000 Fig. 2.1 / 2.12: ``u = u_o + C_2[z] (y_o - y)``; with a disturbance observer
(000 eq. (2.18)-(2.20), Fig. 2.13) the estimate ``d_hat`` is subtracted. With a
:class:`VelocityEstimate` (000 Ch. 7: the LSSCO) the loops see the estimated velocity
instead of the measured one, and its ``d_hat`` can be compensated.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stage_cell.core.feedback import DisturbanceObserver
from stage_cell.core.lti import StateSpace
from stage_cell.core.observers import StateEstimator
from stage_cell.core.straightline import compile_linear_function


@dataclass(frozen=True)
class FeedbackLoop:
    """One SISO loop: discrete controller from (position error[, velocity error]) to one input.

    ``measured`` / ``nominal`` index the controller inputs into the measurement
    vector and the nominal-signal vector, so that error ``j`` is
    ``nominal[nominal_index[j]] - measured[measured_index[j]]`` (a side at :data:`ABSENT` is left out).
    """

    controller: StateSpace
    measured_index: tuple[int, ...]
    nominal_index: tuple[int, ...]
    input_index: int


@dataclass(frozen=True)
class VelocityEstimate:
    """An observer (000 Ch. 7, :class:`~stage_cell.core.observers.StateEstimator`) in the loop.

    Each tick its estimate from ``measured[measured_index]`` (the encoder) replaces
    ``measured[velocity_index]`` for the loops; ``velocity_state`` is the velocity's index in the
    estimate ``[x_p; d]``. With ``compensate_disturbance`` the estimate ``d_hat`` (eq. (7.6): the
    plant sees ``u - d``) is added to input ``input_index``. Needs ``T_y = T_u``.
    """

    estimator: StateEstimator
    measured_index: int
    velocity_index: int
    velocity_state: int
    input_index: int = 0
    compensate_disturbance: bool = False
    initial_measurement: float = 0.0  # the plant at rest before tick 0 (its trajectory's start)
    initial_input: float = 0.0


def loop_matrix(loop: FeedbackLoop) -> np.ndarray:
    """``[[C, D], [A, B]]``: one product gives the loop's output and next state, ``[u; x[k+1]] = M [x[k]; e[k]]``."""
    c = loop.controller
    return np.vstack([np.hstack([c.C, c.D]), np.hstack([c.A, c.B])])


#: the index of an error's absent side: ``e = -y[k]`` when the nominal stream has no such signal (it is 0: a
#: feedback-only loop's current, 000 Sec. 6.4.1), ``e = y_o[i]`` when the loop reads a nominal signal alone (the
#: nominal speed beside an encoder's angle, 000 Sec. 6.4.3)
ABSENT = -1


def error_expression(nominal_index: int, measured_index: int, measured: str = "measured") -> str:
    """The expression of one error ``e = nominal[i] - measured[k]``, either side possibly :data:`ABSENT`.

    Both the servo's compiled step and the fused loop write their errors with it, so they agree bit for bit.
    """
    if nominal_index == ABSENT and measured_index == ABSENT:
        raise ValueError("an error reads a nominal signal, a measured one or both")
    if nominal_index == ABSENT:
        return f"-{measured}[{measured_index}]"
    if measured_index == ABSENT:
        return f"nominal[{nominal_index}]"
    return f"nominal[{nominal_index}] - {measured}[{measured_index}]"


def loop_errors(loop: FeedbackLoop) -> list[tuple[int, int]]:
    """``(nominal index, measured index)`` of each error ``e_j = y_o[i] - y[k]`` the loop reads (000 Fig. 2.1)."""
    return list(zip(loop.nominal_index, loop.measured_index, strict=True))


@dataclass(frozen=True, eq=False)
class LinearLoop:
    """One loop of a :class:`LinearLaw`: ``[o; x[k+1]] = matrix [x[k]; e[k]]``, ``o`` added to input ``input_index``.

    Attributes
    ----------
    matrix : ndarray, shape (1 + n_states, n_states + len(errors))
        ``[[C, D], [A, B]]`` of the loop's controller (:func:`loop_matrix`).
    errors : tuple of (int, int)
        ``(nominal index, measured index)`` of each error ``e_j = y_o[i] - y[k]`` (:func:`loop_errors`).
    input_index : int
        The servo input the loop's output ``o`` is added to.
    n_states : int
        The controller's state count (its state is :attr:`ServoBlock.loop_states`).
    """

    matrix: np.ndarray
    errors: tuple[tuple[int, int], ...]
    input_index: int
    n_states: int


@dataclass(frozen=True, eq=False)
class LinearLaw:
    """A servo's law as a straight line, as :meth:`ServoBlock.linear_law` declares it.

    At each of its ticks (000 Fig. 2.1: ``u = u_o + C_2[z] (y_o - y)``) the loops run in order,
    each ``[o; x[k+1]] = [[C, D], [A, B]] [x[k]; e[k]]`` evaluated as
    :func:`stage_cell.core.straightline.row_expression` writes it; the feedback of each input
    is ``0.0`` plus the outputs of its loops in that order, held over the block; every input
    row of the block is ``u_o + feedback``, input by input.

    Attributes
    ----------
    loops : tuple of LinearLoop
        The loops, in the order they are evaluated and summed.
    n_inputs : int
        The number of inputs the feedback has (the loops' ``input_index`` range).
    """

    loops: tuple[LinearLoop, ...]
    n_inputs: int


class ServoBlock:
    """Computes the input block for ticks ``k .. k + n_y - 1`` from the measurement at ``k``."""

    def __init__(
        self,
        n_inputs: int,
        period_ticks: int,
        loops: Sequence[FeedbackLoop] = (),
        observer: DisturbanceObserver | None = None,
        observer_measured_index: int = 0,
        observer_input_index: int = 0,
        velocity_estimate: VelocityEstimate | None = None,
        observer_initial: Sequence[float] | None = None,
    ) -> None:
        self.n_inputs = n_inputs
        self.period_ticks = period_ticks
        self.loops = tuple(loops)
        self.observer = observer
        self._observer_measured = observer_measured_index
        self._observer_input = observer_input_index
        self.velocity_estimate = velocity_estimate
        # the disturbance observer's estimate [x_p; d] at tick 0: the plant at rest, no disturbance
        self._observer_initial = None if observer_initial is None else tuple(observer_initial)
        self.reset()

    def reset(self) -> None:
        # One product per loop and period: [u; x[k+1]] = [[C, D], [A, B]] @ [x[k]; e[k]].
        self._fused = []
        for loop in self.loops:
            c = loop.controller
            prelude = [f"e{j} = {error_expression(i, k)}" for j, (i, k) in enumerate(loop_errors(loop))]
            operands = [f"x[{j}]" for j in range(c.n_states)] + [f"e{j}" for j in range(c.n_inputs)]
            step = compile_linear_function(loop_matrix(loop), operands, "x, nominal, measured", "controller_step",
                                           prelude)
            self._fused.append([step, (0.0,) * c.n_states, loop.input_index])
        if self.observer is not None:
            self.observer.reset(self._observer_initial)
        self.last_feedback = [0.0] * self.n_inputs
        self.last_disturbance_estimate = 0.0
        if self.velocity_estimate is not None:
            link = self.velocity_estimate
            link.estimator.reset(link.initial_measurement, link.initial_input)
        self.last_state_estimate: tuple[float, ...] = ()

    def linear_law(self) -> LinearLaw | None:
        """This servo's law as a :class:`LinearLaw`, or ``None`` if it is not one.

        ``None`` with a disturbance observer (000 eq. (2.18)-(2.20)) or a velocity estimate
        (000 Ch. 7); otherwise a loop written from the declaration gives :meth:`step` bit for
        bit (same matrices, same order of the sums).
        """
        if self.observer is not None or self.velocity_estimate is not None:
            return None
        loops = tuple(LinearLoop(loop_matrix(loop), tuple(loop_errors(loop)), loop.input_index,
                                 loop.controller.n_states) for loop in self.loops)
        return LinearLaw(loops, self.n_inputs)

    @property
    def loop_states(self) -> tuple[tuple[float, ...], ...]:
        """Each loop's controller state ``x[k]`` before its next step, in the order of :attr:`loops`."""
        return tuple(fused[1] for fused in self._fused)

    @loop_states.setter
    def loop_states(self, states: Sequence[Sequence[float]]) -> None:
        if len(states) != len(self._fused):
            raise ValueError(f"{len(self._fused)} loop states expected, got {len(states)}")
        for fused, loop, state in zip(self._fused, self.loops, states, strict=True):
            if len(state) != loop.controller.n_states:
                raise ValueError(f"loop state must have {loop.controller.n_states} values, got {len(state)}")
            fused[1] = state if isinstance(state, tuple) else tuple(float(v) for v in state)

    def step(
        self, measurement: Sequence[float], ff_inputs: Sequence[Sequence[float]], ff_nominal: Sequence[float]
    ) -> list[tuple[float, ...]]:
        """The input rows for the block's ticks.

        ``measurement``: outputs measured at the first tick; ``ff_inputs``: ``u_o``
        for each tick of the block; ``ff_nominal``: the nominal signals at the first
        tick (``y_o``, ``omega_o``, ...). The feedback is held over the block.
        """
        link = self.velocity_estimate
        if link is not None:
            x_hat = link.estimator.estimate(measurement[link.measured_index])
            measurement = list(measurement)
            measurement[link.velocity_index] = x_hat[link.velocity_state]
            self.last_state_estimate = x_hat
        feedback = [0.0] * self.n_inputs
        for loop in self._fused:
            out = loop[0](loop[1], ff_nominal, measurement)
            feedback[loop[2]] += out[0]
            loop[1] = out[1:]
        if self.observer is None and link is None:
            self.last_feedback = feedback
            if self.n_inputs == 1:
                f = feedback[0]
                return [(row[0] + f,) for row in ff_inputs]
            return [tuple(u + f for u, f in zip(row, feedback, strict=True)) for row in ff_inputs]
        rows = [[u + f for u, f in zip(row, feedback, strict=True)] for row in ff_inputs]
        if self.observer is not None:
            d_hat = self.observer.disturbance_estimate
            for row in rows:
                row[self._observer_input] -= d_hat
            self.observer.step(rows[0], measurement[self._observer_measured])
            self.last_disturbance_estimate = d_hat
        if link is not None:
            if link.compensate_disturbance:
                rows[0][link.input_index] += x_hat[-1]
            link.estimator.commit(rows[0][link.input_index])
        self.last_feedback = feedback
        return [tuple(row) for row in rows]
