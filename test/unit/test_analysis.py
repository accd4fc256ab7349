"""Bag analysis: bags built from offline runs give back the offline metrics, plots, reports, the CLI.

The bags are real rosbag2 MCAP bags on disk, written by ``stage_cell.bag.BagWriter``
from SampleBlock messages serialized by rclpy exactly as the nodes publish them
(``bagtools.write_offline_bag``).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from bagtools import write_offline_bag

from stage_cell import channels
from stage_cell.analysis import (
    BagError,
    compare,
    error_spectrum,
    format_value,
    load_run,
    metric_cells,
    run_metrics,
    write_plots,
    write_report,
)
from stage_cell.bag import TOPIC_FEEDFORWARD, TOPIC_REFERENCE, TOPIC_TRUTH, storage_files
from stage_cell.cli.analysis import main
from stage_cell.engine.offline import RunResult, run_offline
from stage_cell.json_values import jsonable
from stage_cell.scenario import Scenario, load_scenario

SCENARIOS = ("gantry_multirate_vsptc", "xthy_mimo_ptc_22")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class Recorded:
    def __init__(self, scenario: Scenario, result: RunResult, bag: Path) -> None:
        self.scenario, self.result, self.bag = scenario, result, bag


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Recorded]:
    root = tmp_path_factory.mktemp("bags")
    out = {}
    for name in SCENARIOS:
        scenario = load_scenario(name)
        result = run_offline(scenario)
        out[name] = Recorded(scenario, result, write_offline_bag(root / name, scenario, result))
    return out


@pytest.fixture(scope="module")
def gantry(recorded: dict[str, Recorded]) -> Recorded:
    return recorded["gantry_multirate_vsptc"]


def _is_png(path: Path) -> bool:
    return path.read_bytes()[:8] == PNG_SIGNATURE and path.stat().st_size > 5000


# --------------------------------------------------------------------------------------------
# load_run and run_metrics


@pytest.mark.parametrize("name", SCENARIOS)
def test_bag_metrics_are_the_offline_metrics(recorded: dict[str, Recorded], name: str) -> None:
    rec = recorded[name]
    run = load_run(rec.bag)
    assert run.problems == []
    expected = rec.result.metrics()
    metrics = run_metrics(run)
    assert list(metrics) == list(expected) == list(rec.result.names["reference"])
    for axis, reference in expected.items():
        for key, value in reference.as_dict().items():
            assert metrics[axis][key] == value, (axis, key)  # exactly the same floats (or both None)
        error = rec.result.error(axis)
        between = np.abs(error)[np.arange(error.size) % rec.result.frame_ticks != 0]
        assert metrics[axis]["max_error_between_frames"] == float(between.max())
        assert metrics[axis]["samples"] == rec.scenario.duration_ticks and metrics[axis]["missing_ticks"] == 0
        assert metrics[axis]["tolerance"] == rec.result.tolerances.get(axis)


@pytest.mark.parametrize("name", SCENARIOS)
def test_bag_signals_are_the_offline_signals(recorded: dict[str, Recorded], name: str) -> None:
    rec = recorded[name]
    run, s, n = load_run(rec.bag), rec.result.signals, rec.result.names
    total = rec.scenario.duration_ticks
    assert run.scenario == name and run.duration_ticks == total
    assert run.tick_period_s == rec.result.tick_period_s and run.frame_ticks == rec.result.frame_ticks
    assert run.settle_start_tick == rec.result.settle_start_tick and run.tolerances == rec.result.tolerances
    ticks = np.arange(total)
    for signals, key in [
        (run.reference, "reference"), (run.outputs, "outputs"), (run.inputs, "applied_inputs"),
        (run.commanded_inputs, "inputs"), (run.states, "states"), (run.feedforward, "ff_inputs"),
        (run.nominal, "nominal"),
    ]:
        np.testing.assert_array_equal(signals.ticks, ticks)  # the reference chunks reach past the end: cut
        assert signals.names == n[key]
        for i, channel in enumerate(n[key]):
            np.testing.assert_array_equal(signals[channel], s[key][:, i], err_msg=f"{key}.{channel}")
    n_y = rec.scenario.periods.n_y
    for signals, key in [(run.measured, "measured"), (run.feedback, "feedback")]:
        np.testing.assert_array_equal(signals.ticks, np.arange(0, total, n_y))
        assert signals.period_ticks == n_y
        for i, channel in enumerate(n[key]):
            np.testing.assert_array_equal(signals[channel], s[key][:, i])
    # the stored reference carries every derivative the trajectory generator publishes, per axis
    channels = run.series[TOPIC_REFERENCE].channels
    for axis in rec.result.names["reference"]:
        assert f"{axis}.d0" in channels and f"{axis}.d1" in channels


def test_bag_is_mcap_and_self_describing(gantry: Recorded) -> None:
    from rosbags.highlevel import AnyReader

    files = storage_files(gantry.bag)
    assert files and all(f.suffix == ".mcap" for f in files)
    assert [p.name for p in gantry.bag.iterdir() if p.is_file()] != []
    info = yaml.safe_load((gantry.bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    with AnyReader([gantry.bag]) as reader:  # no typestore: only the definitions stored in the bag
        connection = next(c for c in reader.connections if c.topic == TOPIC_TRUTH)
        assert "float64[] data" in connection.msgdef.data
        _, timestamp, raw = next(reader.messages(connections=[connection]))
        msg = reader.deserialize(raw, connection.msgtype)
    assert msg.tick == 0 and timestamp == 0 and msg.period_ticks == 1
    assert channels.OUTPUT + "X2" in msg.channel_names and channels.APPLIED_INPUT + "f_N" in msg.channel_names
    assert msg.num_samples * len(msg.channel_names) == len(msg.data)
    column = gantry.result.names["outputs"].index("X2")
    y = np.asarray(msg.data).reshape(msg.num_samples, -1)[:, list(msg.channel_names).index(channels.OUTPUT + "X2")]
    np.testing.assert_array_equal(y, gantry.result.signals["outputs"][: msg.num_samples, column])


def test_gaps_are_reported_and_metrics_use_the_samples_present(gantry: Recorded, tmp_path: Path) -> None:
    bag = write_offline_bag(tmp_path / "gap", gantry.scenario, gantry.result, drop={TOPIC_TRUTH: {3}})
    run = load_run(bag)
    assert any(p.startswith(TOPIC_TRUTH) and "gap between tick 767 and tick 1024" in p for p in run.problems)
    assert any(p.startswith(TOPIC_TRUTH) and "256 of 5400 samples" in p for p in run.problems)
    metrics = run_metrics(run)["X2"]
    assert metrics["missing_ticks"] == 256 and metrics["samples"] == 5400 - 256
    error = gantry.result.error("X2")
    present = np.ones(error.size, bool)
    present[768:1024] = False
    assert metrics["max_error"] == float(np.abs(error[present]).max())
    assert metrics["settling_time"] == gantry.result.metrics()["X2"].settling_time  # the gap is before settling

    # a missing last chunk of the feedforward: not a gap between blocks, still reported
    bag = write_offline_bag(tmp_path / "tail", gantry.scenario, gantry.result, drop={TOPIC_FEEDFORWARD: {21}})
    problems = load_run(bag).problems
    assert any(p.startswith(TOPIC_FEEDFORWARD) and "missing" in p for p in problems), problems


def test_missing_topic_is_an_error_naming_bag_and_topic(gantry: Recorded, tmp_path: Path) -> None:
    bag = write_offline_bag(tmp_path / "noref", gantry.scenario, gantry.result, drop={TOPIC_REFERENCE: "all"})
    with pytest.raises(BagError) as info:
        load_run(bag)
    assert str(bag) in str(info.value) and TOPIC_REFERENCE in str(info.value)
    bag = write_offline_bag(tmp_path / "noff", gantry.scenario, gantry.result, drop={TOPIC_FEEDFORWARD: "all"})
    run = load_run(bag)  # optional topic: reported, the metrics still work
    assert run.feedforward is None and any(TOPIC_FEEDFORWARD in p for p in run.problems)
    assert run_metrics(run)["X2"]["max_error"] == gantry.result.metrics()["X2"].max_error


def test_not_a_bag_is_a_bag_error(tmp_path: Path) -> None:
    (tmp_path / "file.txt").write_text("not a bag")
    (tmp_path / "empty").mkdir()
    for path in (tmp_path / "file.txt", tmp_path / "empty", tmp_path / "missing"):
        with pytest.raises(BagError, match=str(path)):
            load_run(path)


# --------------------------------------------------------------------------------------------
# spectrum


def test_spectrum_of_a_sine_peaks_at_its_frequency_and_amplitude() -> None:
    T = 1 / 3000
    t = np.arange(6000) * T  # 2 s: 0.5 Hz bins
    amplitude, frequency = 3.7e-7, 137.5
    freqs, spectrum = error_spectrum(amplitude * np.sin(2 * np.pi * frequency * t + 0.3) + 1e-8, T)
    assert freqs[1] == pytest.approx(0.5) and freqs[-1] == pytest.approx(1500.0)
    peak = int(np.argmax(spectrum[1:])) + 1
    assert freqs[peak] == pytest.approx(frequency)
    assert spectrum[peak] == pytest.approx(amplitude, rel=0.01)
    assert spectrum[0] == pytest.approx(1e-8, rel=0.01)  # the offset, at 0 Hz
    # off a bin the peak stays within one bin, the amplitude within the Hann scalloping loss
    freqs, spectrum = error_spectrum(amplitude * np.sin(2 * np.pi * 100.25 * t), T)
    peak = int(np.argmax(spectrum))
    assert abs(freqs[peak] - 100.25) <= 0.5 and 0.84 * amplitude < spectrum[peak] <= amplitude * 1.001


# --------------------------------------------------------------------------------------------
# plots, report, comparison


def test_plots_are_png_files(gantry: Recorded, tmp_path: Path) -> None:
    paths = write_plots(load_run(gantry.bag), tmp_path / "plots")
    assert [p.name for p in paths] == ["tracking.png", "error.png", "inputs.png", "spectrum.png"]
    for path in paths:
        assert path.parent == tmp_path / "plots" and _is_png(path), path


def test_report_is_self_contained_html_with_the_metrics(gantry: Recorded, tmp_path: Path) -> None:
    run = load_run(gantry.bag)
    run.metadata["note"] = "<script>alert(1)</script> & more"
    path = write_report([run], tmp_path / "report.html")
    text = path.read_text()
    assert text.startswith("<!DOCTYPE html>") and text.count("<img ") == 4
    assert text.count('src="data:image/png;base64,') == 4 and "src=\"http" not in text
    assert "<script>" not in text and "&lt;script&gt;alert(1)&lt;/script&gt; &amp; more" in text
    for cell in metric_cells(run_metrics(run)["X2"]):
        assert f"<td>{cell}</td>" in text
    assert "gantry_multirate_vsptc" in text and "settle_start_tick" in text


def test_compare_rows_overlays_and_report(recorded: dict[str, Recorded], tmp_path: Path) -> None:
    runs = [load_run(rec.bag) for rec in recorded.values()]
    comparison = compare(runs, tmp_path / "cmp")
    assert [(row["run"], row["axis"]) for row in comparison.rows] == [(1, "X2"), (2, "x_m"), (2, "theta_y")]
    assert comparison.rows[0]["max_error"] == recorded["gantry_multirate_vsptc"].result.metrics()["X2"].max_error
    assert [p.name for p in comparison.plots] == [
        "compare_error_X2.png", "compare_error_x_m.png", "compare_error_theta_y.png", "compare_errors.png"]
    assert all(_is_png(p) for p in comparison.plots)
    assert compare(runs, None).plots == []
    text = write_report(runs, tmp_path / "both.html").read_text()
    assert text.count("<img ") == 4 + 4 + 4  # the comparison (3 axes and all of them), each run's 4
    for row in comparison.rows:
        assert "".join(f"<td>{c}</td>" for c in metric_cells(row)) in text


# --------------------------------------------------------------------------------------------
# CLI


def test_json_form_of_infinities_and_none() -> None:
    assert jsonable({"a": math.inf, "b": -math.inf, "c": None, "d": [np.float64(1.5), np.int64(2)]}) == {
        "a": "inf", "b": "-inf", "c": None, "d": [1.5, 2]}
    assert format_value(math.inf) == "inf" and format_value(None) == "-" and format_value(1.23456e-7) == "1.235e-07"


def test_analyze_json_in_a_subprocess(gantry: Recorded) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "stage_cell.cli.analysis", "analyze", str(gantry.bag), "--json"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1
    summary = json.loads(lines[0])
    assert summary["bag"] == str(gantry.bag) and summary["scenario"] == "gantry_multirate_vsptc"
    assert summary["problems"] == []
    expected = gantry.result.metrics()["X2"].as_dict()
    assert list(summary["metrics"]) == ["X2"]
    for key, value in expected.items():
        assert summary["metrics"]["X2"][key] == value, key


def test_analyze_a_path_that_is_not_a_bag_exits_2(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("hello")
    proc = subprocess.run(
        [sys.executable, "-m", "stage_cell.cli.analysis", "analyze", str(tmp_path / "notes.txt")],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2 and proc.stderr.startswith("error: ") and "notes.txt" in proc.stderr
    assert proc.stdout == ""


def test_analyze_table_plots_and_report(gantry: Recorded, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["analyze", str(gantry.bag), "--plots", str(tmp_path / "p"), "--report", str(tmp_path / "r.html")]) == 0
    out = capsys.readouterr().out
    metrics = run_metrics(load_run(gantry.bag))["X2"]
    row = next(line for line in out.splitlines() if line.startswith("X2 "))
    assert row.split() == ["X2", *metric_cells(metrics)]
    assert "max err @frames" in out and "report: " in out
    assert sorted(p.name for p in (tmp_path / "p").glob("*.png")) == [
        "error.png", "inputs.png", "spectrum.png", "tracking.png"]
    assert (tmp_path / "r.html").read_text().count("<img ") == 4
    assert main(["analyze", str(tmp_path / "nothing")]) == 2
    assert capsys.readouterr().err.startswith("error: ")


def test_compare_cli(recorded: dict[str, Recorded], capsys: pytest.CaptureFixture) -> None:
    bags = [str(rec.bag) for rec in recorded.values()]
    assert main(["compare", *bags]) == 0
    out = capsys.readouterr().out
    assert f"[1] {bags[0]}" in out and f"[2] {bags[1]}" in out and "theta_y" in out
    assert main(["compare", *bags, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert [run["scenario"] for run in summary["runs"]] == list(SCENARIOS)
    assert summary["runs"][1]["metrics"]["x_m"]["settling_time"] is None  # no tolerance in that scenario
    assert main(["compare", bags[0]]) == 2


@pytest.mark.parametrize("command", ["analyze", "compare"])
def test_help_describes_the_metrics(command: str, capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "BAG" in out and "settling" in out and "--json" in out and "--report" in out
