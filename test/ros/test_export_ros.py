"""``stagecell export`` of bags recorded through ROS: every sample, at tick x T_u, bit for bit.

Two short runs through the cell (gantry_multirate_vsptc: one plant; master_slave_ver4_disturbed: two plants,
a stream at 2 T_u, a move log) are exported with the command to MCAP, Parquet and CSV and read back with
independent readers (``mcap``, pyarrow, the csv module; test/unit/bagtools.py ``check_*_export``). The bag
itself is as rosbag2 on Jazzy writes it (ros_distro, offered QoS) and ``stagecell analyze`` reads it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit"))  # bagtools, shared with the unit tests
from bagtools import check_csv_export, check_mcap_export, check_parquet_export, json_value, within_run

from stage_cell.bag import read_moves, read_run_metadata, read_series
from stage_cell.export import error_topic

SCENARIOS = ("gantry_multirate_vsptc", "master_slave_ver4_disturbed")


@pytest.fixture(scope="module")
def recorded(repo: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The bag of a ROS run of each scenario."""
    from conftest import isolated_ros_env

    out = tmp_path_factory.mktemp("runs")
    bags = {}
    for scenario in SCENARIOS:
        proc = subprocess.run([str(repo / ".venv/bin/stagecell"), "run", scenario, "--engine", "ros", "--json",
                               "--out", str(out)], capture_output=True, text=True, env=isolated_ros_env(), cwd=repo,
                              timeout=300)
        assert proc.returncode == 0, proc.stderr[-4000:]
        bags[scenario] = Path(json.loads(proc.stdout)["bag"])
    return bags


def _export(repo: Path, bag: Path, out: Path, to: str) -> dict:
    proc = subprocess.run([str(repo / ".venv/bin/stagecell"), "export", str(bag), str(out), "--to", to, "--json"],
                          capture_output=True, text=True, cwd=repo, timeout=300)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(proc.stdout)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_export_of_a_ros_run_has_every_sample_bit_for_bit(repo: Path, recorded: dict[str, Path], tmp_path: Path,
                                                          scenario: str) -> None:
    bag = recorded[scenario]
    series = within_run(read_series(bag), bag)
    metadata = read_run_metadata(bag)
    duration = metadata["duration_ticks"]
    truth_topics = [plant["truth_topic"] for plant in metadata["plants"].values()]
    for topic, s in series.items():  # what the ROS run recorded: the run's ticks, every period
        assert s.problems == [], s.problems
        if topic in truth_topics or topic.endswith(("/measurement_log", "/feedback_log")):
            assert s.ticks.size == duration // s.period_ticks, topic
    summary = _export(repo, bag, tmp_path / "run.mcap", "mcap")
    samples = check_mcap_export(tmp_path / "run.mcap", series)
    for track in metadata["tracks"]:  # the derived errors: /<plant>/error, a field per tracked output
        errors = samples[error_topic(track["plant"])]
        assert summary["samples"][error_topic(track["plant"])] == len(errors) == duration
        assert all(isinstance(json_value(obj, track["metric"]), float) for _, _, obj in errors)
    for topic in truth_topics:
        assert len(samples[topic]) == duration
    for topic, s in series.items():  # every stream: the run's ticks at its period, no more (issue 24)
        assert summary["samples"][topic] == len(samples[topic]) == -(-duration // s.period_ticks), topic
    moves = read_moves(bag)  # the move log: one JSON message per MoveRecord
    assert bool(moves) == (scenario == "master_slave_ver4_disturbed")
    assert {m.topic for m in moves} <= set(summary["records"])
    assert summary["records"] == {topic: sum(m.topic == topic for m in moves) for topic in summary["records"]}
    assert [obj["move_id"] for m in moves[:1] for _, _, obj in samples[m.topic]] == [m.move_id for m in moves]
    parquet = _export(repo, bag, tmp_path / "parquet", "parquet")
    check_parquet_export([Path(f) for f in parquet["files"]], series)
    assert sorted(Path(f).name for f in parquet["files"]) == sorted(
        {f"period_{s.period_ticks}_ticks.parquet" for s in series.values()})
    csv = _export(repo, bag, tmp_path / "csv", "csv")
    check_csv_export([Path(f) for f in csv["files"]], series)


def test_a_ros_bag_is_as_rosbag2_on_jazzy_writes_it(repo: Path, recorded: dict[str, Path]) -> None:
    bag = recorded["master_slave_ver4_disturbed"]
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["ros_distro"] == "jazzy"
    profiles = {e["topic_metadata"]["name"]: e["topic_metadata"]["offered_qos_profiles"]
                for e in info["topics_with_message_count"]}
    assert [p["history"] for p in profiles["/master/truth"]] == ["keep_all"]
    assert [p["history"] for p in profiles["/master/move_log"]] == ["keep_all"]
    assert [(p["history"], p["depth"]) for p in profiles["/master/progress"]] == [("keep_last", 100)]
    assert all(p[0]["reliability"] == "reliable" and p[0]["durability"] == "volatile" for p in profiles.values())
    proc = subprocess.run([sys.executable, "-m", "stage_cell.cli", "analyze", str(bag), "--json"], cwd=repo,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "master.X" in json.loads(proc.stdout)["metrics"]
