"""A trajectory that does not start at 0: the plant starts at rest there, and PTC tracks from any start."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from stage_cell.config import ConfigError
from stage_cell.core.lti import rest_state
from stage_cell.engine.offline import run_offline
from stage_cell.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "config" / "scenarios"


def _variant(tmp_path: Path, name: str, change: dict, file: str = "variant.yaml") -> Path:
    data = yaml.safe_load((SCENARIOS / f"{name}.yaml").read_text())
    for dotted, value in change.items():
        *parents, last = dotted.split(".")
        target = data
        for key in parents:
            target = target[key]
        target[last] = value
    path = tmp_path / file
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize(("start", "distance"), [(0.03, 0.2), (-0.005, 0.1), (0.25, -0.2), (0.3, 0.0)])
def test_step_stage_multirate_ptc_tracks_at_frames_from_any_start(tmp_path: Path, start: float,
                                                                   distance: float) -> None:
    """000 Fig. 2.16 from a start of 30 mm (and others, moving up or down): perfect tracking at frames."""
    path = _variant(tmp_path, "step_stage_multirate_vsptc",
                    {"trajectory.start": start, "trajectory.distance": distance})
    scenario = load_scenario(str(path))
    run = run_offline(scenario)
    metrics = run.metrics()["P_x"]
    assert metrics.max_error_at_frames < 1e-12, metrics
    # the plant started at rest at the start: position there, every velocity zero, nothing moving at tick 0
    states = dict(zip(run.names["states"], run.signals["states"][0], strict=True))
    assert states["P_x"] == pytest.approx(start, abs=1e-15)
    assert abs(states["v_x"]) < 1e-12 and abs(states["omega"]) < 1e-9  # rad/s: the rest point solved to rounding
    assert run.signals["outputs"][0, run.names["outputs"].index("P_x")] == pytest.approx(start, abs=1e-15)


def test_the_error_does_not_depend_on_where_the_move_starts(tmp_path: Path) -> None:
    """A linear loop started at rest at 30 mm moves as it does from 0: the same error, tick for tick."""
    at_zero = run_offline(load_scenario("step_stage_multirate_vsptc"))
    moved = _variant(tmp_path, "step_stage_multirate_vsptc", {"trajectory.start": 0.03})
    shifted = run_offline(load_scenario(str(moved)))
    np.testing.assert_allclose(shifted.error("P_x"), at_zero.error("P_x"), rtol=0, atol=1e-12)
    conventional = run_offline(load_scenario("xthy_conventional_2"))
    moved = _variant(tmp_path, "xthy_conventional_2", {"trajectory.start": 0.002, "trajectory.end": 0.0021},
                     "conventional.yaml")
    shifted = run_offline(load_scenario(str(moved)))
    for axis in ("x_m", "theta_y"):
        np.testing.assert_allclose(shifted.error(axis), conventional.error(axis), rtol=0, atol=1e-12)


def test_the_stiff_xthy_stage_starts_at_rest_with_its_holding_input(tmp_path: Path) -> None:
    """002's x/theta_y stage has stiffness: at rest at x_m = 2 mm, theta_y = 1 mrad it needs a holding force and
    torque, which the MIMO PTC gives from tick 0; it then tracks at frames, and theta_y is not disturbed."""
    data = yaml.safe_load((SCENARIOS / "xthy_mimo_ptc_22.yaml").read_text())
    data["trajectory"] = {"kind": "sequence", "initial": {"x_m": 0.002, "theta_y": 0.001}, "t_start_s": 0.004,
                          "moves": [{"targets": {"x_m": 0.0021}, "duration_s": 0.02, "order": 7}]}
    path = tmp_path / "xthy.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    scenario = load_scenario(str(path))
    instance = scenario.plant_instance
    x0, u0 = rest_state(instance.config.nominal.system, {"x_m": 0.002, "theta_y": 0.001})
    assert np.all(np.abs(u0) > 1e-3), u0  # stiffness: a holding force and torque
    np.testing.assert_allclose(instance.rest_input, u0, rtol=1e-12)
    run = run_offline(scenario)
    np.testing.assert_allclose(run.signals["ff_inputs"][0], u0, rtol=1e-9)  # holding input from tick 0
    np.testing.assert_allclose(run.signals["states"][0], x0, rtol=0, atol=1e-15)
    metrics = run.metrics()
    assert metrics["x_m"].max_error_at_frames < 1e-12 and metrics["theta_y"].max_error_at_frames < 1e-12, metrics
    hold = run.signals["outputs"][:, run.names["outputs"].index("theta_y")]
    assert np.abs(hold - 0.001).max() < 1e-9  # the move of x_m leaves theta_y where it rests (2,2 tracks it)


def test_a_start_the_plant_cannot_rest_at_is_rejected_with_the_reason(tmp_path: Path) -> None:
    """The gantry's carriage speed as the tracked output: no state rests at a speed of 0.1 m/s."""
    data = yaml.safe_load((SCENARIOS / "gantry_multirate_vsptc.yaml").read_text())
    data.update(plant_channel={"input": "f_N", "output": "V2"}, feedback={"kind": "none"})
    data["trajectory"] = {"kind": "point_to_point", "axis": "V2", "start": 0.1, "end": 0.2, "duration_s": 0.3}
    data.pop("metrics")
    path = tmp_path / "speed.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert info.value.key == "trajectory" and "cannot start at rest" in info.value.reason
    assert "V2 = 0.1" in info.value.reason


def test_the_lssco_in_the_loop_starts_at_rest_away_from_zero(tmp_path: Path) -> None:
    """000 Ch. 7's LSSCO in the servo: its history starts at the rest point, so a loop started 1 mm away
    (10000 encoder counts of 0.1 um: the quantization is the same) moves exactly as it does from 0."""
    at_zero = run_offline(load_scenario("lssco_nano_stage_fb"))
    data = yaml.safe_load((SCENARIOS / "lssco_nano_stage_fb.yaml").read_text())
    start = data["trajectory"]["start"]
    path = _variant(tmp_path, "lssco_nano_stage_fb", {"trajectory.start": start + 0.001,
                                                      "trajectory.end": data["trajectory"]["end"] + 0.001})
    shifted = run_offline(load_scenario(str(path)))
    np.testing.assert_allclose(shifted.error("X"), at_zero.error("X"), rtol=0, atol=1e-12)
    np.testing.assert_allclose(shifted.signals["feedback"], at_zero.signals["feedback"], rtol=1e-6, atol=1e-9)


def test_a_plant_file_initial_position_is_where_every_trajectory_starts(tmp_path: Path) -> None:
    plant = yaml.safe_load((REPO / "config/plants/step_stage.yaml").read_text())
    plant["initial_position"] = {"P_x": 0.05}
    plant_path = tmp_path / "plant.yaml"
    plant_path.write_text(yaml.safe_dump(plant))
    data = copy.deepcopy(yaml.safe_load((SCENARIOS / "step_stage_multirate_vsptc.yaml").read_text()))
    data["plant"] = str(plant_path)
    del data["trajectory"]["start"]
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    scenario = load_scenario(str(path))
    assert scenario.trajectories["P_x"].start_value == 0.05
    run = run_offline(scenario)
    assert run.signals["states"][0, run.names["states"].index("P_x")] == pytest.approx(0.05, abs=1e-15)
    assert run.metrics()["P_x"].max_error_at_frames < 1e-12
