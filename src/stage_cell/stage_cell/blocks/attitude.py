"""Attitude block: the AF/LV controller of 000 Ch. 4 on the attitude axes of one scan stage.

Every T_y = n_y T_u (the image sensor's period, 000 Table 4.1) the block turns the measurement
of tick ``k`` into the leveling inputs of ticks ``k .. k + n_y - 1``, per axis
``u = u_ff + u_fb``:

- ``u_fb``: a discrete feedback at T_y on ``e = 0 - y`` (the attitude's reference is 0). Its
  outputs are held by a hold pattern: one value over the period (PI, single-rate Tustin) or the
  ``n`` sub-inputs of the multirate feedback, each over ``M = n_y/n`` ticks (000 Sec. 4.4).
- ``u_ff``: the disturbance-preview VSPTC (000 Sec. 4.5, Fig. 4.6): a multirate PTC whose target
  ``r = -[d, d', d'', d''']`` (eq. (4.15)) is the predicted output disturbance, frame by frame at
  T_r. The thrust part comes from the scan axis's feedforward input ``u_o`` through ``G_d`` (exact
  for the held thrust); the surface part from the surface map along the scan axis's nominal
  position by central differences. The map's asperity is not part of it (Sec. 4.7).

The feedback log (:attr:`AttitudeBlock.feedback_rows`) has one row per hold interval: every
sub-input of the multirate feedback is recorded, at period ``M`` ticks.

The scan axis's feedforward stream arrives ahead of the plant in chunks, exactly as for a
feedback block; the block keeps its thrust and position columns by tick. At the T_y samples
(frame instants, ``n_y`` a multiple of ``n_r``) the VSPTC's nominal output equals ``-d`` exactly,
so ``e = -y`` is the error of the unpredicted part alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stage_cell.blocks.feedback import StreamError, check_step, checked_chunk
from stage_cell.core.aflv import SurfaceShape, surface_derivatives
from stage_cell.core.lifting import lift
from stage_cell.core.lti import StateSpace


@dataclass
class AxisFeedback:
    """A discrete feedback at T_y from ``e`` to its sub-inputs, and how they are held over the period.

    ``hold[t]`` (shape ``(n_y, m)``) maps the ``m`` outputs to the input of tick ``t`` of the period.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    hold: np.ndarray

    def __post_init__(self) -> None:
        self.state = np.zeros(self.A.shape[0])

    def step(self, error: float) -> np.ndarray:
        """The input of every tick of the period (eq. (4.13) for the multirate feedback)."""
        out = self.C @ self.state + self.D[:, 0] * error
        self.state = self.A @ self.state + self.B[:, 0] * error
        return self.hold @ out

    def reset(self) -> None:
        self.state = np.zeros(self.A.shape[0])


@dataclass
class AxisPreview:
    """The disturbance-preview VSPTC of one axis (000 Sec. 4.5).

    ``feedforward`` is a :class:`~stage_cell.core.feedforward.MultirateVSPTC` on ``P = P_LV P_AF``;
    ``thrust`` is :func:`stage_cell.core.aflv.thrust_preview_model` (``G_d`` at T_u with the outputs
    d and its first three derivatives); ``surface`` the surface map without its asperity (or None).
    """

    axis: str
    feedforward: object
    thrust: StateSpace
    surface: SurfaceShape | None

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.feedforward.reset()
        self.thrust_state = np.zeros(self.thrust.n_states)
        self.surface_samples: list[float] = []  # the map at the scan axis's nominal position, per held tick

    def lift(self, ticks: int) -> None:
        """``G_d`` lifted over ``ticks``, the thrust changing every tick (:func:`stage_cell.core.lifting.lift`)."""
        self.lifted = lift(self.thrust, (ticks,), ticks, require_square=False)

    def thrust_targets(self, thrust: np.ndarray) -> np.ndarray:
        """d, d', d'', d''' at the ``ticks`` ticks of the period and at its end, from the thrust held per tick."""
        lifted = self.lifted
        x0 = self.thrust_state
        during = lifted.frame_outputs(x0, thrust)  # (ticks, 4)
        self.thrust_state = lifted.lifted_state_matrix @ x0 + lifted.lifted_input_matrix @ thrust
        return np.vstack([during, self.thrust.C @ self.thrust_state])


@dataclass
class AxisLoop:
    """One attitude axis: its measured output (index in the measurement), feedback and preview."""

    output_index: int
    feedback: AxisFeedback | None
    preview: AxisPreview | None


class AttitudeBlock:
    """The AF/LV attitude controller at T_y = ``period_ticks`` T_u driving the plant inputs ``driven``.

    Parameters
    ----------
    loops : sequence of AxisLoop
        One per driven input, in the order of ``driven``.
    period_ticks : int
        n_y.
    frame_ticks : int
        n_r, the VSPTC frame (a divisor of n_y).
    driven : tuple of int
        The plant inputs (leveling references) it drives.
    tick_period_s : float
        T_u.
    thrust_column, position_column, width : int
        Where the scan axis's ``u_o`` (thrust) and nominal position are in its feedforward stream,
        and how many columns it has (``width = 0``: no preview).
    """

    #: ticks of the scan axis's stream beyond the period that a step reads (the surface's stencil)
    PREVIEW_MARGIN_TICKS = 3

    def __init__(
        self, loops: Sequence[AxisLoop], period_ticks: int, frame_ticks: int, driven: tuple[int, ...],
        tick_period_s: float, thrust_column: int = 0, position_column: int = 0, width: int = 0,
    ) -> None:
        if period_ticks % frame_ticks:
            raise ValueError(f"T_y = {period_ticks} T_u is not a multiple of the VSPTC frame T_r = {frame_ticks} T_u")
        self.loops = list(loops)
        self.period_ticks = period_ticks
        self.frame_ticks = frame_ticks
        self.driven = driven
        self.n_inputs = len(driven)
        self.tick_period_s = tick_period_s
        self.width = width
        self.has_feedforward = width > 0 and any(loop.preview for loop in self.loops)
        self.lead_ticks = 0
        self.has_target = False
        self._thrust_column = thrust_column
        self._position_column = position_column
        # the feedback log's period: the hold interval of the sub-inputs (M = n_y/n for the multirate feedback)
        holds = [period_ticks // loop.feedback.hold.shape[1] for loop in self.loops if loop.feedback is not None]
        self.log_period_ticks = min(holds, default=period_ticks)
        for loop in self.loops:
            if loop.preview is not None:
                loop.preview.lift(period_ticks)
        self.reset()

    def reset(self) -> None:
        for loop in self.loops:
            if loop.feedback is not None:
                loop.feedback.reset()
            if loop.preview is not None:
                loop.preview.reset()
        # the scan axis's thrust and position of tick ``_first + i`` at index i (trimmed now and then)
        self._thrust: list[float] = []
        self._position: list[float] = []
        self._first = 0
        self.feedforward_end = 0
        self.next_tick = 0
        self.last_feedback = [0.0] * self.n_inputs
        self.feedback_rows: list[list[float]] = []

    def linear_law(self) -> None:
        """``None``: the held sub-inputs and the disturbance preview (000 Sec. 4.4-4.5) are no straight-line law."""
        return None

    def feedforward_needed(self, tick: int) -> int:
        """One past the last tick of the scan axis's stream the step at ``tick`` reads (0: none)."""
        return tick + self.period_ticks + self.PREVIEW_MARGIN_TICKS if self.has_feedforward else 0

    def add_feedforward(self, tick: int, rows: np.ndarray) -> None:
        """A chunk of the scan axis's feedforward stream (``(ticks, width)``) from ``tick`` on."""
        rows = checked_chunk(tick, rows, self.feedforward_end, self.width)
        served = self.next_tick - 2 - self._first  # the surface stencil reads two ticks back
        previews = [loop.preview for loop in self.loops if loop.preview is not None]
        if served > 4096:
            del self._thrust[:served], self._position[:served]
            for preview in previews:
                del preview.surface_samples[:served]
            self._first += served
        self._thrust.extend(rows[:, self._thrust_column].tolist())
        positions = rows[:, self._position_column].tolist()
        self._position.extend(positions)
        for preview in previews:
            if preview.surface is not None:
                shape = preview.surface
                preview.surface_samples.extend(shape.value(x, with_asperity=False) for x in positions)
        self.feedforward_end += rows.shape[0]

    def add_target(self, tick: int, rows: np.ndarray) -> None:
        raise StreamError("an attitude controller reads no target stream")

    def step(self, tick: int, measurement: Sequence[float]) -> list[tuple[float, ...]]:
        """Leveling inputs for ticks ``tick .. tick + n_y - 1`` from the measurement at ``tick``."""
        n = self.period_ticks
        check_step(tick, self.next_tick, self.feedforward_needed(tick), self.feedforward_end,
                   "the scan axis's feedforward")
        self.next_tick = tick + n
        columns = np.zeros((n, self.n_inputs))
        feedback = np.zeros((n, self.n_inputs))
        for j, loop in enumerate(self.loops):
            if loop.preview is not None and self.has_feedforward:
                columns[:, j] += self._feedforward(loop.preview, tick)
            if loop.feedback is not None:
                feedback[:, j] = loop.feedback.step(-float(measurement[loop.output_index]))
        columns += feedback
        # new lists per step: the engines keep those of every step
        self.last_feedback = feedback[0].tolist()
        self.feedback_rows = feedback[::self.log_period_ticks].tolist()
        return [tuple(row) for row in columns.tolist()]

    def _feedforward(self, preview: AxisPreview, tick: int) -> np.ndarray:
        """``u_ff`` of ticks ``tick .. tick + n_y - 1``: VSPTC frames on ``r = -d`` (000 eq. (4.15))."""
        n, nr = self.period_ticks, self.frame_ticks
        # thrust part: G_d's state at ticks tick .. tick + n from the held thrust (exact), lifted over the period
        base = tick - self._first
        disturbance = preview.thrust_targets(np.array(self._thrust[base:base + n]))  # (n + 1, 4)
        if preview.surface is not None:
            samples = preview.surface_samples
            surface = np.array([samples[max(t, 0) - self._first] for t in range(tick - 2, tick + n + 3)])
            windows = np.column_stack([surface[i:i + n + 1] for i in range(5)])  # s[k-2 .. k+2] per tick k
            disturbance += surface_derivatives(windows, self.tick_period_s)
        target = -disturbance
        out = np.empty(n)
        for f in range(0, n, nr):
            frame = preview.feedforward.frame({preview.axis: target[f:f + nr + 1]})
            out[f:f + nr] = frame.inputs[:, 0]
        return out
