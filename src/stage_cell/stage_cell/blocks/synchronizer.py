"""Synchronizer block: the slave's reference from the master's signals of the same tick (000 Ch. 3).

The block sits between two plants of one cell. At each tick ``k`` it takes the master's
measurement ``y_m[k]`` and the input ``u_m[k]`` its feedback just computed (and, for a long
prediction, the master's nominal feedforward inputs), and returns samples of the slave's
reference stream, each tagged with the tick it is the reference *of*:

- ``measured_position`` (Ver. 1 of 000 Fig. 3.1): the sample of tick ``k`` is the master's
  measured position ``y_m[k]``. The slave's feedback closes on it in the same tick.
- ``measured_deviation`` (Ver. 3): the sample of tick ``k`` is the master's deviation from its
  nominal output, ``y_m[k] - y_om[k]``; the slave's feedback adds it to its own nominal output, so
  it closes on ``y_os[k] + y_m[k] - y_om[k]``. Where both PTCs follow the same target this is the
  master's real position up to the two nominal responses' difference between frame instants
  (a few 1e-11 m here), which would otherwise disturb a nominal pair that synchronizes perfectly.
- ``dead_time_observer`` (Ver. 4, proposed): the observer of 000 eq. (3.12) estimates the master's
  state ``x_m(k T_y + T_dim)`` through its dead time, every tick; every ``n_s`` ticks the prediction
  of eq. (3.14)-(3.19) steps it ``n_s T_y + T_dis - T_dim`` ahead, and its position and velocity
  (the first ``n_s`` elements) become the sample of tick ``k + n_s``: the target state of the
  slave PTC's frame that starts at ``k``. The sample of tick 0 is the rest state.

The estimate runs in the master's *internal* time (000 Fig. 3.2: the dead times are summed up
in the output), so ``u_m[k]`` is the input the master's feedback commands at tick ``k``; the truth
plant applies it ``T_dim`` later. Both engines call :meth:`SynchronizerBlock.step` with the same
numbers.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stage_cell.core.synchronizer import DeadTimeObserver

METHODS = ("measured_position", "measured_deviation", "dead_time_observer")


@dataclass(frozen=True)
class Prediction:
    """000 eq. (3.14)-(3.19): ``x[i + N + sigma] = A_dm x[i] + B_dm [u_m[k], u_om[k+1], ..., u_om[k+N]]``."""

    A_dm: np.ndarray
    B_dm: np.ndarray
    #: how many nominal inputs ``u_om[k + 1] ..`` the prediction reads (``N - 1``, plus one if ``sigma > 0``)
    feedforward_ticks: int


class SynchronizerBlock:
    """The slave's reference samples from the master's measurement and input (see the module docstring).

    Parameters
    ----------
    method : {"measured_position", "dead_time_observer"}
    stride_ticks : int
        Ticks between two samples of the stream (1, or ``n_s``: one target per slave frame).
    lookahead_ticks : int
        A sample made at tick ``k`` is the reference of tick ``k + lookahead_ticks``.
    measured_index : int
        The master's synchronized output in its measurement vector.
    output_rows : sequence of arrays
        The rows mapping the (augmented) master state to the stream's channels: position, velocity.
    observer, prediction
        The estimator (eq. (3.12)) and the prediction (eq. (3.14)); ``dead_time_observer`` only.
    initial_state, initial_input
        The master at rest before tick 0: the estimate's starting point (its disturbance is 0).
    input_lead_ticks : int
        How early the master's feedback applies its ``u_o`` (its dead-time lead): ``u_om[k + j]`` is
        the master feedforward stream's ``u_o`` of tick ``k + j + input_lead_ticks``.
    """

    def __init__(
        self, method: str, stride_ticks: int, lookahead_ticks: int, measured_index: int,
        output_rows: Sequence[np.ndarray] = (), observer: DeadTimeObserver | None = None,
        prediction: Prediction | None = None, initial_state: Sequence[float] = (), initial_input: float = 0.0,
        input_lead_ticks: int = 0,
    ) -> None:
        if method not in METHODS:
            raise ValueError(f"synchronizer method {method!r}; methods are {list(METHODS)}")
        if method == "dead_time_observer" and (observer is None or prediction is None):
            raise ValueError("the dead-time observer method needs its observer and prediction")
        self.method = method
        self.stride_ticks = stride_ticks
        self.lookahead_ticks = lookahead_ticks
        self.measured_index = measured_index
        self.output_rows = np.array([np.asarray(r, dtype=float) for r in output_rows])
        self.observer = observer
        self.prediction = prediction
        self.feedforward_ticks = prediction.feedforward_ticks if prediction is not None else 0
        self.reads_nominal_output = method == "measured_deviation"
        self.input_lead_ticks = input_lead_ticks
        #: ``(u_o column, y_o column)`` of ``u_om`` and ``y_om`` in the master's feedforward stream, when the
        #: method reads it (the kind sets it from the stream's layout)
        self.master_feedforward_columns: tuple[int, int] | None = None
        self._initial_state = np.asarray(initial_state, dtype=float)
        self._initial_input = float(initial_input)
        self.reset()

    def reset(self) -> None:
        self.next_tick = 0
        #: ``x_hat[k]`` of every tick so far (000 eq. (3.12)) if set to a list (the tests check its error against
        #: eq. (3.13)); None in a run, which keeps only the last n_d (an hour-long session must not grow memory)
        self.estimates: list[np.ndarray] | None = None
        if self.observer is not None:
            n = max(self.observer.n_d, 1)
            self._estimates = deque([self._initial_state.copy()] * n, maxlen=n)
            self._inputs = deque([self._initial_input] * n, maxlen=n)
            self._previous_y = float(self.observer.c_d @ self._initial_state)

    def initial_samples(self) -> list[tuple[int, list[float]]]:
        """Samples known before tick 0: the rest state as the reference of tick 0 (when the stream looks ahead)."""
        if self.lookahead_ticks == 0:
            return []
        return [(0, (self.output_rows @ self._initial_state).tolist())]

    def feedforward_ticks_read(self, tick: int) -> list[int]:
        """The ticks of the master's feedforward stream that :meth:`step` at ``tick`` reads (``y_om``, ``u_om``)."""
        first = tick + 1 + self.input_lead_ticks
        own = [tick] if self.reads_nominal_output else []
        return own + list(range(first, first + self.feedforward_ticks)) if tick % self.stride_ticks == 0 else own

    def step_on(self, tick: int, measurement: Sequence[float], master_input: float,
                feedforward_rows: Sequence[Sequence[float]] = ()) -> list[tuple[int, list[float]]]:
        """:meth:`step` from the master's feedforward stream as it is published: the rows of ticks
        :meth:`feedforward_ticks_read` (``tick``) in the stream's layout (:attr:`master_feedforward_columns`).

        Both engines call this with the rows they hold (the offline engine's chunks, the node's messages),
        so what the stream reads of the master's feedforward is decided here once.
        """
        if len(feedforward_rows) == 0:
            return self.step(tick, measurement, master_input)
        u_column, y_column = self.master_feedforward_columns
        own = 1 if self.reads_nominal_output else 0
        return self.step(tick, measurement, master_input, [float(row[u_column]) for row in feedforward_rows[own:]],
                         float(feedforward_rows[0][y_column]) if own else 0.0)

    def step(
        self, tick: int, measurement: Sequence[float], master_input: float, nominal_inputs: Sequence[float] = (),
        nominal_output: float = 0.0,
    ) -> list[tuple[int, list[float]]]:
        """The samples of the stream made at ``tick``: ``(reference tick, channel values)``.

        ``nominal_inputs``: the master's nominal feedforward ``u_om[tick + 1] ..`` as the
        prediction reads them (:attr:`feedforward_ticks` of them, as the master's feedback applies
        them, on prediction ticks); ``nominal_output``: ``y_om[tick]`` (``measured_deviation``).
        """
        if tick != self.next_tick:
            raise ValueError(f"synchronizer step at tick {tick}, expected tick {self.next_tick}")
        self.next_tick = tick + 1
        y = float(measurement[self.measured_index])
        if self.method == "measured_position":
            return [(tick, [y])]
        if self.method == "measured_deviation":
            return [(tick, [y - float(nominal_output)])]
        observer = self.observer
        # eq. (3.7) (no dead time) updates with y[k-1]; eq. (3.12) with y[k], which shows x[k - n_d]
        innovation_y = self._previous_y if observer.n_d == 0 else y
        x_hat = observer.estimate(self._estimates[0], list(self._inputs), innovation_y)
        self._previous_y = y
        self._estimates.append(x_hat)
        self._inputs.append(float(master_input))
        if self.estimates is not None:
            self.estimates.append(x_hat)
        if tick % self.stride_ticks:
            return []
        if len(nominal_inputs) != self.feedforward_ticks:
            raise ValueError(f"the prediction reads {self.feedforward_ticks} nominal inputs, got {len(nominal_inputs)}")
        p = self.prediction
        columns = p.B_dm.shape[1]
        u = np.zeros(columns)
        u[0] = master_input  # eq. (3.19): u_m1 = u_m[k], then u_om[k + j - 1]
        u[1:1 + len(nominal_inputs)] = nominal_inputs
        predicted = p.A_dm @ x_hat + p.B_dm @ u
        return [(tick + self.lookahead_ticks, (self.output_rows @ predicted).tolist())]
