"""The ROS engine: a scenario run by the cell's node processes, recorded to a bag and analyzed.

:func:`cell_nodes` says which processes a scenario needs and with which
``ros__parameters`` (docs/ros_cell.md); :func:`run_ros` launches them with
:class:`stage_cell.launcher.Cell`, commands the scenario's moves over the
trajectory generator's ``~/move`` service (programmed profiles such as the scan
start by themselves), waits for the plant to finish, stops the cell (the
recorder last) and analyzes the bag with :mod:`stage_cell.analysis`.

``rclpy`` must be imported by the caller before any node is started (the
wheels re-execute the interpreter at import, see DESIGN.md); :func:`ensure_rclpy`
does that.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from stage_cell import channels
from stage_cell.blocks.moves import COMMANDED_KINDS, MoveRequest, requests_for_trajectory
from stage_cell.engine.layouts import DEFAULT_LAYOUT, ROLE_ORDER, process_of
from stage_cell.engine.live_view import LIVE_RATE_HZ
from stage_cell.launch.domain import lease_domain
from stage_cell.launch.process_group import proc_stat_fields
from stage_cell.launcher import Cell, NodeSpec, make_run_dir
from stage_cell.scenario import Scenario

if TYPE_CHECKING:  # rclpy and the rosidl types are imported where they are used (DESIGN.md)
    from rclpy.client import Client
    from rclpy.subscription import Subscription
    from rclpy.task import Future
    from rosgraph_msgs.msg import Clock
    from stage_interfaces.action import Move as MoveAction
    from stage_interfaces.msg import MoveGoal
    from stage_interfaces.srv import Move as MoveService

#: The node module of the plant simulator, the recorder and the live view; the blocks' nodes come from the registry.
PLANT_MODULE = "stage_cell.nodes.plant_simulator"
RECORDER_MODULE = "stage_cell.nodes.bag_recorder"
LIVE_VIEW_MODULE = "stage_cell.nodes.live_view"
#: The short form's trajectory generator; a graph's are named by :func:`generator_node`.
GENERATOR = "/trajectory_generator"
MOVE_SERVICE = f"{GENERATOR}/move"
MOVE_ACTION = f"{GENERATOR}/move"
START_SERVICE = f"{GENERATOR}/start"


class RunError(RuntimeError):
    """A ROS run could not be completed (a move was rejected, the plant did not finish, ...)."""


def ensure_rclpy() -> None:
    """Import rclpy now, before any child process exists (the import may re-execute this process)."""
    import rclpy  # noqa: F401


@dataclass
class CellOptions:
    """How the cell runs.

    ``interactive``: unlimited duration, every axis holds until moves are sent by hand.
    ``commanded``: the scenario's moves are sent over ``~/move`` (the generator starts
    on ``~/start``); else the scenario's trajectory is programmed and starts at once.
    ``max_real_time_factor``: 0 for as fast as possible, 1.0 for real time.
    ``timeout_s``: every wait of the lockstep (a stopped upstream publisher ends the run
    with an error naming the topic and tick after this long).
    """

    interactive: bool = False
    commanded: bool = False
    max_real_time_factor: float = 0.0
    timeout_s: float = 10.0
    startup_timeout_s: float = 60.0
    pin_cpus: bool = True
    #: discovery on the subnet instead of localhost only (:mod:`stage_cell.launch.domain`)
    network: bool = False
    #: which nodes share a process (:data:`LAYOUTS`; the recorder always has its own)
    layout: str = DEFAULT_LAYOUT
    #: in a composed process, samples go to the readers of the same process directly while nobody else listens
    #: (:mod:`stage_cell.nodes.intra_process`); False: every sample through DDS
    intra_process: bool = True
    #: in a composed process, the nodes of a lockstep step together in memory (:mod:`stage_cell.nodes.lockstep_group`);
    #: False: each node runs its own body and hands its samples over as messages
    step_together: bool = True
    #: serve the cell's signals live over the Foxglove WebSocket protocol on this port (0: any free one; None: no
    #: live view), decimated to ``live_rate_hz`` of simulated time (:mod:`stage_cell.nodes.live_view`)
    live_port: int | None = None
    live_rate_hz: float = LIVE_RATE_HZ




@contextmanager
def off_the_lockstep_cpus(nodes: list[NodeSpec]) -> Iterator[None]:
    """While the cell runs, every thread of this process (the launcher, its client's spin thread, rclpy's DDS
    threads) on the CPUs the cell gives its recorder and the rest, not on a lockstep's; put back after.

    The launcher is unpinned otherwise, and when the other CPUs are busy (a recorder and a live view with its
    client), the scheduler moves its threads onto a lockstep's core, which then shares it.
    """
    recorder = next((n for n in nodes if n.stop_last and n.cpus), None)
    if recorder is None:
        yield
        return
    tasks = Path("/proc/self/task")
    before = {}
    for task in tasks.iterdir():
        try:
            before[int(task.name)] = os.sched_getaffinity(int(task.name))
            os.sched_setaffinity(int(task.name), recorder.cpus)
        except OSError:  # a thread that ended meanwhile
            continue
    try:
        yield
    finally:
        for tid, cpus in before.items():
            try:
                os.sched_setaffinity(tid, cpus)
            except OSError:
                continue


def cpu_sets(pin: bool, pairs: int = 1, one_process_per_node: bool = False,
             ) -> tuple[list[tuple[int, ...] | None], tuple[int, ...] | None]:
    """CPUs for each lockstep group (a plant and its controllers) and for the other nodes.

    A lockstep group in one process (``single``, ``per-plant``) takes a core; everything off the critical path
    (trajectory, feedforward, recorder) runs on the other cores, so it never preempts the lockstep. With as many
    groups as cores, the groups take a core each and the rest is not pinned (graph_two_plants, 2 cores: a core
    per group 0.39-0.42 x real time, both groups on one core 0.22-0.26; per-node on 2026-12-18, 0.61-0.63 ms
    per T_y pinned against 0.68-0.72 unpinned).

    ``one_process_per_node`` with a single group: nothing is pinned. Its critical path is a wake-up of another
    process at every hop, and on this machine (2026-12-18, ``stagecell bench --engine ros --layout per-node``)
    waking a process on the other core costs less than switching to it on the same one: bare lean round trips
    0.26-0.29 ms across the cores against 0.37 ms on one, and gantry_multirate_vsptc per-node 0.38-0.41 ms per
    T_y unpinned against 0.50-0.55 pinned (aflv_vsptc 0.49-0.54 against 0.62-0.63). The other cores for the
    rest made it worse (0.64-0.66: the pair then meets the recorder on the second core). Earlier on this VM
    the opposite held (0.14-0.27 ms on one core, 0.35-0.63 across two), which is why a composed group keeps
    its core. With fewer than two CPUs, or ``pin=False``, nothing is pinned.
    """
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if not pin or len(cpus) < 2 or (one_process_per_node and pairs == 1):
        return [None] * pairs, None
    groups: list[tuple[int, ...] | None] = [(cpus[i % len(cpus)],) for i in range(pairs)]
    rest = tuple(cpus[pairs:]) if pairs < len(cpus) else None
    return groups, rest


def recorded_topics(scenario: Scenario) -> list[str]:
    """Every evaluation topic of the graph: per plant truth and measurement log; reference, feedforward and
    feedback log per block."""
    return list(scenario.schedule.recorded)


def move_log_topics(scenario: Scenario) -> list[str]:
    """The move log of every trajectory block (stage_interfaces/MoveRecord, one message per accepted move)."""
    return [scenario.block_topic(name, channels.PORT_MOVE_LOG) for name in scenario.schedule.references()]


def run_metadata(scenario: Scenario, duration_ticks: int | None, engine: str = "ros") -> dict:
    """The ``custom_data["stage_cell.run"]`` object of docs/ros_cell.md (``duration_ticks`` None: open-ended).

    ``tracks`` says, per tracked output, where its reference and its true output are
    recorded, its metric name and its frame; ``plants`` the truth topics and signal names
    per plant. The top-level ``frame_ticks``, ``tracked_outputs``, ... are those of the first
    trajectory block and plant (what a single-loop bag always had).
    """
    tracks = []
    for spec, axis, metric in scenario.tracked():
        tracks.append({
            "metric": metric, "plant": spec.plant, "axis": axis, "trajectory": spec.name,
            "reference_topic": scenario.block_topic(spec.name),
            "move_log_topic": scenario.block_topic(spec.name, channels.PORT_MOVE_LOG),
            "truth_topic": scenario.plant_topic(spec.plant, channels.PORT_TRUTH),
            "frame_ticks": spec.frame_ticks, "settle_start_tick": spec.end_of_motion_tick,
            "tolerance": spec.tolerances.get(axis),
        })
    plants = {}
    for name, instance in scenario.plants.items():
        system = instance.truth.system
        plants[name] = {
            "truth_topic": scenario.plant_topic(name, channels.PORT_TRUTH),
            "measurement_log_topic": scenario.plant_topic(name, channels.PORT_MEASUREMENT_LOG),
            "feedforward_topics": list(dict.fromkeys(scenario.block_topic(b.feedforward)
                                                     for b in scenario.drivers_of(name) if b.feedforward)),
            "feedback_log_topics": [scenario.block_topic(b.name, channels.PORT_FEEDBACK_LOG)
                                    for b in scenario.drivers_of(name)],
            "inputs": list(system.input_names), "outputs": list(system.output_names),
            "states": list(system.state_names), "step_ticks": scenario.input_assembler(name).step_ticks,
            "actuator_limits": dict(instance.config.actuator_limits),
        }
    first = scenario.blocks[scenario.schedule.references()[0]]
    first_plant = plants[first.plant]
    sync = None
    pair = scenario.sync_pair
    if pair is not None:
        several = scenario.several_plants
        master_trajectories = [scenario.blocks[name] for name in scenario.schedule.references(pair.master)]
        sync = {
            "master": channels.qualified_name(pair.master, pair.master_output, several),
            "slave": channels.qualified_name(pair.slave, pair.slave_output, several),
            "frame_ticks": pair.frame_ticks, "tolerance": pair.tolerance,
            "settle_start_tick": max((t.end_of_motion_tick for t in master_trajectories), default=0),
        }
    return {
        "scenario": scenario.name,
        "scenario_file": str(scenario.file),
        "engine": engine,
        "T_u_s": scenario.T_u,
        "n_y": first_plant["step_ticks"],
        "n_r": first.frame_ticks,
        "frame_ticks": first.frame_ticks,
        "duration_ticks": duration_ticks,
        "several_plants": scenario.several_plants,
        "tracked_outputs": [t["metric"] for t in tracks],
        "tolerances": {t["metric"]: float(t["tolerance"]) for t in tracks if t["tolerance"] is not None},
        "settle_start_tick": first.end_of_motion_tick,
        "inputs": first_plant["inputs"],
        "outputs": first_plant["outputs"],
        "states": first_plant["states"],
        "plants": plants,
        "tracks": tracks,
        "sync": sync,
    }


def commanded_blocks(scenario: Scenario) -> list[str]:
    """Trajectory blocks whose profile ``stagecell run --engine ros`` sends as moves over ``~/move``."""
    return [spec.name for spec in (scenario.blocks[name] for name in scenario.schedule.references())
            if spec.profile.kind in COMMANDED_KINDS and requests_for_trajectory(spec)]


def is_commanded(scenario: Scenario) -> bool:
    """Whether ``stagecell run --engine ros`` sends moves (then every generator waits for ``~/start``)."""
    return bool(commanded_blocks(scenario))


def generator_node(scenario: Scenario, name: str) -> str:
    """The fully qualified node name of trajectory block ``name``'s generator (its services are under it)."""
    spec = scenario.blocks[name]
    namespace = scenario.node_namespace(spec.plant)
    return "/" + "/".join(p for p in (namespace, scenario.node_name(name)) if p)


def cell_nodes(scenario: Scenario, bag_path: Path, options: CellOptions) -> list[NodeSpec]:
    """The node processes of a cell running ``scenario`` and their ``ros__parameters``.

    One ``plant_simulator`` per plant instance and one node per block (its kind's node,
    :data:`stage_cell.kinds.KINDS`), each in its plant's namespace (root for the short form),
    plus the recorder (and the live view, with ``options.live_port``).
    """
    from stage_cell.kinds import kind_of
    from stage_cell.kinds.base import NodeOptions

    duration = 0 if options.interactive else scenario.duration_ticks
    from stage_cell.config import source_path

    # absolute: the nodes may run in another working directory than the one the scenario was named in
    common = {"scenario_file": str(source_path(scenario.file)), "duration_ticks": duration, "use_sim_time": True}
    timeouts = {"startup_timeout_s": options.startup_timeout_s}
    metadata = run_metadata(scenario, None if options.interactive else duration)
    # a core per lockstep process: per plant, or one for the single layout's one process (whose plants step in
    # one thread), the recorder and the rest of the cell on the other cores
    groups, others = cpu_sets(options.pin_cpus, 1 if options.layout == "single" else len(scenario.plants),
                              options.layout == "per-node")
    group_of = {plant: groups[i % len(groups)] for i, plant in enumerate(scenario.plants)}
    if options.interactive:
        metadata["settle_start_tick"] = 0
        for track in metadata["tracks"]:
            track["settle_start_tick"] = 0
    commanded = set(commanded_blocks(scenario)) if options.commanded else set()
    subscribers = scenario.schedule.subscribers
    stop_dir = str(bag_path.parent / "stop")  # the run folder's (stage_cell.launch.stop_tick, stop_at_a_tick)
    nodes = [NodeSpec("bag_recorder", RECORDER_MODULE, {
        "bag_path": str(bag_path), "run_metadata": json.dumps(metadata), "use_sim_time": True, "stop_dir": stop_dir,
        "topics": recorded_topics(scenario),
        "truth_topics": [scenario.plant_topic(p, channels.PORT_TRUTH) for p in scenario.plants],
        "move_log_topics": move_log_topics(scenario),
        # the plants' progress, in a cell of several (the lead between them, nodes.common.LeadBound)
        "progress_topics": [scenario.progress_topic(p) for p in scenario.plants] if len(scenario.plants) > 1 else [""],
    }, stop_last=True, cpus=others)]
    if options.live_port is not None:  # an observer like the recorder: a process of its own, off the lockstep's core
        nodes.append(NodeSpec("live_view", LIVE_VIEW_MODULE, {
            "run_metadata": json.dumps(metadata), "use_sim_time": True, "move_log_topics": move_log_topics(scenario),
            "host": "0.0.0.0" if options.network else "127.0.0.1", "port": int(options.live_port),
            "rate_hz": float(options.live_rate_hz),
        }, stop_last=True, cpus=others))
    for plant in scenario.plants:
        nodes.append(NodeSpec("plant_simulator", PLANT_MODULE, {
            **common, **timeouts, "plant": plant, "input_timeout_s": options.timeout_s, "stop_dir": stop_dir,
            "max_real_time_factor": float(options.max_real_time_factor),
            # the recorder and each trajectory generator of the plant (action feedback) take the truth
            "truth_subscribers": subscribers(scenario.plant_topic(plant, channels.PORT_TRUTH)),
            "log_subscribers": subscribers(scenario.plant_topic(plant, channels.PORT_MEASUREMENT_LOG)),
        }, cpus=group_of[plant], namespace=scenario.node_namespace(plant)))
    node_options = NodeOptions(options.timeout_s, options.interactive, options.commanded, frozenset(commanded))
    for name, spec in scenario.blocks.items():
        kind = kind_of(spec.kind)
        parameters = {**common, **timeouts, "block": name, **kind.node_parameters(spec, scenario, node_options)}
        cpus = group_of[spec.plant] if kind.role == "controller" else others
        nodes.append(NodeSpec(scenario.node_name(name), kind.node_module, parameters, cpus=cpus,
                              namespace=scenario.node_namespace(spec.plant)))
    if options.live_port is not None:
        _count_the_live_view(scenario, nodes, metadata)
    return compose(scenario, nodes, options.layout, options.intra_process, options.step_together)


def _count_the_live_view(scenario: Scenario, nodes: list[NodeSpec], metadata: dict) -> None:
    """One more subscription on each topic the live view reads, in the counts the publishers wait for at start.

    A publisher starts once its topic has as many subscriptions as the schedule says (its readers and the
    recorder); an extra one that matched first (the live view) would otherwise let it start before one of the
    cell's own readers had matched, which then misses the first samples.
    """
    watched = {p["truth_topic"] for p in metadata["plants"].values()} | {t["reference_topic"] for t in
                                                                         metadata["tracks"]}
    for node in nodes:
        params = node.parameters
        if node.module == PLANT_MODULE and scenario.plant_topic(params["plant"], channels.PORT_TRUTH) in watched:
            params["truth_subscribers"] += 1
        if "reference_subscribers" in params and scenario.block_topic(params["block"]) in watched:
            params["reference_subscribers"] += 1


def compose(scenario: Scenario, nodes: list[NodeSpec], layout: str, intra_process: bool = True,
            step_together: bool = True) -> list[NodeSpec]:
    """``nodes`` placed in the processes of ``layout``, each composed process's nodes in schedule order.

    The order within a process is the order its host resumes them in a round: per plant (in
    :meth:`~stage_cell.scenario.Scenario.plant_order`) the plant, then the blocks that answer its
    measurement within the tick, then the streams, then the preview chain. A composed process
    runs on the CPUs of its first node (the plant's lockstep group).
    """
    from dataclasses import replace

    process_of(layout, "")  # checks the name
    if layout == "per-node":
        return nodes
    recorder = [n for n in nodes if n.stop_last]
    plant_nodes = {n.namespace: n for n in nodes if n.module == PLANT_MODULE}
    plant_order = scenario.schedule.plant_order()
    order = {plant: i for i, plant in enumerate(plant_order)}
    placed = []
    for n in nodes:
        if n.stop_last:
            continue
        if n.module == PLANT_MODULE:
            plant, rank = n.parameters["plant"], 0
        else:
            spec = scenario.blocks[n.parameters["block"]]
            plant, rank = spec.plant, ROLE_ORDER[scenario.schedule.role(spec.name)]
        first = plant_nodes[scenario.node_namespace(plant if layout == "per-plant" else plant_order[0])]
        process = order[plant] if layout == "per-plant" else 0
        # a process's plants and controllers first (in plant order), then its streams, then its previews
        key = (process, 0 if rank <= 1 else rank, order[plant], rank)
        placed.append((key, replace(n, process=process_of(layout, plant), cpus=first.cpus,
                                    intra_process=intra_process)))
    placed = [n for _, n in sorted(placed, key=lambda item: item[0])]
    if step_together:
        placed = _lockstep_groups(scenario, placed)
    return recorder + placed


def _scheduled_name(node: NodeSpec) -> str:
    """The schedule's name of a node: ``plant:<name>`` or its block."""
    return f"plant:{node.parameters['plant']}" if node.module == PLANT_MODULE else node.parameters["block"]


def _lockstep_groups(scenario: Scenario, nodes: list[NodeSpec]) -> list[NodeSpec]:
    """``nodes`` with :attr:`NodeSpec.lockstep` set where a lockstep is whole in one composed process.

    A lockstep is a set of nodes joined by the schedule's edges within a tick (plants, their controllers,
    their streams; not the preview chains, which run ahead): a master-slave pair is one. It is stepped
    together when all its nodes share a process; one split over processes keeps its node bodies.
    """
    from dataclasses import replace

    schedule = scenario.schedule
    by_name = {_scheduled_name(n): n for n in nodes}
    in_tick = {name for name in by_name if schedule.lockstep_role(name) != "preview"}
    parent = {name: name for name in in_tick}

    def root(name: str) -> str:
        while parent[name] != name:
            name = parent[name]
        return name

    for edge in schedule.edges:
        if edge.writer in in_tick and edge.reader in in_tick:
            parent[root(edge.writer)] = root(edge.reader)
    members: dict[str, list[str]] = {}
    for name in by_name:  # in the process's order
        if name in in_tick:
            members.setdefault(root(name), []).append(name)
    group_of: dict[str, str] = {}
    for names in members.values():
        if len({by_name[n].process for n in names}) == 1 and by_name[names[0]].process:
            group = "+".join(by_name[n].label for n in names)
            group_of.update(dict.fromkeys(names, group))
    return [replace(n, lockstep=group_of.get(_scheduled_name(n), "")) for n in nodes]


class CellClient:
    """An rclpy node of the launcher: moves over the service/action/topic, ``~/start``, progress from ``/clock``."""

    def __init__(self, tick_s: float | None = None, watch_clock: bool = False) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self._owns_context = not rclpy.ok()
        if self._owns_context:
            rclpy.init(args=[])
        self.node = rclpy.create_node("stagecell_client")
        self.tick_s = tick_s
        self.sim_time_s = 0.0
        if watch_clock:
            from rosgraph_msgs.msg import Clock

            self.node.create_subscription(Clock, "/clock", self._on_clock, 10)
        self._clients: dict[tuple[type, str], Client] = {}
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self.node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._running:
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - the context went away (Ctrl-C): stop spinning
                return

    def on_spin_thread(self, call: Callable[..., Future], *args: Any, **kwargs: Any) -> Future:
        """``call(*args, **kwargs)`` run by the executor's thread; returns the future it returned.

        rclpy's ``ActionClient`` files a request's future only after sending it, without a lock (rclpy#1123,
        fixed after the Jazzy wheels): a response taken by the spinning thread in between is dropped ("Ignoring
        unexpected goal response") and the future never completes, which a busy machine makes likely. Sent from
        the one thread that also takes the responses, the request is filed before its response can be taken.
        """
        task = self._executor.create_task(call, *args, **kwargs)
        if not _wait_until(task.done, 10.0):
            raise RunError(f"the client's executor did not run {getattr(call, '__name__', call)} within 10 s")
        return task.result()

    def _on_clock(self, msg: Clock) -> None:
        self.sim_time_s = msg.clock.sec + msg.clock.nanosec * 1e-9

    def _wait_service(self, client: Client, name: str, timeout_s: float) -> None:
        # rclpy's wait_for_service sleeps 0.25 s between looks (rclpy#58); a move waits only for discovery
        if not _wait_until(client.service_is_ready, timeout_s):
            raise RunError(f"service {name} not available within {timeout_s:g} s (is the cell running?)")

    def _client(self, service_type: type, name: str) -> Client:
        """One client per service for the client's life: a new one would have to be discovered again."""
        key = (service_type, name)
        if key not in self._clients:
            self._clients[key] = self.node.create_client(service_type, name)
        return self._clients[key]

    def expect_service(self, service_type: type, name: str) -> None:
        """Create the client of ``name`` now, so that it is discovered while the cell starts."""
        self._client(service_type, name)

    def _call(self, client: Client, request: object, name: str, timeout_s: float) -> Any:
        self._wait_service(client, name, timeout_s)
        future = client.call_async(request)
        if not _wait_until(future.done, timeout_s):
            raise RunError(f"service {name}: no response within {timeout_s:g} s")
        if future.exception() is not None:
            raise RunError(f"service {name}: {future.exception()}")
        return future.result()

    def move(self, request: MoveRequest, timeout_s: float = 10.0, generator: str = GENERATOR) -> MoveService.Response:
        """Send a move over ``generator``'s ``~/move`` service; returns the response (accepted, reason, ticks)."""
        from stage_interfaces.srv import Move

        service = f"{generator}/move"
        msg = Move.Request()
        _fill_move(msg, request)
        return self._call(self._client(Move, service), msg, service, timeout_s)

    def move_goal(self, request: MoveRequest, timeout_s: float = 10.0, generator: str = GENERATOR) -> None:
        """Publish a fire-and-forget ``MoveGoal`` (waits until the generator has matched the topic)."""
        from stage_interfaces.msg import MoveGoal

        topic = f"{generator}/move_goal"
        publisher = self.node.create_publisher(MoveGoal, topic, 10)
        if not _wait_until(lambda: publisher.get_subscription_count() >= 1, timeout_s):
            raise RunError(f"nobody subscribes to {topic} within {timeout_s:g} s (is the cell running?)")
        msg = MoveGoal()
        _fill_move(msg, request)
        publisher.publish(msg)
        time.sleep(0.2)  # let DDS deliver before the publisher goes away
        self.node.destroy_publisher(publisher)

    def move_action(
        self, request: MoveRequest, timeout_s: float, on_feedback: Callable[[MoveAction.Feedback], None] | None = None,
        generator: str = GENERATOR,
    ) -> MoveAction.Result | str:
        """Send a move as an action goal and wait for its result (feedback to ``on_feedback``).

        Returns the ``Move.Result`` of an accepted goal, or the reason (a string) the generator
        rejected it at goal time (it publishes the reason on ``~/goal_rejections``, since the action
        protocol has no field for it).
        """
        from rclpy.action import ActionClient
        from stage_interfaces.action import Move
        from std_msgs.msg import String

        action = f"{generator}/move"
        reasons: list[str] = []
        prefix = f"{request.move_id}: "
        rejections = self.node.create_subscription(
            String, f"{generator}/goal_rejections",
            lambda msg: reasons.append(msg.data[len(prefix):]) if msg.data.startswith(prefix) else None, 10,
        )
        client = ActionClient(self.node, Move, action)
        try:
            if not client.wait_for_server(timeout_sec=min(timeout_s, 10.0)):
                raise RunError(f"action {action} not available (is the cell running?)")
            _wait_matched(rejections, min(timeout_s, 5.0))
            goal = Move.Goal()
            _fill_move(goal, request)
            callback = (lambda fb: on_feedback(fb.feedback)) if on_feedback else None
            future = self.on_spin_thread(client.send_goal_async, goal, feedback_callback=callback)
            handle = _wait_future(future, timeout_s, f"action {action} goal")
            if not handle.accepted:
                _wait_until(lambda: bool(reasons), 2.0)
                return reasons[0] if reasons else "rejected by the trajectory generator (no reason received)"
            result_future = self.on_spin_thread(handle.get_result_async)
            return _wait_future(result_future, timeout_s, f"action {action} result").result
        finally:
            client.destroy()
            self.node.destroy_subscription(rejections)

    def start(self, timeout_s: float = 10.0, generator: str = GENERATOR) -> None:
        from std_srvs.srv import Trigger

        service = f"{generator}/start"
        response = self._call(self._client(Trigger, service), Trigger.Request(), service, timeout_s)
        if not response.success:
            raise RunError(f"{service}: {response.message}")

    def close(self) -> None:
        import rclpy

        self._running = False
        self._thread.join(timeout=5.0)
        self._executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        if self._owns_context:
            rclpy.try_shutdown()


def _wait_until(condition: Callable[[], bool], timeout_s: float, poll_s: float = 0.002) -> bool:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(poll_s)
    return True


def _wait_matched(subscription: Subscription, timeout_s: float) -> None:
    """Wait until ``subscription`` has matched a publisher (a message sent before would be lost)."""
    _wait_until(lambda: subscription.get_publisher_count() > 0, timeout_s)


def _wait_future(future: Future, timeout_s: float, what: str) -> Any:
    if not _wait_until(future.done, timeout_s):
        raise RunError(f"{what}: nothing within {timeout_s:g} s")
    return future.result()


def _fill_move(msg: MoveService.Request | MoveAction.Goal | MoveGoal, request: MoveRequest) -> None:
    msg.move_id = request.move_id
    msg.axes = list(request.axes)
    msg.targets = [float(t) for t in request.targets]
    msg.duration_s = float(request.duration_s)
    msg.polynomial_order = int(request.order)
    msg.start_tick = int(request.start_tick)


@dataclass
class RosRun:
    """What a ROS run produced."""

    scenario: str
    run_dir: Path
    bag: Path
    domain: int
    sim_seconds: float
    wall_seconds: float  # the plant's lockstep loop, from the first input to the last
    total_wall_seconds: float  # launch to bag closed
    steps: int  # T_y steps the plant made
    metrics: dict = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    plants: dict[str, dict[str, str]] = field(default_factory=dict)  # the DONE line of each plant simulator
    inputs: dict[str, dict] = field(default_factory=dict)  # per input: max |u| and the actuator limit
    warnings: list[str] = field(default_factory=list)  # intersample errors, inputs beyond their limits
    sync: dict | None = None  # y_m - y_s of a master-slave pair (analysis.sync_metrics)

    first_input_boot_s: float = 0.0  # CLOCK_BOOTTIME of the first lockstep tick (the earliest plant)
    launched_boot_s: float = 0.0  # CLOCK_BOOTTIME when run_ros began to launch the cell
    layout: str = DEFAULT_LAYOUT
    last_tick_boot_s: float = 0.0  # CLOCK_BOOTTIME of the last tick (the latest plant)
    startup_cpu_s: dict[str, float] = field(default_factory=dict)  # per process: CPU s used when all were ready

    def startup_s(self) -> float:
        """From the launch of the cell (run folder, domain, processes, their imports) to the first lockstep tick."""
        return self.first_input_boot_s - self.launched_boot_s

    def command_startup_s(self) -> float:
        """From this command's start to the first lockstep tick (process start: /proc, so its own imports count)."""
        return self.first_input_boot_s - process_start_boot_s()

    def shutdown_s(self) -> float:
        """From the last lockstep tick to now (call it where the command exits)."""
        return time.clock_gettime(time.CLOCK_BOOTTIME) - self.last_tick_boot_s

    @property
    def real_time_factor(self) -> float:
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else float("inf")

    @property
    def wall_per_step_s(self) -> float:
        return self.wall_seconds / self.steps if self.steps else float("nan")


def process_start_boot_s() -> float:
    """When this process started, in seconds of ``CLOCK_BOOTTIME`` (``/proc/self/stat`` field 22)."""
    fields = proc_stat_fields("self")
    assert fields is not None  # a running process has its own
    return int(fields[19]) / os.sysconf("SC_CLK_TCK")


def plant_labels(scenario: Scenario) -> list[str]:
    """The launcher labels of the plant simulators (``plant_simulator`` in the short form)."""
    return [NodeSpec("plant_simulator", PLANT_MODULE, namespace=scenario.node_namespace(p)).label
            for p in scenario.plants]


def _done_fields(line: str) -> dict[str, str]:
    """The ``key=value`` fields of a ``DONE <node> ...`` line."""
    return dict(item.split("=", 1) for item in line.split()[2:] if "=" in item)


class StoppedAtTick(KeyboardInterrupt):
    """A run stopped by Ctrl-C (or SIGTERM) at a tick every plant ran to; the bag holds every topic up to it."""

    def __init__(self, tick: int, time_s: float) -> None:
        super().__init__(f"stopped at tick {tick} ({time_s:.6g} s)")
        self.tick, self.time_s = tick, time_s


class StopTimeout(RunError):
    """The plants did not agree on a stop tick in time: the caller stops the cell where it stands."""


def stop_at_a_tick(cell: Cell, scenario: Scenario, duration_ticks: int | None, hold_timeout_s: float = 20.0,
                   complete_timeout_s: float = 30.0) -> int:
    """A stop is a tick (:mod:`stage_cell.launch.stop_tick`): ask every plant to hold, choose the stop tick, wait
    until the recorder holds every topic up to it; returns it (at most ``duration_ticks``, the run's end, None for
    an open-ended run). The caller then stops the processes.

    A plant that has finished its run counts as holding at its last tick. Raises :class:`StopTimeout` when
    not every plant holds within ``hold_timeout_s`` (a plant that waits for a stalled controller looks for the
    request only after its next log block), :class:`RunError` when the recorder does not complete, and
    :class:`~stage_cell.launcher.CellError` when a node dies meanwhile; a Ctrl-C (``KeyboardInterrupt``)
    passes through: the caller stops at once.
    """
    from stage_cell.launch.stop_tick import Held, StopFolder, stop_tick

    folder = StopFolder(cell.run_dir / "stop")
    folder.request("user")
    labels = dict(zip(scenario.plants, plant_labels(scenario), strict=True))
    deadline = time.monotonic() + hold_timeout_s
    while True:
        held = folder.held()
        for plant, label in labels.items():
            if plant not in held:
                try:
                    line = cell.wait_for_line(label, "DONE plant_simulator", timeout_s=0.0)
                except TimeoutError:
                    continue
                held[plant] = Held(plant, int(_done_fields(line)["ticks"]), 1)
        if len(held) == len(labels):
            break
        if time.monotonic() > deadline:
            waiting = [p for p in labels if p not in held]
            raise StopTimeout(f"no stop tick within {hold_timeout_s:g} s: plant(s) {waiting} did not hold "
                              f"(held: {', '.join(f'{h.plant} at tick {h.tick}' for h in held.values()) or 'none'})")
        time.sleep(0.01)
    tick = stop_tick(list(held.values()))
    if duration_ticks is not None:
        tick = min(tick, duration_ticks)
    folder.decide(tick, "user")
    # every plant's DONE line, then the recorder's COMPLETE: the plant publishes its last blocks before it says
    # DONE, so the recorder may complete first, and a stop then would cut the DONE line off
    deadline = time.monotonic() + complete_timeout_s
    for label in labels.values():
        try:
            cell.wait_for_line(label, "DONE plant_simulator", timeout_s=max(0.0, deadline - time.monotonic()))
        except TimeoutError:
            raise RunError(f"{label} did not reach the stop tick {tick} within {complete_timeout_s:g} s") from None
    wait_recorded(cell, max(1.0, deadline - time.monotonic()))
    return tick


def _say_live_view(cell: Cell, options: CellOptions) -> None:
    """Where the live view serves, on stderr (stdout is a run's JSON), when the cell has one."""
    if options.live_port is not None:
        print(f"live view: {live_view_url(cell)} (Foxglove: Open connection, Foxglove WebSocket)", file=sys.stderr,
              flush=True)


def live_view_url(cell: Cell, timeout_s: float = 10.0) -> str:
    """The URL the live view serves on (its ``LIVE ws://HOST:PORT ...`` line; it says it before ``READY``)."""
    return cell.wait_for_line("live_view", "LIVE ", timeout_s).split()[1]


def wait_recorded(cell: Cell, timeout_s: float = 30.0) -> str:
    """Wait for the recorder's ``COMPLETE`` line: every topic is in the bag to the run's last tick.

    The plants stay up after their last tick so that the reliable topics deliver everything;
    this is the moment to stop the cell (docs/ros_cell.md, "End of a run").
    """
    try:
        return cell.wait_for_line("bag_recorder", "COMPLETE bag_recorder", timeout_s)
    except TimeoutError:
        raise RunError(f"the recorder did not hold every topic to the last tick within {timeout_s:g} s "
                       f"after the plants finished") from None


def _client_before_start(tick_s: float, watch_clock: bool, generators: list[str], start: bool) -> CellClient:
    """The run's client, made before the cell starts: its DDS discovery of the generators' services (``~/move``,
    ``~/start``) then overlaps their start-up instead of following it (measured: 1.5 s per service after)."""
    from stage_interfaces.srv import Move
    from std_srvs.srv import Trigger

    client = CellClient(tick_s, watch_clock=watch_clock)
    for generator in generators:
        client.expect_service(Move, f"{generator}/move")
        if start:
            client.expect_service(Trigger, f"{generator}/start")
    return client


def _wait_until_recorded(cell: Cell, scenario: Scenario, labels: list[str], client: CellClient | None,
                         report: Callable[[float], None]) -> dict[str, dict[str, str]]:
    """Every plant's ``DONE`` line (its fields, by label), then the recorder's ``COMPLETE``; ``report(sim_s)`` a few
    times a second while the plants run (with a client that watches the clock)."""
    budget = max(120.0, 20.0 * scenario.duration_ticks * float(scenario.T_u))
    deadline = time.monotonic() + budget
    done: dict[str, dict[str, str]] = {}
    for label in labels:
        while True:
            try:
                line = cell.wait_for_line(label, "DONE plant_simulator", timeout_s=0.25)
                break
            except TimeoutError:
                if time.monotonic() > deadline:
                    raise RunError(f"{label} did not finish within {budget:g} s") from None
                if client is not None:
                    report(client.sim_time_s)
        done[label] = _done_fields(line)
    wait_recorded(cell)
    return done


def run_ros(  # noqa: C901 - one run in order: start, send the moves, wait for every plant, stop, analyze
    scenario: Scenario,
    runs_root: Path,
    options: CellOptions | None = None,
    progress: Callable[[float, float, int, int], None] | None = None,
) -> RosRun:
    """Run ``scenario`` through the cell; returns where the bag is and its metrics.

    ``progress(sim_s, wall_s, moves_done, moves_total)`` is called a few times a second
    when given (it needs a ``/clock`` subscription in this process). Raises
    :class:`~stage_cell.launcher.CellError` when a node dies and :class:`RunError` when a
    move is rejected or a plant does not finish; the cell is stopped and the bag closed
    in every case.
    """
    from stage_cell.analysis import input_summary, load_run, run_metrics, sync_metrics

    ensure_rclpy()
    options = options or CellOptions(commanded=is_commanded(scenario))
    run_dir = make_run_dir(Path(runs_root), scenario.name)
    bag = run_dir / "bag"
    commanded = commanded_blocks(scenario) if options.commanded else []
    generators = [generator_node(scenario, name) for name in scenario.schedule.references()]
    started, launched_boot = time.monotonic(), time.clock_gettime(time.CLOCK_BOOTTIME)
    tick_s = scenario.T_u
    labels = plant_labels(scenario)
    client = None
    done: dict[str, dict[str, str]] = {}
    # a domain of its own unless ROS_DOMAIN_ID is set (this process and the nodes it starts; put back after)
    lease = lease_domain(scenario.name, run_dir, options.network)
    lease.apply()
    if lease.exposed:
        print(lease.describe(), file=sys.stderr, flush=True)
    try:
        if commanded or options.commanded or progress is not None:
            client = _client_before_start(tick_s, progress is not None, generators, options.commanded)
        nodes = cell_nodes(scenario, bag, options)
        with off_the_lockstep_cpus(nodes), Cell(nodes, run_dir, ready_timeout_s=options.startup_timeout_s) as cell:
            _say_live_view(cell, options)
            ends: list[int] = []
            for name in commanded:
                generator = generator_node(scenario, name)
                for request in requests_for_trajectory(scenario.blocks[name]):
                    response = client.move(request, generator=generator)
                    if not response.accepted:
                        raise RunError(f"move {request.move_id!r} of {name} in scenario {scenario.name} rejected: "
                                       f"{response.reason}")
                    ends.append(int(response.end_tick))
            if options.commanded:
                for generator in generators:
                    client.start(generator=generator)
            try:
                def report(sim: float) -> None:
                    if progress is not None:
                        progress(sim, time.monotonic() - started, sum(1 for end in ends if end * tick_s <= sim),
                                 len(ends))

                done = _wait_until_recorded(cell, scenario, labels, client, report)
            except KeyboardInterrupt:  # a stop is a tick; a second Ctrl-C (or no agreement) stops where it stands
                try:
                    tick = stop_at_a_tick(cell, scenario, scenario.duration_ticks)
                except StopTimeout as exc:
                    print(f"warning: {exc}; stopping where it stands", file=sys.stderr, flush=True)
                    raise KeyboardInterrupt from None
                cell.stop(together=True)
                raise StoppedAtTick(tick, tick * tick_s) from None
            cell.stop(together=True)  # the bag holds everything: no need to stop the recorder last
            if client is not None:
                client.close()
                client = None
    finally:
        if client is not None:
            client.close()
        lease.release()
    total_wall = time.monotonic() - started
    run = load_run(bag)
    metrics = run_metrics(run)
    inputs, warnings = input_summary(run, metrics)
    sync = sync_metrics(run)
    # the slowest plant's loop time, from the first input on: steps - 1 round trips
    slowest = max(done.values(), key=lambda d: float(d.get("loop_wall_s", total_wall)))
    steps = max(int(slowest.get("steps", 1)) - 1, 0)
    return RosRun(
        scenario=scenario.name, run_dir=run_dir, bag=bag, domain=lease.domain,
        sim_seconds=scenario.duration_ticks * tick_s,
        wall_seconds=float(slowest.get("loop_wall_s", total_wall)),
        total_wall_seconds=total_wall, steps=steps,
        metrics=metrics, sync=sync, problems=list(run.problems),
        plants={label: dict(line) for label, line in done.items()}, inputs=inputs, warnings=warnings,
        first_input_boot_s=min(float(d.get("first_input_boot_s", 0.0)) for d in done.values()),
        launched_boot_s=launched_boot, layout=options.layout,
        last_tick_boot_s=max(float(d.get("last_tick_boot_s", 0.0)) for d in done.values()),
        startup_cpu_s=dict(cell.ready_cpu_s),
    )


def print_progress_line(sim_s: float, wall_s: float, moves_done: int, moves_total: int) -> None:
    """A one-line, self-overwriting progress display on stderr."""
    rtf = sim_s / wall_s if wall_s > 0 else 0.0
    moves = f", moves {moves_done}/{moves_total}" if moves_total else ""
    sys.stderr.write(f"\r  simulated {sim_s:8.3f} s, real-time factor {rtf:6.3f}{moves}   ")
    sys.stderr.flush()
