"""Plant models against the seeds' printed transfer functions.

000 eq. (2.5)-(2.6) (step stage), (2.8) (gantry), (8.2) with Table 8.1 (Nano-stage), 002 eq. (20)-(23) and
D(s) with Table 1 (x/theta_y fine stage). Coefficients are rebuilt here from the printed formulas with numpy
polynomial arithmetic; the x/theta_y numerators are also re-derived from the equations of motion (17)-(18).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.polynomial import polynomial as P

from stage_cell.core.models import (
    GRAVITY_M_S2,
    PlantModel,
    printed_g11_numerator,
    step_stage,
    two_inertia_stage,
    xthy_stage,
)

REPO = Path(__file__).resolve().parents[2]
FREQUENCIES_HZ = np.logspace(-1, 3, 50)
g = GRAVITY_M_S2


def _params(plant: str) -> dict[str, float]:
    raw = yaml.safe_load((REPO / "config" / "plants" / f"{plant}.yaml").read_text())["nominal"]
    # PyYAML reads exponents without a sign (2.625e7) as strings; the values themselves are checked below.
    return {key: float(value) for key, value in raw.items()}


def _model(plant: str) -> PlantModel:
    builder = {"step_stage": step_stage, "gantry_stage": two_inertia_stage, "nano_stage": two_inertia_stage,
               "xthy_stage": xthy_stage}[plant]
    return builder(**_params(plant))


def test_plant_files_hold_the_printed_parameters() -> None:
    """000 Table 8.1, 000 Sec. 2.4.1, 002 Table 1: the numbers the text gives are used exactly."""
    assert _params("nano_stage") == {
        "M_kg": 7.7, "m_kg": 5.3, "J_kg_m2": 0.015, "C_N_s_per_m": 24.0, "k_theta_N_m_per_rad": 1700.0,
        "mu_theta_N_m_s_per_rad": 0.20, "L_m": 0.092, "l_m": 0.085,
    }
    assert _params("xthy_stage") == {
        "M_x1_kg": 0.077, "C_x1_N_s_per_m": 300.0, "K_x1_N_per_m": 6000.0, "M_x2_kg": 5.3,
        "J_theta_y_kg_m2": 0.10, "C_theta_y_N_m_s_per_rad": 1.6, "K_theta_y_N_m_per_rad": 1200.0,
        "L_m_m": -0.028, "L_g2_m": -0.051, "L_fx_m": -0.0026,
    }
    step = _params("step_stage")
    assert step["M_px_kg"] == 266.0 and step["SP_m_per_rev"] == 0.01


# --------------------------------------------------------------------------------------------
# state space == the model's own transfer functions


@pytest.mark.parametrize("plant", ["step_stage", "gantry_stage", "nano_stage", "xthy_stage"])
def test_state_space_response_equals_transfer_functions(plant: str) -> None:
    model = _model(plant)
    system = model.system
    response = system.frequency_response(FREQUENCIES_HZ)
    s = 2j * np.pi * FREQUENCIES_HZ
    assert model.transfer_functions
    for (output, input_name), (num, den) in model.transfer_functions.items():
        expected = np.polyval(num, s) / np.polyval(den, s)
        actual = response[:, system.output_index(output), system.input_names.index(input_name)]
        relative = np.abs(actual - expected) / np.abs(expected)
        assert np.max(relative) <= 1e-9, (output, input_name, np.max(relative))


# --------------------------------------------------------------------------------------------
# coefficients == the printed formulas


def _assert_poly_equal(actual: np.ndarray, expected: np.ndarray, rtol: float = 1e-12) -> None:
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    assert actual.shape == expected.shape, (actual, expected)
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * np.max(np.abs(expected)))


def test_step_stage_coefficients_are_eq_2_5_and_2_6() -> None:
    p = _params("step_stage")
    J, M, Cms, Kn, Cn, BE, SP = (p["J_ms_kg_m2"], p["M_px_kg"], p["C_ms_N_m_s_per_rad"], p["K_n_N_per_m"],
                                 p["C_n_N_s_per_m"], p["BE"], p["SP_m_per_rev"])
    tp = (2 * math.pi) ** 2
    a4 = tp * J * M
    a3 = tp * (J * Cn + M * Cms) + BE * SP**2 * M * Cn
    a2 = tp * (J * Kn + Cms * Cn) + BE * SP**2 * M * Kn
    a1 = tp * Cms * Kn
    b1, b0 = 2 * math.pi * SP * Cn, 2 * math.pi * SP * Kn
    bw3, bw2, bw1 = tp * M, tp * Cn, tp * Kn
    den = np.array([a4, a3, a2, a1, 0.0])
    tfs = _model("step_stage").transfer_functions
    _assert_poly_equal(tfs[("P_x", "T_Nm")][0], [b1, b0])
    _assert_poly_equal(tfs[("P_x", "T_Nm")][1], den)
    _assert_poly_equal(tfs[("omega", "T_Nm")][0], [bw3, bw2, bw1, 0.0])
    _assert_poly_equal(tfs[("omega", "T_Nm")][1], den)


def _two_inertia_printed(p: dict[str, float]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """000 eq. (2.8) / (8.2): a_4..a_1, b_12, b_22, b_11 = b_21 = mu, b_10 = b_20 = k - m g L."""
    M, m, J, C, k, mu, L, ell = (p["M_kg"], p["m_kg"], p["J_kg_m2"], p["C_N_s_per_m"], p["k_theta_N_m_per_rad"],
                                 p["mu_theta_N_m_s_per_rad"], p["L_m"], p["l_m"])
    den = np.array([
        M * m * L**2 + M * J + m * J,
        M * mu + m * mu + (m * L**2 + J) * C,
        M * k + m * k - M * m * g * L - m**2 * g * L + mu * C,
        (k - m * g * L) * C,
        0.0,
    ])
    x1 = np.array([m * L**2 + J, mu, k - m * g * L])
    x2 = np.array([m * L**2 + J - m * L * ell, mu, k - m * g * L])
    s = np.array([1.0, 0.0])
    return {
        ("X1", "f_N"): (x1, den), ("X2", "f_N"): (x2, den),
        ("V1", "f_N"): (np.polymul(x1, s), den), ("V2", "f_N"): (np.polymul(x2, s), den),
    }


@pytest.mark.parametrize("plant", ["nano_stage", "gantry_stage"])
def test_two_inertia_coefficients_are_eq_2_8_and_8_2(plant: str) -> None:
    printed = _two_inertia_printed(_params(plant))
    tfs = _model(plant).transfer_functions
    assert set(tfs) == set(printed)
    for key, (num, den) in printed.items():
        _assert_poly_equal(tfs[key][0], num)
        _assert_poly_equal(tfs[key][1], den)


def _xthy_printed(p: dict[str, float]) -> tuple[dict[tuple[str, str], np.ndarray], np.ndarray]:
    """002 eq. (20)-(23) and D(s), exactly as printed (descending powers)."""
    M1, C1, K1, M2 = p["M_x1_kg"], p["C_x1_N_s_per_m"], p["K_x1_N_per_m"], p["M_x2_kg"]
    J, Ct, Kt = p["J_theta_y_kg_m2"], p["C_theta_y_N_m_s_per_rad"], p["K_theta_y_N_m_per_rad"]
    Lm, Lg, Lf = p["L_m_m"], p["L_g2_m"], p["L_fx_m"]
    numerators = {
        ("x_m", "f_x_N"): np.array([J + Lf * Lm * M1 - (Lf - Lg) * (Lg - Lm) * M2, Ct + Lf * Lm * C1,
                                    Lf * Lm * K1 - Lg * M2 * g]),
        ("x_m", "tau_y_Nm"): np.array([Lm * M1 + (Lm - Lg) * M2, Lm * C1, Lm * K1]),
        ("theta_y", "f_x_N"): np.array([Lf * M1 + (Lf - Lg) * M2, Lf * C1, Lf * K1]),
        ("theta_y", "tau_y_Nm"): np.array([M1 + M2, C1, K1]),
    }
    D = np.array([
        (M1 + M2) * J + M1 * M2 * Lg**2,
        (M1 + M2) * Ct + (J + M2 * Lg**2) * C1,
        (J + M2 * Lg**2) * K1 + (M1 + M2) * (Kt - M2 * Lg * g) + Ct * C1,
        Ct * K1 + C1 * (Kt - Lg * M2 * g),
        K1 * (Kt - Lg * M2 * g),
    ])
    return numerators, D


def test_xthy_coefficients_are_eq_21_to_23_and_D() -> None:
    p = _params("xthy_stage")
    printed, D = _xthy_printed(p)
    tfs = _model("xthy_stage").transfer_functions
    for key in [("x_m", "tau_y_Nm"), ("theta_y", "f_x_N"), ("theta_y", "tau_y_Nm")]:
        _assert_poly_equal(tfs[key][0], printed[key])
    for key in tfs:
        _assert_poly_equal(tfs[key][1], D)


def test_xthy_g11_differs_from_printed_eq_20_exactly_by_K_theta_y() -> None:
    p = _params("xthy_stage")
    printed, _ = _xthy_printed(p)
    _assert_poly_equal(printed_g11_numerator(p), printed[("x_m", "f_x_N")])
    g11 = _model("xthy_stage").transfer_functions[("x_m", "f_x_N")][0]
    difference = np.asarray(g11) - printed_g11_numerator(p)
    np.testing.assert_allclose(difference, [0.0, 0.0, p["K_theta_y_N_m_per_rad"]], rtol=1e-12, atol=1e-12)


def test_xthy_transfer_functions_follow_from_the_equations_of_motion() -> None:
    """002 eq. (17)-(18), x_m = x_g1 + L_m theta_y: G = [1 L_m; 0 1] adj(M(s)) F / det M(s) (ascending polys)."""
    p = _params("xthy_stage")
    M1, C1, K1, M2 = p["M_x1_kg"], p["C_x1_N_s_per_m"], p["K_x1_N_per_m"], p["M_x2_kg"]
    J, Ct, Kt = p["J_theta_y_kg_m2"], p["C_theta_y_N_m_s_per_rad"], p["K_theta_y_N_m_per_rad"]
    Lm, Lg, Lf = p["L_m_m"], p["L_g2_m"], p["L_fx_m"]
    m11 = np.array([K1, C1, M1 + M2])            # (M1+M2) s^2 + C1 s + K1 acting on x_g1
    m12 = np.array([0.0, 0.0, M2 * Lg])          # M2 Lg s^2 theta in (17)
    m21 = np.array([0.0, 0.0, M2 * Lg])          # M2 Lg s^2 x_g1 in (18)
    m22 = np.array([Kt - M2 * Lg * g, Ct, M2 * Lg**2 + J])
    det = P.polysub(P.polymul(m11, m22), P.polymul(m12, m21))
    forcing = {"f_x_N": (np.array([1.0]), np.array([Lf])), "tau_y_Nm": (np.array([0.0]), np.array([1.0]))}
    _, D = _xthy_printed(p)
    _assert_poly_equal(P.polytrim(det)[::-1], D)
    tfs = _model("xthy_stage").transfer_functions
    for input_name, (f1, f2) in forcing.items():
        x_g1 = P.polysub(P.polymul(m22, f1), P.polymul(m12, f2))
        theta = P.polysub(P.polymul(m11, f2), P.polymul(m21, f1))
        x_m = P.polyadd(x_g1, Lm * theta)
        for output, numerator in (("x_m", x_m), ("theta_y", theta)):
            expected = np.zeros(3)
            expected[: len(numerator)] = numerator
            _assert_poly_equal(tfs[(output, input_name)][0], expected[::-1])


def test_xthy_state_space_has_the_structure_of_eq_27() -> None:
    """States [x_m, x_m', theta_y, theta_y'], rows 1 and 3 of A_c integrators, B_c zero in rows 1 and 3."""
    system = _model("xthy_stage").system
    np.testing.assert_array_equal(system.A[0], [0, 1, 0, 0])
    np.testing.assert_array_equal(system.A[2], [0, 0, 0, 1])
    np.testing.assert_array_equal(system.B[[0, 2]], np.zeros((2, 2)))
    np.testing.assert_array_equal(system.C, [[1, 0, 0, 0], [0, 0, 1, 0]])


# --------------------------------------------------------------------------------------------
# the stated properties that the chosen (unprinted) parameters must reproduce


def _lightly_damped_hz(model: PlantModel) -> list[float]:
    poles = np.linalg.eigvals(model.system.A)
    modes = [p for p in poles if p.imag > 0 and -p.real / abs(p) < 0.2]
    return [abs(p) / (2 * math.pi) for p in modes]


def _peak_of_compensated_response_hz(model: PlantModel, output: str, lo: float, hi: float) -> float:
    """Peak of |P(j w)| w^2 (rigid-body 1/s^2 removed) of the tracked output between lo and hi Hz."""
    f = np.linspace(lo, hi, 20001)
    s = 2j * np.pi * f
    num, den = model.transfer_functions[(output, model.system.input_names[0])]
    magnitude = np.abs(np.polyval(num, s) / np.polyval(den, s)) * (2 * np.pi * f) ** 2
    return float(f[np.argmax(magnitude)])


def test_step_stage_primary_resonance_is_70_hz() -> None:
    """000 Sec. 2.4.1: 'The resonance mode exists at about 70 Hz'."""
    model = _model("step_stage")
    modes = _lightly_damped_hz(model)
    assert len(modes) == 1
    assert abs(modes[0] - 70.0) <= 2.0
    assert abs(_peak_of_compensated_response_hz(model, "P_x", 10.0, 300.0) - 70.0) <= 2.0


def test_gantry_primary_resonance_is_17_hz() -> None:
    """000 Sec. 2.4.2: 'the primary resonance mode (about 17 Hz)'."""
    model = _model("gantry_stage")
    modes = _lightly_damped_hz(model)
    assert len(modes) == 1
    assert abs(modes[0] - 17.0) <= 1.0
    assert abs(_peak_of_compensated_response_hz(model, "X2", 5.0, 60.0) - 17.0) <= 1.0


def test_the_pwm_q_axis_model_is_eq_5_7_and_its_current_output_eq_5_9() -> None:
    """000 eq. (5.7)-(5.10) with Table 5.1: the canonical form's position and current responses equal the
    printed transfer functions, and both equal the motor's equations ``L i' = V - R i - K_e v``,
    ``M v' = K_t i - B v`` solved at each frequency (eq. (5.10)'s ``J`` is the mass ``M``)."""
    from stage_cell.core.models import pwm_q_axis_model

    L, R, M, B, Kt, Ke = 6.4e-3, 13.1, 14.3, 22.8, 28.5, 9.5
    model = pwm_q_axis_model(L, R, M, B, Kt, Ke)
    assert model.output_names == ("y", "i_q") and model.input_names == ("V_inv",)
    den = [M * L, M * R + L * B, B * R + Ke * Kt, 0.0]
    for f in (0.3, 10.0, 300.0, 2500.0):
        s = 2j * np.pi * f
        y, i = (model.C @ np.linalg.solve(s * np.eye(3) - model.A, model.B))[:, 0]
        assert y == pytest.approx(Kt / np.polyval(den, s), rel=1e-12)  # eq. (5.7)
        assert i == pytest.approx((M * s**2 + B * s) / np.polyval(den, s), rel=1e-12)  # eq. (5.9)
        # the motor's two equations at s: (L s + R) i + K_e s y = V = 1, (M s^2 + B s) y = K_t i
        physical = np.linalg.solve([[L * s + R, Ke * s], [-Kt, M * s**2 + B * s]], [1.0, 0.0])
        np.testing.assert_allclose([i, y], physical, rtol=1e-12)
    with pytest.raises(ValueError, match="need L, M, K_t > 0"):
        pwm_q_axis_model(0.0, R, M, B, Kt, Ke)
