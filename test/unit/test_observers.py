"""Tests of stage_cell.core.observers: moving difference, minimum/full-order observers, LSSCO (000 Ch. 7).

No assertion here is against a Table 7.2 number: they check identities of 000 eq. (7.1)-(7.19) and
the qualitative Fig. 7.6 / 7.9 property (reproduction: predicted, not fitted). Where the poles
223 Hz / 1.5 Hz and 830 Hz appear they are inputs -- the config's values, fitted from Table 7.2
rows 1-2 -- not results (see test/unit/test_design_lssco.py for the table itself).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from stage_cell.blocks.servo import ServoBlock
from stage_cell.core import observers as obs
from stage_cell.engine.offline import run_offline
from stage_cell.scenario import build_servo, load_scenario

T_U = 1.0 / 2000.0  # 000 Table 7.1
M, B = 14.3, 22.8   # 000 Table 7.1
TWO_PI = 2 * np.pi


@pytest.fixture(scope="module")
def plant() -> obs.AugmentedPlant:
    return obs.single_mass_plant(M, B, T_U)


def exact_run(
    plant: obs.AugmentedPlant, ticks: int, seed: int = 1, n_di: int = 0, x0: tuple[float, ...] = (0.0, 0.0, 0.05),
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact sampled augmented plant with a random input: (states x[k], commanded u[k], y[k] = x_0[k])."""
    rng = np.random.default_rng(seed)
    u = rng.normal(0.0, 0.05, ticks)
    applied = np.concatenate([np.zeros(n_di), u])[:ticks]
    x = np.array(x0, dtype=float)
    states = np.empty((ticks, 3))
    for k in range(ticks):
        states[k] = x
        x = plant.A_s @ x + plant.b_s * applied[k]
    return states, u, applied, states[:, 0].copy()


def test_single_mass_plant_is_eq_7_20_augmented_by_eq_7_9(plant: obs.AugmentedPlant) -> None:
    expected = np.array([[0.0, 1.0, 0.0], [0.0, -B / M, -1.0 / M], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(plant.A_c, expected)
    np.testing.assert_array_equal(plant.b_c, [0.0, 1.0 / M, 0.0])
    np.testing.assert_array_equal(plant.c_c, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(plant.A_s, expm(expected * T_U), rtol=1e-13, atol=1e-16)
    # a constant d decelerates like a negative force (b_cp (u - d), eq. (7.6))
    np.testing.assert_allclose(plant.A_s[:2, 2], -plant.b_s[:2], rtol=1e-12)


@pytest.mark.parametrize("N", [1, 3, 4])
def test_multirate_model_equals_N_short_steps(plant: obs.AugmentedPlant, N: int) -> None:
    A, Bm = obs.multirate_model(plant.A_s, plant.b_s, N)
    rng = np.random.default_rng(N)
    x0, u = rng.normal(size=3), rng.normal(size=N)
    x = x0.copy()
    for uk in u:
        x = plant.A_s @ x + plant.b_s * uk
    np.testing.assert_allclose(A @ x0 + Bm @ u, x, rtol=1e-12, atol=1e-15)
    A1, B1 = obs.dead_time_model(plant.A_s, plant.b_s, N)
    np.testing.assert_array_equal(A1, A)
    np.testing.assert_array_equal(B1, Bm)


def test_moving_difference_is_the_velocity_N_over_2_samples_earlier() -> None:
    t = np.arange(50) * T_U
    a, b = 3.0, -0.2
    y = a * t**2 + b * t  # v(t) = 2 a t + b; a central difference is exact for a parabola
    for N in (1, 4):
        v = obs.moving_difference(y, N, T_U)
        k = np.arange(N, 50)
        np.testing.assert_allclose(v[k], 2 * a * (k - N / 2) * T_U + b, rtol=1e-9)
        stepper = obs.MovingDifference(N, T_U)
        np.testing.assert_allclose([stepper.step(val) for val in y], v, rtol=1e-12, atol=1e-15)
    # eq. (7.4): zeros at multiples of 1/(N T_u); gain 1 (2 pi f)^-1 ... at low frequency
    md = obs.MovingDifference(4, T_U)
    assert abs(md.frequency_response([500.0])[0]) < 1e-9
    np.testing.assert_allclose(abs(md.frequency_response([0.01])[0]), TWO_PI * 0.01, rtol=1e-6)


@pytest.mark.parametrize("N", [1, 4])
def test_minimum_order_error_obeys_designed_dynamics(plant: obs.AugmentedPlant, N: int) -> None:
    poles = [obs.discrete_pole(f, N * T_U) for f in (120.0, 7.0)]
    design = obs.minimum_order_observer(plant, N, poles)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(design.error_dynamics()).real), np.sort(poles), rtol=1e-9)
    est = obs.StateEstimator(design, plant)
    states, u, _, y = exact_run(plant, 200)
    x_hat = est.run(y, u)
    np.testing.assert_allclose(x_hat[:, 0], states[:, 0], rtol=0, atol=1e-15)  # position passes through D_hat
    err = states[:, 1:] - x_hat[:, 1:]
    # e[k] = A_hat e[k - N] exactly (000 eq. (7.15)-(7.16) with the moving update)
    predicted = err[:-N] @ design.F_s.T
    np.testing.assert_allclose(err[N:], predicted, rtol=1e-8, atol=1e-12 * np.abs(err).max())
    assert np.abs(err[0]).max() > 1e-3  # the initial d error is really there


def test_full_order_error_obeys_designed_dynamics(plant: obs.AugmentedPlant) -> None:
    poles = [obs.discrete_pole(f, T_U) for f in (120.0, 7.0, 400.0)]
    design = obs.full_order_observer(plant, 1, poles)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(design.F_s).real), np.sort(poles), rtol=1e-9)
    states, u, _, y = exact_run(plant, 200)
    x_hat = obs.StateEstimator(design, plant).run(y, u)
    err = states - x_hat
    np.testing.assert_allclose(err[1:], err[:-1] @ design.F_s.T, rtol=1e-8, atol=1e-12 * np.abs(err).max())


@pytest.mark.parametrize("N", [1, 4])
def test_lssco_chain_is_the_long_sampling_observer_of_eq_7_15(plant: obs.AugmentedPlant, N: int) -> None:
    """Every N-th estimate of the moving update equals eq. (7.15) run at N T_u on the decimated data."""
    design = obs.minimum_order_observer(plant, N, [obs.discrete_pole(f, N * T_U) for f in (80.0, 3.0)])
    est = obs.StateEstimator(design, plant)
    states, u, _, y = exact_run(plant, 240)
    y = np.round(y / 1e-7) * 1e-7  # quantized: the identity holds for any data
    x_hat = est.run(y, u)
    xi = np.zeros(2)
    for i in range(240 // N):
        k = i * N
        reference = design.G_s @ xi + design.g_y * y[k]
        np.testing.assert_allclose(x_hat[k], reference, rtol=1e-12, atol=1e-18)
        xi = design.F_s @ xi + design.f_y * y[k] + design.F_u @ u[k:k + N]


def test_dead_time_extension_predicts_with_eq_7_18(plant: obs.AugmentedPlant) -> None:
    n_do, n_di = 2, 1
    design = obs.minimum_order_observer(plant, 4, [obs.discrete_pole(f, 4 * T_U) for f in (80.0, 30.0)])
    states, u, applied, y = exact_run(plant, 600, n_di=n_di)
    delayed = np.concatenate([np.zeros(n_do), y])[:600]
    with_dead_time = obs.StateEstimator(design, plant, n_do, n_di).run(delayed, u)
    # the same observer on observer time j = k - n_do (undelayed samples), then eq. (7.18) by hand
    at_j = obs.StateEstimator(design, plant, 0, n_di).run(y, u)
    A1, B1 = obs.dead_time_model(plant.A_s, plant.b_s, n_do)
    for k in range(n_do + 1, 600):
        np.testing.assert_allclose(
            with_dead_time[k], A1 @ at_j[k - n_do] + B1 @ applied[k - n_do:k], rtol=1e-10, atol=1e-15
        )
    # and it converges to the current state
    np.testing.assert_allclose(with_dead_time[-1], states[-1], rtol=1e-6, atol=1e-9)


def test_lssco_cancels_noise_at_multiples_of_1_over_N_T(plant: obs.AugmentedPlant) -> None:
    """Reproduction: predicted, not fitted -- 000 Fig. 7.6 / 7.9 (qualitative): the LSSCO folds 1/(N T_u)
    to DC and ignores it, the singlerate observer passes it. Poles are the fitted config values (inputs)."""
    matched = obs.matched_observers(plant, 4, [223.0, 1.5], 830.0, 1, 1)
    lssco = matched["lssco"].estimator
    single = matched["singlerate_minimum_order"].estimator
    response = lssco.output_response([500.0, 1000.0 - 1e-9])
    ref = np.abs(single.output_response([500.0])[0])
    assert np.all(np.abs(response[:, 1:]) < 1e-9 * ref[1:])
    assert ref[1] > 100.0 and ref[2] > 1e4  # the singlerate observer passes it (1/s, N/m)
    # in the time domain: a period-N sensor signal changes the LSSCO velocity only during the start-up
    states, u, _, y = exact_run(plant, 2000)
    noise = 1e-7 * np.sin(TWO_PI * 500.0 * np.arange(2000) * T_U)
    clean, noisy = lssco.run(y, u), lssco.run(y + noise, u)
    assert np.abs(noisy - clean)[1000:, 1].max() < 1e-9
    assert np.abs(single.run(y + noise, u) - single.run(y, u))[1000:, 1].max() > 1e-5


def test_matched_observers_have_the_same_low_frequency_sensitivity(plant: obs.AugmentedPlant) -> None:
    """000 Sec. 7.5.3 matching (same slope of S at low frequency); structural, no seed number."""
    matched = obs.matched_observers(plant, 4, [223.0, 1.5], 830.0, 1, 1)
    taus = [m.low_frequency_sensitivity_s for m in matched.values()]
    # 1e-6: the precision of evaluating 1 - d_hat/d near DC with the fast full-order pole
    np.testing.assert_allclose(taus, taus[0], rtol=1e-6)
    # without the matching (same pole frequencies) the full-order observer's slope differs by far more
    unmatched = obs.observer_estimator(plant, "full_order", [223.0, 1.5, 830.0], 1, 1, 1)
    assert abs(unmatched.low_frequency_sensitivity() / taus[0] - 1) > 1e-3
    assert matched["lssco"].estimator.design.kind == "minimum_order" and matched["lssco"].estimator.N == 4
    assert len(matched["singlerate_full_order"].poles_hz) == 3
    # S(j w) ~ j w tau; a double pole at w gives tau = 2/w in continuous time (S = s (s + 2w)/(s + w)^2)
    f = 5.0
    est = obs.observer_estimator(plant, "minimum_order", [f, f])
    assert abs(est.low_frequency_sensitivity() - 2 / (TWO_PI * f)) < 2 * T_U
    tau = est.low_frequency_sensitivity()
    np.testing.assert_allclose(abs(est.disturbance_sensitivity([1e-3])[0]), TWO_PI * 1e-3 * tau, rtol=1e-3)


# -------------------------------------------------------------------------------------------------
# in the feedback block (config/scenarios/lssco_nano_stage_fb.yaml)


def test_servo_uses_the_lssco_velocity_estimate() -> None:
    scenario = load_scenario("lssco_nano_stage_fb")
    servo = build_servo(scenario)
    assert servo.velocity_estimate is not None and servo.velocity_estimate.estimator.N == 4
    plain = scenario.with_block(scenario.feedback.name, velocity_observer=None)
    plain_servo = build_servo(plain)
    ff_nominal = [1e-6, 1e-3]
    outs = {}
    for name, block in (("lssco", servo), ("plain", plain_servo)):
        for v_measured in (0.0, 1.0):
            block.reset()
            assert isinstance(block, ServoBlock)
            outs[name, v_measured] = block.step([2e-7, v_measured], [(0.0,)], ff_nominal)
    # the loop ignores the measured velocity and uses the estimate instead
    assert outs["lssco", 0.0] == outs["lssco", 1.0]
    assert outs["plain", 0.0] != outs["plain", 1.0]

    result = run_offline(scenario)
    reference = run_offline(plain)
    assert np.abs(result.error("X")).max() < 1e-6  # the loop works (10 counts)
    assert np.abs(result.signals["feedback"] - reference.signals["feedback"]).max() > 1e-3
    # the estimate the loop used, replayed from what it saw, tracks the true velocity
    est = servo.velocity_estimate.estimator
    v_hat = est.run(result.signals["measured"][:, 0], result.signals["inputs"][:, 0])[:, 1]
    v_true = result.signals["states"][:, 1]
    assert np.abs(v_true).max() > 5e-3
    # a bound of ours for the closed loop (no printed counterpart), not a Table 7.2 number
    assert 3 * np.std((v_hat - v_true)[200:]) < 2e-4
