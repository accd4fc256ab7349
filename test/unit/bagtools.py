"""Bags of the cell built from an offline run, message for message as docs/ros_cell.md describes.

:func:`write_offline_bag` packs a :class:`stage_cell.engine.offline.RunResult`
into ``stage_interfaces/msg/SampleBlock`` messages (serialized by rclpy, as the
nodes publish them) and records them with :class:`stage_cell.bag.BagWriter`:
the reference and feedforward in chunks made by fresh trajectory and
feedforward blocks (what ``trajectory_generator`` and ``ptc_feedforward``
publish), truth and logs in blocks of ``block_ticks`` ticks. ``legacy=True`` writes
the bag as the cell wrote it before issue 24 (:class:`LegacyBagWriter`).

The ``check_*_export`` helpers read an export of ``stagecell export`` back with an
independent reader (``mcap`` for MCAP, pyarrow for Parquet, the csv module for CSV)
and assert that every sample is there, at tick x T_u, with the bag's value bit for bit.
"""

from __future__ import annotations

import array
import csv
import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from stage_cell import channels
from stage_cell.bag import (
    RECORDED_TOPICS,
    RUN_METADATA_KEY,
    TOPIC_FEEDBACK_LOG,
    TOPIC_FEEDFORWARD,
    TOPIC_MEASUREMENT_LOG,
    TOPIC_REFERENCE,
    TOPIC_TRUTH,
    BagWriter,
    Series,
    typestore,
)
from stage_cell.engine.offline import RunResult, run_offline
from stage_cell.scenario import Scenario, build_blocks


def stamp_ns(scenario: Scenario, tick: int) -> int:
    """``tick * T_u`` in integer nanoseconds, from the exact T_u."""
    return round(tick * scenario.periods.tick_s * 10**9)


def sample_block(
    tick: int, period_ticks: int, base_period_s: float, channels: list[str], rows: np.ndarray, ns: int,
) -> bytes:
    """One serialized SampleBlock: ``rows`` is ``(num_samples, len(channels))``, sample-major."""
    from rclpy.serialization import serialize_message
    from stage_interfaces.msg import SampleBlock

    rows = np.ascontiguousarray(rows, dtype=np.float64)
    assert rows.ndim == 2 and rows.shape[1] == len(channels), (rows.shape, channels)
    msg = SampleBlock()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
    msg.tick = int(tick)
    msg.period_ticks = int(period_ticks)
    msg.num_samples = int(rows.shape[0])
    msg.base_period_s = float(base_period_s)
    msg.channel_names = list(channels)
    data = array.array("d")
    data.frombytes(rows.tobytes())
    msg.data = data
    return serialize_message(msg)


def run_metadata(scenario: Scenario, result: RunResult, engine: str = "offline") -> dict:
    """The ``custom_data["stage_cell.run"]`` object of docs/ros_cell.md, as the ROS engine writes it."""
    from stage_cell.engine.ros import run_metadata as cell_run_metadata

    return cell_run_metadata(scenario, len(result.ticks), engine)


def offline_messages(
    scenario: Scenario, result: RunResult, block_ticks: int = 256,
) -> dict[str, list[tuple[int, int, bytes]]]:
    """Per topic, the messages ``(first tick, timestamp ns, bytes)`` a ROS run of ``scenario`` records."""
    T = scenario.periods.T_u
    n_y = scenario.periods.n_y
    total = scenario.duration_ticks
    _, trajectory, feedforward, _ = build_blocks(scenario)
    chunk_ticks = trajectory.CHUNK_FRAMES * trajectory.frame_ticks
    messages: dict[str, list[tuple[int, int, bytes]]] = {topic: [] for topic in (
        TOPIC_REFERENCE, TOPIC_FEEDFORWARD, TOPIC_TRUTH, TOPIC_MEASUREMENT_LOG, TOPIC_FEEDBACK_LOG)}

    def add(topic: str, tick: int, period: int, channels: list[str], rows: np.ndarray) -> None:
        ns = stamp_ns(scenario, tick)
        messages[topic].append((tick, ns, sample_block(tick, period, T, channels, rows, ns)))

    ref_channels = list(channels.reference_channels(trajectory.axes, trajectory.max_order))
    ff_channels = list(channels.feedforward_channels(feedforward.input_names, feedforward.nominal_names))
    for index in range(-(-total // chunk_ticks)):
        chunk = trajectory.chunk(index)  # (64 n_r + 1, D + 1) per axis
        add(TOPIC_REFERENCE, index * chunk_ticks, 1, ref_channels, np.hstack([chunk[a] for a in trajectory.axes]))
        ff = feedforward.step_chunk(chunk, trajectory.CHUNK_FRAMES)
        add(TOPIC_FEEDFORWARD, index * chunk_ticks, 1, ff_channels, np.hstack([ff.inputs, ff.nominal]))

    s, n = result.signals, result.names
    truth_channels = list(channels.truth_channels(n["states"], n["outputs"], n["inputs"]))
    truth = np.hstack([s["states"], s["outputs"], s["applied_inputs"], s["inputs"]])
    per_block = max(block_ticks // n_y, 1)
    for first in range(0, total, block_ticks):
        add(TOPIC_TRUTH, first, 1, truth_channels, truth[first:first + block_ticks])
    measured_channels = list(channels.measurement_log_channels(n["measured"]))
    feedback_channels = list(channels.feedback_channels(n["feedback"]))
    for j in range(0, len(s["measured"]), per_block):
        add(TOPIC_MEASUREMENT_LOG, j * n_y, n_y, measured_channels, s["measured"][j:j + per_block])
        add(TOPIC_FEEDBACK_LOG, j * n_y, n_y, feedback_channels, s["feedback"][j:j + per_block])
    return messages


class LegacyBagWriter:
    """A bag as :class:`stage_cell.bag.BagWriter` wrote it before issue 24: rosbags' own ``Writer`` (version 9,
    MCAP) with no offered QoS profiles and ``ros_distro: rosbags``; the same interface as BagWriter."""

    def __init__(self, path: Path, topics: dict[str, str] | None = None) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self._writer = Writer(Path(path), version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        store = typestore()
        self._connections = {topic: self._writer.add_connection(topic, msgtype, typestore=store)
                             for topic, msgtype in (topics or RECORDED_TOPICS).items()}

    def set_run_metadata(self, metadata: dict) -> None:
        self._writer.set_custom_data(RUN_METADATA_KEY, json.dumps(metadata, sort_keys=True))

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        self._writer.write(self._connections[topic], int(timestamp_ns), bytes(data))

    def close(self) -> None:
        self._writer.close()


def write_offline_bag(
    path: Path, scenario: Scenario, result: RunResult | None = None, block_ticks: int = 256,
    drop: Mapping[str, object] | None = None, engine: str = "offline", legacy: bool = False,
) -> Path:
    """Record ``result`` (run now if not given) as a bag at ``path``; returns ``path``.

    ``drop`` maps a topic to the indices of its messages to leave out (or ``"all"``),
    to make bags with gaps or a missing topic. ``legacy``: written as before issue 24
    (:class:`LegacyBagWriter`).
    """
    result = run_offline(scenario) if result is None else result
    drop = drop or {}
    records = []
    for topic, msgs in offline_messages(scenario, result, block_ticks).items():
        skip = drop.get(topic, ())
        for index, (tick, ns, data) in enumerate(msgs):
            if skip == "all" or index in skip:
                continue
            records.append((ns, tick, topic, data))
    records.sort(key=lambda r: (r[0], r[1]))
    writer = LegacyBagWriter(Path(path)) if legacy else BagWriter(Path(path))
    try:
        writer.set_run_metadata(run_metadata(scenario, result, engine))
        for ns, _, topic, data in records:
            writer.write(topic, ns, data)
    finally:
        writer.close()
    return Path(path)


# --------------------------------------------------------------------------------------------
# reading exports back (stagecell export) with independent readers


def same_bits(got: np.ndarray, expected: np.ndarray, nan_sign: bool = True) -> bool:
    """Equal as IEEE 754 bit patterns; ``nan_sign=False``: a NaN only needs to be a NaN (JSON and CSV text
    keep no NaN sign or payload), every other value (-0.0 too) must have the same bits."""
    got, expected = np.asarray(got, dtype=np.float64), np.asarray(expected, dtype=np.float64)
    if got.shape != expected.shape:
        return False
    if nan_sign:
        return bool(np.array_equal(got.view(np.uint64), expected.view(np.uint64)))
    nan = np.isnan(expected)
    return bool(np.array_equal(np.isnan(got), nan)
                and np.array_equal(got[~nan].view(np.uint64), expected[~nan].view(np.uint64)))


def mcap_samples(path: Path) -> dict[str, list[tuple[int, int, dict]]]:
    """Every message of an MCAP file per topic: ``(log time, publish time, decoded JSON)``, with the ``mcap``
    package's reader; asserts the channels are JSON with a JSON Schema and the file is in time order."""
    from mcap.reader import make_reader

    out: dict[str, list[tuple[int, int, dict]]] = {}
    last = -1
    with Path(path).open("rb") as stream:
        reader = make_reader(stream)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema", (channel, schema)
            json.loads(schema.data)
            assert message.log_time >= last, "messages are not in time order"
            last = message.log_time
            out.setdefault(channel.topic, []).append((message.log_time, message.publish_time,
                                                      json.loads(message.data)))
    return out


def json_value(sample: dict, channel: str) -> float:
    """A channel's value in an exported JSON sample: nested at its dots (or whole, for a layout that cannot
    nest), or named under ``nonfinite``."""
    nonfinite = sample.get("nonfinite", {})
    if channel in nonfinite:
        return float({"NaN": "nan", "Infinity": "inf", "-Infinity": "-inf"}[nonfinite[channel]])
    node = sample[channel] if channel in sample else sample
    for key in [] if channel in sample else channel.split("."):
        node = node[key]
    assert isinstance(node, float), (channel, node)
    return node


def check_mcap_export(path: Path, series: Mapping[str, Series]) -> dict[str, list[tuple[int, int, dict]]]:
    """Every sample of every stream once, at log = publish time round(tick x T_u x 1e9), values bit for bit."""
    samples = mcap_samples(path)
    for topic, s in series.items():
        got = samples[topic]
        assert len(got) == s.ticks.size, (topic, len(got), s.ticks.size)
        assert [obj["tick"] for _, _, obj in got] == s.ticks.tolist(), topic
        for (log_time, publish_time, obj), tick in zip(got, s.ticks.tolist(), strict=True):
            assert log_time == publish_time == round(tick * s.base_period_s * 1e9), (topic, tick, log_time)
            assert obj["time_s"] == tick * s.base_period_s, (topic, tick, obj["time_s"])
        values = np.array([[json_value(obj, c) for c in s.channels] for _, _, obj in got]).reshape(s.data.shape)
        assert same_bits(values, s.data, nan_sign=False), topic
    return samples


def check_parquet_export(files: list[Path], series: Mapping[str, Series]) -> None:
    """pyarrow reads every stream back: its ticks where its columns are valid, times tick x T_u, values' bits."""
    import pyarrow.parquet as pq

    tables = [pq.read_table(f) for f in files]
    for topic, s in series.items():
        (table,) = [t for t in tables if topic in json.loads(t.schema.metadata[b"topics"])]
        meta = table.schema.metadata
        assert int(meta[b"period_ticks"]) == s.period_ticks and float(meta[b"base_period_s"]) == s.base_period_s
        ticks = table.column("tick").to_numpy()
        assert same_bits(table.column("time_s").to_numpy(), ticks * s.base_period_s)
        for index, channel in enumerate(s.channels):
            column = table.column(f"{topic}.{channel}")
            valid = ~column.is_null().to_numpy(zero_copy_only=False)
            assert np.array_equal(ticks[valid], s.ticks), (topic, channel)
            assert same_bits(column.to_numpy(zero_copy_only=False)[valid], s.data[:, index]), (topic, channel)
            field = table.schema.field(f"{topic}.{channel}")
            assert field.metadata[b"topic"].decode() == topic and field.metadata[b"channel"].decode() == channel


def read_csv(path: Path) -> tuple[list[str], list[str], list[list[str]]]:
    """``(comment lines, header, rows)`` of an exported CSV file, with the csv module."""
    with Path(path).open(newline="") as stream:
        lines = stream.read().splitlines()
    comments = [line for line in lines if line.startswith("#")]
    rows = list(csv.reader(line for line in lines if not line.startswith("#")))
    return comments, rows[0], rows[1:]


def check_csv_export(files: list[Path], series: Mapping[str, Series]) -> None:
    """The csv module reads every stream back: ticks, times tick x T_u and values exactly (repr floats)."""
    parsed = [read_csv(f) for f in files]
    for topic, s in series.items():
        (header, rows) = next((h, r) for _, h, r in parsed if f"{topic}.{s.channels[0]}" in h)
        assert header[:2] == ["tick", "time_s"]
        ticks = np.array([int(row[0]) for row in rows], dtype=np.int64)
        assert same_bits(np.array([float(row[1]) for row in rows]), ticks * s.base_period_s)
        for index, channel in enumerate(s.channels):
            at = header.index(f"{topic}.{channel}")
            valid = np.array([row[at] != "" for row in rows])
            assert np.array_equal(ticks[valid], s.ticks), (topic, channel)
            values = np.array([float(row[at]) for row in rows if row[at] != ""])
            assert same_bits(values, s.data[:, index], nan_sign=False), (topic, channel)


def within_run(series: Mapping[str, Series], bag: Path) -> dict[str, Series]:
    """The streams' samples at the run's ticks ``0 .. duration_ticks - 1`` (what the export writes: a trajectory's
    stream runs a chunk past the end); all of them when the bag has no run duration."""
    from dataclasses import replace

    from stage_cell.bag import read_run_metadata

    duration = read_run_metadata(bag).get("duration_ticks")
    if not isinstance(duration, int):
        return dict(series)
    return {t: replace(s, ticks=s.ticks[(s.ticks >= 0) & (s.ticks < duration)],
                       data=s.data[(s.ticks >= 0) & (s.ticks < duration)]) for t, s in series.items()}

