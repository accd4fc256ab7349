"""Discretization: ZOH and Tustin (000 Sec. 2.5, 002 eq. (3)-(4)) against scipy and theory."""

from __future__ import annotations

import math

import numpy as np
import pytest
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
