"""trajectory_generator: one trajectory block; accepts moves and publishes reference chunks ahead of its plant.

Moves come over the service ``~/move`` (accept or reject with a reason; on accept
the start and end ticks), the action ``~/move`` (feedback with progress and the
current error; result with the final error and the settling time) and the topic
``~/move_goal`` (fire and forget). They are scheduled by
:class:`~stage_cell.blocks.moves.MoveScheduler`; a rejected move changes nothing
and the cell keeps running. Reference chunks go to the block's reference topic
(``/stage/reference`` in the short form) at most ``preview_chunks`` chunks ahead of its
plant's clock topic (``/clock`` in the short form, ``/<plant>/clock`` in a graph); when no
move is active the chunks hold position, so the cell can idle.

Parameters: ``scenario_file``; ``block`` (default: the only trajectory block); ``programmed``
(start from the block's own trajectory, for profiles that are not moves); ``autostart`` (else wait for the
``~/start`` service); ``preview_chunks``; ``duration_ticks`` (-1: the scenario's,
0: unlimited); ``reference_subscribers``; ``settle_window_s`` (evaluation window of an
action move after its end); ``truth_window_s`` (how much true output is kept for the
action's feedback); ``startup_timeout_s``.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from contextlib import ExitStack
from typing import TYPE_CHECKING

import numpy as np

from stage_cell import channels
from stage_cell.nodes.common import (
    announce_ready,
    block_array,
    declare,
    load_block,
    make_block,
    reliable_qos,
    run_node,
    wait_for_subscribers,
)

if TYPE_CHECKING:  # rclpy and the rosidl types are imported where they are used (DESIGN.md)
    from rclpy.action.server import ServerGoalHandle
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from stage_interfaces.action import Move as MoveAction
    from stage_interfaces.msg import MoveGoal, SampleBlock
    from stage_interfaces.srv import Move
    from std_srvs.srv import Trigger

    from stage_cell.blocks.moves import MoveDecision
    from stage_cell.kinds.trajectory import TrajectorySpec
    from stage_cell.scenario import Scenario

NAME = "trajectory_generator"


class TrajectoryGenerator:
    """The node's state and callbacks (created inside :func:`main`)."""

    def __init__(self, node: Node, scenario: Scenario, spec: TrajectorySpec, programmed: bool) -> None:
        from rosgraph_msgs.msg import Clock
        from stage_interfaces.msg import MoveGoal, SampleBlock
        from stage_interfaces.srv import Move
        from std_srvs.srv import Trigger

        from stage_cell.blocks.evaluation import MoveEvaluator
        from stage_cell.blocks.moves import MoveScheduler

        self.node = node
        self.spec = spec
        self.tick_s = scenario.tick_s
        self.T_u = scenario.T_u
        self.lock = threading.RLock()
        self.scheduler = MoveScheduler(spec, programmed)
        duration = declare(node, "duration_ticks", -1)
        self.total = scenario.duration_ticks if duration < 0 else (duration or None)
        self.preview = max(1, declare(node, "preview_chunks", 2))
        self.settle_window_ticks = round(declare(node, "settle_window_s", 0.5) / self.T_u)
        self.started = False
        self.plant_tick = 0
        self.axes = spec.axes
        self.channels = list(spec.channels)
        qos = reliable_qos()
        self.topic = scenario.block_topic(spec.name)
        self.publisher = node.create_publisher(SampleBlock, self.topic, qos)
        # true outputs of the tracked axes, in the plant's blocks (for the action's feedback and result)
        self.truth_keep_ticks = round(declare(node, "truth_window_s", 120.0) / self.T_u)
        self.evaluator = MoveEvaluator(self.axes, self.T_u, self.truth_keep_ticks, self.scheduler.positions)
        self.last_truth_wall = time.monotonic()
        clock_topic = channels.clock_topic(scenario.namespace(spec.plant), scenario.short_form)
        node.create_subscription(Clock, clock_topic, self.on_clock, 10)
        node.create_subscription(SampleBlock, scenario.plant_topic(spec.plant, channels.PORT_TRUTH), self.on_truth,
                                 qos)
        node.create_subscription(MoveGoal, "~/move_goal", self.on_move_goal, 10)
        node.create_service(Move, "~/move", self.on_move)
        node.create_service(Trigger, "~/start", self.on_start)
        self._make_action_server()

    # ---- moves -------------------------------------------------------------------------------

    def _request(self, request: Move.Request | MoveAction.Goal | MoveGoal) -> MoveDecision:
        from stage_cell.blocks.moves import MoveRequest

        move = MoveRequest(
            move_id=request.move_id, axes=tuple(request.axes), targets=tuple(float(t) for t in request.targets),
            duration_s=float(request.duration_s), order=int(request.polynomial_order),
            start_tick=int(request.start_tick),
        )
        with self.lock:
            decision = self.scheduler.request(move)
        log = self.node.get_logger()
        if decision.accepted:
            log.info(f"move {move.move_id!r} accepted: ticks {decision.start_tick} .. {decision.end_tick}")
        else:
            log.warn(f"move {move.move_id!r} rejected: {decision.reason}")
        return decision

    def on_move(self, request: Move.Request, response: Move.Response) -> Move.Response:
        decision = self._request(request)
        response.accepted = decision.accepted
        response.reason = decision.reason
        response.start_tick = decision.start_tick
        response.end_tick = decision.end_tick
        return response

    def on_move_goal(self, msg: MoveGoal) -> None:
        self._request(msg)

    def on_start(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self.lock:
            if not self.started:
                self.started = True
                self.publish_ahead()
        response.success = True
        response.message = "started"
        return response

    # ---- publishing ---------------------------------------------------------------------------

    def on_clock(self, msg: Clock) -> None:
        ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        tick = round(ns / (self.T_u * 1e9))
        with self.lock:
            self.plant_tick = max(self.plant_tick, tick)
            if self.started:
                self.publish_ahead()

    def publish_ahead(self) -> None:
        s = self.scheduler
        while (s.chunks_published - self.preview) * s.chunk_ticks <= self.plant_tick:
            first = s.chunks_published * s.chunk_ticks
            if self.total is not None and first >= self.total:
                return
            first, reference = s.next_chunk()
            rows = np.hstack([reference[axis] for axis in self.axes])
            self.publisher.publish(make_block(first, 1, self.channels, rows, self.tick_s))

    # ---- truth, for the action's feedback and result -------------------------------------------

    def on_truth(self, msg: SampleBlock) -> None:
        names = list(msg.channel_names)
        data = block_array(msg, len(names))
        columns = [names.index(channels.OUTPUT + axis) for axis in self.axes]
        with self.lock:
            self.evaluator.add_truth(int(msg.tick), data[:, columns])
            self.last_truth_wall = time.monotonic()

    def errors_between(self, first: int, last: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reference minus true output of every axis over ticks ``first .. last`` (what the window holds)."""
        with self.lock:
            return self.evaluator.errors_between(first, last)

    # ---- action -------------------------------------------------------------------------------

    def _make_action_server(self) -> None:
        from rclpy.action import ActionServer, GoalResponse
        from rclpy.callback_groups import ReentrantCallbackGroup
        from stage_interfaces.action import Move as MoveAction

        self._action_type = MoveAction
        ActionServer(
            self.node, MoveAction, "~/move", execute_callback=self.execute_move,
            goal_callback=lambda _goal: GoalResponse.ACCEPT, callback_group=ReentrantCallbackGroup(),
        )

    def execute_move(self, goal_handle: ServerGoalHandle) -> MoveAction.Result:
        result = self._action_type.Result()
        decision = self._request(goal_handle.request)
        result.start_tick, result.end_tick = decision.start_tick, decision.end_tick
        result.final_error = [math.nan] * len(goal_handle.request.axes)
        result.settling_time_s = math.nan
        if not decision.accepted:
            result.success, result.reason = False, decision.reason
            goal_handle.abort()
            return result
        axes = list(goal_handle.request.axes)
        window_end = decision.end_tick + self.settle_window_ticks
        feedback = self._action_type.Feedback()
        while True:
            with self.lock:
                latest = self.evaluator.latest_tick
                stale = time.monotonic() - self.last_truth_wall > 5.0 and latest >= 0
                current_error = self.evaluator.current_error(axes)
            feedback.tick = latest
            feedback.progress = self.evaluator.progress(latest, decision.start_tick, decision.end_tick)
            feedback.current_error = current_error
            goal_handle.publish_feedback(feedback)
            if latest >= window_end or stale:
                break
            time.sleep(0.05)
        with self.lock:
            outcome = self.evaluator.result(decision.end_tick, window_end, self.spec.tolerances, axes)
        result.final_error = list(outcome.final_error)
        result.settling_time_s = outcome.settling_time_s
        result.success = True
        result.reason = "" if not stale else "the plant stopped before the settling window ended"
        goal_handle.succeed()
        return result


def _run(node: Node, stack: ExitStack) -> int:
    from rclpy.executors import MultiThreadedExecutor

    scenario, spec = load_block(node, "trajectory")
    generator = TrajectoryGenerator(node, scenario, spec, declare(node, "programmed", True))
    subscribers = declare(node, "reference_subscribers", 1)
    startup_timeout = declare(node, "startup_timeout_s", 60.0)
    autostart = declare(node, "autostart", True)
    announce_ready(node.get_name())
    wait_for_subscribers(node, [(generator.publisher, subscribers)], startup_timeout)
    if autostart:
        with generator.lock:
            generator.started = True
            generator.publish_ahead()
    executor = MultiThreadedExecutor(num_threads=3)
    executor.add_node(node)
    executor.spin()  # until SIGINT/SIGTERM, which run_node turns into exit 0
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, _run, argv)


if __name__ == "__main__":
    sys.exit(main())
