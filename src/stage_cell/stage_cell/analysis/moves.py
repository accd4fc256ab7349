"""Per-move metrics of a recorded run: one result per accepted move of the bag's move log.

An interactive cell runs hundreds of moves, and one settling time over the whole run says
nothing about any of them. The trajectory generator records every move it accepts
(``<trajectory topic>/move_log``, stage_interfaces/MoveRecord: id, source, axes, targets,
the scheduled start and end ticks and the end of the action's evaluation window). For each
move this module gives

- ``max_error``: max ``|e|`` per axis over the move, ticks ``start .. end``;
- ``error_at_end``: ``e`` per axis at the end tick;
- ``final_error`` and ``settling_time_s``: the action's result, computed by the same
  :meth:`stage_cell.blocks.evaluation.MoveEvaluator.result` over the same window
  ``end .. window_end`` from the recorded reference and truth (the generator's reference
  function returns the samples its chunks hold, which are the recorded ones), so the numbers
  equal the action result's for the same move;
- ``interrupted_by``: the next move on the same trajectory when it starts inside that window
  (its motion is then part of the window, and a settling time would mean little).

``e`` is reference minus true output, SI units, as everywhere in the analysis.
"""

from __future__ import annotations

import statistics
from typing import TYPE_CHECKING, Any

import numpy as np

from stage_cell.blocks.evaluation import MoveEvaluator

if TYPE_CHECKING:
    from stage_cell.analysis.loading import RunData
    from stage_cell.bag import MoveLogEntry


def _metric_names(run: RunData) -> dict[tuple[str, str], str]:
    """(move log topic, plant axis) -> the metric name of that tracked output in ``run``."""
    names = {}
    for track in run.metadata.get("tracks", []):
        if "move_log_topic" in track:
            names[(track["move_log_topic"], track["axis"])] = track["metric"]
    return names


def _evaluator(run: RunData, metrics: list[str]) -> MoveEvaluator:
    ref_ticks = run.reference.ticks

    def reference(axis: str, first: int, count: int) -> np.ndarray:
        index = np.searchsorted(ref_ticks, np.arange(first, first + count))
        index = np.minimum(index, ref_ticks.size - 1)
        values = run.reference[axis][index]
        return np.where(ref_ticks[index] == np.arange(first, first + count), values, np.nan)

    evaluator = MoveEvaluator(metrics, run.tick_period_s, max(run.duration_ticks, 1), reference)
    ticks = run.outputs.ticks
    if ticks.size:
        if not np.array_equal(ticks, np.arange(ticks[0], ticks[0] + ticks.size)):
            # blocks of consecutive ticks: the evaluator takes the truth as the plant sent it
            breaks = np.flatnonzero(np.diff(ticks) != 1) + 1
            for part in np.split(np.arange(ticks.size), breaks):
                evaluator.add_truth(int(ticks[part[0]]), np.column_stack([run.outputs[m][part] for m in metrics]))
        else:
            evaluator.add_truth(int(ticks[0]), np.column_stack([run.outputs[m] for m in metrics]))
    return evaluator


def move_results(run: RunData, moves: list[MoveLogEntry]) -> list[dict[str, Any]]:
    """One result per move, in the order of the log (see the module docstring)."""
    names = _metric_names(run)
    metrics = [m for m in run.axes if m in run.outputs and m in run.reference]
    evaluator = _evaluator(run, metrics)
    results = []
    by_topic: dict[str, list[MoveLogEntry]] = {}
    for move in moves:
        by_topic.setdefault(move.topic, []).append(move)
    following = {id(a): b for queue in by_topic.values() for a, b in zip(queue, queue[1:], strict=False)}
    for move in moves:
        axes = [names.get((move.topic, axis), axis) for axis in move.axes]
        if any(a not in metrics for a in axes):
            continue  # an axis that is not tracked in this bag
        ticks, errors = evaluator.errors_between(move.start_tick, move.end_tick)
        max_error = {a: float(np.max(np.abs(errors[a]))) if errors[a].size else float("nan") for a in axes}
        _, at_end = evaluator.errors_between(move.end_tick, move.end_tick)
        outcome = evaluator.result(move.end_tick, move.window_end_tick, run.tolerances, axes)
        successor = following.get(id(move))
        interrupted = successor is not None and successor.start_tick <= move.window_end_tick
        results.append({
            "move_id": move.move_id, "source": move.source, "axes": axes, "targets": list(move.targets),
            "duration_s": move.duration_s, "start_tick": move.start_tick, "end_tick": move.end_tick,
            "window_end_tick": move.window_end_tick,
            "recorded_to_window_end": bool(ticks.size) and evaluator.latest_tick >= move.window_end_tick,
            "max_error": max_error,
            "error_at_end": {a: float(at_end[a][0]) if at_end[a].size else float("nan") for a in axes},
            "final_error": dict(zip(axes, outcome.final_error, strict=True)),
            "settling_time_s": None if np.isnan(outcome.settling_time_s) else outcome.settling_time_s,
            "interrupted_by": successor.move_id if interrupted else None,
        })
    return results


def move_summary(results: list[dict[str, Any]]) -> dict[str, Any]:
    """Count, sources, settled and interrupted moves, the worst max error and the median settling time."""
    if not results:
        return {"count": 0}
    worst = max(results, key=lambda r: max(r["max_error"].values()))
    settling = [r["settling_time_s"] for r in results if r["settling_time_s"] is not None and not r["interrupted_by"]]
    sources: dict[str, int] = {}
    for r in results:
        sources[r["source"]] = sources.get(r["source"], 0) + 1
    return {
        "count": len(results), "sources": sources,
        "settled": len(settling), "interrupted": sum(1 for r in results if r["interrupted_by"]),
        "never_settled": sum(1 for r in results if r["settling_time_s"] is None and not r["interrupted_by"]),
        "worst_max_error": max(worst["max_error"].values()), "worst_move": worst["move_id"],
        "median_max_error": statistics.median(max(r["max_error"].values()) for r in results),
        "median_settling_time_s": statistics.median(settling) if settling else None,
        "worst_settling_time_s": max(settling) if settling else None,
    }


def move_lines(results: list[dict[str, Any]], summary: dict[str, Any], show: int) -> list[str]:
    """Terminal lines: the summary, then the first ``show`` moves (all with a negative ``show``)."""
    if not results:
        return []
    sources = ", ".join(f"{n} {s}" for s, n in summary["sources"].items())
    median = summary["median_settling_time_s"]
    lines = [f"moves: {summary['count']} ({sources}); {summary['settled']} settled, {summary['interrupted']} "
             f"interrupted by the next move, {summary['never_settled']} never settled; worst max error "
             f"{summary['worst_max_error']:.3e} ({summary['worst_move']}), median "
             f"{summary['median_max_error']:.3e}; median settling "
             f"{'-' if median is None else f'{median:.4f} s'}"]
    shown = results if show < 0 else results[:show]
    if shown:
        lines.append(f"{'move':<16} {'source':<7} {'ticks':>17} {'max err':>11} {'err at end':>11} "
                     f"{'final err':>11} {'settling [s]':>13}")
    for r in shown:
        worst_axis = max(r["max_error"], key=r["max_error"].get)
        if r["interrupted_by"]:
            settle = f"next: {r['interrupted_by']}"
        else:
            settle = "never" if r["settling_time_s"] is None else f"{r['settling_time_s']:.4f}"
        lines.append(f"{r['move_id'][:16]:<16} {r['source']:<7} {r['start_tick']:>8}..{r['end_tick']:<8} "
                     f"{r['max_error'][worst_axis]:>11.3e} {r['error_at_end'][worst_axis]:>11.3e} "
                     f"{r['final_error'][worst_axis]:>11.3e} {settle:>13}")
    if len(shown) < len(results):
        lines.append(f"... {len(results) - len(shown)} more moves (--moves all, or --json)")
    return lines
