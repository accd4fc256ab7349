"""Tracking metrics of a run: per tracked output, errors (reference minus true output, SI units) and settling.

With every tick present, :func:`axis_metrics` is :func:`stage_cell.metrics.tracking_metrics` bit for bit,
so a bag of a run gives exactly the numbers the offline engine prints; with gaps, the same definitions
are applied to the samples present.
"""

from __future__ import annotations

import math

import numpy as np

from stage_cell.analysis.loading import BagError, RunData
from stage_cell.metrics import tracking_metrics


def axis_metrics(
    ticks: np.ndarray, error: np.ndarray, frame_ticks: int, tick_period_s: float, settle_start_tick: int,
    tolerance: float | None, duration_ticks: int | None = None,
) -> dict:
    """Metrics of one error signal given at ``ticks`` (see :func:`run_metrics`).

    With every tick ``0 .. n - 1`` present this is :func:`stage_cell.metrics.tracking_metrics`
    (bit for bit); with gaps the same definitions are applied to the samples present.
    """
    ticks = np.asarray(ticks, dtype=np.int64)
    error = np.asarray(error, dtype=float)
    if error.size == 0:
        raise ValueError("no error samples")
    absolute = np.abs(error)
    contiguous = bool(ticks[0] == 0 and np.all(np.diff(ticks) == 1))
    if contiguous:
        result = tracking_metrics(error, frame_ticks, tick_period_s, settle_start_tick, tolerance).as_dict()
    else:
        at_frames = ticks % frame_ticks == 0
        settle: float | None = None
        if tolerance is not None:
            after = ticks >= settle_start_tick
            tail_ticks, tail = ticks[after], absolute[after]
            if tail.size and math.isfinite(tolerance) and tail[-1] <= tolerance:
                outside = tail_ticks[tail > tolerance]
                settle = 0.0 if outside.size == 0 else float((outside[-1] + 1 - settle_start_tick) * tick_period_s)
        result = {
            "max_error_at_frames": float(absolute[at_frames].max()) if at_frames.any() else None,
            "max_error": float(absolute.max()),
            "rms_error": float(np.sqrt(np.mean(error**2))),
            "three_sigma": float(3 * np.std(error)),
            "settling_time": settle,
        }
    between = ticks % frame_ticks != 0
    expected = int(duration_ticks) if duration_ticks is not None else int(ticks[-1]) + 1
    return {
        "tolerance": tolerance,
        "max_error_at_frames": result["max_error_at_frames"],
        "max_error_between_frames": float(absolute[between].max()) if between.any() else None,
        "max_error": result["max_error"],
        "rms_error": result["rms_error"],
        "three_sigma": result["three_sigma"],
        "settling_time": result["settling_time"],
        "samples": int(error.size),
        "missing_ticks": max(expected - int(error.size), 0),
    }


def run_metrics(run: RunData) -> dict[str, dict]:
    """Per tracked axis: errors (reference minus true output, SI units) and settling.

    ``max_error_at_frames`` over the ticks that are multiples of ``frame_ticks``,
    ``max_error_between_frames`` over the others (``None`` if ``frame_ticks`` is 1),
    ``max_error``, ``rms_error``, ``three_sigma`` (3 x standard deviation),
    ``settling_time`` (s from ``settle_start_tick`` until ``|error|`` stays within
    the axis tolerance; ``None`` if it never does or the axis has no tolerance),
    plus ``tolerance``, ``samples`` and ``missing_ticks`` (ticks of the run without
    both a reference and a true output sample).
    """
    metrics = {}
    for axis in run.axes:
        ticks, error = run.error(axis)
        if error.size == 0:
            raise BagError(f"{run.bag}: no tick with both a reference and a true output of {axis}")
        metrics[axis] = axis_metrics(
            ticks, error, run.frame_ticks_of(axis), run.tick_period_s, run.settle_start_tick_of(axis),
            run.tolerances.get(axis),
            run.duration_ticks,
        )
    return metrics
