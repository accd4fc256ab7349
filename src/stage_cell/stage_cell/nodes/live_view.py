"""live_view: the cell's signals, live, over the Foxglove WebSocket protocol (``foxglove-sdk``).

A process of its own beside the recorder, in every layout (so it never runs in a lockstep's thread):
it subscribes to the topics the cell already publishes in blocks for the recorder (each plant's truth,
each trajectory's reference), never to the per-sample lockstep topics, so the cell publishes exactly
what it publishes without it. Per plant it serves, decimated to ``rate_hz`` of **simulated** time:

- ``/<plant>/outputs``: the true outputs (``y.`` channels of the truth), SI units;
- ``/<plant>/inputs``: the applied inputs (``u.`` channels);
- ``/<plant>/reference``: each tracked output's reference (``d0`` of its trajectory's stream);
- ``/<plant>/error``: reference - true output per tracked output (what ``stagecell analyze`` calls the error);
- ``/moves``: every accepted move as the trajectory generator scheduled it (its move log).

Each message is one JSON object (``{"tick": k, "time_s": k T_u, "<signal>": value, ...}``, a JSON schema per
channel, which Foxglove plots by field without the cell's ``.msg`` definitions) whose log time is its simulated
time, ``k T_u`` in ns; the server's time (capability ``time``) follows the latest sample, so Foxglove's timeline
is the cell's. The samples come in blocks (a plant publishes its truth every ``log_block_ticks``), so the view
lags the lockstep by at most one block. The fields are named as ``stagecell export`` names them (a tracked output as
the analysis names it, its dots as nested fields: ``/stage/error.X2``, ``/master/error.master.X``).
A value JSON cannot hold (NaN, an infinity) is left out and named under ``nonfinite``, as ``stagecell export``
writes it (:func:`stage_cell.export.sample_object`); a reference that never came leaves its fields out.

Parameters: ``run_metadata`` (the recorder's JSON: ``T_u_s``, ``plants``, ``tracks``), ``move_log_topics``,
``host`` (default ``127.0.0.1``: this machine only), ``port`` (0: any free one), ``rate_hz`` (simulated-time
samples per second per channel, default :data:`DEFAULT_RATE_HZ`, at most :data:`MAX_RATE_HZ`). The node prints
``LIVE ws://HOST:PORT`` (the URL to open in Foxglove) before ``READY live_view``.
"""

from __future__ import annotations

import json
import math
import sys
from collections import deque
from contextlib import ExitStack
from typing import TYPE_CHECKING, Any

from stage_cell import channels
from stage_cell.engine.live_view import LIVE_RATE_HZ as DEFAULT_RATE_HZ
from stage_cell.engine.live_view import MAX_LIVE_RATE_HZ as MAX_RATE_HZ
from stage_cell.nodes.common import announce_ready, declare, fail, spin_until_stopped
from stage_cell.nodes.host import run_node

if TYPE_CHECKING:  # rclpy is imported where it is used (DESIGN.md)
    from rclpy.node import Node

NAME = "live_view"
#: Blocks a subscription queues for the view (best effort: the oldest go when it falls this far behind).
LIVE_QUEUE_DEPTH = 64
#: Truth samples kept while their reference has not arrived (seconds of simulated time); beyond, sent without it.
PENDING_S = 10.0


def decimation_ticks(rate_hz: float, tick_s: float) -> int:
    """Every how many ticks a channel gets a sample: ``round(1 / (rate_hz T_u))``, at least 1."""
    if not (math.isfinite(rate_hz) and 0 < rate_hz <= MAX_RATE_HZ):
        raise ValueError(f"rate_hz: {rate_hz!r} is not in (0, {MAX_RATE_HZ:g}] samples per second")
    return max(1, round(1.0 / (rate_hz * tick_s)))


def decimated(first_tick: int, period_ticks: int, samples: int, step: int) -> range | list[int]:
    """The indices of a block's samples whose tick is a multiple of ``step`` (no loop over the others)."""
    if step % period_ticks:
        return [i for i in range(samples) if (first_tick + i * period_ticks) % step == 0]
    stride = step // period_ticks
    first = next((i for i in range(stride) if (first_tick + i * period_ticks) % step == 0), samples)
    return range(first, samples, stride)


def _schema(title: str, fields: list[str]) -> dict[str, Any]:
    from stage_cell.export import NONFINITE_KEY

    props: dict[str, Any] = {"tick": {"type": "integer", "description": "tick of T_u"},
                             "time_s": {"type": "number", "description": "simulated time tick x T_u [s]"}}
    for name in fields:  # a dot in a name is a nested field, as stagecell export writes it
        node = props
        *parents, leaf = name.split(".")
        for key in parents:
            node = node.setdefault(key, {"type": "object", "properties": {}})["properties"]
        node[leaf] = {"type": "number", "description": "SI units"}
    props[NONFINITE_KEY] = {"type": "object", "description": "fields whose value JSON cannot hold (NaN, infinities)",
                            "additionalProperties": {"type": "string", "enum": ["NaN", "Infinity", "-Infinity"]}}
    return {"title": title, "type": "object", "properties": props, "required": ["tick", "time_s"]}


class PlantView:
    """One plant's channels and the samples waiting for their reference.

    ``emit(topic, tick, values)`` sends one message; the view calls it in tick order per topic.
    """

    def __init__(self, plant: str, layout: dict, tracks: list[dict], step: int, tick_s: float, emit: Any) -> None:
        self.plant = plant
        self.step = step
        self.tick_s = tick_s
        self.emit = emit
        self.outputs = list(layout["outputs"])
        self.inputs = list(layout["inputs"])
        self.tracks = [(t["metric"], t["axis"], t["reference_topic"]) for t in tracks]
        self.references: dict[str, dict[tuple[int, str], float]] = {topic: {} for _, _, topic in self.tracks}
        self.reference_end: dict[str, int] = {topic: 0 for _, _, topic in self.tracks}
        self.pending: deque[tuple[int, list[float], list[float]]] = deque()
        self.max_pending = max(1, round(PENDING_S / (step * tick_s)))
        self.last_tick = -1  # the latest truth tick taken
        self.sent_tick = -1  # the latest tick sent

    def topics(self) -> dict[str, list[str]]:
        """Each channel of this plant and its fields."""
        out = {f"/{self.plant}/outputs": self.outputs, f"/{self.plant}/inputs": self.inputs}
        if self.tracks:
            tracked = [metric for metric, _, _ in self.tracks]
            out[f"/{self.plant}/reference"] = tracked
            out[f"/{self.plant}/error"] = tracked
        return out

    def add_truth(self, msg: Any) -> None:
        names = list(msg.channel_names)
        width = len(names)
        y = [names.index(channels.OUTPUT + n) for n in self.outputs]
        u = [names.index(channels.APPLIED_INPUT + n) for n in self.inputs]
        data = msg.data
        period = int(msg.period_ticks)
        for i in decimated(int(msg.tick), period, int(msg.num_samples), self.step):
            tick = int(msg.tick) + i * period
            if tick <= self.last_tick:
                continue
            self.last_tick = tick
            row = data[i * width:(i + 1) * width]
            self.pending.append((tick, [row[j] for j in y], [row[j] for j in u]))
        self._drain()

    def add_reference(self, topic: str, msg: Any) -> None:
        names = list(msg.channel_names)
        width = len(names)
        values = self.references[topic]
        wanted = {axis for _, axis, t in self.tracks if t == topic}
        columns = {axis: names.index(channels.reference_channels((axis,), 0)[0]) for axis in wanted}
        data = msg.data
        period = int(msg.period_ticks)
        for i in decimated(int(msg.tick), period, int(msg.num_samples), self.step):
            tick = int(msg.tick) + i * period
            if tick > self.sent_tick:
                for axis, j in columns.items():
                    values[(tick, axis)] = data[i * width + j]
        self.reference_end[topic] = max(self.reference_end[topic], int(msg.tick) + int(msg.num_samples) * period)
        self._drain()

    def _drain(self) -> None:
        """Send every pending sample whose references have arrived (or that waited too long)."""
        while self.pending:
            tick, y, u = self.pending[0]
            if len(self.pending) <= self.max_pending and any(end <= tick for end in self.reference_end.values()):
                return
            self.pending.popleft()
            self.sent_tick = tick
            self.emit(f"/{self.plant}/outputs", tick, dict(zip(self.outputs, y, strict=True)))
            self.emit(f"/{self.plant}/inputs", tick, dict(zip(self.inputs, u, strict=True)))
            if not self.tracks:
                continue
            reference, error = {}, {}
            for metric, axis, topic in self.tracks:
                r = self.references[topic].pop((tick, axis), None)
                if r is not None:
                    reference[metric] = r
                    error[metric] = r - y[self.outputs.index(axis)]
            self.emit(f"/{self.plant}/reference", tick, reference)
            self.emit(f"/{self.plant}/error", tick, error)
            for values in self.references.values():  # what a stop or an overlap left behind
                for key in [k for k in values if k[0] < tick]:
                    del values[key]


def _run(node: Node, stack: ExitStack) -> int:  # noqa: C901 - the channels, the subscriptions, the server
    import foxglove
    from foxglove import Capability
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from stage_interfaces.msg import MoveRecord, SampleBlock

    from stage_cell.export import sample_object

    metadata = json.loads(declare(node, "run_metadata", "{}"))
    if not metadata.get("plants"):
        return fail(NAME, "parameter run_metadata has no plants (the launcher passes the recorder's)")
    tick_s = float(metadata["T_u_s"])
    try:
        step = decimation_ticks(float(declare(node, "rate_hz", DEFAULT_RATE_HZ)), tick_s)
    except ValueError as exc:
        return fail(NAME, str(exc))
    host = declare(node, "host", "127.0.0.1")
    port = int(declare(node, "port", 0))
    move_logs = [t for t in declare(node, "move_log_topics", [""]) if t]

    server = foxglove.start_server(name=f"stage cell {metadata.get('scenario', '')}".strip(), host=host, port=port,
                                   capabilities=[Capability.Time])
    stack.callback(server.stop)
    foxglove_channels: dict[str, Any] = {}
    latest_ns = [0]

    def emit(topic: str, tick: int, values: dict[str, float]) -> None:
        stamp = round(tick * tick_s * 1e9)
        names = list(values)
        foxglove_channels[topic].log(sample_object(tick, tick * tick_s, names, [tuple(n.split(".")) for n in names],
                                                   list(values.values())), log_time=stamp)
        if stamp > latest_ns[0]:
            latest_ns[0] = stamp
            server.broadcast_time(stamp)

    views: dict[str, PlantView] = {}
    by_truth: dict[str, PlantView] = {}
    by_reference: dict[str, list[PlantView]] = {}
    for plant, layout in metadata["plants"].items():
        tracks = [t for t in metadata.get("tracks", []) if t["plant"] == plant]
        view = views[plant] = PlantView(plant, layout, tracks, step, tick_s, emit)
        by_truth[layout["truth_topic"]] = view
        for _, _, topic in view.tracks:
            if view not in by_reference.setdefault(topic, []):
                by_reference[topic].append(view)
        for topic, fields in view.topics().items():
            schema = foxglove.Schema(name=f"stage_cell.live.{topic.rsplit('/', 1)[1]}", encoding="jsonschema",
                                     data=json.dumps(_schema(topic, fields)).encode())
            foxglove_channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="json")
    move_fields = ["move_id", "source", "axes", "targets", "duration_s", "start_tick", "end_tick", "start_s",
                   "end_s"]
    foxglove_channels["/moves"] = foxglove.Channel("/moves", message_encoding="json", schema=foxglove.Schema(
        name="stage_cell.live.move", encoding="jsonschema",
        data=json.dumps({"title": "an accepted move", "type": "object",
                         "properties": {f: {} for f in move_fields}}).encode()))

    def on_move(msg: MoveRecord) -> None:
        start, end = int(msg.start_tick), int(msg.end_tick)
        foxglove_channels["/moves"].log({
            "move_id": msg.move_id, "source": msg.source, "axes": list(msg.axes),
            "targets": list(msg.targets), "duration_s": msg.duration_s,
            "start_tick": start, "end_tick": end, "start_s": start * tick_s, "end_s": end * tick_s,
        }, log_time=round(start * tick_s * 1e9))

    # best effort: a reliable reader that falls behind would hold the cell's writers (keep-all) back; a view that
    # falls behind loses blocks instead (their ticks are simply not shown), and the lockstep never waits for it
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=LIVE_QUEUE_DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT,
                     durability=DurabilityPolicy.VOLATILE)
    for topic, view in by_truth.items():
        node.create_subscription(SampleBlock, topic, view.add_truth, qos)
    for topic, readers in by_reference.items():
        node.create_subscription(SampleBlock, topic,
                                 lambda msg, t=topic, r=readers: [v.add_reference(t, msg) for v in r], qos)
    for topic in move_logs:
        node.create_subscription(MoveRecord, topic, on_move, qos)
    shown = "localhost" if host in ("127.0.0.1", "::1") else host
    print(f"LIVE ws://{shown}:{server.port} ({len(foxglove_channels)} channels, every {step} ticks = "
          f"{1.0 / (step * tick_s):g} Hz of simulated time)", flush=True)
    announce_ready(node.get_name())
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spin_until_stopped(node, executor, poll_s=0.2)
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, _run, argv)


if __name__ == "__main__":
    sys.exit(main())
