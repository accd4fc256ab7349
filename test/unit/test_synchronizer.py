"""000 Ch. 3's dead-time compensating observer and the master's prediction (no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stage_cell.core.discretize import zoh_matrices
from stage_cell.core.synchronizer import dead_time_observer, dead_time_output, prediction_horizon, prediction_matrices

T_Y = 1e-3  # 000 eq. (3.20)
# A ball-screw master P_m = b / (s^2 + a s) (eq. (3.21)) with states [y, y'] (eq. (3.24)); numbers chosen
A_C = np.array([[0.0, 1.0], [0.0, -4.0]])
B_C = np.array([0.0, 25.0])
C_C = np.array([1.0, 0.0])


def test_the_output_through_the_dead_time() -> None:
    """eq. (3.10)-(3.11): T_d = T_y samples the state one period back exactly; T_d = T_y / 2 half a period on."""
    assert dead_time_output(A_C, B_C, C_C, T_Y, 0.0) == (0, pytest.approx(C_C), 0.0)
    n_d, c_d, d_d = dead_time_output(A_C, B_C, C_C, T_Y, T_Y)  # eq. (3.26): T_dim = T_y
    assert n_d == 1 and d_d == 0.0
    np.testing.assert_allclose(c_d, C_C, rtol=0, atol=1e-15)
    n_d, c_d, d_d = dead_time_output(A_C, B_C, C_C, T_Y, 0.5 * T_Y)
    phi, gamma = zoh_matrices(A_C, B_C.reshape(2, 1), 0.5 * T_Y)
    assert n_d == 1
    np.testing.assert_allclose(c_d, C_C @ phi, rtol=1e-14)
    assert d_d == pytest.approx(float(C_C @ gamma[:, 0]), rel=1e-14)
    assert dead_time_output(A_C, B_C, C_C, T_Y, 2.5 * T_Y)[0] == 3


def test_observer_error_obeys_eq_3_13_with_the_chosen_eigenvalues() -> None:
    """000 Sec. 3.6: eigenvalues of A^n - A^{n-1} H c_d at multiple roots of 100 Hz; the error follows them."""
    for T_d in (T_Y, 2 * T_Y, 1.5 * T_Y):
        observer = dead_time_observer(A_C, B_C, C_C, T_Y, T_d, 100.0)
        n = observer.n_d
        z = math.exp(-2 * math.pi * 100.0 * n * T_Y)
        # the characteristic polynomial is (s - z)^2 (repeated roots: compare coefficients, not roots)
        np.testing.assert_allclose(np.poly(observer.error_matrix()), np.poly([z, z]), rtol=1e-9, atol=1e-12)
        # simulate the master (x[k] = the state at k T_y + T_d, as in 000 Sec. 3.4.2) and the observer
        rng = np.random.default_rng(3)
        u = rng.normal(size=60)
        x = [np.array([1e-3, -2e-3])]
        for k in range(len(u)):
            x.append(observer.A @ x[-1] + observer.b * u[k])
        estimates = {k: np.zeros(2) for k in range(n)}  # x_hat[0 .. n-1] = 0: the initial errors
        for k in range(n, len(u)):
            y = observer.c_d @ x[k - n] + observer.d_d * u[k - n]  # eq. (3.9)
            estimates[k] = observer.estimate(estimates[k - n], u[k - n:k], y)
        for k in range(n, len(u)):
            expected = observer.error_matrix() @ (x[k - n] - estimates[k - n])  # eq. (3.13)
            np.testing.assert_allclose(x[k] - estimates[k], expected, rtol=1e-9, atol=1e-15)
        assert np.abs(x[len(u) - 1] - estimates[len(u) - 1]).max() < 1e-6 * np.abs(x[0]).max()


def test_an_unobservable_output_is_rejected() -> None:
    with pytest.raises(ValueError, match="not observable"):
        dead_time_observer(A_C, B_C, np.array([0.0, 1.0]), T_Y, T_Y, 100.0)  # a speed says nothing of the position


@pytest.mark.parametrize(("N", "sigma"), [(1, 0.0), (2, 0.0), (1, 0.4), (0, 0.7)])
def test_the_prediction_is_the_plant_stepped_ahead(N: int, sigma: float) -> None:
    """eq. (3.14)-(3.19): u_1 (the applied input) over the first period, the nominal inputs after it."""
    A_dm, B_dm = prediction_matrices(A_C, B_C, T_Y, N, sigma)
    x0 = np.array([2e-3, 0.05])
    u = np.array([0.3, -0.2, 0.1])[: N + 1]
    x = x0.copy()
    for j in range(N):  # one ZOH step per period, in the order of eq. (3.19)
        phi, gamma = zoh_matrices(A_C, B_C.reshape(2, 1), T_Y)
        x = phi @ x + gamma[:, 0] * u[j]
    if sigma > 0:
        phi, gamma = zoh_matrices(A_C, B_C.reshape(2, 1), sigma * T_Y)
        x = phi @ x + gamma[:, 0] * u[N]
    np.testing.assert_allclose(A_dm @ x0 + B_dm @ u, x, rtol=1e-12, atol=1e-18)


def test_the_horizon_of_the_experiment() -> None:
    """000 eq. (3.23), (3.26): n_s = 2, T_dim = T_y, T_dis = 0: one period ahead."""
    assert prediction_horizon(2, T_Y, 0.0, T_Y) == (1, 0.0)
    assert prediction_horizon(2, T_Y, 0.5e-3, 0.0) == (2, pytest.approx(0.5))
    with pytest.raises(ValueError, match="negative"):
        prediction_horizon(1, T_Y, 0.0, 3 * T_Y)
