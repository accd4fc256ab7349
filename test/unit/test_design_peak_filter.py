"""`stagecell design peak_filter_scan_x --json`: the 003 design from data, checked for its shape and claims.

The 6-DOF model is used here only to confirm, independently of the data-based verdict, that the MIMO
closed loop with the designed filter is stable (the design itself never sees the model).

No assertion here reproduces a 003 result. The numbers from 003 Sec. 4.2 that appear (beta = 6 dB,
the alpha range 1e5..1e7, 1000 points on 1..500 Hz, the 6.54 Hz peak, the feasible initial point)
are design inputs copied into the config. 003's optimum (alpha_x = 1482520, rho_x = 0.02325,
eta_x = 0.011653) comes from the FPD stage's measured data, which we do not have: our data are made
from our own 6-DOF model, so it is not comparable and not asserted. The spectrum test checks our
engine against our own data-based prediction (003 eq. (29)), not against a printed value.
"""

from __future__ import annotations

import json
import math
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from stage_cell.core import feedback as fb
from stage_cell.core import peak_filter as pf
from stage_cell.core.discretize import zoh
from stage_cell.core.lti import series
from stage_cell.scenario import load_plant

REPO = Path(__file__).resolve().parents[2]
STAGECELL = REPO / ".venv" / "bin" / "stagecell"


@pytest.fixture(scope="module")
def design() -> dict:
    done = subprocess.run([str(STAGECELL), "design", "peak_filter_scan_x", "--json"], capture_output=True,
                          text=True, timeout=300, cwd=REPO)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_design_reports_rho_eta_and_the_alpha_dichotomy(design: dict) -> None:
    assert design["kind"] == "peak_filter" and design["spec"] == "peak_filter_scan_x"
    rho, eta = design["rho"], design["eta"]
    beta = design["conditions"]["beta"]
    assert beta == pytest.approx(10 ** (6 / 20))  # input: 003 Sec. 4.2 beta = 6 dB
    assert 0 <= beta * eta <= rho <= 1  # 003 eq. (22)
    iterations = design["iterations"]
    assert len(iterations) >= 2
    assert iterations[-1]["ratio"] <= 1.01 and design["ratio"] <= 1.01
    assert all(it["ratio"] > 1.01 for it in iterations[:-1])
    assert iterations[-1]["rho"] == rho and iterations[-1]["eta"] == eta
    oks = [it["alpha"] for it in iterations if it["feasible"]]
    assert design["alpha"] == max(oks) and 1e5 < design["alpha"] < 1e7  # inside 003's search range (an input)
    assert design["alpha"] <= design["alpha_bound_of_final_filter"]
    assert design["data"]["frequency_points"] == 1000
    assert design["data"]["f_min_hz"] == pytest.approx(1.0) and design["data"]["f_max_hz"] == pytest.approx(500.0)


def test_every_constraint_holds_and_the_loop_is_stable(design: dict) -> None:
    check = design["constraint_check"]
    assert check["all_satisfied"] and check["frequency_points"] == 1000
    assert set(check["worst"]) == set(pf.CONSTRAINTS)
    assert all(v <= 0 for v in check["worst"].values())
    assert all(n == 0 for n in check["violated_points"].values())
    assert design["initial"]["check"]["all_satisfied"]  # 003 Sec. 4.2: the initial point is feasible
    stability = design["stability"]
    assert stability["stable"] and stability["mimo_data"]["stable"] and stability["axis_data"]["stable"]
    assert abs(stability["mimo_data"]["winding_turns"]) < 0.5
    assert stability["simulated_loop"]["max_abs_eigenvalue"] < 1


def test_scan_error_spectrum_is_reduced_at_the_peak(design: dict) -> None:
    spectrum = design["spectrum"]
    assert abs(spectrum["frequency_hz"] - design["peak_frequency_hz"]) < 0.34  # the bin of 6.54 Hz (1/3 Hz bins)
    assert spectrum["reduced"] and spectrum["after"] < spectrum["before"]
    assert spectrum["reduction_db"] < -3.0
    # the engine's result agrees with the data-based prediction of 003 eq. (29)
    assert spectrum["reduction_db"] == pytest.approx(spectrum["predicted_reduction_db"], abs=1.0)


def test_mimo_closed_loop_with_the_filter_is_stable_on_the_model(design: dict) -> None:
    """All six PID loops closed on the 6-DOF truth model with F on x: every eigenvalue inside the unit circle."""
    import yaml

    plant = load_plant("scan_stage_6dof")
    T = design["data"]["sample_time_s"]
    Pd = zoh(plant.truth.system, T)
    generate = yaml.safe_load((REPO / "config/designs/data/peak_filter_scan_x/generate.yaml").read_text())
    scan = yaml.safe_load((REPO / "config/designs/data/peak_filter_scan_x/scan_x.yaml").read_text())["feedback"]
    specs = {"x": {k: scan[k] for k in ("bandwidth_hz", "mass_kg", "viscosity")}, **generate["controllers"]}
    blocks = []
    for axis in Pd.output_names:
        c = specs[axis]
        ctrl = fb.pid_controller(*fb.pid_pole_placement(c["mass_kg"], c["viscosity"], c["bandwidth_hz"]), T)
        if axis == "x":
            peak = pf.peak_filter_discrete(design["peak_frequency_hz"], design["rho"], design["eta"], T)
            ctrl = series(ctrl, peak)
        blocks.append(ctrl)
    # block-diagonal controller, u = Cc e, e = -y
    n = sum(b.n_states for b in blocks)
    Ac, Bc, Cc, Dc = np.zeros((n, n)), np.zeros((n, 6)), np.zeros((6, n)), np.zeros((6, 6))
    i = 0
    for j, b in enumerate(blocks):
        s = slice(i, i + b.n_states)
        Ac[s, s], Bc[s, j], Cc[j, s], Dc[j, j] = b.A, b.B[:, 0], b.C[0], b.D[0, 0]
        i += b.n_states
    A = np.block([[Pd.A - Pd.B @ Dc @ Pd.C, Pd.B @ Cc], [-Bc @ Pd.C, Ac]])
    radius = np.max(np.abs(np.linalg.eigvals(A)))
    assert radius < 1.0, radius
    assert math.isfinite(radius)


# --------------------------------------------------------------------------------------------------
# which constraints bind at the optimum (issue 25 item 6)
#
# 003 Sec. 4.3's optimum (rho_x/eta_x = 0.02325/0.011653 = 1.9952 = 10^(6.00/20)) lies on the beta
# bound of eq. (22), 0 <= beta eta <= rho <= 1, i.e. on its "minimum gain of the peak filter"
# (Sec. 4.2). These tests check that the design names the constraints that bind at its optimum:
# the reported ones have zero slack (recomputed here from the text's forms (19)-(21)), the others do
# not; the solver's duals agree; relaxing the reported-inactive ones leaves the optimum where it is,
# moving a reported-active one moves it; and with beta tightened past the peak gain of our optimum,
# beta is reported binding with rho/eta = 10^(beta/20).
# --------------------------------------------------------------------------------------------------

TOL = pf.ACTIVE_TOL
Redesign = Callable[..., tuple[pf.PeakFilterProblem, pf.DesignOutcome, pf.BindingConstraints]]


@pytest.fixture(scope="module")
def spec() -> dict:
    import yaml

    return yaml.safe_load((REPO / "config/designs/peak_filter_scan_x.yaml").read_text())


@pytest.fixture(scope="module")
def build(spec: dict) -> Callable[..., pf.PeakFilterProblem]:
    """Problem (18)-(22) from the design's own data files, with some conditions changed."""
    from stage_cell.design.peak_filter import problem_from_data

    folder = REPO / "config/designs"
    with np.load(folder / spec["data"]["frd"]) as frd_file, np.load(folder / spec["data"]["scan_error"]) as scan_file:
        frd, scan = dict(frd_file), dict(scan_file)
    axis = [str(a) for a in frd["outputs"]].index(spec["axis"])

    def problem(**changes: float | tuple[float, float]) -> pf.PeakFilterProblem:
        c = {**spec["conditions"], **changes}
        band = tuple(float(v) for v in c["gershgorin_band"])
        return problem_from_data(frd, scan, axis, float(spec["peak_frequency_hz"]), float(c["gain_margin_db"]),
                                 float(c["phase_margin_deg"]), float(c["beta_db"]), band,
                                 spec["implementation"]).problem

    return problem


@pytest.fixture(scope="module")
def redesign(spec: dict, build: Callable[..., pf.PeakFilterProblem]) -> Redesign:
    """Rerun the dichotomy on the design's data with some conditions changed (no validation scan)."""

    def run(**changes: float | tuple[float, float]) -> tuple[pf.PeakFilterProblem, pf.DesignOutcome,
                                                              pf.BindingConstraints]:
        problem = build(**changes)
        a, x0 = spec["alpha"], spec["initial"]  # PyYAML reads 1.0e5 as a string: float() it
        outcome = pf.design_peak_filter(problem, float(x0["rho"]), float(x0["eta"]), float(a["min"]),
                                        float(a["max"]), float(a["stop_ratio"]), spec["solver"])
        return problem, outcome, pf.binding_constraints(problem, outcome)

    return run


def _slacks_by_hand(
    problem: pf.PeakFilterProblem, alpha: float, rho: float, eta: float, period_s: float
) -> dict[str, float]:
    """Slack of (19)-(22) written out from the text (003 eq. (19)-(22)), scaled by 1 + |L F| like the design.

    The filter response is the implemented one (Tustin, prewarped, at ``period_s``), not eq. (1) on
    the problem's points, so it does not share the design's algebra.
    """
    response = pf.peak_filter_discrete(problem.omega / (2 * math.pi), rho, eta,
                                       period_s).frequency_response(problem.frequencies_hz)[:, 0, 0]
    lf = problem.loop * response
    scale = 1 + np.abs(lf)
    return {
        "sensitivity_19": float(np.min((np.abs(lf + 1) - alpha * problem.disturbance) / scale)),
        "circle_20": float(np.min((np.abs(lf + problem.sigma) - problem.r_m) / scale)),
        "gershgorin_21": float(np.min((np.abs(lf + 1) - problem.lam * np.abs(lf)) / scale)),
        "eta_min_22": problem.beta * eta, "beta_22": rho - problem.beta * eta, "rho_max_22": 1 - rho,
    }


def test_the_reported_binding_constraints_have_zero_slack_and_the_others_do_not(
    design: dict, build: Callable[..., pf.PeakFilterProblem]
) -> None:
    b = design["binding"]
    problem = build()
    by_hand = _slacks_by_hand(problem, design["alpha"], design["rho"], design["eta"], design["data"]["sample_time_s"])
    assert set(b["slack"]) == set(by_hand) == set(pf.CONSTRAINT_PARTS)
    for name, slack in by_hand.items():
        assert b["slack"][name] == pytest.approx(slack, rel=1e-6, abs=1e-9), name
    # active <=> slack within the stated tolerance, and the two groups are far apart
    assert b["tolerance"] == TOL
    assert b["active"] == [n for n in pf.CONSTRAINT_PARTS if by_hand[n] <= TOL]
    assert all(0 <= by_hand[n] < 1e-6 for n in b["active"])
    assert all(by_hand[n] > 1e-3 for n in pf.CONSTRAINT_PARTS if n not in b["active"])
    # the solver's duals at the CCP solve that returned the point name the same constraints
    assert b["active_by_dual"] == b["active"]
    assert all(b["dual"][n] > 0.1 for n in b["active"])
    assert all(abs(b["dual"][n]) < 1e-6 for n in pf.CONSTRAINT_PARTS if n not in b["active"])
    # our optimum: (19) at the error-spectrum peak and (20) above the crossover bind; beta does not
    assert b["active"] == ["sensitivity_19", "circle_20"]
    assert abs(b["slack_frequency_hz"]["sensitivity_19"] - design["peak_frequency_hz"]) < 0.34
    assert b["slack_frequency_hz"]["circle_20"] > design["conditions"]["gain_crossover_hz"]
    r = b["beta_ratio"]
    assert r["rho_over_eta"] == pytest.approx(design["rho"] / design["eta"], rel=1e-12)
    assert r["rho_over_eta_db"] == pytest.approx(design["peak_gain_db"], rel=1e-12)
    assert r["beta_db"] == pytest.approx(6.0) and r["excess_db"] > 2.0 and not r["binding"]
    assert not b["alpha_range"]["at_min"] and not b["alpha_range"]["at_max"]
    # the returned filter itself fails at alpha_ng: the active constraints are what bound alpha here
    assert b["alpha_range"]["limited_by"] == "final_point"
    assert b["alpha_range"]["final_point_feasible_at_alpha_ng"] is False
    # zero slack of (19) means alpha cannot grow at this filter: a 0.01 % larger alpha violates (19)
    check = pf.check_constraints(problem, design["alpha"] * 1.0001, design["rho"], design["eta"])
    assert check.violations["sensitivity_19"] > 0 and check.violations["circle_20"] == 0


def test_relaxing_inactive_constraints_keeps_the_optimum_and_moving_an_active_one_moves_it(
    design: dict, redesign: Redesign
) -> None:
    # relax the reported-inactive ones: beta 6 -> 3 dB and no Gershgorin band (lambda = 0 everywhere)
    _, relaxed, b = redesign(beta_db=3.0, gershgorin_band=(0.5, 0.5))
    assert relaxed.alpha == design["alpha"]
    assert relaxed.rho == pytest.approx(design["rho"], rel=1e-6)
    assert relaxed.eta == pytest.approx(design["eta"], rel=1e-6)
    assert b.active == ["sensitivity_19", "circle_20"]
    # tighten the reported-active circle (20) by 0.25 dB of gain margin: the returned point violates it,
    # and the redesign moves to a narrower filter (smaller rho, the objective at fixed alpha)
    tight, moved, b = redesign(gain_margin_db=4.25)
    assert pf.check_constraints(tight, design["alpha"], design["rho"], design["eta"]).violations["circle_20"] > 0
    assert moved.rho < design["rho"] * 0.99
    assert "circle_20" in b.active and pf.check_constraints(tight, moved.alpha, moved.rho, moved.eta).satisfied


def test_a_tightened_beta_is_reported_binding_with_rho_over_eta_at_beta(
    design: dict, redesign: Redesign, build: Callable[..., pf.PeakFilterProblem]
) -> None:
    """beta = 12 dB, above the 8.24 dB peak gain of the 6 dB optimum: eq. (22) must bind (003 Sec. 4.3's case)."""
    problem, outcome, b = redesign(beta_db=12.0)
    assert "beta_22" in b.active and b.as_dict()["beta_ratio"]["binding"]
    assert "beta_22" in (b.active_by_dual or [])
    assert outcome.rho / outcome.eta == pytest.approx(10 ** (12 / 20), rel=1e-5)  # to solver tolerance
    assert b.rho_over_eta_db == pytest.approx(12.0, abs=1e-4)
    assert outcome.rho >= problem.beta * outcome.eta  # on the bound from inside: the strict check passes
    assert pf.check_constraints(problem, outcome.alpha, outcome.rho, outcome.eta).satisfied
    by_hand = _slacks_by_hand(problem, outcome.alpha, outcome.rho, outcome.eta, design["data"]["sample_time_s"])
    assert b.active[:-1] == [n for n in pf.CONSTRAINT_PARTS if by_hand[n] <= TOL]
    # here the dichotomy never met an infeasible alpha: the range's upper end is reported too
    assert b.active[-1] == "alpha_max" and outcome.alpha_ng == outcome.alpha_max
    assert b.alpha_range["limited_by"] == "alpha_max"
    # the dichotomy's optimum is local (003's CCP maximizes rho at each alpha from the current point):
    # this 12 dB filter meets every constraint of the 6 dB problem at an alpha above the 6 dB design's
    assert outcome.alpha > 1.2 * design["alpha"]
    assert pf.check_constraints(build(), outcome.alpha, outcome.rho, outcome.eta).satisfied
