"""A recorded run back into signals: a bag of the cell (or the offline engine's topics) as a :class:`RunData`.

A bag of the cell (docs/ros_cell.md "Bags") holds the same signals as the offline engine's
:class:`stage_cell.engine.offline.RunResult`; :func:`load_run` reads them (with
:func:`stage_cell.bag.read_series`, only the definitions stored in the bag) into a :class:`RunData`,
and :func:`run_data` makes one from a run's metadata and topics (the offline engine's own). A run
cut short, missing topics, gaps and disagreeing overlaps are listed in ``RunData.problems``, never
silently repaired.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stage_cell import channels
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

#: Topics without which no tracking metric can be computed.
REQUIRED_TOPICS = (TOPIC_REFERENCE, TOPIC_TRUTH)
#: Run metadata keys (``custom_data["stage_cell.run"]``) the analysis needs.
REQUIRED_METADATA = ("T_u_s", "frame_ticks", "duration_ticks", "settle_start_tick")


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
    #: how a live run was stopped at a tick of its own (stage_cell.launch.stop_tick), e.g. "stopped at tick 8192
    #: (0.8192 s) by the user"; empty for a run that ended at its duration
    stopped: str = ""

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


def run_layout(metadata: dict) -> tuple[dict[str, dict], list[dict]]:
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
    plants, tracks = run_layout(metadata)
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
        stopped=_stopped(metadata),
    )


def _stopped(metadata: dict) -> str:
    stop = metadata.get("stopped")
    if not stop:
        return ""
    tick = int(stop["tick"])
    return f"stopped at tick {tick} ({tick * float(metadata['T_u_s']):.6g} s) by the {stop.get('by', 'user')}"
