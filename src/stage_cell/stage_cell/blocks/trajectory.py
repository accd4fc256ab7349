"""Trajectory block: reference frames at T_r from the per-axis trajectories."""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import cache

import numpy as np

from stage_cell.core.trajectory import PiecewisePolynomial, boundary_ticks


@cache
def _falling_factorials(k: int, size: int) -> np.ndarray:
    """``j! / (j - k)!`` for ``j = k .. size - 1``: the factors of the k-th derivative's coefficients."""
    return np.array([float(math.perm(j, k)) for j in range(k, size)])


class TickBlockSampler:
    """Vectorized ``[y, ..., y^(d)]`` at consecutive ticks, the segment chosen by integer tick."""

    def __init__(self, trajectory: PiecewisePolynomial, tick_period_s: float, max_order: int, name: str,
                 reuse: TickBlockSampler | None = None) -> None:
        self.trajectory = trajectory
        self.tick_period_s = tick_period_s
        self.max_order = max_order
        self.starts = np.array(boundary_ticks(trajectory, tick_period_s, name), dtype=np.int64)
        # the matrices of segments ``reuse`` already holds (a move appended to a long queue keeps the
        # others): by identity, with the segment kept alive here so that its id cannot be taken again
        known = reuse._by_segment if reuse is not None and reuse.max_order == max_order else {}
        self._by_segment: dict[int, tuple[object, np.ndarray]] = {}
        self._matrices = []
        for segment in trajectory.segments:
            entry = known.get(id(segment))
            matrix = entry[1] if entry is not None and entry[0] is segment else self._matrix(segment)
            self._by_segment[id(segment)] = (segment, matrix)
            self._matrices.append(matrix)

    def _matrix(self, segment: object) -> np.ndarray:
        """``(degree + 1, orders)``: row j holds the coefficients of ``tau**j`` of every derivative.

        Row k of the transpose is :meth:`~stage_cell.core.trajectory.PolynomialSegment.derivative_coefficients`
        ``(k)``, ``c_j j! / (j - k)!``, formed with the same products in numpy (a per-tick Taylor reference,
        000 Sec. 6.3.3, has a segment per tick).
        """
        max_order = self.max_order
        c = np.asarray(segment.coefficients, dtype=float)
        degree = max(segment.degree, max_order)
        matrix = np.zeros((max_order + 1, degree + 1))  # row k: coefficients of y^(k) in tau
        for k in range(min(max_order, segment.degree) + 1):
            matrix[k, : c.size - k] = c[k:] * _falling_factorials(k, c.size)
        return matrix.T.copy()

    @property
    def end_of_motion_tick(self) -> int:
        return int(self.starts[-1])

    def block(self, first_tick: int, count: int) -> np.ndarray:
        """Shape ``(count, max_order + 1)``."""
        starts = self.starts
        first = int(starts.searchsorted(first_tick, side="right")) - 1
        last = int(starts.searchsorted(first_tick + count - 1, side="right")) - 1
        if first == last and first >= 0:  # the whole block in one segment
            tau = np.arange(first_tick - starts[first], first_tick - starts[first] + count) * self.tick_period_s
            return self._evaluate(first, tau)
        ticks = np.arange(first_tick, first_tick + count)
        index = starts.searchsorted(ticks, side="right") - 1
        out = np.zeros((count, self.max_order + 1))
        used, position = np.unique(index, return_inverse=True)
        matrices = [self._matrices[i] for i in used if i >= 0]
        if used[0] >= 0 and len({m.shape for m in matrices}) == 1:
            # every tick in a segment of the same shape (a per-tick Taylor reference, 000 Sec. 6.3.3): one
            # gathered Horner, the same products per element as _evaluate's
            gathered = np.stack(matrices)[position]
            t = ((ticks - starts[index]) * self.tick_period_s)[:, None]
            out = gathered[:, -1, :].copy()
            for j in range(gathered.shape[1] - 2, -1, -1):
                out *= t
                out += gathered[:, j, :]
            return out
        for i in used:
            mask = index == i
            if i < 0:
                out[mask, 0] = self.trajectory.start_value
                continue
            tau = (ticks[mask] - starts[i]) * self.tick_period_s
            out[mask] = self._evaluate(i, tau)
        return out

    def _evaluate(self, segment: int, tau: np.ndarray) -> np.ndarray:
        """``[y, ..., y^(d)]`` at the times ``tau`` into ``segment``, row by row whatever the block.

        Not one BLAS product: its rounding depends on where a row falls in the kernel's tiling, and a
        chunk's last tick is the next chunk's first, which must be published with the same bits
        (DESIGN.md: a published sample never changes).
        """
        matrix = self._matrices[segment]  # row j: the coefficients of tau**j
        t = tau[:, None]
        out = np.repeat(matrix[-1:], tau.size, axis=0)
        for j in range(matrix.shape[0] - 2, -1, -1):  # Horner: no powers, backward stable
            out *= t
            out += matrix[j]
        return out


class TrajectoryBlock:
    """Publishes reference frames: frame ``i`` covers ticks ``i n_r .. (i + 1) n_r``.

    The frame holds ``n_r + 1`` ticks (its own and the first tick of the next
    frame, which PTC needs for ``x_d[i+1]``), each with the derivatives
    ``0 .. max_order`` of every axis.
    """

    def __init__(
        self, trajectories: Mapping[str, PiecewisePolynomial], tick_period_s: float, frame_ticks: int,
        max_order: int, reuse: TrajectoryBlock | None = None,
    ) -> None:
        self.axes = tuple(trajectories)
        self.frame_ticks = frame_ticks
        self.max_order = max_order
        previous = reuse.samplers if reuse is not None else {}
        self.samplers = {
            axis: TickBlockSampler(traj, tick_period_s, max_order, f"trajectory of {axis}", previous.get(axis))
            for axis, traj in trajectories.items()
        }
        self._chunk_index = -1
        self._chunk: dict[str, np.ndarray] = {}

    #: Frames sampled per vectorized evaluation. Chunks start at multiples of this,
    #: whichever engine asks, so every engine gets bit-identical reference frames.
    CHUNK_FRAMES = 64

    def chunk(self, index: int) -> dict[str, np.ndarray]:
        """Frames ``index * CHUNK_FRAMES ..`` as one block: ``(CHUNK_FRAMES n_r + 1, max_order + 1)`` per axis."""
        self.frame(index * self.CHUNK_FRAMES)
        return self._chunk

    def frame(self, index: int) -> dict[str, np.ndarray]:
        """Reference frame ``index``: ``(n_r + 1, max_order + 1)`` per axis."""
        chunk, offset = divmod(index, self.CHUNK_FRAMES)
        if chunk != self._chunk_index:
            first = chunk * self.CHUNK_FRAMES * self.frame_ticks
            count = self.CHUNK_FRAMES * self.frame_ticks + 1
            self._chunk = {axis: s.block(first, count) for axis, s in self.samplers.items()}
            self._chunk_index = chunk
        start = offset * self.frame_ticks
        return {axis: block[start:start + self.frame_ticks + 1] for axis, block in self._chunk.items()}

    def positions(self, first_tick: int, count: int) -> np.ndarray:
        """Reference positions, shape ``(count, n_axes)``."""
        return np.column_stack([s.block(first_tick, count)[:, 0] for s in self.samplers.values()])

    @property
    def end_of_motion_tick(self) -> int:
        return max(s.end_of_motion_tick for s in self.samplers.values())
