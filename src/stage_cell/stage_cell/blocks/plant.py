"""Plant simulator block: the truth model integrated exactly over each T_u."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from stage_cell.core.discretize import zoh
from stage_cell.core.lti import StateSpace
from stage_cell.core.straightline import compile_matrix

if TYPE_CHECKING:
    from stage_cell.core.aflv import SurfaceShape


@dataclass(frozen=True)
class StepDisturbance:
    """A step-type input disturbance (000 Sec. 2.5.5: ball-screw friction) from ``tick`` on."""

    tick: int
    input_index: int
    value: float


@dataclass(frozen=True)
class PeriodicDisturbance:
    """A sinusoidal input disturbance ``amplitude sin(omega t + phase)``, held over each T_u.

    The repetitive scanning disturbance of 003 Sec. 4.2 (Fig. 9, 17: 6.54 Hz). The value at the
    start of tick ``k`` (``t = k T_u``) is applied over that tick, so the ZOH plant stays exact for it.
    ``radians_per_tick = omega T_u``.
    """

    input_index: int
    amplitude: float
    radians_per_tick: float
    phase_rad: float = 0.0


@dataclass(frozen=True)
class CoulombFriction:
    """Friction ``-value tanh(v / smoothing_velocity)`` on input ``input_index`` (000 Sec. 3.7's ball screw).

    ``v = velocity_row . x`` is the velocity at the start of each tick; the force is held over the
    tick, so the ZOH step stays exact for it. The ``tanh`` smooths the sign function through zero
    velocity (no chatter at rest; at rest it is 0).
    """

    input_index: int
    velocity_row: tuple[float, ...]
    value: float
    smoothing_velocity: float


@dataclass(frozen=True)
class PositionRipple:
    """A force periodic in a position, ``amplitude sin(2 pi p / wavelength + phase)`` on input ``input_index``.

    The linear motors' force ripple of 000 Sec. 9.5 (the second harmonic of their unbalanced three phases,
    periodic in the mover's position: at a constant speed v a line at v / wavelength). ``p = position_row . x``
    at the start of each tick; the force is held over the tick, so the ZOH step stays exact for it, as for
    :class:`CoulombFriction`. ``radians_per_unit = 2 pi / wavelength``.
    """

    input_index: int
    position_row: tuple[float, ...]
    amplitude: float
    radians_per_unit: float
    phase_rad: float = 0.0


@dataclass(frozen=True)
class Inverter:
    """The commanded inputs are switching times of a voltage-source inverter (000 Ch. 5).

    The plant's continuous model applies the average voltage ``V_dc dT / T_u`` of each carrier period
    (:func:`stage_cell.core.models.nano_stage_pwm`); with an inverter the truth applies the pulses:

    - ``hold="pwm"``: each switching time as one pulse of ``+-V_dc`` centred in the period, to first order
      in its width: 000 eq. (5.3)-(5.4) itself, ``b_s = e^{A T_u / 2} b V_dc`` (linear: the plant keeps its
      :class:`LinearStep`);
    - ``hold="svm"``: the space-vector pattern of the d and q switching times (000 Sec. 5.4.4,
      :func:`stage_cell.core.svm.svm_pulses`) at the electrical angle, each of its segments integrated
      exactly (the pattern, not its average or its first order, is what the stage sees).

    ``inputs``: the indices of the d and q switching times among the plant's inputs. ``dead_time_s`` (000 Sec.
    5.7: "the dead-time effects in PWM inverters", ``hold="svm"`` only): each leg that switches in the period
    loses ``t_d`` of high time while its current flows out of it and gains ``t_d`` while it flows in (the
    freewheeling diodes during the blanking), ``Delta T_x = -sign(i_x) t_d``; the error is applied as its average
    voltage over the period (its place inside the period left out), from the phase currents at the period's
    start. ``currents``: the state rows of ``i_d``, ``i_q`` for it.
    """

    dc_voltage: float
    electrical_angle_rad: float
    hold: str  # "pwm" | "svm"
    inputs: tuple[int, int] = (0, 1)
    dead_time_s: float = 0.0
    currents: tuple[tuple[float, ...], tuple[float, ...]] = ((), ())

    def __post_init__(self) -> None:
        if self.hold not in ("pwm", "svm"):
            raise ValueError(f"inverter hold must be 'pwm' or 'svm', got {self.hold!r}")
        if not (math.isfinite(self.dead_time_s) and self.dead_time_s >= 0):
            raise ValueError(f"the inverter's dead time must be >= 0 s, got {self.dead_time_s!r}")
        if self.dead_time_s and (self.hold != "svm" or not all(self.currents)):
            raise ValueError("an inverter dead time needs the space-vector truth (hold: svm) and the currents")
        if not (math.isfinite(self.dc_voltage) and self.dc_voltage > 0):
            raise ValueError(f"the inverter's DC voltage must be positive, got {self.dc_voltage!r}")


@dataclass(frozen=True)
class TruthModel:
    """What the simulator integrates and how it measures.

    ``system`` is continuous; it is held-input exact over T_u (ZOH of the
    augmented matrix exponential). ``input_delay_ticks`` models the dead time
    (000 Table 8.1: 0.6 ms), ``quantization`` the encoder resolution per output,
    ``noise_std`` white measurement noise per output (seeded), ``periodic`` sinusoidal input
    disturbances (:class:`PeriodicDisturbance`), ``friction`` velocity-dependent input forces
    (:class:`CoulombFriction`), ``ripple`` position-periodic input forces (:class:`PositionRipple`).
    """

    system: StateSpace
    input_delay_ticks: int = 0
    disturbances: tuple[StepDisturbance, ...] = ()
    quantization: tuple[tuple[str, float], ...] = ()
    noise_std: tuple[tuple[str, float], ...] = ()
    noise_seed: int = 0
    initial_state: tuple[float, ...] = ()
    periodic: tuple[PeriodicDisturbance, ...] = ()
    friction: tuple[CoulombFriction, ...] = ()
    ripple: tuple[PositionRipple, ...] = ()
    #: the inputs are an inverter's switching times, applied as its pulses (None: as the continuous model says)
    inverter: Inverter | None = None
    #: output disturbances that are a function of a position: ``(output index, position row, shape)``
    #: with ``position = row . x`` (the stage surface the AF/LV image sensor sees, 000 Sec. 4.3)
    surface: tuple[tuple[int, tuple[float, ...], SurfaceShape], ...] = ()


@dataclass(frozen=True, eq=False)
class LinearStep:
    """A plant's tick as a straight line, as :meth:`PlantBlock.linear_step` declares it.

    At tick ``k`` the plant measures ``y = C x[k]``, adds ``std * standard_normal()`` to each
    output of ``noise`` in that order, then rounds each output of ``quantization`` in that order
    to its step (``round(y / step) * step``, half to even); over the tick it steps
    ``x[k+1] = [A_s B_s] [x[k]; u[k]]`` with the input ``u[k]`` as commanded (ZOH-exact,
    000 eq. (2.1)). Each product is evaluated as :func:`stage_cell.core.straightline.row_expression`
    writes it.

    Attributes
    ----------
    output_matrix : ndarray, shape (n_outputs, n_states)
        ``C``.
    step_matrix : ndarray, shape (n_states, n_states + n_inputs)
        ``[A_s B_s]``, the truth model held-input exact over T_u.
    noise : tuple of (int, float)
        ``(output index, std)`` of the white measurement noise, in the order it is added.
    quantization : tuple of (int, float)
        ``(output index, step)`` of the encoder resolution, applied after the noise, in order.
    standard_normal : callable
        The draw the noise uses: the plant's generator seeded with ``TruthModel.noise_seed``,
        in its current position (a :meth:`PlantBlock.reset` starts a new one).
    """

    output_matrix: np.ndarray
    step_matrix: np.ndarray
    noise: tuple[tuple[int, float], ...]
    quantization: tuple[tuple[int, float], ...]
    standard_normal: Callable[[], float]

    @property
    def n_states(self) -> int:
        return self.step_matrix.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.step_matrix.shape[1] - self.step_matrix.shape[0]

    @property
    def n_outputs(self) -> int:
        return self.output_matrix.shape[0]


class PlantBlock:
    """Integrates the truth model at T_u; measures at the current tick.

    Use: ``y = measure()`` at tick ``k`` (a multiple of ``n_y``), then
    ``advance(u_block)`` with the inputs for ticks ``k .. k + n_y - 1``.
    Signals cross the block boundary as plain float sequences (what ROS message
    arrays hold), so a per-tick call costs microseconds, not numpy overheads.
    """

    def __init__(self, truth: TruthModel, tick_period_s: float) -> None:
        self.truth = truth
        discrete = zoh(truth.system, tick_period_s)
        if np.any(discrete.D):
            raise ValueError("the truth model must be strictly proper (D = 0) to be measured before the input")
        n, m = discrete.n_states, discrete.n_inputs
        self._pulses = None
        if truth.inverter is not None:
            discrete, self._pulses = _with_inverter(truth.system, discrete, truth.inverter, tick_period_s)
            if self._pulses is not None and (truth.input_delay_ticks or truth.disturbances or truth.periodic
                                             or truth.friction or truth.ripple):
                raise ValueError("a truth with the inverter's pulses (hold: svm) takes no input dead time, "
                                 "disturbances, friction or ripple on its switching times")
        self._C = discrete.C
        # x[k+1] = [A_s B_s] [x[k]; u[k]] and y[k] = C x[k], as straight-line code (see straightline);
        # the offline engine's fused loop (engine.fused_loop) writes out the same two products.
        self.step_matrix = np.hstack([discrete.A, discrete.B])
        self.output_matrix = discrete.C
        self._advance = compile_matrix(self.step_matrix, "plant_advance")
        self._output = compile_matrix(discrete.C, "plant_output")
        self.n_states, self.n_inputs, self.n_outputs = n, m, discrete.n_outputs
        self.output_names = discrete.output_names
        self.input_names = discrete.input_names
        self.state_names = discrete.state_names
        self._quantization = tuple((discrete.output_index(name), float(step)) for name, step in truth.quantization)
        self._noise = tuple((discrete.output_index(name), float(std)) for name, std in truth.noise_std if std)
        # the surface's position as the few state terms it has (the scan axis's x: one term)
        self._surface = tuple((index, tuple((i, float(c)) for i, c in enumerate(row) if c), shape)
                              for index, row, shape in truth.surface)
        self._modifies_input = bool(truth.input_delay_ticks or truth.disturbances or truth.periodic or truth.friction
                                    or truth.ripple or self._pulses is not None)
        self.reset()

    @property
    def modifies_input(self) -> bool:
        """Whether the applied input differs from the commanded one (dead time, disturbances)."""
        return self._modifies_input

    def reset(self) -> None:
        self._x: tuple[float, ...] = tuple(float(v) for v in self.truth.initial_state) or (0.0,) * self.n_states
        self.tick = 0
        self._delay: list[tuple[float, ...]] = [(0.0,) * self.n_inputs] * self.truth.input_delay_ticks
        self._rng = np.random.default_rng(self.truth.noise_seed)

    def outputs_of(self, states: np.ndarray) -> np.ndarray:
        """True outputs for rows of states (``C x``, plus the surface shape where there is one)."""
        outputs = np.asarray(states) @ self._C.T
        for index, terms, shape in self._surface:
            positions = sum(c * np.asarray(states)[:, i] for i, c in terms)
            outputs[:, index] += shape.values(positions)
        return outputs

    def _add_surface(self, y: list[float]) -> None:
        x = self._x
        for index, terms, shape in self._surface:
            y[index] += shape.value(sum(c * x[i] for i, c in terms))

    def linear_step(self) -> LinearStep | None:
        """This plant's tick as a :class:`LinearStep`, or ``None`` if it is not one.

        ``None`` when the applied input differs from the commanded one (dead time,
        disturbances, friction, ripple: :attr:`modifies_input`) or an output is a function of the
        position (a surface, 000 Sec. 4.3); a loop written from the declaration then gives
        :meth:`measure` and :meth:`advance` bit for bit. Its ``standard_normal`` is this
        generator's: valid until the next :meth:`reset`.
        """
        if self._modifies_input or self._surface:
            return None
        return LinearStep(self.output_matrix, self.step_matrix, self._noise, self._quantization,
                          self._rng.standard_normal)

    @property
    def state(self) -> tuple[float, ...]:
        """The state ``x`` at the current tick :attr:`tick`."""
        return self._x

    def set_state(self, state: Sequence[float], tick: int) -> None:
        """Hand the plant its state at ``tick`` (a loop that stepped it outside :meth:`advance`).

        Parameters
        ----------
        state : sequence of float
            ``x`` at ``tick``, ``n_states`` values.
        tick : int
            The tick that state belongs to; the next :meth:`measure` is that tick's.
        """
        if len(state) != self.n_states:
            raise ValueError(f"plant state must have {self.n_states} values, got {len(state)}")
        self._x = state if isinstance(state, tuple) else tuple(float(v) for v in state)
        self.tick = tick

    def true_outputs(self) -> tuple[float, ...]:
        if not self.truth.surface:
            return self._output(self._x)
        y = list(self._output(self._x))
        self._add_surface(y)
        return tuple(y)

    def measure(self) -> list[float]:
        """Measured outputs at the current tick: true output, noise, then quantization.

        Quantization rounds half to even (Python ``round``, like ``numpy.rint``)
        to the encoder step of each quantized output.
        """
        y = list(self._output(self._x))
        if self.truth.surface:
            self._add_surface(y)
        for index, std in self._noise:
            y[index] += std * float(self._rng.standard_normal())
        for index, step in self._quantization:
            y[index] = round(y[index] / step) * step
        return y

    def _applied(self, inputs: list[tuple[float, ...]]) -> list[tuple[float, ...]]:
        if self.truth.input_delay_ticks:
            stacked = self._delay + inputs
            inputs, self._delay = stacked[: len(inputs)], stacked[len(inputs):]
        if self.truth.disturbances:
            inputs = [list(u) for u in inputs]
            for dist in self.truth.disturbances:
                for j in range(max(dist.tick - self.tick, 0), len(inputs)):
                    inputs[j][dist.input_index] += dist.value
            inputs = [tuple(u) for u in inputs]
        if self.truth.periodic:
            inputs = [list(u) for u in inputs]
            sin, tick = math.sin, self.tick
            for dist in self.truth.periodic:
                a, w, phase, i = dist.amplitude, dist.radians_per_tick, dist.phase_rad, dist.input_index
                for j, row in enumerate(inputs):
                    row[i] += a * sin(w * (tick + j) + phase)
            inputs = [tuple(u) for u in inputs]
        return inputs

    def _advance_by_pulses(self, rows: Sequence[tuple[float, ...]]) -> tuple[list[tuple[float, ...]],
                                                                            list[tuple[float, ...]]]:
        """:meth:`advance` through the inverter's space-vector pulses (``Inverter.hold == "svm"``); the applied
        inputs are the switching times the inverter could give (scaled onto its hexagon where they were beyond)."""
        assert self._pulses is not None
        states, applied, x = [], [], np.asarray(self._x, dtype=float)
        for k, u in enumerate(rows):
            if len(u) != self.n_inputs or not all(math.isfinite(v) for v in u):
                raise ValueError(f"plant input at tick {self.tick + k} must be {self.n_inputs} finite values, got {u}")
            states.append(tuple(float(v) for v in x))
            x, scale = self._pulses.step(x, u)
            applied.append(u if scale == 1.0 else tuple(float(v) * scale for v in u))
        self._x = tuple(float(v) for v in x)
        self.tick += len(rows)
        return states, applied

    def advance(self, inputs: Sequence[Sequence[float]]) -> tuple[list[tuple[float, ...]], list[tuple[float, ...]]]:
        """Hold each input row over one T_u (ZOH-exact). Returns (state at each tick, applied inputs).

        A non-finite or wrongly sized input row raises ``ValueError`` naming the tick;
        the state is then left as it was before the call.
        """
        rows = inputs if isinstance(inputs[0], tuple) else [tuple(u) for u in inputs]
        if self._pulses is not None:
            return self._advance_by_pulses(rows)
        applied = self._applied(list(rows)) if self._modifies_input else rows
        x, advance, m = self._x, self._advance, self.n_inputs
        states = []
        friction, ripple = self.truth.friction, self.truth.ripple
        if friction or ripple:
            applied = list(applied)
        for j, u in enumerate(applied):
            states.append(x)
            if friction or ripple:  # forces of the state at the tick's start, held over the tick
                u = list(u)
                for f in friction:
                    v = sum(c * xi for c, xi in zip(f.velocity_row, x, strict=True))
                    u[f.input_index] -= f.value * math.tanh(v / f.smoothing_velocity)
                for r in ripple:
                    position = sum(c * xi for c, xi in zip(r.position_row, x, strict=True))
                    u[r.input_index] += r.amplitude * math.sin(r.radians_per_unit * position + r.phase_rad)
                u = applied[j] = tuple(u)
            if len(u) != m:
                raise ValueError(f"plant input at tick {self.tick} must have {m} values, got {u}")
            x = advance(x + u)
        total = sum(x)
        if total - total != 0.0:  # NaN or inf somewhere (inf - inf is NaN)
            raise ValueError(
                f"non-finite plant input or state in ticks {self.tick} .. {self.tick + len(applied) - 1}: "
                f"inputs {list(rows)}"
            )
        self._x = x
        self.tick += len(applied)
        return states, applied


class _PulseSteps:
    """One carrier period of an inverter's space-vector pattern, integrated segment by segment (exact).

    Each segment holds a dq voltage for its duration: ``x <- e^{A tau} x + int_0^tau e^{A s} ds B_volt v``.
    With distinct eigenvalues (a well-conditioned eigenbasis, checked) the period is stepped in the
    eigencoordinates, ``xi <- e^{lambda tau} xi + phi(lambda, tau) W v`` with ``phi = (e^{lambda tau} - 1) /
    lambda`` (``tau`` at ``lambda = 0``), a few vector operations per segment; otherwise each segment takes
    the augmented matrix exponential (:func:`stage_cell.core.discretize.zoh_matrices`).
    """

    def __init__(self, system: StateSpace, inverter: Inverter, period_s: float) -> None:
        self.A = np.asarray(system.A, dtype=float)
        # the continuous model applies V_dc dT / T_u: per volt, its input matrix is B T_u / V_dc (d, q columns)
        d, q = inverter.inputs
        self.per_volt = np.asarray(system.B, dtype=float)[:, [d, q]] * (period_s / inverter.dc_voltage)
        self.inverter, self.period_s = inverter, period_s
        self.cos, self.sin = math.cos(inverter.electrical_angle_rad), math.sin(inverter.electrical_angle_rad)
        self._eigen = None
        values, vectors = np.linalg.eig(self.A)
        scale = max(float(np.max(np.abs(values))), 1.0)
        gaps = np.abs(values[:, None] - values[None, :]) + np.eye(values.size) * scale
        if np.min(gaps) > 1e-6 * scale and np.linalg.cond(vectors) < 1e8:
            values = values.astype(complex)
            zero = values == 0
            self._eigen = (values, np.where(zero, 1, values), zero, vectors.astype(complex),
                           np.linalg.solve(vectors, self.per_volt.astype(complex)), np.linalg.inv(vectors))

    def _segments(self, u: Sequence[float]) -> list[tuple[float, np.ndarray]]:
        """The period's (duration, dq voltage) segments for the switching times ``u``."""
        from stage_cell.core.svm import alpha_beta_of_state, svm_pulses

        d, q = self.inverter.inputs
        # beyond the hexagon the inverter saturates: the reference scaled onto it along its direction
        pulses = svm_pulses(float(u[d]), float(u[q]), self.inverter.electrical_angle_rad, self.period_s,
                            saturate=True)
        out = []
        for segment in pulses.segments:
            if segment.duration_s > 0.0:
                alpha, beta = alpha_beta_of_state(segment.state, self.inverter.dc_voltage)
                # alpha-beta -> dq: the inverse of 000 eq. (5.11)
                out.append((segment.duration_s, np.array([self.cos * alpha + self.sin * beta,
                                                          -self.sin * alpha + self.cos * beta])))
        return out, pulses

    def _dead_time_volts(self, x: np.ndarray, pulses: object) -> np.ndarray:
        """The dq voltage of the dead-time error over the period (:class:`Inverter`): each leg that switches
        loses ``sign(i_x) t_d`` of high time, from the phase currents at the period's start."""
        from stage_cell.core.svm import alpha_beta_of_state

        i_d, i_q = (float(np.dot(row, x)) for row in self.inverter.currents)
        # dq -> alpha-beta (000 eq. (5.11)) -> phases (the absolute transform's transpose)
        i_alpha, i_beta = self.cos * i_d - self.sin * i_q, self.sin * i_d + self.cos * i_q
        k = math.sqrt(2.0 / 3.0)
        phases = (k * i_alpha, k * (-i_alpha / 2 + math.sqrt(3) / 2 * i_beta),
                  k * (-i_alpha / 2 - math.sqrt(3) / 2 * i_beta))
        switching = [any(s.state[leg] for s in pulses.segments if s.duration_s > 0) for leg in range(3)]
        lost = tuple(-math.copysign(self.inverter.dead_time_s, i) if switching[leg] and i != 0 else 0.0
                     for leg, i in enumerate(phases))  # high time lost per leg [s]
        alpha, beta = alpha_beta_of_state(lost, self.inverter.dc_voltage)  # volt-seconds
        return np.array([self.cos * alpha + self.sin * beta, -self.sin * alpha + self.cos * beta]) / self.period_s

    def step(self, x: np.ndarray, u: Sequence[float]) -> tuple[np.ndarray, float]:
        """The state after the period's pulses for the switching times ``u``, and the scale the inverter applied
        them at (1: as commanded; below 1: beyond the hexagon, saturated along their direction)."""
        segments, pulses = self._segments(u)
        if self.inverter.dead_time_s:
            error = self._dead_time_volts(x, pulses)
            segments = [(duration, volts + error) for duration, volts in segments]
        if self._eigen is None:
            from stage_cell.core.discretize import zoh_matrices

            for duration, volts in segments:
                Ad, Bd = zoh_matrices(self.A, self.per_volt, duration)
                x = Ad @ x + Bd @ volts
            return x, pulses.scale
        values, safe, zero, vectors, weights, inverse = self._eigen
        xi = inverse @ x
        for duration, volts in segments:
            growth = np.exp(values * duration)
            phi = (growth - 1) / safe  # (e^{lambda tau} - 1) / lambda, and tau where lambda = 0
            phi[zero] = duration
            xi = growth * xi + phi * (weights @ volts)
        return (vectors @ xi).real, pulses.scale


def _with_inverter(system: StateSpace, discrete: StateSpace, inverter: Inverter,
                   period_s: float) -> tuple[StateSpace, _PulseSteps | None]:
    """The discrete truth of an inverter-fed plant: the PWM hold's input matrix, or the pulse stepper."""
    if inverter.hold == "svm":
        return discrete, _PulseSteps(system, inverter, period_s)
    from scipy.linalg import expm  # at use: see stage_cell.core.discretize

    # 000 eq. (5.4): b_s = e^{A T/2} b_volt V_dc, and b_volt V_dc = B T (B applies V_dc dT / T per second of dT)
    held = expm(np.asarray(system.A, dtype=float) * (period_s / 2)) @ np.asarray(system.B, dtype=float) * period_s
    return StateSpace(discrete.A, held, discrete.C, discrete.D, discrete.dt, discrete.input_names,
                      discrete.output_names, discrete.state_names), None
