"""Move evaluation: the trajectory generator's error and settling evaluation (no ROS).

A :class:`MoveEvaluator` keeps a bounded window of the plant's true outputs of
the tracked axes (the ``y.<axis>`` channels of ``/stage/truth``) and evaluates a
commanded move against the reference: the tracking error ``e = r - y`` (reference
minus true output, SI units, like :mod:`stage_cell.metrics`), the move's progress,
and the action's result: the final error and the settling time, which is
:func:`stage_cell.metrics.settling_time` measured from the end of the move (the
end of the motion, like t_set of 000 Table 2.2).

The reference is not sampled here: the caller passes a function
``reference(axis, first_tick, count)`` returning the reference positions of
``axis`` at ticks ``first_tick .. first_tick + count - 1`` (the trajectory generator passes
:meth:`stage_cell.blocks.moves.MoveScheduler.positions`, the samples its chunks hold).
No wall clock, no threads, no locking: the node serializes the calls.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple

import numpy as np

from stage_cell.metrics import settling_time

#: ``reference(axis, first_tick, count) -> positions``, shape ``(count,)``.
Reference = Callable[[str, int, int], np.ndarray]


class MoveOutcome(NamedTuple):
    """The action's result: ``final_error`` per requested axis, and ``settling_time_s`` (NaN if none)."""

    final_error: tuple[float, ...]
    settling_time_s: float


class MoveEvaluator:
    """Bounded window of true outputs, and the tracking error and settling of a move over it.

    Parameters
    ----------
    axes : sequence of str
        The tracked axes, in the column order of the output rows given to :meth:`add_truth`.
    tick_period_s : float
        ``T_u``, the seconds of one tick (the settling time is ticks times ``T_u``).
    keep_ticks : int
        Window bound: a block is dropped once its last tick is more than ``keep_ticks``
        ticks before the newest tick (the newest block is always kept).
    reference : Reference
        ``reference(axis, first_tick, count)``: the reference positions of ``axis``.
    """

    def __init__(self, axes: Sequence[str], tick_period_s: float, keep_ticks: int, reference: Reference) -> None:
        if keep_ticks < 0:
            raise ValueError(f"keep_ticks must be >= 0, got {keep_ticks}")
        self.axes = tuple(axes)
        self.tick_period_s = float(tick_period_s)
        self.keep_ticks = int(keep_ticks)
        self.reference = reference
        self._blocks: deque[tuple[np.ndarray, np.ndarray]] = deque()  # (ticks, outputs (n, n_axes))
        self.latest_tick = -1  #: last tick of the newest block; -1 before any

    # ---- the window ----------------------------------------------------------------------------

    def add_truth(self, first_tick: int, outputs: np.ndarray) -> None:
        """Append the true outputs at ticks ``first_tick ..`` and drop blocks older than the window.

        Parameters
        ----------
        first_tick : int
            Tick of the first row.
        outputs : ndarray, shape (n, len(axes))
            True outputs ``y`` at ticks ``first_tick .. first_tick + n - 1``, one column per axis.
            An empty block is ignored.
        """
        outputs = np.array(outputs, dtype=float)  # a copy: the caller's buffer may be reused
        if outputs.ndim != 2 or outputs.shape[1] != len(self.axes):
            raise ValueError(f"outputs must have shape (n, {len(self.axes)}), got {outputs.shape}")
        if outputs.shape[0] == 0:
            return
        ticks = int(first_tick) + np.arange(outputs.shape[0], dtype=np.int64)
        self._blocks.append((ticks, outputs))
        # keep a bounded window: an interactive cell may run for hours
        while len(self._blocks) > 1 and ticks[-1] - self._blocks[0][0][-1] > self.keep_ticks:
            self._blocks.popleft()
        self.latest_tick = int(ticks[-1])

    @property
    def first_tick(self) -> int:
        """First tick the window holds; -1 when empty."""
        return int(self._blocks[0][0][0]) if self._blocks else -1

    # ---- evaluation ----------------------------------------------------------------------------

    def errors_between(self, first: int, last: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Tracking errors ``e = r - y`` of every axis at the ticks in ``first .. last`` the window holds.

        Parameters
        ----------
        first, last : int
            Inclusive tick range.

        Returns
        -------
        ticks : ndarray of int64
            The ticks held in the range, in the order received (no tick outside the window).
        errors : dict of str to ndarray
            Per axis, ``reference(axis, ticks) - y(ticks)``; the reference is sampled at the
            held ticks themselves, so a gap in the window does not shift it.
        """
        blocks = [(t, y) for t, y in self._blocks if t[-1] >= first and t[0] <= last]
        if not blocks:
            return np.zeros(0, dtype=np.int64), {axis: np.zeros(0) for axis in self.axes}
        ticks = np.concatenate([t for t, _ in blocks])
        outputs = np.vstack([y for _, y in blocks])
        mask = (ticks >= first) & (ticks <= last)
        ticks, outputs = ticks[mask], outputs[mask]
        if not ticks.size:
            return ticks, {axis: np.zeros(0) for axis in self.axes}
        lo, hi = int(ticks.min()), int(ticks.max())
        offsets = ticks - lo
        errors = {}
        for j, axis in enumerate(self.axes):
            reference = np.asarray(self.reference(axis, lo, hi - lo + 1), dtype=float)
            errors[axis] = reference[offsets] - outputs[:, j]
        return ticks, errors

    def current_error(self, axes: Sequence[str]) -> list[float]:
        """Tracking error of each of ``axes`` at :attr:`latest_tick` (NaN if the window does not hold it)."""
        _, errors = self.errors_between(self.latest_tick, self.latest_tick)
        return [float(errors[a][-1]) if errors[a].size else float("nan") for a in axes]

    @staticmethod
    def progress(tick: int, start_tick: int, end_tick: int) -> float:
        """Progress of a move at ``tick``: ``(tick - start) / max(end - start, 1)`` clipped to ``[0, 1]``."""
        span = max(end_tick - start_tick, 1)
        return float(min(max((tick - start_tick) / span, 0.0), 1.0))

    def result(
        self, end_tick: int, window_end: int, tolerances: Mapping[str, float], axes: Sequence[str],
    ) -> MoveOutcome:
        """Final error and settling time of a move that ends at ``end_tick``, over ``end_tick .. window_end``.

        Parameters
        ----------
        end_tick : int
            End of the move; the settling time is measured from here.
        window_end : int
            Last tick of the evaluation window (inclusive); the window may hold fewer ticks.
        tolerances : mapping of str to float
            Error band ``|e| <= tolerance`` per axis.
        axes : sequence of str
            The move's axes, in the order of ``final_error``.

        Returns
        -------
        MoveOutcome
            ``final_error``: per axis, the error at the last held tick in ``end_tick .. window_end``
            (NaN if none). ``settling_time_s``: the largest over ``axes`` of
            :func:`~stage_cell.metrics.settling_time` from ``end_tick`` (the time until ``|e|``
            stays inside the band to the last held tick); NaN when any axis has no tolerance, no
            sample, or is outside the band at its last sample. A non-finite error counts as outside
            the band; ticks the window does not hold are not evidence against settling (they do
            not count as outside).
        """
        ticks, errors = self.errors_between(end_tick, window_end)
        final_error = tuple(float(errors[a][-1]) if errors[a].size else float("nan") for a in axes)
        settle = 0.0
        for axis in axes:
            tolerance = tolerances.get(axis)
            if tolerance is None or not ticks.size:
                return MoveOutcome(final_error, float("nan"))
            # dense in ticks end_tick .. last held tick, so that the index is ticks after end_tick
            error = np.zeros(int(ticks.max()) - end_tick + 1)
            held = errors[axis]
            error[ticks - end_tick] = np.where(np.isfinite(held), held, np.inf)
            axis_settle = settling_time(error, 0, float(tolerance), self.tick_period_s)
            if axis_settle is None:
                return MoveOutcome(final_error, float("nan"))
            settle = max(settle, axis_settle)
        return MoveOutcome(final_error, settle)
