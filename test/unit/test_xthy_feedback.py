"""002 Sec. 4.3, Fig. 14: the three feedforward methods of the x/theta_y stage with a 20 Hz PID on both axes.

002 compares, in the experiment, conventional method 1 (SISO PTC per axis, coupling ignored),
conventional method 2 (Tustin-discretized decoupling precompensator + SISO PTC) and the proposed
(sigma_1, sigma_2) = (2, 2) MIMO PTC, each with "a PID controller designed as 20 Hz closed-loop
pole" (002 Sec. 4.1), and states: "the tracking error of theta_y in the proposed method is the
smallest"; "the tracking error of x_m in the proposed method is not clearly smaller ... the
modeling error of g_12 may worse the tracking error of x_m" (002 Sec. 4.3). g_12 = x_m / tau_y
(002 eq. (21)), the path from the pitching torque to the translation; 002 Sec. 4.1 fitted g_21 =
theta_y / f_x (eq. (22)) and left g_12 with "some gaps".

Metric: the largest |error| over the T_u samples (``max_error``). 002 prints no number for Fig. 14;
"smallest" is read off error curves, i.e. their peak; the experiment samples at T_y = T_u, so
every T_u sample counts, not only the frame instants. The rms is recorded below, not asserted.

Runs (0.04 s, max / rms, offline engine):

* On the nominal plant (in memory). theta_y: (2, 2) 8.8e-12 / 2.8e-12 rad, conventional 2
  4.7e-9 / 2.1e-9, conventional 1 9.6e-5 / 5.7e-5. x_m: (2, 2) 3.1e-11 / 6.6e-12 m,
  conventional 2 1.2e-10 / 6.1e-11, conventional 1 2.5e-6 / 1.4e-6. The PID acts on
  e = y_o - y, which is 0 at every sample for the (2, 2) PTC on the nominal plant, so its run is
  the feedforward-only one; the (2, 2) PTC is smallest on both axes, x_m included.
* ``xthy_fb_*`` as shipped, with the modelling error of 002 Sec. 4.3: the truth's g_12 is
  ``G12_ERROR`` (chosen: +10 %; 002 gives no number) larger, g_11, g_21, g_22 exact
  (config/plants/xthy_stage_g12_error.yaml; the physical model of eq. (17)-(19) cannot perturb g_12
  alone: see ``test_an_l_m_error_is_the_only_g12_error_of_the_physical_model``). x_m: (2, 2)
  3.415e-7 / 1.867e-7 m, conventional 2 3.416e-7 / 1.868e-7, conventional 1 2.51e-6 / 1.43e-6.
  theta_y: (2, 2) 6.290e-7 / 3.118e-7 rad, conventional 2 6.283e-7 / 3.116e-7, conventional 1
  9.62e-5 / 5.72e-5.
  What x_m shows: the g_12 error is all of the (2, 2) PTC's x_m error (10^4 times its nominal
  one); with it the (2, 2) PTC is not smaller than conventional 2 (equal to 0.01 %), as 002 says,
  but still 7 times smaller than conventional 1, which 002's "other conventional methods" does
  not bear out. Through the x loop's force and g_21 the error also puts 0.6 urad into theta_y
  (002 Sec. 4.3: "the coupling of the feedback controllers is also a problem"). The (2, 2) PTC
  keeps a theta_y error 150 times below conventional 1's, but against conventional 2 the two are
  equal to 0.1 % (the (2, 2) one is the larger at +10 %, the smaller at -20 %): with the same
  linear loops on the same plant their errors differ by the loops' response to the difference of
  the two feedforward inputs, the nominal runs' 4.7 nrad, so under a modelling error that moves
  theta_y by more than that, the order of those two is not a property of the methods. That part
  of 002's statement is not reproduced; the test checks the tie and its cause.

Run time: 3-4 s (nine offline runs of 200 ticks and their designs; most of it imports and designs).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from stage_cell.core.lti import StateSpace
from stage_cell.core.models import PlantModel, xthy_stage
from stage_cell.engine.offline import CellRun, run_offline
from stage_cell.plants import load_plant
from stage_cell.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[2]
PROPOSED = "xthy_fb_mimo_ptc_22"
CONVENTIONAL = ("xthy_fb_conventional_1", "xthy_fb_conventional_2")
SCENARIOS = (*CONVENTIONAL, PROPOSED)
#: chosen: the truth's g_12 is this fraction larger than the model's (002 Sec. 4.3 gives no number)
G12_ERROR = 0.10


def _with_truth(scenario: Scenario, system: StateSpace) -> Scenario:
    """``scenario`` with its plant's truth model integrating ``system`` from rest (the move starts at 0)."""
    (name, instance), = scenario.plants.items()
    assert not any(instance.truth.initial_state), "the move starts at rest at 0"
    truth = dataclasses.replace(instance.truth, system=system, initial_state=(0.0,) * system.n_states)
    scenario.plants[name] = dataclasses.replace(instance, truth=truth)
    return scenario


def _run(name: str, delta: float | None = G12_ERROR) -> CellRun:
    """A shipped run (the truth's g_12 ``G12_ERROR`` too large), or with another error (0: the nominal plant)."""
    scenario = load_scenario(name)
    if delta != G12_ERROR:
        parameters = scenario.plants["xthy"].config.nominal_parameters
        scenario = _with_truth(scenario, xthy_stage(**parameters, g12_error=delta).system if delta
                               else scenario.plants["xthy"].config.nominal.system)
    return run_offline(scenario)


@pytest.fixture(scope="module")
def nominal() -> dict[str, CellRun]:
    return {name: _run(name, 0.0) for name in SCENARIOS}


@pytest.fixture(scope="module")
def g12_error() -> dict[str, CellRun]:
    return {name: _run(name) for name in SCENARIOS}


def _max(runs: dict[str, CellRun], axis: str) -> dict[str, float]:
    return {name: run.metrics()[axis].max_error for name, run in runs.items()}


def test_the_shipped_runs_are_the_2_2_ptc_and_the_two_conventional_methods_with_a_20_hz_pid_per_axis() -> None:
    for name in SCENARIOS:
        scenario = load_scenario(name)
        feedback = {spec.controller.output: spec for spec in scenario.of_kind("feedback", "xthy")}
        assert sorted(feedback) == ["theta_y", "x_m"]
        for spec in feedback.values():
            assert spec.law == "i_pd" and spec.controller.bandwidth_hz == 20.0 and spec.period_ticks == 1
        # pole placement on each axis' G_2, 002 Fig. 6 (core.models.xthy_stage: diagonal models)
        diagonal = scenario.plants["xthy"].config.nominal.diagonal_models
        for axis, spec in feedback.items():
            num, den = diagonal[(axis, spec.drives[0])]
            c = spec.controller
            assert np.allclose([c.mass_kg, c.viscosity, c.stiffness], np.asarray(den) / num[-1], rtol=1e-9)
        assert scenario.plants["xthy"].config.name == "xthy_stage_g12_error"
        assert scenario.plants["xthy"].config.nominal_parameters == load_plant("xthy_stage").nominal_parameters


def test_the_truth_has_g12_10_percent_larger_and_the_other_three_paths_exact() -> None:
    """config/plants/xthy_stage_g12_error.yaml: g_12 = x_m / tau_y (002 eq. (21)) of the truth model is
    1.1 times the printed one; g_11, g_21, g_22 are the printed ones (the frequency response of the truth's
    state-space model against the model's transfer functions)."""
    plant = load_plant("xthy_stage_g12_error")
    truth, model = plant.truth.system, plant.nominal
    data = yaml.safe_load((ROOT / "config" / "plants" / "xthy_stage_g12_error.yaml").read_text())
    assert data["truth"]["parameters"] == {"g12_error": G12_ERROR}  # the amount this module's figures are for
    s = 2j * np.pi * np.array([1.0, 20.0, 100.0, 1000.0])
    for (output, input_name), (num, den) in model.transfer_functions.items():
        i, j = truth.output_names.index(output), truth.input_names.index(input_name)
        printed = np.polyval(num, s) / np.polyval(den, s)
        response = np.array([(truth.C @ np.linalg.solve(z * np.eye(truth.n_states) - truth.A, truth.B))[i, j]
                             for z in s])
        factor = 1 + G12_ERROR if (output, input_name) == ("x_m", "tau_y_Nm") else 1.0
        np.testing.assert_allclose(response, factor * printed, rtol=1e-9, err_msg=f"{output}/{input_name}")


def test_on_the_nominal_plant_the_2_2_ptc_has_the_smallest_error_on_both_axes(nominal: dict[str, CellRun]) -> None:
    theta_y, x_m = _max(nominal, "theta_y"), _max(nominal, "x_m")
    for name in CONVENTIONAL:
        assert theta_y[PROPOSED] * 100 < theta_y[name], theta_y  # 8.8e-12 vs 4.7e-9 and 9.6e-5 rad
        assert x_m[PROPOSED] * 3 < x_m[name], x_m  # 3.1e-11 vs 1.2e-10 and 2.5e-6 m
    # the PID sees e = y_o - y = 0 at the samples: the (2, 2) run is the feedforward-only one
    assert np.max(np.abs(nominal[PROPOSED].error("theta_y")[::2])) < 1e-15


def test_with_a_g12_error_theta_y_of_the_2_2_ptc_stays_far_below_conventional_1(
    g12_error: dict[str, CellRun], nominal: dict[str, CellRun],
) -> None:
    theta_y = _max(g12_error, "theta_y")
    assert 50 * theta_y[PROPOSED] < theta_y["xthy_fb_conventional_1"], theta_y  # 6.29e-7 vs 9.62e-5 rad
    # the error reached theta_y through the x loop's force and g_21 (002 Sec. 4.3: the coupling
    # of the feedback controllers): 7e4 times the nominal run's 8.8e-12 rad
    assert theta_y[PROPOSED] > 1e4 * _max(nominal, "theta_y")[PROPOSED]


def test_with_a_g12_error_the_2_2_ptc_and_conventional_2_differ_only_by_their_nominal_difference(
    g12_error: dict[str, CellRun], nominal: dict[str, CellRun],
) -> None:
    """The same linear loops on the same plant: the two errors differ by the loop's response to the
    difference of the two feedforward inputs, which the modelling error hardly changes. So the order
    of the two maxima (002: the proposed theta_y error is the smallest) is not decided by the method."""
    for axis in ("theta_y", "x_m"):
        gap = {key: np.max(np.abs(runs[PROPOSED].error(axis) - runs["xthy_fb_conventional_2"].error(axis)))
               for key, runs in (("nominal", nominal), ("g12", g12_error))}
        assert gap["g12"] < 1.5 * gap["nominal"], (axis, gap)  # theta_y: about 4.7e-9 rad in both
        maxima = _max(g12_error, axis)
        assert abs(maxima[PROPOSED] - maxima["xthy_fb_conventional_2"]) <= gap["g12"]
        assert abs(maxima[PROPOSED] / maxima["xthy_fb_conventional_2"] - 1) < 0.01, maxima


def test_with_a_g12_error_x_m_of_the_2_2_ptc_is_its_g12_error(
    g12_error: dict[str, CellRun], nominal: dict[str, CellRun],
) -> None:
    x_m = _max(g12_error, "x_m")
    assert x_m[PROPOSED] > 1e3 * _max(nominal, "x_m")[PROPOSED]  # 3.4e-7 m vs 3.1e-11 m
    assert x_m[PROPOSED] < x_m["xthy_fb_conventional_1"] / 5  # 2.51e-6 m: still clearly smaller there
    # set by the chosen amount: half the g_12 error, half the x_m error (to first order: the error
    # is inside the loop; 0.2 % here)
    half = _run(PROPOSED, G12_ERROR / 2).metrics()["x_m"].max_error
    assert half == pytest.approx(x_m[PROPOSED] / 2, rel=1e-2)


def test_an_l_m_error_is_the_only_g12_error_of_the_physical_model(nominal: dict[str, CellRun]) -> None:
    """Why the g_12 error is a term of its own (``xthy_stage``'s ``g12_error``), not a physical parameter.

    In 002 eq. (20)-(23) L_m (the x_m measurement point) is the one parameter outside D(s), g_21 and
    g_22: with those fitted (002 Sec. 4.1) a g_12 error of the physical model is an L_m error. It
    moves x_m by Delta L_m theta_y only (x_m = x_g1 + L_m theta_y, eq. (19)), and theta_y of the
    (2, 2) PTC is 0 at its samples, so the error leaves that run as it was.
    """
    plant = load_plant("xthy_stage")
    parameters = dict(plant.nominal_parameters, L_m_m=1.2 * plant.nominal_parameters["L_m_m"])  # chosen: +20 %
    wrong = xthy_stage(**parameters)
    s = 2j * np.pi * np.array([10.0, 50.0, 100.0])

    def response(model: PlantModel, path: tuple[str, str]) -> np.ndarray:
        num, den = model.transfer_functions[path]
        return np.polyval(num, s) / np.polyval(den, s)

    for path in (("x_m", "tau_y_Nm"), ("theta_y", "f_x_N"), ("theta_y", "tau_y_Nm")):
        change = np.max(np.abs(response(wrong, path) / response(plant.nominal, path) - 1))
        assert bool(change > 0.05) is (path == ("x_m", "tau_y_Nm")), (path, change)  # g_12: 14-25 %, the others 0
    runs = {name: run_offline(_with_truth(load_scenario(name), wrong.system)) for name in (PROPOSED, CONVENTIONAL[0])}
    x_m = {name: run.metrics()["x_m"].max_error for name, run in runs.items()}
    before = _max(nominal, "x_m")
    assert x_m[PROPOSED] == pytest.approx(before[PROPOSED], rel=1e-2)  # 3.1e-11 m
    assert abs(x_m[CONVENTIONAL[0]] / before[CONVENTIONAL[0]] - 1) > 0.1  # 2.0e-6 m instead of 2.5e-6 m
