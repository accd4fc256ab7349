"""Metrics as text: the cells and rows of the tables that ``stagecell`` prints and the HTML reports hold.

:func:`metric_table` is the table of ``analyze``, ``compare`` and ``demo`` (the columns of
:data:`METRIC_COLUMNS`); :func:`metric_lines` the shorter one of ``run`` (both engines), whose
figures are :data:`RUN_METRIC_KEYS`.
"""

from __future__ import annotations

import math

import numpy as np

from stage_cell.analysis.sync import SYNC_NAME

#: Metric keys of :func:`stage_cell.analysis.metrics.run_metrics`, in table order, with their column titles.
METRIC_COLUMNS: tuple[tuple[str, str], ...] = (
    ("tolerance", "tolerance"),
    ("max_error_at_frames", "max err @frames"),
    ("max_error_between_frames", "max err between"),
    ("max_error", "max err"),
    ("rms_error", "rms err"),
    ("three_sigma", "3 sigma"),
    ("settling_time", "settling [s]"),
)


def format_value(value: object) -> str:
    """A metric as table text: 4 significant digits, ``inf``, ``-`` for ``None``."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        value = float(value)
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return f"{value:.4g}"
    return str(value)


def format_settling(metrics: dict) -> str:
    if metrics.get("settling_time") is not None:
        return format_value(metrics["settling_time"])
    return "no tolerance" if metrics.get("tolerance") is None else "never"


def metric_cells(metrics: dict) -> list[str]:
    """The cells of :data:`METRIC_COLUMNS` for one axis."""
    return [format_settling(metrics) if key == "settling_time" else format_value(metrics.get(key))
            for key, _ in METRIC_COLUMNS]


def metric_table(metrics: dict[str, dict]) -> list[str]:
    """Tracking metrics as a plain-text table, one row per axis, for the terminal.

    Parameters
    ----------
    metrics : dict of str to dict
        Per-axis metrics as returned by :func:`stage_cell.analysis.run_metrics` (or the ``metrics``
        of a run result), keyed by axis name.

    Returns
    -------
    list of str
        A header line followed by one line per axis, in the order of ``metrics``; the columns are
        :data:`METRIC_COLUMNS`, formatted by :func:`metric_cells` and right-aligned.
    """
    width = max([len("axis"), *(len(axis) for axis in metrics)])
    columns = [max(len(title), 11) for _, title in METRIC_COLUMNS]
    lines = [f"{'axis':<{width}} " + " ".join(f"{t:>{w}}" for (_, t), w in zip(METRIC_COLUMNS, columns, strict=True))]
    for axis, values in metrics.items():
        cells = metric_cells(values)
        lines.append(f"{axis:<{width}} " + " ".join(f"{c:>{w}}" for c, w in zip(cells, columns, strict=True)))
    return lines


#: The metrics ``stagecell run`` reports per tracked output (both engines): errors are reference
#: minus output; ``three_sigma`` is 3 times the standard deviation of the error over the run (000 Table 4.3).
RUN_METRIC_KEYS = ("max_error_at_frames", "max_error", "rms_error", "three_sigma", "settling_time")


def metric_lines(metrics: dict[str, dict], sync: dict | None = None) -> list[str]:
    """The run's metric table: one line per tracked output, and ``y_m - y_s`` of a master-slave pair."""
    rows = dict(metrics)
    if sync is not None:
        rows[SYNC_NAME] = sync
    width = max(10, *(len(name) for name in rows))
    lines = [f"{'output':<{width}} {'max err @frames':>16} {'max err':>12} {'rms err':>12} {'3 sigma':>12} "
             f"{'settling [s]':>13}"]
    for axis, m in rows.items():
        settle = "never" if m["settling_time"] is None else f"{m['settling_time']:.4f}"
        lines.append(f"{axis:<{width}} {m['max_error_at_frames']:>16.3e} {m['max_error']:>12.3e} "
                     f"{m['rms_error']:>12.3e} {m['three_sigma']:>12.3e} {settle:>13}")
    return lines
