"""The plant inputs of a run: peaks against the actuator limits, and the warnings the metrics at frames hide."""

from __future__ import annotations

import numpy as np

from stage_cell.analysis.loading import RunData, run_layout
from stage_cell.analysis.metrics import run_metrics


def input_peaks(run: RunData) -> dict[str, dict]:
    """Per plant input: the largest commanded ``|u|`` over the run and the actuator limit (``None``: none given).

    Inputs are named like the outputs in :func:`run_metrics` (``<input>``, or ``<plant>.<input>`` with
    several plants); ``limit`` is the plant file's ``actuator_limits`` entry, in the unit of the input.
    """
    plants, _ = run_layout(run.metadata)
    several = bool(run.metadata.get("several_plants", len(plants) > 1))
    limits = {
        (f"{plant}." if several else "") + name: float(limit)
        for plant, layout in plants.items() for name, limit in (layout.get("actuator_limits") or {}).items()
    }
    signals = run.commanded_inputs if run.commanded_inputs is not None and run.commanded_inputs.values else run.inputs
    return {
        name: {"max_abs": float(np.max(np.abs(values))) if values.size else None, "limit": limits.get(name)}
        for name, values in signals.values.items()
    }


def run_warnings(run: RunData, metrics: dict[str, dict], peaks: dict[str, dict]) -> list[str]:
    """What the metrics at frame instants hide: intersample errors beyond the stroke, inputs beyond the limits.

    An axis warns when its largest error between frames exceeds its stroke (the largest ``|r - r(0)|`` of
    its reference; an axis that does not move has no stroke to compare with and does not warn): PTC tracks
    exactly at frame instants, and a design that does so with a huge input swings between them (002
    Sec. 2.2: an index choice that does not match the trajectory order). An input warns when its largest
    commanded ``|u|`` exceeds the plant file's actuator limit.
    """
    warnings = []
    for axis in run.axes:
        reference = run.reference[axis]
        stroke = float(np.max(np.abs(reference - reference[0]))) if reference.size else 0.0
        between = metrics.get(axis, {}).get("max_error_between_frames")
        if stroke > 0 and between is not None and between > stroke:
            warnings.append(f"{axis}: the error between frames reaches {between:.3g}, more than the stroke "
                            f"{stroke:.3g} (tracking at frame instants hides it)")
    for name, peak in peaks.items():
        if peak["limit"] is not None and peak["max_abs"] is not None and peak["max_abs"] > peak["limit"]:
            warnings.append(f"input {name}: |u| reaches {peak['max_abs']:.3g}, beyond the actuator limit "
                            f"{peak['limit']:.3g}")
    return warnings


def input_summary(run: RunData, metrics: dict[str, dict] | None = None) -> tuple[dict[str, dict], list[str]]:
    """``(input_peaks(run), run_warnings(...))``: what ``stagecell run`` and ``analyze`` add to the metrics."""
    peaks = input_peaks(run)
    return peaks, run_warnings(run, metrics if metrics is not None else run_metrics(run), peaks)


def input_lines(peaks: dict[str, dict], warnings: list[str]) -> list[str]:
    """The inputs' peaks and the warnings as lines for the terminal."""
    lines = []
    for name, peak in peaks.items():
        limit = "" if peak["limit"] is None else f" (actuator limit {peak['limit']:.4g})"
        lines.append(f"input {name}: max |u| {peak['max_abs']:.4g}{limit}")
    return lines + [f"warning: {w}" for w in warnings]
