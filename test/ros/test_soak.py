"""Issue 14 through real processes: a live cell under queued moves, its move log, per-move metrics and a replay.

``stagecell soak`` (stage_cell/soak.py) launches the gantry cell --interactive as fast as the
lockstep goes, sends moves back to back over the service, the action and the topic as fast as
the cell answers, and checks the bag afterwards. The suite runs 60 moves; the closing note of
issue 14 reports the 1000-move soak (``stagecell soak``, its default).
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from stage_cell.analysis import load_run
from stage_cell.bag import read_moves


def test_sixty_queued_moves_leave_a_clean_bag_per_move_metrics_and_a_replayable_log(
    repo: Path, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    proc = subprocess.run(
        [str(repo / ".venv/bin/stagecell"), "soak", "--moves", "60", "--out", str(tmp_path), "--json"],
        capture_output=True, text=True, env=ros_env, timeout=600, cwd=repo,
    )
    report = json.loads(proc.stdout.splitlines()[-1]) if proc.stdout.strip() else {}
    assert proc.returncode == 0 and report.get("ok"), (proc.returncode, report.get("failures"), proc.stderr[-3000:])
    assert report["failures"] == []
    # every move accepted and logged with its source; the action results equal the analysis' per-move results
    assert report["moves_sent"] == {"service": 21, "action": 20, "topic": 19}
    assert report["moves_rejected"] == 0 and report["moves_logged"] == 60
    summary = report["move_summary"]
    assert summary["count"] == 60 and summary["sources"] == {"service": 21, "action": 20, "topic": 19}
    assert report["action_results_compared"] == 20
    # the move log replays through the offline engine to the recorded reference and truth
    assert report["replay_worst_relative"] <= 1e-12
    # memory per process: the recorder's, and the one process of the default layout with its four nodes
    cell = "+".join(("plant_simulator", "feedback", "trajectory_generator", "ptc_feedforward"))
    assert set(report["peak_rss_kib"]) == {"bag_recorder", cell}
    assert all(abs(change) <= 0.10 for change in report["rss_change"].values())

    bag = Path(report["bag"])
    moves = read_moves(bag)
    # (a topic move may overtake the service call sent after it: the log is in the order accepted)
    assert sorted(m.move_id for m in moves) == sorted(
        f"{'service' if i == 59 else ('service', 'action', 'topic')[i % 3]}-{i}" for i in range(60))
    assert {m.move_id.split("-")[0] for m in moves if m.source != m.move_id.split("-")[0]} == set()
    pairs = list(zip(moves, moves[1:], strict=False))
    assert all(b.start_tick >= a.end_tick for a, b in pairs), "moves overlap"
    # queued faster than the plant runs them, they are back to back (a very busy machine may leave gaps)
    interrupted = sum(1 for a, b in pairs if b.start_tick <= a.window_end_tick)
    assert summary["interrupted"] == interrupted and interrupted >= 30, summary
    assert not load_run(bag).problems  # no tick sent twice with different data, no gap
    analyzed = subprocess.run([str(repo / ".venv/bin/stagecell"), "analyze", str(bag), "--moves", "3"],
                              capture_output=True, text=True, env=ros_env, timeout=120, cwd=repo)
    assert analyzed.returncode == 0, analyzed.stderr
    assert "moves: 60 (" in analyzed.stdout, analyzed.stdout
    assert f"{interrupted} interrupted by the next move" in analyzed.stdout, analyzed.stdout
    assert "... 57 more moves" in analyzed.stdout, analyzed.stdout
