"""Continuous-time plant models of the stages, from their equations of motion.

Each builder takes the physical parameters (SI units, names with their unit) and
returns a :class:`~stage_cell.core.lti.StateSpace` with named inputs, outputs and
states in physical coordinates, plus the transfer-function coefficients the
seeds print, so that tests can check one against the other.

- :func:`step_stage`: ball-screw two-inertia X axis, 000 Sec. 2.4.1, eq. (2.5)-(2.6).
- :func:`two_inertia_stage`: carriage + table on a rotational spring, the gantry
  model of 000 Fig. 2.6, eq. (2.7)-(2.8), which is also the Nano-stage in the
  two-inertia mode of 000 Sec. 8.3.2, eq. (8.1)-(8.2) (same figure, Fig. 8.2).
- :func:`xthy_stage`: translation x / pitching theta_y fine stage, 002 eq. (17)-(19).
- :func:`single_mass_stage`: mass with viscosity, the Table 7.1 stage of 000 Ch. 7, eq. (7.20).
- :func:`scan_stage_6dof`: 6-DOF large-scale scan stage of 003 Sec. 2.1/2.3 (Fig. 2, 4), rigid body
  per axis, weak geometric coupling and collocated flexible modes; :func:`siso_channel` restricts
  a model to one input (the x-axis loop simulated by the offline engine).
- :func:`aflv_scan_stage`: the scan stage of 000 Ch. 4, a rigid scan axis x and three AF/LV attitude
  axes (pitch, roll, height), each ``P_LV P_AF`` (eq. (4.1)-(4.4)), disturbed at the output through
  ``G_d(s)`` by the scan thrust (Fig. 4.2).
- :func:`nano_stage2`: the 4-DOF Nano-stage II of 000 Sec. 9.3 at actuator and sensor level: x and
  theta_y coupled by 002's equations of motion, z and theta_x, twin linear motors and four VCMs.
- :func:`nano_stage_pwm`: the rigid Nano-stage of 000 Ch. 5 on its three-phase inverter, dq model with
  the switching times as inputs and the primary resonance G_vib (eq. (5.7)-(5.12)).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stage_cell.core.lti import StateSpace

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class PlantModel:
    """A continuous model plus the seeds' polynomial coefficients for each SISO path.

    ``transfer_functions[(output, input)] = (numerator, denominator)`` in
    descending powers of ``s``, as printed in the seed (after this module's
    corrections, which the builder docstrings state).
    """

    system: StateSpace
    transfer_functions: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]
    tracked_outputs: tuple[str, ...]
    #: Low-order SISO design models per (output, input) that ignore the coupling
    #: (002's "G_2", used by its conventional methods 1 and 2).
    diagonal_models: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    #: a design model in a controller's axes: the :class:`~stage_cell.core.transforms.CoordinateTransform`
    #: from them to the plant's actuators and sensors (None: the plant's own inputs and outputs)
    transform: Any = None
    #: a resonance / anti-resonance factor of the tracked output that the diagonal models leave out (000 eq.
    #: (5.12): G_vib's numerator and denominator), for a vibration suppression filter (None: none)
    resonance: tuple[tuple[float, ...], tuple[float, ...]] | None = None


def step_stage(
    M_px_kg: float,
    SP_m_per_rev: float,
    J_ms_kg_m2: float,
    C_ms_N_m_s_per_rad: float,
    K_n_N_per_m: float,
    C_n_N_s_per_m: float,
    BE: float,
) -> PlantModel:
    """Ball-screw two-inertia model of the step stage X axis (000 Sec. 2.4.1).

    The motor-screw inertia ``J_ms`` (viscosity ``C_ms``) turns by ``theta``; the
    screw advances the nut by ``rho theta`` with ``rho = SP/(2 pi)``; the nut
    (stiffness ``K_n``, viscosity ``C_n``) drives the table ``M_px``. The nut force
    ``F = K_n (rho theta - P_x) + C_n (rho omega - v_x)`` reacts on the motor as the
    torque ``BE rho F``. These equations of motion give exactly the coefficients
    of eq. (2.5)-(2.6) (multiplied through by ``(2 pi)^2``), which tests check.

    States ``[omega, theta, v_x, P_x]`` (the order of eq. (2.20)); input motor
    torque ``T`` [N m]; outputs ``P_x`` [m], ``omega`` [rad/s], ``theta`` [rad].
    """
    rho = SP_m_per_rev / (2 * math.pi)
    kappa = BE * rho
    J, M = J_ms_kg_m2, M_px_kg
    A = np.array(
        [
            [-(C_ms_N_m_s_per_rad + kappa * C_n_N_s_per_m * rho) / J, -kappa * K_n_N_per_m * rho / J,
             kappa * C_n_N_s_per_m / J, kappa * K_n_N_per_m / J],
            [1.0, 0.0, 0.0, 0.0],
            [C_n_N_s_per_m * rho / M, K_n_N_per_m * rho / M, -C_n_N_s_per_m / M, -K_n_N_per_m / M],
            [0.0, 0.0, 1.0, 0.0],
        ]
    )
    B = np.array([[1.0 / J], [0.0], [0.0], [0.0]])
    C = np.array([[0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    system = StateSpace(
        A, B, C, np.zeros((3, 1)),
        input_names=("T_Nm",), output_names=("P_x", "omega", "theta"),
        state_names=("omega", "theta", "v_x", "P_x"),
    )
    tp = (2 * math.pi) ** 2
    Cms, Kn, Cn, SP = C_ms_N_m_s_per_rad, K_n_N_per_m, C_n_N_s_per_m, SP_m_per_rev
    a4 = tp * J * M
    a3 = tp * (J * Cn + M * Cms) + BE * SP**2 * M * Cn
    a2 = tp * (J * Kn + Cms * Cn) + BE * SP**2 * M * Kn
    a1 = tp * Cms * Kn
    den = np.array([a4, a3, a2, a1, 0.0])
    tfs = {
        ("P_x", "T_Nm"): (np.array([2 * math.pi * SP * Cn, 2 * math.pi * SP * Kn]), den),
        ("omega", "T_Nm"): (np.array([tp * M, tp * Cn, tp * Kn, 0.0]), den),
    }
    return PlantModel(system, tfs, ("P_x",))


def two_inertia_stage(
    M_kg: float,
    m_kg: float,
    J_kg_m2: float,
    C_N_s_per_m: float,
    k_theta_N_m_per_rad: float,
    mu_theta_N_m_s_per_rad: float,
    L_m: float,
    l_m: float,
    g_m_s2: float = GRAVITY_M_S2,
) -> PlantModel:
    """Carriage + table two-inertia model (000 Fig. 2.6 / Fig. 8.2, eq. (2.7)-(2.8), (8.1)-(8.2)).

    The carriage ``M`` (position ``X_1``, viscosity ``C``) is driven by the force
    ``f``; the table ``m`` (inertia ``J`` about its centre of gravity at height
    ``L`` above the pivot) tilts by ``theta`` against the rotational spring
    ``k_theta`` (damping ``mu_theta``) and gravity. With small angles the mass
    matrix is ``[[M + m, m L], [m L, m L^2 + J]]``, the stiffness
    ``diag(0, k_theta - m g L)``, and the table position measured at height ``l``
    is ``X_2 = X_1 + l theta``. This gives exactly the coefficients of eq. (2.8)
    and (8.2) (``b_12 = m L^2 + J``, ``b_22 = m L^2 + J - m L l``).

    States ``[X_1, theta, V_1, omega_theta]``; input ``f_N``; outputs ``X_1``,
    ``X_2`` [m], ``V_1``, ``V_2`` [m/s].
    """
    M, m, J, L, g = M_kg, m_kg, J_kg_m2, L_m, g_m_s2
    h = l_m  # height of the table encoder above the pivot (the text's l)
    mass = np.array([[M + m, m * L], [m * L, m * L**2 + J]])
    damping = np.diag([C_N_s_per_m, mu_theta_N_m_s_per_rad])
    stiffness = np.diag([0.0, k_theta_N_m_per_rad - m * g * L])
    force = np.array([[1.0], [0.0]])
    A, B = _second_order_to_state_space(mass, damping, stiffness, force)
    C = np.array(
        [[1.0, 0.0, 0.0, 0.0], [1.0, h, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 1.0, h]]
    )
    system = StateSpace(
        A, B, C, np.zeros((4, 1)), input_names=("f_N",), output_names=("X1", "X2", "V1", "V2"),
        state_names=("X1", "theta", "V1", "omega_theta"),
    )
    kt, mu, Cv = k_theta_N_m_per_rad, mu_theta_N_m_s_per_rad, C_N_s_per_m
    a4 = M * m * L**2 + M * J + m * J
    a3 = M * mu + m * mu + (m * L**2 + J) * Cv
    a2 = M * kt + m * kt - M * m * g * L - m**2 * g * L + mu * Cv
    a1 = (kt - m * g * L) * Cv
    den = np.array([a4, a3, a2, a1, 0.0])
    tfs = {
        ("X1", "f_N"): (np.array([m * L**2 + J, mu, kt - m * g * L]), den),
        ("X2", "f_N"): (np.array([m * L**2 + J - m * L * h, mu, kt - m * g * L]), den),
        ("V1", "f_N"): (np.array([m * L**2 + J, mu, kt - m * g * L, 0.0]), den),
        ("V2", "f_N"): (np.array([m * L**2 + J - m * L * h, mu, kt - m * g * L, 0.0]), den),
    }
    return PlantModel(system, tfs, ("X2",))


def xthy_stage(
    M_x1_kg: float,
    C_x1_N_s_per_m: float,
    K_x1_N_per_m: float,
    M_x2_kg: float,
    J_theta_y_kg_m2: float,
    C_theta_y_N_m_s_per_rad: float,
    K_theta_y_N_m_per_rad: float,
    L_m_m: float,
    L_g2_m: float,
    L_fx_m: float,
    g_m_s2: float = GRAVITY_M_S2,
    g12_error: float = 0.0,
) -> PlantModel:
    """Translation x / pitching theta_y of the fine stage (002 eq. (17)-(19), Table 1).

    Equations of motion (17)-(18) in ``q = [x_g1, theta_y]`` with the measured
    position ``x_m = x_g1 + L_m theta_y`` (eq. (19), which the text does not print;
    this form reproduces the printed g_12, g_21, g_22 and D(s) exactly).
    State ``[x_m, x_m', theta_y, theta_y']``, inputs ``[f_x, tau_y]``, outputs
    ``[x_m, theta_y]`` as in eq. (27)-(28).

    The printed eq. (20) for g_11 lacks ``K_theta_y`` in its constant term: the
    equations of motion give ``K_theta_y + L_fx L_m K_x1 - L_g2 M_x2 g``. This
    module follows the equations of motion; ``transfer_functions`` holds the
    corrected g_11 (and ``printed_g11_numerator`` the printed one).

    ``g12_error`` (a truth model's, 002 Sec. 4.3: "the modeling error of g_12 may worse the tracking
    error of x_m"): the system's g_12 = x_m / tau_y (eq. (21)) is ``1 + g12_error`` times the printed
    one and g_11, g_21, g_22 stay exact. No parameter of eq. (17)-(19) can do that (with D(s), g_21 and
    g_22 fitted, as 002 Sec. 4.1 did, only L_m is left, and it moves x_m by Delta L_m theta_y), so a
    second copy of the dynamics, driven by tau_y alone, adds ``g12_error`` times its x_m to x_m
    (8 states; the transfer functions stay the printed ones: the design model never has this term).
    """
    M1, M2, J, L, Lm, Lfx, g = (
        M_x1_kg, M_x2_kg, J_theta_y_kg_m2, L_g2_m, L_m_m, L_fx_m, g_m_s2,
    )
    Cx, Kx, Ct, Kt = C_x1_N_s_per_m, K_x1_N_per_m, C_theta_y_N_m_s_per_rad, K_theta_y_N_m_per_rad
    mass = np.array([[M1 + M2, M2 * L], [M2 * L, M2 * L**2 + J]])
    damping = np.diag([Cx, Ct])
    stiffness = np.diag([Kx, Kt - M2 * L * g])
    forcing = np.array([[1.0, 0.0], [Lfx, 1.0]])
    # q = T p with p = [x_m, theta_y]: x_g1 = x_m - L_m theta_y.
    T = np.array([[1.0, -Lm], [0.0, 1.0]])
    A_q, B_q = _second_order_to_state_space(mass @ T, damping @ T, stiffness @ T, forcing)
    # _second_order_to_state_space returns states [p, p'] = [x_m, theta, x_m', theta'];
    # reorder to [x_m, x_m', theta, theta'] (002 eq. (27)).
    order = [0, 2, 1, 3]
    A = A_q[np.ix_(order, order)]
    B = B_q[order]
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    system = StateSpace(
        A, B, C, np.zeros((2, 2)), input_names=("f_x_N", "tau_y_Nm"),
        output_names=("x_m", "theta_y"), state_names=("x_m", "v_x_m", "theta_y", "omega_theta_y"),
    )
    den = np.array([
        (M1 + M2) * J + M1 * M2 * L**2,
        (M1 + M2) * Ct + (J + M2 * L**2) * Cx,
        (J + M2 * L**2) * Kx + (M1 + M2) * (Kt - M2 * L * g) + Ct * Cx,
        Ct * Kx + Cx * (Kt - L * M2 * g),
        Kx * (Kt - L * M2 * g),
    ])
    g11 = np.array([
        J + Lfx * Lm * M1 - (Lfx - L) * (L - Lm) * M2, Ct + Lfx * Lm * Cx, Kt + Lfx * Lm * Kx - L * M2 * g,
    ])
    tfs = {
        ("x_m", "f_x_N"): (g11, den),
        ("x_m", "tau_y_Nm"): (np.array([Lm * M1 + (Lm - L) * M2, Lm * Cx, Lm * Kx]), den),
        ("theta_y", "f_x_N"): (np.array([Lfx * M1 + (Lfx - L) * M2, Lfx * Cx, Lfx * Kx]), den),
        ("theta_y", "tau_y_Nm"): (np.array([M1 + M2, Cx, Kx]), den),
    }
    # G_2 of 002 Fig. 6 (its coefficients are not printed): the diagonal terms of the
    # equations of motion (17)-(18) with the coupling M_x2 L_g2 dropped, i.e. each axis
    # as its own mass-damper-spring.
    diagonal = {
        ("x_m", "f_x_N"): (np.array([1.0]), np.array([M1 + M2, Cx, Kx])),
        ("theta_y", "tau_y_Nm"): (np.array([1.0]), np.array([M2 * L**2 + J, Ct, Kt - M2 * L * g])),
    }
    if g12_error:
        system = _with_extra_path(system, "x_m", "tau_y_Nm", g12_error, "g12")
    return PlantModel(system, tfs, ("x_m", "theta_y"), diagonal)


def _with_extra_path(system: StateSpace, output: str, input_name: str, gain: float, prefix: str) -> StateSpace:
    """``system`` plus ``gain`` times its own ``output / input_name`` path (a parallel copy, its states
    named ``<prefix>_<state>``): that one path is ``1 + gain`` times as large, every other stays."""
    n = system.n_states
    i, j = system.output_names.index(output), system.input_names.index(input_name)
    copy_b = np.zeros_like(system.B)
    copy_b[:, j] = system.B[:, j]
    copy_c = np.zeros_like(system.C)
    copy_c[i] = gain * system.C[i]
    zeros = np.zeros((n, n))
    return StateSpace(
        np.block([[system.A, zeros], [zeros, system.A]]), np.vstack([system.B, copy_b]),
        np.hstack([system.C, copy_c]), system.D, input_names=system.input_names, output_names=system.output_names,
        state_names=(*system.state_names, *(f"{prefix}_{s}" for s in system.state_names)),
    )


def printed_g11_numerator(params: Mapping[str, float]) -> np.ndarray:
    """g_11 numerator exactly as printed in 002 eq. (20) (constant term without K_theta_y)."""
    M1, M2, J = params["M_x1_kg"], params["M_x2_kg"], params["J_theta_y_kg_m2"]
    L, Lm, Lfx = params["L_g2_m"], params["L_m_m"], params["L_fx_m"]
    g = params.get("g_m_s2", GRAVITY_M_S2)
    return np.array([
        J + Lfx * Lm * M1 - (Lfx - L) * (L - Lm) * M2,
        params["C_theta_y_N_m_s_per_rad"] + Lfx * Lm * params["C_x1_N_s_per_m"],
        Lfx * Lm * params["K_x1_N_per_m"] - L * M2 * g,
    ])


def _second_order_to_state_space(
    mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray, forcing: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``mass q'' + damping q' + stiffness q = forcing u`` as ``[q, q']' = A [q, q'] + B u``."""
    dof = mass.shape[0]
    inv = np.linalg.inv(mass)
    A = np.zeros((2 * dof, 2 * dof))
    A[:dof, dof:] = np.eye(dof)
    A[dof:, :dof] = -inv @ stiffness
    A[dof:, dof:] = -inv @ damping
    B = np.zeros((2 * dof, forcing.shape[1]))
    B[dof:] = inv @ forcing
    return A, B


SCAN_STAGE_AXES = ("x", "y", "theta_z", "z", "theta_x", "theta_y")
SCAN_STAGE_INPUTS = ("f_x", "f_y", "tau_z", "f_z", "tau_x", "tau_y")
_SCAN_STAGE_MODES = 3


def scan_stage_6dof(
    m_x_kg: float, m_y_kg: float, J_z_kg_m2: float, m_z_kg: float, J_x_kg_m2: float, J_y_kg_m2: float,
    c_x_N_s_per_m: float, c_y_N_s_per_m: float, c_theta_z_N_m_s_per_rad: float, c_z_N_s_per_m: float,
    c_theta_x_N_m_s_per_rad: float, c_theta_y_N_m_s_per_rad: float,
    k_z_N_per_m: float, k_theta_x_N_m_per_rad: float, k_theta_y_N_m_per_rad: float,
    h_fx_m: float, a_fx_m: float, h_fy_m: float, a_fy_m: float, d_fz_m: float,
    l_x_m: float, l_y_m: float, b_z_m: float,
    mode1_hz: float, mode1_zeta: float, mode1_mass: float,
    mode1_x: float, mode1_y: float, mode1_theta_z: float, mode1_z: float, mode1_theta_x: float, mode1_theta_y: float,
    mode2_hz: float, mode2_zeta: float, mode2_mass: float,
    mode2_x: float, mode2_y: float, mode2_theta_z: float, mode2_z: float, mode2_theta_x: float, mode2_theta_y: float,
    mode3_hz: float, mode3_zeta: float, mode3_mass: float,
    mode3_x: float, mode3_y: float, mode3_theta_z: float, mode3_z: float, mode3_theta_x: float, mode3_theta_y: float,
) -> PlantModel:
    """6-DOF scan stage (003 Sec. 2.1, 2.3): inputs ``(f_x, f_y, tau_z, f_z, tau_x, tau_y)``, outputs
    ``(x, y, theta_z, z, theta_x, theta_y)``.

    003 prints no model (the design uses measured data only, Fig. 2); this one has the stated
    features. Each axis ``l`` is a second-order rigid body ``1/(m_l s^2 + c_l s + k_l)`` (003 Sec. 2.3:
    "the diagonal term ... less than about 10 Hz is modeled as a second-order rigid body system";
    ``k`` only for the gravity-cancelled ``z, theta_x, theta_y``). The thrust distribution and the
    sensors are decoupled up to small offsets (003 Sec. 2.3), giving weak rigid coupling:

    * generalized forces ``Q = T_in u``: ``tau_y += h_fx f_x`` (x-thrust line ``h_fx`` above the centre
      of gravity), ``tau_z -= a_fx f_x`` (lateral offset), ``tau_x -= h_fy f_y``, ``tau_z += a_fy f_y``,
      ``tau_y -= d_fz f_z``;
    * measured outputs ``y = T_out q``: ``x += l_x theta_y`` (Abbe offset), ``y -= l_y theta_x``,
      ``z -= b_z theta_y``.

    There are three collocated flexible modes ``r = 1..3`` with parameters
    ``mode{r}_hz``, ``mode{r}_zeta``, ``mode{r}_mass`` (effective modal mass in the axis whose shape
    entry is 1) and the shape ``mode{r}_{axis}`` for every axis: ``eta_r'' + 2 zeta w eta_r' + w^2 eta_r
    = phi_r^T u / mass``, ``y += phi_r eta_r`` (a positive-residue, collocated mode: an
    antiresonance-resonance pair on the diagonal, coupling on the off-diagonal terms).

    States: ``[q, q']`` of the rigid body (12) then ``[eta_r, eta_r']`` per mode (18). The rigid-body
    diagonal paths ``1/(m s^2 + c s + k)`` are kept as ``transfer_functions`` and ``diagonal_models``
    (the design models of the fixed diagonal controller, 003 Sec. 2.3); the full coupled response is
    ``system``.
    """
    given = locals()
    modes = {
        f"mode{r}_{key}": given[f"mode{r}_{key}"]
        for r in range(1, _SCAN_STAGE_MODES + 1) for key in ("hz", "zeta", "mass", *SCAN_STAGE_AXES)
    }
    mass = np.array([m_x_kg, m_y_kg, J_z_kg_m2, m_z_kg, J_x_kg_m2, J_y_kg_m2])
    damping = np.array([c_x_N_s_per_m, c_y_N_s_per_m, c_theta_z_N_m_s_per_rad, c_z_N_s_per_m,
                        c_theta_x_N_m_s_per_rad, c_theta_y_N_m_s_per_rad])
    stiffness = np.array([0.0, 0.0, 0.0, k_z_N_per_m, k_theta_x_N_m_per_rad, k_theta_y_N_m_per_rad])
    if np.any(mass <= 0) or np.any(damping < 0) or np.any(stiffness < 0):
        raise ValueError("scan_stage_6dof: masses must be positive, damping and stiffness non-negative")
    ix = {name: i for i, name in enumerate(SCAN_STAGE_AXES)}
    t_in = np.eye(6)
    t_in[ix["theta_y"], 0] += h_fx_m
    t_in[ix["theta_z"], 0] -= a_fx_m
    t_in[ix["theta_x"], 1] -= h_fy_m
    t_in[ix["theta_z"], 1] += a_fy_m
    t_in[ix["theta_y"], 3] -= d_fz_m
    t_out = np.eye(6)
    t_out[0, ix["theta_y"]] += l_x_m
    t_out[1, ix["theta_x"]] -= l_y_m
    t_out[3, ix["theta_y"]] -= b_z_m
    A_r, B_r = _second_order_to_state_space(np.diag(mass), np.diag(damping), np.diag(stiffness), t_in)
    blocks_A, blocks_B, blocks_C = [A_r], [B_r], [np.hstack([t_out, np.zeros((6, 6))])]
    state_names = [*SCAN_STAGE_AXES, *(f"{a}_dot" for a in SCAN_STAGE_AXES)]
    for r in range(1, _SCAN_STAGE_MODES + 1):
        w = 2 * math.pi * modes[f"mode{r}_hz"]
        zeta, m_r = modes[f"mode{r}_zeta"], modes[f"mode{r}_mass"]
        if not (w > 0 and zeta > 0 and m_r > 0):
            raise ValueError(f"scan_stage_6dof: mode {r} needs positive frequency, damping and mass")
        phi = np.array([modes[f"mode{r}_{a}"] for a in SCAN_STAGE_AXES])
        blocks_A.append(np.array([[0.0, 1.0], [-w * w, -2 * zeta * w]]))
        blocks_B.append(np.vstack([np.zeros((1, 6)), phi[None, :] / m_r]))
        blocks_C.append(np.hstack([phi[:, None], np.zeros((6, 1))]))
        state_names += [f"mode{r}", f"mode{r}_dot"]
    n = sum(a.shape[0] for a in blocks_A)
    A = np.zeros((n, n))
    i = 0
    for block in blocks_A:
        A[i:i + block.shape[0], i:i + block.shape[0]] = block
        i += block.shape[0]
    system = StateSpace(
        A, np.vstack(blocks_B), np.hstack(blocks_C), np.zeros((6, 6)),
        input_names=SCAN_STAGE_INPUTS, output_names=SCAN_STAGE_AXES, state_names=tuple(state_names),
    )
    rigid = {
        (a, u): (np.array([1.0]), np.array([mass[i], damping[i], stiffness[i]]))
        for i, (a, u) in enumerate(zip(SCAN_STAGE_AXES, SCAN_STAGE_INPUTS, strict=True))
    }
    return PlantModel(system, dict(rigid), SCAN_STAGE_AXES, dict(rigid))


def siso_channel(model: PlantModel, input_name: str, output_name: str) -> PlantModel:
    """``model`` driven by one input only (all outputs kept), tracking ``output_name``.

    The other inputs are held at zero, so this is exact for a loop closed on one axis alone
    (the x-axis scan of 003 simulated by the SISO offline engine; the other axes' loops are open).
    """
    system = model.system
    if input_name not in system.input_names:
        raise ValueError(f"no input {input_name!r}; inputs are {list(system.input_names)}")
    if output_name not in system.output_names:
        raise ValueError(f"no output {output_name!r}; outputs are {list(system.output_names)}")
    j = system.input_names.index(input_name)
    restricted = StateSpace(
        system.A, system.B[:, [j]], system.C, system.D[:, [j]], system.dt,
        (input_name,), system.output_names, system.state_names,
    )
    keep = {key: value for key, value in model.transfer_functions.items() if key[1] == input_name}
    diagonal = {key: value for key, value in model.diagonal_models.items() if key[1] == input_name}
    return PlantModel(restricted, keep, (output_name,), diagonal)


def single_mass_stage(M_kg: float, B_N_s_per_m: float) -> PlantModel:
    """Single mass with viscosity, the Table 7.1 stage of 000 Ch. 7, eq. (7.20).

    ``M x'' + B x' = f``: states ``[X, V]`` (the order of eq. (7.20)), input force ``f_N`` [N],
    outputs ``X`` [m] and ``V`` [m/s]; ``X/f = 1/(M s^2 + B s)``, ``V/f = s/(M s^2 + B s)``.
    """
    if not (M_kg > 0 and B_N_s_per_m >= 0):
        raise ValueError(f"need M > 0 and B >= 0, got M = {M_kg!r}, B = {B_N_s_per_m!r}")
    M, B = M_kg, B_N_s_per_m
    system = StateSpace(
        [[0.0, 1.0], [0.0, -B / M]], [[0.0], [1.0 / M]], np.eye(2), np.zeros((2, 1)),
        input_names=("f_N",), output_names=("X", "V"), state_names=("X", "V"),
    )
    tfs = {
        ("X", "f_N"): (np.array([1.0]), np.array([M, B, 0.0])),
        ("V", "f_N"): (np.array([1.0, 0.0]), np.array([M, B, 0.0])),
    }
    return PlantModel(system, tfs, ("X",))


def _rigid_stage(gain: float, a: float, input_name: str) -> PlantModel:
    """``X/u = gain / (s^2 + a s)`` with states ``[X, V]`` (000 eq. (3.21)-(3.22), (3.24)-(3.25))."""
    system = StateSpace(
        [[0.0, 1.0], [0.0, -a]], [[0.0], [gain]], np.eye(2), np.zeros((2, 1)),
        input_names=(input_name,), output_names=("X", "V"), state_names=("X", "V"),
    )
    tfs = {
        ("X", input_name): (np.array([gain]), np.array([1.0, a, 0.0])),
        ("V", input_name): (np.array([gain, 0.0]), np.array([1.0, a, 0.0])),
    }
    return PlantModel(system, tfs, ("X",))


def ball_screw_stage(J_motor_kg_m2: float, lead_m: float, M_table_kg: float, C_N_m_s_per_rad: float) -> PlantModel:
    """A rigid ball-screw stage driven by a motor torque: 000 Ch. 3's master, eq. (3.21).

    The table moves ``X = (lead / 2 pi) theta``; with the inertia seen at the motor
    ``J = J_motor + M_table (lead / 2 pi)^2`` and the viscosity ``C`` at the motor,
    ``J theta'' + C theta' = tau``, so ``X/tau = b_pm0 / (s^2 + a_pm1 s)`` with
    ``b_pm0 = (lead / 2 pi) / J`` and ``a_pm1 = C / J``. Input ``tau_Nm`` [N m]; outputs ``X`` [m],
    ``V`` [m/s].
    """
    if not (J_motor_kg_m2 > 0 and lead_m > 0 and M_table_kg >= 0 and C_N_m_s_per_rad >= 0):
        raise ValueError("need J_motor > 0, lead > 0, M_table >= 0 and C >= 0")
    ratio = lead_m / (2 * np.pi)
    J = J_motor_kg_m2 + M_table_kg * ratio**2
    return _rigid_stage(ratio / J, C_N_m_s_per_rad / J, "tau_Nm")


def linear_motor_stage(M_kg: float, B_N_s_per_m: float, K_t_N_per_A: float) -> PlantModel:
    """A rigid linear-motor stage driven by a current reference: 000 Ch. 3's slave, eq. (3.22).

    ``M X'' + B X' = K_t i``: ``X/i = b_ps0 / (s^2 + a_ps1 s)`` with ``b_ps0 = K_t / M`` and
    ``a_ps1 = B / M`` (the Nano-stage's rigid mode, 000 Table 5.1). Input ``i_A`` [A]; outputs ``X``
    [m], ``V`` [m/s].
    """
    if not (M_kg > 0 and B_N_s_per_m >= 0 and K_t_N_per_A > 0):
        raise ValueError("need M > 0, B >= 0 and K_t > 0")
    return _rigid_stage(K_t_N_per_A / M_kg, B_N_s_per_m / M_kg, "i_A")


def pwm_q_axis_model(L_H: float, R_ohm: float, M_kg: float, B_N_s_per_m: float, K_t_N_per_A: float,
                     K_e_V_s_per_m: float) -> StateSpace:
    """The rigid Nano-stage's q axis from the inverter voltage (000 Sec. 5.4.3, eq. (5.7)-(5.10), Fig. 5.5).

    ``L i' = V_inv - R i - K_e y'`` and ``M y'' + B y' = K_t i`` give eq. (5.7),
    ``y / V_inv = K_t / (M L s^3 + (M R + L B) s^2 + (B R + K_e K_t) s)``, in the controllable canonical
    form of eq. (5.8) with ``x = [y, y', y'']``; the current is ``i = (B y' + M y'') / K_t``, eq. (5.10)
    (the text prints ``J`` for the stage's mass ``M``), so that ``i / V_inv`` is eq. (5.9). Input
    ``V_inv`` [V]; outputs ``y`` [m] and ``i_q`` [A]. :func:`stage_cell.core.discretize.pwm_hold` with
    ``E = V_dc`` turns it into the model the multirate PWM feedforward inverts (eq. (5.3)).
    """
    values = {"L": L_H, "R": R_ohm, "M": M_kg, "B": B_N_s_per_m, "K_t": K_t_N_per_A, "K_e": K_e_V_s_per_m}
    if not all(math.isfinite(v) for v in values.values()) or not (L_H > 0 and M_kg > 0 and K_t_N_per_A > 0
                                                                  and R_ohm >= 0 and B_N_s_per_m >= 0
                                                                  and K_e_V_s_per_m >= 0):
        raise ValueError(f"need L, M, K_t > 0 and R, B, K_e >= 0 (finite), got {values}")
    ml = M_kg * L_H
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0],
                  [0.0, -(B_N_s_per_m * R_ohm + K_e_V_s_per_m * K_t_N_per_A) / ml,
                   -(M_kg * R_ohm + L_H * B_N_s_per_m) / ml]])
    B = np.array([[0.0], [0.0], [K_t_N_per_A / ml]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, B_N_s_per_m / K_t_N_per_A, M_kg / K_t_N_per_A]])
    return StateSpace(A, B, C, np.zeros((2, 1)), input_names=("V_inv",), output_names=("y", "i_q"),
                      state_names=("y", "dy", "ddy"))


#: the inputs of :func:`nano_stage_pwm`: the d- and q-axis switching times of a carrier period [s]
PWM_INPUTS = ("dT_d_s", "dT_q_s")


def nano_stage_pwm(
    L_H: float, R_ohm: float, M_kg: float, B_N_s_per_m: float, K_t_N_per_A: float, K_e_V_s_per_m: float,
    V_dc_V: float, carrier_period_s: float, vib_b2: float, vib_b1: float, vib_b0: float, vib_a1: float,
    vib_a0: float,
) -> PlantModel:
    """The rigid Nano-stage on its three-phase inverter in dq coordinates (000 Sec. 5.3-5.5, Fig. 5.5, Table 5.1).

    ``L i_d' = v_d - R i_d``, ``L i_q' = v_q - R i_q - K_e v``, ``M v' = K_t i_q - B v``, ``p' = v``: the
    electrical angle is held (the moves are micrometres, so the speed voltages ``omega_e L i`` vanish), and
    the measured position is ``y = G_vib(s) p`` with ``G_vib = (b_2 s^2 + b_1 s + b_0) / (s^2 + a_1 s + a_0)``
    of eq. (5.12) (``vib_*``: its coefficients; 670 Hz resonance, 690 Hz anti-resonance on the printed ones).

    The inputs are the switching times ``dT_d_s``, ``dT_q_s`` (:data:`PWM_INPUTS`) that the controllers
    compute (000 Sec. 5.4.4): the continuous model applies their average, ``v = V_dc dT / T_u`` over each
    carrier period ``T_u = carrier_period_s``, so the ZOH of this model is the averaged inverter. A truth
    model with an :class:`~stage_cell.blocks.plant.Inverter` applies instead the pulses themselves (the
    PWM hold of eq. (5.3)-(5.4), or the space-vector pattern). States ``[i_d, i_q, p, v, g1, g2]``
    (``g``: G_vib's states); outputs ``y`` [m], ``i_d``, ``i_q`` [A].

    ``transfer_functions``: ``y / dT_q`` (eq. (5.7) times ``V_dc / T_u`` times ``G_vib``) and ``i_q / dT_q``
    (eq. (5.9) times ``V_dc / T_u``); ``diagonal_models``: the same two without ``G_vib``, the model the
    multirate PWM feedforward designs on (eq. (5.7)-(5.10): the resonance is left to the VSF, Sec. 5.5).
    """
    values = {"L_H": L_H, "R_ohm": R_ohm, "M_kg": M_kg, "B_N_s_per_m": B_N_s_per_m, "K_t_N_per_A": K_t_N_per_A,
              "K_e_V_s_per_m": K_e_V_s_per_m, "V_dc_V": V_dc_V, "carrier_period_s": carrier_period_s}
    if not all(math.isfinite(v) for v in values.values()) or not (
            L_H > 0 and M_kg > 0 and K_t_N_per_A > 0 and V_dc_V > 0 and carrier_period_s > 0
            and R_ohm >= 0 and B_N_s_per_m >= 0 and K_e_V_s_per_m >= 0):
        raise ValueError(f"need L, M, K_t, V_dc, the carrier period > 0 and R, B, K_e >= 0 (finite), got {values}")
    vib_num, vib_den = (vib_b2, vib_b1, vib_b0), (1.0, vib_a1, vib_a0)
    if not all(math.isfinite(c) and c > 0 for c in (*vib_num, *vib_den)):
        raise ValueError(f"G_vib needs positive finite coefficients (a stable, minimum-phase pair), got "
                         f"{vib_num} / {vib_den}")
    L, R, M, B, Kt, Ke = L_H, R_ohm, M_kg, B_N_s_per_m, K_t_N_per_A, K_e_V_s_per_m
    volts = V_dc_V / carrier_period_s  # V per second of switching time in a carrier period
    # G_vib = b2 + (c1 s + c0) / (s^2 + a1 s + a0), in controllable form on p
    c1, c0 = vib_b1 - vib_b2 * vib_a1, vib_b0 - vib_b2 * vib_a0
    A = np.zeros((6, 6))
    A[0, 0] = -R / L
    A[1, 1], A[1, 3] = -R / L, -Ke / L
    A[2, 3] = 1.0
    A[3, 1], A[3, 3] = Kt / M, -B / M
    A[4, 5] = 1.0
    A[5, 2], A[5, 4], A[5, 5] = 1.0, -vib_a0, -vib_a1
    Bm = np.zeros((6, 2))
    Bm[0, 0] = Bm[1, 1] = volts / L
    C = np.zeros((3, 6))
    C[0, 2], C[0, 4], C[0, 5] = vib_b2, c0, c1
    C[1, 0] = C[2, 1] = 1.0
    system = StateSpace(A, Bm, C, np.zeros((3, 2)), input_names=PWM_INPUTS, output_names=("y", "i_d", "i_q"),
                        state_names=("i_d", "i_q", "p", "v", "g1", "g2"))
    den = np.array([M * L, M * R + L * B, B * R + Ke * Kt, 0.0])
    tfs = {
        ("y", "dT_q_s"): (np.polymul([Kt * volts], vib_num), np.polymul(den, vib_den)),
        ("i_q", "dT_q_s"): (np.array([M * volts, B * volts, 0.0]), den),
        ("i_d", "dT_q_s"): (np.array([0.0]), den),  # the q axis moves no d current: the d loop's nominal is 0
    }
    diagonal = {
        ("y", "dT_q_s"): (np.array([Kt * volts]), den),
        ("i_q", "dT_q_s"): (np.array([M * volts, B * volts, 0.0]), den),
    }
    return PlantModel(system, tfs, ("y",), diagonal, resonance=(vib_num, vib_den))


#: The AF/LV attitude axes of :func:`aflv_scan_stage` and the unit of their input and output.
AFLV_AXES: dict[str, str] = {"pitch": "rad", "roll": "rad", "height": "m"}

#: Per-axis parameters of :func:`aflv_scan_stage` (prefixed ``<axis>_``).
AFLV_AXIS_PARAMETERS: tuple[str, ...] = (
    "lv_hz", "lv_zeta", "af_resonance_hz", "af_resonance_zeta", "af_antiresonance_hz", "af_antiresonance_zeta",
    "gd_gain_per_N", "gd_mode_hz", "gd_mode_zeta", "gd_filter_hz", "gd_filter_zeta",
)


def aflv_scan_stage(m_x_kg: float, c_x_N_s_per_m: float, **axis_parameters: float) -> PlantModel:
    """The large scan stage of 000 Ch. 4 (Fig. 4.1-4.2): scan axis x and the AF/LV attitude axes.

    - x: ``m_x x'' + c_x x' = f_x``, input ``f_x_N`` [N], outputs ``x_m``, ``v_x_m_per_s``.
    - per attitude axis ``a`` in pitch, roll, height (:data:`AFLV_AXES`): input the leveling reference
      ``u_<a>_<unit>``, output ``<a>_<unit>`` as the image sensor sees it,
      ``y_a = P_LV P_AF u_a + G_d,a f_x``, with ``P_LV``, ``P_AF`` of 000 eq. (4.1)-(4.2) and ``G_d``
      of :func:`stage_cell.core.aflv.thrust_disturbance_transfer_function`; the parameters are
      ``<a>_<name>`` for each name in :data:`AFLV_AXIS_PARAMETERS`.

    States: ``[x, v_x]``, then per axis 2 leveling, 2 auto-focus and 4 ``G_d`` states.
    """
    from scipy.linalg import block_diag

    from stage_cell.core import aflv
    from stage_cell.core.discretize import transfer_function_to_state_space

    expected = {f"{axis}_{name}" for axis in AFLV_AXES for name in AFLV_AXIS_PARAMETERS}
    unknown, missing = sorted(set(axis_parameters) - expected), sorted(expected - set(axis_parameters))
    if unknown or missing:
        raise ValueError(f"aflv_scan_stage: unknown parameters {unknown}, missing parameters {missing}")
    if not (m_x_kg > 0 and c_x_N_s_per_m >= 0):
        raise ValueError(f"need m_x > 0 and c_x >= 0, got {m_x_kg}, {c_x_N_s_per_m}")
    n_inputs = 1 + len(AFLV_AXES)
    blocks_A = [np.array([[0.0, 1.0], [0.0, -c_x_N_s_per_m / m_x_kg]])]
    B_x = np.zeros((2, n_inputs))
    B_x[1, 0] = 1.0 / m_x_kg
    blocks_B, output_rows = [B_x], []
    state_names = ["x_m", "v_x_m_per_s"]
    input_names, output_names = ["f_x_N"], ["x_m", "v_x_m_per_s"]
    tfs: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = {
        ("x_m", "f_x_N"): (np.array([1.0]), np.array([m_x_kg, c_x_N_s_per_m, 0.0])),
        ("v_x_m_per_s", "f_x_N"): (np.array([1.0, 0.0]), np.array([m_x_kg, c_x_N_s_per_m, 0.0])),
    }
    for index, (axis, unit) in enumerate(AFLV_AXES.items(), start=1):
        model = aflv.attitude_axis(axis_parameters, axis)
        gd_tf = aflv.thrust_disturbance_transfer_function(
            *(axis_parameters[f"{axis}_{name}"] for name in AFLV_AXIS_PARAMETERS[6:])
        )
        plant, gd = model.plant(), transfer_function_to_state_space(*gd_tf)
        B_p = np.zeros((plant.n_states, n_inputs))
        B_p[:, index] = plant.B[:, 0]
        B_g = np.zeros((gd.n_states, n_inputs))
        B_g[:, 0] = gd.B[:, 0]
        blocks_A += [plant.A, gd.A]
        blocks_B += [B_p, B_g]
        output_rows.append(np.concatenate([plant.C[0], gd.C[0]]))
        name, input_name = f"{axis}_{unit}", f"u_{axis}_{unit}"
        input_names.append(input_name)
        output_names.append(name)
        state_names += [f"{axis}_lv{i}" for i in range(2)] + [f"{axis}_af{i}" for i in range(2)]
        state_names += [f"{axis}_gd{i}" for i in range(gd.n_states)]
        tfs[(name, input_name)] = model.plant_transfer_function
        tfs[(name, "f_x_N")] = gd_tf
    A, B = block_diag(*blocks_A), np.vstack(blocks_B)
    C = np.zeros((len(output_names), A.shape[0]))
    C[0, 0] = C[1, 1] = 1.0
    offset = 2
    for row, values in enumerate(output_rows, start=2):
        C[row, offset:offset + values.size] = values
        offset += values.size
    system = StateSpace(A, B, C, np.zeros((C.shape[0], B.shape[1])), input_names=tuple(input_names),
                        output_names=tuple(output_names), state_names=tuple(state_names))
    return PlantModel(system, tfs, ("x_m", *output_names[2:]))


#: the actuator inputs of the Nano-stage II (000 Sec. 9.3.1): twin linear motors, four VCMs [A]
NANO_STAGE2_INPUTS = ("u_x1_A", "u_x2_A", "u_z1_A", "u_z2_A", "u_z3_A", "u_z4_A")
#: its six 1 nm linear encoders [m]: both sides of the table in x, the four VCMs in z
NANO_STAGE2_ENCODERS = ("x1", "x2", "z1", "z2", "z3", "z4")
#: the table pose [m, m, rad, rad]: what the table sensors of 000 Sec. 9.3.1 evaluate; no controller reads it
NANO_STAGE2_POSE = ("x", "z", "theta_x", "theta_y")
#: the generalized inputs the seed's models are written in (000 eq. (9.1), (9.4)-(9.6)): the motor
#: current sum and the VCM currents' sum and moments about the table centre (A, A, A m, A m)
NANO_STAGE2_GENERALIZED = ("u_x", "u_z", "u_theta_x", "u_theta_y")


def corner_positions(length_x_m: float, length_y_m: float) -> np.ndarray:
    """``(x, y)`` of the four corners 1..4 of 000 Fig. 9.2 for spans ``length_x`` x ``length_y``.

    The order the signs of eq. (9.2)-(9.3) give: 1 at (+, +), 2 at (-, +), 3 at (+, -), 4 at (-, -)
    (``theta_x`` lifts the +y edge, ``theta_y`` the +x edge).
    """
    sx, sy = 0.5 * length_x_m, 0.5 * length_y_m
    return np.array([[sx, sy], [-sx, sy], [sx, -sy], [-sx, -sy]])


def nano_stage2(
    M_x1_kg: float, C_x1_N_s_per_m: float, M_x2_kg: float, J_theta_y_kg_m2: float,
    C_theta_y_N_m_s_per_rad: float, K_theta_y_N_m_per_rad: float, L_m_m: float, L_g2_m: float, L_fx_m: float,
    M_z_kg: float, C_z_N_s_per_m: float, K_z_N_per_m: float,
    J_theta_x_kg_m2: float, C_theta_x_N_m_s_per_rad: float, K_theta_x_N_m_per_rad: float,
    K_f_N_per_A: float, K_v_N_per_A: float,
    vcm_span_x_m: float, vcm_span_y_m: float, encoder_span_x_m: float, encoder_span_y_m: float,
    current_loop_hz: float = 0.0, table_mode_hz: float = 0.0, table_mode_zeta: float = 0.02,
    table_mode_mass_kg: float = 1.0, table_mode_sensor_shape: float = 0.8,
) -> PlantModel:
    """The 4-DOF Nano-stage II of 000 Sec. 9.3 at actuator and sensor level.

    Translation x and pitching theta_y follow 002's equations of motion (17)-(18) (Table 1's
    pitching spring and centre-of-gravity offsets, :func:`xthy_stage`) with the air guide of
    000 Sec. 9.3.1: no x spring, so ``x / u_x`` has the form of eq. (9.1). z and theta_x are
    mass-spring-dampers, eq. (9.4)-(9.5). Each twin linear motor gives ``K_f`` N per A on x
    (``current_loop_hz > 0``: behind a first-order current loop of that band, 000 Sec. 9.3.2,
    one state for the current sum: the loops are equal); each VCM ``K_v`` N per A on z at its
    corner (:func:`corner_positions` of ``vcm_span_*``), hence torques on theta_x and theta_y.
    The x encoders on both sides see the measured position ``x_m`` of 002 eq. (19) (no yaw is
    modelled); the VCM encoders at the corners of ``encoder_span_*`` see
    ``z_i = z + y_i theta_x + x_i theta_y``. ``table_mode_hz > 0`` adds the table mode of
    Fig. 9.4(a) (314 Hz): the corners move together against the centre, driven by the VCM forces
    and seen by the VCM encoders with shape ``table_mode_sensor_shape`` (the encoders sit inside
    the VCMs), not by the pose.

    The transforms between these and the axes (eq. (9.2)-(9.3)) are the controllers'
    (:mod:`stage_cell.core.transforms`). ``transfer_functions`` holds the generalized paths,
    from :data:`NANO_STAGE2_GENERALIZED` to the pose, exact for this model: (x, u_x), (theta_y, u_x)
    (the coupling G of eq. (9.7)), (x, u_theta_y), (theta_y, u_theta_y), (z, u_z), (theta_x, u_theta_x).
    ``diagonal_models`` holds the decoupled second-order models of eq. (9.1), (9.4)-(9.6).

    States ``[x_m, v_x, theta_y, omega_y, z, v_z, theta_x, omega_x]`` (+ ``i_x`` with the current
    loop, + ``q, q'`` with the table mode); inputs :data:`NANO_STAGE2_INPUTS`; outputs
    :data:`NANO_STAGE2_ENCODERS` then :data:`NANO_STAGE2_POSE`.
    """
    pitch = xthy_stage(M_x1_kg, C_x1_N_s_per_m, 0.0, M_x2_kg, J_theta_y_kg_m2, C_theta_y_N_m_s_per_rad,
                       K_theta_y_N_m_per_rad, L_m_m, L_g2_m, L_fx_m)
    vcm = corner_positions(vcm_span_x_m, vcm_span_y_m)
    encoder = corner_positions(encoder_span_x_m, encoder_span_y_m)
    current = current_loop_hz > 0
    mode = table_mode_hz > 0
    n = 8 + int(current) + 2 * int(mode)
    A = np.zeros((n, n))
    B = np.zeros((n, 6))
    A[:4, :4] = pitch.system.A
    force, torque = pitch.system.B[:, 0], pitch.system.B[:, 1]  # per N of f_x, per N m of tau_y
    for axis, (m, c, k) in ((4, (M_z_kg, C_z_N_s_per_m, K_z_N_per_m)),
                            (6, (J_theta_x_kg_m2, C_theta_x_N_m_s_per_rad, K_theta_x_N_m_per_rad))):
        A[axis, axis + 1] = 1.0
        A[axis + 1, axis:axis + 2] = (-k / m, -c / m)
    if current:
        # i_x' = w_c (u_x1 + u_x2 - i_x): the two equal current loops as one state for their sum
        w_c = 2 * math.pi * current_loop_hz
        A[:4, 8] = K_f_N_per_A * force
        A[8, 8] = -w_c
        B[8, :2] = w_c
    else:
        B[:4, 0] = B[:4, 1] = K_f_N_per_A * force
    for i, (xa, ya) in enumerate(vcm):
        column = 2 + i
        B[:4, column] = K_v_N_per_A * xa * torque
        B[5, column] = K_v_N_per_A / M_z_kg
        B[7, column] = K_v_N_per_A * ya / J_theta_x_kg_m2
    C = np.zeros((10, n))
    C[0, 0] = C[1, 0] = 1.0
    for i, (xs, ys) in enumerate(encoder):
        C[2 + i, [4, 6, 2]] = (1.0, ys, xs)
    C[6, 0], C[7, 4], C[8, 6], C[9, 2] = 1.0, 1.0, 1.0, 1.0
    states = ["x_m", "v_x", "theta_y", "omega_y", "z", "v_z", "theta_x", "omega_x"]
    if current:
        states.append("i_x")
    if mode:
        # q'' + 2 zeta w q' + w^2 q = (K_v / m_q) sum_i u_zi; the corner encoders read shape * q
        q = n - 2
        w = 2 * math.pi * table_mode_hz
        A[q, q + 1] = 1.0
        A[q + 1, q:q + 2] = (-w * w, -2 * table_mode_zeta * w)
        B[q + 1, 2:] = K_v_N_per_A / table_mode_mass_kg
        C[2:6, q] = table_mode_sensor_shape
        states += ["table_mode", "table_mode_rate"]
    system = StateSpace(A, B, C, np.zeros((10, 6)), input_names=NANO_STAGE2_INPUTS,
                        output_names=NANO_STAGE2_ENCODERS + NANO_STAGE2_POSE, state_names=tuple(states))
    lag = np.array([1.0, 2 * math.pi * current_loop_hz]) if current else np.array([1.0])
    lag_gain = 2 * math.pi * current_loop_hz if current else 1.0
    tf = pitch.transfer_functions

    def scaled(path: tuple[np.ndarray, np.ndarray], gain: float, through_current: bool = False
               ) -> tuple[np.ndarray, np.ndarray]:
        num, den = path
        num, den = _cancel_origin(np.asarray(num, float) * gain, np.asarray(den, float))
        return (num * lag_gain, np.polymul(den, lag)) if through_current else (num, den)

    second = {
        "z": (M_z_kg, C_z_N_s_per_m, K_z_N_per_m, K_v_N_per_A),
        "theta_x": (J_theta_x_kg_m2, C_theta_x_N_m_s_per_rad, K_theta_x_N_m_per_rad, K_v_N_per_A),
    }
    tfs = {
        ("x", "u_x"): scaled(tf[("x_m", "f_x_N")], K_f_N_per_A, True),
        ("theta_y", "u_x"): scaled(tf[("theta_y", "f_x_N")], K_f_N_per_A, True),
        ("x", "u_theta_y"): scaled(tf[("x_m", "tau_y_Nm")], K_v_N_per_A),
        ("theta_y", "u_theta_y"): scaled(tf[("theta_y", "tau_y_Nm")], K_v_N_per_A),
        **{(axis, f"u_{axis}"): (np.array([b / m]), np.array([1.0, c / m, k / m]))
           for axis, (m, c, k, b) in second.items()},
    }
    diagonal = {
        ("x", "u_x"): scaled(pitch.diagonal_models[("x_m", "f_x_N")], K_f_N_per_A),
        ("theta_y", "u_theta_y"): scaled(pitch.diagonal_models[("theta_y", "tau_y_Nm")], K_v_N_per_A),
        ("z", "u_z"): tfs[("z", "u_z")],
        ("theta_x", "u_theta_x"): tfs[("theta_x", "u_theta_x")],
    }
    return PlantModel(system, tfs, NANO_STAGE2_POSE, diagonal)

def pmsm_drive(L_H: float, R_ohm: float, J_kg_m2: float, B_N_m_s_per_rad: float, K_t_N_m_per_A: float,
               K_e_V_s_per_rad: float) -> PlantModel:
    """The q axis of the PMSM drive of 000 Ch. 6 (Fig. 6.2, Table 6.1) from its voltage, and its shaft.

    ``L di/dt = v - R i - K_e w``, ``J dw/dt = K_t i - B w``, ``dtheta/dt = w``
    (:func:`stage_cell.core.pmsm.drive_model`). The voltage is the inverter's average over a carrier period,
    held over it (the ZOH that eq. (6.5) assumes). Input ``v_q_V`` [V]; outputs ``i_q_A`` [A],
    ``omega_rad_per_s`` and the encoder's ``theta_rad``. Transfer functions: eq. (6.4) (current), eq. (6.8)
    (speed), and the angle ``K_t / (den s)``; the tracked output is the speed (Sec. 6.4; a plant file's
    ``tracked_outputs`` makes it the current, Sec. 6.3).
    """
    from stage_cell.core import pmsm

    try:
        p = pmsm.PmsmParameters(L_H, R_ohm, J_kg_m2, B_N_m_s_per_rad, K_t_N_m_per_A, K_e_V_s_per_rad)
    except ValueError as exc:
        raise ValueError(str(exc)) from None
    current, speed = pmsm.current_path(p), pmsm.speed_path(p)
    tfs = {
        (current.output, current.input): (current.numerator, current.denominator),
        (speed.output, speed.input): (speed.numerator, speed.denominator),
        (pmsm.ANGLE, pmsm.VOLTAGE): (speed.numerator, np.append(speed.denominator, 0.0)),
    }
    return PlantModel(pmsm.drive_model(p), tfs, (pmsm.SPEED,))


def _cancel_origin(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``num / den`` without the poles at ``s = 0`` it shares with zeros there (exact: trailing zeros)."""
    num, den = np.trim_zeros(num, "f"), np.trim_zeros(den, "f")
    while num.size > 1 and den.size > 1 and num[-1] == 0.0 and den[-1] == 0.0:
        num, den = num[:-1], den[:-1]
    return num, den


MODEL_BUILDERS: dict[str, Callable[..., PlantModel]] = {
    "step_stage": step_stage,
    "two_inertia_stage": two_inertia_stage,
    "xthy_stage": xthy_stage,
    "scan_stage_6dof": scan_stage_6dof,
    "single_mass_stage": single_mass_stage,
    "ball_screw_stage": ball_screw_stage,
    "linear_motor_stage": linear_motor_stage,
    "aflv_scan_stage": aflv_scan_stage,
    "nano_stage2": nano_stage2,
    "nano_stage_pwm": nano_stage_pwm,
    "pmsm_drive": pmsm_drive,
}
