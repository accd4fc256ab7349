"""Tests of stage_cell.core.margins: loops with analytic margins, stability from closed-loop poles.

No assertion here is against a seed number: every expected value is analytic (closed-form margins,
Routh limits). The seed margins (000 Tables 8.2, 8.4) are in test_design_src.py and test_src.py,
each labelled regression pin (fitted) or reproduction (predicted).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from stage_cell.core.discretize import transfer_function_to_state_space
from stage_cell.core.lti import StateSpace
from stage_cell.core.margins import (
    closed_loop_stability,
    delay_system,
    loop_frequency_response,
    loop_margins,
    lti_loop_margins,
)
from stage_cell.json_values import jsonable

KEYS = ["stable", "gain_margin_db", "gain_reduction_margin_db", "phase_margin_deg",
        "gain_crossover_hz", "phase_crossover_hz"]


def tf(num: list[float], den: list[float], dt: float | None = None) -> StateSpace:
    ss = transfer_function_to_state_space(num, den)
    return StateSpace(ss.A, ss.B, ss.C, ss.D, dt)


def test_third_order_loop_has_the_analytic_gain_and_phase_margin() -> None:
    # L = k / (s (s + 1)^2): phase -180 deg at w = 1 where |L| = k/2, so GM = 2/k; closed loop stable for k < 2.
    k = 0.5
    margins, stability = lti_loop_margins(tf([k], [1, 2, 1, 0]))
    assert stability.stable and stability.internally_stable
    assert margins.gain_margin_db == pytest.approx(20 * math.log10(2 / k), abs=1e-8)
    assert margins.phase_crossover_hz == pytest.approx(1 / (2 * math.pi), rel=1e-9)
    # gain crossover: k = w (1 + w^2); PM = 180 - 90 - 2 atan(w)
    wc = np.roots([1, 0, 1, -k]).real[np.abs(np.roots([1, 0, 1, -k]).imag) < 1e-12][0]
    assert margins.gain_crossover_hz == pytest.approx(wc / (2 * math.pi), rel=1e-9)
    assert margins.phase_margin_deg == pytest.approx(90 - 2 * math.degrees(math.atan(wc)), abs=1e-7)
    assert margins.gain_reduction_margin_db is None
    # k beyond 2 is unstable
    assert not closed_loop_stability(tf([2.1], [1, 2, 1, 0])).stable
    assert closed_loop_stability(tf([1.9], [1, 2, 1, 0])).stable


def test_integrator_with_dead_time_margins_and_pade_stability() -> None:
    # L = k e^{-sT} / s: PM = 90 deg - k T rad; phase crossover at w T = pi/2 with |L| = 2 k T / pi.
    k, T = 40.0, 0.01
    margins, stability = lti_loop_margins(tf([k], [1, 0]), dead_time_s=T)
    assert stability.stable
    assert margins.gain_crossover_hz == pytest.approx(k / (2 * math.pi), rel=1e-9)
    assert margins.phase_margin_deg == pytest.approx(90 - math.degrees(k * T), abs=1e-7)
    assert margins.phase_crossover_hz == pytest.approx(1 / (4 * T), rel=1e-9)
    assert margins.gain_margin_db == pytest.approx(20 * math.log10(math.pi / (2 * k * T)), abs=1e-7)
    # exact limit k T = pi/2; the Pade closed-loop poles see it on the right side
    assert closed_loop_stability(tf([1.55 / T], [1, 0]), T).stable
    assert not closed_loop_stability(tf([1.60 / T], [1, 0]), T).stable


def test_conditionally_stable_loop_reports_the_gain_reduction_margin() -> None:
    # L = k (s + 1)^2 / s^3: s^3 + k s^2 + 2 k s + k is stable iff k > 1/2 (Routh), for every larger k.
    k = 2.0
    margins, stability = lti_loop_margins(tf([k, 2 * k, k], [1, 0, 0, 0]))
    assert stability.stable
    assert margins.gain_margin_db == math.inf and margins.phase_crossover_hz is None
    assert margins.gain_reduction_margin_db == pytest.approx(20 * math.log10(k / 0.5), abs=1e-7)
    assert not closed_loop_stability(tf([0.45, 0.9, 0.45], [1, 0, 0, 0])).stable
    assert closed_loop_stability(tf([0.55, 1.1, 0.55], [1, 0, 0, 0])).stable


def test_discrete_loop_with_delay_states_and_the_nyquist_endpoint() -> None:
    T = 1e-3
    # L = K T / (z - 1): pole 1 - K T, stable iff K T < 2; L(-1) = -K T / 2 is the phase crossing at Nyquist.
    kt = 0.5
    margins, stability = lti_loop_margins(tf([kt], [1, -1], T))
    assert stability.stable
    assert margins.phase_crossover_hz == pytest.approx(0.5 / T)
    assert margins.gain_margin_db == pytest.approx(20 * math.log10(2 / kt), abs=1e-9)
    # one sample of dead time: z (z - 1) + K T = 0 is stable iff K T < 1
    margins, stability = lti_loop_margins(tf([kt], [1, -1], T), dead_time_s=T)
    assert stability.stable
    assert margins.gain_margin_db == pytest.approx(20 * math.log10(1 / kt), abs=1e-7)
    assert not closed_loop_stability(tf([1.05], [1, -1], T), T).stable
    with pytest.raises(ValueError, match="not a multiple"):
        delay_system(1.5e-3, dt=1e-3)


def test_exactly_cancelled_undamped_mode_is_hidden_not_unstable() -> None:
    w = 2 * math.pi * 50
    plant = tf([1.0], [1, 0, w**2])                       # undamped resonance
    controller = tf([100.0, 0.0, 100.0 * w**2], [1, 20, 100, 0])  # (s^2 + w^2) 100 / (s (s + 10)^2)
    n1, n2 = plant.n_states, controller.n_states
    A = np.block([[plant.A, np.zeros((n1, n2))], [controller.B @ plant.C, controller.A]])
    loop = StateSpace(A, np.vstack([plant.B, controller.B @ plant.D]),
                      np.hstack([controller.D @ plant.C, controller.C]), controller.D @ plant.D)
    stability = closed_loop_stability(loop)
    assert stability.stable and not stability.internally_stable
    np.testing.assert_allclose(np.sort(np.abs(stability.hidden.imag)), [w, w], rtol=1e-8)
    # L = 100 / (s (s + 10)^2) is stable below k = 2000: GM = 20 log10(2000 / 100)
    margins, _ = lti_loop_margins(loop)
    assert margins.gain_margin_db == pytest.approx(20 * math.log10(20.0), abs=1e-6)


def test_array_input_interpolates_close_to_the_refined_values() -> None:
    loop = tf([0.5], [1, 2, 1, 0])
    f = np.logspace(-3, 2, 4000)
    exact, _ = lti_loop_margins(loop, frequency_hz=f)
    approx = loop_margins(f, loop_frequency_response(loop, f), stable=True)
    assert approx.gain_margin_db == pytest.approx(exact.gain_margin_db, abs=1e-4)
    assert approx.phase_margin_deg == pytest.approx(exact.phase_margin_deg, abs=1e-3)
    with pytest.raises(ValueError):
        loop_margins(f[::-1], loop_frequency_response(loop, f), stable=True)


def test_as_dict_is_the_json_form_with_inf_as_string() -> None:
    margins, _ = lti_loop_margins(tf([2.0, 4.0, 2.0], [1, 0, 0, 0]))
    d = margins.as_dict()
    assert list(d) == KEYS
    text = json.dumps(jsonable(d))
    assert json.loads(text)["gain_margin_db"] == "inf"
    assert json.loads(text)["phase_crossover_hz"] is None
