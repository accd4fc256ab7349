"""rosbag2 bags of the cell: MCAP storage, metadata version 9, definitions stored.

The cell's evaluation data travels in blocks of :class:`stage_interfaces.msg.SampleBlock`
(DESIGN.md "Interfaces"); this module knows the topics, registers the
``stage_interfaces`` definitions with a ``rosbags`` typestore (from the ``.msg``
files, so nothing depends on the generated Python package), writes bags from
the serialized bytes rclpy hands over, and reads them back into tick-indexed
arrays with rosbags' generic ``AnyReader`` (only the definitions in the bag).

The bags are as rosbag2 writes them on Jazzy: ``metadata.yaml`` (and the copy in the MCAP file)
names ``ros_distro: jazzy`` and every topic's offered QoS profile in rosbag2's version 9 format
(:func:`offered_qos`: what the cell's publishers use). Bags written before (``ros_distro: rosbags``,
no QoS profiles) read the same. :func:`open` gives a bag to a notebook: its topics as pyarrow
tables or pandas frames (:class:`BagView`).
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

#: What ``metadata.yaml`` names as the distribution that wrote the bag (rosbags itself writes ``rosbags``).
ROS_DISTRO = "jazzy"
#: rmw's infinite duration (RMW_DURATION_INFINITE), as rosbag2 records a QoS without deadline, lifespan or lease.
QOS_INFINITE = (9223372036, 854775807)
#: The offered QoS of the cell's publishers, by message type: ``(history, depth, reliability, durability)``.
#: Data topics and move logs: stage_cell.nodes.common.reliable_qos (reliable, keep-all, volatile; rclpy keeps
#: its depth 1000). A plant's progress: progress_qos(100) (reliable, keep-last 100; durability the system
#: default, which the middleware offers as volatile). test/unit/test_export.py checks them against rclpy's.
PUBLISHED_QOS: dict[str, tuple[str, int, str, str]] = {
    SAMPLE_BLOCK: ("keep_all", 1000, "reliable", "volatile"),
    MOVE_RECORD: ("keep_all", 1000, "reliable", "volatile"),
    PROGRESS: ("keep_last", 100, "reliable", "volatile"),
}

RECORDED_TOPICS: dict[str, str] = {
    TOPIC_REFERENCE: SAMPLE_BLOCK,
    TOPIC_FEEDFORWARD: SAMPLE_BLOCK,
    TOPIC_TRUTH: SAMPLE_BLOCK,
    TOPIC_MEASUREMENT_LOG: SAMPLE_BLOCK,
    TOPIC_FEEDBACK_LOG: SAMPLE_BLOCK,
}


def interface_definitions_dir() -> Path:
    """Where the ``stage_interfaces`` ``.msg`` files are: the venv's share (``make setup``), each prefix of
    ``AMENT_PREFIX_PATH`` (a colcon workspace's install space, a full ROS 2 install), else the source tree."""
    import os

    prefixes = [Path(sys.prefix), *(Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p)]
    for candidate in (
        *(prefix / "share" / "stage_interfaces" / "msg" for prefix in prefixes),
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


def offered_qos(msgtype: str) -> list:
    """The offered QoS profiles (``rosbags.interfaces.Qos``) of a topic of ``msgtype`` as the cell publishes it.

    One profile (one publisher per topic), in the terms rosbag2 records: the policies the publisher
    asks for, infinite deadline, lifespan and liveliness lease (:data:`QOS_INFINITE`), automatic
    liveliness. A type the cell does not publish itself gets none (``[]``, as rosbags writes).
    """
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    if msgtype not in PUBLISHED_QOS:
        return []
    history, depth, reliability, durability = PUBLISHED_QOS[msgtype]
    infinite = QosTime(*QOS_INFINITE)
    return [Qos(QosHistory[history.upper()], depth, QosReliability[reliability.upper()],
                QosDurability[durability.upper()], infinite, infinite, QosLiveliness.AUTOMATIC, infinite, False)]


def _with_ros_distro(text: str, nested: bool) -> str:
    """rosbags' metadata YAML with ``ros_distro`` set to :data:`ROS_DISTRO` (dumped as rosbags dumps it)."""
    from io import StringIO

    from ruamel.yaml import YAML

    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    data = yaml.load(text)
    (data["rosbag2_bagfile_information"] if nested else data)["ros_distro"] = ROS_DISTRO
    out = StringIO()
    yaml.dump(data, out)
    return out.getvalue() if nested else out.getvalue().strip()


def _rosbag2_writer(path: Path) -> object:
    """A rosbags ``Writer`` (version 9, MCAP) whose metadata names :data:`ROS_DISTRO`, not ``rosbags``.

    rosbags 0.11 (pinned) writes ``ros_distro: rosbags`` both into the MCAP file's ``rosbag2`` metadata
    record (``McapWriter.close``) and into metadata.yaml (``Writer.close``); the subclasses rewrite that
    one key in both, leaving everything else as rosbags writes it.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.storage_mcap import McapWriter

    class _McapStorage(McapWriter):
        def close(self, version: int, metadata: str) -> None:
            super().close(version, _with_ros_distro(metadata, nested=False))

    class _Writer(Writer):
        STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _McapStorage}

        def close(self) -> None:
            super().close()
            staged = self.metapath.with_suffix(".yaml.tmp")
            staged.write_text(_with_ros_distro(self.metapath.read_text(), nested=True), "utf8")
            staged.replace(self.metapath)

    return _Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)


class BagWriter:
    """A rosbag2 bag (MCAP, version 9) written from serialized CDR bytes, as rosbag2 on Jazzy writes it.

    ``write`` takes the bytes exactly as rclpy delivers them (a ``raw=True``
    subscription or ``serialize_message``). ``close`` is idempotent; the bag is
    readable after it, whatever the reason the writer stops. Each topic carries the
    offered QoS profile of the cell's publishers of its type (:func:`offered_qos`) and
    the message definitions of its type; metadata.yaml names ``ros_distro: jazzy``.
    """

    def __init__(self, path: Path, topics: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"bag {self.path} already exists")
        self._store = typestore()
        self._writer = _rosbag2_writer(self.path)
        self._writer.open()
        self._connections = {}
        self.messages = 0
        for name, msgtype in (topics or RECORDED_TOPICS).items():
            self.add_topic(name, msgtype)
        self._closed = False

    def add_topic(self, topic: str, msgtype: str) -> None:
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self._store, offered_qos_profiles=offered_qos(msgtype))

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


# --------------------------------------------------------------------------------------------
# a bag for a notebook: stage_cell.bag.open(path).table(topic) / .frame(topic)

#: Units a signal name carries as its last ``_`` part (the plant files' convention: ``f_N``, ``tau_Nm``,
#: ``i_A``, ``V_dc_V``); how each is written in a table's metadata.
UNIT_SUFFIXES: dict[str, str] = {
    "m": "m", "rad": "rad", "deg": "deg", "N": "N", "Nm": "N m", "A": "A", "V": "V", "W": "W", "s": "s",
    "Hz": "Hz", "kg": "kg", "Pa": "Pa", "ohm": "ohm",
}


def channel_unit(channel: str) -> str:
    """The unit of a channel as its name carries it, ``""`` when the name carries none.

    The signal name is the channel's last ``.`` part (``u.f_N``: ``f_N``); its unit is its last
    ``_`` part when that is one of :data:`UNIT_SUFFIXES` (``f_N``: N, ``tau_Nm``: N m). A
    reference derivative ``<axis>.d<k>`` has the axis' unit per s^k. The plant files name
    outputs and states without units (``X2``, ``theta``): those are ``""``; every value of
    the cell is SI (m, rad, N, ...), as the analysis says.
    """
    parts = channel.split(".")
    order = 0
    if len(parts) > 1 and parts[-1][:1] == "d" and parts[-1][1:].isdigit():
        order = int(parts[-1][1:])
        parts = parts[:-1]
    name = parts[-1]
    unit = UNIT_SUFFIXES.get(name.rpartition("_")[2], "") if "_" in name else ""
    if not unit or order == 0:
        return unit
    return f"{unit}/s" if order == 1 else f"{unit}/s^{order}"


def sample_times(series: Series) -> tuple[np.ndarray, np.ndarray]:
    """``(time_s, time_ns)`` of every sample: ``tick * base_period_s`` in float64 and rounded to integer ns.

    ``time_ns`` is ``round(tick * base_period_s * 1e9)`` in float64 (half to even), from the T_u the bag
    stores; the cell stamps a block's first sample with the exactly rounded ``tick x T_u``, which is the
    same number but where the product lies within float rounding of half a nanosecond.
    """
    time_s = series.ticks.astype(np.float64) * series.base_period_s
    return time_s, np.rint(time_s * 1e9).astype(np.int64)


def series_table(series: Series) -> object:
    """A topic as a pyarrow Table: ``tick`` (int64), ``time_s`` (float64, tick x T_u) and one float64 column
    per channel (named as the channel, values as in the bag, bit for bit).

    Each channel's field metadata holds ``unit`` (:func:`channel_unit`), ``topic`` and ``channel``;
    the schema metadata ``topic``, ``period_ticks``, ``base_period_s`` and ``period_s`` (as repr
    floats) and ``problems`` (JSON list: gaps, disagreeing overlaps). Raises ``ValueError`` if a
    channel is named ``tick`` or ``time_s``.
    """
    import json

    import pyarrow as pa

    clash = {"tick", "time_s"} & set(series.channels)
    if clash:
        raise ValueError(f"{series.topic}: channel {sorted(clash)[0]!r} has the name of a time column")
    time_s, _ = sample_times(series)
    fields = [pa.field("tick", pa.int64(), False, {"unit": "", "description": "tick of T_u"}),
              pa.field("time_s", pa.float64(), False, {"unit": "s", "description": "simulated time, tick x T_u"})]
    columns = [pa.array(series.ticks, pa.int64()), pa.array(time_s, pa.float64())]
    for index, channel in enumerate(series.channels):
        fields.append(pa.field(channel, pa.float64(), False,
                               {"unit": channel_unit(channel), "topic": series.topic, "channel": channel}))
        columns.append(pa.array(np.ascontiguousarray(series.data[:, index]), pa.float64()))
    metadata = {"topic": series.topic, "period_ticks": str(series.period_ticks),
                "base_period_s": repr(series.base_period_s),
                "period_s": repr(series.period_ticks * series.base_period_s),
                "problems": json.dumps(series.problems)}
    return pa.Table.from_arrays(columns, schema=pa.schema(fields, metadata=metadata))


class BagView:
    """A bag of the cell opened for reading (:func:`open`): its SampleBlock topics as tables.

    ``topics`` lists the SampleBlock topics, ``types`` every topic's message type, ``metadata``
    the run description (``{}`` if none). The SampleBlock topics are read once, on the first
    :meth:`series`, :meth:`table` or :meth:`frame`, and kept by this object.
    """

    def __init__(self, path: Path) -> None:
        from rosbags.highlevel import AnyReader

        self.path = Path(path)
        if not self.path.is_dir() or not (self.path / "metadata.yaml").is_file():
            raise ValueError(f"{self.path}: not a rosbag2 bag (expected a directory with metadata.yaml)")
        with AnyReader([self.path]) as reader:
            self.types: dict[str, str] = {c.topic: c.msgtype for c in reader.connections}
        self.topics: tuple[str, ...] = tuple(t for t, msgtype in self.types.items() if msgtype == SAMPLE_BLOCK)
        self.metadata: dict = read_run_metadata(self.path)
        self._series: dict[str, Series] | None = None

    def __repr__(self) -> str:
        return f"BagView({str(self.path)!r}, topics={list(self.topics)})"

    def series(self, topic: str) -> Series:
        """One SampleBlock topic as read by :func:`read_series`; ``KeyError`` naming the topics if none."""
        if topic not in self.topics:
            raise KeyError(f"{self.path} has no SampleBlock topic {topic!r}; its topics are {list(self.topics)}")
        if self._series is None:
            self._series = read_series(self.path)
        if topic not in self._series:
            raise KeyError(f"{self.path}: topic {topic} has no messages")
        return self._series[topic]

    def table(self, topic: str) -> object:
        """``topic`` as a pyarrow Table (:func:`series_table`: ``tick``, ``time_s``, one column per channel)."""
        return series_table(self.series(topic))

    def frame(self, topic: str) -> object:
        """``topic`` as a pandas DataFrame (columns of :meth:`table`; ``attrs``: units, topic, periods).

        pandas is not a dependency of the cell: this needs it installed (``pip install pandas``).
        """
        try:
            import pandas  # noqa: F401 - only to say what is missing
        except ImportError as exc:
            raise ImportError("BagView.frame needs pandas, which the stage cell does not install: "
                              "pip install pandas (or use BagView.table, a pyarrow Table)") from exc
        table = self.table(topic)
        frame = table.to_pandas()
        frame.attrs.update({key.decode(): value.decode() for key, value in (table.schema.metadata or {}).items()})
        frame.attrs["units"] = {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in table.schema}
        return frame

    def moves(self) -> list[MoveLogEntry]:
        """The move log (:func:`read_moves`)."""
        return read_moves(self.path)


def open(path: Path | str) -> BagView:
    """Open a bag of the cell for reading: ``stage_cell.bag.open(path).table("/stage/truth")``.

    Returns a :class:`BagView` (``.topics``, ``.table(topic)``: a pyarrow Table, ``.frame(topic)``: a
    pandas DataFrame when pandas is installed). Raises ``ValueError`` when ``path`` is not a rosbag2 bag.
    Shadows the built-in ``open`` inside this module only: nothing here uses the built-in.
    """
    return BagView(Path(path))
