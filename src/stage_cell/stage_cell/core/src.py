"""Self resonance cancellation (SRC) with two position sensors (000 Ch. 8).

Two designs for a two-inertia plant whose controlled output (the table ``X_2``, the load
``theta_L``) sits behind a resonance:

* **SISO** (000 Sec. 8.4.1): ``C_X2(s) = C_PID(s) C_notch(s)`` (eq. (8.6)) -- the PID of eq. (8.3)
  by pole placement on the rigid model eq. (8.4) (:func:`stage_cell.core.feedback.pid_pole_placement`,
  four poles at the bandwidth) times the notch of eq. (8.5) on the primary resonance.
* **SIMO** (000 Sec. 8.4.2, generalized in Sec. 8.7.2): ``C(s) = [C_X2(s), C_X1(s)]`` (eq. (8.7))
  with ``C_X2 = a alpha(s)/D_c(s)``, ``C_X1 = b alpha(s)/D_c(s)`` (eq. (8.20), (8.39)). The constants
  ``a, b`` make the weighted numerator ``a N_p1 + b N_p2`` equal the resonance polynomial ``D_r``
  (eq. (8.19), (8.38)), so the loop ``C P = alpha / (D_c D_p)`` (eq. (8.16), (8.35)) no longer
  contains the resonance: eq. (8.22) ``a = m L / l, b = M + m - a`` for the Nano-stage, eq. (8.40)
  ``a = J_L / J_M, b = 1`` for the motor/load two-inertia system. ``D_c`` and ``alpha`` place
  ``D_c D_p + alpha = (s + w)^4`` (eq. (8.23)-(8.24), (8.41)-(8.42)). A first-order high-pass filter
  on the auxiliary (carriage) channel removes the offset between the two sensors (end of Sec. 8.4.2).

Both controllers take errors ``e = reference - measured`` and give the force/torque ``u``; their
discrete forms are Tustin maps (000 Sec. 8.5: "feedback controllers were discretized by Tustin
transformation"), the notch prewarped at its centre frequency so that its zeros stay on the
resonance.

The loop is broken at the plant input: ``L = C P`` with the closed loop ``u = -L u``
(:func:`siso_loop`, :func:`simo_loop`); its margins come from :mod:`stage_cell.core.margins`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from stage_cell.core.discretize import tustin
from stage_cell.core.feedback import pid_continuous, pid_pole_placement
from stage_cell.core.lti import StateSpace, series
from stage_cell.core.models import GRAVITY_M_S2

_TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------------------------------
# plants
# --------------------------------------------------------------------------------------------------


def motor_load_two_inertia(J_M_kg_m2: float, J_L_kg_m2: float, K_N_m_per_rad: float) -> StateSpace:
    """General two-inertia system of 000 Sec. 8.7.1 (Fig. 8.14-8.15, eq. (8.25)-(8.26), Table 8.3).

    Motor inertia ``J_M`` driven by the torque ``T_M``, load inertia ``J_L``, shaft stiffness ``K``,
    no damping (as in eq. (8.25)-(8.26)):
    ``J_M theta_M'' = T_M - K (theta_M - theta_L)``, ``J_L theta_L'' = K (theta_M - theta_L)``.

    States ``[theta_M, theta_L, omega_M, omega_L]``; input ``T_M_Nm``; outputs ``theta_M``,
    ``theta_L`` [rad].
    """
    for name, value in (("J_M", J_M_kg_m2), ("J_L", J_L_kg_m2), ("K", K_N_m_per_rad)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be positive, got {value}")
    JM, JL, K = J_M_kg_m2, J_L_kg_m2, K_N_m_per_rad
    A = np.array([
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [-K / JM, K / JM, 0.0, 0.0],
        [K / JL, -K / JL, 0.0, 0.0],
    ])
    B = np.array([[0.0], [0.0], [1.0 / JM], [0.0]])
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    return StateSpace(
        A, B, C, np.zeros((2, 1)), None, ("T_M_Nm",), ("theta_M", "theta_L"),
        ("theta_M", "theta_L", "omega_M", "omega_L"),
    )


def primary_resonance_hz(plant: StateSpace) -> float:
    """Natural frequency ``|p| / 2 pi`` of the slowest complex pole pair of ``plant`` (continuous)."""
    if plant.dt is not None:
        raise ValueError("primary_resonance_hz needs a continuous plant")
    poles = np.linalg.eigvals(plant.A)
    complex_poles = [p for p in poles if p.imag > 1e-9 * max(1.0, abs(p))]
    if not complex_poles:
        raise ValueError("the plant has no complex (resonant) poles")
    return float(min(abs(p) for p in complex_poles) / _TWO_PI)


# --------------------------------------------------------------------------------------------------
# SISO: PID x notch (000 Sec. 8.4.1)
# --------------------------------------------------------------------------------------------------


def notch_filter(frequency_hz: float, zeta: float, depth: float) -> StateSpace:
    """Notch of 000 eq. (8.5): ``(s^2 + 2 d zeta w_N s + w_N^2) / (s^2 + 2 zeta w_N s + w_N^2)``.

    The printed numerator reads ``d^2 zeta w_N s`` (garbled); the standard form with the depth
    ``d = |C_notch(j w_N)|`` (``0 <= d < 1``) is used. ``depth = 0`` puts the zeros on the
    imaginary axis (exact cancellation of an undamped resonance).

    Returns
    -------
    StateSpace
        Continuous SISO filter, input ``"u_pid"``, output ``"u"``.
    """
    if not (frequency_hz > 0 and zeta > 0 and 0 <= depth < 1):
        raise ValueError(f"notch needs frequency > 0, zeta > 0, 0 <= depth < 1; got {frequency_hz}, {zeta}, {depth}")
    w = _TWO_PI * frequency_hz
    # (s^2 + 2 d z w s + w^2)/(s^2 + 2 z w s + w^2) = 1 + (2 (d - 1) z w s)/(s^2 + 2 z w s + w^2)
    A = np.array([[0.0, 1.0], [-(w**2), -2 * zeta * w]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[0.0, 2 * (depth - 1) * zeta * w]])
    return StateSpace(A, B, C, [[1.0]], None, ("u_pid",), ("u",), ("notch_x1", "notch_x2"))


@dataclass(frozen=True)
class SisoSrcDesign:
    """``C_X2(s) = C_PID(s) C_notch(s)`` of 000 eq. (8.6).

    Attributes
    ----------
    kp, ki, kd, tau_d : float
        PID gains of eq. (8.3) (N/m, N/(m s), N s/m, s).
    bandwidth_hz : float
        Multiple closed-loop pole of the rigid-model design.
    notch_hz, notch_zeta, notch_depth : float
        Notch of eq. (8.5).
    """

    kp: float
    ki: float
    kd: float
    tau_d: float
    bandwidth_hz: float
    notch_hz: float
    notch_zeta: float
    notch_depth: float

    def continuous(self) -> StateSpace:
        """Continuous controller, input ``"position_error"``, output ``"u"``."""
        pid = pid_continuous(self.kp, self.ki, self.kd, self.tau_d)
        return series(pid, notch_filter(self.notch_hz, self.notch_zeta, self.notch_depth))

    def discrete(self, period_s: float) -> StateSpace:
        """Tustin PID times the Tustin notch prewarped at ``notch_hz`` (000 Sec. 8.5)."""
        pid = tustin(pid_continuous(self.kp, self.ki, self.kd, self.tau_d), period_s)
        notch = tustin(notch_filter(self.notch_hz, self.notch_zeta, self.notch_depth), period_s, self.notch_hz)
        return series(pid, notch)


def siso_design(
    mass: float, viscosity: float, bandwidth_hz: float, notch_hz: float, notch_zeta: float, notch_depth: float
) -> SisoSrcDesign:
    """PID by pole placement on ``1/(mass s^2 + viscosity s)`` (eq. (8.4)) times the notch (eq. (8.5))."""
    kp, ki, kd, tau = pid_pole_placement(mass, viscosity, bandwidth_hz)
    notch_filter(notch_hz, notch_zeta, notch_depth)  # validates
    return SisoSrcDesign(kp, ki, kd, tau, bandwidth_hz, notch_hz, notch_zeta, notch_depth)


# --------------------------------------------------------------------------------------------------
# SIMO: self resonance cancellation (000 Sec. 8.4.2, 8.7.2)
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SimoSrcDesign:
    """``C(s) = alpha(s)/D_c(s) [a, b H(s)]`` (000 eq. (8.7), (8.9), (8.20), (8.39)).

    ``D_c(s) = s^2 + a_c1 s``, ``alpha(s) = a_alpha2 s^2 + a_alpha1 s + a_alpha0`` with
    ``mu (s^2 + c s) D_c(s) + alpha(s) = mu (s + w)^4`` (eq. (8.23)-(8.24): ``mu = 1``; eq. (8.41)-(8.42):
    ``mu = J_M``, ``c = 0``), ``H(s) = s / (s + w_h)`` the high-pass filter on the auxiliary channel
    (``H = 1`` without it).

    Attributes
    ----------
    a, b : float
        Weights of the controlled (``X_2``, ``theta_L``) and auxiliary (``X_1``, ``theta_M``) errors.
    mu, c : float
        The weighted plant ``a P_2 + b P_1`` is ``1/(mu (s^2 + c s))`` up to the cancellation error.
    bandwidth_hz : float
        ``w = 2 pi bandwidth_hz``, the quadruple closed-loop pole.
    a_c1, a_alpha2, a_alpha1, a_alpha0 : float
        Coefficients of eq. (8.24) / (8.42).
    hpf_hz : float or None
        Corner of the high-pass filter on the auxiliary channel.
    """

    a: float
    b: float
    mu: float
    c: float
    bandwidth_hz: float
    a_c1: float
    a_alpha2: float
    a_alpha1: float
    a_alpha0: float
    hpf_hz: float | None

    def _pid_part(self) -> StateSpace:
        """``alpha(s)/D_c(s) = alpha(s) / (s (s + a_c1))`` as a PID with filtered derivative."""
        # alpha/(s(s+a)) = K_I/s + (K_P + K_D s/(tau s + 1)) with tau = 1/a_c1, from partial fractions
        a = self.a_c1
        tau = 1.0 / a
        ki = self.a_alpha0 / a
        # alpha(s)/(s (s + a)) = ki/s + r/(s + a) + a_alpha2, with r = alpha(-a)/(-a)
        r = (self.a_alpha2 * a**2 - self.a_alpha1 * a + self.a_alpha0) / (-a)
        # K_P + K_D s/(tau s + 1) = K_P + K_D/tau - (K_D/tau) a/(s + a)... match: a_alpha2 + r/(s + a)
        kd_over_tau = -r / a
        kp = self.a_alpha2 - kd_over_tau
        kd = kd_over_tau * tau
        return pid_continuous(kp, ki, kd, tau)

    def continuous(self) -> StateSpace:
        """Continuous controller: inputs ``("error_controlled", "error_auxiliary")``, output ``"u"``."""
        return self._assemble(self._pid_part(), self._hpf(), None)

    def discrete(self, period_s: float) -> StateSpace:
        """Tustin controller (each part mapped by Tustin, 000 Sec. 8.5), same signals as :meth:`continuous`."""
        hpf = self._hpf()
        return self._assemble(
            tustin(self._pid_part(), period_s), None if hpf is None else tustin(hpf, period_s), period_s
        )

    def _hpf(self) -> StateSpace | None:
        if self.hpf_hz is None:
            return None
        wh = _TWO_PI * self.hpf_hz
        # s/(s + wh) = 1 - wh/(s + wh)
        return StateSpace([[-wh]], [[1.0]], [[-wh]], [[1.0]], None, ("e1",), ("e1_hp",), ("hpf",))

    def _assemble(self, pid: StateSpace, hpf: StateSpace | None, dt: float | None) -> StateSpace:
        # u = pid(a e_2 + b hpf(e_1)); states [hpf, pid]
        if hpf is None:
            weights = np.array([[self.a, self.b]])
            return StateSpace(
                pid.A, pid.B @ weights, pid.C, pid.D @ weights, dt,
                ("error_controlled", "error_auxiliary"), ("u",), pid.state_names,
            )
        mix = StateSpace(
            hpf.A, np.hstack([np.zeros((1, 1)), hpf.B]), self.b * hpf.C, [[self.a, self.b * hpf.D[0, 0]]],
            dt, state_names=("hpf",),
        )
        out = series(mix, pid)
        return StateSpace(
            out.A, out.B, out.C, out.D, dt, ("error_controlled", "error_auxiliary"), ("u",), out.state_names,
        )

    def target_characteristic(self) -> np.ndarray:
        """``mu (s + w)^4``, the closed-loop polynomial of the weighted rigid loop (descending powers)."""
        w = _TWO_PI * self.bandwidth_hz
        return self.mu * np.poly([-w] * 4).real


def simo_design(
    a: float, b: float, rigid_mass: float, rigid_viscosity: float, bandwidth_hz: float, hpf_hz: float | None = None
) -> SimoSrcDesign:
    """The PID-type SRC controller of 000 eq. (8.23)-(8.24) / (8.41)-(8.42).

    Parameters
    ----------
    a, b : float
        Weights from eq. (8.22) (:func:`nano_stage_weights`) or eq. (8.40) (:func:`two_inertia_weights`).
    rigid_mass, rigid_viscosity : float
        Rigid model ``1/(rigid_mass s^2 + rigid_viscosity s)`` of each output (eq. (8.4): ``M + m``,
        ``C``; Sec. 8.7: ``J_M + J_L``, 0). Then ``a P_2 + b P_1 = 1/(mu (s^2 + c s))`` with
        ``mu = rigid_mass / (a + b)``, ``c = rigid_viscosity / rigid_mass``.
    bandwidth_hz : float
        Quadruple closed-loop pole ``w = 2 pi bandwidth_hz``.
    hpf_hz : float or None
        High-pass filter corner on the auxiliary channel (000 Sec. 8.5: 1 Hz).
    """
    if not (bandwidth_hz > 0 and rigid_mass > 0 and rigid_viscosity >= 0 and a + b > 0):
        raise ValueError("simo_design needs bandwidth > 0, rigid_mass > 0, rigid_viscosity >= 0 and a + b > 0")
    if hpf_hz is not None and not hpf_hz > 0:
        raise ValueError(f"hpf_hz must be positive or None, got {hpf_hz}")
    w = _TWO_PI * bandwidth_hz
    mu = rigid_mass / (a + b)
    c = rigid_viscosity / rigid_mass
    a_c1 = 4 * w - c                       # eq. (8.24)
    if not a_c1 > 0:
        raise ValueError(f"bandwidth {bandwidth_hz} Hz is below the rigid-model pole c/(8 pi) = {c / 8 / math.pi} Hz")
    a_alpha2 = mu * (6 * w**2 - c * a_c1)  # eq. (8.24) (mu = 1) / (8.42) (mu = J_M, c = 0)
    a_alpha1 = mu * 4 * w**3
    a_alpha0 = mu * w**4
    return SimoSrcDesign(a, b, mu, c, bandwidth_hz, a_c1, a_alpha2, a_alpha1, a_alpha0, hpf_hz)


def nano_stage_weights(M_kg: float, m_kg: float, L_m: float, l_m: float) -> tuple[float, float]:
    """``(a, b) = (m L / l, M + m - a)`` of 000 eq. (8.22) (the term ``m^2 L^2 C/(M+m)`` of eq. (8.21) ignored)."""
    a = m_kg * L_m / l_m
    return a, M_kg + m_kg - a


def two_inertia_weights(J_M_kg_m2: float, J_L_kg_m2: float) -> tuple[float, float]:
    """``(a, b) = (J_L / J_M, 1)`` of 000 eq. (8.40)."""
    return J_L_kg_m2 / J_M_kg_m2, 1.0


def nano_stage_simo_design(parameters: Mapping[str, float], bandwidth_hz: float, hpf_hz: float | None) -> SimoSrcDesign:
    """SRC controller of 000 Sec. 8.4.2 from the ``two_inertia_stage`` parameters (Table 8.1 names)."""
    a, b = nano_stage_weights(parameters["M_kg"], parameters["m_kg"], parameters["L_m"], parameters["l_m"])
    return simo_design(
        a, b, parameters["M_kg"] + parameters["m_kg"], parameters["C_N_s_per_m"], bandwidth_hz, hpf_hz
    )


def nano_stage_resonance_polynomials(parameters: Mapping[str, float]) -> dict[str, np.ndarray]:
    """``N_p1, N_p2, D_p, D_r`` of 000 eq. (8.11) and the full denominator (descending powers).

    Eq. (8.12) holds exactly: ``den = D_p D_r - (m L C/(M+m))^2 s^2``. With the weights of eq. (8.22)
    (which drop ``m^2 L^2 C/(M+m)`` from eq. (8.21)) ``a N_p1 + b N_p2 = D_r - (m^2 L^2 C/(M+m)) s``
    and ``den = D_p (a N_p1 + b N_p2) + (m^2 L^2 C/(M+m)) s^3``: the weighted loop is ``1/D_p`` only
    up to that term, so the SIMO margins depend (slightly) on ``J`` and ``k_theta`` of the real plant.
    """
    M, m, J = parameters["M_kg"], parameters["m_kg"], parameters["J_kg_m2"]
    C, kt, mu = parameters["C_N_s_per_m"], parameters["k_theta_N_m_per_rad"], parameters["mu_theta_N_m_s_per_rad"]
    L, h = parameters["L_m"], parameters["l_m"]  # h: the text's l, height of the table encoder
    g = parameters.get("g_m_s2", GRAVITY_M_S2)
    Mt = M + m
    a4 = M * m * L**2 + M * J + m * J
    a3 = M * mu + m * mu + (m * L**2 + J) * C
    a2 = M * kt + m * kt - M * m * g * L - m**2 * g * L + mu * C
    a1 = (kt - m * g * L) * C
    return {
        "N_p1": np.array([m * L**2 + J - m * L * h, mu, kt - m * g * L]),
        "N_p2": np.array([m * L**2 + J, mu, kt - m * g * L]),
        "D_p": np.array([1.0, C / Mt, 0.0]),
        "D_r": np.array([a4, a3 - a4 * C / Mt, a1 * Mt / C]) if C > 0 else np.array([a4, a3, np.nan]),
        "den": np.array([a4, a3, a2, a1, 0.0]),
    }


# --------------------------------------------------------------------------------------------------
# loops broken at the plant input
# --------------------------------------------------------------------------------------------------


def siso_loop(controller: StateSpace, plant: StateSpace, output: str) -> StateSpace:
    """``L = C P_output`` (controller input = error = -output), loop broken at the plant input."""
    return series(plant.select_outputs([output]), controller)


def simo_loop(controller: StateSpace, plant: StateSpace, outputs: Sequence[str]) -> StateSpace:
    """``L = C(s) [P_controlled; P_auxiliary]`` (000 eq. (8.15)), loop broken at the plant input."""
    if controller.n_inputs != len(outputs):
        raise ValueError(f"controller has {controller.n_inputs} inputs for outputs {list(outputs)}")
    return series(plant.select_outputs(list(outputs)), controller)


# --------------------------------------------------------------------------------------------------
# plants known to the SRC design, and the loops of one case
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SrcPlant:
    """What the SRC designs need from a plant: the model, its rigid model and the weights ``(a, b)``."""

    system: StateSpace
    rigid_mass: float
    rigid_viscosity: float
    weights: tuple[float, float]


def src_plant(model: str, parameters: Mapping[str, float]) -> SrcPlant:
    """``two_inertia_stage`` (000 Sec. 8.3, eq. (8.4), (8.22)) or ``motor_load_two_inertia`` (Sec. 8.7, eq. (8.40))."""
    from stage_cell.core.models import two_inertia_stage

    if model == "two_inertia_stage":
        system = two_inertia_stage(**parameters).system
        rigid = (parameters["M_kg"] + parameters["m_kg"], parameters["C_N_s_per_m"])
        weights = nano_stage_weights(parameters["M_kg"], parameters["m_kg"], parameters["L_m"], parameters["l_m"])
    elif model == "motor_load_two_inertia":
        system = motor_load_two_inertia(**parameters)
        rigid = (parameters["J_M_kg_m2"] + parameters["J_L_kg_m2"], 0.0)
        weights = two_inertia_weights(parameters["J_M_kg_m2"], parameters["J_L_kg_m2"])
    else:
        raise ValueError(f"unknown SRC plant model {model!r}; known: two_inertia_stage, motor_load_two_inertia")
    return SrcPlant(system, rigid[0], rigid[1], weights)


def case_loops(
    model: str,
    design_parameters: Mapping[str, float],
    real_parameters: Mapping[str, float],
    siso: Mapping[str, object],
    simo: Mapping[str, object],
    period_s: float,
) -> tuple[dict[str, StateSpace], dict[str, object]]:
    """Controllers designed on ``design_parameters``, loops closed on ``real_parameters``.

    ``siso`` has ``output, bandwidth_hz, notch_zeta, notch_depth`` (the notch sits on the primary
    resonance of the design model); ``simo`` has ``output, auxiliary_output, bandwidth_hz, hpf_hz``
    and optionally ``compare_hpf_hz`` (an extra SIMO loop with that HPF, key ``"simo_hpf"``).

    Returns
    -------
    (loops, designs)
        ``loops``: ``"siso"``, ``"simo"`` (continuous, without the dead time), ``"siso_sampled"``,
        ``"simo_sampled"`` (Tustin controllers times the ZOH plant at ``period_s``), and the
        ``"simo_hpf"`` pair when asked; ``designs``: the :class:`SisoSrcDesign` and :class:`SimoSrcDesign`.
    """
    from stage_cell.core.discretize import zoh

    design = src_plant(model, design_parameters)
    real = src_plant(model, real_parameters)
    real_d = zoh(real.system, period_s)
    siso_design_ = siso_design(
        design.rigid_mass, design.rigid_viscosity, float(siso["bandwidth_hz"]), primary_resonance_hz(design.system),
        float(siso["notch_zeta"]), float(siso["notch_depth"]),
    )
    a, b = design.weights
    simo_design_ = simo_design(
        a, b, design.rigid_mass, design.rigid_viscosity, float(simo["bandwidth_hz"]), simo.get("hpf_hz"),
    )
    outputs = [str(simo["output"]), str(simo["auxiliary_output"])]
    loops = {
        "siso": siso_loop(siso_design_.continuous(), real.system, str(siso["output"])),
        "simo": simo_loop(simo_design_.continuous(), real.system, outputs),
        "siso_sampled": siso_loop(siso_design_.discrete(period_s), real_d, str(siso["output"])),
        "simo_sampled": simo_loop(simo_design_.discrete(period_s), real_d, outputs),
    }
    designs: dict[str, object] = {"siso": siso_design_, "simo": simo_design_}
    if simo.get("compare_hpf_hz") is not None:
        with_hpf = simo_design(
            a, b, design.rigid_mass, design.rigid_viscosity, float(simo["bandwidth_hz"]), float(simo["compare_hpf_hz"])
        )
        loops["simo_hpf"] = simo_loop(with_hpf.continuous(), real.system, outputs)
        loops["simo_hpf_sampled"] = simo_loop(with_hpf.discrete(period_s), real_d, outputs)
        designs["simo_hpf"] = with_hpf
    return loops, designs


__all__ = [
    "SimoSrcDesign",
    "SisoSrcDesign",
    "SrcPlant",
    "case_loops",
    "motor_load_two_inertia",
    "nano_stage_resonance_polynomials",
    "nano_stage_simo_design",
    "nano_stage_weights",
    "notch_filter",
    "primary_resonance_hz",
    "siso_design",
    "siso_loop",
    "simo_design",
    "simo_loop",
    "src_plant",
    "two_inertia_weights",
]
