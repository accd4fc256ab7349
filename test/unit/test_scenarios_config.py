"""Scenario and plant files: every mistake is a ConfigError naming the file and the key; the CLI around them."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml

from stage_cell.config import ConfigError
from stage_cell.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "config" / "scenarios"
PLANTS = REPO / "config" / "plants"
SHIPPED = sorted(p.stem for p in SCENARIOS.glob("*.yaml"))


def _shipped(name: str) -> dict:
    return yaml.safe_load((SCENARIOS / f"{name}.yaml").read_text())


def _write(tmp_path: Path, data: dict, name: str = "scenario.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _load_error(path: Path) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    return info.value


def _assert_names(error: ConfigError, file: Path, key: str) -> None:
    text = str(error)
    assert str(file) in text, text
    assert key in text, text
    assert error.file == str(file)


ISSUE_3_SCENARIOS = {
    "step_stage_singlerate_vsptc", "step_stage_multirate_vsptc", "step_stage_multirate_vsptc_fb",
    "gantry_conventional", "gantry_multirate_vsptc", "xthy_conventional_1", "xthy_conventional_2",
    "xthy_mimo_ptc_22", "xthy_mimo_ptc_31", "xthy_mimo_ptc_40",
}


def test_every_shipped_scenario_loads() -> None:
    assert ISSUE_3_SCENARIOS <= set(SHIPPED), sorted(ISSUE_3_SCENARIOS - set(SHIPPED))
    for name in SHIPPED:
        scenario = load_scenario(name)
        assert scenario.name == name
        assert scenario.duration_ticks > 0


def _set(data: dict, dotted: str, value: object) -> None:
    *parents, last = dotted.split(".")
    for key in parents:
        data = data[key]
    data[last] = value


# (shipped scenario, modification, expected key, text the reason must contain)
BAD_SCENARIOS: dict[str, tuple[str, Callable[[dict], None], str, str]] = {
    "unknown_top_level_key": (
        "xthy_mimo_ptc_22", lambda d: _set(d, "controller", {"kind": "pid"}), "controller", "unknown key"),
    "unknown_nested_key": (
        "xthy_mimo_ptc_22", lambda d: _set(d, "feedforward.indexes", [2, 2]), "feedforward.indexes", "unknown key"),
    "misspelt_period": (
        "xthy_mimo_ptc_22", lambda d: _set(d, "periods.T_y", 0.0002), "periods.T_y", "unknown key"),
    "T_y_not_a_multiple": (
        "xthy_mimo_ptc_22",
        lambda d: (_set(d, "periods.T_u_s", 0.0002), _set(d, "periods.T_y_s", 0.0003)),
        "periods.T_y_s", "not an integer multiple"),
    "indices_frame_not_divisible": (
        "xthy_mimo_ptc_22", lambda d: _set(d, "feedforward.indices", [3, 2]), "feedforward", "(3, 2)"),
    "indices_wrong_sum": (
        "xthy_mimo_ptc_40", lambda d: _set(d, "feedforward.indices", [4, 1]), "feedforward", "(4, 1)"),
    "frame_length_mismatch": (
        "xthy_mimo_ptc_22", lambda d: _set(d, "feedforward.indices", [3, 1]), "feedforward", "T_r"),
    "trajectory_nan": (
        "xthy_mimo_ptc_22", lambda d: _set(d, "trajectory.end", math.nan), "trajectory.end", "finite"),
    "trajectory_nan_duration": (
        "step_stage_multirate_vsptc", lambda d: _set(d, "trajectory.t_acc_s", math.nan), "trajectory.t_acc_s",
        "finite"),
    "beyond_travel": (
        "xthy_mimo_ptc_22", lambda d: _set(d, "trajectory.end", 0.01), "trajectory", "travel"),
    "beyond_travel_step_stage": (
        "step_stage_multirate_vsptc", lambda d: _set(d, "trajectory.distance", 0.5), "trajectory", "travel"),
    "unknown_method": (
        "xthy_mimo_ptc_22", lambda d: _set(d, "feedforward.method", "magic"), "feedforward.method", "not one of"),
    "unknown_plant": (
        "xthy_mimo_ptc_22", lambda d: _set(d, "plant", "no_such_plant"), "plant", "no plant named"),
}


@pytest.mark.parametrize("case", list(BAD_SCENARIOS))
def test_bad_scenario_gives_config_error_naming_file_and_key(tmp_path: Path, case: str) -> None:
    base, modify, key, reason = BAD_SCENARIOS[case]
    data = copy.deepcopy(_shipped(base))
    modify(data)
    path = _write(tmp_path, data)
    error = _load_error(path)
    _assert_names(error, path, key)
    assert error.key == key, (error.key, str(error))
    assert reason in error.reason, str(error)


def test_nan_in_yaml_text_is_rejected(tmp_path: Path) -> None:
    """The YAML spelling .nan (not just a float written by safe_dump)."""
    text = (SCENARIOS / "xthy_mimo_ptc_22.yaml").read_text().replace("end: 1.0e-4", "end: .nan")
    assert "end: .nan" in text
    path = tmp_path / "nan.yaml"
    path.write_text(text)
    error = _load_error(path)
    _assert_names(error, path, "trajectory")
    assert error.key.startswith("trajectory")


def test_valid_modified_scenario_loads(tmp_path: Path) -> None:
    """Control for the cases above: the copy itself (and a legal index change with its T_r) is accepted."""
    data = _shipped("xthy_mimo_ptc_22")
    assert load_scenario(str(_write(tmp_path, data, "same.yaml"))).frame_ticks == 2
    data["feedforward"]["indices"] = [3, 1]
    data["periods"]["T_r_s"] = 0.0006
    assert load_scenario(str(_write(tmp_path, data, "thirty_one.yaml"))).frame_ticks == 3


def test_unknown_plant_parameter_names_the_plant_file_and_key(tmp_path: Path) -> None:
    plant = yaml.safe_load((PLANTS / "xthy_stage.yaml").read_text())
    plant["nominal"]["M_x3_kg"] = 1.0
    plant_path = _write(tmp_path, plant, "plant.yaml")
    scenario = _shipped("xthy_mimo_ptc_22")
    scenario["plant"] = str(plant_path)
    scenario_path = _write(tmp_path, scenario)
    error = _load_error(scenario_path)
    _assert_names(error, plant_path, "nominal.M_x3_kg")
    assert error.key == "nominal.M_x3_kg"


def test_plant_file_by_path_loads(tmp_path: Path) -> None:
    """Control: the same plant copied unmodified to a path is accepted."""
    plant_path = _write(tmp_path, yaml.safe_load((PLANTS / "xthy_stage.yaml").read_text()), "plant.yaml")
    scenario = _shipped("xthy_mimo_ptc_22")
    scenario["plant"] = str(plant_path)
    assert load_scenario(str(_write(tmp_path, scenario))).plant.model == "xthy_stage"


def test_a_plant_with_a_base_is_the_base_with_its_own_sections_and_bad_bases_name_the_key(tmp_path: Path) -> None:
    """``base: <plant>``: the base's sections where the file gives none (xthy_stage_g12_error: another truth)."""
    from stage_cell.plants import load_plant

    derived, base = load_plant("xthy_stage_g12_error"), load_plant("xthy_stage")
    assert derived.name == "xthy_stage_g12_error" and derived.nominal_parameters == base.nominal_parameters
    assert derived.travel_limits == base.travel_limits and derived.actuator_limits == base.actuator_limits
    assert derived.truth_spec.disturbances == () and base.truth_spec.disturbances  # its own truth section
    # a truth parameter the builder does not take, named with its key; the builder's options are listed
    data = yaml.safe_load((PLANTS / "xthy_stage_g12_error.yaml").read_text())
    data["truth"]["parameters"]["g21_error"] = 0.1
    with pytest.raises(ConfigError, match=r"truth\.parameters\.g21_error.*takes \['g_m_s2', 'g12_error'\]"):
        load_plant(str(_write(tmp_path, data, "plant.yaml")))
    with pytest.raises(ConfigError, match=r"base: a plant cannot be its own base"):
        load_plant(str(_write(tmp_path, {**data, "base": "own"}, "own.yaml")))
    chained = _write(tmp_path, {"base": "xthy_stage_g12_error"}, "chained.yaml")
    with pytest.raises(ConfigError, match=r"base: 'xthy_stage_g12_error' has a base of its own"):
        load_plant(str(chained))
    with pytest.raises(ConfigError, match=r"file not found|xthy_stage_nowhere"):
        load_plant(str(_write(tmp_path, {"base": "xthy_stage_nowhere"}, "missing.yaml")))


# --------------------------------------------------------------------------------------------
# the command line


def _cli(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "stage_cell.cli", *args], cwd=REPO, capture_output=True, text=True, timeout=timeout,
    )


def test_cli_run_json() -> None:
    done = _cli("run", "xthy_mimo_ptc_22", "--json")
    assert done.returncode == 0, done.stderr
    lines = [line for line in done.stdout.splitlines() if line.strip()]
    assert len(lines) == 1
    summary = json.loads(lines[0])
    assert set(summary) >= {"scenario", "engine", "sim_seconds", "wall_seconds", "metrics"}
    assert summary["scenario"] == "xthy_mimo_ptc_22"
    assert summary["engine"] == "offline"
    assert summary["sim_seconds"] == pytest.approx(0.04, rel=1e-9)
    assert summary["wall_seconds"] > 0
    assert set(summary["metrics"]) == {"x_m", "theta_y"}
    for metrics in summary["metrics"].values():
        assert set(metrics) == {"max_error_at_frames", "max_error", "rms_error", "three_sigma", "settling_time"}
        assert metrics["max_error_at_frames"] <= 1e-12  # 002 Fig. 9: perfect tracking at T_f
        assert 0 < metrics["three_sigma"] < 3.0 * metrics["max_error"]
        assert metrics["max_error"] >= metrics["max_error_at_frames"]


def test_cli_run_help_lists_the_shipped_scenarios() -> None:
    done = _cli("run", "--help")
    assert done.returncode == 0
    for name in SHIPPED:
        assert name in done.stdout


def test_cli_run_bad_file_exits_2_with_the_error_on_stderr(tmp_path: Path) -> None:
    data = _shipped("xthy_mimo_ptc_22")
    data["feedforward"]["indexes"] = [2, 2]
    path = _write(tmp_path, data)
    done = _cli("run", str(path), "--json")
    assert done.returncode == 2
    assert done.stdout == ""
    assert str(path) in done.stderr and "feedforward.indexes" in done.stderr
    assert "Traceback" not in done.stderr


def test_cli_run_missing_scenario_exits_2() -> None:
    done = _cli("run", "no_such_scenario")
    assert done.returncode == 2
    assert "no_such_scenario" in done.stderr and "xthy_mimo_ptc_22" in done.stderr  # lists what exists


def test_cli_run_out_writes_loadable_npz(tmp_path: Path) -> None:
    done = _cli("run", "xthy_mimo_ptc_31", "--json", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    path = tmp_path / "xthy_mimo_ptc_31.npz"
    assert path.exists()
    assert Path(summary["series"]).resolve() == path.resolve()
    with np.load(path) as data:
        outputs, reference = data["outputs"], data["reference"]
        ticks = 3 * math.ceil(round(0.04 / 0.0002) / 3)  # 0.04 s rounded up to whole frames of 3 T_u
        assert outputs.shape == (ticks, 2) and reference.shape == (ticks, 2)
        assert list(data["reference_names"]) == ["x_m", "theta_y"]
        assert np.all(np.isfinite(outputs))
        # The reference is the 0 -> 100 um move of 002 Sec. 4.1; at frame instants the output equals it.
        x_m = list(data["outputs_names"]).index("x_m")
        assert reference[0, 0] == 0.0 and reference[-1, 0] == pytest.approx(1e-4, rel=1e-12)
        assert np.max(np.abs(reference[::3, 0] - outputs[::3, x_m])) <= 1e-12


def test_cli_bench_json() -> None:
    done = _cli("bench", "--repeat", "1", "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["repeat"] == 1
    assert summary["real_time_factor_best"] > 0
    assert summary["real_time_factor_best"] == pytest.approx(summary["sim_seconds"] / summary["wall_seconds_best"])
    assert "fused_over_block_path_median_ratio" not in summary


def test_cli_bench_rejects_no_repeat() -> None:
    done = _cli("bench", "--repeat", "0")
    assert done.returncode == 2 and "--repeat must be >= 1" in done.stderr, done.stderr


def test_cli_bench_block_path_prints_both_engines_and_their_ratio() -> None:
    done = _cli("bench", "--repeat", "2", "--block-path", "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["block_path_real_time_factor_median"] > 0 and summary["fused_over_block_path_median_ratio"] > 0
