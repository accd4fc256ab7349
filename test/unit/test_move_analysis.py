"""Per-move metrics of a run (stage_cell.analysis.moves), on an offline run with a move log of its own."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stage_cell.analysis.moves import move_lines, move_results, move_summary
from stage_cell.bag import MoveLogEntry
from stage_cell.blocks.moves import MoveRequest, MoveScheduler, replay_scenario
from stage_cell.engine.offline import run_offline
from stage_cell.metrics import settling_time
from stage_cell.scenario import load_scenario


@pytest.fixture(scope="module")
def moved() -> tuple[object, list[MoveLogEntry]]:
    """The gantry cell with three moves: two back to back, the third after a pause longer than the window."""
    scenario = load_scenario("gantry_multirate_vsptc")
    spec = scenario.trajectory
    topic = scenario.block_topic(spec.name, "move_log")
    scheduler = MoveScheduler(spec, programmed=False)
    window = 1500  # 0.5 s of ticks
    log = []
    for move_id, target, start in (("a", 0.01, 300), ("b", 0.02, -1), ("c", 0.015, 4000)):
        decision = scheduler.request(MoveRequest(move_id, ("X2",), (target,), 0.3, 5, start))
        assert decision.accepted, decision
        log.append(MoveLogEntry(topic, move_id, "service", ("X2",), (target,), 0.3, 5, start, decision.start_tick,
                                decision.end_tick, decision.end_tick + window))
    cell = replay_scenario(scenario, log, 7500)
    return cell, run_offline(cell).run_data(cell), log


def test_each_move_gets_its_errors_and_the_actions_settling(moved: tuple) -> None:
    cell, run, log = moved
    results = move_results(run, log)
    assert [r["move_id"] for r in results] == ["a", "b", "c"]
    ticks, error = run.error("X2")
    for r, move in zip(results, log, strict=True):
        during = (ticks >= move.start_tick) & (ticks <= move.end_tick)
        assert r["max_error"]["X2"] == float(np.max(np.abs(error[during])))
        assert r["error_at_end"]["X2"] == float(error[ticks == move.end_tick][0])
        assert r["final_error"]["X2"] == float(error[ticks == move.window_end_tick][0])
        window = (ticks >= move.end_tick) & (ticks <= move.window_end_tick)
        expected = settling_time(error[window], 0, run.tolerances["X2"], run.tick_period_s)
        assert r["settling_time_s"] == expected
    # b starts where a ends, inside a's window; c starts long after b's window
    assert [r["interrupted_by"] for r in results] == ["b", None, None]
    summary = move_summary(results)
    assert summary["count"] == 3 and summary["interrupted"] == 1 and summary["sources"] == {"service": 3}
    assert summary["worst_max_error"] == max(max(r["max_error"].values()) for r in results)
    lines = move_lines(results, summary, 1)
    assert lines[0].startswith("moves: 3 (3 service); ") and "1 interrupted by the next move" in lines[0]
    assert lines[-1] == "... 2 more moves (--moves all, or --json)"
    assert "next: b" in lines[2]


def test_a_move_on_an_axis_the_bag_does_not_track_is_left_out(moved: tuple) -> None:
    _, run, log = moved
    other = MoveLogEntry("/elsewhere/move_log", "x", "topic", ("Y",), (0.0,), 0.3, 5, -1, 10, 20, 30)
    assert [r["move_id"] for r in move_results(run, [*log, other])] == ["a", "b", "c"]
    assert move_summary([]) == {"count": 0} and move_lines([], {"count": 0}, 5) == []
    assert math.isfinite(move_results(run, log)[2]["final_error"]["X2"])
