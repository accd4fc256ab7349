"""The live view's sample handling without ROS: decimation, order, the error, what waits for the reference."""

from __future__ import annotations

import math
import subprocess
from array import array
from pathlib import Path
from types import SimpleNamespace

import pytest

from stage_cell.nodes.live_view import PENDING_S, PlantView, decimated, decimation_ticks

LAYOUT = {"outputs": ["X", "Y"], "inputs": ["F"]}
TRACKS = [{"metric": "X", "axis": "X", "reference_topic": "/ref"}]


def _block(tick: int, names: list[str], rows: list[list[float]], period: int = 1) -> SimpleNamespace:
    return SimpleNamespace(tick=tick, period_ticks=period, num_samples=len(rows), channel_names=names,
                           data=array("d", [v for row in rows for v in row]))


def _truth(tick: int, n: int) -> SimpleNamespace:
    return _block(tick, ["x.p", "y.X", "y.Y", "u.F", "u_cmd.F"],
                  [[0.0, 1.0 * k, 2.0 * k, 3.0 * k, 9.0] for k in range(tick, tick + n)])


def _reference(tick: int, n: int) -> SimpleNamespace:
    return _block(tick, ["X.d0", "X.d1"], [[0.5 * k, 0.0] for k in range(tick, tick + n)])


def _view(step: int = 2) -> tuple[PlantView, list[tuple[str, int, dict]]]:
    sent: list[tuple[str, int, dict]] = []
    return PlantView("stage", LAYOUT, TRACKS, step, 1e-3, lambda *m: sent.append(m)), sent


def test_decimation_is_the_rate_in_ticks_and_a_rate_beyond_1_khz_is_refused() -> None:
    assert decimation_ticks(200.0, 1e-4) == 50
    assert decimation_ticks(1000.0, 1e-3) == 1
    assert decimation_ticks(200.0, 0.1) == 1  # never fewer than every tick
    for bad in (0.0, -1.0, 1001.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="rate_hz"):
            decimation_ticks(bad, 1e-4)


@pytest.mark.parametrize("first, period, samples, step", [(0, 1, 10, 3), (7, 1, 20, 5), (8, 4, 9, 16),
                                                          (3, 2, 11, 3), (5, 3, 7, 1)])
def test_decimated_indices_are_the_samples_on_the_decimation_grid(first: int, period: int, samples: int,
                                                                   step: int) -> None:
    want = [i for i in range(samples) if (first + i * period) % step == 0]
    assert list(decimated(first, period, samples, step)) == want


def test_truth_waits_for_its_reference_then_goes_out_in_tick_order_with_the_error() -> None:
    view, sent = _view()
    view.add_truth(_truth(0, 10))
    assert sent == []  # no reference yet: the error cannot be formed
    view.add_reference("/ref", _reference(0, 6))  # ticks 0..5: truth 0, 2, 4 can go
    ticks = [t for topic, t, _ in sent if topic == "/stage/outputs"]
    assert ticks == [0, 2, 4]
    view.add_reference("/ref", _reference(5, 20))  # overlapping chunk, as the generators send them
    outputs = [(t, v) for topic, t, v in sent if topic == "/stage/outputs"]
    errors = {t: v for topic, t, v in sent if topic == "/stage/error"}
    assert [t for t, _ in outputs] == [0, 2, 4, 6, 8]
    assert outputs[3][1] == {"X": 6.0, "Y": 12.0}
    assert {t: v["X"] for t, v in errors.items()} == {t: 0.5 * t - 1.0 * t for t in (0, 2, 4, 6, 8)}
    assert [v for topic, _, v in sent if topic == "/stage/inputs"][-1] == {"F": 24.0}
    view.add_truth(_truth(8, 4))  # tick 8 again (a block boundary): not sent twice
    assert [t for topic, t, _ in sent if topic == "/stage/outputs"] == [0, 2, 4, 6, 8, 10]


def test_a_plant_without_a_tracked_axis_goes_out_at_once_with_its_values_as_they_are() -> None:
    sent: list[tuple[str, int, dict]] = []
    view = PlantView("slave", LAYOUT, [], 1, 1e-3, lambda *m: sent.append(m))
    assert set(view.topics()) == {"/slave/outputs", "/slave/inputs"}
    block = _truth(0, 2)
    block.data[1] = math.nan  # y.X of tick 0
    view.add_truth(block)
    assert [(topic, t) for topic, t, _ in sent] == [("/slave/outputs", 0), ("/slave/inputs", 0),
                                                    ("/slave/outputs", 1), ("/slave/inputs", 1)]
    assert math.isnan(sent[0][2]["X"]) and sent[0][2]["Y"] == 0.0  # the node names it under "nonfinite"


def test_a_reference_that_never_comes_holds_at_most_the_pending_window() -> None:
    view, sent = _view(step=1)
    window = round(PENDING_S / 1e-3)
    view.add_truth(_truth(0, window + 5))
    outputs = [t for topic, t, _ in sent if topic == "/stage/outputs"]
    assert outputs == list(range(5))  # the oldest go out, without a reference
    assert all(v == {} for topic, _, v in sent if topic in ("/stage/reference", "/stage/error"))


@pytest.mark.parametrize("args, says", [
    (["run", "gantry_multirate_vsptc", "--live"], "needs --engine ros"),
    (["run", "gantry_multirate_vsptc", "--engine", "ros", "--live", "70000"], "--live: port 70000"),
    (["launch", "gantry_multirate_vsptc", "--live", "--live-rate", "5000"], "--live-rate: 5000"),
])
def test_wrong_live_options_are_refused_before_anything_starts(repo: Path, args: list[str], says: str) -> None:
    proc = subprocess.run([str(repo / ".venv/bin/stagecell"), *args], capture_output=True, text=True, timeout=60,
                          cwd=repo)
    assert proc.returncode == 2 and says in proc.stderr, (proc.returncode, proc.stderr)
