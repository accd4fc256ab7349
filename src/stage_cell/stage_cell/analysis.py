"""Analysis of recorded runs: a bag back into signals, tracking metrics, spectra, plots, HTML reports.

A bag of the cell (docs/ros_cell.md "Bags") holds the same signals as the
offline engine's :class:`stage_cell.engine.offline.RunResult`; :func:`load_run`
reads them (with :func:`stage_cell.bag.read_series`, only the definitions stored
in the bag) into a :class:`RunData`, :func:`run_metrics` computes the tracking
metrics of every tracked axis with :mod:`stage_cell.metrics` (so a bag of a run
gives exactly the numbers the offline engine prints), and :func:`write_plots`,
:func:`write_report` and :func:`compare` turn one or several runs into PNG plots
and a self-contained HTML page. Pure Python: no rclpy import; matplotlib is
used through its Agg canvas only (no pyplot, no global backend switch).
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from stage_cell import channels, plotting
from stage_cell.bag import (
    TOPIC_FEEDBACK_LOG,
    TOPIC_FEEDFORWARD,
    TOPIC_MEASUREMENT_LOG,
    TOPIC_REFERENCE,
    TOPIC_TRUTH,
    Series,
    read_run_metadata,
    read_series,
)
from stage_cell.json_values import jsonable
from stage_cell.metrics import tracking_metrics

if TYPE_CHECKING:
    from stage_cell.engine.offline import CellRun
    from stage_cell.scenario import Scenario

#: Topics without which no tracking metric can be computed.
REQUIRED_TOPICS = (TOPIC_REFERENCE, TOPIC_TRUTH)
#: Run metadata keys (``custom_data["stage_cell.run"]``) the analysis needs.
REQUIRED_METADATA = ("T_u_s", "frame_ticks", "duration_ticks", "settle_start_tick")

#: Metric keys of :func:`run_metrics`, in table order, with their column titles.
METRIC_COLUMNS: tuple[tuple[str, str], ...] = (
    ("tolerance", "tolerance"),
    ("max_error_at_frames", "max err @frames"),
    ("max_error_between_frames", "max err between"),
    ("max_error", "max err"),
    ("rms_error", "rms err"),
    ("three_sigma", "3 sigma"),
    ("settling_time", "settling [s]"),
)


class BagError(Exception):
    """A path that is not a readable bag of the cell, or a bag without what the analysis needs."""


@dataclass
class Signals:
    """Named signals sampled at the same ticks (``values[name][i]`` is tick ``ticks[i]``)."""

    ticks: np.ndarray  # int64
    values: dict[str, np.ndarray]
    period_ticks: int = 1

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.values)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.values[name]

    def __contains__(self, name: object) -> bool:
        return name in self.values


@dataclass
class RunData:
    """One recorded run: its metadata and its signals by tick, ticks ``0 .. duration_ticks - 1``.

    ``reference`` holds channel ``<axis>.d0`` of ``/stage/reference`` per tracked
    axis; ``outputs``, ``inputs``, ``commanded_inputs``, ``states`` the ``y.``,
    ``u.``, ``u_cmd.``, ``x.`` channels of ``/stage/truth`` (true outputs, applied
    and commanded inputs); ``measured`` the ``y_meas.`` channels of
    ``/stage/measurement_log``; ``feedforward`` the ``u_o.`` channels of
    ``/stage/feedforward``; ``feedback`` the ``u_fb.`` channels of
    ``/stage/feedback_log``. Signal names have the prefix removed. ``series``
    keeps every topic as read (all channels, all ticks); ``problems`` lists gaps,
    disagreeing overlaps and missing optional topics, never silently repaired.
    """

    bag: Path
    metadata: dict
    scenario: str
    tick_period_s: float
    frame_ticks: int
    duration_ticks: int
    settle_start_tick: int
    tolerances: dict[str, float]
    axes: tuple[str, ...]
    reference: Signals
    outputs: Signals
    inputs: Signals
    commanded_inputs: Signals | None = None
    states: Signals | None = None
    measured: Signals | None = None
    feedforward: Signals | None = None
    nominal: Signals | None = None
    feedback: Signals | None = None
    series: dict[str, Series] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    track_frame_ticks: dict[str, int] = field(default_factory=dict)  # per tracked output, when it differs
    track_settle_start_tick: dict[str, int] = field(default_factory=dict)
    cut_short_tick: int | None = None  # one past the last tick of truth, when the run ended before its duration

    def frame_ticks_of(self, axis: str) -> int:
        return self.track_frame_ticks.get(axis, self.frame_ticks)

    def settle_start_tick_of(self, axis: str) -> int:
        return self.track_settle_start_tick.get(axis, self.settle_start_tick)

    @property
    def label(self) -> str:
        """A short name: the run folder (``runs/<stamp>-<scenario>/bag``) or the bag directory."""
        return self.bag.parent.name if self.bag.name == "bag" and self.bag.parent.name else self.bag.name

    def error(self, axis: str) -> tuple[np.ndarray, np.ndarray]:
        """``(ticks, reference - true output)`` of ``axis`` at the ticks both topics have, SI units."""
        ref, out = self.reference, self.outputs
        if np.array_equal(ref.ticks, out.ticks):
            return ref.ticks, ref[axis] - out[axis]
        ticks, i_ref, i_out = np.intersect1d(ref.ticks, out.ticks, assume_unique=True, return_indices=True)
        return ticks, ref[axis][i_ref] - out[axis][i_out]


# --------------------------------------------------------------------------------------------
# reading


def _prefixed(series: Series, prefix: str, first: int, end: int, qualify: str = "") -> Signals:
    """The channels ``prefix<name>`` of ``series`` at ticks ``first .. end - 1``, named ``<qualify><name>``."""
    keep = (series.ticks >= first) & (series.ticks < end)
    values = {
        qualify + name[len(prefix):]: series.data[keep, index]
        for index, name in enumerate(series.channels) if name.startswith(prefix)
    }
    return Signals(series.ticks[keep], values, series.period_ticks)


def _merge(parts: list[Signals]) -> Signals | None:
    """Signals of several topics on one tick grid: the finest one, slower signals held (zero order).

    A controller's feedback or a plant's measurement at T_y is constant over its period, so
    holding it onto the T_u grid shows what was applied.
    """
    parts = [p for p in parts if p is not None and p.values]
    if not parts:
        return None
    if len(parts) == 1:
        return parts[0]
    finest = min(parts, key=lambda p: (p.period_ticks, -p.ticks.size))
    ticks = finest.ticks
    values: dict[str, np.ndarray] = {}
    for part in parts:
        if np.array_equal(part.ticks, ticks):
            values.update(part.values)
            continue
        index = np.clip(np.searchsorted(part.ticks, ticks, side="right") - 1, 0, max(part.ticks.size - 1, 0))
        for name, column in part.values.items():
            held = column[index] if column.size else np.full(ticks.size, np.nan)
            held = np.where(ticks >= (part.ticks[0] if part.ticks.size else 0), held, np.nan)
            values[name] = held
    return Signals(ticks, values, finest.period_ticks)


def _coverage_problem(series: Series, end: int) -> str | None:
    """A description of the ticks of ``0 .. end - 1`` (every ``period_ticks``) that ``series`` lacks."""
    period = max(int(series.period_ticks), 1)
    expected = np.arange(0, end, period, dtype=np.int64)
    missing = np.setdiff1d(expected, series.ticks, assume_unique=True)
    if missing.size == 0:
        return None
    return (
        f"{series.topic}: {missing.size} of {expected.size} samples of ticks 0..{end - 1} missing "
        f"(first missing tick {int(missing[0])}, last {int(missing[-1])})"
    )


def _problems(series: dict[str, Series], topics: list[str], end: int, cut_short: int | None,
              tick_s: float) -> list[str]:
    """A run cut short, missing topics, gaps and disagreements: what the analysis must not hide."""
    problems: list[str] = []
    if cut_short is not None:
        problems.append(f"the run was cut short: the truth ends at tick {cut_short - 1} "
                        f"({cut_short * tick_s:.6g} s) of {end} ticks")
    for topic in topics:
        if topic not in series:
            problems.append(f"{topic}: no messages in the bag")
            continue
        problems.extend(series[topic].problems)
        coverage = _coverage_problem(series[topic], end)
        if coverage:
            problems.append(coverage)
    return problems


def _layout(metadata: dict) -> tuple[dict[str, dict], list[dict]]:
    """The plants and tracks of the run metadata; a bag of the first (single-loop) cell gets the short form's."""
    plants = metadata.get("plants")
    tracks = metadata.get("tracks")
    if plants and tracks:
        return plants, tracks
    plants = {"stage": {
        "truth_topic": TOPIC_TRUTH, "measurement_log_topic": TOPIC_MEASUREMENT_LOG,
        "feedforward_topics": [TOPIC_FEEDFORWARD], "feedback_log_topics": [TOPIC_FEEDBACK_LOG],
    }}
    tolerances = metadata.get("tolerances") or {}
    tracks = [
        {"metric": axis, "plant": "stage", "axis": axis, "reference_topic": TOPIC_REFERENCE,
         "truth_topic": TOPIC_TRUTH, "frame_ticks": metadata["frame_ticks"],
         "settle_start_tick": metadata["settle_start_tick"], "tolerance": tolerances.get(axis)}
        for axis in metadata.get("tracked_outputs") or ()
    ]
    return plants, tracks


def load_run(bag: Path) -> RunData:
    """Read a bag of the cell into a :class:`RunData`.

    Raises :class:`BagError` (naming the bag, and the topic or key) when ``bag`` is
    not a readable rosbag2 bag, has no run metadata, or lacks a reference topic, a
    truth topic or a tracked axis' channel. Gaps and disagreements in the topics are
    listed in ``RunData.problems``.
    """
    bag = Path(bag)
    if not bag.exists():
        raise BagError(f"{bag}: no such file or directory")
    if not bag.is_dir() or not (bag / "metadata.yaml").is_file():
        raise BagError(f"{bag}: not a rosbag2 bag (expected a directory with metadata.yaml)")
    try:
        metadata = read_run_metadata(bag)
    except Exception as exc:  # yaml, json, key errors: all mean "not a bag of the cell"
        raise BagError(f"{bag}: unreadable metadata.yaml: {type(exc).__name__}: {exc}") from exc
    if not metadata:
        raise BagError(f"{bag}: no run metadata (metadata.yaml custom_data 'stage_cell.run')")
    missing_keys = [key for key in REQUIRED_METADATA if key not in metadata]
    if missing_keys:
        raise BagError(f"{bag}: run metadata lacks {missing_keys}")
    try:
        series = read_series(bag)
    except Exception as exc:  # rosbags raises several unrelated types for broken bags
        raise BagError(f"{bag}: cannot read the bag: {type(exc).__name__}: {exc}") from exc
    return run_data(bag, metadata, series)


def run_data(bag: Path, metadata: dict, series: dict[str, Series]) -> RunData:  # noqa: C901 - one pass with checks
    """A :class:`RunData` from a run's metadata and topics (a bag's, or the offline engine's)."""
    plants, tracks = _layout(metadata)
    several = bool(metadata.get("several_plants", len(plants) > 1))
    required = list(dict.fromkeys([t["reference_topic"] for t in tracks] + [p["truth_topic"] for p in plants.values()]))
    for topic in required:
        if topic not in series:
            raise BagError(f"{bag}: no messages on topic {topic} (topic missing or empty)")
    truth_ends = [int(series[p["truth_topic"]].ticks[-1]) + 1 if series[p["truth_topic"]].ticks.size else 0
                  for p in plants.values()]
    # an open-ended run (interactive) whose recorder did not close cleanly ends where its truth does
    end = min(truth_ends) if metadata["duration_ticks"] is None else int(metadata["duration_ticks"])
    cut_short = min(truth_ends) if min(truth_ends) < end else None
    expected_topics = list(dict.fromkeys(required + [
        topic for p in plants.values()
        for topic in (p["measurement_log_topic"], *p["feedforward_topics"], *p["feedback_log_topics"])
    ]))
    problems = _problems(series, expected_topics, end, cut_short, float(metadata["T_u_s"]))

    reference_values: dict[str, np.ndarray] = {}
    reference_ticks = None
    output_parts, input_parts, commanded_parts, state_parts = [], [], [], []
    measured_parts, feedforward_parts, nominal_parts, feedback_parts = [], [], [], []
    for track in tracks:
        ref = series[track["reference_topic"]]
        channel = channels.reference_channels((track["axis"],), 0)[0]
        if channel not in ref.channels:
            raise BagError(f"{bag}: topic {track['reference_topic']} has no channel {channel!r}")
        keep = (ref.ticks >= 0) & (ref.ticks < end)
        reference_values[track["metric"]] = ref.channel(channel)[keep]
        reference_ticks = ref.ticks[keep] if reference_ticks is None else reference_ticks
        truth = series[track["truth_topic"]]
        if channels.OUTPUT + track["axis"] not in truth.channels:
            raise BagError(f"{bag}: topic {track['truth_topic']} has no channel 'y.{track['axis']}' "
                           f"(true output of a tracked axis)")
    for plant, layout in plants.items():
        qualify = f"{plant}." if several else ""
        truth = series[layout["truth_topic"]]
        output_parts.append(_prefixed(truth, channels.OUTPUT, 0, end, qualify))
        input_parts.append(_prefixed(truth, channels.APPLIED_INPUT, 0, end, qualify))
        commanded_parts.append(_prefixed(truth, channels.COMMANDED_INPUT, 0, end, qualify))
        state_parts.append(_prefixed(truth, channels.STATE, 0, end, qualify))
        if layout["measurement_log_topic"] in series:
            log = series[layout["measurement_log_topic"]]
            measured_parts.append(_prefixed(log, channels.MEASURED, 0, end, qualify))
        for topic in dict.fromkeys(layout["feedforward_topics"]):
            if topic in series:
                feedforward_parts.append(_prefixed(series[topic], channels.FEEDFORWARD_INPUT, 0, end, qualify))
                nominal_parts.append(_prefixed(series[topic], channels.FEEDFORWARD_NOMINAL, 0, end, qualify))
        for topic in layout["feedback_log_topics"]:
            if topic in series:
                feedback_parts.append(_prefixed(series[topic], channels.FEEDBACK, 0, end, qualify))
    axes = tuple(t["metric"] for t in tracks)
    if not axes:
        raise BagError(f"{bag}: no tracked axis (no metadata tracks or tracked_outputs)")
    reference = Signals(reference_ticks, reference_values, 1)
    outputs = _merge(output_parts)  # a track's metric is its output's qualified name (run_metadata)
    tolerances = {str(t["metric"]): float(t["tolerance"]) for t in tracks if t.get("tolerance") is not None}
    return RunData(
        bag=Path(bag),
        metadata=metadata,
        scenario=str(metadata.get("scenario", "")),
        tick_period_s=float(metadata["T_u_s"]),
        frame_ticks=int(metadata["frame_ticks"]),
        duration_ticks=end,
        settle_start_tick=int(metadata["settle_start_tick"]),
        tolerances=tolerances,
        axes=axes,
        reference=reference,
        outputs=outputs,
        inputs=_merge(input_parts),
        commanded_inputs=_merge(commanded_parts),
        states=_merge(state_parts),
        measured=_merge(measured_parts),
        feedforward=_merge(feedforward_parts),
        nominal=_merge(nominal_parts),
        feedback=_merge(feedback_parts),
        series=series,
        problems=problems,
        track_frame_ticks={t["metric"]: int(t["frame_ticks"]) for t in tracks},
        track_settle_start_tick={t["metric"]: int(t["settle_start_tick"]) for t in tracks},
        cut_short_tick=cut_short,
    )


# --------------------------------------------------------------------------------------------
# metrics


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


def input_peaks(run: RunData) -> dict[str, dict]:
    """Per plant input: the largest commanded ``|u|`` over the run and the actuator limit (``None``: none given).

    Inputs are named like the outputs in :func:`run_metrics` (``<input>``, or ``<plant>.<input>`` with
    several plants); ``limit`` is the plant file's ``actuator_limits`` entry, in the unit of the input.
    """
    plants, _ = _layout(run.metadata)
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


def error_spectrum(error: np.ndarray, tick_period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum of ``error``: ``(frequencies_hz, amplitude)``.

    Periodic Hann window, amplitude-corrected (divided by the window's sum and
    doubled except at 0 Hz and Nyquist), so a sine of amplitude ``A`` on a bin
    shows a peak of ``A`` (off a bin up to 15 % less: the Hann scalloping loss),
    and a constant ``c`` shows ``c`` at 0 Hz. Units: those of ``error``.
    """
    error = np.asarray(error, dtype=float)
    n = error.size
    if n < 2:
        raise ValueError("the spectrum needs at least two samples")
    window = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / n)
    amplitude = np.abs(np.fft.rfft(error * window)) * (2.0 / window.sum())
    amplitude[0] /= 2
    if n % 2 == 0:
        amplitude[-1] /= 2
    return np.fft.rfftfreq(n, d=tick_period_s), amplitude


def error_lines(run: RunData, above_hz: float = 1.0) -> dict[str, dict[str, float]]:
    """The strongest line of each axis's error spectrum above ``above_hz``: ``{axis: {frequency_hz, amplitude}}``.

    A periodic disturbance shows here (000 Sec. 9.5: the linear motors' 5 Hz ripple in the x error);
    below ``above_hz`` the spectrum of a move's own error dominates. Amplitudes as :func:`error_spectrum`.
    """
    lines = {}
    for axis in run.axes:
        _, error = run.error(axis)
        if error.size < 2:
            continue
        frequencies, amplitude = error_spectrum(error, run.tick_period_s)
        band = np.flatnonzero(frequencies > above_hz)
        if band.size:
            best = band[int(np.argmax(amplitude[band]))]
            lines[axis] = {"frequency_hz": float(frequencies[best]), "amplitude": float(amplitude[best])}
    return lines


# --------------------------------------------------------------------------------------------
# formatting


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


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "run"


# --------------------------------------------------------------------------------------------
# plots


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
        paths.append(_sync_plot([(0, run)], directory / "sync.png", f"{title}: synchronization error"))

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


def _sync_plot(runs: list[tuple[int, RunData]], path: Path, title: str) -> Path:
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


# --------------------------------------------------------------------------------------------
# comparison and report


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
        plots.append(_sync_plot(synced, Path(directory) / "compare_sync.png",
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
            plots.append(plotting.save(figure, Path(directory) / f"compare_error_{_safe_name(axis)}.png"))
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


def embedded_image(path: Path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(Path(path).stem)}">'


def _metadata_value(value: object) -> str:
    return value if isinstance(value, str) else json.dumps(value, sort_keys=True)


REPORT_STYLE = """
body { font-family: sans-serif; margin: 2em; color: #222; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; font-size: 0.9em; }
th { background: #eee; } td.text { text-align: left; }
img { max-width: 100%; display: block; margin: 0.5em 0 1.5em; }
.problems { color: #a00; }
"""


def write_report(runs: list[RunData], path: Path, plots_dir: Path | None = None) -> Path:
    """A self-contained HTML report of ``runs`` at ``path`` (plots embedded as base64 PNG).

    One metric table row per run and axis, each run's metadata and problems, its
    plots (:func:`write_plots`) and, for several runs, the overlaid error per axis
    (:func:`compare`). With ``plots_dir`` the PNG files are kept there (one
    sub-directory per run), otherwise they are made in a temporary directory.
    All text is HTML-escaped.
    """
    if not runs:
        raise ValueError("no run to report")
    path = Path(path)
    e = html.escape
    with tempfile.TemporaryDirectory(prefix="stagecell-report-") as scratch:
        base = Path(plots_dir) if plots_dir is not None else Path(scratch)
        comparison = compare(runs, base if len(runs) > 1 else None)
        titles = ", ".join(dict.fromkeys(run.scenario or run.label for run in runs))
        parts = [
            "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
            f"<title>{e('stage cell report: ' + titles)}</title><style>{REPORT_STYLE}</style></head><body>",
            f"<h1>{e('Stage cell report: ' + titles)}</h1>",
            "<p>Errors are reference minus true output in SI units (m or rad); settling time in seconds "
            "from the end of the motion until the error stays inside the tolerance band.</p>",
            "<h2>Metrics</h2>", '<table class="metrics"><tr><th>run</th><th>scenario</th><th>axis</th>',
            "".join(f"<th>{e(title)}</th>" for _, title in METRIC_COLUMNS), "</tr>",
        ]
        for row in comparison.rows:
            cells = "".join(f"<td>{e(cell)}</td>" for cell in metric_cells(row))
            parts.append(
                f'<tr><td class="text">[{row["run"]}] {e(row["label"])}</td><td class="text">{e(row["scenario"])}</td>'
                f'<td class="text">{e(row["axis"])}</td>{cells}</tr>'
            )
        parts.append("</table>")
        if comparison.plots:
            parts.append("<h2>Comparison</h2>")
            parts.extend(embedded_image(plot) for plot in comparison.plots)
        for number, run in enumerate(runs, start=1):
            parts.append(f"<h2>[{number}] {e(run.label)}</h2><p>bag: <code>{e(str(run.bag))}</code></p>")
            if run.problems:
                parts.append('<ul class="problems">' + "".join(f"<li>{e(p)}</li>" for p in run.problems) + "</ul>")
            parts.append('<table class="metadata">')
            parts.extend(
                f'<tr><th>{e(str(key))}</th><td class="text">{e(_metadata_value(value))}</td></tr>'
                for key, value in sorted(run.metadata.items())
            )
            parts.append("</table>")
            run_dir = base / f"{number:02d}-{_safe_name(run.label)}" if len(runs) > 1 else base
            parts.extend(embedded_image(plot) for plot in write_plots(run, run_dir))
        parts.append("</body></html>")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("\n".join(parts), encoding="utf-8")
    return path


# --------------------------------------------------------------------------------------------
# what `stagecell run` prints (both engines) and a sweep's worker collects


def run_summary(scenario: Scenario) -> tuple[dict, CellRun]:
    """``stagecell run --json``'s object for ``scenario`` through the offline engine, and the run.

    A sweep's worker (:mod:`stage_cell.sweep.runner`) collects its figures from this object.
    """
    from stage_cell.engine.offline import run_offline  # which uses this module to make the run's RunData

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


#: The metrics ``stagecell run`` reports per tracked output (both engines): errors are reference
#: minus output; ``three_sigma`` is 3 times the standard deviation of the error over the run (000 Table 4.3).
RUN_METRIC_KEYS = ("max_error_at_frames", "max_error", "rms_error", "three_sigma", "settling_time")


def metric_lines(metrics: dict[str, dict], sync: dict | None = None) -> list[str]:
    """The run's metric table: one line per tracked output, and ``y_m - y_s`` of a master-slave pair."""
    rows = dict(metrics)
    if sync is not None:
        rows["y_m - y_s"] = sync
    width = max(10, *(len(name) for name in rows))
    lines = [f"{'output':<{width}} {'max err @frames':>16} {'max err':>12} {'rms err':>12} {'3 sigma':>12} "
             f"{'settling [s]':>13}"]
    for axis, m in rows.items():
        settle = "never" if m["settling_time"] is None else f"{m['settling_time']:.4f}"
        lines.append(f"{axis:<{width}} {m['max_error_at_frames']:>16.3e} {m['max_error']:>12.3e} "
                     f"{m['rms_error']:>12.3e} {m['three_sigma']:>12.3e} {settle:>13}")
    return lines
