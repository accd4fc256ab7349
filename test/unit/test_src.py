"""Tests of stage_cell.core.src: self resonance cancellation (000 Ch. 8) and its feedback kinds.

Most assertions are identities of 000 eq. (8.12)-(8.42) (analytic, no printed result). Those against
a printed number are labelled: the Table 8.4 SISO margins are a regression pin (the notch was fitted
to them), the Table 8.4 SIMO margins a reproduction (predicted, without the HPF); the tracking error
2.38e-6 m is a regression pin of our own simulation (the text prints no such number).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stage_cell.core import src
from stage_cell.core.discretize import tustin
from stage_cell.core.margins import closed_loop_stability, lti_loop_margins
from stage_cell.core.models import two_inertia_stage

TABLE_8_1 = dict(M_kg=7.7, m_kg=5.3, J_kg_m2=0.015, C_N_s_per_m=24.0, k_theta_N_m_per_rad=1700.0,
                 mu_theta_N_m_s_per_rad=0.20, L_m=0.092, l_m=0.085)
TABLE_8_3 = dict(J_M_kg_m2=0.02, J_L_kg_m2=0.01, K_N_m_per_rad=1000.0)
S = 2j * np.pi * np.array([0.3, 3.0, 25.0, 61.0, 400.0])  # test points s = j w


def test_weights_cancel_the_resonance_polynomial_eq_8_19() -> None:
    p = TABLE_8_1
    poly = src.nano_stage_resonance_polynomials(p)
    a, b = src.nano_stage_weights(p["M_kg"], p["m_kg"], p["L_m"], p["l_m"])
    assert a == pytest.approx(5.3 * 0.092 / 0.085) and a + b == pytest.approx(13.0)
    combo = a * poly["N_p1"] + b * poly["N_p2"]
    Mt = p["M_kg"] + p["m_kg"]
    ignored = p["m_kg"] ** 2 * p["L_m"] ** 2 * p["C_N_s_per_m"] / Mt  # the term dropped in eq. (8.22)
    np.testing.assert_allclose(combo[[0, 2]], poly["D_r"][[0, 2]], rtol=1e-12)
    assert poly["D_r"][1] - combo[1] == pytest.approx(ignored, rel=1e-12)
    # eq. (8.12) holds exactly: den = D_p D_r - (m L C/(M+m))^2 s^2
    diff = np.polymul(poly["D_p"], poly["D_r"]) - poly["den"]
    np.testing.assert_allclose(diff[[0, 1, 3, 4]], 0.0, atol=1e-9)
    assert diff[2] == pytest.approx((p["m_kg"] * p["L_m"] * p["C_N_s_per_m"] / Mt) ** 2, rel=1e-9)
    # with the weights of eq. (8.22) the loop is D_r/den, off 1/D_p in the s^3 term: den = D_p combo + eps s^3
    diff = poly["den"] - np.polymul(poly["D_p"], combo)
    np.testing.assert_allclose(diff[[0, 2, 3, 4]], 0.0, atol=1e-9)
    assert diff[1] == pytest.approx(ignored, rel=1e-9)
    # model-builder numerators are the text's
    model = two_inertia_stage(**p)
    np.testing.assert_allclose(model.transfer_functions[("X2", "f_N")][0], poly["N_p1"], rtol=1e-12)


def test_simo_design_places_four_poles_eq_8_24_and_8_42() -> None:
    for a, b, mass, visc, mu in ((5.7, 7.3, 13.0, 24.0, 1.0), (0.5, 1.0, 0.03, 0.0, 0.02)):
        d = src.simo_design(a, b, mass, visc, 20.0, None)
        assert d.mu == pytest.approx(mu)
        rigid = np.array([1.0, visc / mass, 0.0])
        dc = np.array([1.0, d.a_c1, 0.0])
        alpha = np.array([d.a_alpha2, d.a_alpha1, d.a_alpha0])
        char = d.mu * np.polymul(rigid, dc) + np.concatenate([[0, 0], alpha])
        np.testing.assert_allclose(char, d.target_characteristic(), rtol=1e-12)
        # controller = alpha/D_c [a, b]
        resp = d.continuous().frequency_response(S.imag / (2 * np.pi))
        pid = np.polyval(alpha, S) / np.polyval(dc, S)
        np.testing.assert_allclose(resp[:, 0, 0], a * pid, rtol=1e-10)
        np.testing.assert_allclose(resp[:, 0, 1], b * pid, rtol=1e-10)
    d = src.simo_design(5.7, 7.3, 13.0, 24.0, 20.0, 1.0)
    resp = d.continuous().frequency_response(S.imag / (2 * np.pi))
    hpf = S / (S + 2 * np.pi * 1.0)
    np.testing.assert_allclose(resp[:, 0, 1] / resp[:, 0, 0], 7.3 / 5.7 * hpf, rtol=1e-10)


def test_motor_load_plant_and_exact_cancellation_eq_8_25_to_8_40() -> None:
    JM, JL, K = TABLE_8_3.values()
    plant = src.motor_load_two_inertia(JM, JL, K)
    g = plant.frequency_response(S.imag / (2 * np.pi))
    wr2 = K / JL * (1 + JL / JM)
    np.testing.assert_allclose(g[:, 0, 0], (S**2 + K / JL) / (JM * S**2 * (S**2 + wr2)), rtol=1e-10)
    np.testing.assert_allclose(g[:, 1, 0], (K / JL) / (JM * S**2 * (S**2 + wr2)), rtol=1e-10)
    a, b = src.two_inertia_weights(JM, JL)
    np.testing.assert_allclose(a * g[:, 1, 0] + b * g[:, 0, 0], 1 / (JM * S**2), rtol=1e-9)
    assert src.primary_resonance_hz(plant) == pytest.approx(math.sqrt(wr2) / (2 * math.pi))
    # closed loop: (s + w)^4 visible, the undamped resonance hidden (000 eq. (8.36)-(8.37))
    d = src.simo_design(a, b, JM + JL, 0.0, 20.0, None)
    stability = closed_loop_stability(src.simo_loop(d.continuous(), plant, ["theta_L", "theta_M"]))
    assert stability.stable and not stability.internally_stable
    visible = np.array([p for p in stability.poles if abs(abs(p.imag) - math.sqrt(wr2)) > 1e-3])
    np.testing.assert_allclose(visible, -2 * np.pi * 20.0, rtol=2e-3)  # quadruple root: ~1e-4 spread


def test_notch_depth_and_prewarped_tustin() -> None:
    """Filter identities at the Nano-stage notch values (32 Hz; zeta, depth fitted to Table 8.2); no seed number."""
    n = src.notch_filter(32.0, 0.5, 0.025)
    f = np.array([1e-3, 32.0, 1e5])
    resp = n.frequency_response(f)[:, 0, 0]
    np.testing.assert_allclose(np.abs(resp), [1.0, 0.025, 1.0], rtol=1e-6)
    T = 2e-4
    nd = tustin(n, T, 32.0)
    assert abs(nd.frequency_response([32.0])[0, 0, 0]) == pytest.approx(0.025, rel=1e-9)
    with pytest.raises(ValueError):
        src.notch_filter(32.0, 0.5, 1.0)


def test_table_8_4_margins_of_the_two_inertia_loops() -> None:
    siso = {"output": "theta_L", "bandwidth_hz": 5.0, "notch_zeta": 1.0, "notch_depth": 0.0}
    simo = {"output": "theta_L", "auxiliary_output": "theta_M", "bandwidth_hz": 20.0, "hpf_hz": None}
    loops, _ = src.case_loops("motor_load_two_inertia", TABLE_8_3, TABLE_8_3, siso, simo, 2e-4)
    m_siso, _ = lti_loop_margins(loops["siso"])
    m_simo, _ = lti_loop_margins(loops["simo"])
    # 000 Table 8.4: SISO 12.2 dB / 30.2 deg, SIMO Inf / 43.5 deg.
    # SISO -- regression pin: fitted from Table 8.4 (notch_zeta 1.0, notch_depth 0 were chosen to give
    # it, config/designs/src_two_inertia.yaml), not a reproduction
    assert m_siso.stable and m_siso.gain_margin_db == pytest.approx(12.2, abs=0.05)
    assert m_siso.phase_margin_deg == pytest.approx(30.2, abs=0.05)
    # SIMO -- reproduction: predicted, not fitted (no free parameter), under the reading chosen to match:
    # hpf_hz None, although 000 Sec. 8.7.3 names a 1 Hz HPF (with it: 5.75 dB / 26.2 deg)
    assert m_simo.stable and m_simo.gain_margin_db == math.inf
    assert m_simo.phase_margin_deg == pytest.approx(43.5, abs=0.06)
    # analytic: the SIMO rigid loop alpha/(D_c D_p) in normalized form (6x^2+4x+1)/(x^3 (x+4)) crosses at x = 1.451
    assert m_simo.gain_crossover_hz / 20.0 == pytest.approx(1.451, abs=1e-3)


def test_src_feedback_kinds_in_the_offline_engine() -> None:
    from stage_cell.engine.offline import run_offline
    from stage_cell.scenario import build_servo, load_scenario

    scenario = load_scenario("src_simo_vsptc_fb")
    servo = build_servo(scenario)
    (loop,) = servo.loops
    design = src.nano_stage_simo_design(scenario.plant.nominal_parameters, 20.0, 1.0)
    np.testing.assert_allclose(loop.controller.D, design.discrete(2e-4).D, rtol=1e-12)
    outputs = scenario.plant.nominal.system.output_names
    assert [outputs[i] for i in loop.measured_index] == ["X2", "X1"]
    errors = {}
    for name in ("src_siso_fb", "src_simo_fb", "src_simo_vsptc_fb"):
        result = run_offline(load_scenario(name))
        errors[name] = result.metrics()["X2"].max_error
    # 20 Hz SRC tracks far better than the 5 Hz PID x notch (000 Sec. 8.6.2), VSPTC better again:
    # reproduction of the qualitative claim (predicted; the factors 10 and 20 are ours)
    assert errors["src_simo_fb"] < errors["src_siso_fb"] / 10
    assert errors["src_simo_vsptc_fb"] < errors["src_simo_fb"] / 20
    # regression pin of our own simulation (no printed counterpart)
    assert errors["src_simo_vsptc_fb"] == pytest.approx(2.38e-6, rel=0.05)
