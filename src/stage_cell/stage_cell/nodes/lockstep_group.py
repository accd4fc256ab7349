"""The lockstep nodes of a composed process, stepped together in memory: one body for a plant's whole tick.

In a composed process (``single``, ``per-plant``) the nodes of a lockstep (a plant, the controllers
that answer its measurement, the streams made from its signals: :attr:`stage_cell.schedule.Schedule.ticks`)
need not hand each sample to the next through a message: they are in one thread, in schedule order.
The host (:mod:`stage_cell.nodes.host`) then runs them as one body, this module's :func:`body`, which
executes the schedule's tick with the offline engine's own classes (:mod:`stage_cell.engine.lockstep`):
measure, the controllers due answer, the streams, advance. So the two engines share one implementation of
the lockstep, and the samples are the offline engine's by construction (``test_cell_equivalence``
compares them bit for bit). rclcpp's intra-process manager is the model of what goes where:

- Each node stays its own ROS 2 node: its name, namespace, parameters, and every publisher and
  subscription of its declared ports, on the topics the schedule gives them, so the ROS graph, the
  matched counts and the recorder see what they see with one process per node.
- A sample whose readers are all in the group is handed over in memory. Its topic still carries it to
  anyone else: the recorded streams (a synchronizer's, a streamed feedforward) go out in blocks, as the
  plant's truth always has (a ``SampleBlock`` holds any number of samples), and a topic nobody records
  (a measurement, an input) goes out sample by sample from the moment someone outside subscribes to it
  (checked at each log block).
- What comes from outside the group (a preview chain's feedforward chunks, ahead of the plant) is taken
  from the subscriptions, with the checks and the timeouts of the node bodies. A message on a topic
  the group hands over in memory can only come from outside the cell (a rogue publisher); it meets the
  node bodies' checks: a sample for a future tick is an error of the node that reads it.
- A failure is the failure of the node whose block raised (its ``ERROR`` line in its own log, the host's
  ``FAILED <label>``); every node prints its ``READY`` and ``DONE`` lines in its own log.

The launcher groups a connected set of lockstep nodes only when all of them share the process
(:func:`stage_cell.engine.ros.compose`); a lockstep split over processes (``per-plant`` of a
master-slave pair) runs the node bodies, which wait for each other's messages.
"""

from __future__ import annotations

import math
import sys
import time
import traceback
from collections import deque
from collections.abc import Generator
from contextlib import ExitStack
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from stage_cell import channels
from stage_cell.kinds.base import PLANT_SOURCE
from stage_cell.nodes.common import (
    BlockWriter,
    Body,
    LeadBound,
    LeanReceiver,
    NodeFailure,
    PlantClock,
    StopWatch,
    Wait,
    block_array,
    cell_scenario,
    declare,
    exit_code,
    idle,
    load_block,
    make_block,
    open_ports,
    sleep_until,
    wait_for_subscribers,
)
from stage_cell.schedule import plant_source

if TYPE_CHECKING:
    from rclpy.node import Node
    from rclpy.publisher import Publisher
    from rclpy.subscription import Subscription

PLANT_MODULE = "stage_cell.nodes.plant_simulator"
#: The node modules whose nodes a group can hold: the plant and the lockstep roles (controller, stream).
GROUP_MODULES = (PLANT_MODULE, "stage_cell.nodes.feedback", "stage_cell.nodes.synchronizer",
                 "stage_cell.nodes.ptc_feedforward")


class MemberFailure(Exception):
    """A node of a group failed: its ``ERROR`` line is in its log; the host names ``label``."""

    def __init__(self, label: str, message: str) -> None:
        super().__init__(message)
        self.label = label


@dataclass
class Member:
    """One node of the group: its launcher label, node, log and node module."""

    label: str
    node: Node
    out: TextIO
    module: str
    name: str = ""  # its plant or block in the scenario
    role: str = ""  # plant, controller or stream
    objects: list[Any] = field(default_factory=list)  # its block(s): a failure in them is its failure

    def say(self, line: str) -> None:
        print(line, file=self.out, flush=True)


class Tap:
    """A topic the group writes: to its in-group readers in memory, and to DDS for everyone else.

    ``batched``: a recorded stream, published in blocks at each flush; else published sample by sample
    while someone outside the group subscribes (``publishing``, checked at each flush).
    """

    def __init__(self, publisher: Publisher, internal: int, batched: bool) -> None:
        self.publisher = publisher
        self.internal = internal  # subscriptions of the group's own nodes
        self.batched = batched
        self.publishing = batched

    def check(self) -> None:
        if not self.batched:
            self.publishing = self.publisher.get_subscription_count() > self.internal


class SubscribedChain:
    """A preview chain's feedforward stream as the group takes it: chunks from outside, to every consumer.

    Each consumer node has its own subscription (the ROS graph of its ports); the first one's message
    is used and the others' copies are taken and dropped. The chunks stay until :meth:`trim` for the
    synchronizers that read the master's feedforward rows (:meth:`rows`).
    """

    def __init__(self, topic: str, layout: tuple[str, ...], receiver: LeanReceiver,
                 subscriptions: list[Subscription], consumers: list[Any], readers: list[Member]) -> None:
        self.topic = topic
        self.layout = layout
        self.receiver = receiver
        self.subscriptions = subscriptions
        self.consumers = consumers
        self.readers = readers
        self.end = 0
        self._chunks: deque[tuple[int, np.ndarray]] = deque()
        self._joined: np.ndarray | None = None  # the chunks held, joined (until the next take or trim)

    def take(self) -> bool:
        """Take the next chunk if it is there (False if not)."""
        from stage_cell.blocks.feedback import StreamError

        msg = self.receiver.take(self.subscriptions[0])
        if msg is None:
            return False
        for other in self.subscriptions[1:]:
            while self.receiver.take(other) is not None:
                pass
        if tuple(msg.channel_names) != self.layout:
            raise _Failed(self.readers[0], f"{self.topic}: channels {list(msg.channel_names)}, "
                                         f"expected {list(self.layout)}")
        rows = block_array(msg, len(self.layout))
        for consumer, reader in zip(self.consumers, self.readers, strict=True):
            try:
                consumer.add_feedforward(msg.tick, rows)
            except StreamError as exc:
                raise _Failed(reader, f"{self.topic}: {exc}") from None
        self._chunks.append((msg.tick, rows))
        self._joined = None
        self.end = msg.tick + msg.num_samples
        return True

    def rows(self, ticks: list[int]) -> np.ndarray:
        """The rows of ``ticks`` (held: :meth:`take` came past them)."""
        if self._joined is None:
            self._joined = np.vstack([rows for _, rows in self._chunks])
        first = self._chunks[0][0]
        return self._joined[[t - first for t in ticks]]

    def trim(self, below: int) -> None:
        """Drop the chunks that end at or before tick ``below``."""
        while len(self._chunks) > 1 and self._chunks[0][0] + self._chunks[0][1].shape[0] <= below:
            self._chunks.popleft()
            self._joined = None


class _Failed(Exception):
    """An error already attributed to a member (its node's check failed)."""

    def __init__(self, member: Member, message: str) -> None:
        super().__init__(message)
        self.member = member


def _owner(exc: BaseException, members: list[Member]) -> Member:
    """The member whose block raised ``exc`` (a ``self`` in the traceback), else the first (the plant)."""
    owners = {id(o): m for m in members for o in m.objects}
    for frame, _ in reversed(list(traceback.walk_tb(exc.__traceback__))):
        member = owners.get(id(frame.f_locals.get("self")))
        if member is not None:
            return member
    return members[0]


def body(members: list[Member], stack: ExitStack) -> Body:
    """The group's life: its nodes' ports, the lockstep to the run's end, then idle until stopped."""
    context = members[0].node.context
    try:
        return (yield from _run(members, stack))
    except (KeyboardInterrupt, GeneratorExit):
        raise
    except BaseException as exc:
        if not isinstance(exc, _Failed | NodeFailure) and exit_code(context, exc) == 0:
            raise
        member = exc.member if isinstance(exc, _Failed) else _owner(exc, members)
        message = str(exc) if isinstance(exc, _Failed | NodeFailure) else f"{type(exc).__name__}: {exc}"
        member.say(f"ERROR {member.node.get_name()}: {message}")
        raise MemberFailure(member.label, message) from exc


@dataclass
class _Plant:
    """A plant of the group, its loop (:class:`~stage_cell.engine.lockstep.PlantLoop`) and its topics."""

    member: Member
    loop: Any  # (plant block, input assembler) until the chains exist, then its PlantLoop
    measurement_taps: list[tuple[int, Tap, BlockWriter]]
    pub_truth: Publisher
    pub_log: Publisher
    clock: PlantClock
    truth_channels: tuple[str, ...]
    log_channels: tuple[str, ...]
    log_ticks: int
    log_first: int = 0
    publishing: bool = False  # a measurement or input of this plant goes out sample by sample (someone listens)


@dataclass
class _Controller:
    member: Member
    block: Any
    tap: Tap
    writer: BlockWriter
    pub_log: Publisher
    log_channels: tuple[str, ...]
    chain: Any = None  # a SubscribedChain the group takes from, else None (in memory)
    log_first: int = 0


def _run(members: list[Member], stack: ExitStack) -> Generator[Any, None, int]:  # noqa: C901, PLR0915

    from stage_cell.blocks.feedforward import StreamedFeedforward
    from stage_cell.engine.lockstep import PlantLoop, StreamChain, Synchronization
    from stage_cell.kinds import kind_of

    scenario = cell_scenario(members[0].node)
    schedule = scenario.schedule
    tick_s = scenario.tick_s
    by_name: dict[str, Member] = {}
    for m in members:
        if m.module == PLANT_MODULE:
            m.name, m.role = declare(m.node, "plant", next(iter(scenario.plants))), "plant"
        else:
            _, spec = load_block(m.node, m.module)
            m.name, m.role = spec.name, schedule.lockstep_role(spec.name)
        by_name[m.name] = m
    # every node declares the parameters its body declares (ros2 param list shows the same); the plant's pace
    params: dict[str, dict[str, Any]] = {}
    for m in members:
        frame = scenario.lcm_ticks
        p = params[m.name] = {"duration_ticks": declare(m.node, "duration_ticks", -1),
                              "startup_timeout_s": declare(m.node, "startup_timeout_s", 60.0)}
        if m.role == "plant":
            p.update(input_timeout_s=declare(m.node, "input_timeout_s", 10.0),
                     log_block_ticks=declare(m.node, "log_block_ticks", 64 * frame),
                     clock_period_s=declare(m.node, "clock_period_s", 0.01),
                     clock_min_wall_s=declare(m.node, "clock_min_wall_s", 0.01),
                     max_real_time_factor=declare(m.node, "max_real_time_factor", 0.0),
                     truth_subscribers=declare(m.node, "truth_subscribers", 0),
                     log_subscribers=declare(m.node, "log_subscribers", 0),
                     stop_dir=declare(m.node, "stop_dir", ""),
                     max_lead_ticks=declare(m.node, "max_lead_ticks", 2 * 64 * frame))
        else:
            p["timeout_s"] = declare(m.node, "timeout_s", 10.0)
        if m.role == "controller":
            p.update(log_block_ticks=declare(m.node, "log_block_ticks", 64 * frame),
                     log_subscribers=declare(m.node, "log_subscribers", 0),
                     feedforward_channels=tuple(c for c in declare(m.node, "feedforward_channels", [""]) if c))
        elif m.role == "stream" and schedule.role(m.name) == "stream":  # a synchronizer
            p["reference_subscribers"] = declare(m.node, "reference_subscribers", 1)
        elif m.role == "stream":  # a feedforward block fed by one
            p["feedforward_subscribers"] = declare(m.node, "feedforward_subscribers", 1)
    first_plant = next(m for m in members if m.role == "plant")
    duration = params[first_plant.name]["duration_ticks"]
    total = scenario.duration_ticks if duration < 0 else (duration or None)
    timeout = params[first_plant.name]["input_timeout_s"]
    startup_timeout = params[first_plant.name]["startup_timeout_s"]
    max_rtf = params[first_plant.name]["max_real_time_factor"]
    stop = StopWatch(params[first_plant.name]["stop_dir"])  # the launcher's stop tick: the group holds as one
    in_group = set(by_name)

    # -- the blocks ------------------------------------------------------------------------------------
    built: dict[str, Any] = {}
    for m in members:
        if m.role == "controller":
            spec = scenario.blocks[m.name]
            layout = (params[m.name]["feedforward_channels"] or scenario.feedforward_channels(spec.feedforward)
                      if spec.feedforward else ())
            built[m.name] = kind_of(spec.kind).build(spec, scenario, layout)
        elif m.role == "stream":
            built[m.name] = scenario.build(m.name)
        if m.name in built:
            m.objects.append(built[m.name])

    # -- the ports: every node opens its declared ports (Schedule.ports), on the schedule's topics ---------
    internal_subs: list[tuple[str, Subscription, Member]] = []  # topics the group hands over in memory
    external: dict[str, list[tuple[Subscription, Member]]] = {}  # topics from outside: preview chains

    def open_member_ports(member: Member) -> dict[str, list[tuple[str, Publisher]]]:
        """Its declared ports (:func:`~stage_cell.nodes.common.open_ports`); its subscriptions sorted into the
        topics handed over in memory and those from outside. Returns the publishers by port."""
        ports = open_ports(member.node, scenario, plant_source(member.name) if member.role == "plant" else member.name)
        for edge, sub in zip(ports.edges, ports.subscriptions, strict=True):
            if edge.writer.removeprefix(PLANT_SOURCE) in in_group:
                internal_subs.append((edge.topic, sub, member))
            else:
                external.setdefault(edge.topic, []).append((sub, member))
        return ports.publishers

    def internal_readers(topic: str) -> int:
        return sum(1 for e in schedule.readers(topic) if e.reader.removeprefix(PLANT_SOURCE) in in_group)

    def tap(topic: str, publisher: Publisher) -> Tap:
        return Tap(publisher, internal_readers(topic), topic in schedule.recorded)

    waits: list[tuple[Node, list[tuple[Publisher, int]]]] = []  # what each node's body waits for
    plants: dict[str, _Plant] = {}
    controllers: dict[str, _Controller] = {}
    stream_pubs: dict[str, Publisher] = {}
    batched_topics: set[str] = set()  # the streams, published in blocks at each flush
    for m in members:
        ports = open_member_ports(m)
        p = params[m.name]
        if m.role == "plant":
            plant = scenario.plant_block(m.name)
            m.objects.append(plant)
            assembler = scenario.input_assembler(m.name)
            step = assembler.step_ticks
            periods = sorted(schedule.measurement_periods(m.name).items())
            taps = [(period, tap(topic, pub), BlockWriter(plant.output_names, period, tick_s))
                    for (period, _), (topic, pub) in zip(periods, ports[channels.PORT_MEASUREMENT], strict=True)]
            (_, pub_truth), = ports[channels.PORT_TRUTH]
            (_, pub_log), = ports[channels.PORT_MEASUREMENT_LOG]
            waits.append((m.node, [(pub, count) for (_, count), (_, pub) in
                                   zip(periods, ports[channels.PORT_MEASUREMENT], strict=True)]
                          + [(pub_truth, p["truth_subscribers"]), (pub_log, p["log_subscribers"])]))
            plants[m.name] = _Plant(
                m, (plant, assembler), taps, pub_truth, pub_log,
                PlantClock(m.node, scenario.clock_topics(m.name), tick_s,
                           max(1, round(p["clock_period_s"] / scenario.T_u)), p["clock_min_wall_s"]),
                channels.truth_channels(plant.state_names, plant.output_names, plant.input_names),
                channels.measurement_log_channels(plant.output_names),
                p["log_block_ticks"] + (-p["log_block_ticks"]) % step)
        elif m.role == "controller":
            spec = scenario.blocks[m.name]
            (input_topic, pub_input), = ports[channels.PORT_INPUT]
            (_, pub_log), = ports[channels.PORT_FEEDBACK_LOG]
            waits.append((m.node, [(pub_input, schedule.subscribers(input_topic)), (pub_log, p["log_subscribers"])]))
            controllers[m.name] = _Controller(m, built[m.name], tap(input_topic, pub_input),
                                              BlockWriter(channels.input_channels(spec.drives), 1, tick_s), pub_log,
                                              channels.feedback_channels(spec.drives))
        else:  # a stream: its one output
            (topic, pub), = ports[schedule.ports[m.name].outputs[0].name]
            stream_pubs[m.name] = pub
            batched_topics.add(topic)
            key = "reference_subscribers" if "reference_subscribers" in p else "feedforward_subscribers"
            waits.append((m.node, [(pub, p[key])]))
    receiver = LeanReceiver(members[0].node, [s for subs in external.values() for s, _ in subs]
                            + [s for _, s, _ in internal_subs])

    # -- the lockstep: the offline engine's loops, chains and synchronizations --------------------------
    chains: dict[str, Any] = {}
    streams: dict[str, list[StreamedFeedforward]] = {}
    for chain in schedule.chains:
        consumers = [c for c in chain.consumers if c in in_group]
        if not consumers and chain.block not in in_group:
            continue
        if chain.streamed:
            streamed = StreamedFeedforward(built[chain.block], scenario.blocks[chain.reference].axes[0])
            streams.setdefault(chain.reference, []).append(streamed)
            chains[chain.block] = StreamChain(streamed, [built[c] for c in consumers])
            by_name[chain.block].objects.append(streamed)
        else:
            topic = schedule.topic(chain.block, channels.PORT_FEEDFORWARD)
            subs = external.get(topic, [])
            layout = tuple(scenario.feedforward_channels(chain.block))
            chains[chain.block] = SubscribedChain(topic, layout, receiver, [s for s, _ in subs],
                                                  [built[c] for c in consumers if c in controllers],
                                                  [by_name[c] for c in consumers if c in controllers])
    loops: dict[str, PlantLoop] = {}
    steps = [s for s in schedule.ticks if s.plant in plants]
    for tick_step in steps:
        plant, assembler = plants[tick_step.plant].loop
        feedforward = [next((e.writer for e in schedule.inputs_of(c) if e.input == channels.PORT_FEEDFORWARD), "")
                       for c in tick_step.controllers]
        loop = PlantLoop(tick_step.plant, plant, assembler, [built[c] for c in tick_step.controllers],
                         [chains.get(f) for f in feedforward], list(tick_step.controllers), feedforward)
        loops[tick_step.plant] = plants[tick_step.plant].loop = loop
        for c, f in zip(tick_step.controllers, feedforward, strict=True):
            chain = chains.get(f)
            controllers[c].chain = chain if isinstance(chain, SubscribedChain) else None
    syncs: list[tuple[Synchronization, Member, Any]] = []
    for tick_step in steps:
        for name in tick_step.streams:
            spec = scenario.blocks[name]
            edges = {e.input: e for e in schedule.inputs_of(name)}
            master = loops[tick_step.plant]
            index = master.plant.input_names.index(spec.master_input)
            targets = [built[r] for r in schedule.stream_targets(name)]
            sync = Synchronization(spec, built[name], master, index, streams.get(name, []), targets)
            ff_chain = None
            if sync.block.master_feedforward_columns is not None:
                ff_chain = chains[edges["master_feedforward"].writer]
                sync.master_feedforward = ff_chain.rows
            syncs.append((sync, by_name[name], ff_chain))
    hooks = {s.plant: [entry for entry in syncs if entry[1].name in s.streams] for s in steps}
    stream_chains = [(by_name[name], chain) for name, chain in chains.items() if isinstance(chain, StreamChain)]
    stream_first = {name: 0 for name, chain in chains.items() if isinstance(chain, StreamChain)}

    for m in members:
        m.say(f"READY {m.node.get_name()}")
    for node, publishers in waits:
        yield from wait_for_subscribers(node, publishers, startup_timeout)

    # -- publishing -------------------------------------------------------------------------------------
    def flush_plant(entry: _Plant) -> None:
        """The plant's log block: the feedback logs and the measurement log first, the truth last (the recorder
        ends an open-ended run's bag where the truth ends, so a stop that cuts the last messages short leaves every
        log at least as long as the truth)."""
        loop = entry.loop
        plant = loop.plant
        for name, log in zip(loop.controller_names, loop.feedback, strict=True):
            c = controllers[name]
            if log:
                period = c.block.log_period_ticks
                c.pub_log.publish(make_block(c.log_first, period, c.log_channels, log, tick_s))
                c.log_first += len(log) * period
                log.clear()
            c.tap.check()
        for _, tap, _ in entry.measurement_taps:
            tap.check()
        entry.publishing = (any(tap.publishing for _, tap, _ in entry.measurement_taps)
                            or any(controllers[n].tap.publishing for n in loop.controller_names))
        if loop.states:
            entry.pub_log.publish(make_block(entry.log_first, loop.assembler.step_ticks, entry.log_channels,
                                             np.array(loop.measured), tick_s))
            x = np.array(loop.states)
            inputs = np.array(loop.inputs)
            applied = np.array(loop.applied) if plant.modifies_input else inputs
            rows = np.hstack([x, plant.outputs_of(x), applied, inputs])
            entry.pub_truth.publish(make_block(entry.log_first, 1, entry.truth_channels, rows, tick_s))
            entry.log_first += len(loop.states)
            loop.states.clear()
            loop.applied.clear()
            loop.inputs.clear()
            loop.measured.clear()

    def flush_streams() -> None:
        for sync, member, _ in syncs:
            samples = sync.samples
            stride = sync.block.stride_ticks
            start = 0
            for j in range(1, len(samples) + 1):
                if j == len(samples) or samples[j][0] != samples[j - 1][0] + stride:
                    rows = [row for _, row in samples[start:j]]
                    stream_pubs[member.name].publish(make_block(samples[start][0], stride, sync.spec.channels,
                                                                rows, tick_s))
                    start = j
            samples.clear()
        for member, chain in stream_chains:
            if chain.feedforward_chunks:
                rows = np.vstack(chain.feedforward_chunks)
                stream_pubs[member.name].publish(make_block(stream_first[member.name], 1,
                                                            chain.streamed.block.channel_names, rows, tick_s))
                stream_first[member.name] += rows.shape[0]
                chain.feedforward_chunks.clear()

    def trim_chains(k: int) -> None:
        for chain in chains.values():
            if isinstance(chain, SubscribedChain):
                chain.trim(k)  # the controllers hold what they took; a synchronizer reads from tick k on

    def check_internal(k: int) -> None:
        """Messages on the topics handed over in memory: the group's own copies, or a foreigner's."""
        for topic, sub, member in internal_subs:
            while (msg := receiver.take(sub)) is not None:
                if topic in batched_topics or _publishing(topic):
                    continue  # the group's own message, published for the readers outside
                if msg.tick > k:
                    what = "input" if member.role == "plant" else "sample"
                    raise _Failed(member, f"{topic}: {what} for tick {msg.tick} arrived while waiting for tick {k}")
                member.node.get_logger().error(f"{topic}: a message for past tick {msg.tick} from outside the "
                                               f"cell at tick {k}; ignored")

    tap_of_topic: dict[str, Tap] = {}
    for entry in plants.values():
        for period, tap, _ in entry.measurement_taps:
            tap_of_topic[scenario.measurement_topic(entry.member.name, period)] = tap
    for name, c in controllers.items():
        tap_of_topic[schedule.topic(name, channels.PORT_INPUT)] = c.tap

    def _publishing(topic: str) -> bool:
        tap = tap_of_topic.get(topic)
        return tap is not None and tap.publishing

    # -- the run ----------------------------------------------------------------------------------------
    order = [plants[s.plant] for s in steps]
    step = math.gcd(*(entry.loop.assembler.step_ticks for entry in order))
    hold_step = math.lcm(*(entry.loop.assembler.step_ticks for entry in order))  # a tick each plant steps at
    stop_asked = False
    # at most max_lead_ticks ahead of the cell's plants outside the group (LeadBound)
    max_lead = params[first_plant.name]["max_lead_ticks"]
    if max_lead < hold_step:
        raise _Failed(first_plant, f"parameter max_lead_ticks: {max_lead} is below the step of {hold_step} ticks")
    lead = LeadBound([(e.member.node, scenario.progress_topic(e.member.name)) for e in order],
                     [scenario.progress_topic(p) for p in scenario.plants if p not in in_group], tick_s, max_lead)
    for entry in order:
        entry.clock.publish(0)
        flush_plant(entry)  # the taps' first check
    for sync, _, _ in syncs:
        sync.deliver(sync.block.initial_samples())
    ready_at = wall_start = time.monotonic()
    first_input_boot = 0.0
    startup_s = 0.0
    wait_s = 0.0
    blocks_s = 0.0  # time in the blocks' own steps (the offline engine's work), the rest of the loop is the node's
    perf_counter = time.perf_counter
    k = 0

    outside = [c for c in controllers.values() if c.chain is not None]  # controllers fed from outside the group
    synced = [(sync, ff_chain) for sync, _, ff_chain in syncs if ff_chain is not None]

    def missing_feedforward(k: int) -> bool:
        """Whether a step of tick ``k`` reads a chunk from outside that the group has not taken yet."""
        for c in outside:
            block = c.block
            if k % block.period_ticks == 0 and block.feedforward_end < block.feedforward_needed(k):
                return True
        for sync, ff_chain in synced:
            ticks = sync.block.feedforward_ticks_read(k)
            if ticks and ff_chain.end <= max(ticks):
                return True
        return False

    def ensure_feedforward(k: int) -> Generator[Wait, None, None]:  # noqa: C901 - the node bodies' waits
        """Every chunk from outside that the steps of tick ``k`` read (the node bodies' waits and timeouts)."""
        nonlocal wait_s
        limit = startup_timeout if k == 0 else timeout
        deadline = None

        def before_waiting() -> None:
            # the preview chain paces itself by the plant's clock: the last tick goes out before the lockstep waits
            for entry in order:
                entry.clock.before_wait()

        for entry in order:
            loop = entry.loop
            if k % loop.assembler.step_ticks:
                continue
            for j in loop.assembler.due(k):
                c = controllers[loop.controller_names[j]]
                if c.chain is None:
                    continue
                need = c.block.feedforward_needed(k)
                while c.block.feedforward_end < need and not c.chain.take():
                    if deadline is None:
                        before_waiting()
                        deadline, waited_from = time.monotonic() + limit, time.perf_counter()
                    if time.monotonic() > deadline:
                        raise _Failed(c.member, f"timeout after {limit:g} s waiting for {c.chain.topic} tick "
                                              f"{c.block.feedforward_end} (needed for ticks {k} .. "
                                              f"{k + c.block.period_ticks - 1})")
                    yield receiver.until(deadline)
                    check_internal(k)
            for sync, member, ff_chain in hooks[entry.member.name]:
                ticks = sync.block.feedforward_ticks_read(k)
                while ff_chain is not None and ticks and ff_chain.end <= max(ticks) and not ff_chain.take():
                    if deadline is None:
                        before_waiting()
                        deadline, waited_from = time.monotonic() + limit, time.perf_counter()
                    if time.monotonic() > deadline:
                        raise _Failed(member, f"timeout after {limit:g} s waiting for {ff_chain.topic} tick "
                                            f"{max(ticks)}")
                    yield receiver.until(deadline)
                    check_internal(k)
        if deadline is not None and k:
            wait_s += time.perf_counter() - waited_from

    try:
        while total is None or k < total:
            if not lead.allows(k + step):
                yield from lead.wait(k + step, k, timeout, startup_timeout, stop)
            if missing_feedforward(k):
                yield from ensure_feedforward(k)
            if k == 0:  # the lockstep starts with the first tick: the wait for it is the cell's start-up
                wall_start = time.monotonic()
                first_input_boot = time.clock_gettime(time.CLOCK_BOOTTIME)
                startup_s = wall_start - ready_at
            for entry in order:
                loop = entry.loop
                loop_step = loop.assembler.step_ticks
                if k % loop_step:
                    continue
                started = perf_counter()
                loop.step_at(k)
                for sync, _, _ in hooks[entry.member.name]:
                    sync.after_master_tick(k)
                blocks_s += perf_counter() - started
                if entry.publishing:  # someone outside listens to a measurement or an input: sample by sample
                    for period, tap, writer in entry.measurement_taps:
                        if tap.publishing and k % period == 0:
                            tap.publisher.publish(writer.block(k, loop.measured[-1]))
                    for j in loop.assembler.due(k):
                        c = controllers[loop.controller_names[j]]
                        if c.tap.publishing:
                            rows = loop.assembler.block_of(j)
                            c.tap.publisher.publish(c.writer.block(k, [v for row in rows for v in row]))
                    check_internal(k)  # drain the group's own copies
                after = k + loop_step
                entry.clock.advanced(after, loop_step)
                if after - entry.log_first >= entry.log_ticks:
                    flush_streams()
                    flush_plant(entry)
                    trim_chains(k)
                    check_internal(after)
                    yield Wait(None, time.monotonic())  # let the host see a stop and the other bodies run
                    stop_asked = stop_asked or stop.requested()
            k += step
            lead.advanced(k)
            if stop_asked and k % hold_step == 0:  # a stop is a tick: every plant of the group holds at k
                stop_asked = False
                for entry in order:
                    entry.clock.before_wait()
                total = yield from stop.hold([(e.member.name, e.loop.assembler.step_ticks) for e in order], k)
            if max_rtf > 0:
                ahead = k * scenario.T_u / max_rtf - (time.monotonic() - wall_start)
                if ahead > 0:
                    yield from sleep_until(time.monotonic() + ahead)
    except BaseException as exc:
        if total is None and (isinstance(exc, KeyboardInterrupt) or not members[0].node.context.ok()):
            for entry in order:
                entry.member.say(f"DONE plant_simulator plant={entry.member.name} ticks={k} "
                                 f"steps={k // entry.loop.assembler.step_ticks} late_inputs=0 stopped=1")
        raise
    loop_end = time.monotonic()
    last_tick_boot = time.clock_gettime(time.CLOCK_BOOTTIME)
    flush_streams()
    for entry in order:
        flush_plant(entry)
    for entry in order:
        entry.clock.publish(k)
    loop_wall = loop_end - wall_start
    for entry in order:
        entry.member.say(
            f"DONE plant_simulator plant={entry.member.name} ticks={k} steps={k // entry.loop.assembler.step_ticks} "
            f"late_inputs=0 startup_s={startup_s:.3f} loop_wall_s={loop_wall:.3f} input_wait_s={wait_s:.3f} "
            f"blocks_s={blocks_s:.3f} lead_waits={lead.waits} lead_wait_s={lead.wait_s:.3f} "
            f"first_input_boot_s={first_input_boot:.6f} last_tick_boot_s={last_tick_boot:.6f}"
            + (f" stop={stop.by}" if stop.by else ""))
    for name, c in controllers.items():
        kind = kind_of(scenario.blocks[name].kind)
        ticks = -(-k // c.block.period_ticks) * c.block.period_ticks
        c.member.say(f"DONE {kind.node_name} block={name} ticks={ticks} late_measurements=0 "
                     f"loop_wall_s={loop_wall:.3f} wait_s={wait_s:.3f}")
    for sync, member, _ in syncs:
        member.say(f"DONE synchronizer block={member.name} ticks={sync.block.next_tick} "
                   f"loop_wall_s={loop_wall:.3f} wait_s={wait_s:.3f}")
    for member, chain in stream_chains:
        member.say(f"DONE ptc_feedforward frames={chain.streamed.next_frame_tick // chain.chunk_ticks}")
    sys.stdout.flush()

    def drain() -> None:
        for subs in external.values():
            for sub, _ in subs:
                while receiver.take(sub) is not None:
                    pass
        check_internal(k)

    return (yield from idle(receiver, drain))
