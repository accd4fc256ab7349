"""Feedforward methods: conventional, singlerate and multirate (vibration suppression) PTC, MIMO PTC.

Every method is a stateful object with the same frame interface, so that one
block (and one ROS node) runs any of them:

``frame(reference) -> FeedforwardFrame`` consumes the reference derivatives at
the ``frame_ticks + 1`` ticks ``k0 .. k0 + N`` (this frame plus the first tick of
the next, which PTC needs for ``x_d[i+1]``) and returns the feedforward input
``u_o`` at each of the frame's N ticks and the nominal signals (``y_o``,
``omega_o``, ...) at the same ticks. ``reference[axis]`` has shape
``(N + 1, d + 1)``: ``[y, y', ..., y^(d)]`` per tick (right limits).

Methods (000 Ch. 2; 002 Sec. 2 and 4.1):

- :class:`ConventionalFeedforward`: rigid-body ``u = h2 r'' + h1 r'`` (000 eq. (2.9)).
- :class:`SinglerateVSPTC`: ``u_0 = N[z](a_n y^(n) + ... + a_1 y')`` with ``N(s) = 1/N_y(s)``
  discretized by Tustin (eq. (2.10)-(2.11)), nominal outputs from the ZOH nominal
  plant (eq. (2.12)).
- :class:`SinglerateInverse`: ``u_o = y_d[k+1]``'s single-rate inverse of a relative-degree-one path, exact at
  every sample (000 eq. (6.5)-(6.7), the PMSM's current loop).
- :class:`MultirateVSPTC`: canonical form with virtual position (eq. (2.13)-(2.17)),
  ``u_o[i] = B^-1 (I - z^-1 A) x_d[i+1]`` (eq. (2.3)), ``y_o = C x_d + D u_o`` (eq. (2.4)).
  With a constant numerator this is the plain SISO multirate feedforward of 002 Sec. 2.1.
- :class:`MimoPTC`: 002 eq. (15)-(16) with generalized controllability indices.
- :class:`IndependentSisoPTC`: 002 conventional method 1 (SISO multirate FF per axis, coupling ignored).
- :class:`PrecompensatedPTC`: 002 conventional method 2 (SISO multirate FF per axis into a
  continuous decoupling precompensator discretized by Tustin).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from stage_cell.core.discretize import tustin, zoh
from stage_cell.core.lifting import LiftedSystem, lift
from stage_cell.core.lti import StateSpace
from stage_cell.core.straightline import compile_linear_function
from stage_cell.core.virtual_position import VirtualPositionGenerator, trim_leading_zeros

Reference = Mapping[str, np.ndarray]


@dataclass(frozen=True)
class FeedforwardFrame:
    """Feedforward input and nominal signals at each tick of one frame."""

    inputs: np.ndarray  # (N, m): u_o per tick, columns = input_names
    nominal: np.ndarray  # (N, q): nominal signals per tick, columns = nominal_names


@dataclass(frozen=True)
class SisoPath:
    """A SISO path ``output/input = numerator(s)/denominator(s)`` (descending powers)."""

    output: str
    input: str
    numerator: np.ndarray
    denominator: np.ndarray


def _ascending(poly: np.ndarray, size: int) -> np.ndarray:
    p = trim_leading_zeros(poly)[::-1]
    out = np.zeros(size)
    out[: p.size] = p
    return out


def canonical_realization(
    tracked: SisoPath, extra: Sequence[SisoPath] = ()
) -> tuple[StateSpace, float]:
    """Controllable canonical form with virtual position (000 eq. (2.13)-(2.15), (2.17)).

    Returns the continuous system with outputs ``[tracked, *extra]`` and ``b_0``.
    ``D(s) z = b_0 u``; ``y = N(s) z / b_0``; extra outputs ``N'(s) z / b_0``.
    """
    den = trim_leading_zeros(tracked.denominator)
    n = den.size - 1
    a = den[::-1] / den[0]  # ascending, monic: a_0 .. a_n = 1
    beta = trim_leading_zeros(tracked.numerator)[::-1]
    b0 = beta[0]
    if b0 == 0:
        raise ValueError(f"{tracked.output}/{tracked.input}: numerator has N(0) = 0")
    if beta.size > n:
        raise ValueError(f"{tracked.output}/{tracked.input}: transfer function is not strictly proper")
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1, :] = -a[:n]
    B = np.zeros((n, 1))
    B[-1, 0] = b0 / den[0]
    rows = [_ascending(tracked.numerator, n) / b0]
    names = [tracked.output]
    for path in extra:
        if not np.allclose(trim_leading_zeros(path.denominator), den, rtol=1e-12, atol=0):
            raise ValueError(f"{path.output}/{path.input}: denominator differs from {tracked.output}'s")
        if trim_leading_zeros(path.numerator).size > n:
            raise ValueError(f"{path.output}/{path.input}: transfer function is not strictly proper")
        rows.append(_ascending(path.numerator, n) / b0)
        names.append(path.output)
    system = StateSpace(
        A, B, np.vstack(rows), np.zeros((len(rows), 1)),
        input_names=(tracked.input,), output_names=tuple(names),
        state_names=tuple(f"z_d{k}" for k in range(n)),
    )
    return system, b0


class ConventionalFeedforward:
    """Rigid-body feedforward ``u = h2 r'' + h1 r'`` at every tick (000 eq. (2.9)).

    Nominal signals: the tracked output follows the reference itself and each
    velocity-type signal ``v`` follows ``k_v r'`` with ``k_v`` its low-frequency
    ratio to the tracked output's derivative, as a conventional P-PI servo
    uses the reference and its derivative.
    """

    def __init__(
        self, axis: str, input_name: str, h2: float, h1: float,
        velocity_gains: Mapping[str, float] | None = None, frame_ticks: int = 1,
    ) -> None:
        self.axis, self.h2, self.h1 = axis, float(h2), float(h1)
        self.input_names = (input_name,)
        self.velocity_gains = dict(velocity_gains or {})
        self.nominal_names = (axis, *self.velocity_gains)
        self.frame_ticks = frame_ticks

    def reset(self) -> None:  # stateless
        return None

    def frames(self, reference: Reference, count: int) -> FeedforwardFrame:
        return frames_one_by_one(self, reference, count)

    def frame(self, reference: Reference) -> FeedforwardFrame:
        r = np.asarray(reference[self.axis])[: self.frame_ticks]
        u = self.h2 * r[:, 2] + self.h1 * r[:, 1]
        nominal = [r[:, 0]] + [k * r[:, 1] for k in self.velocity_gains.values()]
        return FeedforwardFrame(u[:, None], np.column_stack(nominal))


def frames_one_by_one(method: object, reference: Reference, count: int) -> FeedforwardFrame:
    """``count`` consecutive frames from a reference block of ``count N + 1`` ticks, frame by frame."""
    N = method.frame_ticks
    inputs, nominal = [], []
    for i in range(count):
        frame = method.frame({axis: np.asarray(r)[i * N:(i + 1) * N + 1] for axis, r in reference.items()})
        inputs.append(frame.inputs)
        nominal.append(frame.nominal)
    return FeedforwardFrame(np.vstack(inputs), np.vstack(nominal))


def rigid_body_gains(path: SisoPath) -> tuple[float, float]:
    """``(h2, h1)``: mass and viscosity of the rigid-body model ``N(0)/(a_2 s^2 + a_1 s)``."""
    den = trim_leading_zeros(path.denominator)[::-1]
    b0 = trim_leading_zeros(path.numerator)[-1]
    return den[2] / b0, den[1] / b0


def low_frequency_velocity_gain(tracked: SisoPath, velocity: SisoPath) -> float:
    """``lim_{s->0} N_v(s) / (s N_y(s))`` (e.g. ``2 pi / SP`` from table speed to motor speed)."""
    nv = trim_leading_zeros(velocity.numerator)[::-1]
    ny = trim_leading_zeros(tracked.numerator)[::-1]
    if nv[0] != 0:
        raise ValueError(f"{velocity.output} is not a velocity of {tracked.output} (N_v(0) != 0)")
    return nv[1] / ny[0]


class SinglerateVSPTC:
    """Singlerate vibration suppression PTC (000 Sec. 2.5.3, eq. (2.10)-(2.12)).

    ``u_0[k] = N[z] (sum_j a_j y^(j)[k])`` with ``N(s) = 1/N_y(s)`` discretized by
    Tustin at T_u, and nominal signals from the ZOH-discretized nominal plant
    ``P_o[z] u_0``. The discretization of ``N`` is what keeps it from perfect
    tracking (the text's "discretization error").
    """

    def __init__(
        self, tracked: SisoPath, nominal_plant: StateSpace, nominal_outputs: Sequence[str],
        tick_period_s: float, frame_ticks: int = 1,
    ) -> None:
        self.axis = tracked.output
        self.input_names = (tracked.input,)
        self.den = trim_leading_zeros(tracked.denominator)[::-1]  # ascending a_0..a_n
        inverse_filter = StateSpace(*_tf_to_ss([1.0], trim_leading_zeros(tracked.numerator)))
        self.filter = tustin(inverse_filter, tick_period_s)
        self.plant = zoh(nominal_plant.select_outputs(nominal_outputs), tick_period_s)
        self.nominal_names = tuple(nominal_outputs)
        self.frame_ticks = frame_ticks
        self.reset()

    def reset(self) -> None:
        self._xf = np.zeros(self.filter.n_states)
        self._xp = np.zeros(self.plant.n_states)

    def frames(self, reference: Reference, count: int) -> FeedforwardFrame:
        return frames_one_by_one(self, reference, count)

    def frame(self, reference: Reference) -> FeedforwardFrame:
        r = np.asarray(reference[self.axis])
        n = self.den.size - 1
        if r.shape[1] < n + 1:
            raise ValueError(f"singlerate VSPTC needs derivatives up to order {n} of {self.axis}")
        u = np.empty(self.frame_ticks)
        nominal = np.empty((self.frame_ticks, len(self.nominal_names)))
        for t in range(self.frame_ticks):
            v = float(self.den[1:] @ r[t, 1:n + 1])
            f = self.filter
            u[t] = (f.C @ self._xf + f.D[:, 0] * v)[0]
            self._xf = f.A @ self._xf + f.B[:, 0] * v
            nominal[t] = self.plant.C @ self._xp + self.plant.D[:, 0] * u[t]
            self._xp = self.plant.A @ self._xp + self.plant.B[:, 0] * u[t]
        return FeedforwardFrame(u[:, None], nominal)


class SinglerateInverse:
    """Single-rate PTC of a relative-degree-one path (000 Sec. 6.3.2, eq. (6.5)-(6.7)).

    ``u_o[k] = C_1[z] r[k]`` with ``C_1[z] = 1 / (z P[z])`` (:func:`singlerate_inverse`) of the ZOH model of
    ``tracked`` at T_u, and ``r[k] = y_d[k + 1]``: on the nominal plant ``y[k] = y_d[k]`` at every sample (eq.
    (6.7)). The inverse's state is the model's (the canonical form of ``tracked`` with ``extra``), so the nominal
    signals ``y_o[k] = C x[k]`` are the model's outputs at the samples. Only the reference's values are read (no
    derivatives): the frame of ticks ``k0 .. k0 + N`` gives ``r`` for its ``N`` ticks. Raises
    :class:`SinglerateInverseError` for a path whose sampled zero would make the inverse ring or diverge (eq.
    (6.8), the speed from the voltage); ``min_margin`` is :func:`singlerate_inverse`'s (0: build it anyway, to
    show the ringing).
    """

    def __init__(self, tracked: SisoPath, extra: Sequence[SisoPath], tick_period_s: float,
                 frame_ticks: int = 1, min_margin: float = 0.01) -> None:
        self.axis = tracked.output
        self.input_names = (tracked.input,)
        canonical, _ = canonical_realization(tracked, extra)
        self.nominal_names = canonical.output_names
        self.inverse = singlerate_inverse(canonical, tracked.output, tick_period_s, min_margin)
        self._output_matrix = zoh(canonical, tick_period_s).C
        self.frame_ticks = frame_ticks
        self.reset()

    def reset(self) -> None:
        self._x = np.zeros(self.inverse.n_states)  # at rest at 0: the block sees the motion from its start

    def frames(self, reference: Reference, count: int) -> FeedforwardFrame:
        return frames_one_by_one(self, reference, count)

    def frame(self, reference: Reference) -> FeedforwardFrame:
        r = np.asarray(reference[self.axis])[:, 0]
        inv, x = self.inverse, self._x
        u = np.empty(self.frame_ticks)
        nominal = np.empty((self.frame_ticks, len(self.nominal_names)))
        for t in range(self.frame_ticks):
            nominal[t] = self._output_matrix @ x
            u[t] = (inv.C @ x)[0] + inv.D[0, 0] * r[t + 1]  # eq. (6.5) with r[k] = y_d[k + 1]
            x = inv.A @ x + inv.B[:, 0] * r[t + 1]
        self._x = x
        return FeedforwardFrame(u[:, None], nominal)

class SinglerateInverseError(ValueError):
    """A single-rate inverse of a ZOH model whose zero is (next to) outside the unit circle: it would ring."""


def _single_rate_inverse_dynamics(model: StateSpace, output: str, period_s: float
                                   ) -> tuple[StateSpace, np.ndarray, float, np.ndarray | None, np.ndarray]:
    """The ZOH model of ``model``'s path to ``output``, ``c A``, ``c B``, ``A - B c A / (c B)`` (the dynamics that
    keep ``y[k+1] = r[k]``) and the path's zeros: its eigenvalues other than the one at 0 (the advance ``z``).
    ``c B = 0`` (relative degree above one): no dynamics (None) and no zeros."""
    discrete = zoh(model.select_outputs([output]), period_s)
    A, B, c = discrete.A, discrete.B[:, :1], discrete.C[:1]
    cb = float((c @ B)[0, 0])
    ca = c @ A
    if cb == 0.0:
        return discrete, ca, cb, None, np.zeros(0)
    A_inv = A - B @ ca / cb
    zeros = sorted((z for z in np.linalg.eigvals(A_inv) if abs(z) > 1e-9), key=lambda z: z.real)
    return discrete, ca, cb, A_inv, np.array(zeros)


def sampled_zeros(model: StateSpace, output: str, period_s: float) -> np.ndarray:
    """The zeros of the ZOH model of ``model`` (continuous) from its input to ``output``, sorted by real part
    (000 eq. (6.8) at 140 us: one, about -0.998; see :func:`singlerate_inverse`)."""
    return _single_rate_inverse_dynamics(model, output, period_s)[4]


def singlerate_inverse(model: StateSpace, output: str, period_s: float, min_margin: float = 0.01) -> StateSpace:
    """Eq. (6.5): ``C_1[z] = 1 / (z P[z])`` of the ZOH model of ``model`` (continuous) from its input to ``output``.

    Realized from the model's states, not from polynomials: with ``x[k+1] = A x + B u`` and ``y = c x``, the input
    that makes ``y[k+1] = r[k]`` is ``u = (r - c A x) / (c B)`` (relative degree one: ``c B != 0``), and the
    inverse's states follow the model's. So with ``r[k] = y_d[k + 1]``, ``y[k] = y_d[k]`` at every sample on the
    nominal plant (eq. (6.6)-(6.7)). Input ``r`` (the next sample's desired output), output the model's input.

    The inverse's poles are the ZOH model's zeros (and one at 0). Raises :class:`SinglerateInverseError` when
    ``c B`` is zero, when a zero is on or outside the unit circle, or when one is within ``min_margin`` of -1: its
    pole would ring at the Nyquist frequency (the sampling zero of a relative-degree-two path, eq. (6.8): about
    -0.998 at 140 us), which is why the speed loop needs the multirate PTC. A zero near +1 (eq. (6.4)'s
    ``J s + B`` mapped) only makes it slow.
    """
    discrete, ca, cb, A_inv, zeros = _single_rate_inverse_dynamics(model, output, period_s)
    if cb == 0.0:
        raise SinglerateInverseError(f"{output}/{model.input_names[0]}: c B = 0 at {period_s:g} s (relative degree "
                                     "above one): no single-rate inverse")
    bad = [z for z in zeros if abs(z) >= 1.0 or (z.real < 0 and abs(z) > 1.0 - min_margin)]
    if bad:
        worst = max(abs(z) for z in bad)
        listed = ", ".join(f"{z.real:.6g}" + (f"{z.imag:+.3g}j" if abs(z.imag) > 0 else "") for z in bad)
        why = ("outside the unit circle: its inverse is unstable" if worst >= 1.0 else
               f"within {min_margin:g} of -1: its inverse would ring at the Nyquist frequency")
        raise SinglerateInverseError(f"{output}/{model.input_names[0]} at {period_s:g} s: the ZOH model's zero "
                                     f"{listed} (|z| = {worst:.6f}) is {why}; use the multirate PTC")
    return StateSpace(A_inv, discrete.B[:, :1] / cb, -ca / cb, [[1.0 / cb]], period_s, ("r",), model.input_names[:1],
                      discrete.state_names)


def _held(system: StateSpace, tick_period_s: float, hold: str) -> StateSpace:
    """``system`` discretized at ``T_u`` by its input's hold: ``"zoh"``, or ``"pwm"`` for an input in seconds of
    switching time whose continuous model applies the average ``E dT / T_u``: then ``E b_volt = B T_u`` and the
    PWM hold's ``b_s = e^{A T_u/2} b_volt E`` (000 eq. (5.4)) is ``e^{A T_u/2} B T_u``."""
    if hold == "zoh":
        return zoh(system, tick_period_s)
    if hold == "pwm":
        from stage_cell.core.discretize import pwm_hold

        per_unit = StateSpace(system.A, system.B * tick_period_s, system.C, system.D, None, system.input_names,
                              system.output_names, system.state_names)
        return pwm_hold(per_unit, tick_period_s, 1.0, input_names=system.input_names)
    raise ValueError(f"hold must be 'zoh' or 'pwm', got {hold!r}")


class MultirateVSPTC:
    """Multirate (vibration suppression) PTC of a SISO plant (000 Sec. 2.5.4, 002 Sec. 2.1).

    Parameters
    ----------
    tracked : SisoPath
        Tracked output / input with the nominal transfer function.
    extra : sequence of SisoPath
        Further nominal signals with the same denominator (``omega_o`` of eq. (2.17)).
    tick_period_s : float
        T_u; the frame is ``n`` ticks (``T_r = n T_u``).
    max_trajectory_degree : int
        Highest polynomial degree of the reference between ticks.
    virtual_position : {"exact", "tustin"}
        How ``z_d`` is obtained from ``y_d`` (see :mod:`virtual_position`).
    initial_output : float
        Output at rest at the start (the filter starts in steady state there).
    hold : {"zoh", "pwm"}
        How the plant holds the input over ``T_u``: held (ZOH, 000 eq. (2.1)), or, for an input that is
        the switching time of an inverter whose model applies its average, as a pulse centred in the
        carrier period (the PWM hold, 000 eq. (5.3)-(5.4): the multirate PWM control of Sec. 5.4).
    """

    def __init__(
        self, tracked: SisoPath, extra: Sequence[SisoPath], tick_period_s: float,
        max_trajectory_degree: int, virtual_position: str = "exact", initial_output: float = 0.0,
        hold: str = "zoh",
    ) -> None:
        self.axis = tracked.output
        self.input_names = (tracked.input,)
        canonical, _ = canonical_realization(tracked, extra)
        self.nominal_names = canonical.output_names
        n = canonical.n_states
        self.lifted: LiftedSystem = lift(_held(canonical, tick_period_s, hold), (n,))
        self.frame_ticks = self.lifted.frame_ticks
        from scipy.linalg import lu_factor  # at use: see core.discretize

        self._lu = lu_factor(self.lifted.lifted_input_matrix)
        self.generator = VirtualPositionGenerator(
            tracked.numerator, n, max_trajectory_degree, tick_period_s, virtual_position, self.frame_ticks
        )
        self._initial_output = float(initial_output)
        self._frame_map = self._compose_frame_map() if virtual_position == "exact" else None
        g = self.generator
        self._buffers = (
            np.empty(g.filter_order + self.frame_ticks * g.trajectory_states),
            np.empty(g.filter_order + g.trajectory_states),
            np.empty(n + self.lifted.lifted_input_matrix.shape[1]),
        )
        self._output_map = np.hstack([self.lifted.lifted_output_matrix, self.lifted.lifted_feedthrough_matrix])
        m = g.filter_order
        self._filter_step = compile_linear_function(
            np.hstack([g.frame_transition[:, :m], np.eye(m)]), [f"w[{j}]" for j in range(m)] +
            [f"d[{j}]" for j in range(m)], "w, d", "virtual_position_filter_step") if m else None
        self.reset()

    def _compose_frame_map(self) -> np.ndarray:
        """``[x_d[i]; w[i+1]]`` from ``[w[i]; Y_0 .. Y_(N-1)]`` in one product.

        ``x_d[i+1]`` is then formed from ``w[i+1]`` and ``Y_N`` and subtracted from
        ``A x_d[i]`` as two vectors, not folded into one composed matrix: composing
        ``O F - A O`` cancels in the coefficients and costs three digits of tracking.
        """
        g, N = self.generator, self.frame_ticks
        m, d1, n = g.filter_order, g.trajectory_states, g.order
        size = m + N * d1
        stacked = np.zeros((n + m, size))
        stacked[:n, :m] = g.state_map[:, :m]
        stacked[:n, m:m + d1] = g.state_map[:, m:]
        stacked[n:, :] = g.frame_transition
        return stacked

    def reset(self) -> None:
        m = self.generator.filter_order
        w0 = np.zeros(m)
        if m:
            w0[0] = self._initial_output  # z = y at rest (unit DC gain of b0/N(s))
        self.generator.reset(w0, self._initial_output)

    def frames(self, reference: Reference, count: int) -> FeedforwardFrame:
        """``count`` frames at once from ``count N + 1`` reference ticks (same equations as :meth:`frame`).

        The filter recursion runs frame by frame; everything else (eq. (2.3)-(2.4)
        for all frames) is matrix-matrix products and one LU solve with ``count``
        right-hand sides.
        """
        r = np.asarray(reference[self.axis])
        g, N = self.generator, self.frame_ticks
        if g.method != "exact" or r.shape != (count * N + 1, g.trajectory_states):
            return frames_one_by_one(self, reference, count)
        m = g.filter_order
        O_w, O_Y = g.state_map[:, :m], g.state_map[:, m:]
        W = np.empty((count + 1, m))
        W[0] = g.w
        if m:
            drive = g.frame_transition[:, m:].dot(r[: count * N].reshape(count, N * g.trajectory_states).T)
            # w[i+1] = F_w w[i] + drive[i], frame by frame: the one sequential part, as straight-line code
            # (a numpy product per frame costs ten times its arithmetic here)
            step, w = self._filter_step, tuple(W[0].tolist())
            rows = [w]
            for column in drive.T.tolist():
                w = step(w, column)
                rows.append(w)
            W = np.array(rows)
        g.w = W[count].copy()
        X_now = O_w.dot(W[:count].T) + O_Y.dot(r[0:count * N:N].T)
        rhs = O_w.dot(W[1:].T) + O_Y.dot(r[N:count * N + 1:N].T)  # x_d[i+1] for each frame
        rhs -= self.lifted.lifted_state_matrix.dot(X_now)
        U = _solve(self._lu, rhs)  # eq. (2.3), one column per frame
        nominal = self._output_map.dot(np.vstack([X_now, U]))  # eq. (2.4), (N q, count)
        q = nominal.shape[0] // N
        nominal = nominal.T.reshape(count * N, q)
        inputs = np.vstack([self.lifted.tick_inputs(U[:, i]) for i in range(count)]) if self.lifted.has_hold \
            else U.T.reshape(count * N, 1)
        return FeedforwardFrame(inputs, nominal)

    def frame(self, reference: Reference) -> FeedforwardFrame:
        r = np.asarray(reference[self.axis])
        N = self.frame_ticks
        g = self.generator
        if self._frame_map is not None and r.shape == (N + 1, g.trajectory_states):
            # Preallocated operand vectors: numpy's concatenate costs more than the products.
            n, m = g.order, g.filter_order
            s_frame, s_end, xu = self._buffers
            s_frame[:m] = g.w
            s_frame[m:] = r[:N].reshape(-1)
            out = self._frame_map.dot(s_frame)
            x_now = out[:n]
            g.w = out[n:]
            s_end[:m] = g.w
            s_end[m:] = r[N]
            rhs = g.state_map.dot(s_end)  # x_d[i+1]
            rhs -= self.lifted.lifted_state_matrix.dot(x_now)
            u = _solve(self._lu, rhs)  # eq. (2.3)
            xu[:n] = x_now
            xu[n:] = u
            nominal = self._output_map.dot(xu).reshape(N, -1)  # eq. (2.4): C x_d[i] + D u_o[i]
            return FeedforwardFrame(self.lifted.tick_inputs(u), nominal)
        x_now = self.generator.desired_state(r[0])
        if self.generator.method == "exact":
            self.generator.advance_frame_exact(r[:N])
        else:
            self.generator.advance_frame(r[0, 0], r[N, 0])
        x_next = self.generator.desired_state(r[N])
        u = _solve(self._lu, x_next - self.lifted.lifted_state_matrix.dot(x_now))  # eq. (2.3)
        nominal = self.lifted.frame_outputs(x_now, u)  # eq. (2.4)
        return FeedforwardFrame(self.lifted.tick_inputs(u), nominal)


class MimoPTC:
    """MIMO multirate feedforward with generalized controllability indices (002 eq. (15)-(16)).

    The nominal plant's states must be outputs and their derivatives
    (002 eq. (27): ``[x_m, x_m', theta_y, theta_y']``); ``state_references`` maps
    each state to ``(axis, derivative order)`` so that ``x_d`` is read from the
    reference directly.
    """

    def __init__(
        self, nominal_plant: StateSpace, indices: Sequence[int], tick_period_s: float,
        state_references: Sequence[tuple[str, int]], nominal_outputs: Sequence[str],
    ) -> None:
        if len(state_references) != nominal_plant.n_states:
            raise ValueError(
                f"state_references has {len(state_references)} entries for {nominal_plant.n_states} states"
            )
        self.state_references = [(str(a), int(k)) for a, k in state_references]
        plant = zoh(nominal_plant.select_outputs(nominal_outputs), tick_period_s)
        self.lifted = lift(plant, indices)
        self.frame_ticks = self.lifted.frame_ticks
        self.input_names = nominal_plant.input_names
        self.nominal_names = tuple(nominal_outputs)
        from scipy.linalg import lu_factor  # at use: see core.discretize

        self._lu = lu_factor(self.lifted.lifted_input_matrix)

    def reset(self) -> None:  # the desired state is read, not filtered
        return None

    def desired_state(self, reference: Reference, tick: int) -> np.ndarray:
        return np.array([reference[axis][tick, order] for axis, order in self.state_references])

    def frames(self, reference: Reference, count: int) -> FeedforwardFrame:
        """``count`` frames at once (eq. (16) for every frame; one LU solve with ``count`` right-hand sides)."""
        N = self.frame_ticks
        X = np.array([np.asarray(reference[axis])[0:count * N + 1:N, order] for axis, order in self.state_references])
        U = _solve(self._lu, X[:, 1:] - self.lifted.lifted_state_matrix.dot(X[:, :-1]))
        nominal = self.lifted._output_map.dot(np.vstack([X[:, :-1], U]))
        q = nominal.shape[0] // N
        inputs = self.lifted.hold_pattern.reshape(N * len(self.input_names), -1).dot(U)
        return FeedforwardFrame(
            inputs.T.reshape(count * N, len(self.input_names)), nominal.T.reshape(count * N, q)
        )

    def frame(self, reference: Reference) -> FeedforwardFrame:
        x_now = self.desired_state(reference, 0)
        x_next = self.desired_state(reference, self.frame_ticks)
        u = _solve(self._lu, x_next - self.lifted.lifted_state_matrix.dot(x_now))  # eq. (16)
        return FeedforwardFrame(self.lifted.tick_inputs(u), self.lifted.frame_outputs(x_now, u))


class IndependentSisoPTC:
    """002 conventional method 1: SISO multirate FF per axis on diagonal SISO models.

    Each axis ``i`` drives input ``i`` through the SISO multirate feedforward of
    its own (low-order) SISO model; the coupling terms are ignored. All axes must
    have the same frame length (the same SISO order).
    """

    def __init__(
        self, paths: Sequence[SisoPath], tick_period_s: float, max_trajectory_degree: int,
        input_names: Sequence[str],
    ) -> None:
        self.siso = [
            MultirateVSPTC(path, (), tick_period_s, max_trajectory_degree) for path in paths
        ]
        frames = {ff.frame_ticks for ff in self.siso}
        if len(frames) != 1:
            raise ValueError(f"SISO models of different order give different frame lengths {frames}")
        self.frame_ticks = frames.pop()
        self.input_names = tuple(input_names)
        self._columns = [self.input_names.index(path.input) for path in paths]
        self.nominal_names = tuple(path.output for path in paths)

    def reset(self) -> None:
        for ff in self.siso:
            ff.reset()

    def frames(self, reference: Reference, count: int) -> FeedforwardFrame:
        return frames_one_by_one(self, reference, count)

    def siso_inputs(self, reference: Reference) -> tuple[np.ndarray, np.ndarray]:
        u = np.zeros((self.frame_ticks, len(self.input_names)))
        nominal = np.zeros((self.frame_ticks, len(self.siso)))
        for j, ff in enumerate(self.siso):
            out = ff.frame(reference)
            u[:, self._columns[j]] = out.inputs[:, 0]
            nominal[:, j] = out.nominal[:, 0]
        return u, nominal

    def frame(self, reference: Reference) -> FeedforwardFrame:
        u, nominal = self.siso_inputs(reference)
        return FeedforwardFrame(u, nominal)


class PrecompensatedPTC(IndependentSisoPTC):
    """002 conventional method 2: SISO multirate FF into a Tustin-discretized precompensator.

    The continuous precompensator ``K(s) = G(s)^-1 diag(G_2,ii(s))`` makes the
    plant look like the diagonal SISO models ``G_2`` in continuous time, so each
    axis' SISO multirate FF would be exact if ``K`` were applied in continuous
    time; discretized by Tustin it is not, which is the point of the comparison.
    """

    def __init__(
        self, paths: Sequence[SisoPath], precompensator: StateSpace, tick_period_s: float,
        max_trajectory_degree: int, input_names: Sequence[str],
    ) -> None:
        super().__init__(paths, tick_period_s, max_trajectory_degree, input_names)
        self.precompensator = tustin(precompensator, tick_period_s)
        self.reset()

    def reset(self) -> None:
        super().reset()
        self._xk = np.zeros(self.precompensator.n_states)

    def frame(self, reference: Reference) -> FeedforwardFrame:
        v, nominal = self.siso_inputs(reference)
        K = self.precompensator
        u = np.empty_like(v)
        for t in range(self.frame_ticks):
            u[t] = K.C @ self._xk + K.D @ v[t]
            self._xk = K.A @ self._xk + K.B @ v[t]
        return FeedforwardFrame(u, nominal)


def decoupling_precompensator(
    transfer_functions: Mapping[tuple[str, str], tuple[np.ndarray, np.ndarray]],
    outputs: Sequence[str], inputs: Sequence[str], diagonal: Sequence[SisoPath],
) -> StateSpace:
    """``K(s) = G(s)^-1 diag(d_1(s), d_2(s))`` for a 2x2 plant with a common denominator.

    With ``g_ij = n_ij / D`` and ``n_11 n_22 - n_12 n_21 = c D`` (a mechanical
    2-DOF plant), ``G^-1 = adj(N) / c`` is polynomial and
    ``K_ij = adj(N)_ij num(d_j) / (c den(d_j))`` is proper when ``d_j`` has
    relative degree 2 like ``g_jj``. Raises if the determinant is not ``c D``.
    """
    if len(outputs) != 2 or len(inputs) != 2:
        raise ValueError("the decoupling precompensator is implemented for 2x2 plants")
    n = [[trim_leading_zeros(transfer_functions[(o, i)][0]) for i in inputs] for o in outputs]
    D = trim_leading_zeros(transfer_functions[(outputs[0], inputs[0])][1])
    det = np.polysub(np.polymul(n[0][0], n[1][1]), np.polymul(n[0][1], n[1][0]))
    quotient, remainder = np.polydiv(det, D)
    if quotient.size != 1 or np.max(np.abs(remainder)) > 1e-9 * np.max(np.abs(det)):
        raise ValueError("det N(s) is not a constant multiple of D(s); G^-1 is not polynomial")
    c = quotient[0]
    adj = [[n[1][1], -n[0][1]], [-n[1][0], n[0][0]]]
    blocks = []
    for i in range(2):
        row = []
        for j in range(2):
            d = diagonal[j]
            row.append((np.polymul(adj[i][j], d.numerator) / c, trim_leading_zeros(d.denominator)))
        blocks.append(row)
    return _mimo_from_siso_blocks(blocks, inputs)


def decoupling_term(
    coupling: tuple[Sequence[float], Sequence[float]], plant: tuple[Sequence[float], Sequence[float]],
    period_s: float,
) -> StateSpace:
    """000 Sec. 9.4.2, Fig. 9.6: the decoupling term ``P^-1 G`` by Tustin at ``period_s``.

    ``coupling`` is ``G = theta_y / u_x``, ``plant`` is ``P = theta_y / u_theta_y``, each
    ``(numerator, denominator)`` in descending powers of ``s``. Added to ``u_theta_y`` with a
    minus sign, ``-P^-1 G u_x``, it cancels the coupling: ``G u_x + P (-P^-1 G u_x) = 0``. It
    is proper when ``G``'s relative degree is at least ``P``'s (000: both 2, so it is biproper)
    and stable when ``P`` is minimum phase and ``G`` stable; otherwise ValueError. A common
    denominator (both paths of one mechanical system) cancels exactly.
    """
    num_g, den_g = (trim_leading_zeros(np.asarray(c, dtype=float)) for c in coupling)
    num_p, den_p = (trim_leading_zeros(np.asarray(c, dtype=float)) for c in plant)
    if den_g.size == den_p.size and np.allclose(den_g / den_g[0], den_p / den_p[0], rtol=1e-12, atol=0.0):
        num, den = num_g * den_p[0], num_p * den_g[0]  # P^-1 G = (num_g / den_g) (den_p / num_p)
    else:
        num, den = np.polymul(num_g, den_p), np.polymul(num_p, den_g)
    num, den = trim_leading_zeros(num), trim_leading_zeros(den)
    if num.size > den.size:
        raise ValueError(f"P^-1 G is improper: G has relative degree {den_g.size - num_g.size}, below P's "
                         f"{den_p.size - num_p.size}")
    poles = np.roots(den)
    if poles.size and np.max(poles.real) >= 0:
        raise ValueError(f"P^-1 G is unstable (poles {np.round(poles, 6).tolist()}): P needs minimum phase and G "
                         "stable poles")
    A, B, C, D = _tf_to_ss(num, den)
    return tustin(StateSpace(A, B, C, D, input_names=("u_from",), output_names=("u_to",)), period_s)


def _solve(lu_and_pivots: tuple[np.ndarray, np.ndarray], rhs: np.ndarray) -> np.ndarray:
    """``B^-1 rhs`` from the LU factors (LAPACK getrs directly: backward stable, no wrapper overhead)."""
    from scipy.linalg.lapack import dgetrs

    solution, info = dgetrs(lu_and_pivots[0], lu_and_pivots[1], rhs)
    if info:
        raise ValueError(f"LAPACK getrs failed (info = {info})")
    return solution


def _tf_to_ss(num: Sequence[float], den: Sequence[float]) -> tuple[np.ndarray, ...]:
    from scipy.signal import tf2ss

    return tf2ss(np.asarray(num, float), np.asarray(den, float))


def _mimo_from_siso_blocks(
    blocks: list[list[tuple[np.ndarray, np.ndarray]]], names: Sequence[str]
) -> StateSpace:
    """Block-diagonal realization of ``y_i = sum_j K_ij u_j`` from SISO transfer functions."""
    rows, cols = len(blocks), len(blocks[0])
    parts = []
    for i in range(rows):
        for j in range(cols):
            A, B, C, D = _tf_to_ss(*blocks[i][j])
            parts.append((i, j, A, B, C, D))
    n = sum(p[2].shape[0] for p in parts)
    A = np.zeros((n, n))
    B = np.zeros((n, cols))
    C = np.zeros((rows, n))
    D = np.zeros((rows, cols))
    k = 0
    for i, j, a, b, c, d in parts:
        size = a.shape[0]
        A[k:k + size, k:k + size] = a
        B[k:k + size, j] = b[:, 0]
        C[i, k:k + size] = c[0]
        D[i, j] += d[0, 0]
        k += size
    return StateSpace(A, B, C, D, input_names=tuple(f"v_{x}" for x in names), output_names=tuple(names))


def current_reference_path(parameters: Mapping[str, float], axis: str, current_loop_hz: float | None) -> SisoPath:
    """000 Sec. 5.4.2's design models from the current reference: ``y / i_ref = K_t / (M s^2 + B s)`` (eq. (5.5),
    "Conventional 1"), times ``1 / (tau s + 1)`` with ``tau = 1 / (2 pi current_loop_hz)`` (eq. (5.6),
    "Conventional 2"). The text prints both without ``K_t`` (a reference in force units); with a current
    reference the thrust constant belongs there. ``parameters``: the stage's ``M_kg``, ``B_N_s_per_m``,
    ``K_t_N_per_A``."""
    den = np.array([parameters["M_kg"], parameters["B_N_s_per_m"], 0.0])
    if current_loop_hz is not None:
        den = np.polymul([1 / (2 * np.pi * current_loop_hz), 1.0], den)
    return SisoPath(axis, "i_ref", np.array([parameters["K_t_N_per_A"]]), den)


class _FeedforwardWrapper:
    """A feedforward method that changes the frames of the one it holds (``method``): its attributes are the
    held one's unless it sets them; :meth:`_map` turns each frame."""

    method: object

    def __getattr__(self, name: str) -> object:  # the held method's axis, input_names, frame_ticks, ...
        method = self.__dict__.get("method")  # absent while a copy is built: AttributeError, as copy expects
        if method is None:
            raise AttributeError(name)
        return getattr(method, name)

    def reset(self) -> None:
        self.method.reset()

    def frame(self, reference: Reference) -> FeedforwardFrame:
        return self._map(self.method.frame(reference))

    def frames(self, reference: Reference, count: int) -> FeedforwardFrame:
        return self._map(self.method.frames(reference, count))

    def _map(self, frame: FeedforwardFrame) -> FeedforwardFrame:
        raise NotImplementedError


class SeriesFilteredFeedforward(_FeedforwardWrapper):
    """A feedforward whose ``u_o`` passes a discrete filter before the plant (000 Sec. 5.5, Fig. 5.11: the VSF).

    ``method``'s frames, with the column of ``input_name`` filtered tick by tick through ``filter`` (a SISO
    discrete :class:`StateSpace` at T_u, state kept across frames). The filter cancels a factor of the plant
    that the method's model leaves out (``VSF = G_vib^-1`` on the position), so the plant's tracked output
    answers the filtered input as the model answers the method's: its nominal signal stays. A nominal signal
    that the factor does not act on (the current: G_vib is mechanical) answers the filtered input filtered
    (linear systems commute): ``nominal_filtered`` names those, each through a copy of the filter, so that a
    feedback loop on them (000 Fig. 5.6's current loop) does not undo the filter.
    """

    def __init__(self, method: object, input_name: str, filter_: StateSpace,
                 nominal_filtered: Sequence[str] = ()) -> None:
        if filter_.dt is None or filter_.n_inputs != 1 or filter_.n_outputs != 1:
            raise ValueError("the series filter must be a discrete SISO system")
        self.method = method
        self.column = list(method.input_names).index(input_name)
        self.nominal_columns = [list(method.nominal_names).index(name) for name in nominal_filtered]
        self.filter = filter_
        self._step = compile_linear_function(
            np.block([[filter_.A, filter_.B], [filter_.C, filter_.D]]),
            [*(f"x[{i}]" for i in range(filter_.n_states)), "u"], "x, u", "series_filter")
        self.reset()

    def reset(self) -> None:
        self.method.reset()
        self._x = (0.0,) * self.filter.n_states
        self._x_nominal = [(0.0,) * self.filter.n_states for _ in self.nominal_columns]

    def _map(self, frame: FeedforwardFrame) -> FeedforwardFrame:
        inputs = np.array(frame.inputs, dtype=float, copy=True)
        self._x = self._through(inputs, self.column, self._x)
        nominal = frame.nominal
        if self.nominal_columns:
            nominal = np.array(frame.nominal, dtype=float, copy=True)
            self._x_nominal = [self._through(nominal, c, x) for c, x in zip(self.nominal_columns, self._x_nominal,
                                                                            strict=True)]
        return FeedforwardFrame(inputs, nominal)

    def _through(self, rows: np.ndarray, column: int, x: tuple[float, ...]) -> tuple[float, ...]:
        """Filter ``rows[:, column]`` in place from state ``x``; the state after."""
        n = self.filter.n_states
        for k in range(rows.shape[0]):
            out = self._step(x, float(rows[k, column]))
            x, rows[k, column] = out[:n], out[n]
        return x


class InputAsNominal(_FeedforwardWrapper):
    """A feedforward whose input is also one of its nominal signals (000 Sec. 5.4.2's conventional methods).

    Their PTC outputs the current reference ``i_ref`` (designed on eq. (5.5) or (5.6), the current loop
    ideal or first order), which is not the plant's input: the cascade's current loop takes it as its
    reference (000 Fig. 5.6 with ``i_o = i_ref``), so the block hands it on as the nominal current.
    ``zeros``: nominal signals that are 0 throughout (the d current's reference).
    """

    def __init__(self, method: object, input_name: str, nominal_name: str, zeros: Sequence[str] = ()) -> None:
        self.method = method
        self.column = list(method.input_names).index(input_name)
        self.nominal_names = (*method.nominal_names, nominal_name, *zeros)
        self._zeros = len(zeros)

    def _map(self, frame: FeedforwardFrame) -> FeedforwardFrame:
        rows = frame.inputs.shape[0]
        return FeedforwardFrame(frame.inputs, np.column_stack([frame.nominal, frame.inputs[:, self.column],
                                                               np.zeros((rows, self._zeros))]))

