"""Servo (feedback) block: feedback at T_y on y_o - y, plus the feedforward, to the plant.

000 Fig. 2.1 / 2.12: ``u = u_o + C_2[z] (y_o - y)``; with a disturbance observer
(000 eq. (2.18)-(2.20), Fig. 2.13) the estimate ``d_hat`` is subtracted.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stage_cell.core.feedback import DisturbanceObserver
from stage_cell.core.lti import StateSpace


@dataclass(frozen=True)
class FeedbackLoop:
    """One SISO loop: discrete controller from (position error[, velocity error]) to one input.

    ``measured`` / ``nominal`` index the controller inputs into the measurement
    vector and the nominal-signal vector, so that error ``j`` is
    ``nominal[nominal_index[j]] - measured[measured_index[j]]``.
    """

    controller: StateSpace
    measured_index: tuple[int, ...]
    nominal_index: tuple[int, ...]
    input_index: int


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
    ) -> None:
        self.n_inputs = n_inputs
        self.period_ticks = period_ticks
        self.loops = tuple(loops)
        self.observer = observer
        self._observer_measured = observer_measured_index
        self._observer_input = observer_input_index
        self.reset()

    def reset(self) -> None:
        self._states = [np.zeros(loop.controller.n_states) for loop in self.loops]
        if self.observer is not None:
            self.observer.reset()
        self.last_feedback = np.zeros(self.n_inputs)
        self.last_disturbance_estimate = 0.0

    def step(self, measurement: np.ndarray, ff_inputs: np.ndarray, ff_nominal: np.ndarray) -> np.ndarray:
        """``measurement`` at the first tick; ``ff_*`` rows for each tick of the block."""
        feedback = np.zeros(self.n_inputs)
        nominal_now = ff_nominal[0]
        for i, loop in enumerate(self.loops):
            error = nominal_now[list(loop.nominal_index)] - measurement[list(loop.measured_index)]
            c, x = loop.controller, self._states[i]
            feedback[loop.input_index] += c.C[0] @ x + c.D[0] @ error
            self._states[i] = c.A @ x + c.B @ error
        inputs = ff_inputs + feedback
        if self.observer is not None:
            d_hat = self.observer.disturbance_estimate
            inputs[:, self._observer_input] -= d_hat
            self.observer.step(inputs[0], measurement[self._observer_measured])
            self.last_disturbance_estimate = d_hat
        self.last_feedback = feedback
        return inputs
