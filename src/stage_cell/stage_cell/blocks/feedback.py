"""Feedback block: a servo at T_y driving some inputs of one plant, with its feedforward buffered by tick.

The feedforward arrives ahead of the plant in chunks (DESIGN.md "Lockstep protocol");
the block keeps the ``u_o`` rows of the inputs it drives and the nominal rows by tick
(:class:`TickBuffer`) and, at each of its ticks ``k`` (multiples of ``period_ticks``),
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


class TickBuffer:
    """Rows of one tick-tagged stream from tick ``first`` to ``end - 1``, appended in order.

    ``extend`` must continue exactly at ``end`` (a gap or a repeat is a :class:`StreamError`
    naming the stream and the ticks); ``discard_before`` drops rows already served, in
    amortized O(1).
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self.first = 0
        self.end = 0
        self._rows: list[list[float]] = []
        self._offset = 0  # rows[_offset] is tick ``first``

    def extend(self, tick: int, rows: list[list[float]]) -> None:
        if tick != self.end:
            raise StreamError(f"{self.name}: chunk at tick {tick}, expected tick {self.end}")
        self._rows.extend(rows)
        self.end += len(rows)

    def covers(self, first: int, count: int) -> bool:
        return first >= self.first and first + count <= self.end

    def row(self, tick: int) -> list[float]:
        if not self.first <= tick < self.end:
            raise StreamError(f"{self.name}: tick {tick} is not held (ticks {self.first} .. {self.end - 1})")
        return self._rows[self._offset + tick - self.first]

    def rows(self, first: int, count: int) -> list[list[float]]:
        if not self.covers(first, count):
            raise StreamError(
                f"{self.name}: ticks {first} .. {first + count - 1} are not held (ticks {self.first} .. {self.end - 1})"
            )
        start = self._offset + first - self.first
        return self._rows[start:start + count]

    def discard_before(self, tick: int) -> None:
        tick = min(max(tick, self.first), self.end)
        self._offset += tick - self.first
        self.first = tick
        if self._offset > 4096 and self._offset > len(self._rows) // 2:
            del self._rows[:self._offset]
            self._offset = 0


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
        self.feedforward_inputs = TickBuffer("feedforward u_o")
        self.feedforward_nominal = TickBuffer("feedforward nominal")

    def reset(self) -> None:
        self.servo.reset()
        self.feedforward_inputs = TickBuffer("feedforward u_o")
        self.feedforward_nominal = TickBuffer("feedforward nominal")

    @property
    def feedforward_end(self) -> int:
        """One past the last tick of feedforward held."""
        return self.feedforward_inputs.end

    def add_feedforward(self, tick: int, rows: np.ndarray) -> None:
        """A chunk of the feedforward stream (``(ticks, width)``) from ``tick`` on."""
        rows = np.asarray(rows, dtype=float)
        if rows.ndim != 2 or rows.shape[1] != self.width:
            raise StreamError(f"feedforward chunk at tick {tick}: shape {rows.shape}, expected (n, {self.width})")
        inputs = rows[:, :self._nominal_first] if self._all_inputs else rows[:, self._u_o_columns]
        self.feedforward_inputs.extend(tick, inputs.tolist())
        self.feedforward_nominal.extend(tick, rows[:, self._nominal_first:].tolist())

    def step(self, tick: int, measurement: Sequence[float]) -> list[tuple[float, ...]]:
        """Input rows of the driven inputs for ticks ``tick .. tick + n_y - 1`` from the measurement at ``tick``."""
        n = self.period_ticks
        u_o = self.feedforward_inputs.rows(tick, n)
        nominal = self.feedforward_nominal.row(tick)
        rows = self.servo.step(measurement, u_o, nominal)
        self.feedforward_inputs.discard_before(tick + n)
        self.feedforward_nominal.discard_before(tick + n)
        return rows

    @property
    def last_feedback(self) -> list[float]:
        """The feedback part of the last input block (held over the block), per driven input."""
        return self.servo.last_feedback
