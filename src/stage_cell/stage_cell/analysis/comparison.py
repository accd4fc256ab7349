"""Several runs side by side: their metric rows and their errors overlaid, one plot per axis."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from stage_cell import plotting
from stage_cell.analysis.loading import RunData
from stage_cell.analysis.metrics import run_metrics
from stage_cell.analysis.plots import safe_name, sync_plot
from stage_cell.analysis.sync import SYNC_NAME, sync_error, sync_metrics


@dataclass
class Comparison:
    """Rows (one per run and axis, run numbered from 1) and the overlaid error plots."""

    rows: list[dict]
    plots: list[Path]


def compare(runs: list[RunData], directory: Path | None) -> Comparison:
    """Metric rows of several runs side by side; with ``directory``, one overlaid error plot per axis.

    With several axes also ``compare_errors.png``: all of them, one panel each, the runs overlaid.

    Runs of master-slave pairs also get a row ``y_m - y_s`` each and one figure with every run's
    ``y_m - y_s`` (``compare_sync.png``: 000 Fig. 3.6 (b)-(d), one curve per constitution).
    """
    rows = []
    for number, run in enumerate(runs, start=1):
        every = dict(run_metrics(run))
        sync = sync_metrics(run)
        if sync is not None:
            every[SYNC_NAME] = sync
        for axis, metrics in every.items():
            rows.append({"run": number, "label": run.label, "bag": str(run.bag), "scenario": run.scenario,
                         "axis": axis, **metrics})
    plots: list[Path] = []
    synced = [(number, run) for number, run in enumerate(runs, start=1) if sync_error(run) is not None]
    if directory is not None and synced:
        plots.append(sync_plot(synced, Path(directory) / "compare_sync.png",
                                f"synchronization error {SYNC_NAME}, {len(synced)} runs"))
    if directory is not None:
        axes: list[str] = []
        for run in runs:
            axes.extend(axis for axis in run.axes if axis not in axes)
        for axis in axes:
            figure, (panel,) = plotting.figure(1, 3.5)
            for number, run in enumerate(runs, start=1):
                if axis in run.axes:
                    ticks, error = run.error(axis)
                    panel.plot(ticks * run.tick_period_s, error, linewidth=0.8, label=f"[{number}] {run.label}")
            panel.set_xlabel("time [s]")
            panel.set_ylabel(f"error {axis} [SI]")
            panel.legend(loc="best", fontsize="small")
            panel.grid(True, alpha=0.3)
            figure.suptitle(f"tracking error of {axis}, {len(runs)} runs")
            plots.append(plotting.save(figure, Path(directory) / f"compare_error_{safe_name(axis)}.png"))
        if len(axes) > 1:
            plots.append(_all_axes_plot(runs, axes, Path(directory) / "compare_errors.png"))
    return Comparison(rows, plots)


def _all_axes_plot(runs: list[RunData], axes: list[str], path: Path) -> Path:
    """Every axis's error in a panel of its own, the runs overlaid (000 Fig. 9.8: x, z, theta_x, theta_y)."""
    figure, panels = plotting.figure(len(axes))
    for panel, axis in zip(panels, axes, strict=True):
        for number, run in enumerate(runs, start=1):
            if axis in run.axes:
                ticks, error = run.error(axis)
                panel.plot(ticks * run.tick_period_s, error, linewidth=0.8, label=f"[{number}] {run.label}")
        panel.set_ylabel(f"error {axis} [SI]")
        panel.grid(True, alpha=0.3)
    panels[0].legend(loc="best", fontsize="small")
    panels[-1].set_xlabel("time [s]")
    figure.suptitle(f"tracking errors, {len(runs)} runs")
    return plotting.save(figure, path)
