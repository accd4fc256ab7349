"""Feedback controllers: P-PI cascade, PID by pole placement, disturbance observer, observer + regulator.

All designs follow the dissertation 000:

* :func:`pppi_controller` -- the conventional cascade of 000 Sec. 2.5.1 (position P controller with
  an LPF, velocity PI controller with a phase lead), each part discretized by Tustin.
* :func:`pid_pole_placement` / :func:`pid_controller` -- the PID of 000 eq. (8.3) designed on the
  rigid model of 000 eq. (8.4) by placing multiple closed-loop poles (000 Sec. 8.4.1, eq. (8.23)-(8.24)).
* :func:`disturbance_observer` -- the full-order discrete observer of the plant augmented with a
  step-type input disturbance, 000 eq. (2.18)-(2.20).
* :func:`observer_regulator` -- the observer-based state feedback ``C2[z]`` of 000 eq. (2.22)-(2.24).

Sign conventions: controller inputs are errors ``e = nominal - measured`` (``y_o - y``, ``v_o - v``)
as in the PTC structure of 000 Fig. 2.1, and the state feedback is written ``u = F x_hat`` as in
000 eq. (2.22), so the regulated plant matrix is ``A + B F_p`` (``F_p = -K`` for the textbook
``A - B K``). Pole frequencies ``f`` in Hz map to the discrete poles ``z = exp(-2 pi f T)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from stage_cell.core.discretize import tustin
from stage_cell.core.lti import Array, StateSpace

_TWO_PI = 2.0 * np.pi
# Relative singular-value threshold under which a (conditioned) observability or controllability
# matrix is treated as rank deficient.
_RANK_RTOL = 1e-10


# --------------------------------------------------------------------------------------------------
# P-PI cascade (000 Sec. 2.5.1)
# --------------------------------------------------------------------------------------------------


def position_p_lpf(kp_pos: float, lpf_hz: float) -> StateSpace:
    """Continuous position controller ``C_P(s) = kp_pos / (1 + s / (2 pi lpf_hz))`` (000 Sec. 2.5.1).

    Realization ``x' = w_l (e_pos - x)``, ``v_ref = kp_pos x``: the state is the low-pass filtered
    position error (m or rad).

    Parameters
    ----------
    kp_pos : float
        Position-loop gain in (m/s)/m (or (rad/s)/m for a rotational velocity loop).
    lpf_hz : float
        Corner frequency of the first-order low-pass filter in Hz (> 0).

    Returns
    -------
    StateSpace
        Continuous SISO system from ``"position_error"`` to ``"velocity_reference"``.
    """
    _check_positive(lpf_hz=lpf_hz)
    _check_finite(kp_pos=kp_pos)
    wl = _TWO_PI * lpf_hz
    return StateSpace(
        [[-wl]], [[wl]], [[kp_pos]], [[0.0]], None,
        ("position_error",), ("velocity_reference",), ("position_error_filtered",),
    )


def velocity_pi_lead(kv: float, integral_hz: float, lead_zero_hz: float, lead_pole_hz: float) -> StateSpace:
    """Continuous velocity controller ``C_v(s) = kv (1 + w_i / s) (1 + s / w_z) / (1 + s / w_p)``.

    000 Sec. 2.5.1: a PI controller with a phase-lead compensator, ``w_i = 2 pi integral_hz``,
    ``w_z = 2 pi lead_zero_hz``, ``w_p = 2 pi lead_pole_hz``. Realized as the PI part
    ``q = kv (w + w_i x_i)``, ``x_i' = w`` followed by the lead ``x_l' = w_p (q - x_l)``,
    ``u = r q + (1 - r) x_l`` with ``r = w_p / w_z``. With ``integral_hz == 0`` the integrator is
    left out (P + lead, one state).

    Parameters
    ----------
    kv : float
        Velocity-loop gain in N/(m/s) (or the actuator unit per velocity unit).
    integral_hz : float
        PI corner frequency in Hz (>= 0).
    lead_zero_hz, lead_pole_hz : float
        Zero and pole of the lead compensator in Hz (> 0; a phase lead for ``zero < pole``).

    Returns
    -------
    StateSpace
        Continuous SISO system from ``"velocity_error"`` (velocity error plus the velocity
        reference from the position loop) to ``"u"``.
    """
    _check_positive(lead_zero_hz=lead_zero_hz, lead_pole_hz=lead_pole_hz)
    _check_finite(kv=kv, integral_hz=integral_hz)
    if integral_hz < 0:
        raise ValueError(f"integral_hz must be >= 0, got {integral_hz}")
    wi, wz, wp = _TWO_PI * integral_hz, _TWO_PI * lead_zero_hz, _TWO_PI * lead_pole_hz
    r = wp / wz
    if integral_hz == 0:
        return StateSpace(
            [[-wp]], [[wp * kv]], [[1.0 - r]], [[r * kv]], None,
            ("velocity_error",), ("u",), ("lead_state",),
        )
    return StateSpace(
        [[0.0, 0.0], [wp * kv * wi, -wp]],
        [[1.0], [wp * kv]],
        [[r * kv * wi, 1.0 - r]],
        [[r * kv]],
        None,
        ("velocity_error",), ("u",), ("velocity_error_integral", "lead_state"),
    )


def pppi_continuous(
    kp_pos: float, lpf_hz: float, kv: float, integral_hz: float, lead_zero_hz: float, lead_pole_hz: float
) -> StateSpace:
    """Continuous P-PI cascade ``u = C_v(s) (C_P(s) e_pos + e_vel)`` (000 Sec. 2.5.1, Fig. 2.8).

    Parameters are those of :func:`position_p_lpf` and :func:`velocity_pi_lead`.

    Returns
    -------
    StateSpace
        Continuous system with inputs ``("position_error", "velocity_error")`` where
        ``e_pos = y_o - y`` and ``e_vel = v_o - v`` (nominal minus measured), output ``("u",)``.
        Use it for loop margins; :func:`pppi_controller` is the implemented discrete form.
    """
    return _pppi_cascade(
        position_p_lpf(kp_pos, lpf_hz), velocity_pi_lead(kv, integral_hz, lead_zero_hz, lead_pole_hz)
    )


def pppi_controller(
    kp_pos: float,
    lpf_hz: float,
    kv: float,
    integral_hz: float,
    lead_zero_hz: float,
    lead_pole_hz: float,
    period_s: float,
) -> StateSpace:
    """Discrete P-PI cascade ``u[k] = C_v[z] (C_P[z] e_pos[k] + e_vel[k])`` (000 Sec. 2.5.1).

    ``C_P(s)`` (:func:`position_p_lpf`) and ``C_v(s)`` (:func:`velocity_pi_lead`) are each
    discretized by Tustin (no prewarp) with ``period_s`` and then connected, as the text does
    ("The designed C_Px(s) and C_w(s) are discretized by Tustin transformation"). Because the
    bilinear map is a substitution, the result equals the Tustin map of :func:`pppi_continuous`:
    ``C[e^{j w T}] = C(j (2/T) tan(w T / 2))``.

    Parameters
    ----------
    kp_pos, lpf_hz, kv, integral_hz, lead_zero_hz, lead_pole_hz : float
        See :func:`position_p_lpf` and :func:`velocity_pi_lead`.
    period_s : float
        Controller sampling period in seconds.

    Returns
    -------
    StateSpace
        Discrete system, inputs ``("position_error", "velocity_error")`` (nominal minus measured),
        output ``("u",)``; states ``[C_P state, C_v states]``.
    """
    cp = tustin(position_p_lpf(kp_pos, lpf_hz), period_s)
    cv = tustin(velocity_pi_lead(kv, integral_hz, lead_zero_hz, lead_pole_hz), period_s)
    return _pppi_cascade(cp, cv)


def cascade(outer: StateSpace, inner: StateSpace) -> StateSpace:
    """``u = inner (outer e_outer + e_inner)``: an outer loop's output as the inner loop's reference correction.

    000 Fig. 2.8 (position around velocity) and Fig. 5.6 (position around current): one two-input system,
    inputs ``(position_error, velocity_error)`` (the outer and the inner error), output ``u``.
    """
    return _pppi_cascade(outer, inner)


def current_pi(inductance_h: float, resistance_ohm: float, bandwidth_hz: float, volts_per_unit: float,
               period_s: float) -> StateSpace:
    """The pole-zero-cancelling PI current controller of 000 Sec. 5.3.2, designed at the sampling period.

    The text designs the current loop "to be first-order system whose band frequency was 1 kHz". At 5 kHz a
    continuous design discretized by Tustin is far from that (``w_c T = 1.26 rad``: its step overshoots by
    23 % after one period), so the design is made on the sampled winding instead: the current of a pulse
    centred in the period (the PWM hold, 000 eq. (5.4), back-EMF left out),
    ``i[k+1] = a i[k] + b u[k]`` with ``a = e^{-R T/L}``, ``b = e^{-R T/(2L)} k / L``, and
    ``C(z) = K (z - a) / (z - 1)`` cancels its pole; the loop ``K b / (z - 1)`` closes at
    ``z = 1 - K b = e^{-w_c T}``: a first-order loop whose step response is ``1 - e^{-w_c t}`` at the samples.
    ``k`` is the volts per unit of the controller's output (``V_dc / T_u`` for a switching time in seconds).
    Input ``"position_error"`` (the current error, A), output ``"u"``.
    """
    _check_finite(inductance_h=inductance_h, resistance_ohm=resistance_ohm, bandwidth_hz=bandwidth_hz,
                  volts_per_unit=volts_per_unit, period_s=period_s)
    if not (inductance_h > 0 and resistance_ohm >= 0 and bandwidth_hz > 0 and volts_per_unit > 0 and period_s > 0):
        raise ValueError("need L > 0, R >= 0, a positive bandwidth, volts per unit and period")
    a = math.exp(-resistance_ohm * period_s / inductance_h)
    b = math.exp(-resistance_ohm * period_s / (2 * inductance_h)) * volts_per_unit * period_s / inductance_h
    gain = (1 - math.exp(-_TWO_PI * bandwidth_hz * period_s)) / b
    # C(z) = K + K (1 - a) / (z - 1): x[k+1] = x[k] + e[k], u = K (1 - a) x[k] + K e[k]
    return StateSpace([[1.0]], [[1.0]], [[gain * (1 - a)]], [[gain]], period_s, ("position_error",), ("u",),
                      ("current_error_sum",))


def _pppi_cascade(cp: StateSpace, cv: StateSpace) -> StateSpace:
    """``u = cv (cp e_pos + e_vel)`` as one two-input system (continuous or discrete)."""
    n1, n2 = cp.n_states, cv.n_states
    A = np.block([[cp.A, np.zeros((n1, n2))], [cv.B @ cp.C, cv.A]])
    B = np.block([[cp.B, np.zeros((n1, 1))], [cv.B @ cp.D, cv.B]])
    C = np.hstack([cv.D @ cp.C, cv.C])
    D = np.hstack([cv.D @ cp.D, cv.D])
    return StateSpace(
        A, B, C, D, cp.dt,
        ("position_error", "velocity_error"), ("u",),
        tuple(f"cp_{s}" for s in cp.state_names) + tuple(f"cv_{s}" for s in cv.state_names),
    )


# --------------------------------------------------------------------------------------------------
# PID by pole placement on the rigid model (000 Sec. 8.4.1)
# --------------------------------------------------------------------------------------------------


def pid_pole_placement(
    mass: float, viscosity: float, bandwidth_hz: float, tau_d_s: float | None = None, stiffness: float = 0.0,
) -> tuple[float, float, float, float]:
    """PID gains of 000 eq. (8.3) by pole placement on ``P_rigid(s) = 1 / (M s^2 + C s)`` (eq. 8.4).

    With ``stiffness`` K the plant is ``1 / (M s^2 + C s + K)`` (000 eq. (9.4)-(9.6): the Nano-stage
    II's table axes on their springs); K adds to the ``s^2`` and ``s`` coefficients below, so ``K_P``
    and ``K_D`` are lowered by what the spring already gives.

    000 Sec. 8.4.1 states only that ``C_PID(s) = K_P + K_I/s + K_D s/(tau_D s + 1)`` is "designed
    for the rigid model ... based on pole placement design" and gives no gain formula. The
    dissertation's pole placements use multiple (repeated) poles at the bandwidth
    (000 eq. (8.18), (8.23): ``D_c D_p + alpha = (s + w)^4``; Sec. 4.6.1 "pole placement based on
    multiple poles"), so this places the closed-loop poles at ``s = -w``, ``w = 2 pi bandwidth_hz``.
    With ``D_c(s) = s (tau_D s + 1)`` the closed-loop characteristic polynomial is

    ``M tau_D s^4 + (M + C tau_D) s^3 + (C + K tau_D + K_P tau_D + K_D) s^2 + (K + K_P + K_I tau_D) s + K_I``.

    * ``tau_d_s=None`` (default): all four poles at ``-w``. The ``s^3`` coefficient fixes the
      derivative filter, ``1/tau_D = 4 w - C/M``; this is exactly the PID-type solution of
      000 eq. (8.24) (``a_c1 = 1/tau_D = 4 w - C/(M+m)``,
      ``(K_P tau_D + K_D)/(M tau_D) = a_alpha2 = 6 w^2 - (C/M) a_c1``,
      ``(K_P + K_I tau_D)/(M tau_D) = 4 w^3``, ``K_I/(M tau_D) = w^4``).
    * ``tau_d_s=0``: ideal derivative, three poles at ``-w``: ``K_P = 3 M w^2``, ``K_I = M w^3``,
      ``K_D = 3 M w - C``.
    * ``tau_d_s > 0`` given: the ``s^3`` coefficient is then fixed, so three poles are placed at
      ``-w`` and the fourth lands at ``-p`` with ``p = 1/tau_D + C/M - 3 w`` (sum of the roots);
      ``p = w`` when ``tau_d_s`` equals the default design. ``p <= 0`` raises ``ValueError``.

    Parameters
    ----------
    mass : float
        Moving mass ``M`` (``M + m`` in eq. 8.4) in kg (> 0).
    viscosity : float
        Viscous friction ``C`` in N s/m (>= 0).
    bandwidth_hz : float
        Multiple closed-loop pole frequency in Hz (> 0).
    tau_d_s : float or None
        Derivative filter time constant in s; see above.

    Returns
    -------
    tuple of float
        ``(K_P, K_I, K_D, tau_D)`` in N/m, N/(m s), N s/m and s.
    """
    _check_positive(mass=mass, bandwidth_hz=bandwidth_hz)
    _check_finite(viscosity=viscosity, stiffness=stiffness)
    if viscosity < 0:
        raise ValueError(f"viscosity must be >= 0, got {viscosity}")
    w = _TWO_PI * bandwidth_hz
    M, C, K = float(mass), float(viscosity), float(stiffness)
    if tau_d_s is not None and tau_d_s == 0:
        return 3 * M * w**2 - K, M * w**3, 3 * M * w - C, 0.0
    if tau_d_s is None:
        if not 4 * w > C / M:
            raise ValueError(
                f"4 poles at {bandwidth_hz} Hz need 4 w > C/M = {C / M:.6g} 1/s (the rigid-model pole); "
                "raise the bandwidth"
            )
        tau = 1.0 / (4 * w - C / M)
    else:
        _check_positive(tau_d_s=tau_d_s)
        tau = float(tau_d_s)
    p = 1.0 / tau + C / M - 3 * w
    if not p > 0:
        raise ValueError(
            f"tau_d_s = {tau_d_s} s is too slow for poles at {bandwidth_hz} Hz: the fourth closed-loop "
            f"pole would be at s = {-p:.6g}; need tau_d_s < {1.0 / max(3 * w - C / M, 1e-300):.6g} s"
        )
    # target (s + w)^3 (s + p) = s^4 + c3 s^3 + c2 s^2 + c1 s + c0, matched after dividing by M tau.
    c2 = 3 * w**2 + 3 * w * p
    c1 = w**3 + 3 * w**2 * p
    c0 = w**3 * p
    ki = M * tau * c0
    kp = M * tau * c1 - ki * tau - K
    kd = M * tau * c2 - C - K * tau - kp * tau
    return kp, ki, kd, tau


def pid_continuous(kp: float, ki: float, kd: float, tau_d: float) -> StateSpace:
    """Continuous ``C_PID(s) = K_P + K_I/s + K_D s/(tau_D s + 1)`` (000 eq. (8.3)), ``tau_d > 0``.

    States: the integral of the position error and the derivative-filter state
    (``x_d' = (e - x_d)/tau_D``, derivative term ``(K_D/tau_D)(e - x_d)``).
    """
    _check_finite(kp=kp, ki=ki, kd=kd)
    _check_positive(tau_d=tau_d)
    return StateSpace(
        [[0.0, 0.0], [0.0, -1.0 / tau_d]],
        [[1.0], [1.0 / tau_d]],
        [[ki, -kd / tau_d]],
        [[kp + kd / tau_d]],
        None,
        ("position_error",), ("u",), ("position_error_integral", "derivative_filter"),
    )


def pid_controller(kp: float, ki: float, kd: float, tau_d: float, period_s: float) -> StateSpace:
    """Discrete PID of 000 eq. (8.3) by Tustin, input ``"position_error"`` (``y_o - y``), output ``"u"``.

    For ``tau_d > 0`` this is ``tustin(pid_continuous(...))``. For ``tau_d == 0`` the ideal
    derivative is mapped exactly by the same substitution,
    ``K_D s -> K_D (2/T) (z - 1)/(z + 1)``; note its pole at ``z = -1`` (a Nyquist-rate
    oscillation that is only marginally stable), so a filter ``tau_d > 0`` is preferable.
    """
    _check_finite(kp=kp, ki=ki, kd=kd, tau_d=tau_d)
    if tau_d < 0:
        raise ValueError(f"tau_d must be >= 0, got {tau_d}")
    if tau_d > 0:
        return tustin(pid_continuous(kp, ki, kd, tau_d), period_s)
    pi = tustin(
        StateSpace([[0.0]], [[1.0]], [[ki]], [[kp]], None, ("position_error",), ("u",)), period_s
    )
    g = 2.0 / period_s
    # (z - 1)/(z + 1) = 1 - 2/(z + 1): x_d[k+1] = -x_d[k] + e[k], out = K_D g (e - 2 x_d).
    return StateSpace(
        np.diag([pi.A[0, 0], -1.0]),
        [[pi.B[0, 0]], [1.0]],
        [[pi.C[0, 0], -2.0 * kd * g]],
        [[pi.D[0, 0] + kd * g]],
        period_s,
        ("position_error",), ("u",), ("position_error_integral", "derivative_state"),
    )


# --------------------------------------------------------------------------------------------------
# Pole placement helpers
# --------------------------------------------------------------------------------------------------


def discrete_poles(pole_hz: float | Sequence[float], count: int, period_s: float) -> Array:
    """``z = exp(-2 pi f T)`` for a single frequency (``count`` repeated poles) or one per state.

    Raises ``ValueError`` for a sequence whose length is not ``count`` or a frequency that is not
    positive and finite.
    """
    freqs = np.atleast_1d(np.asarray(pole_hz, dtype=float))
    if freqs.ndim != 1:
        raise ValueError(f"pole frequencies must be a number or a flat sequence, got shape {freqs.shape}")
    if freqs.size == 1:
        freqs = np.full(count, freqs[0])
    if freqs.size != count:
        raise ValueError(f"need 1 or {count} pole frequencies, got {freqs.size}")
    if not np.all(np.isfinite(freqs) & (freqs > 0)):
        raise ValueError(f"pole frequencies must be positive and finite, got {freqs.tolist()}")
    return np.exp(-_TWO_PI * freqs * period_s)


def ackermann_gain(A: ArrayLike, b: ArrayLike, poles: ArrayLike, period_s: float) -> Array:
    """Single-input state feedback ``K`` with ``eig(A - b K) = poles`` for a discrete pair.

    Ackermann's formula ``K = e_n^T [b, A b, ..., A^{n-1} b]^{-1} phi(A)`` (``control.acker``),
    which, unlike ``scipy.signal.place_poles``, places repeated poles with a single input. Applied
    directly to a fast-sampled pair it loses digits (the powers of ``A ~ I`` crowd together and the
    coefficients of ``phi`` cancel: ~1e-10 relative at ``n = 5``, ``T = 1/6000 s``), so it is applied
    to the delta-operator form ``A_delta = (A - I)/T`` with the poles ``(z - 1)/T``, scaled by the
    fastest pole and diagonally balanced. The single-input gain is unique, so these
    transformations do not change the result, only its accuracy.

    Parameters
    ----------
    A : array_like
        ``(n, n)`` discrete state matrix.
    b : array_like
        Input column, ``n`` elements (shape ``(n,)`` or ``(n, 1)``).
    poles : array_like
        ``n`` desired eigenvalues of ``A - b K`` in the ``z`` domain (e.g. from
        :func:`discrete_poles`); repeated poles and complex-conjugate pairs are allowed.
    period_s : float
        Sampling period ``T`` of the pair in seconds (> 0), used only for the conditioning.

    Returns
    -------
    ndarray
        ``K`` of shape ``(1, n)``. For an observer gain ``L`` with ``eig(A - L c) = poles`` use the
        dual pair: ``ackermann_gain(A.T, c.T, poles, T).T``.

    Raises
    ------
    ValueError
        If ``(A, b)`` is not controllable (relative singular-value threshold 1e-10 of the
        column-normalized controllability matrix of the conditioned pair).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    eye = np.eye(n)
    a_delta = (A - eye) / period_s
    deltas = (np.asarray(poles, dtype=complex).reshape(-1) - 1.0) / period_s
    scale = float(np.max(np.abs(deltas)))
    if scale == 0.0:
        scale = float(np.linalg.norm(a_delta)) or 1.0
    a_t = a_delta / scale
    d_t = deltas / scale
    from scipy.linalg import matrix_balance  # at use: see core.discretize

    _, (s, _) = matrix_balance(a_t, permute=False, separate=True)
    a_h = (a_t * s[None, :]) / s[:, None]          # S^-1 A S, S = diag(s)
    b_h = (np.asarray(b, float).reshape(n) / period_s / scale) / s
    beta = float(np.linalg.norm(b_h))
    if beta == 0.0:
        raise ValueError("the pair (A, b) is not controllable: b = 0")
    b_h = b_h / beta
    ctrb = controllability_matrix(a_h, b_h)
    norms = np.linalg.norm(ctrb, axis=0)
    sv = np.linalg.svd(ctrb / np.where(norms > 0, norms, 1.0), compute_uv=False)
    if sv[-1] <= _RANK_RTOL * sv[0]:
        raise ValueError("the pair (A, b) is not controllable")
    # Ackermann's formula: K = e_n^T ctrb^-1 phi(A), phi the desired characteristic polynomial
    p = np.real(np.poly(d_t))
    phi = p[n] * np.linalg.matrix_power(a_h, 0)
    for i in range(1, n + 1):
        phi = phi + p[n - i] * np.linalg.matrix_power(a_h, i)
    k_h = np.linalg.solve(ctrb, phi)[-1, :]
    # undo: b_h scaled by 1/beta, b by 1/(T scale), coordinates by S.
    return (k_h / beta / s)[None, :]


def controllability_matrix(A: Array, b: Array) -> Array:
    """``[b, A b, ..., A^(n-1) b]`` for a single input ``b`` (each column from the previous one).

    Built here rather than with python-control, whose import (matplotlib) costs seconds in every
    node process that designs a gain.
    """
    n = A.shape[0]
    columns = np.zeros((n, n))
    columns[:, 0] = np.asarray(b, dtype=float).reshape(n)
    for k in range(1, n):
        columns[:, k] = A.dot(columns[:, k - 1])
    return columns


def _place(A: Array, B: Array, poles: Array, period_s: float, what: str) -> Array:
    """``K`` with ``eig(A - B K) = poles``; Ackermann for one input, ``place_poles`` otherwise."""
    if B.shape[1] == 1:
        try:
            return ackermann_gain(A, B, poles, period_s)
        except ValueError as exc:
            raise ValueError(f"{what} is not controllable; the poles cannot be placed") from exc
    try:
        from scipy.signal import place_poles  # here, not at import: scipy.signal costs 0.5 s per node process

        return place_poles(A, B, poles).gain_matrix
    except ValueError as exc:
        raise ValueError(f"{what}: pole placement failed ({exc}); give distinct poles") from exc


def _check_discrete(plant: StateSpace) -> float:
    if plant.dt is None:
        raise ValueError("plant_discrete must be a discrete (ZOH) model with dt set")
    return float(plant.dt)


def regulator_gain(plant_discrete: StateSpace, regulator_pole_hz: float | Sequence[float]) -> Array:
    """State feedback ``F_p`` (``u = F_p x``) with ``eig(A + B F_p)`` at ``exp(-2 pi f T)`` (000 eq. (2.22)).

    One frequency places all ``n`` poles there (Ackermann, single input); a sequence gives one
    pole per state. With several inputs ``scipy.signal.place_poles`` is used (distinct poles).

    Returns
    -------
    ndarray
        ``F_p`` of shape ``(m, n)``.
    """
    T = _check_discrete(plant_discrete)
    poles = discrete_poles(regulator_pole_hz, plant_discrete.n_states, T)
    names = ", ".join(plant_discrete.input_names)
    return -_place(plant_discrete.A, plant_discrete.B, poles, T, f"(A, B) from input(s) {names}")


# --------------------------------------------------------------------------------------------------
# Disturbance observer (000 Sec. 2.5.5) and observer + regulator (000 Sec. 2.9)
# --------------------------------------------------------------------------------------------------


@dataclass
class DisturbanceObserver:
    """Full-order observer of the plant augmented with a step input disturbance, 000 eq. (2.18)-(2.20).

    ``x_e = [x; d]``, ``x_e[k+1] = A_f x_e[k] + b_f u[k]``, ``y[k] = c_f x_e[k]`` (eq. 2.18) and

    ``x_hat[k+1] = (A_f - H_f c_f) x_hat[k] + b_f u[k] + H_f y[k]`` (eq. 2.19),

    where ``u`` is the input actually applied by the controller (after subtracting ``d_hat``, if
    used as in 000 Fig. 2.13) and the plant sees ``u + d`` on input ``disturbance_input``. Build
    with :func:`disturbance_observer`.

    Attributes
    ----------
    A_f, b_f, c_f, H_f : ndarray
        Augmented model and observer gain, shapes ``(n+1, n+1)``, ``(n+1, m)``, ``(1, n+1)``, ``(n+1, 1)``.
    period_s : float
        Sampling period ``T_u``.
    measured_output : str
        Name of the plant output used as ``y``.
    disturbance_input : int
        Index of the plant input the disturbance enters like.
    state_names : tuple of str
        Plant state names followed by ``"d"``.
    """

    A_f: Array
    b_f: Array
    c_f: Array
    H_f: Array
    period_s: float
    measured_output: str
    disturbance_input: int = 0
    state_names: tuple[str, ...] = ()
    x_hat: Array = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.x_hat = np.zeros(self.A_f.shape[0])

    def observer_matrices(self) -> tuple[Array, Array, Array, Array]:
        """``(A_f, b_f, c_f, H_f)`` of 000 eq. (2.18)-(2.19) (copies)."""
        return self.A_f.copy(), self.b_f.copy(), self.c_f.copy(), self.H_f.copy()

    def error_dynamics(self) -> Array:
        """``A_f - H_f c_f``: the error ``x_e - x_hat`` evolves as ``err[k+1] = (A_f - H_f c_f) err[k]``."""
        return self.A_f - self.H_f @ self.c_f

    def observer_system(self) -> StateSpace:
        """Eq. (2.19) as a discrete system, inputs ``[u..., y]``, outputs ``x_hat`` (``x_hat[k]``)."""
        m = self.b_f.shape[1]
        return StateSpace(
            self.error_dynamics(),
            np.hstack([self.b_f, self.H_f]),
            np.eye(self.A_f.shape[0]),
            np.zeros((self.A_f.shape[0], m + 1)),
            self.period_s,
            tuple(f"u{i}" for i in range(m)) + (self.measured_output,),
            tuple(f"{s}_hat" for s in self.state_names),
            self.state_names,
        )

    def step(self, u: float | ArrayLike, y: float) -> Array:
        """Advance eq. (2.19) with the applied input ``u[k]`` and measurement ``y[k]``.

        Returns
        -------
        ndarray
            ``x_hat[k]`` (eq. 2.20), the estimate held before this update (it depends on ``y`` up
            to ``k-1`` only, so ``d_hat[k]`` can be subtracted from ``u[k]`` in the same sample).
        """
        u_vec = np.atleast_1d(np.asarray(u, dtype=float))
        if u_vec.shape != (self.b_f.shape[1],):
            raise ValueError(f"u must have {self.b_f.shape[1]} element(s), got shape {u_vec.shape}")
        current = self.x_hat.copy()
        self.x_hat = self.error_dynamics() @ current + self.b_f @ u_vec + self.H_f[:, 0] * float(y)
        return current

    @property
    def disturbance_estimate(self) -> float:
        """``d_hat[k]`` of the estimate currently held (the one :meth:`step` returns next)."""
        return float(self.x_hat[-1])

    @property
    def state_estimate(self) -> Array:
        """Plant part ``x_hat_p[k]`` of the estimate currently held."""
        return self.x_hat[:-1].copy()

    def reset(self, x_hat0: ArrayLike | None = None) -> None:
        """Set the estimate to zero (or to ``x_hat0``, length ``n+1``)."""
        n = self.A_f.shape[0]
        self.x_hat = np.zeros(n) if x_hat0 is None else np.array(x_hat0, dtype=float).reshape(n)


def _augmented_model(
    plant: StateSpace, measured_output: str, disturbance_input: int
) -> tuple[Array, Array, Array]:
    n, m = plant.n_states, plant.n_inputs
    if not 0 <= disturbance_input < m:
        raise ValueError(f"disturbance_input {disturbance_input} out of range for {m} plant input(s)")
    row = plant.output_index(measured_output)
    if np.any(plant.D[row] != 0):
        raise ValueError(
            f"output {measured_output!r} has a direct feedthrough; eq. (2.18) needs y = c x (D = 0)"
        )
    A_f = np.zeros((n + 1, n + 1))
    A_f[:n, :n] = plant.A
    A_f[:n, n] = plant.B[:, disturbance_input]
    A_f[n, n] = 1.0
    b_f = np.vstack([plant.B, np.zeros((1, m))])
    c_f = np.hstack([plant.C[row], [0.0]])[None, :]
    return A_f, b_f, c_f


def disturbance_observer(
    plant_discrete: StateSpace,
    measured_output: str,
    pole_hz: float | Sequence[float],
    disturbance_input: int = 0,
) -> DisturbanceObserver:
    """Design the disturbance observer of 000 eq. (2.18)-(2.20).

    Parameters
    ----------
    plant_discrete : StateSpace
        ZOH plant at ``T_u`` in its physical states (e.g. ``[omega, theta, v_x, P_x]``).
    measured_output : str
        Plant output used as ``y`` (must be strictly proper).
    pole_hz : float or sequence of float
        Observer pole frequencies; one value puts all ``n+1`` eigenvalues of ``A_f - H_f c_f`` at
        ``exp(-2 pi f T_u)`` (000 uses 100 Hz), a sequence of ``n+1`` values gives one each.
        The single-output gain is unique and computed by Ackermann's formula on the dual pair.
    disturbance_input : int
        Plant input the step disturbance ``d`` enters like (``B_d = B[:, disturbance_input]``).

    Raises
    ------
    ValueError
        If ``(A_f, c_f)`` is not observable from ``measured_output`` (e.g. a position from a
        velocity), or on bad arguments.
    """
    T = _check_discrete(plant_discrete)
    A_f, b_f, c_f = _augmented_model(plant_discrete, measured_output, disturbance_input)
    poles = discrete_poles(pole_hz, A_f.shape[0], T)
    try:
        H_t = ackermann_gain(A_f.T, c_f.T, poles, T)
    except ValueError as exc:
        raise ValueError(
            f"the augmented pair (A_f, c_f) is not observable from output {measured_output!r} "
            f"(disturbance on input {plant_discrete.input_names[disturbance_input]!r}); "
            "measure an output that sees every state and the disturbance (e.g. a position)"
        ) from exc
    return DisturbanceObserver(
        A_f, b_f, c_f, H_t.T, T, measured_output, disturbance_input,
        tuple(plant_discrete.state_names) + ("d",),
    )


def observer_regulator(
    plant_discrete: StateSpace,
    measured_output: str,
    observer_pole_hz: float | Sequence[float],
    regulator_pole_hz: float | Sequence[float],
    disturbance_input: int = 0,
) -> StateSpace:
    """Observer-based feedback controller ``C2[z]`` of 000 eq. (2.22)-(2.24).

    The regulator ``u[k] = F x_hat_e[k] = F_p x_hat_p[k] + F_d d_hat[k]`` (eq. 2.22) uses
    ``F_p`` from :func:`regulator_gain` (``eig(A + B F_p)`` at ``exp(-2 pi f_reg T)``) and
    ``F_d = -1`` on the disturbance channel, which cancels the estimated input disturbance
    (000 Sec. 2.5.5: "estimated disturbance d_hat is subtracted from input u"). The observer is
    :func:`disturbance_observer`. Combining eq. (2.19) and (2.22) with ``y`` replaced by the
    deviation ``y - y_o = -e`` gives eq. (2.24):

    ``x_c[k+1] = (A_f - H_f c_f + b_f F) x_c[k] - H_f e[k]``, ``u[k] = F x_c[k]``.

    With ``u = C2 e``, ``e = y_o - y`` the closed loop (separation principle) has the eigenvalues
    ``eig(A + B F_p)`` and ``eig(A_f - H_f c_f)``, plus the uncontrollable disturbance mode
    ``z = 1`` when the plant model includes ``d`` as a state.

    Parameters
    ----------
    plant_discrete, measured_output, disturbance_input
        As in :func:`disturbance_observer`.
    observer_pole_hz : float or sequence of float
        ``n+1`` observer poles (or one repeated).
    regulator_pole_hz : float or sequence of float
        ``n`` regulator poles (or one repeated).

    Returns
    -------
    StateSpace
        Discrete ``C2[z]``, input ``("position_error",)``, output ``("u",)`` (or the plant's input
        names if it has several inputs), ``n+1`` states ``x_hat_e``.
    """
    dob = disturbance_observer(plant_discrete, measured_output, observer_pole_hz, disturbance_input)
    A_f, b_f, c_f, H_f = dob.observer_matrices()
    F_p = regulator_gain(plant_discrete, regulator_pole_hz)
    m = plant_discrete.n_inputs
    F_d = np.zeros((m, 1))
    F_d[disturbance_input, 0] = -1.0
    F = np.hstack([F_p, F_d])
    outputs = ("u",) if m == 1 else tuple(plant_discrete.input_names)
    return StateSpace(
        A_f - H_f @ c_f + b_f @ F,
        -H_f,
        F,
        np.zeros((m, 1)),
        dob.period_s,
        ("position_error",),
        outputs,
        tuple(f"{s}_hat" for s in dob.state_names),
    )


# --------------------------------------------------------------------------------------------------
# argument checks
# --------------------------------------------------------------------------------------------------


def _check_finite(**values: float) -> None:
    for name, value in values.items():
        if not np.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")


def _check_positive(**values: float) -> None:
    for name, value in values.items():
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be positive and finite, got {value!r}")
