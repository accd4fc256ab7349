"""``stagecell run --json``'s object of a scenario through the offline engine: what a sweep's worker collects.

Not re-exported by :mod:`stage_cell.analysis`: this module runs the offline engine, which reads its runs
through the analysis package (:meth:`stage_cell.engine.offline.CellRun.run_data`); the package itself
does not import the engine.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from stage_cell.analysis.inputs import input_summary
from stage_cell.analysis.sync import sync_metrics
from stage_cell.analysis.tables import RUN_METRIC_KEYS
from stage_cell.engine.offline import CellRun, run_offline
from stage_cell.json_values import jsonable

if TYPE_CHECKING:
    from stage_cell.scenario import Scenario


def run_summary(scenario: Scenario) -> tuple[dict, CellRun]:
    """``stagecell run --json``'s object for ``scenario`` through the offline engine, and the run.

    A sweep's worker (:mod:`stage_cell.sweep.runner`) collects its figures from this object.
    """
    started = time.perf_counter()
    result = run_offline(scenario)
    wall = time.perf_counter() - started
    keys = RUN_METRIC_KEYS
    metrics = {
        axis: {k: jsonable(m.as_dict()[k]) for k in keys} for axis, m in result.metrics().items()
    }
    data = result.run_data(scenario)
    peaks, warnings = input_summary(data)
    summary = {
        "scenario": scenario.name,
        "engine": "offline",
        "sim_seconds": result.sim_seconds,
        "wall_seconds": wall,
        "metrics": metrics,
        "inputs": jsonable(peaks),
        "warnings": warnings,
    }
    sync = sync_metrics(data)
    if sync is not None:
        summary["sync"] = {k: jsonable(sync[k]) for k in keys}
    return summary, result
