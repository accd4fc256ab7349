"""Coordinate servo: SISO loops in a stage's axes between its sensor and actuator transforms (000 Fig. 9.6).

Each step turns the sensor readings into the axes (``S y``, 000 eq. (9.3)), runs one loop per
axis on ``y_o - S y`` (a :class:`~stage_cell.blocks.servo.ServoBlock` in axis coordinates), adds
``u_o`` of the axes, subtracts the decoupling terms ``P^-1 G[z] u_from`` tick by tick (000 Sec. 9.4.2)
and maps the axis inputs onto the actuators (``T v``, eq. (9.2)). Axes the feedforward stream has
no signal for (a SISO PTC on x beside the table axes) hold their reference, the constant
``hold_values``, with ``u_o = 0``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stage_cell.blocks.servo import ServoBlock
from stage_cell.core.lti import StateSpace


@dataclass(frozen=True)
class Decoupling:
    """``v[target] -= D[z] v[source]`` each tick, ``D = P^-1 G`` discrete at T_u (000 Fig. 9.6)."""

    term: StateSpace
    source: int
    target: int


class CoordinateServo:
    """The servo interface of :class:`~stage_cell.blocks.servo.ServoBlock` on a plant seen in its axes.

    Parameters
    ----------
    servo : ServoBlock
        The loops, with the axis inputs as its inputs and the axes as its measurement.
    sensor_rows : tuple of int
        The plant outputs the transform reads, in its order.
    output_matrix : ndarray
        Axes x sensors (000 eq. (9.3)).
    input_matrix : ndarray
        Actuators x axis inputs (000 eq. (9.2) and the split of u_x).
    input_columns : tuple of int
        For each axis input, its column among the ``u_o`` the block is given, or -1 (``u_o = 0``).
    nominal_columns : tuple of int
        For each axis, its column among the nominal signals, or -1 (the axis holds ``hold_values``).
    hold_values : tuple of float
        The constant reference of each axis without a nominal signal.
    decouplings : sequence of Decoupling
        The decoupling terms, applied to every tick's axis inputs in order.
    """

    def __init__(
        self, servo: ServoBlock, sensor_rows: tuple[int, ...], output_matrix: np.ndarray, input_matrix: np.ndarray,
        input_columns: tuple[int, ...], nominal_columns: tuple[int, ...], hold_values: tuple[float, ...],
        decouplings: Sequence[Decoupling] = (),
    ) -> None:
        self.servo = servo
        self.n_inputs = input_matrix.shape[0]
        self.period_ticks = servo.period_ticks
        self._sensor_rows = list(sensor_rows)
        self._output_matrix = np.asarray(output_matrix, dtype=float)
        self._input_matrix_t = np.asarray(input_matrix, dtype=float).T.copy()
        self._n_axis_inputs = input_matrix.shape[1]
        self._input_columns = [(j, c) for j, c in enumerate(input_columns) if c >= 0]
        self._nominal = [(c, h) for c, h in zip(nominal_columns, hold_values, strict=True)]
        self.decouplings = tuple(decouplings)
        self.reset()

    def reset(self) -> None:
        self.servo.reset()
        # [u; x[k+1]] = [[C, D], [A, B]] [x[k]; u_from[k]], one product per term and tick
        self._terms = [
            [np.vstack([np.hstack([d.term.C, d.term.D]), np.hstack([d.term.A, d.term.B])]),
             np.zeros(d.term.n_states), d.source, d.target]
            for d in self.decouplings
        ]
        self.last_feedback = [0.0] * self.n_inputs

    def linear_law(self) -> None:
        """``None``: the transforms and decoupling terms (000 Fig. 9.6) are no straight-line law of the loops."""
        return None

    def step(
        self, measurement: Sequence[float], ff_inputs: Sequence[Sequence[float]], ff_nominal: Sequence[float]
    ) -> list[tuple[float, ...]]:
        """Actuator rows for the block's ticks from the sensors at its first tick (see the module docstring)."""
        axes = self._output_matrix @ np.asarray([measurement[i] for i in self._sensor_rows])
        nominal = [ff_nominal[c] if c >= 0 else h for c, h in self._nominal]
        rows = []
        for row in ff_inputs:
            full = [0.0] * self._n_axis_inputs
            for j, c in self._input_columns:
                full[j] = row[c]
            rows.append(full)
        rows = [list(r) for r in self.servo.step(axes.tolist(), rows, nominal)]
        for term in self._terms:
            matrix, state, source, target = term
            for row in rows:
                out = matrix @ np.append(state, row[source])
                row[target] -= out[0]
                state = out[1:]
            term[1] = state
        self.last_feedback = (self._input_matrix_t.T @ np.asarray(self.servo.last_feedback)).tolist()
        return [tuple(r) for r in (np.asarray(rows) @ self._input_matrix_t).tolist()]
