"""What the frame-instant metrics hide: the inputs' peaks and the warnings of `stagecell run` and `analyze`."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from stage_cell.analysis import input_summary
from stage_cell.config import ConfigError
from stage_cell.engine.offline import run_offline
from stage_cell.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]


def _summary(name: str) -> dict:
    done = subprocess.run([sys.executable, "-m", "stage_cell.cli", "run", name, "--json"], cwd=REPO,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_indices_40_track_at_frames_but_swing_between_them_with_a_huge_force() -> None:
    """002 Sec. 4.2: (4, 0) with a 7th-order trajectory: 2e-16 at frames, mm between them, MN of force."""
    summary = _summary("xthy_mimo_ptc_40")
    assert summary["metrics"]["x_m"]["max_error_at_frames"] < 1e-12
    assert summary["inputs"]["f_x_N"]["max_abs"] == pytest.approx(2.04e6, rel=0.01)
    assert summary["inputs"]["f_x_N"]["limit"] == 50.0
    assert any(w.startswith("x_m: the error between frames") for w in summary["warnings"]), summary["warnings"]
    assert any(w.startswith("input f_x_N:") for w in summary["warnings"]), summary["warnings"]


def test_indices_22_stay_within_the_stroke_and_the_actuator_limit() -> None:
    summary = _summary("xthy_mimo_ptc_22")
    assert summary["warnings"] == []
    assert 1.0 < summary["inputs"]["f_x_N"]["max_abs"] < 50.0
    assert set(summary["inputs"]) == {"f_x_N", "tau_y_Nm"}


def test_peaks_are_the_largest_commanded_inputs() -> None:
    scenario = load_scenario("xthy_mimo_ptc_31")
    run = run_offline(scenario)
    peaks, warnings = input_summary(run.run_data(scenario))
    for j, name in enumerate(run.names["inputs"]):
        assert peaks[name]["max_abs"] == abs(run.signals["inputs"][:, j]).max()
    assert peaks["f_x_N"]["max_abs"] == pytest.approx(814, rel=0.01)
    assert warnings == ["input f_x_N: |u| reaches 814, beyond the actuator limit 50"]


def test_several_plants_name_their_inputs() -> None:
    scenario = load_scenario("graph_two_plants")
    peaks, _ = input_summary(run_offline(scenario).run_data(scenario))
    assert set(peaks) == {"step.T_Nm", "gantry.f_N"}


def test_an_actuator_limit_on_an_unknown_input_names_the_file_and_key(tmp_path: Path) -> None:
    plant = yaml.safe_load((REPO / "config/plants/xthy_stage.yaml").read_text())
    plant["actuator_limits"]["f_z_N"] = 1.0
    path = tmp_path / "plant.yaml"
    path.write_text(yaml.safe_dump(plant))
    scenario = yaml.safe_load((REPO / "config/scenarios/xthy_mimo_ptc_22.yaml").read_text())
    scenario["plant"] = str(path)
    scenario_path = tmp_path / "scenario.yaml"
    scenario_path.write_text(yaml.safe_dump(scenario))
    with pytest.raises(ConfigError) as info:
        load_scenario(str(scenario_path))
    assert info.value.key == "actuator_limits.f_z_N" and str(path) in str(info.value)
