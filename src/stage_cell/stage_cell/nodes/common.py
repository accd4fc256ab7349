"""What every node of the cell shares: parameters, QoS, SampleBlock packing, lean waiting.

The nodes are thin: each builds its block from the scenario file with
:mod:`stage_cell.scenario` (exactly as the offline engine does) and moves
SampleBlocks between topics. The hot loops (plant, feedforward, feedback) wait
on rclpy's low-level WaitSet and take messages straight from the subscription
handle instead of spinning an executor: half the cost per round trip
(DESIGN.md, "Building on pip-installed ROS 2").
"""

from __future__ import annotations

import math
import sys
import time
from array import array
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from stage_cell import channels

if TYPE_CHECKING:  # rclpy and the rosidl types are imported where they are used (DESIGN.md)
    from rclpy.executors import Executor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    from rclpy.subscription import Subscription
    from stage_interfaces.msg import SampleBlock

    from stage_cell.kinds.base import BlockSpec
    from stage_cell.scenario import Scenario


class NodeFailure(RuntimeError):
    """A fatal condition of a node (timeout, protocol violation); the message names what and where."""


def reliable_qos() -> QoSProfile:
    """Data topics: reliable, keep all (a consumer never loses a sample of the lockstep)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE, depth=1000,
    )


def stamp_ns(tick: int, tick_s: Fraction) -> int:
    """``tick * T_u`` in integer nanoseconds, rounded half to even (as ``round(Fraction)``), in integers."""
    quotient, remainder = divmod(tick * tick_s.numerator * 1_000_000_000, tick_s.denominator)
    twice = 2 * remainder
    if twice > tick_s.denominator or (twice == tick_s.denominator and quotient % 2):
        quotient += 1
    return quotient


def progress_qos(depth: int) -> QoSProfile:
    """A plant's progress topic (:class:`LeadBound`): reliable, keep-last ``depth``. The latest tick is all a
    plant reads (depth 1: one that never waits never takes, and an hour-long session must not queue its
    messages); its publisher keeps 100 for the recorder, which takes every one (keep-all, reliable_qos)."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)


def stamp_of(tick: int, tick_s: Fraction) -> tuple[int, int]:
    """``tick * T_u`` as (sec, nanosec), exactly (rounded to the nanosecond)."""
    return divmod(stamp_ns(tick, tick_s), 1_000_000_000)


def make_block(
    tick: int, period_ticks: int, channels: Sequence[str], rows: Sequence[Sequence[float]] | np.ndarray,
    tick_s: Fraction, frame_id: str = "stage",
) -> SampleBlock:
    """A SampleBlock of ``rows`` (one row per sample, one column per channel)."""
    from stage_interfaces.msg import SampleBlock

    msg = SampleBlock()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_of(tick, tick_s)
    msg.tick = int(tick)
    msg.period_ticks = int(period_ticks)
    msg.base_period_s = float(tick_s)
    msg.channel_names = list(channels)
    # data as an array('d'): the field's setter takes one as it is, and checks a list element by element in
    # Python (25 us for a log block of 64 samples x 12 channels, against 3)
    if isinstance(rows, np.ndarray):
        msg.num_samples = int(rows.shape[0])
        msg.data = array("d", np.ascontiguousarray(rows, dtype=float).tobytes())
    else:
        msg.num_samples = len(rows)
        msg.data = array("d", [float(v) for row in rows for v in row])
    return msg


class BlockWriter:
    """One reusable SampleBlock with a fixed channel layout, for the lockstep's hot path.

    Building a message field by field costs about 10 us in rclpy (every setter checks
    its value); refilling one costs about 1 us: ``data`` takes an ``array('d')`` as it
    is. ``publish`` copies the message, so reusing it afterwards is safe. The result
    is the message :func:`make_block` builds.
    """

    def __init__(self, channels: Sequence[str], period_ticks: int, tick_s: Fraction, frame_id: str = "stage") -> None:
        from stage_interfaces.msg import SampleBlock

        self.tick_s = tick_s
        self.width = len(channels)
        self.msg = SampleBlock()
        self.msg.header.frame_id = frame_id
        self.msg.period_ticks = int(period_ticks)
        self.msg.base_period_s = float(tick_s)
        self.msg.channel_names = list(channels)

    def block(self, tick: int, values: Sequence[float]) -> SampleBlock:
        """The message for samples from ``tick`` on; ``values`` is sample-major, a multiple of the width."""
        msg = self.msg
        msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_of(tick, self.tick_s)
        msg.tick = tick
        msg.num_samples = len(values) // self.width
        msg.data = array("d", values)
        return msg


def block_rows(msg: SampleBlock, width: int) -> list[list[float]]:
    """The rows of a SampleBlock as lists of floats (checks the size)."""
    data = msg.data.tolist() if hasattr(msg.data, "tolist") else list(msg.data)
    if len(data) != msg.num_samples * width:
        raise NodeFailure(
            f"SampleBlock at tick {msg.tick} has {len(data)} values for {msg.num_samples} samples x {width} channels"
        )
    return [data[j * width:(j + 1) * width] for j in range(msg.num_samples)]


def block_array(msg: SampleBlock, width: int) -> np.ndarray:
    data = np.asarray(msg.data, dtype=float)
    if data.size != msg.num_samples * width:
        raise NodeFailure(
            f"SampleBlock at tick {msg.tick} has {data.size} values for {msg.num_samples} samples x {width} channels"
        )
    return data.reshape(msg.num_samples, width)


@dataclass(frozen=True)
class Wait:
    """What a node body yields when it cannot go on (the node host's protocol, :mod:`stage_cell.nodes.host`).

    ``receiver``: the subscriptions whose data would let it go on (``None``: only time will);
    ``deadline``: ``time.monotonic()`` by which it wants to be resumed anyway (``None``: never).
    A resumed body checks again what it waits for (the host resumes every waiting body after
    any progress of another), so a body never relies on being resumed for one reason only.
    """

    receiver: LeanReceiver | None
    deadline: float | None


#: Yielded once by a body whose work is callbacks (services, actions, timers): the host adds its node to
#: the process's executor and never resumes the body (it is closed when the process stops).
SPIN_CALLBACKS = "spin-callbacks"

#: What a node body is: a generator of :class:`Wait` (or :data:`SPIN_CALLBACKS`) returning its exit code.
Body = Generator[Any, None, int]


class LeanReceiver:
    """Takes messages from one or more subscriptions without an executor.

    ``take(sub)`` returns the next message of ``sub`` or ``None`` (and counts what it took: the
    node host's measure of progress); ``until(deadline)`` is what a body yields to wait for any
    of them. The host waits on the subscriptions of every receiver of its process at once.
    """

    def __init__(self, node: Node, subscriptions: Sequence[Subscription]) -> None:
        self.node = node
        self.subscriptions = list(subscriptions)
        self.taken = 0
        # in a composed process with intra-process delivery, each subscription's queue on the bus
        # (stage_cell.nodes.intra_process): what the process's own publishers hand over comes first
        bus = getattr(node, "intra_process", None)
        self._local = {id(s): bus.add_reader(s) for s in self.subscriptions} if bus is not None else {}

    def take(self, subscription: Subscription) -> Any:
        reader = self._local.get(id(subscription)) if self._local else None
        if reader is not None and reader.queue and reader.topic.through_dds:
            self.taken += 1  # leftovers from before its publisher went over to DDS come first
            return reader.queue.popleft()
        taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        if taken is None:
            if reader is not None and reader.queue:  # on the bus, DDS holds only what others publish
                self.taken += 1
                return reader.queue.popleft()
            return None
        self.taken += 1
        return taken[0]

    def until(self, deadline: float | None) -> Wait:
        """The :class:`Wait` for data on these subscriptions, or ``deadline`` (monotonic seconds)."""
        return Wait(self, deadline)

    def receive(self, subscription: Subscription, timeout_s: float, what: str,
                progress: Subscription | None = None) -> Generator[Wait, None, Any]:
        """The next message of ``subscription`` (``yield from``), waiting at most ``timeout_s``; NodeFailure naming
        ``what``.

        ``progress`` (one of this receiver's subscriptions, a plant's clock): each message on it starts the
        ``timeout_s`` again, for a stream that runs ahead of the lockstep and so waits as long as the lockstep
        moves (a preview chain, :mod:`stage_cell.nodes.ptc_feedforward`).
        """
        deadline = time.monotonic() + timeout_s
        while True:
            msg = self.take(subscription)
            if msg is not None:
                return msg
            if progress is not None and self.take(progress) is not None:
                while self.take(progress) is not None:
                    pass
                deadline = time.monotonic() + timeout_s
            if time.monotonic() >= deadline:
                raise NodeFailure(f"timeout after {timeout_s:g} s waiting for {what}")
            yield Wait(self, deadline)

    def receive_blocking(self, subscription: Subscription, timeout_s: float, what: str) -> Any:
        """:meth:`receive` outside a host (the round-trip benchmark): waits on its own WaitSet."""
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

        wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, self.node.context.handle)
        deadline = time.monotonic() + timeout_s
        while (msg := self.take(subscription)) is None:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise NodeFailure(f"timeout after {timeout_s:g} s waiting for {what}")
            wait_set.clear_entities()
            wait_set.add_subscription(subscription.handle)
            wait_set.wait(int(remaining * 1e9))
        return msg


def idle(receiver: LeanReceiver, drain: Callable[[], object] = lambda: None) -> Body:
    """After its last tick a lockstep node stays up until it is stopped, taking what still comes (``drain``).

    A node that exited would count as a failure to the launcher, and the reliable topics deliver what
    it published last while it is up (docs/ros_cell.md, "End of a run").
    """
    while True:
        yield Wait(receiver, time.monotonic() + 1.0)
        drain()
        for subscription in receiver.subscriptions:
            while receiver.take(subscription) is not None:
                pass


def sleep_until(deadline: float) -> Generator[Wait, None, None]:
    """Wait (``yield from``) until ``time.monotonic()`` reaches ``deadline`` (the plant's pacing)."""
    while time.monotonic() < deadline:
        yield Wait(None, deadline)


def wait_for_subscribers(node: Node, publishers: Sequence[tuple], timeout_s: float) -> Generator[Wait, None, None]:
    """Wait (``yield from``) until each ``(publisher, count)`` has at least ``count`` matched subscriptions.

    Reliable topics do not replay to late joiners: publishing before a consumer
    has matched would lose the first samples, so every producer waits here.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        if not node.context.ok():  # a SIGINT/SIGTERM shut the context down: a stop, not a timeout
            raise KeyboardInterrupt
        missing = [
            (p.topic_name, c, p.get_subscription_count()) for p, c in publishers if p.get_subscription_count() < c
        ]
        if not missing:
            return
        if time.monotonic() > deadline:
            names = ", ".join(f"{t} ({have}/{want})" for t, want, have in missing)
            raise NodeFailure(f"timeout after {timeout_s:g} s waiting for subscribers on {names}")
        yield Wait(None, time.monotonic() + 0.01)


def run_blocking(waits: Generator[Wait, None, Any], poll_s: float = 0.001) -> Any:
    """Drive a generator of :class:`Wait` outside a host (a benchmark's set-up), polling every ``poll_s``."""
    try:
        while True:
            wait = next(waits)
            pause = poll_s if wait.receiver is not None or wait.deadline is None else wait.deadline - time.monotonic()
            time.sleep(max(0.0, min(pause, 0.05)))
    except StopIteration as stop:
        return stop.value


def spin_until_stopped(
    node: Node, executor: Executor, stop_requested: Callable[[], bool] = lambda: False, poll_s: float = 0.25
) -> None:
    """Run ``executor``'s callbacks until SIGINT/SIGTERM shuts the context down or ``stop_requested()``.

    Not ``executor.spin()``: rclpy 7.1 can lose the wake-up of a signal that arrives while an
    executor registers its signal guard condition (the handler triggers the registered guards,
    then shuts the context down; a guard registered in between is never triggered and the
    executor's infinite wait never returns). Measured: 1 in 60-80 SIGTERMs sent just after
    ``READY`` to a node that called ``rclpy.spin`` hung until SIGKILL. Waiting at most
    ``poll_s`` per round bounds a lost wake-up to one round.
    """
    while node.context.ok() and not stop_requested():
        executor.spin_once(timeout_sec=poll_s)


def declare(node: Node, name: str, default: Any) -> Any:
    """Declare a parameter and return its value."""
    return node.declare_parameter(name, default).value


def cell_scenario(node: Node) -> Scenario:
    """The scenario of parameter ``scenario_file``, without building its designs (the launcher checked it).

    The nodes of a composed process share one scenario object per file (the host's ``node.scenarios``):
    its graph, schedule and stream layouts are derived once per process; each node still builds its own
    block (:meth:`~stage_cell.scenario.Scenario.build` makes a fresh one).
    """
    from stage_cell.scenario import load_scenario

    path = declare(node, "scenario_file", "")
    shared = getattr(node, "scenarios", None)
    if shared is not None and path in shared:
        return shared[path]
    scenario = load_scenario(path, validate=False)
    if shared is not None:
        shared[path] = scenario
    return scenario


def load_block(node: Node, module: str) -> tuple[Scenario, BlockSpec]:
    """The scenario (parameter ``scenario_file``) and this node's block (parameter ``block``).

    ``module`` is the node module running the block; the block's kind must name it as its node
    (:attr:`~stage_cell.kinds.base.BlockKind.node_module`), so one node module serves every kind that
    registers it and never names one. ``block`` may be left out when the scenario has one block run
    by ``module``. The scenario is loaded without building its designs (the launcher checked the
    whole graph already).
    """
    from stage_cell.kinds import kind_of

    scenario = cell_scenario(node)
    names = [spec.name for spec in scenario.blocks.values() if kind_of(spec.kind).node_module == module]
    name = declare(node, "block", names[0] if len(names) == 1 else "")
    if name not in names:
        raise NodeFailure(f"parameter block: {name!r} is not a block run by {module}; they are {names}")
    return scenario, scenario.blocks[name]


class StopWatch:
    """A plant's side of the stop protocol (:mod:`stage_cell.launch.stop_tick`): after each log block it looks
    for a request; asked, it holds at a tick and waits for the stop tick, which becomes its run's end.

    ``folder``: the ``stop_dir`` parameter (empty: no launcher asks, nothing to look for).
    """

    def __init__(self, folder: str) -> None:
        from stage_cell.launch.stop_tick import StopFolder

        self.folder = StopFolder(Path(folder)) if folder else None
        self.by = ""  # who asked, once stopped by the protocol
        self.tick: int | None = None  # the stop tick, once decided

    def requested(self) -> bool:
        """Whether a stop is asked for and not yet decided for this plant (a ``stat``)."""
        return self.folder is not None and self.tick is None and self.folder.requested()

    def hold(self, plants: Sequence[tuple[str, int]], tick: int) -> Generator[Wait, None, int]:
        """Hold ``plants`` (name, step in ticks) at ``tick`` until the stop tick is decided (``yield from``); returns
        it. Every tick below ``tick`` is simulated. A SIGTERM while holding (the launcher gave up) ends the body as
        any stop does."""
        assert self.folder is not None
        for name, step in plants:
            self.folder.hold(name, tick, step)
        while (decided := self.folder.decision()) is None:
            yield Wait(None, time.monotonic() + 0.005)
        self.tick, self.by = decided
        if self.tick < tick:
            raise NodeFailure(f"the stop tick {self.tick} is before tick {tick}, where {plants[0][0]} holds")
        return self.tick


class LeadBound:
    """A plant runs at most ``max_lead_ticks`` ahead of the slowest other plant of its cell (issue 26).

    The others are the plants that step apart from it (in another process, or another lockstep of its
    process). Each says how far it has simulated on its progress topic (:meth:`Scenario.progress_topic
    <stage_cell.scenario.Scenario.progress_topic>`, ``sensor_msgs/TimeReference``: ``header.stamp`` the tick's
    simulated time, ``time_ref`` the wall clock then, ``source`` the topic; recorded, so the lead can be read
    from the bag) every quarter of the bound and before it waits, never ahead of what it simulated; a plant that
    steps to ``k`` only while ``k <= slowest heard + max_lead_ticks`` is never more than ``max_lead_ticks`` ahead
    of any of them, and
    whatever the lead fills (a stream's samples, the messages queued for a slower reader) stays bounded. A plant
    that has to wait says where it is first, so two plants never wait for each other. Without other plants
    (``others`` empty) it publishes nothing and costs a comparison per step.
    """

    def __init__(self, nodes: Sequence[tuple[Node, str]], others: Sequence[str], tick_s: Fraction,
                 max_lead_ticks: int) -> None:
        from sensor_msgs.msg import TimeReference

        self.topics = list(others)
        self.max_lead = int(max_lead_ticks)
        self._tick_s = Fraction(tick_s)
        self._tick_ns = self._tick_s * 1_000_000_000
        self._subs = [nodes[0][0].create_subscription(TimeReference, topic, lambda _m: None, progress_qos(1))
                      for topic in self.topics]
        # this plant's (or lockstep's) own progress topics, for the others (none to publish if there are none)
        self._pubs = [(node.create_publisher(TimeReference, topic, progress_qos(100)), topic)
                      for node, topic in nodes] if self.topics else []
        self._msg = TimeReference()
        self.receiver = LeanReceiver(nodes[0][0], self._subs) if self._subs else None
        self.latest = [0] * len(self.topics)  # what each has said (every plant starts at tick 0)
        self.heard = [False] * len(self.topics)
        self.limit = None if not self.topics else self.max_lead  # the furthest tick this plant may step to
        self._said = 0
        self._every = max(1, self.max_lead // 4)
        self.waits = 0  # how often, and how long (wall s), the plant waited for the others
        self.wait_s = 0.0

    def allows(self, tick: int) -> bool:
        """Whether the plant may step to ``tick`` (the fast path: one comparison)."""
        return self.limit is None or tick <= self.limit

    def advanced(self, tick: int) -> None:
        """The plant reached ``tick``: said every quarter of the bound (one comparison otherwise)."""
        if self._pubs and tick - self._said >= self._every:
            self.say(tick)

    def say(self, tick: int) -> None:
        self._said = tick
        msg = self._msg
        msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_of(tick, self._tick_s)
        msg.time_ref.sec, msg.time_ref.nanosec = divmod(time.time_ns(), 1_000_000_000)
        for publisher, topic in self._pubs:
            msg.source = topic
            publisher.publish(msg)

    def _update(self) -> None:
        assert self.receiver is not None
        for i, sub in enumerate(self._subs):
            while (msg := self.receiver.take(sub)) is not None:
                stamp = msg.header.stamp
                tick = round((stamp.sec * 1_000_000_000 + stamp.nanosec) / self._tick_ns)
                self.latest[i], self.heard[i] = max(self.latest[i], tick), True
        self.limit = min(self.latest) + self.max_lead

    def wait(self, tick: int, at: int, timeout_s: float, startup_timeout_s: float,
             stop: StopWatch) -> Generator[Wait, None, None]:
        """Wait (``yield from``) until the plant, at tick ``at`` (said first), may step to ``tick``; NodeFailure
        naming the slowest plant's progress topic after the timeout (the startup timeout while that plant has said
        nothing).

        A stop asked for (``stop``) ends the wait: the plant then runs on to its next log block and holds there,
        while the plant it waits for may be holding already (the lead is then at most a log block more).
        """
        self._update()
        if self.allows(tick) or stop.requested():
            return
        assert self.receiver is not None
        self.say(at)
        self.waits += 1
        began = time.monotonic()
        try:
            yield from self._wait(tick, at, timeout_s, startup_timeout_s, stop)
        finally:
            self.wait_s += time.monotonic() - began

    def _wait(self, tick: int, at: int, timeout_s: float, startup_timeout_s: float,
              stop: StopWatch) -> Generator[Wait, None, None]:
        assert self.receiver is not None
        slowest = min(range(len(self.topics)), key=self.latest.__getitem__)
        limit = timeout_s if self.heard[slowest] else startup_timeout_s
        deadline = time.monotonic() + limit
        while True:
            yield self.receiver.until(min(deadline, time.monotonic() + 0.05))  # the stop is a file: look for it
            self._update()
            if self.allows(tick) or stop.requested():
                return
            slowest = min(range(len(self.topics)), key=self.latest.__getitem__)
            if time.monotonic() >= deadline:
                raise NodeFailure(
                    f"timeout after {limit:g} s waiting for {self.topics[slowest]} to reach tick "
                    f"{tick - self.max_lead} (this plant at tick {at}, at most max_lead_ticks={self.max_lead} "
                    f"ahead of the slowest plant)")


class PlantClock:
    """A plant's ``/clock`` (and its own clock topic): every ``clock_ticks`` of simulated time, at most every
    ``min_wall_s`` of wall time, and the tick held back by that limit before the plant waits for anything.

    ``/clock`` wakes every node with an executor, so a cell far faster than real time would flood them (a
    master-slave pair at 4 x real time: 370 a second, 36 % of its process's core in callbacks); a preview
    chain paces itself by this clock, so the last tick must go out before the lockstep waits for its chunks.
    """

    def __init__(self, node: Node, topics: Sequence[str], tick_s: Fraction, clock_ticks: int,
                 min_wall_s: float) -> None:
        from rosgraph_msgs.msg import Clock

        self._publishers = [node.create_publisher(Clock, topic, 10) for topic in topics]
        self._msg = Clock()
        self.tick_s = tick_s
        self.clock_ticks = clock_ticks
        self.min_wall_s = min_wall_s
        self.pending = -1  # a tick held back by the wall-time limit, or -1
        self._wall = 0.0  # when the last clock went out (monotonic s)

    def publish(self, tick: int) -> None:
        """``tick`` now (the start, the end)."""
        self.pending, self._wall = -1, time.monotonic()
        self._msg.clock.sec, self._msg.clock.nanosec = stamp_of(tick, self.tick_s)
        for publisher in self._publishers:
            publisher.publish(self._msg)

    def advanced(self, tick: int, step: int) -> None:
        """The plant reached ``tick`` by a step of ``step`` ticks: a clock tick goes out, or is held back."""
        if tick % self.clock_ticks < step:
            if time.monotonic() - self._wall >= self.min_wall_s:
                self.publish(tick)
            else:
                self.pending = tick

    def before_wait(self) -> None:
        """The held-back tick, if any, before the plant (or its lockstep) waits."""
        if self.pending >= 0:
            self.publish(self.pending)


@dataclass
class NodePorts:
    """A node's declared ports, opened: a publisher per output topic and a subscription per input edge."""

    publishers: dict[str, list[tuple[str, Any]]]  # output port -> (topic, publisher), a plant's measurement per period
    edges: list[Any]  # the input edges (stage_cell.schedule.Edge), in declared order
    subscriptions: list[Any]  # one per edge, in the same order

    def publisher(self, port: str) -> Any:
        """The publisher of output ``port`` (one topic)."""
        ((_, publisher),) = self.publishers[port]
        return publisher

    def topic(self, port: str) -> str:
        """The topic of output ``port`` (one topic)."""
        ((topic, _),) = self.publishers[port]
        return topic

    def edge(self, port: str) -> Any:
        """The edge into input ``port`` (KeyError if the node has no such input)."""
        for edge in self.edges:
            if edge.input == port:
                return edge
        raise KeyError(port)

    def subscription(self, port: str) -> Any:
        """The subscription of input ``port``."""
        return self.subscriptions[self.edges.index(self.edge(port))]

    def subscription_from(self, writer: str) -> Any:
        """The subscription of the input that ``writer`` feeds (a plant's input from each controller)."""
        return next(s for e, s in zip(self.edges, self.subscriptions, strict=True) if e.writer == writer)


def open_ports(node: Node, scenario: Scenario, source: str) -> NodePorts:
    """Open the declared ports of ``source`` (a block, or ``plant:<name>``) on ``node``: one ``SampleBlock``
    publisher per output port on the schedule's topic (a plant's measurement: one per reader period,
    :meth:`~stage_cell.schedule.Schedule.measurement_periods`) and one subscription per input edge, every one
    reliable and keep-all (:func:`reliable_qos`). The node bodies and the lockstep group open their ports here,
    so a kind's declared ports are its node's topics in every layout."""
    from stage_interfaces.msg import SampleBlock

    from stage_cell.kinds.base import PLANT_SOURCE

    schedule = scenario.schedule
    qos = reliable_qos()
    plant = source[len(PLANT_SOURCE):] if source.startswith(PLANT_SOURCE) else ""
    publishers: dict[str, list[tuple[str, Any]]] = {}
    for port in schedule.ports[source].outputs:
        if plant and port.name == channels.PORT_MEASUREMENT:
            periods = sorted(schedule.measurement_periods(plant))
            topics = [scenario.measurement_topic(plant, period) for period in periods]
        else:
            topics = [schedule.topic(source, port.name)]
        publishers[port.name] = [(topic, node.create_publisher(SampleBlock, topic, qos)) for topic in topics]
    edges = list(schedule.inputs_of(source))
    subscriptions = [node.create_subscription(SampleBlock, edge.topic, lambda _m: None, qos) for edge in edges]
    return NodePorts(publishers, edges, subscriptions)


def announce_ready(name: str) -> None:
    """The line the launcher waits for: ``READY <node name>`` (the name after remapping)."""
    print(f"READY {name}", flush=True)


def exit_code(context: Any, exc: BaseException) -> int:
    """What a node's end means: a SIGINT/SIGTERM (``KeyboardInterrupt``, or any error raised because the signal
    shut the context down mid-call) is a stop, 0; anything else is a failure, 1."""
    if isinstance(exc, KeyboardInterrupt | GeneratorExit):
        return 0
    if not isinstance(exc, NodeFailure) and not context.ok():
        return 0
    return 1


def fail(node_name: str, message: str) -> int:
    print(f"ERROR {node_name}: {message}", file=sys.stderr, flush=True)
    return 1


def finite(values: Sequence[float]) -> bool:
    return all(math.isfinite(v) for v in values)
