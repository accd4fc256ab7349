"""The synchronization error of a master-slave pair: ``y_m - y_s`` and its metrics (000 Ch. 3)."""

from __future__ import annotations

import numpy as np

from stage_cell.analysis.loading import BagError, RunData
from stage_cell.analysis.metrics import axis_metrics

#: The row name of the master-slave synchronization error in tables and comparisons (000 Fig. 3.6).
SYNC_NAME = "y_m - y_s"


def sync_error(run: RunData) -> tuple[np.ndarray, np.ndarray] | None:
    """``(ticks, y_m - y_s)``: the master's true output minus the slave's (000 Sec. 3.6), or None without a pair."""
    pair = run.metadata.get("sync")
    if not pair:
        return None
    outputs = run.outputs
    for name in (pair["master"], pair["slave"]):
        if name not in outputs:
            raise BagError(f"{run.bag}: the synchronization pair names {name!r}, which no truth topic holds")
    return outputs.ticks, outputs[pair["master"]] - outputs[pair["slave"]]


def sync_metrics(run: RunData) -> dict | None:
    """The metrics of :func:`axis_metrics` for ``y_m - y_s`` of the run's master-slave pair (None without one).

    ``max_error_at_frames`` is taken at the slave's frames (``n_s`` ticks), where its PTC
    matches the master; the settling starts where the master's motion ends.
    """
    error = sync_error(run)
    if error is None:
        return None
    pair = run.metadata["sync"]
    ticks, values = error
    return axis_metrics(ticks, values, int(pair["frame_ticks"]), run.tick_period_s, int(pair["settle_start_tick"]),
                        pair.get("tolerance"), run.duration_ticks)
