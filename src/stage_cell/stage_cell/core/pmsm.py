"""The PMSM drive of 000 Ch. 6: its q-axis models, the cascade's PIs and the single-rate current feedforward.

Table 6.1, and how its units were read (the printed ones do not all fit the equations):

- L = 130 mH, R = 5.15 Ohm, J = 4.0e-4 kg m^2 as printed;
- B = 3.0e-3 printed "kg/(m s)": in J dw/dt = K_t i - B w it is a viscous torque per speed, N m s/rad;
- K_t = 0.44 printed "mN m/A": Sec. 6.4.4 says K_t = 2 K_e and K_e = 0.22 V s/rad, so K_t is 0.44 N m/A
  (0.44 mN m/A would make the motor 500 times weaker than its own back-EMF says);
- K_e = 0.22 V s/rad as printed.

The q axis (000 Fig. 6.2): ``L di/dt = V - R i - K_e w``, ``J dw/dt = K_t i - B w``, ``dtheta/dt = w``. From the
voltage, the current is eq. (6.4) (relative degree one: a ZOH model has a stable zero and a single-rate inverse,
eq. (6.5)-(6.7)); the speed is eq. (6.8) (relative degree two: the ZOH model's zero is next to -1, about -0.998
at 140 us, and a single-rate inverse rings at the Nyquist frequency; the multirate PTC of eq. (6.12)-(6.14) is
:class:`stage_cell.core.feedforward.MultirateVSPTC` on :func:`speed_path` with :func:`current_path` as its
extra output, which gives u_o and i_o).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stage_cell.core.discretize import zoh
from stage_cell.core.feedforward import (  # noqa: F401 - the single-rate inverse is the current loop's (Sec. 6.3.2)
    SinglerateInverseError,
    SisoPath,
    canonical_realization,
    sampled_zeros,
    singlerate_inverse,
)
from stage_cell.core.lti import StateSpace

_TWO_PI = 2.0 * math.pi

#: the drive's input and outputs (the plant ``pmsm_drive``): q voltage [V], q current [A], speed, encoder angle
VOLTAGE, CURRENT, SPEED, ANGLE = "v_q_V", "i_q_A", "omega_rad_per_s", "theta_rad"


@dataclass(frozen=True)
class PmsmParameters:
    """The q-axis parameters of 000 Table 6.1 in SI units (module docstring: how each printed unit was read)."""

    L_H: float = 0.130
    R_ohm: float = 5.15
    J_kg_m2: float = 4.0e-4
    B_N_m_s_per_rad: float = 3.0e-3
    K_t_N_m_per_A: float = 0.44
    K_e_V_s_per_rad: float = 0.22

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"PMSM parameter {name} must be a positive finite number, got {value!r}")

    def scaled(self, **factors: float) -> PmsmParameters:
        """These parameters with some multiplied (``K_t=1.5``); ``K_t`` also scales ``K_e`` (K_t = 2 K_e,
        000 Sec. 6.4.4), as the text varies them. Keys: ``L``, ``R``, ``J``, ``B``, ``K_t``."""
        names = {"L": "L_H", "R": "R_ohm", "J": "J_kg_m2", "B": "B_N_m_s_per_rad", "K_t": "K_t_N_m_per_A"}
        unknown = sorted(set(factors) - set(names))
        if unknown:
            raise ValueError(f"no PMSM parameter {unknown}; the parameters are {', '.join(names)}")
        values = dict(vars(self))
        for key, factor in factors.items():
            values[names[key]] *= factor
            if key == "K_t":
                values["K_e_V_s_per_rad"] *= factor
        return PmsmParameters(**values)


def denominator(p: PmsmParameters) -> np.ndarray:
    """``L J s^2 + (R J + L B) s + R B + K_t K_e`` of eq. (6.4) and (6.8) (descending powers)."""
    return np.array([p.L_H * p.J_kg_m2, p.R_ohm * p.J_kg_m2 + p.L_H * p.B_N_m_s_per_rad,
                     p.R_ohm * p.B_N_m_s_per_rad + p.K_t_N_m_per_A * p.K_e_V_s_per_rad])


def current_path(p: PmsmParameters) -> SisoPath:
    """Eq. (6.4): ``i/V = (J s + B) / (L J s^2 + (R J + L B) s + R B + K_t K_e)``, with the back-EMF."""
    return SisoPath(CURRENT, VOLTAGE, np.array([p.J_kg_m2, p.B_N_m_s_per_rad]), denominator(p))


def speed_path(p: PmsmParameters) -> SisoPath:
    """Eq. (6.8): ``w/V = K_t / (L J s^2 + (R J + L B) s + R B + K_t K_e)``."""
    return SisoPath(SPEED, VOLTAGE, np.array([p.K_t_N_m_per_A]), denominator(p))


def drive_model(p: PmsmParameters, angle: bool = True) -> StateSpace:
    """The q axis and the shaft (000 Fig. 6.2): states ``[i, w, theta]`` (``angle=False``: ``[i, w]``, the
    model of eq. (6.4) and (6.8)), input ``v_q_V``, outputs the states."""
    A = np.array([[-p.R_ohm / p.L_H, -p.K_e_V_s_per_rad / p.L_H, 0.0],
                  [p.K_t_N_m_per_A / p.J_kg_m2, -p.B_N_m_s_per_rad / p.J_kg_m2, 0.0],
                  [0.0, 1.0, 0.0]])
    B = np.array([[1.0 / p.L_H], [0.0], [0.0]])
    names = (CURRENT, SPEED, ANGLE)
    n = 3 if angle else 2
    return StateSpace(A[:n, :n], B[:n], np.eye(n), np.zeros((n, 1)), None, (VOLTAGE,), names[:n], names[:n])


def zoh_transfer_function(path: SisoPath, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The ZOH model ``P[z] = num(z)/den(z)`` of ``path`` at ``period_s`` (descending powers, ``den`` monic)."""
    discrete = zoh(canonical_realization(path, ())[0], period_s)
    den = np.poly(discrete.A)
    # det(zI - A + B C) = det(zI - A) (1 + C (zI - A)^-1 B): the difference of the two is P[z]'s numerator
    # (D = 0); the leading terms cancel, to rounding
    num = np.poly(discrete.A - discrete.B @ discrete.C) - den
    first = np.nonzero(np.abs(num) > 1e-12 * np.max(np.abs(den)))[0]
    return (num[first[0]:] if first.size else np.zeros(1)), den


def current_pi(p: PmsmParameters, bandwidth_hz: float, period_s: float) -> StateSpace:
    """Eq. (6.2), ``C_i2(s) = (L s + R) / (tau_i s)`` with ``tau_i = 1 / (2 pi f_i)``, by Tustin at ``period_s``.

    Without the back-EMF (eq. (6.1)) the continuous loop is eq. (6.3), ``1 / (tau_i s + 1)``; the back-EMF is
    decoupled by adding ``K_e w`` to the voltage (Sec. 6.3.1, done by the caller). Input ``current_error``
    (A), output ``V``.
    """
    if not (math.isfinite(bandwidth_hz) and bandwidth_hz > 0 and math.isfinite(period_s) and period_s > 0):
        raise ValueError("need a positive bandwidth and period")
    return _pi_tustin(*current_pi_gains(p, bandwidth_hz), period_s, "current_error", VOLTAGE)


def current_pi_gains(p: PmsmParameters, bandwidth_hz: float) -> tuple[float, float]:
    """``(K_p, K_i)`` of eq. (6.2): ``(L s + R) / (tau_i s) = w_i L + w_i R / s``, ``w_i = 2 pi f_i``."""
    w = _TWO_PI * bandwidth_hz
    return w * p.L_H, w * p.R_ohm


#: the speed PIs of the cascade: eq. (6.10) (cancelling the mechanical pole) and eq. (6.18)-(6.19) (placed)
SPEED_PIS = ("cancelling", "placed")


def speed_pi_gains(p: PmsmParameters, bandwidth_hz: float, speed_pi: str = "cancelling",
                   damping: float = 1.0) -> tuple[float, float]:
    """``(K_p, K_i)`` of a speed PI, from the current reference's point of view (eq. (6.9)).

    ``"cancelling"``, eq. (6.10): ``(J s + B) / (K_t tau_w s)`` cancels the mechanical pole, so the speed loop is eq.
    (6.11), ``1 / (tau_w s + 1)``. ``"placed"``, eq. (6.18)-(6.20): ``K_p = (2 zeta w_cl J - B) / K_t``,
    ``K_i = J w_cl^2 / K_t``, the loop's poles those of ``s^2 + 2 zeta w_cl s + w_cl^2`` (zeta = 1 in the text).
    """
    if speed_pi not in SPEED_PIS:
        raise ValueError(f"speed_pi must be one of {SPEED_PIS}, got {speed_pi!r}")
    w = _TWO_PI * bandwidth_hz
    if speed_pi == "cancelling":
        return w * p.J_kg_m2 / p.K_t_N_m_per_A, w * p.B_N_m_s_per_rad / p.K_t_N_m_per_A
    return (2 * damping * w * p.J_kg_m2 - p.B_N_m_s_per_rad) / p.K_t_N_m_per_A, p.J_kg_m2 * w * w / p.K_t_N_m_per_A


def speed_pi_cancelling(p: PmsmParameters, bandwidth_hz: float, period_s: float) -> StateSpace:
    """Eq. (6.10) (:func:`speed_pi_gains`) by Tustin at ``period_s``; input ``speed_error``, output ``i_ref``."""
    return _pi_tustin(*speed_pi_gains(p, bandwidth_hz, "cancelling"), period_s, "speed_error", "i_ref")


def speed_pi_placed(p: PmsmParameters, bandwidth_hz: float, period_s: float, damping: float = 1.0) -> StateSpace:
    """Eq. (6.18)-(6.20) (:func:`speed_pi_gains`) by Tustin at ``period_s``; input ``speed_error``, output ``i_ref``."""
    return _pi_tustin(*speed_pi_gains(p, bandwidth_hz, "placed", damping), period_s, "speed_error", "i_ref")


def _pi_tustin(kp: float, ki: float, period_s: float, input_name: str, output_name: str) -> StateSpace:
    """``kp + ki / s`` by Tustin: ``x[k+1] = x[k] + e[k]``, ``u = ki T x[k] + (kp + ki T / 2) e[k]``, written so
    that its transfer function is ``kp + ki (T/2) (z + 1)/(z - 1)``."""
    return StateSpace([[1.0]], [[1.0]], [[ki * period_s]], [[kp + ki * period_s / 2]], period_s,
                      (input_name,), (output_name,), (f"{input_name}_sum",))


def cascade_controller(p: PmsmParameters, current_hz: float, period_s: float, speed_hz: float | None = None,
                       speed_pi: str = "cancelling", damping: float = 1.0, decoupling: bool = True,
                       encoder: bool = False, delay_samples: int = 0) -> StateSpace:
    """The speed-current cascade of 000 Fig. 6.5 as one discrete controller from its errors to the voltage.

    ``v = C_i2[z] ((i_o + C_w2[z] e_w) - i) - K_e e_w``: the current PI of eq. (6.2) (:func:`current_pi`), around
    it the speed PI (``speed_hz``; eq. (6.10) or, ``speed_pi="placed"``, eq. (6.18)-(6.19) with ``damping``; None:
    the current loop alone, Sec. 6.3), and with ``decoupling`` the back-EMF decoupling of Sec. 6.3.1, ``K_e w``
    added to the voltage: against the feedforward's nominal speed, ``K_e (w - w_o) = -K_e e_w``, since ``u_o``
    already holds ``K_e w_o`` (eq. (6.4) has the back-EMF); with no nominal speed it is ``K_e w`` itself.

    Inputs (each ``nominal - measured``, a side missing from the loop's signals taken as 0):

    - ``current_error`` ``i_o - i``;
    - ``speed_error`` ``w_o - w`` (a speed measured directly), or with ``encoder`` (000 Sec. 6.4.3: "the real
      speed by difference between two positions", "two samples delay") ``nominal_speed`` ``w_o`` and
      ``angle_error`` ``-theta``: the speed is ``(theta[k-1] - theta[k-3]) / (2 T)``, the difference of two
      encoder positions two samples apart read a sample late, centred two samples back, and it is compared with
      the nominal speed two samples late, ``w_o[k-2]`` (the text delays the target and w_o by two samples).

    ``delay_samples`` 1: the computation delay, the feedback's voltage of sample k applied at k + 1 (the
    feedforward, known ahead, is not delayed). Output ``v_q_V``.
    """
    if delay_samples not in (0, 1):
        raise ValueError(f"the computation delay is 0 or 1 sample, got {delay_samples}")
    T = float(period_s)
    update: dict[str, dict[str, float]] = {}  # each state's next value, a linear form in states and inputs
    inputs = ["current_error"]
    speed_error: dict[str, float] = {}
    if encoder:
        inputs += ["nominal_speed", "angle_error"]
        update.update({"nominal_speed_1": {"nominal_speed": 1.0}, "nominal_speed_2": {"nominal_speed_1": 1.0},
                       "angle_1": {"angle_error": 1.0}, "angle_2": {"angle_1": 1.0}, "angle_3": {"angle_2": 1.0}})
        speed_error = {"nominal_speed_2": 1.0, "angle_1": 1.0 / (2 * T), "angle_3": -1.0 / (2 * T)}
    elif speed_hz is not None or decoupling:
        inputs.append("speed_error")
        speed_error = {"speed_error": 1.0}
    current_error = {"current_error": 1.0}
    if speed_hz is not None:
        pi = _pi_tustin(*speed_pi_gains(p, speed_hz, speed_pi, damping), T, "speed_error", "i_ref")
        update["speed_error_sum"] = _sum({"speed_error_sum": 1.0}, speed_error)
        current_error = _sum(current_error, _scaled(speed_error, pi.D[0, 0]), {"speed_error_sum": pi.C[0, 0]})
    ci = current_pi(p, current_hz, T)
    update["current_error_sum"] = _sum({"current_error_sum": 1.0}, current_error)
    voltage = _sum(_scaled(current_error, ci.D[0, 0]), {"current_error_sum": ci.C[0, 0]})
    if decoupling:
        voltage = _sum(voltage, _scaled(speed_error, -p.K_e_V_s_per_rad))
    if delay_samples:
        update["voltage_1"] = voltage
        voltage = {"voltage_1": 1.0}
    states = list(update)

    def row(form: dict[str, float], names: list[str]) -> list[float]:
        return [form.get(name, 0.0) for name in names]

    A = np.array([row(update[s], states) for s in states])
    B = np.array([row(update[s], inputs) for s in states])
    return StateSpace(A, B, [row(voltage, states)], [row(voltage, inputs)], T, tuple(inputs), (VOLTAGE,),
                      tuple(states))


def _sum(*forms: dict[str, float]) -> dict[str, float]:
    out: dict[str, float] = {}
    for form in forms:
        for name, c in form.items():
            out[name] = out.get(name, 0.0) + c
    return out


def _scaled(form: dict[str, float], factor: float) -> dict[str, float]:
    return {name: factor * c for name, c in form.items()}


def current_loop_poles(p: PmsmParameters, bandwidth_hz: float, period_s: float, delay_samples: int = 0,
                       back_emf: bool = False) -> np.ndarray:
    """The closed-loop poles of the current PI (:func:`current_pi`) on the ZOH current model, with a computation
    delay of ``delay_samples`` (0 or 1: the voltage of sample k is applied at k + 1).

    ``back_emf=False`` is the design model, eq. (6.1); ``True`` the current of eq. (6.4) (the speed's back-EMF,
    not decoupled). The loop is stable when every pole is inside the unit circle.
    """
    if delay_samples not in (0, 1):
        raise ValueError(f"delay_samples must be 0 or 1, got {delay_samples}")
    path = current_path(p) if back_emf else SisoPath(CURRENT, VOLTAGE, np.array([1.0]), np.array([p.L_H, p.R_ohm]))
    num, den = zoh_transfer_function(path, period_s)
    c = current_pi(p, bandwidth_hz, period_s)
    # C(z) = (d z + (c - d)) / (z - 1) for x[k+1] = x[k] + e, u = c x + d e
    cn = np.array([c.D[0, 0], c.C[0, 0] - c.D[0, 0]])
    cd = np.array([1.0, -1.0])
    delay = np.array([1.0] + [0.0] * delay_samples)
    characteristic = np.polyadd(np.polymul(np.polymul(cd, den), delay), np.polymul(cn, num))
    return np.roots(characteristic)


# --------------------------------------------------------------------------------------------------
# 000 Sec. 6.4.5: the robustness of the proposed system, in continuous time (Fig. 6.8)


@dataclass(frozen=True)
class SpeedLoopAnalysis:
    """Fig. 6.8's transfer functions (python-control ``TransferFunction``) for a true and a nominal drive.

    ``tracking``: eq. (6.15), ``w/r`` (1 on the nominal drive: perfect tracking); ``from_current``: eq. (6.17)
    ``w / Delta i_0``; ``from_voltage``: ``w / Delta u_0`` with the numerator ``P_wi P_iu`` (the text prints the
    denominator there, which would make it 1); ``speed_loop``: the speed loop opened at the speed PI's output,
    ``C_w P_wi P_iu C_i / (1 + P_iu C_i)``, whose margins Fig. 6.12-6.13 show.
    """

    tracking: object
    from_current: object
    from_voltage: object
    speed_loop: object


def speed_loop_analysis(true: PmsmParameters, nominal: PmsmParameters, current_hz: float, speed_hz: float,
                        speed_pi: str = "cancelling", damping: float = 1.0,
                        feedforward: PmsmParameters | None = None) -> SpeedLoopAnalysis:
    """Fig. 6.8 with the controllers designed on ``nominal`` and the plant ``true``: ``P_iu`` eq. (6.4), ``P_wi``
    eq. (6.9), ``C_i`` eq. (6.2), ``C_w`` eq. (6.10) (``speed_pi="cancelling"``) or eq. (6.18)-(6.19)
    (``"placed"``), and the inverses of the feedforward, designed on ``feedforward`` (default ``nominal``; Sec.
    6.4.4 varies only these, "while the feedback controllers were not changed")."""
    import control

    s = control.tf("s")

    def paths(p: PmsmParameters) -> tuple[object, object]:
        p_iu = control.tf([p.J_kg_m2, p.B_N_m_s_per_rad], list(denominator(p)))
        p_wi = control.tf([p.K_t_N_m_per_A], [p.J_kg_m2, p.B_N_m_s_per_rad])
        return p_iu, p_wi

    p_iu, p_wi = paths(true)
    n_iu, n_wi = paths(nominal if feedforward is None else feedforward)
    kp_i, ki_i = current_pi_gains(nominal, current_hz)
    kp_w, ki_w = speed_pi_gains(nominal, speed_hz, speed_pi, damping)
    c_i, c_w = kp_i + ki_i / s, kp_w + ki_w / s
    inv_wi, inv_iu = 1 / n_wi, 1 / n_iu
    den = p_wi * p_iu * c_i * c_w + p_iu * c_i + 1

    def reduced(tf: object) -> object:
        return control.minreal(tf, verbose=False)

    return SpeedLoopAnalysis(
        tracking=reduced(p_wi * p_iu * (c_i * c_w + c_i * inv_wi + inv_wi * inv_iu) / den),
        from_current=reduced(p_wi * p_iu * c_i / den),
        from_voltage=reduced(p_wi * p_iu / den),
        speed_loop=reduced(c_w * p_wi * p_iu * c_i / (1 + p_iu * c_i)),
    )


def response_figures(tf: object, frequencies_hz: np.ndarray) -> dict[str, float]:
    """``|tf|`` at 1 Hz, its peak over ``frequencies_hz`` and the peak's frequency (Fig. 6.10's numbers)."""
    magnitude = np.abs(tf(1j * _TWO_PI * np.asarray(frequencies_hz)))
    peak = int(np.argmax(magnitude))
    return {"at_1_hz": float(abs(tf(1j * _TWO_PI))), "peak": float(magnitude[peak]),
            "peak_hz": float(frequencies_hz[peak])}


def loop_margins(loop: object) -> dict[str, float]:
    """Gain margin (dB, ``inf`` when the phase never crosses -180 deg) and phase margin (deg) of an open loop."""
    import control

    gm, pm, _, _ = control.margin(loop)
    return {"gain_margin_db": float(20 * math.log10(gm)) if math.isfinite(gm) else math.inf,
            "phase_margin_deg": float(pm)}


def feedforward_input_variations(true: PmsmParameters, nominal: PmsmParameters,
                                 frequencies_hz: np.ndarray) -> dict[str, np.ndarray]:
    """Eq. (6.16) per unit of reference, ``|Delta i_0 / r|`` and ``|Delta u_0 / r|`` (Fig. 6.9).

    ``P_wi^-1 = (J s + B) / K_t`` and ``P_wi^-1 P_iu^-1 = (L J s^2 + (R J + L B) s + R B + K_t K_e) / K_t``:
    the part of the feedforward's current and voltage that the true drive does not need.
    """
    s = 1j * _TWO_PI * np.asarray(frequencies_hz, dtype=float)

    def inverses(p: PmsmParameters) -> tuple[np.ndarray, np.ndarray]:
        return (p.J_kg_m2 * s + p.B_N_m_s_per_rad) / p.K_t_N_m_per_A, np.polyval(denominator(p), s) / p.K_t_N_m_per_A

    current_true, voltage_true = inverses(true)
    current_nominal, voltage_nominal = inverses(nominal)
    return {"current": np.abs(current_true - current_nominal), "voltage": np.abs(voltage_true - voltage_nominal)}


def cubic_speed_profile(final_rad_per_s: float, rise_s: float, duration_s: float,
                        period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """A third-order speed reference (Sec. 6.4.3), the cells' ``point_to_point`` of order 3 from rest to
    ``final_rad_per_s`` in ``rise_s``, then held: its times and values every ``period_s``."""
    from stage_cell.core.trajectory import point_to_point

    t = np.arange(0.0, duration_s + period_s / 2, period_s)
    return t, point_to_point(0.0, final_rad_per_s, rise_s, 3).evaluate(t)


#: The feedforward parameters Sec. 6.4.4 varies (K_t with K_e: K_t = 2 K_e).
FEEDFORWARD_PARAMETERS = ("K_t", "J", "L", "B", "R")


def feedforward_sensitivity(p: PmsmParameters, current_hz: float, speed_hz: float, factors: tuple[float, ...],
                            times_s: np.ndarray, reference: np.ndarray) -> dict[str, list[float]]:
    """Sec. 6.4.4 (Fig. 6.7) in the continuous analysis: for each parameter of :data:`FEEDFORWARD_PARAMETERS`,
    the largest speed error on ``reference`` with the feedforward designed on that parameter times each of
    ``factors``, the plant and the feedback (eq. (6.2), (6.10)) nominal."""
    return {key: [tracking_error(speed_loop_analysis(p, p, current_hz, speed_hz,
                                                     feedforward=p.scaled(**{key: f})).tracking, times_s, reference)
                  for f in factors] for key in FEEDFORWARD_PARAMETERS}


def tracking_error(tracking: object, times_s: np.ndarray, reference: np.ndarray) -> float:
    """The largest ``|r - w|`` of the continuous tracking response (eq. (6.15)) to ``reference`` (Fig. 6.11)."""
    import control

    response = control.forced_response(tracking, times_s, reference)
    return float(np.max(np.abs(reference - np.asarray(response.outputs).ravel())))
