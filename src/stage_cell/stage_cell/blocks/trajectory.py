"""Trajectory block: reference frames at T_r from the per-axis trajectories."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from stage_cell.core.trajectory import PiecewisePolynomial, boundary_ticks


def _horner(matrix: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """``[y, ..., y^(d)]`` at the times ``tau``: ``matrix`` is one segment's ``(degree + 1, orders)`` coefficients
    (row j: those of ``tau**j``), or ``(len(tau), degree + 1, orders)``, each tick's own segment's.

    Horner, element by element (no powers, backward stable), not one BLAS product: its rounding would depend on
    where a row falls in the kernel's tiling, and a chunk's last tick is the next chunk's first, which must be
    published with the same bits (DESIGN.md: a published sample never changes). Both shapes give each element by
    the same products, so a tick's value does not depend on the block it is evaluated in.
    """
    t = tau[:, None]
    out = np.broadcast_to(matrix[..., -1, :], (tau.size, matrix.shape[-1])).copy()
    for j in range(matrix.shape[-2] - 2, -1, -1):
        out *= t
        out += matrix[..., j, :]
    return out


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
            matrix = (entry[1] if entry is not None and entry[0] is segment
                      else segment.derivative_matrix(max_order).T.copy())
            self._by_segment[id(segment)] = (segment, matrix)
            self._matrices.append(matrix)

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
            # gathered Horner
            return _horner(np.stack(matrices)[position], (ticks - starts[index]) * self.tick_period_s)
        for i in used:
            mask = index == i
            if i < 0:
                out[mask, 0] = self.trajectory.start_value
                continue
            tau = (ticks[mask] - starts[i]) * self.tick_period_s
            out[mask] = self._evaluate(i, tau)
        return out

    def _evaluate(self, segment: int, tau: np.ndarray) -> np.ndarray:
        """``[y, ..., y^(d)]`` at the times ``tau`` into ``segment`` (:func:`_horner`)."""
        return _horner(self._matrices[segment], tau)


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
