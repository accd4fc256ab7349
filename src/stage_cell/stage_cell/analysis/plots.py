"""PNG plots of a run: tracking, error with its tolerance band, inputs, error spectrum, synchronization error.

matplotlib is used through its Agg canvas only (:mod:`stage_cell.plotting`: no pyplot, no global backend switch).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from stage_cell import plotting
from stage_cell.analysis.loading import RunData
from stage_cell.analysis.spectrum import error_spectrum
from stage_cell.analysis.sync import SYNC_NAME, sync_error


def safe_name(name: str) -> str:
    """``name`` as a file name: letters, digits, ``_.-`` (anything else ``_``), never empty."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "run"


def write_plots(run: RunData, directory: Path) -> list[Path]:
    """PNG plots of ``run`` in ``directory``; returns their paths.

    ``tracking.png`` (reference and true output per axis), ``error.png`` (error per
    axis with the tolerance band and the start of settling), ``inputs.png``
    (applied, feedforward and feedback input per plant input), ``spectrum.png``
    (amplitude spectrum of each axis' error, :func:`error_spectrum`) and, for a master-slave
    pair, ``sync.png`` (``y_m - y_s``, :func:`sync_error`).
    """
    directory = Path(directory)
    T = run.tick_period_s
    title = run.label if run.scenario in ("", run.label) else f"{run.scenario} ({run.label})"
    paths = []

    figure, panels = plotting.figure(len(run.axes))
    for panel, axis in zip(panels, run.axes, strict=True):
        panel.plot(run.reference.ticks * T, run.reference[axis], label=f"reference {axis}", linewidth=1.2)
        panel.plot(run.outputs.ticks * T, run.outputs[axis], "--", label=f"true output {axis}", linewidth=1.0)
        if run.measured is not None and axis in run.measured:
            panel.plot(run.measured.ticks * T, run.measured[axis], ":", label=f"measured {axis}", linewidth=0.8)
        panel.set_ylabel(f"{axis} [SI]")
        panel.legend(loc="best", fontsize="small")
        panel.grid(True, alpha=0.3)
    panels[-1].set_xlabel("time [s]")
    figure.suptitle(f"{title}: reference and output")
    paths.append(plotting.save(figure, directory / "tracking.png"))

    figure, panels = plotting.figure(len(run.axes))
    for panel, axis in zip(panels, run.axes, strict=True):
        ticks, error = run.error(axis)
        panel.plot(ticks * T, error, linewidth=0.8, label=f"error {axis}")
        tolerance = run.tolerances.get(axis)
        if tolerance is not None and math.isfinite(tolerance):
            panel.axhspan(-tolerance, tolerance, color="tab:green", alpha=0.15, label=f"tolerance +-{tolerance:.3g}")
        panel.axvline(run.settle_start_tick * T, color="tab:gray", linestyle=":", label="end of motion")
        panel.set_ylabel(f"error {axis} [SI]")
        panel.legend(loc="best", fontsize="small")
        panel.grid(True, alpha=0.3)
    panels[-1].set_xlabel("time [s]")
    figure.suptitle(f"{title}: tracking error (reference - true output)")
    paths.append(plotting.save(figure, directory / "error.png"))

    inputs = _inputs_plot(run, directory / "inputs.png", f"{title}: inputs")
    if inputs is not None:
        paths.append(inputs)

    if sync_error(run) is not None:
        paths.append(sync_plot([(0, run)], directory / "sync.png", f"{title}: synchronization error"))

    figure, panels = plotting.figure(len(run.axes))
    for panel, axis in zip(panels, run.axes, strict=True):
        _, error = run.error(axis)
        if error.size >= 2:
            frequencies, amplitude = error_spectrum(error, T)
            panel.loglog(frequencies[1:], np.maximum(amplitude[1:], np.finfo(float).tiny), linewidth=0.8)
        panel.set_ylabel(f"|E| {axis} [SI]")
        panel.grid(True, which="both", alpha=0.3)
    panels[-1].set_xlabel("frequency [Hz]")
    figure.suptitle(f"{title}: error amplitude spectrum (Hann window)")
    paths.append(plotting.save(figure, directory / "spectrum.png"))
    return paths


def _inputs_plot(run: RunData, path: Path, title: str) -> Path | None:
    """Applied, feedforward and feedback input per plant input (None: the run has no input signals)."""
    T = run.tick_period_s
    names = run.inputs.names or (run.feedforward.names if run.feedforward is not None else ())
    if names:
        figure, panels = plotting.figure(len(names))
        for panel, name in zip(panels, names, strict=True):
            if name in run.inputs:
                panel.step(run.inputs.ticks * T, run.inputs[name], where="post", label="applied u", linewidth=1.0)
            if run.feedforward is not None and name in run.feedforward:
                panel.step(run.feedforward.ticks * T, run.feedforward[name], "--", where="post",
                           label="feedforward u_o", linewidth=1.0)
            if run.feedback is not None and name in run.feedback:
                panel.step(run.feedback.ticks * T, run.feedback[name], ":", where="post",
                           label="feedback u_fb", linewidth=0.8)
            panel.set_ylabel(f"{name} [SI]")
            panel.legend(loc="best", fontsize="small")
            panel.grid(True, alpha=0.3)
        panels[-1].set_xlabel("time [s]")
        figure.suptitle(title)
        return plotting.save(figure, path)
    return None


def sync_plot(runs: list[tuple[int, RunData]], path: Path, title: str) -> Path:
    """``y_m - y_s`` of each run on one figure (000 Fig. 3.6 (b)-(d)); ``number`` 0: a single run, unlabelled."""
    figure, (panel,) = plotting.figure(1, 3.5)
    for number, run in runs:
        ticks, error = sync_error(run)
        pair = run.metadata["sync"]
        label = f"[{number}] {run.scenario or run.label}" if number else f"{pair['master']} - {pair['slave']}"
        panel.plot(ticks * run.tick_period_s, error, linewidth=0.8, label=label)
    panel.set_xlabel("time [s]")
    panel.set_ylabel(f"{SYNC_NAME} [m]")
    panel.legend(loc="best", fontsize="small")
    panel.grid(True, alpha=0.3)
    figure.suptitle(f"{title} (000 Fig. 3.6)")
    return plotting.save(figure, path)
