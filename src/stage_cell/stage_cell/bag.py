"""rosbag2 bags of the cell: MCAP storage, metadata version 9, definitions stored.

The cell's evaluation data travels in blocks of :class:`stage_interfaces.msg.SampleBlock`
(DESIGN.md "Interfaces"); this module knows the topics, registers the
``stage_interfaces`` definitions with a ``rosbags`` typestore (from the ``.msg``
files, so nothing depends on the generated Python package), writes bags from
the serialized bytes rclpy hands over, and reads them back into tick-indexed
arrays with rosbags' generic ``AnyReader`` (only the definitions in the bag).
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from stage_cell.channels import (
    PORT_FEEDBACK_LOG,
    PORT_FEEDFORWARD,
    PORT_INPUT,
    PORT_MEASUREMENT,
    PORT_MEASUREMENT_LOG,
    PORT_REFERENCE,
    PORT_TRUTH,
    SHORT_FORM_NAMESPACE,
    topic,
)

if TYPE_CHECKING:  # rosbags is imported where it is used
    from rosbags.typesys.store import Typestore

SAMPLE_BLOCK = "stage_interfaces/msg/SampleBlock"
MOVE_GOAL = "stage_interfaces/msg/MoveGoal"

#: Topics of the single-loop short form (namespace ``stage``; :mod:`stage_cell.channels` names the
#: topics of any graph and lists their channel layouts). Time series are SampleBlock; docs/ros_cell.md.
TOPIC_MEASUREMENT = topic(SHORT_FORM_NAMESPACE, PORT_MEASUREMENT)
TOPIC_INPUT = topic(SHORT_FORM_NAMESPACE, PORT_INPUT)
TOPIC_REFERENCE = topic(SHORT_FORM_NAMESPACE, PORT_REFERENCE)
TOPIC_FEEDFORWARD = topic(SHORT_FORM_NAMESPACE, PORT_FEEDFORWARD)
TOPIC_TRUTH = topic(SHORT_FORM_NAMESPACE, PORT_TRUTH)
TOPIC_MEASUREMENT_LOG = topic(SHORT_FORM_NAMESPACE, PORT_MEASUREMENT_LOG)
TOPIC_FEEDBACK_LOG = topic(SHORT_FORM_NAMESPACE, PORT_FEEDBACK_LOG)
TOPIC_MOVE_GOAL = "/trajectory_generator/move_goal"  # fire-and-forget MoveGoal

#: Key under ``custom_data`` in metadata.yaml holding the run description as JSON.
RUN_METADATA_KEY = "stage_cell.run"

RECORDED_TOPICS: dict[str, str] = {
    TOPIC_REFERENCE: SAMPLE_BLOCK,
    TOPIC_FEEDFORWARD: SAMPLE_BLOCK,
    TOPIC_TRUTH: SAMPLE_BLOCK,
    TOPIC_MEASUREMENT_LOG: SAMPLE_BLOCK,
    TOPIC_FEEDBACK_LOG: SAMPLE_BLOCK,
}


def interface_definitions_dir() -> Path:
    """Where the ``stage_interfaces`` ``.msg`` files are: installed share, else the source tree."""
    for candidate in (
        Path(sys.prefix) / "share" / "stage_interfaces" / "msg",
        Path(__file__).resolve().parents[3] / "stage_interfaces" / "msg",
    ):
        if (candidate / "SampleBlock.msg").exists():
            return candidate
    raise FileNotFoundError("stage_interfaces message definitions not found (run `make` to build them)")


def typestore() -> Typestore:
    """A Jazzy typestore with the ``stage_interfaces`` messages registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for path in sorted(interface_definitions_dir().glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"stage_interfaces/msg/{path.stem}"))
    store.register(types)
    return store


class BagWriter:
    """A rosbag2 bag (MCAP, version 9) written from serialized CDR bytes.

    ``write`` takes the bytes exactly as rclpy delivers them (a ``raw=True``
    subscription or ``serialize_message``). ``close`` is idempotent; the bag is
    readable after it, whatever the reason the writer stops.
    """

    def __init__(self, path: Path, topics: dict[str, str] | None = None) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"bag {self.path} already exists")
        self._store = typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections = {}
        self.messages = 0
        for name, msgtype in (topics or RECORDED_TOPICS).items():
            self.add_topic(name, msgtype)
        self._closed = False

    def add_topic(self, topic: str, msgtype: str) -> None:
        self._connections[topic] = self._writer.add_connection(topic, msgtype, typestore=self._store)

    def set_run_metadata(self, metadata: dict) -> None:
        """Store the run description (scenario, periods, tolerances...) in metadata.yaml ``custom_data``."""
        import json

        self._writer.set_custom_data(RUN_METADATA_KEY, json.dumps(metadata, sort_keys=True))

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        self._writer.write(self._connections[topic], int(timestamp_ns), bytes(data))
        self.messages += 1

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._writer.close()


@dataclass
class Series:
    """One topic's SampleBlocks joined into arrays indexed by tick."""

    topic: str
    channels: tuple[str, ...]
    ticks: np.ndarray  # int64, (samples,)
    data: np.ndarray  # (samples, channels)
    base_period_s: float
    period_ticks: int
    problems: list[str] = field(default_factory=list)

    def channel(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.channels.index(name)]
        except ValueError:
            raise KeyError(f"{self.topic} has no channel {name!r}; channels are {list(self.channels)}") from None


def join_blocks(topic: str, blocks: Iterable) -> Series:
    """Concatenate SampleBlock messages (any object with the fields) in tick order.

    Overlapping samples (the reference chunks share their last tick with the next
    chunk's first) must agree and are kept once; gaps and disagreements are
    reported in ``problems``, never silently mixed.
    """
    channels: tuple[str, ...] | None = None
    period = None
    base = None
    ticks: list[np.ndarray] = []
    values: list[np.ndarray] = []
    problems: list[str] = []
    for msg in sorted(blocks, key=lambda m: m.tick):
        names = tuple(msg.channel_names)
        if channels is None:
            channels, period, base = names, int(msg.period_ticks), float(msg.base_period_s)
        elif names != channels or int(msg.period_ticks) != period:
            problems.append(f"{topic}: block at tick {msg.tick} changes channels or period")
            continue
        data = np.asarray(msg.data, dtype=float).reshape(int(msg.num_samples), len(names))
        t = int(msg.tick) + period * np.arange(int(msg.num_samples), dtype=np.int64)
        if ticks:
            last = ticks[-1][-1]
            keep = t > last
            overlap = ~keep
            if overlap.any():
                previous = dict(zip(ticks[-1].tolist(), values[-1], strict=True))
                for tick, row in zip(t[overlap].tolist(), data[overlap], strict=True):
                    if tick in previous and not np.array_equal(previous[tick], row):
                        problems.append(f"{topic}: tick {tick} sent twice with different data")
                    elif tick not in previous:
                        problems.append(f"{topic}: tick {tick} arrives after tick {last}")
            t, data = t[keep], data[keep]
            if t.size and t[0] != last + period:
                problems.append(f"{topic}: gap between tick {last} and tick {t[0]}")
        ticks.append(t)
        values.append(data)
    if channels is None:
        raise ValueError(f"{topic}: no messages")
    return Series(
        topic, channels, np.concatenate(ticks), np.vstack(values) if values else np.zeros((0, len(channels))),
        base, period, problems,
    )


def read_series(bag: Path, topics: Iterable[str] | None = None) -> dict[str, Series]:
    """Every SampleBlock topic of a bag (or the given ones), with rosbags' ``AnyReader``."""
    from rosbags.highlevel import AnyReader

    wanted = set(topics) if topics is not None else None
    blocks: dict[str, list] = {}
    with AnyReader([Path(bag)]) as reader:
        connections = [
            c for c in reader.connections
            if c.msgtype == SAMPLE_BLOCK and (wanted is None or c.topic in wanted)
        ]
        for connection, _, raw in reader.messages(connections=connections):
            blocks.setdefault(connection.topic, []).append(reader.deserialize(raw, connection.msgtype))
    return {topic: join_blocks(topic, msgs) for topic, msgs in blocks.items()}


def storage_files(bag: Path) -> list[Path]:
    return sorted(Path(bag).glob("*.mcap"))


def read_run_metadata(bag: Path) -> dict:
    """The run description stored by :meth:`BagWriter.set_run_metadata` (``{}`` if none)."""
    import json

    import yaml

    info = yaml.safe_load((Path(bag) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    custom = info.get("custom_data") or {}
    return json.loads(custom[RUN_METADATA_KEY]) if RUN_METADATA_KEY in custom else {}
