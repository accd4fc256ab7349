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
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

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
    return PlantModel(system, tfs, ("x_m", "theta_y"), diagonal)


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


MODEL_BUILDERS: dict[str, Callable[..., PlantModel]] = {
    "step_stage": step_stage,
    "two_inertia_stage": two_inertia_stage,
    "xthy_stage": xthy_stage,
}
