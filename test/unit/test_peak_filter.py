"""003 data-based peak filter: filter parametrization, conditions, independent checker, CCP step, dichotomy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stage_cell.blocks.plant import PeriodicDisturbance, PlantBlock, TruthModel
from stage_cell.core import feedback as fb
from stage_cell.core import peak_filter as pf
from stage_cell.core.lti import StateSpace, series

F0 = 6.54
T = 1 / 4000


def _problem(period_s: float | None = T) -> pf.PeakFilterProblem:
    """A synthetic single-axis problem from data: rigid mass with a PID, a disturbance bump at F0."""
    f = np.logspace(0, math.log10(500), 600)
    s = 2j * np.pi * f
    plant = 1 / (800 * s**2 + 200 * s)
    kp, ki, kd, tau = fb.pid_pole_placement(800, 200, 8.0)
    controller = fb.pid_continuous(kp, ki, kd, tau).frequency_response(f)[:, 0, 0]
    loop = plant * controller
    e = 1e-9 + 4e-7 * np.exp(-0.5 * ((f - F0) / 0.3) ** 2)  # error amplitude spectrum with a peak
    sigma, r_m = pf.circle_condition(4.0, 20.0)
    lam = pf.gershgorin_lambda(f, np.full(f.size, 0.1), pf.gain_crossover_hz(f, loop))
    return pf.PeakFilterProblem(f, loop, np.abs(1 + loop) * e, lam, 2 * math.pi * F0, sigma, r_m, 2.0,
                                pf.filter_frequency_points(f, F0, period_s))


def test_circle_condition_passes_through_the_margin_points() -> None:
    sigma, r_m = pf.circle_condition(4.0, 20.0)  # 003 eq. (14)-(15)
    g = 10 ** (4 / 20)
    assert abs(-1 / g + sigma) == pytest.approx(r_m, rel=1e-12)
    assert abs(-np.exp(-1j * math.radians(20)) + sigma) == pytest.approx(r_m, rel=1e-12)
    with pytest.raises(ValueError):
        pf.circle_condition(0.0, 20.0)


def test_discrete_filter_equals_eq1_at_the_warped_points_and_has_gain_rho_over_eta() -> None:
    f = np.logspace(0, math.log10(500), 50)
    rho, eta = 0.023, 0.0117
    discrete = pf.peak_filter_discrete(F0, rho, eta, T).frequency_response(f)[:, 0, 0]
    w = pf.filter_frequency_points(f, F0, T)
    eq1 = pf.filter_numerator(w, 2 * math.pi * F0, rho) / pf.filter_denominator(w, 2 * math.pi * F0, eta)
    np.testing.assert_allclose(discrete, eq1, rtol=1e-9)
    continuous = pf.peak_filter_continuous(F0, rho, eta).frequency_response([F0])[0, 0, 0]
    at_peak = pf.peak_filter_discrete(F0, rho, eta, T).frequency_response([F0])[0, 0, 0]
    assert continuous == pytest.approx(rho / eta, rel=1e-12)
    assert at_peak == pytest.approx(rho / eta, rel=1e-9)


def test_series_connection_multiplies_the_responses() -> None:
    c = fb.pid_controller(*fb.pid_pole_placement(800, 200, 8.0), T)
    flt = pf.peak_filter_discrete(F0, 0.05, 0.01, T)
    f = np.array([1.0, 6.54, 30.0, 300.0])
    both = series(c, flt).frequency_response(f)[:, 0, 0]
    np.testing.assert_allclose(both, c.frequency_response(f)[:, 0, 0] * flt.frequency_response(f)[:, 0, 0], rtol=1e-9)


def test_interaction_index_is_the_perron_root() -> None:
    P = np.array([[[2.0, 0.3j], [0.5, -4.0]]])  # M = [[0, 0.3/4], [0.5/2, 0]]
    assert pf.interaction_index(P)[0] == pytest.approx(math.sqrt(0.075 * 0.25), rel=1e-12)
    assert pf.interaction_index(np.eye(3)[None].astype(complex))[0] == 0.0


def test_checker_passes_a_known_good_filter_and_catches_each_violation() -> None:
    problem = _problem()
    good = pf.check_constraints(problem, 1e5, 0.01, 0.004)
    assert good.satisfied, good.worst
    # (19): alpha so large that 1/W_S falls below |S| at the peak
    bad_alpha = pf.check_constraints(problem, 1e9, 0.01, 0.004)
    assert not bad_alpha.satisfied and bad_alpha.violations["sensitivity_19"] > 0
    assert bad_alpha.violations["circle_20"] == 0
    # (20): a huge, wide gain near the crossover enters the circle
    bad_circle = pf.check_constraints(problem, 1e5, 1.0, 0.02)
    assert bad_circle.violations["circle_20"] > 0
    # (22): rho < beta eta (a gain below 6 dB), and rho > 1
    assert pf.check_constraints(problem, 1e5, 0.01, 0.008).violations["parameters_22"] == 1
    assert pf.check_constraints(problem, 1e5, 1.2, 0.1).violations["parameters_22"] == 1
    # (21): the Gershgorin disc covers -1 when lambda is large
    crowded = pf.PeakFilterProblem(problem.frequencies_hz, problem.loop, problem.disturbance,
                                   np.where(problem.lam > 0, 2.0, 0.0), problem.omega, problem.sigma,
                                   problem.r_m, problem.beta, problem.points)
    assert pf.check_constraints(crowded, 1e5, 0.01, 0.004).violations["gershgorin_21"] > 0
    # a response passed in is what gets checked (not rho, eta): a notch instead of the peak violates (19) at alpha
    alpha_ok = 0.9 * min(np.abs(1 + problem.loop * problem.filter_response(0.01, 0.004)) / problem.disturbance)
    assert pf.check_constraints(problem, alpha_ok, 0.01, 0.004).satisfied
    notch = problem.filter_response(0.004, 0.01)
    assert not pf.check_constraints(problem, alpha_ok, 0.01, 0.004, notch).satisfied


def test_ccp_steps_never_worsen_the_objective_and_stay_feasible() -> None:
    problem = _problem()
    step = pf.LinearizedProblem(problem)
    rho, eta = 0.01, 0.004
    alpha = 1.5e6
    assert pf.check_constraints(problem, alpha, rho, eta).satisfied
    history = [rho]
    for _ in range(6):
        result = step.solve(alpha, rho, eta)
        assert result is not None
        rho, eta = result
        history.append(rho)
        check = pf.check_constraints(problem, alpha, rho, eta)
        assert check.satisfied, check.worst  # inner approximation: every iterate satisfies (19)-(22)
    assert all(b >= a - 1e-9 for a, b in zip(history, history[1:], strict=False)), history
    assert history[-1] > history[0]
    # at an alpha no filter can reach, the step is infeasible
    assert step.solve(1e9, rho, eta) is None


def test_dichotomy_stops_at_the_ratio_with_a_feasible_optimum() -> None:
    problem = _problem()
    out = pf.design_peak_filter(problem, 0.01, 0.004, 1e5, 1e8, 1.01)
    assert out.ratio <= 1.01 and out.iterations[-1].ratio <= 1.01
    assert all(it.ratio > 1.01 for it in out.iterations[:-1])
    assert pf.check_constraints(problem, out.alpha, out.rho, out.eta).satisfied
    # alpha_ng is infeasible for the CCP step from the operating point of that iteration (a local verdict):
    # every ng alpha lies above every ok alpha, and the step from the final point fails beyond (19)'s bound
    assert min(it.alpha for it in out.iterations if not it.feasible) > out.alpha
    bound = min(np.abs(1 + problem.loop * problem.filter_response(out.rho, out.eta)) / problem.disturbance)
    assert out.alpha <= bound
    assert not pf.check_constraints(problem, bound * 1.001, out.rho, out.eta).satisfied
    oks = [it.alpha for it in out.iterations if it.feasible]
    assert oks == sorted(oks) and out.alpha == oks[-1]
    with pytest.raises(ValueError, match="not feasible"):
        pf.design_peak_filter(problem, 0.01, 0.004, 1e9, 1e10)


def test_binding_report_names_the_zero_slack_constraints_and_a_stale_alpha_ng() -> None:
    """On the synthetic problem the optimum sits on rho <= 1 (eq. (22)) with slack in (19)-(21).

    The first trial alpha failed from the initial point; later points are feasible there, and the
    report must say so (``earlier_operating_point``) instead of naming (19) as binding.
    """
    problem = _problem()
    out = pf.design_peak_filter(problem, 0.01, 0.004, 1e5, 1e8, 1.01)
    report = pf.binding_constraints(problem, out)
    slack, _ = pf.constraint_slacks(problem, out.alpha, out.rho, out.eta)
    assert report.active == [n for n in pf.CONSTRAINT_PARTS if slack[n] <= pf.ACTIVE_TOL] == ["rho_max_22"]
    assert report.active_by_dual == ["rho_max_22"]
    assert 0 <= slack["rho_max_22"] < 1e-6 and 1 - out.rho == pytest.approx(slack["rho_max_22"], rel=1e-12)
    assert min(v for n, v in slack.items() if n != "rho_max_22") > 1e-3
    assert report.alpha_range["limited_by"] == "earlier_operating_point"
    assert pf.check_constraints(problem, out.alpha_ng, out.rho, out.eta).satisfied
    assert report.rho_over_eta == pytest.approx(out.rho / out.eta) and report.rho_over_eta > problem.beta
    assert "beta_22" not in report.active and not report.as_dict()["beta_ratio"]["binding"]


def test_stability_from_data_counts_encirclements() -> None:
    theta = np.linspace(0, 2 * np.pi, 400)
    base = np.ones(400, dtype=complex)
    assert pf.stability_from_data(1 + 0.3 * np.exp(1j * theta), base).stable
    looped = 1 - 0.4 * (1 - np.exp(-1j * theta))  # a circle through 1 that stays right of 0
    circled = 0.6 * np.exp(-1j * theta) + 0.4  # encircles 0 once, ends at 1
    verdict = pf.stability_from_data(circled, base)
    assert not verdict.stable and verdict.turns == pytest.approx(-1.0)
    assert pf.stability_from_data(looped, base).stable


def test_periodic_disturbance_is_a_sinusoid_held_over_each_tick() -> None:
    system = StateSpace([[0.0]], [[1.0]], [[1.0]], [[0.0]], input_names=("f",), output_names=("y",))
    w = 2 * math.pi * 6.54 * T
    plant = PlantBlock(TruthModel(system, periodic=(PeriodicDisturbance(0, 0.8, w, 0.3),)), T)
    assert plant.modifies_input
    _, first = plant.advance([(1.0,)] * 3)
    _, second = plant.advance([(0.0,)] * 2)
    expected = [0.8 * math.sin(w * k + 0.3) for k in range(5)]
    assert [u[0] for u in first] == [1.0 + v for v in expected[:3]]
    assert [u[0] for u in second] == expected[3:]
    assert plant.state[0] == pytest.approx(T * (3.0 + sum(expected)), rel=1e-12)
