"""Feedback block: a servo at T_y driving some inputs of one plant, with its feedforward buffered by tick.

The feedforward arrives ahead of the plant in chunks (DESIGN.md "Lockstep protocol");
the block keeps the ``u_o`` rows of the inputs it drives and the nominal rows by tick
(a chunk must continue exactly where the last one ended) and, at each of its ticks ``k``
(multiples of ``period_ticks``),
turns the measurement of tick ``k`` into the input block for ticks ``k .. k + n_y - 1``.
Both engines feed it the same chunks and call the same ``step``; the ROS feedback node
is this block between two topics.

Two options for the master-slave cell (000 Ch. 3):

- ``lead_ticks``: the plant has a known input dead time of that many ticks, so ``u_o`` is
  applied that much earlier (``u[k] = u_o[k + lead] + C (y_o[k] - y[k])``) and the delayed plant
  receives it on time: with a known reference the perfect tracking input of ``z^-d P`` is
  ``z^d u_o``, and in the nominal case ``y = y_o`` at every sample (000 Sec. 3.6: the master with
  ``T_dim = T_y`` tracks perfectly).
- a **target** stream (``target_columns``): a synchronizer's reference of the same tick replaces
  the nominal signals it names (Ver. 1 and 3 of 000 Fig. 3.1: the slave's loop closes on the
  master's measured position). Without a feedforward stream (``width`` 0) ``u_o`` is 0.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stage_cell.blocks.servo import LinearLaw, ServoBlock


class StreamError(ValueError):
    """A tick-tagged stream broke its contract: a gap, a repeat, a tick already served."""


def checked_chunk(tick: int, rows: np.ndarray, expected_tick: int, width: int) -> np.ndarray:
    """A feedforward chunk as a ``(ticks, width)`` float array; StreamError unless it starts at ``expected_tick``."""
    if tick != expected_tick:
        raise StreamError(f"feedforward chunk at tick {tick}, expected tick {expected_tick}")
    rows = np.asarray(rows, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != width:
        raise StreamError(f"feedforward chunk at tick {tick}: shape {rows.shape}, expected (n, {width})")
    return rows


def check_step(tick: int, next_tick: int, needed_end: int, held_end: int, what: str = "feedforward") -> None:
    """A step must come at ``next_tick`` with ``what`` held up to ``needed_end - 1``; else StreamError."""
    if tick != next_tick or needed_end > held_end:
        raise StreamError(
            f"step at tick {tick}: expected tick {next_tick} with {what} up to tick {needed_end - 1} "
            f"(held up to {held_end - 1})"
        )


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
        The columns of the feedforward stream holding ``u_o`` of the driven inputs; ``-1`` for a driven input
        the feedforward gives none of (its ``u_o`` is 0: a SISO method on one input of a plant with more).
    nominal_first : int
        The first column of the nominal signals in the feedforward stream.
    width : int
        The number of columns of the feedforward stream (0: no feedforward, ``u_o = 0``).
    lead_ticks : int
        ``u_o`` is applied this many ticks early (the plant's known input dead time).
    target_columns : tuple of int
        For each column of the target stream, the nominal signal it replaces (empty: no target).
    n_nominal : int
        The number of nominal signals the servo reads (without a feedforward: the target's).
    target_adds : bool
        The target is added to the nominal signal (a deviation) instead of replacing it.
    """

    def __init__(
        self, servo: ServoBlock, period_ticks: int, driven: tuple[int, ...], u_o_columns: tuple[int, ...],
        nominal_first: int, width: int, lead_ticks: int = 0, target_columns: tuple[int, ...] = (),
        n_nominal: int | None = None, target_adds: bool = False,
    ) -> None:
        if lead_ticks < 0:
            raise ValueError(f"the feedforward lead must be >= 0 ticks, got {lead_ticks}")
        self.servo = servo
        self.period_ticks = period_ticks
        self.driven = driven
        self.n_inputs = len(driven)
        self.width = width
        self.lead_ticks = lead_ticks
        self.has_feedforward = width > 0
        self.target_columns = tuple(target_columns)
        self.has_target = bool(target_columns)
        self.target_adds = target_adds
        self._n_nominal = width - nominal_first if n_nominal is None else n_nominal
        self._u_o_columns = [nominal_first if c == -1 else c for c in u_o_columns]
        self._nominal_first = nominal_first
        self._pad = any(c == -1 for c in u_o_columns)  # a zero column after u_o for the inputs it lacks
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
        self._targets: dict[int, list[float]] = {}
        self.target_end = 0  # one past the last tick of the target stream held

    def feedforward_needed(self, tick: int) -> int:
        """One past the last feedforward tick the step at ``tick`` reads (0: it reads none)."""
        return tick + self.period_ticks + self.lead_ticks if self.has_feedforward else 0

    def add_target(self, tick: int, rows: np.ndarray) -> None:
        """Rows of the target stream (one per tick) from ``tick`` on, right after the last ones."""
        if tick != self.target_end:
            raise StreamError(f"target sample at tick {tick}, expected tick {self.target_end}")
        values = np.asarray(rows, dtype=float).reshape(-1, len(self.target_columns)).tolist()
        for j, row in enumerate(values):
            self._targets[tick + j] = row
        self.target_end = tick + len(values)

    def reset(self) -> None:
        self.servo.reset()
        self._reset_buffer()

    def add_feedforward(self, tick: int, rows: np.ndarray) -> None:
        """A chunk of the feedforward stream (``(ticks, width)``) from ``tick`` on, right after the last one."""
        rows = checked_chunk(tick, rows, self.feedforward_end, self.width)
        served = self.next_tick - self._first
        if served > 4096:
            del self._inputs[:served], self._nominal[:served]
            self._first = self.next_tick
        if self._all_inputs:
            inputs = rows[:, :self._nominal_first]
        elif self._pad:
            inputs = np.hstack([rows[:, :self._nominal_first], np.zeros((rows.shape[0], 1))])[:, self._u_o_columns]
        else:
            inputs = rows[:, self._u_o_columns]
        self._inputs.extend(inputs.tolist())
        self._nominal.extend(rows[:, self._nominal_first:].tolist())
        self.feedforward_end += rows.shape[0]

    def step(self, tick: int, measurement: Sequence[float]) -> list[tuple[float, ...]]:
        """Input rows of the driven inputs for ticks ``tick .. tick + n_y - 1`` from the measurement at ``tick``.

        Ticks must come in order, one period apart; the feedforward must cover the block.
        """
        n = self.period_ticks
        check_step(tick, self.next_tick, self.feedforward_needed(tick), self.feedforward_end)
        self.next_tick = tick + n
        if not self.has_target:
            i = tick - self._first
            lead = i + self.lead_ticks
            return self.servo.step(measurement, self._inputs[lead:lead + n], self._nominal[i])
        target = self._targets.pop(tick, None)
        if target is None:
            raise StreamError(f"step at tick {tick}: no target sample of tick {tick} "
                              f"(held up to {self.target_end - 1})")
        for old in [t for t in self._targets if t < tick]:  # ticks between two of its periods (n_y > 1)
            del self._targets[old]
        if self.has_feedforward:
            i = tick - self._first
            lead = i + self.lead_ticks
            inputs, nominal = self._inputs[lead:lead + n], list(self._nominal[i])
        else:
            inputs, nominal = [[0.0] * self.n_inputs for _ in range(n)], [0.0] * self._n_nominal
        for column, value in zip(self.target_columns, target, strict=True):
            nominal[column] = nominal[column] + value if self.target_adds else value
        return self.servo.step(measurement, inputs, nominal)

    def linear_law(self) -> LinearLaw | None:
        """The servo's :class:`~stage_cell.blocks.servo.LinearLaw` on the streamed feedforward, or ``None``.

        Declared when each step is exactly the servo's law on the rows held by tick
        (:attr:`feedforward_inputs` and :attr:`feedforward_nominal` of the step's tick, its
        input rows as the servo returns them); ``None`` without a feedforward stream, with a
        lead or a target stream, or when the servo itself declares no straight-line law.
        """
        if not self.has_feedforward or self.lead_ticks or self.has_target:
            return None
        return self.servo.linear_law()

    @property
    def loop_states(self) -> tuple[tuple[float, ...], ...]:
        """The servo's loop states (:attr:`ServoBlock.loop_states`); with a declared :meth:`linear_law`."""
        return self.servo.loop_states

    @loop_states.setter
    def loop_states(self, states: Sequence[Sequence[float]]) -> None:
        self.servo.loop_states = states

    @property
    def feedforward_start(self) -> int:
        """The tick of the first feedforward row held (earlier ones are trimmed now and then)."""
        return self._first

    @property
    def feedforward_inputs(self) -> list[list[float]]:
        """The ``u_o`` rows of the driven inputs held, row ``i`` of tick :attr:`feedforward_start` ``+ i``.

        The block's own buffer, not a copy: read it, and read it again after a chunk is added.
        """
        return self._inputs

    @property
    def feedforward_nominal(self) -> list[list[float]]:
        """The nominal-signal rows held (``y_o``, ``omega_o``, ...), indexed as :attr:`feedforward_inputs`."""
        return self._nominal

    @property
    def last_feedback(self) -> list[float]:
        """The feedback part of the last input block (held over the block), per driven input."""
        return self.servo.last_feedback

    @last_feedback.setter
    def last_feedback(self, feedback: list[float]) -> None:
        self.servo.last_feedback = feedback

    @property
    def log_period_ticks(self) -> int:
        """The period of :attr:`feedback_rows`: the feedback is held over the block."""
        return self.period_ticks

    @property
    def feedback_rows(self) -> list[list[float]]:
        """The feedback part of the last input block, one row per :attr:`log_period_ticks`."""
        return [self.servo.last_feedback]
