"""A bag whose recorder died: its flushed chunks survive, `recover_bag` makes it readable, the analysis says where."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from bagtools import offline_messages, run_metadata

from stage_cell.analysis import load_run, run_metrics
from stage_cell.bag import RUN_METADATA_FILE, BagWriter, read_series, recover_bag
from stage_cell.engine.offline import run_offline
from stage_cell.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]


def _crashed_bag(tmp_path: Path, flush_after: int, unflushed: int, partial_bytes: bytes = b"") -> tuple[Path, int]:
    """A gantry bag as a recorder killed after ``flush_after`` + ``unflushed`` messages leaves it on disk.

    The writer flushes after the first ``flush_after`` messages (in time order), then writes
    ``unflushed`` more; the bag folder is copied as it is on disk at that moment (what a SIGKILL
    leaves), with ``partial_bytes`` appended as a record cut off mid-write. Returns the copy and
    the tick after the last truth sample that was flushed.
    """
    scenario = load_scenario("gantry_multirate_vsptc")
    result = run_offline(scenario)
    # in the order a recorder receives them: reference and feedforward chunks ahead of their stamps
    lead = {"/stage/reference": 2 * 256, "/stage/feedforward": 256}
    messages = offline_messages(scenario, result)
    records = sorted(
        ((tick - lead.get(topic, 0), ns, tick, topic, data) for topic, msgs in messages.items()
         for tick, ns, data in msgs),
        key=lambda r: (r[0], r[1]),
    )
    records = [r[1:] for r in records]
    assert [r[0] for r in records] != sorted(r[0] for r in records)  # not in timestamp order
    writer = BagWriter(tmp_path / "live")
    writer.set_run_metadata(run_metadata(scenario, result))
    truth_end = 0
    for ns, tick, topic, data in records[:flush_after]:
        writer.write(topic, ns, data)
        if topic == "/stage/truth":
            truth_end = tick + 256
    writer.flush()
    for ns, _, topic, data in records[flush_after:flush_after + unflushed]:
        writer.write(topic, ns, data)
    crashed = tmp_path / "crashed"
    shutil.copytree(tmp_path / "live", crashed)
    writer.close()
    if partial_bytes:
        with open(next(crashed.glob("*.mcap")), "ab") as handle:
            handle.write(partial_bytes)
    return crashed, truth_end


def test_a_killed_recorder_leaves_the_flushed_chunks_and_recover_makes_them_readable(tmp_path: Path) -> None:
    bag, truth_end = _crashed_bag(tmp_path, flush_after=40, unflushed=5, partial_bytes=b"\x06\x00\x10\x00\x00")
    assert not (bag / "metadata.yaml").exists() and (bag / RUN_METADATA_FILE).exists()
    with pytest.raises(Exception):  # noqa: B017 - what rosbags raises for a bag without metadata varies
        read_series(bag)
    done = recover_bag(bag)
    assert done.recovered and done.bytes_dropped == 5
    assert done.message_count == 40  # the flushed messages, not the 5 held in memory
    run = load_run(bag)  # metadata.yaml and the run description are back
    assert run.scenario == "gantry_multirate_vsptc"
    assert run.cut_short_tick == truth_end < run.duration_ticks
    assert any(p.startswith("the run was cut short: the truth ends at tick") for p in run.problems), run.problems
    metrics = run_metrics(run)["X2"]
    assert metrics["samples"] == truth_end  # the metrics are those of what was recorded
    # a second recover changes nothing
    assert not recover_bag(bag).recovered


def test_recover_leaves_a_complete_bag_as_it_is(tmp_path: Path) -> None:
    bag, _ = _crashed_bag(tmp_path, flush_after=10, unflushed=0)
    complete = tmp_path / "live"
    before = (complete / "metadata.yaml").read_text()
    done = recover_bag(complete)
    assert not done.recovered and done.bytes_dropped == 0
    assert (complete / "metadata.yaml").read_text() == before


def test_recover_cli_and_analyze_say_where_the_run_ends(tmp_path: Path) -> None:
    bag, truth_end = _crashed_bag(tmp_path, flush_after=30, unflushed=3)
    done = subprocess.run([sys.executable, "-m", "stage_cell.cli", "recover", str(bag), "--json"], cwd=REPO,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["recovered"] and summary["message_count"] == 30
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 30 and info["storage_identifier"] == "mcap" and info["version"] == 9
    analyzed = subprocess.run([sys.executable, "-m", "stage_cell.cli", "analyze", str(bag)], cwd=REPO,
                              capture_output=True, text=True, timeout=60)
    assert analyzed.returncode == 0, analyzed.stderr
    assert f"the run was cut short: the truth ends at tick {truth_end - 1}" in analyzed.stderr


def test_recover_names_what_is_missing(tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="no MCAP file"):
        recover_bag(empty)
    (empty / "empty.mcap").write_bytes(b"")
    with pytest.raises(ValueError, match="bad magic"):
        recover_bag(empty)
