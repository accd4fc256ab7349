"""Bags of the cell built from an offline run, message for message as docs/ros_cell.md describes.

:func:`write_offline_bag` packs a :class:`stage_cell.engine.offline.RunResult`
into ``stage_interfaces/msg/SampleBlock`` messages (serialized by rclpy, as the
nodes publish them) and records them with :class:`stage_cell.bag.BagWriter`:
the reference and feedforward in chunks made by fresh trajectory and
feedforward blocks (what ``trajectory_generator`` and ``ptc_feedforward``
publish), truth and logs in blocks of ``block_ticks`` ticks.
"""

from __future__ import annotations

import array
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from stage_cell import channels
from stage_cell.bag import (
    TOPIC_FEEDBACK_LOG,
    TOPIC_FEEDFORWARD,
    TOPIC_MEASUREMENT_LOG,
    TOPIC_REFERENCE,
    TOPIC_TRUTH,
    BagWriter,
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


def write_offline_bag(
    path: Path, scenario: Scenario, result: RunResult | None = None, block_ticks: int = 256,
    drop: Mapping[str, object] | None = None, engine: str = "offline",
) -> Path:
    """Record ``result`` (run now if not given) as a bag at ``path``; returns ``path``.

    ``drop`` maps a topic to the indices of its messages to leave out (or ``"all"``),
    to make bags with gaps or a missing topic.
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
    writer = BagWriter(Path(path))
    try:
        writer.set_run_metadata(run_metadata(scenario, result, engine))
        for ns, _, topic, data in records:
            writer.write(topic, ns, data)
    finally:
        writer.close()
    return Path(path)
