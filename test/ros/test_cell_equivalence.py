"""The ROS engine equals the offline engine, sample for sample, through real node processes.

``stagecell run SCENARIO --engine ros --json`` launches the five node processes,
commands the scenario's moves over ``~/move`` (point-to-point kinds) or runs the
programmed profile (the scan), records the bag and analyzes it. Every recorded
sample is compared with :func:`stage_cell.engine.offline.run_offline` of the same
scenario within 1e-12 relative (DESIGN.md: the ROS engine is the offline blocks,
wired over DDS), and two ROS runs of the same scenario must give identical samples.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from stage_cell.bag import (
    TOPIC_FEEDBACK_LOG,
    TOPIC_FEEDFORWARD,
    TOPIC_MEASUREMENT_LOG,
    TOPIC_REFERENCE,
    TOPIC_TRUTH,
    read_run_metadata,
    read_series,
    storage_files,
)
from stage_cell.engine.offline import run_offline
from stage_cell.scenario import load_scenario

RELATIVE = 1e-12


def _ros_run(repo: Path, ros_env: dict[str, str], scenario: str, out: Path) -> dict:
    proc = subprocess.run(
        [str(repo / ".venv/bin/stagecell"), "run", scenario, "--engine", "ros", "--json", "--out", str(out)],
        capture_output=True, text=True, env=ros_env, timeout=240, cwd=repo,
    )
    assert proc.returncode == 0, f"stagecell run {scenario} --engine ros failed:\n{proc.stderr[-4000:]}"
    return json.loads(proc.stdout)


def _assert_close(name: str, ros: np.ndarray, offline: np.ndarray) -> None:
    assert ros.shape == offline.shape, f"{name}: shape {ros.shape} in the bag, {offline.shape} offline"
    scale = np.maximum(np.abs(offline), np.finfo(float).tiny)
    worst = float(np.max(np.abs(ros - offline) / scale)) if offline.size else 0.0
    # relative where the value is not tiny, absolute 1e-300 around zero
    bad = np.abs(ros - offline) > RELATIVE * np.abs(offline) + 1e-300
    assert not bad.any(), f"{name}: {int(bad.sum())} samples differ, worst relative {worst:.3e}"


def _compare_with_offline(bag: Path, scenario_name: str) -> None:
    scenario = load_scenario(scenario_name)
    offline = run_offline(scenario)
    series = read_series(bag)
    total = scenario.duration_ticks
    s, n = offline.signals, offline.names
    for topic in (TOPIC_REFERENCE, TOPIC_FEEDFORWARD, TOPIC_TRUTH, TOPIC_MEASUREMENT_LOG, TOPIC_FEEDBACK_LOG):
        assert topic in series, f"{topic} missing from the bag"
        assert not series[topic].problems, f"{topic}: {series[topic].problems}"
    truth = series[TOPIC_TRUTH]
    np.testing.assert_array_equal(truth.ticks, np.arange(total))
    for prefix, key in (("x.", "states"), ("y.", "outputs"), ("u.", "applied_inputs"), ("u_cmd.", "inputs")):
        for j, name in enumerate(n[key]):
            _assert_close(f"{TOPIC_TRUTH} {prefix}{name}", truth.channel(prefix + name), s[key][:, j])
    reference = series[TOPIC_REFERENCE]
    keep = reference.ticks < total
    for j, axis in enumerate(n["reference"]):
        _assert_close(f"{TOPIC_REFERENCE} {axis}.d0", reference.channel(f"{axis}.d0")[keep], s["reference"][:, j])
    ff = series[TOPIC_FEEDFORWARD]
    keep = ff.ticks < total
    for j, name in enumerate(n["ff_inputs"]):
        _assert_close(f"{TOPIC_FEEDFORWARD} u_o.{name}", ff.channel(f"u_o.{name}")[keep], s["ff_inputs"][:, j])
    for j, name in enumerate(n["nominal"]):
        _assert_close(f"{TOPIC_FEEDFORWARD} nominal.{name}", ff.channel(f"nominal.{name}")[keep], s["nominal"][:, j])
    measured = series[TOPIC_MEASUREMENT_LOG]
    for j, name in enumerate(n["measured"]):
        _assert_close(f"{TOPIC_MEASUREMENT_LOG} y_meas.{name}", measured.channel(f"y_meas.{name}"), s["measured"][:, j])
    feedback = series[TOPIC_FEEDBACK_LOG]
    for j, name in enumerate(n["feedback"]):
        _assert_close(f"{TOPIC_FEEDBACK_LOG} u_fb.{name}", feedback.channel(f"u_fb.{name}"), s["feedback"][:, j])


@pytest.mark.parametrize("scenario", ["gantry_multirate_vsptc", "xthy_mimo_ptc_22", "lssco_nano_stage_fb"])
def test_ros_engine_equals_offline_engine(repo: Path, ros_env: dict[str, str], tmp_path: Path, scenario: str) -> None:
    """Every sample of every recorded topic equals the offline engine's within 1e-12 relative.

    ``lssco_nano_stage_fb`` runs the LSSCO (000 Ch. 7) inside the feedback node: the
    observer selected in the feedback block works in the ROS cell as it does offline.
    """
    summary = _ros_run(repo, ros_env, scenario, tmp_path)
    assert summary["engine"] == "ros" and summary["scenario"] == scenario
    assert summary["real_time_factor"] > 0
    bag = Path(summary["bag"])
    _compare_with_offline(bag, scenario)
    # the analyzed metrics are the offline metrics of the same samples
    offline = run_offline(load_scenario(scenario)).metrics()
    for axis, metrics in offline.items():
        expected = metrics.as_dict()
        got = summary["metrics"][axis]
        assert got["max_error_at_frames"] == pytest.approx(expected["max_error_at_frames"], rel=1e-9, abs=1e-300)
        assert got["max_error"] == pytest.approx(expected["max_error"], rel=1e-9)
        assert (got["settling_time"] is None) == (expected["settling_time"] is None)


def test_bag_is_mcap_with_stored_definitions(repo: Path, ros_env: dict[str, str], tmp_path: Path) -> None:
    """The bag is rosbag2 version 9, MCAP, and opens with AnyReader using only the definitions it stores."""
    import yaml
    from rosbags.highlevel import AnyReader

    summary = _ros_run(repo, ros_env, "xthy_mimo_ptc_31", tmp_path)
    bag = Path(summary["bag"])
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    files = storage_files(bag)
    assert files and all(f.read_bytes()[:8] == b"\x89MCAP0\r\n" for f in files)
    with AnyReader([bag]) as reader:  # no typestore given: definitions come from the bag
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types[TOPIC_TRUTH] == "stage_interfaces/msg/SampleBlock"
        count = 0
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            assert msg.num_samples * len(msg.channel_names) == len(msg.data)
            count += 1
    assert count == info["message_count"] > 0
    assert read_run_metadata(bag)["scenario"] == "xthy_mimo_ptc_31"


def test_two_ros_runs_are_identical(repo: Path, ros_env: dict[str, str], tmp_path: Path) -> None:
    """Lockstep makes a ROS run deterministic: two runs of a scenario record bit-identical samples."""
    first = Path(_ros_run(repo, ros_env, "xthy_mimo_ptc_22", tmp_path / "a")["bag"])
    second = Path(_ros_run(repo, ros_env, "xthy_mimo_ptc_22", tmp_path / "b")["bag"])
    a, b = read_series(first), read_series(second)
    assert sorted(a) == sorted(b)
    for topic in a:
        assert a[topic].channels == b[topic].channels
        np.testing.assert_array_equal(a[topic].ticks, b[topic].ticks)
        assert np.array_equal(a[topic].data, b[topic].data), f"{topic}: samples differ between two runs"
