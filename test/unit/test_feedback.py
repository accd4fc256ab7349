"""Tests of stage_cell.core.feedback (000 Sec. 2.5.1, 2.5.5, 2.9, 8.4.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import cont2discrete, place_poles

from stage_cell.core.discretize import zoh
from stage_cell.core.feedback import (
    disturbance_observer,
    observer_regulator,
    pid_continuous,
    pid_controller,
    pid_pole_placement,
    pppi_continuous,
    pppi_controller,
    regulator_gain,
)
from stage_cell.core.lti import DiscreteSimulator, StateSpace

T_U = 1.0 / 6000.0  # 000 Sec. 2.6: T_u = 1/6 ms
TWO_PI = 2 * np.pi

# PPI parameters (representative, not the text's tuned values)
PPI = dict(
    kp_pos=2 * np.pi * 10, lpf_hz=200.0, kv=300.0, integral_hz=5.0, lead_zero_hz=40.0, lead_pole_hz=400.0
)


def two_inertia(period_s: float = T_U) -> StateSpace:
    """ZOH mass-spring-mass: force on m1, states/outputs [v1, x1, v2, x2] (SI), resonance ~50 Hz."""
    m1, m2, c = 1.0, 2.0, 5.0
    k = (TWO_PI * 50.0) ** 2 * m1 * m2 / (m1 + m2)
    A = np.array(
        [
            [-c / m1, -k / m1, c / m1, k / m1],
            [1.0, 0.0, 0.0, 0.0],
            [c / m2, k / m2, -c / m2, -k / m2],
            [0.0, 0.0, 1.0, 0.0],
        ]
    )
    B = np.array([[1.0 / m1], [0.0], [0.0], [0.0]])
    names = ("v1", "x1", "v2", "x2")
    plant = StateSpace(A, B, np.eye(4), np.zeros((4, 1)), None, ("force",), names, names)
    return zoh(plant, period_s)


def tf_eval(num: np.ndarray, den: np.ndarray, point: complex) -> complex:
    return np.polyval(num, point) / np.polyval(den, point)


def assert_poly_equal(matrix: np.ndarray, targets: np.ndarray, rtol: float) -> None:
    """Characteristic polynomial of ``matrix`` has the roots ``targets`` (coefficient-wise, relative)."""
    got = np.real(np.poly(matrix))
    want = np.real(np.poly(targets))
    np.testing.assert_allclose(got, want, rtol=rtol, atol=rtol * np.max(np.abs(want)))


# ---------------------------------------------------------------------------------------------- P-PI


def cp_formula(s: complex) -> complex:
    return PPI["kp_pos"] / (1 + s / (TWO_PI * PPI["lpf_hz"]))


def cv_formula(s: complex) -> complex:
    wi, wz, wp = (TWO_PI * PPI[k] for k in ("integral_hz", "lead_zero_hz", "lead_pole_hz"))
    return PPI["kv"] * (1 + wi / s) * (1 + s / wz) / (1 + s / wp)


def test_pppi_continuous_matches_formula() -> None:
    sys_c = pppi_continuous(**PPI)
    assert sys_c.input_names == ("position_error", "velocity_error")
    assert sys_c.output_names == ("u",)
    assert sys_c.dt is None
    f = np.array([0.1, 1.0, 7.0, 40.0, 300.0, 2000.0])
    G = sys_c.frequency_response(f)
    for k, fk in enumerate(f):
        s = 1j * TWO_PI * fk
        np.testing.assert_allclose(G[k, 0, 0], cv_formula(s) * cp_formula(s), rtol=1e-10)
        np.testing.assert_allclose(G[k, 0, 1], cv_formula(s), rtol=1e-10)


def test_pppi_tustin_equals_continuous_at_warped_frequency() -> None:
    sys_d = pppi_controller(**PPI, period_s=T_U)
    assert sys_d.dt == T_U
    assert sys_d.input_names == ("position_error", "velocity_error")
    f = np.array([0.1, 1.0, 7.0, 40.0, 300.0, 1500.0, 2900.0])
    Gd = sys_d.frequency_response(f)
    warped = (2 / T_U) * np.tan(TWO_PI * f * T_U / 2) / TWO_PI  # Hz
    Gc = pppi_continuous(**PPI).frequency_response(warped)
    np.testing.assert_allclose(Gd, Gc, rtol=1e-9)
    # and it is not the unwarped response near Nyquist (the test can tell the maps apart)
    Gc_raw = pppi_continuous(**PPI).frequency_response(f[-1:])
    assert abs(Gd[-1, 0, 0] - Gc_raw[0, 0, 0]) > 1e-3 * abs(Gc_raw[0, 0, 0])


def test_pppi_parts_match_scipy_bilinear() -> None:
    wl = TWO_PI * PPI["lpf_hz"]
    wi, wz, wp = (TWO_PI * PPI[k] for k in ("integral_hz", "lead_zero_hz", "lead_pole_hz"))
    cp_num, cp_den = [PPI["kp_pos"] * wl], [1.0, wl]
    cv_num = PPI["kv"] * (wp / wz) * np.polymul([1.0, wi], [1.0, wz])
    cv_den = np.polymul([1.0, 0.0], [1.0, wp])
    cp_d = cont2discrete((cp_num, cp_den), T_U, method="bilinear")
    cv_d = cont2discrete((cv_num, cv_den), T_U, method="bilinear")
    sys_d = pppi_controller(**PPI, period_s=T_U)
    f = np.array([0.2, 3.0, 50.0, 700.0, 2500.0])
    G = sys_d.frequency_response(f)
    for k, fk in enumerate(f):
        z = np.exp(1j * TWO_PI * fk * T_U)
        cp_z = tf_eval(np.ravel(cp_d[0]), cp_d[1], z)
        cv_z = tf_eval(np.ravel(cv_d[0]), cv_d[1], z)
        np.testing.assert_allclose(G[k, 0, 0], cv_z * cp_z, rtol=1e-9)
        np.testing.assert_allclose(G[k, 0, 1], cv_z, rtol=1e-9)


def test_pppi_time_domain_sign() -> None:
    """A positive position error alone gives a positive, growing (integrating) command."""
    sim = DiscreteSimulator(pppi_controller(**PPI, period_s=T_U))
    u = [sim.step([1e-6, 0.0])[0] for _ in range(600)]
    assert u[0] > 0 and u[-1] > u[10] > 0


def test_pppi_without_integral() -> None:
    args = dict(PPI, integral_hz=0.0)
    sys_c = pppi_continuous(**args)
    assert sys_c.n_states == 2
    s = 1j * TWO_PI * 3.0
    wz, wp = TWO_PI * args["lead_zero_hz"], TWO_PI * args["lead_pole_hz"]
    want = args["kv"] * (1 + s / wz) / (1 + s / wp)
    np.testing.assert_allclose(sys_c.frequency_response(3.0)[0, 0, 1], want, rtol=1e-10)


# ---------------------------------------------------------------------------------------------- PID


def pid_closed_loop_poly(mass: float, visc: float, kp: float, ki: float, kd: float, tau: float) -> np.ndarray:
    """den_c den_p + num_c num_p for C_PID (eq. 8.3) and P_rigid (eq. 8.4), monic."""
    num_c = np.polyadd(
        np.polyadd(np.polymul([kp], [tau, 1.0, 0.0]), np.polymul([ki], [tau, 1.0])), [kd, 0.0, 0.0]
    )
    den_c = np.array([tau, 1.0, 0.0])
    den_p = np.array([mass, visc, 0.0])
    poly = np.polyadd(np.polymul(den_c, den_p), num_c)
    poly = np.trim_zeros(poly, "f")
    return poly / poly[0]


@pytest.mark.parametrize("mass, visc, bw", [(12.0, 0.0, 30.0), (12.0, 40.0, 30.0), (0.8, 3.0, 150.0)])
def test_pid_pole_placement_four_multiple_poles(mass: float, visc: float, bw: float) -> None:
    kp, ki, kd, tau = pid_pole_placement(mass, visc, bw)
    w = TWO_PI * bw
    np.testing.assert_allclose(
        pid_closed_loop_poly(mass, visc, kp, ki, kd, tau), np.poly([-w] * 4), rtol=1e-9
    )
    # 000 eq. (8.24): a_c1 = 1/tau_D = 4 w - C/M, a_alpha2 = 6 w^2 - (C/M) a_c1
    a_c1 = 4 * w - visc / mass
    np.testing.assert_allclose(1 / tau, a_c1, rtol=1e-12)
    np.testing.assert_allclose((kp * tau + kd) / (mass * tau), 6 * w**2 - visc / mass * a_c1, rtol=1e-12)
    np.testing.assert_allclose(ki / (mass * tau), w**4, rtol=1e-12)


def test_pid_pole_placement_ideal_derivative() -> None:
    mass, visc, bw = 5.0, 12.0, 20.0
    kp, ki, kd, tau = pid_pole_placement(mass, visc, bw, tau_d_s=0.0)
    assert tau == 0.0
    w = TWO_PI * bw
    np.testing.assert_allclose(
        pid_closed_loop_poly(mass, visc, kp, ki, kd, 0.0), np.poly([-w] * 3), rtol=1e-9
    )


def test_pid_pole_placement_given_filter() -> None:
    mass, visc, bw, tau = 5.0, 12.0, 20.0, 1e-3
    kp, ki, kd, tau_out = pid_pole_placement(mass, visc, bw, tau_d_s=tau)
    assert tau_out == tau
    w = TWO_PI * bw
    p4 = 1 / tau + visc / mass - 3 * w
    np.testing.assert_allclose(
        pid_closed_loop_poly(mass, visc, kp, ki, kd, tau), np.poly([-w, -w, -w, -p4]), rtol=1e-9
    )
    # passing the default filter reproduces the default design
    default = pid_pole_placement(mass, visc, bw)
    np.testing.assert_allclose(pid_pole_placement(mass, visc, bw, tau_d_s=default[3]), default, rtol=1e-12)
    with pytest.raises(ValueError, match="too slow"):
        pid_pole_placement(mass, visc, bw, tau_d_s=1.0)


def test_pid_controller_is_tustin_of_eq_8_3() -> None:
    kp, ki, kd, tau = pid_pole_placement(12.0, 40.0, 30.0)
    T = 1e-3
    f = np.array([0.5, 10.0, 100.0, 450.0])
    warped_w = (2 / T) * np.tan(TWO_PI * f * T / 2)
    for tau_d in (tau, 0.0):
        sys_d = pid_controller(kp, ki, kd, tau_d, T)
        assert sys_d.input_names == ("position_error",) and sys_d.output_names == ("u",)
        G = sys_d.frequency_response(f)[:, 0, 0]
        s = 1j * warped_w
        want = kp + ki / s + kd * s / (tau_d * s + 1)
        np.testing.assert_allclose(G, want, rtol=1e-9)
    G_c = pid_continuous(kp, ki, kd, tau).frequency_response([3.0])[0, 0, 0]
    s = 1j * TWO_PI * 3.0
    np.testing.assert_allclose(G_c, kp + ki / s + kd * s / (tau * s + 1), rtol=1e-12)


def test_pid_discrete_closed_loop_on_rigid_plant_is_stable() -> None:
    mass, visc, bw, T = 12.0, 40.0, 30.0, 1.0 / 6000
    kp, ki, kd, tau = pid_pole_placement(mass, visc, bw)
    plant = zoh(
        StateSpace([[-visc / mass, 0.0], [1.0, 0.0]], [[1.0 / mass], [0.0]], [[0.0, 1.0]], [[0.0]]), T
    )
    ctrl = pid_controller(kp, ki, kd, tau, T)
    # u = C e, e = -y (D_plant = 0)
    A_cl = np.block(
        [
            [plant.A - plant.B @ ctrl.D @ plant.C, plant.B @ ctrl.C],
            [-ctrl.B @ plant.C, ctrl.A],
        ]
    )
    eig = np.linalg.eigvals(A_cl)
    assert np.max(np.abs(eig)) < 1.0
    # close to the continuous design: 4 poles near exp(-w T)
    np.testing.assert_allclose(np.abs(eig), np.exp(-TWO_PI * bw * T), rtol=0.05)


# ---------------------------------------------------------------------------------------------- DOB


@pytest.mark.parametrize("output", ["x1", "x2"])
def test_dob_error_dynamics_repeated_poles(output: str) -> None:
    plant = two_inertia()
    dob = disturbance_observer(plant, output, 100.0)
    A_f, b_f, c_f, H_f = dob.observer_matrices()
    n = plant.n_states
    np.testing.assert_array_equal(A_f[:n, :n], plant.A)
    np.testing.assert_array_equal(A_f[:n, n], plant.B[:, 0])
    np.testing.assert_array_equal(A_f[n], np.r_[np.zeros(n), 1.0])
    np.testing.assert_array_equal(b_f, np.vstack([plant.B, [[0.0]]]))
    np.testing.assert_array_equal(c_f, np.r_[plant.C[plant.output_index(output)], 0.0][None, :])
    z = np.exp(-TWO_PI * 100.0 * T_U)
    assert_poly_equal(A_f - H_f @ c_f, np.full(n + 1, z), rtol=1e-8)
    assert dob.state_names == ("v1", "x1", "v2", "x2", "d")


def test_dob_distinct_poles_match_place_poles() -> None:
    plant = two_inertia()
    freqs = [60.0, 80.0, 100.0, 130.0, 170.0]
    dob = disturbance_observer(plant, "x2", freqs)
    A_f, _, c_f, H_f = dob.observer_matrices()
    targets = np.exp(-TWO_PI * np.array(freqs) * T_U)
    eig = np.sort(np.linalg.eigvals(A_f - H_f @ c_f).real)
    np.testing.assert_allclose(eig, np.sort(targets), rtol=1e-8)
    # single-output gain is unique: same as scipy's on the dual pair
    H_ref = place_poles(A_f.T, c_f.T, targets).gain_matrix.T
    np.testing.assert_allclose(H_f, H_ref, rtol=1e-6)


def test_dob_step_returns_estimate_before_update() -> None:
    dob = disturbance_observer(two_inertia(), "x1", 100.0)
    A_f, b_f, c_f, H_f = dob.observer_matrices()
    first = dob.step(0.5, 2e-6)
    np.testing.assert_array_equal(first, np.zeros(5))
    np.testing.assert_allclose(dob.x_hat, b_f[:, 0] * 0.5 + H_f[:, 0] * 2e-6, rtol=1e-14)
    second = dob.step([0.0], 0.0)
    np.testing.assert_allclose(second, b_f[:, 0] * 0.5 + H_f[:, 0] * 2e-6, rtol=1e-14)
    assert dob.disturbance_estimate == dob.x_hat[-1]
    dob.reset()
    assert not np.any(dob.x_hat)
    with pytest.raises(ValueError):
        dob.step([1.0, 2.0], 0.0)


@pytest.mark.parametrize("output", ["x1", "x2"])
def test_dob_estimates_constant_input_disturbance(output: str) -> None:
    """d_hat -> d on a ZOH two-inertia plant with a constant input disturbance and a known input.

    With all 5 observer poles at one place the error decays like ``(t/tau)^4 e^{-t/tau}``, so after
    20 time constants it is still ~1e-5..1e-4 of the initial error; the 1e-6 bound is checked at
    30 time constants, and the whole error trajectory is checked against ``(A_f - H_f c_f)^k e0``.
    """
    plant = two_inertia()
    pole_hz = 100.0
    dob = disturbance_observer(plant, output, pole_hz)
    A_err = dob.error_dynamics()
    d_true = 0.7  # N, step-type friction
    row = plant.output_index(output)
    tau = 1.0 / (TWO_PI * pole_hz)
    steps = int(np.ceil(30 * tau / T_U))
    x = np.zeros(plant.n_states)
    err_pred = np.r_[np.zeros(plant.n_states), d_true]  # x_e[0] - x_hat[0]
    d_err = []
    for k in range(steps + 1):
        u = 0.3 * np.sin(TWO_PI * 20.0 * k * T_U)  # known applied input
        y = plant.C[row] @ x
        x_hat = dob.step(u, y)
        np.testing.assert_allclose(np.r_[x, d_true] - x_hat, err_pred, rtol=0, atol=1e-9 * d_true)
        d_err.append(abs(x_hat[-1] - d_true))
        x = plant.A @ x + plant.B[:, 0] * (u + d_true)
        err_pred = A_err @ err_pred
    assert d_err[-1] < 1e-6 * d_true
    # 20 time constants: at most the repeated-pole transient (bounded generously by 1e-3)
    assert d_err[int(np.ceil(20 * tau / T_U))] < 1e-3 * d_true
    # not trivially converged early: after 2 time constants the error is still large
    assert d_err[int(2 * tau / T_U)] > 1e-2 * d_true
    # the plant state is estimated too
    np.testing.assert_allclose(dob.state_estimate, x, rtol=0, atol=1e-6 * np.max(np.abs(x)))


def test_dob_distinct_poles_converge_in_20_time_constants() -> None:
    """With distinct poles (slowest 100 Hz) d_hat is within 1e-6 after 20 slowest time constants."""
    plant = two_inertia()
    freqs = [100.0, 200.0, 300.0, 400.0, 500.0]
    dob = disturbance_observer(plant, "x1", freqs)
    d_true = -1.3
    tau = 1.0 / (TWO_PI * min(freqs))
    x = np.zeros(plant.n_states)
    for _ in range(int(np.ceil(20 * tau / T_U)) + 1):
        x_hat = dob.step(0.0, plant.C[1] @ x)
        x = plant.A @ x + plant.B[:, 0] * d_true
    assert abs(x_hat[-1] - d_true) < 1e-6 * abs(d_true)


@pytest.mark.parametrize("output", ["v1", "v2"])
def test_dob_unobservable_output_raises(output: str) -> None:
    # the common position (rigid mode) is invisible from a velocity
    with pytest.raises(ValueError, match=f"not observable from output '{output}'"):
        disturbance_observer(two_inertia(), output, 100.0)
    with pytest.raises(ValueError, match=f"not observable from output '{output}'"):
        observer_regulator(two_inertia(), output, 100.0, 30.0)


def test_dob_bad_arguments() -> None:
    plant = two_inertia()
    with pytest.raises(ValueError, match="need 1 or 5"):
        disturbance_observer(plant, "x1", [100.0, 120.0])
    with pytest.raises(ValueError, match="out of range"):
        disturbance_observer(plant, "x1", 100.0, disturbance_input=1)
    with pytest.raises(KeyError):
        disturbance_observer(plant, "nope", 100.0)
    with pytest.raises(ValueError, match="discrete"):
        disturbance_observer(StateSpace([[0.0]], [[1.0]], [[1.0]], [[0.0]]), "y0", 100.0)


# ------------------------------------------------------------------------------- observer + regulator


def closed_loop(plant_A: np.ndarray, plant_B: np.ndarray, c: np.ndarray, ctrl: StateSpace) -> np.ndarray:
    """Plant x+ = A x + B u, y = c x with u = C2 e, e = r - y (r = 0)."""
    return np.block(
        [
            [plant_A - plant_B @ ctrl.D @ c, plant_B @ ctrl.C],
            [-ctrl.B @ c, ctrl.A],
        ]
    )


@pytest.mark.parametrize("output", ["x1", "x2"])
def test_observer_regulator_closed_loop_eigenvalues(output: str) -> None:
    plant = two_inertia()
    obs_hz, reg_hz = 100.0, 30.0
    ctrl = observer_regulator(plant, output, obs_hz, reg_hz)
    assert ctrl.input_names == ("position_error",) and ctrl.output_names == ("u",)
    assert ctrl.dt == T_U and ctrl.n_states == 5
    n = plant.n_states
    z_obs = np.full(n + 1, np.exp(-TWO_PI * obs_hz * T_U))
    z_reg = np.full(n, np.exp(-TWO_PI * reg_hz * T_U))
    F_p = regulator_gain(plant, reg_hz)
    assert_poly_equal(plant.A + plant.B @ F_p, z_reg, rtol=1e-8)
    np.testing.assert_allclose(ctrl.C, np.hstack([F_p, [[-1.0]]]), rtol=1e-14)
    c = plant.C[[plant.output_index(output)]]
    A_cl = closed_loop(plant.A, plant.B, c, ctrl)
    assert np.max(np.abs(np.linalg.eigvals(A_cl))) < 1.0
    assert_poly_equal(A_cl, np.r_[z_reg, z_obs], rtol=1e-8)
    # with the disturbance as a plant state, the uncontrollable mode z = 1 is added
    dob = disturbance_observer(plant, output, obs_hz)
    A_f, b_f, c_f, _ = dob.observer_matrices()
    A_cl_aug = closed_loop(A_f, b_f, c_f, ctrl)
    assert_poly_equal(A_cl_aug, np.r_[z_reg, z_obs, 1.0], rtol=1e-8)


def test_observer_regulator_distinct_poles() -> None:
    plant = two_inertia()
    obs = [70.0, 90.0, 110.0, 130.0, 150.0]
    reg = [20.0, 25.0, 30.0, 35.0]
    ctrl = observer_regulator(plant, "x2", obs, reg)
    c = plant.C[[plant.output_index("x2")]]
    eig = np.sort(np.linalg.eigvals(closed_loop(plant.A, plant.B, c, ctrl)).real)
    want = np.sort(np.exp(-TWO_PI * np.array(obs + reg) * T_U))
    np.testing.assert_allclose(eig, want, rtol=1e-7)


def test_observer_regulator_rejects_step_disturbance() -> None:
    """F_d = -1 cancels the estimated input disturbance: y -> 0 and u -> -d."""
    plant = two_inertia()
    ctrl = observer_regulator(plant, "x2", 100.0, 30.0)
    sim = DiscreteSimulator(ctrl)
    d_true = 0.7
    row = plant.output_index("x2")
    x = np.zeros(plant.n_states)
    peak = 0.0
    for _ in range(int(0.5 / T_U)):
        y = plant.C[row] @ x
        peak = max(peak, abs(y))
        u = sim.step([-y])[0]  # e = y_o - y with y_o = 0
        x = plant.A @ x + plant.B[:, 0] * (u + d_true)
    assert peak > 1e-7  # the disturbance did move the table
    assert abs(plant.C[row] @ x) < 1e-9 * peak
    np.testing.assert_allclose(u, -d_true, rtol=1e-8)



def test_the_current_pi_makes_the_sampled_winding_a_first_order_loop_at_its_bandwidth() -> None:
    """000 Sec. 5.3.2: the current loop "first-order system whose band frequency was 1 kHz", at 5 kHz. On the
    sampled winding (a pulse centred in each period, 000 eq. (5.4): ``i[k+1] = a i[k] + b u[k]``) the PI
    ``K (z - a) / (z - 1)`` cancels the pole and closes the loop at ``e^{-w_c T}``: the step response is
    ``1 - e^{-w_c k T}`` at every sample (a Tustin PI of the continuous design would overshoot by 23 %)."""
    from stage_cell.core.feedback import current_pi

    L, R, T = 6.4e-3, 13.1, 0.2e-3
    k = 60.0 / T  # V_dc / T_u: volts per second of switching time
    c = current_pi(L, R, 1000.0, k, T)
    a, b = math.exp(-R * T / L), math.exp(-R * T / (2 * L)) * k * T / L
    i, x, response = 0.0, np.zeros(1), []
    for _ in range(12):
        response.append(i)
        e = 1.0 - i
        u = float((c.C @ x + c.D[:, 0] * e)[0])
        x = c.A @ x + c.B[:, 0] * e
        i = a * i + b * u
    expected = [1 - math.exp(-2 * math.pi * 1000.0 * n * T) for n in range(12)]
    np.testing.assert_allclose(response, expected, rtol=1e-12, atol=1e-14)
