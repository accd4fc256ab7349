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
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from stage_cell.blocks.moves import COMMANDED_KINDS, MoveRequest, requests_for_scenario
from stage_cell.launcher import Cell, CellError, NodeSpec, make_run_dir
from stage_cell.scenario import Scenario, build_blocks

NODE_MODULES: dict[str, str] = {
    "plant_simulator": "stage_cell.nodes.plant_simulator",
    "trajectory_generator": "stage_cell.nodes.trajectory_generator",
    "ptc_feedforward": "stage_cell.nodes.ptc_feedforward",
    "feedback": "stage_cell.nodes.feedback",
    "bag_recorder": "stage_cell.nodes.bag_recorder",
}
MOVE_SERVICE = "/trajectory_generator/move"
MOVE_ACTION = "/trajectory_generator/move"
START_SERVICE = "/trajectory_generator/start"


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


def cpu_sets(pin: bool) -> tuple[tuple[int, ...] | None, tuple[int, ...] | None]:
    """CPUs for the lockstep pair (plant, feedback) and for the other nodes.

    The critical path is one round trip per T_y between the plant and the feedback
    node. Waking a process on another core costs more than the round trip itself on
    a small VM (here: 0.14-0.27 ms per lean round trip on one core, 0.35-0.63 ms across two), so
    the pair shares one core and everything off the critical path (trajectory,
    feedforward, recorder) runs on the others. With fewer than two CPUs, or
    ``pin=False``, nothing is pinned.
    """
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if not pin or len(cpus) < 2:
        return None, None
    return (cpus[0],), tuple(cpus[1:])


def run_metadata(scenario: Scenario, duration_ticks: int | None, engine: str = "ros") -> dict:
    """The ``custom_data["stage_cell.run"]`` object of docs/ros_cell.md (``duration_ticks`` None: open-ended)."""
    plant, trajectory, feedforward, _ = build_blocks(scenario)
    return {
        "scenario": scenario.name,
        "scenario_file": str(scenario.file),
        "engine": engine,
        "T_u_s": scenario.periods.T_u,
        "n_y": scenario.periods.n_y,
        "n_r": scenario.periods.n_r,
        "frame_ticks": feedforward.frame_ticks,
        "duration_ticks": duration_ticks,
        "tracked_outputs": list(scenario.tracked_outputs),
        "tolerances": {k: float(v) for k, v in scenario.tolerances.items()},
        "settle_start_tick": trajectory.end_of_motion_tick,
        "inputs": list(plant.input_names),
        "outputs": list(plant.output_names),
        "states": list(plant.state_names),
    }


def is_commanded(scenario: Scenario) -> bool:
    """Whether ``stagecell run --engine ros`` sends this scenario's trajectory as moves."""
    kind = scenario.extra.get("trajectory_spec", {}).get("kind")
    return kind in COMMANDED_KINDS and bool(requests_for_scenario(scenario))


def cell_nodes(scenario: Scenario, bag_path: Path, options: CellOptions) -> list[NodeSpec]:
    """The node processes of a cell running ``scenario`` and their ``ros__parameters``."""
    duration = 0 if options.interactive else scenario.duration_ticks
    common = {"scenario_file": str(scenario.file), "duration_ticks": duration, "use_sim_time": True}
    timeouts = {"startup_timeout_s": options.startup_timeout_s}
    metadata = run_metadata(scenario, None if options.interactive else duration)
    critical, others = cpu_sets(options.pin_cpus)
    if options.interactive:
        metadata["settle_start_tick"] = 0
    return [
        NodeSpec("bag_recorder", NODE_MODULES["bag_recorder"], {
            "bag_path": str(bag_path), "run_metadata": json.dumps(metadata), "use_sim_time": True,
        }, stop_last=True, cpus=others),
        NodeSpec("plant_simulator", NODE_MODULES["plant_simulator"], {
            **common, **timeouts, "input_timeout_s": options.timeout_s,
            "max_real_time_factor": float(options.max_real_time_factor),
            # the recorder and the trajectory generator (action feedback) take the truth
            "truth_subscribers": 2, "log_subscribers": 1,
        }, cpus=critical),
        NodeSpec("trajectory_generator", NODE_MODULES["trajectory_generator"], {
            **common, **timeouts,
            "programmed": not (options.commanded or options.interactive),
            "autostart": not options.commanded,
            "reference_subscribers": 2,  # ptc_feedforward and the recorder
        }, cpus=others),
        NodeSpec("ptc_feedforward", NODE_MODULES["ptc_feedforward"], {
            **common, **timeouts, "timeout_s": options.timeout_s,
            "feedforward_subscribers": 2,  # feedback and the recorder
        }, cpus=others),
        NodeSpec("feedback", NODE_MODULES["feedback"], {
            **common, **timeouts, "timeout_s": options.timeout_s, "log_subscribers": 1,
        }, cpus=critical),
    ]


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

    def _on_clock(self, msg) -> None:  # noqa: ANN001
        self.sim_time_s = msg.clock.sec + msg.clock.nanosec * 1e-9

    def _wait_service(self, client, name: str, timeout_s: float) -> None:  # noqa: ANN001
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise RunError(f"service {name} not available within {timeout_s:g} s (is the cell running?)")

    def _call(self, client, request, name: str, timeout_s: float):  # noqa: ANN001, ANN201
        self._wait_service(client, name, timeout_s)
        future = client.call_async(request)
        deadline = time.monotonic() + timeout_s
        while not future.done():
            if time.monotonic() > deadline:
                raise RunError(f"service {name}: no response within {timeout_s:g} s")
            time.sleep(0.005)
        if future.exception() is not None:
            raise RunError(f"service {name}: {future.exception()}")
        return future.result()

    def move(self, request: MoveRequest, timeout_s: float = 10.0):  # noqa: ANN201 - Move.Response
        """Send a move over the ``~/move`` service; returns the response (accepted, reason, ticks)."""
        from stage_interfaces.srv import Move

        client = self.node.create_client(Move, MOVE_SERVICE)
        try:
            msg = Move.Request()
            _fill_move(msg, request)
            return self._call(client, msg, MOVE_SERVICE, timeout_s)
        finally:
            self.node.destroy_client(client)

    def move_goal(self, request: MoveRequest, timeout_s: float = 10.0) -> None:
        """Publish a fire-and-forget ``MoveGoal`` (waits until the generator has matched the topic)."""
        from stage_interfaces.msg import MoveGoal

        from stage_cell.bag import TOPIC_MOVE_GOAL

        publisher = self.node.create_publisher(MoveGoal, TOPIC_MOVE_GOAL, 10)
        deadline = time.monotonic() + timeout_s
        while publisher.get_subscription_count() < 1:
            if time.monotonic() > deadline:
                raise RunError(f"nobody subscribes to {TOPIC_MOVE_GOAL} within {timeout_s:g} s (is the cell running?)")
            time.sleep(0.01)
        msg = MoveGoal()
        _fill_move(msg, request)
        publisher.publish(msg)
        time.sleep(0.2)  # let DDS deliver before the publisher goes away
        self.node.destroy_publisher(publisher)

    def move_action(
        self, request: MoveRequest, timeout_s: float, on_feedback: Callable[[object], None] | None = None,
    ):  # noqa: ANN201 - (accepted by the server, Move.Result)
        """Send a move as an action goal and wait for its result (feedback to ``on_feedback``)."""
        from rclpy.action import ActionClient
        from stage_interfaces.action import Move

        client = ActionClient(self.node, Move, MOVE_ACTION)
        try:
            if not client.wait_for_server(timeout_sec=min(timeout_s, 10.0)):
                raise RunError(f"action {MOVE_ACTION} not available (is the cell running?)")
            goal = Move.Goal()
            _fill_move(goal, request)
            callback = (lambda fb: on_feedback(fb.feedback)) if on_feedback else None
            future = client.send_goal_async(goal, feedback_callback=callback)
            handle = _wait_future(future, timeout_s, f"action {MOVE_ACTION} goal")
            result_future = handle.get_result_async()
            return _wait_future(result_future, timeout_s, f"action {MOVE_ACTION} result").result
        finally:
            client.destroy()

    def start(self, timeout_s: float = 10.0) -> None:
        from std_srvs.srv import Trigger

        client = self.node.create_client(Trigger, START_SERVICE)
        try:
            response = self._call(client, Trigger.Request(), START_SERVICE, timeout_s)
        finally:
            self.node.destroy_client(client)
        if not response.success:
            raise RunError(f"{START_SERVICE}: {response.message}")

    def close(self) -> None:
        import rclpy

        self._running = False
        self._thread.join(timeout=5.0)
        self._executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        if self._owns_context:
            rclpy.try_shutdown()


def _wait_future(future, timeout_s: float, what: str):  # noqa: ANN001, ANN202
    deadline = time.monotonic() + timeout_s
    while not future.done():
        if time.monotonic() > deadline:
            raise RunError(f"{what}: nothing within {timeout_s:g} s")
        time.sleep(0.01)
    return future.result()


def _fill_move(msg, request: MoveRequest) -> None:  # noqa: ANN001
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
    sim_seconds: float
    wall_seconds: float  # the plant's lockstep loop, from the first input to the last
    total_wall_seconds: float  # launch to bag closed
    steps: int  # T_y steps the plant made
    metrics: dict = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)

    @property
    def real_time_factor(self) -> float:
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else float("inf")

    @property
    def wall_per_step_s(self) -> float:
        return self.wall_seconds / self.steps if self.steps else float("nan")


def _plant_done(cell: Cell) -> dict[str, str]:
    """The ``DONE plant_simulator key=value ...`` line of the plant's log, as a dict."""
    for line in reversed(cell.last_lines("plant_simulator", 50)):
        if line.startswith("DONE plant_simulator"):
            return dict(item.split("=", 1) for item in line.split()[2:] if "=" in item)
    return {}


def run_ros(
    scenario: Scenario,
    runs_root: Path,
    options: CellOptions | None = None,
    progress: Callable[[float, float, int, int], None] | None = None,
) -> RosRun:
    """Run ``scenario`` through the cell; returns where the bag is and its metrics.

    ``progress(sim_s, wall_s, moves_done, moves_total)`` is called a few times a second
    when given (it needs a ``/clock`` subscription in this process). Raises
    :class:`~stage_cell.launcher.CellError` when a node dies and :class:`RunError` when a
    move is rejected or the plant does not finish; the cell is stopped and the bag closed
    in every case.
    """
    from stage_cell.analysis import load_run, run_metrics

    ensure_rclpy()
    options = options or CellOptions(commanded=is_commanded(scenario))
    run_dir = make_run_dir(Path(runs_root), scenario.name)
    bag = run_dir / "bag"
    requests = requests_for_scenario(scenario) if options.commanded else []
    started = time.monotonic()
    tick_s = scenario.periods.T_u
    client = None
    try:
        with Cell(cell_nodes(scenario, bag, options), run_dir, ready_timeout_s=options.startup_timeout_s) as cell:
            if requests or progress is not None:
                client = CellClient(tick_s, watch_clock=progress is not None)
            ends: list[int] = []
            for request in requests:
                response = client.move(request)
                if not response.accepted:
                    raise RunError(f"move {request.move_id!r} of scenario {scenario.name} rejected: {response.reason}")
                ends.append(int(response.end_tick))
            if options.commanded:
                client.start()
            budget = max(120.0, 20.0 * scenario.duration_ticks * tick_s)
            deadline = time.monotonic() + budget
            while True:
                try:
                    rc = cell.wait_for("plant_simulator", timeout_s=0.25)
                    break
                except TimeoutError:
                    if time.monotonic() > deadline:
                        raise RunError(f"plant_simulator did not finish within {budget:g} s") from None
                    if progress is not None:
                        sim = client.sim_time_s
                        done = sum(1 for end in ends if end * tick_s <= sim)
                        progress(sim, time.monotonic() - started, done, len(ends))
            if rc != 0:
                raise CellError("plant_simulator", rc, cell.last_lines("plant_simulator"))
            done_line = _plant_done(cell)
            if client is not None:
                client.close()
                client = None
    finally:
        if client is not None:
            client.close()
    total_wall = time.monotonic() - started
    run = load_run(bag)
    # the plant's loop time runs from the first input on: steps - 1 round trips
    steps = max(int(done_line.get("steps", scenario.duration_ticks // scenario.periods.n_y)) - 1, 0)
    return RosRun(
        scenario=scenario.name, run_dir=run_dir, bag=bag,
        sim_seconds=scenario.duration_ticks * tick_s,
        wall_seconds=float(done_line.get("loop_wall_s", total_wall)),
        total_wall_seconds=total_wall, steps=steps,
        metrics=run_metrics(run), problems=list(run.problems),
    )


def print_progress_line(sim_s: float, wall_s: float, moves_done: int, moves_total: int) -> None:
    """A one-line, self-overwriting progress display on stderr."""
    rtf = sim_s / wall_s if wall_s > 0 else 0.0
    moves = f", moves {moves_done}/{moves_total}" if moves_total else ""
    sys.stderr.write(f"\r  simulated {sim_s:8.3f} s, real-time factor {rtf:6.3f}{moves}   ")
    sys.stderr.flush()
