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
MOVE_RECORD = "stage_interfaces/msg/MoveRecord"
#: A plant's progress (stage_cell.nodes.common.LeadBound): header.stamp simulated, time_ref the wall clock.
PROGRESS = "sensor_msgs/msg/TimeReference"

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
#: The same JSON as a file in the bag folder, written when the run starts: metadata.yaml is only
#: written when the bag is closed, and :func:`recover_bag` needs the description of a bag that was not.
RUN_METADATA_FILE = "stage_cell_run.json"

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
        """Store the run description (scenario, periods, tolerances...) in metadata.yaml ``custom_data``.

        It also goes to ``RUN_METADATA_FILE`` in the bag folder at once, for :func:`recover_bag`.
        """
        import json

        text = json.dumps(metadata, sort_keys=True)
        self._writer.set_custom_data(RUN_METADATA_KEY, text)
        (self.path / RUN_METADATA_FILE).write_text(text)

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        self._writer.write(self._connections[topic], int(timestamp_ns), bytes(data))
        self.messages += 1

    def flush(self) -> None:
        """Put everything written so far into the file as complete MCAP chunks.

        rosbags' MCAP writer keeps a chunk in memory until it holds 1 MiB and writes the
        summary only at :meth:`close`, so a recorder that dies loses everything since the last
        chunk. After ``flush`` the file ends with whole records; :func:`recover_bag` turns such a
        file into a readable bag. Uses the MCAP storage of rosbags 0.11 (``Writer.storage``,
        ``McapWriter.close_chunk``), pinned in requirements.txt.
        """
        storage = self._writer.storage
        if storage is None or self._closed:
            return
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._writer.close()


class Completion:
    """Whether every topic of a run holds samples to its last tick: the recorder's end-of-run signal.

    A SampleBlock from ``tick`` with ``num_samples`` samples every ``period`` ticks reaches tick
    ``tick + num_samples * period``; a topic is complete when it reaches ``duration_ticks``
    (``None``: an open-ended run, never complete).
    """

    def __init__(self, topics: Iterable[str], duration_ticks: int | None) -> None:
        self.duration_ticks = duration_ticks
        self.reached = dict.fromkeys(topics, 0)
        self.complete = False

    def end_at(self, duration_ticks: int) -> bool:
        """The run's end is known now (a stop tick); True if every topic already reaches it (and not said before)."""
        self.duration_ticks = duration_ticks
        if self.complete:
            return False
        self.complete = all(end >= duration_ticks for end in self.reached.values())
        return self.complete

    def add(self, topic: str, tick: int, num_samples: int, period_ticks: int) -> bool:
        """Record a block; True exactly once, when the last topic reaches the end."""
        self.reached[topic] = max(self.reached[topic], tick + num_samples * max(period_ticks, 1))
        if self.complete or self.duration_ticks is None:
            return False
        self.complete = all(end >= self.duration_ticks for end in self.reached.values())
        return self.complete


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
        if not connections:  # (rosbags reads every message, of every type, for an empty list)
            return {}
        for connection, _, raw in reader.messages(connections=connections):
            blocks.setdefault(connection.topic, []).append(reader.deserialize(raw, connection.msgtype))
    return {topic: join_blocks(topic, msgs) for topic, msgs in blocks.items()}


@dataclass(frozen=True)
class MoveLogEntry:
    """One accepted move of a bag's move log (stage_interfaces/MoveRecord), ticks of T_u."""

    topic: str
    move_id: str
    source: str  # "service", "action" or "topic"
    axes: tuple[str, ...]
    targets: tuple[float, ...]
    duration_s: float
    polynomial_order: int
    requested_start_tick: int
    start_tick: int
    end_tick: int
    window_end_tick: int


def read_moves(bag: Path, topics: Iterable[str] | None = None) -> list[MoveLogEntry]:
    """The move log of a bag (every MoveRecord topic, or the given ones), in the order recorded."""
    from rosbags.highlevel import AnyReader

    wanted = set(topics) if topics is not None else None
    moves = []
    with AnyReader([Path(bag)]) as reader:
        connections = [c for c in reader.connections
                       if c.msgtype == MOVE_RECORD and (wanted is None or c.topic in wanted)]
        if not connections:  # (rosbags reads every message for an empty list)
            return []
        for connection, _, raw in reader.messages(connections=connections):
            m = reader.deserialize(raw, connection.msgtype)
            moves.append(MoveLogEntry(connection.topic, m.move_id, m.source, tuple(m.axes),
                                      tuple(float(t) for t in m.targets), float(m.duration_s),
                                      int(m.polynomial_order), int(m.requested_start_tick), int(m.start_tick),
                                      int(m.end_tick), int(m.window_end_tick)))
    return moves


def storage_files(bag: Path) -> list[Path]:
    return sorted(Path(bag).glob("*.mcap"))


def read_run_metadata(bag: Path) -> dict:
    """The run description stored by :meth:`BagWriter.set_run_metadata` (``{}`` if none)."""
    import json

    import yaml

    info = yaml.safe_load((Path(bag) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    custom = info.get("custom_data") or {}
    return json.loads(custom[RUN_METADATA_KEY]) if RUN_METADATA_KEY in custom else {}


# --------------------------------------------------------------------------------------------
# recovery of a bag whose writer died (``stagecell recover``, like ``ros2 bag reindex``)

_MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_DATA_END = 0x02, 0x03, 0x04, 0x05, 0x06, 0x0F


@dataclass
class Recovery:
    """What :func:`recover_bag` found and did."""

    bag: Path
    file: Path
    recovered: bool  # False: the bag was already complete
    bytes_kept: int
    bytes_dropped: int  # a record cut off by the crash
    message_count: int
    topics: dict[str, int]


def _records(data: bytes, start: int, end: int) -> Iterable[tuple[int, int, int]]:
    """``(opcode, body start, body end)`` of the complete MCAP records in ``data[start:end]``."""
    import struct

    offset = start
    while offset + 9 <= end:
        op, length = data[offset], struct.unpack_from("<Q", data, offset + 1)[0]
        if offset + 9 + length > end:
            return
        yield op, offset + 9, offset + 9 + length
        offset += 9 + length


def _string(data: bytes, offset: int) -> tuple[str, int]:
    import struct

    (length,) = struct.unpack_from("<I", data, offset)
    return data[offset + 4:offset + 4 + length].decode(), offset + 4 + length


def _scan_mcap(data: bytes) -> tuple[dict[int, str], dict[int, tuple[str, int]], list[tuple[int, int, int, bytes]],
                                     int, bool]:
    """Schemas (id -> type name), channels (id -> (topic, schema id)) and messages of an MCAP file.

    Only complete records count: a record cut off by a crash ends the scan. Messages are
    ``(log time, order, channel id, data)``. Also returns the end of the last complete record
    and whether the file has its footer. Chunks must be uncompressed (what the recorder writes).
    """
    import struct

    if not data.startswith(_MCAP_MAGIC):
        raise ValueError("not an MCAP file (bad magic)")
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int]] = {}
    messages: list[tuple[int, int, int, bytes]] = []

    def inner(op: int, lo: int, hi: int) -> None:
        if op == _OP_SCHEMA:
            (schema_id,) = struct.unpack_from("<H", data, lo)
            schemas[schema_id] = _string(data, lo + 2)[0]
        elif op == _OP_CHANNEL:
            channel_id, schema_id = struct.unpack_from("<HH", data, lo)
            channels[channel_id] = (_string(data, lo + 4)[0], schema_id)
        elif op == _OP_MESSAGE:
            channel_id, _, log_time = struct.unpack_from("<HIQ", data, lo)
            messages.append((log_time, len(messages), channel_id, data[lo + 22:hi]))

    end, complete = len(_MCAP_MAGIC), False
    for op, lo, hi in _records(data, len(_MCAP_MAGIC), len(data)):
        if op in (_OP_FOOTER, _OP_DATA_END):
            complete = True
            break
        if op == _OP_CHUNK:
            compression, records = _string(data, lo + 28)
            if compression:
                raise ValueError(f"compressed chunks ({compression}) are not supported")
            (size,) = struct.unpack_from("<Q", data, records)
            for record in _records(data, records + 8, records + 8 + size):
                inner(*record)
        else:
            inner(op, lo, hi)
        end = hi
    return schemas, channels, messages, end, complete


def recover_bag(bag: Path) -> Recovery:
    """Make a bag whose writer died readable again: a new, indexed MCAP file and metadata.yaml.

    The recorder flushes whole MCAP chunks as it goes (:meth:`BagWriter.flush`), so the file of
    a killed recorder holds complete chunks, maybe a record cut off by the crash, and no
    summary or footer. This reads every complete record (schemas, channels, messages; the cut-off
    record is dropped) and writes them again, in time order, to a new bag in the same folder
    with the run description the recorder stored when it started (``RUN_METADATA_FILE``), then
    replaces the old file: the bag then opens with any reader, as ``ros2 bag reindex`` would
    make it. A complete bag (footer present and metadata.yaml there) is left as it is. Raises
    ``ValueError`` naming the bag when there is nothing to recover from.
    """
    import json
    import shutil

    bag = Path(bag)
    files = storage_files(bag)
    if not bag.is_dir() or not files:
        raise ValueError(f"{bag}: no MCAP file to recover (expected <bag>/*.mcap)")
    if len(files) > 1:
        raise ValueError(f"{bag}: {len(files)} MCAP files; recover handles a bag of one file")
    path = files[0]
    data = path.read_bytes()
    try:
        schemas, channels, messages, end, complete = _scan_mcap(data)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    topics: dict[str, int] = {}
    for _, _, channel_id, _ in messages:
        topic = channels[channel_id][0]
        topics[topic] = topics.get(topic, 0) + 1
    if complete and (bag / "metadata.yaml").exists():
        return Recovery(bag, path, False, len(data), 0, len(messages), topics)
    if not channels:
        raise ValueError(f"{path}: no complete record after the MCAP header (the recorder wrote nothing)")
    sidecar = bag / RUN_METADATA_FILE
    staging = bag.parent / f".{bag.name}.recovering"
    if staging.exists():
        shutil.rmtree(staging)
    writer = BagWriter(staging, {topic: schemas[schema] for topic, schema in channels.values()})
    try:
        if sidecar.exists():
            writer.set_run_metadata(json.loads(sidecar.read_text()))
        for log_time, _, channel_id, payload in sorted(messages):
            writer.write(channels[channel_id][0], log_time, payload)
    finally:
        writer.close()
    # replace the bag's contents: the new file under the old name, the new metadata.yaml
    new_file = storage_files(staging)[0]
    path.unlink()
    shutil.move(str(new_file), str(path))
    metadata = (staging / "metadata.yaml").read_text().replace(new_file.name, path.name)
    (bag / "metadata.yaml").write_text(metadata)
    shutil.rmtree(staging)
    return Recovery(bag, path, True, end, len(data) - end, len(messages), topics)
