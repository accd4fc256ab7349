"""Trajectory block: reference frames at T_r from the per-axis trajectories."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from stage_cell.core.trajectory import PiecewisePolynomial, boundary_ticks


class TickBlockSampler:
    """Vectorized ``[y, ..., y^(d)]`` at consecutive ticks, the segment chosen by integer tick."""

    def __init__(self, trajectory: PiecewisePolynomial, tick_period_s: float, max_order: int, name: str) -> None:
        self.trajectory = trajectory
        self.tick_period_s = tick_period_s
        self.max_order = max_order
        self.starts = np.array(boundary_ticks(trajectory, tick_period_s, name), dtype=np.int64)
        self._matrices = []
        for segment in trajectory.segments:
            degree = max(segment.degree, max_order)
            matrix = np.zeros((max_order + 1, degree + 1))  # row k: coefficients of y^(k) in tau
            for k in range(max_order + 1):
                c = segment.derivative_coefficients(k)
                matrix[k, : len(c)] = c
            self._matrices.append(matrix)

    @property
    def end_of_motion_tick(self) -> int:
        return int(self.starts[-1])

    def block(self, first_tick: int, count: int) -> np.ndarray:
        """Shape ``(count, max_order + 1)``."""
        ticks = np.arange(first_tick, first_tick + count)
        index = np.searchsorted(self.starts, ticks, side="right") - 1
        out = np.zeros((count, self.max_order + 1))
        for i in np.unique(index):
            mask = index == i
            if i < 0:
                out[mask, 0] = self.trajectory.start_value
                continue
            matrix = self._matrices[i]
            tau = (ticks[mask] - self.starts[i]) * self.tick_period_s
            powers = np.vander(tau, matrix.shape[1], increasing=True)  # (count, degree + 1)
            out[mask] = powers @ matrix.T
        return out


class TrajectoryBlock:
    """Publishes reference frames: frame ``i`` covers ticks ``i n_r .. (i + 1) n_r``.

    The frame holds ``n_r + 1`` ticks (its own and the first tick of the next
    frame, which PTC needs for ``x_d[i+1]``), each with the derivatives
    ``0 .. max_order`` of every axis.
    """

    def __init__(
        self, trajectories: Mapping[str, PiecewisePolynomial], tick_period_s: float, frame_ticks: int,
        max_order: int,
    ) -> None:
        self.axes = tuple(trajectories)
        self.frame_ticks = frame_ticks
        self.max_order = max_order
        self.samplers = {
            axis: TickBlockSampler(traj, tick_period_s, max_order, f"trajectory of {axis}")
            for axis, traj in trajectories.items()
        }

    def frame(self, index: int) -> dict[str, np.ndarray]:
        first = index * self.frame_ticks
        return {axis: s.block(first, self.frame_ticks + 1) for axis, s in self.samplers.items()}

    def positions(self, first_tick: int, count: int) -> np.ndarray:
        """Reference positions, shape ``(count, n_axes)``."""
        return np.column_stack([s.block(first_tick, count)[:, 0] for s in self.samplers.values()])

    @property
    def end_of_motion_tick(self) -> int:
        return max(s.end_of_motion_tick for s in self.samplers.values())
