"""Discretization: ZOH and Tustin (000 Sec. 2.5, 002 eq. (3)-(4)) against scipy and theory."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete

from stage_cell.core.discretize import tustin, zoh, zoh_matrices
from stage_cell.core.lti import StateSpace

PERIOD_S = 1e-3


def _random_stable_system(seed: int = 7) -> StateSpace:
    """3 states, 2 inputs, 2 outputs, all poles at Re <= -1, nonzero feedthrough."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(3, 3)) * 20.0
    A -= (np.max(np.linalg.eigvals(A).real) + 1.0) * np.eye(3)
    assert np.all(np.linalg.eigvals(A).real < 0)
    return StateSpace(A, rng.normal(size=(3, 2)), rng.normal(size=(2, 3)), rng.normal(size=(2, 2)))


def _assert_matrices_close(actual: np.ndarray, expected: np.ndarray, rtol: float) -> None:
    scale = max(np.max(np.abs(expected)), 1.0)
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale)


def _continuous_response(system: StateSpace, f_hz: float) -> np.ndarray:
    s = 2j * math.pi * f_hz
    return system.C @ np.linalg.solve(s * np.eye(system.n_states) - system.A, system.B) + system.D


def _discrete_response(system: StateSpace, f_hz: float) -> np.ndarray:
    z = np.exp(2j * math.pi * f_hz * system.dt)
    return system.C @ np.linalg.solve(z * np.eye(system.n_states) - system.A, system.B) + system.D


def test_zoh_matches_scipy_cont2discrete() -> None:
    system = _random_stable_system()
    Ad, Bd, Cd, Dd, dt = cont2discrete((system.A, system.B, system.C, system.D), PERIOD_S, method="zoh")
    discrete = zoh(system, PERIOD_S)
    assert discrete.dt == PERIOD_S
    for actual, expected in ((discrete.A, Ad), (discrete.B, Bd), (discrete.C, Cd), (discrete.D, Dd)):
        _assert_matrices_close(actual, expected, 1e-12)
    Am, Bm = zoh_matrices(system.A, system.B, PERIOD_S)
    _assert_matrices_close(Am, Ad, 1e-12)
    _assert_matrices_close(Bm, Bd, 1e-12)


def test_zoh_is_the_exact_held_input_solution() -> None:
    """002 eq. (3)-(4): A_s = e^{A T}, b_s = int_0^T e^{A tau} b dtau.

    b_s by quadrature, independent of the exponential of the augmented matrix [[A, B], [0, 0]] T.
    """
    from scipy.integrate import quad_vec
    from scipy.linalg import expm

    system = _random_stable_system(3)
    discrete = zoh(system, PERIOD_S)
    _assert_matrices_close(discrete.A, expm(system.A * PERIOD_S), 1e-12)
    integral, _ = quad_vec(lambda tau: expm(system.A * tau) @ system.B, 0.0, PERIOD_S, epsabs=1e-16, epsrel=1e-13)
    _assert_matrices_close(discrete.B / PERIOD_S, integral / PERIOD_S, 1e-10)


def test_tustin_matches_scipy_bilinear() -> None:
    system = _random_stable_system()
    Ad, Bd, Cd, Dd, dt = cont2discrete((system.A, system.B, system.C, system.D), PERIOD_S, method="bilinear")
    discrete = tustin(system, PERIOD_S)
    assert discrete.dt == PERIOD_S
    for actual, expected in ((discrete.A, Ad), (discrete.B, Bd), (discrete.C, Cd), (discrete.D, Dd)):
        _assert_matrices_close(actual, expected, 1e-12)


def test_tustin_without_prewarp_maps_frequency_by_tangent() -> None:
    """Plain Tustin: G_d(e^{j w T}) = G_c(j (2/T) tan(w T / 2))."""
    system = _random_stable_system()
    discrete = tustin(system, PERIOD_S)
    for f in (1.0, 50.0, 200.0, 450.0):
        warped_hz = (2.0 / PERIOD_S) * math.tan(math.pi * f * PERIOD_S) / (2 * math.pi)
        expected = _continuous_response(system, warped_hz)
        actual = _discrete_response(discrete, f)
        assert np.max(np.abs(actual - expected)) <= 1e-10 * np.max(np.abs(expected))


@pytest.mark.parametrize("prewarp_hz", [20.0, 150.0, 400.0])
def test_tustin_prewarp_matches_continuous_response_at_prewarp_frequency(prewarp_hz: float) -> None:
    system = _random_stable_system()
    discrete = tustin(system, PERIOD_S, prewarp_hz=prewarp_hz)
    expected = _continuous_response(system, prewarp_hz)
    actual = _discrete_response(discrete, prewarp_hz)
    assert np.max(np.abs(actual - expected)) <= 1e-10 * np.max(np.abs(expected))
    # The frequency-domain API agrees with the hand evaluation.
    np.testing.assert_allclose(discrete.frequency_response([prewarp_hz])[0], actual, rtol=1e-12, atol=0)
    # Without prewarp the response at that frequency is measurably different (the test discriminates).
    plain = _discrete_response(tustin(system, PERIOD_S), prewarp_hz)
    assert np.max(np.abs(plain - expected)) > 1e-6 * np.max(np.abs(expected))


def test_discretizing_a_discrete_system_raises() -> None:
    discrete = zoh(_random_stable_system(), PERIOD_S)
    with pytest.raises(ValueError, match="already discrete"):
        zoh(discrete, PERIOD_S)
    with pytest.raises(ValueError, match="already discrete"):
        tustin(discrete, PERIOD_S)


@pytest.mark.parametrize("period", [0.0, -1e-3, math.nan, math.inf])
def test_non_positive_or_non_finite_period_raises(period: float) -> None:
    system = _random_stable_system()
    with pytest.raises(ValueError, match="sampling period"):
        zoh(system, period)
    with pytest.raises(ValueError, match="sampling period"):
        tustin(system, period)


@pytest.mark.parametrize("prewarp_hz", [0.0, -5.0, 500.0, 800.0])
def test_prewarp_outside_zero_to_nyquist_raises(prewarp_hz: float) -> None:
    with pytest.raises(ValueError, match="prewarp"):
        tustin(_random_stable_system(), PERIOD_S, prewarp_hz=prewarp_hz)


# --------------------------------------------------------------------------------------------
# PWM hold (000 Sec. 5.4.1, eq. (5.3)-(5.4))

#: 000 Table 5.1 (rigid Nano-stage): L [H], R [Ohm], M [kg], B [N/(m/s)], K_t [N/A], K_e [V/(m/s)]
NANO_STAGE = {"L": 6.4e-3, "R": 13.1, "M": 14.3, "B": 22.8, "K_t": 28.5, "K_e": 9.5}
CARRIER_S = 0.2e-3  # 000 Sec. 5.2: 2 ms is ten carrier periods
V_DC = 60.0  # 000 Sec. 5.6


def _q_axis_model() -> StateSpace:
    """000 eq. (5.7)-(5.8): y / V_inv = K_t / (M L s^3 + (M R + L B) s^2 + (B R + K_e K_t) s), x = [y, y', y'']."""
    p = NANO_STAGE
    ml = p["M"] * p["L"]
    a1, a2 = (p["B"] * p["R"] + p["K_e"] * p["K_t"]) / ml, (p["M"] * p["R"] + p["L"] * p["B"]) / ml
    A = [[0, 1, 0], [0, 0, 1], [0, -a1, -a2]]
    return StateSpace(A, [[0], [0], [p["K_t"] / ml]], [[1, 0, 0]], [[0]], input_names=("V_inv",),
                      output_names=("y",))


def test_pwm_hold_is_eq_5_4() -> None:
    from scipy.linalg import expm

    from stage_cell.core.discretize import pwm_hold

    plant = _q_axis_model()
    model = pwm_hold(plant, CARRIER_S, V_DC)
    np.testing.assert_array_equal(model.C, plant.C)
    assert model.dt == CARRIER_S and model.input_names == ("V_inv_switching_time_s",)
    _assert_matrices_close(model.A, expm(plant.A * CARRIER_S), 1e-13)
    _assert_matrices_close(model.B, expm(plant.A * CARRIER_S / 2) @ plant.B * V_DC, 1e-13)


@pytest.mark.parametrize("share", [1e-3, 0.1, 0.5, 1.0, -0.3])
def test_a_centred_pulse_moves_the_state_as_its_exact_integral_and_eq_5_4_to_third_order(share: float) -> None:
    """The exact pulse (:func:`pwm_pulse_input_matrix`) against an ODE solver, and against the PWM-hold model's
    ``b_s Delta T``: they differ by ``e^{A T/2} A^2 b E Delta T^3 / 24`` to fifth order (the centred pulse has no
    second-order term), which is why eq. (5.4) is linear in the switching time."""
    from scipy.linalg import expm

    from stage_cell.core.discretize import pwm_hold, pwm_pulse_input_matrix

    plant = _q_axis_model()
    dT = share * CARRIER_S
    x0 = np.array([1e-6, 2e-4, -0.05])
    exact = pwm_pulse_input_matrix(plant.A, plant.B, CARRIER_S, V_DC, dT)[:, 0]
    on = ((CARRIER_S - abs(dT)) / 2, (CARRIER_S + abs(dT)) / 2)

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        u = V_DC * np.sign(dT) if on[0] <= t < on[1] else 0.0
        return plant.A @ x + plant.B[:, 0] * u

    end = x0
    for t0, t1 in ((0.0, on[0]), on, (on[1], CARRIER_S)):  # piecewise, so the solver never steps over an edge
        if t1 > t0:
            end = solve_ivp(rhs, (t0, t1), end, method="DOP853", rtol=1e-12, atol=1e-18).y[:, -1]
    np.testing.assert_allclose(end, expm(plant.A * CARRIER_S) @ x0 + exact, rtol=1e-9, atol=1e-15)
    linear = pwm_hold(plant, CARRIER_S, V_DC).B[:, 0] * dT
    cubic = expm(plant.A * CARRIER_S / 2) @ plant.A @ plant.A @ plant.B[:, 0] * V_DC * dT**3 / 24
    scale = np.abs(exact) + 1e-300
    assert np.max(np.abs(exact - linear - cubic) / scale) < 0.05 * max(np.max(np.abs(cubic) / scale), 1e-12) + 1e-9


def test_pwm_hold_refuses_feedthrough_a_bad_amplitude_and_a_pulse_longer_than_the_period() -> None:
    from stage_cell.core.discretize import pwm_hold, pwm_pulse_input_matrix

    plant = _q_axis_model()
    with pytest.raises(ValueError, match="feedthrough"):
        pwm_hold(StateSpace(plant.A, plant.B, plant.C, [[1.0]]), CARRIER_S, V_DC)
    for bad in (0.0, -60.0, math.nan):
        with pytest.raises(ValueError, match="amplitude"):
            pwm_hold(plant, CARRIER_S, bad)
    with pytest.raises(ValueError, match="exceeds the carrier period"):
        pwm_pulse_input_matrix(plant.A, plant.B, CARRIER_S, V_DC, 1.01 * CARRIER_S)
