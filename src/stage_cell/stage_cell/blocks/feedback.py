"""Feedback block: a servo at T_y driving some inputs of one plant, with its feedforward buffered by tick.

The feedforward arrives ahead of the plant in chunks (DESIGN.md "Lockstep protocol");
the block keeps the ``u_o`` rows of the inputs it drives and the nominal rows by tick
(a chunk must continue exactly where the last one ended) and, at each of its ticks ``k``
(multiples of ``period_ticks``),
turns the measurement of tick ``k`` into the input block for ticks ``k .. k + n_y - 1``.
Both engines feed it the same chunks and call the same ``step``; the ROS feedback node
is this block between two topics.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stage_cell.blocks.servo import ServoBlock


class StreamError(ValueError):
    """A tick-tagged stream broke its contract: a gap, a repeat, a tick already served."""


class FeedbackBlock:
    """A :class:`~stage_cell.blocks.servo.ServoBlock` on a plant's inputs ``driven`` at T_y = ``period_ticks`` T_u.

    Parameters
    ----------
    servo : ServoBlock
        The control law, with as many inputs as ``driven``.
    period_ticks : int
        n_y: the block answers the measurement of every n_y-th tick with n_y input rows.
    driven : tuple of int
        Indices of the plant inputs it drives.
    u_o_columns : tuple of int
        The columns of the feedforward stream holding ``u_o`` of the driven inputs.
    nominal_first : int
        The first column of the nominal signals in the feedforward stream.
    width : int
        The number of columns of the feedforward stream.
    """

    def __init__(
        self, servo: ServoBlock, period_ticks: int, driven: tuple[int, ...], u_o_columns: tuple[int, ...],
        nominal_first: int, width: int,
    ) -> None:
        self.servo = servo
        self.period_ticks = period_ticks
        self.driven = driven
        self.n_inputs = len(driven)
        self.width = width
        self._u_o_columns = list(u_o_columns)
        self._nominal_first = nominal_first
        # u_o rows arrive as they are when the block drives every input, in order
        self._all_inputs = list(u_o_columns) == list(range(nominal_first))
        self._reset_buffer()

    def _reset_buffer(self) -> None:
        # rows of tick ``_first + i`` at index i; trimmed now and then, not per step
        self._inputs: list[list[float]] = []
        self._nominal: list[list[float]] = []
        self._first = 0
        self.feedforward_end = 0  # one past the last tick of feedforward held
        self.next_tick = 0  # the next tick the block answers

    def reset(self) -> None:
        self.servo.reset()
        self._reset_buffer()

    def add_feedforward(self, tick: int, rows: np.ndarray) -> None:
        """A chunk of the feedforward stream (``(ticks, width)``) from ``tick`` on, right after the last one."""
        if tick != self.feedforward_end:
            raise StreamError(f"feedforward chunk at tick {tick}, expected tick {self.feedforward_end}")
        rows = np.asarray(rows, dtype=float)
        if rows.ndim != 2 or rows.shape[1] != self.width:
            raise StreamError(f"feedforward chunk at tick {tick}: shape {rows.shape}, expected (n, {self.width})")
        served = self.next_tick - self._first
        if served > 4096:
            del self._inputs[:served], self._nominal[:served]
            self._first = self.next_tick
        inputs = rows[:, :self._nominal_first] if self._all_inputs else rows[:, self._u_o_columns]
        self._inputs.extend(inputs.tolist())
        self._nominal.extend(rows[:, self._nominal_first:].tolist())
        self.feedforward_end += rows.shape[0]

    def step(self, tick: int, measurement: Sequence[float]) -> list[tuple[float, ...]]:
        """Input rows of the driven inputs for ticks ``tick .. tick + n_y - 1`` from the measurement at ``tick``.

        Ticks must come in order, one period apart; the feedforward must cover the block.
        """
        n = self.period_ticks
        if tick != self.next_tick or tick + n > self.feedforward_end:
            raise StreamError(
                f"step at tick {tick}: expected tick {self.next_tick} with feedforward up to tick {tick + n - 1} "
                f"(held up to {self.feedforward_end - 1})"
            )
        i = tick - self._first
        self.next_tick = tick + n
        return self.servo.step(measurement, self._inputs[i:i + n], self._nominal[i])

    @property
    def last_feedback(self) -> list[float]:
        """The feedback part of the last input block (held over the block), per driven input."""
        return self.servo.last_feedback
