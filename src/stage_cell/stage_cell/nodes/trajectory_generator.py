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
0: unlimited); ``reference_subscribers``; ``move_log_subscribers`` (the recorder: a move is accepted only
once its record has somewhere to go); ``settle_window_s`` (evaluation window of an
action move after its end); ``truth_window_s`` (how much true output is kept for the
action's feedback and result, default 10 s; the trajectory's segments older than it and than every
running goal are dropped, so a long interactive run holds what its readers need and no more);
``startup_timeout_s``.

Every accepted move also goes out on the block's ``move_log`` topic (stage_interfaces/MoveRecord),
which the recorder puts in the bag for the per-move analysis.
"""

from __future__ import annotations

import sys
import time
from contextlib import ExitStack
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from stage_cell import channels
from stage_cell.nodes.common import (
    SPIN_CALLBACKS,
    Body,
    announce_ready,
    block_array,
    declare,
    load_block,
    make_block,
    reliable_qos,
    stamp_ns,
    wait_for_subscribers,
)
from stage_cell.nodes.host import run_node

if TYPE_CHECKING:  # rclpy and the rosidl types are imported where they are used (DESIGN.md)
    from rclpy.action import GoalResponse
    from rclpy.action.server import ServerGoalHandle
    from rclpy.node import Node
    from rclpy.task import Future
    from rosgraph_msgs.msg import Clock
    from stage_interfaces.action import Move as MoveAction
    from stage_interfaces.msg import MoveGoal, SampleBlock
    from stage_interfaces.srv import Move
    from std_srvs.srv import Trigger

    from stage_cell.blocks.moves import MoveDecision, MoveRequest
    from stage_cell.kinds.trajectory import TrajectorySpec
    from stage_cell.scenario import Scenario

NAME = "trajectory_generator"
MODULE = "stage_cell.nodes.trajectory_generator"  # as the kinds name it (``__name__`` is ``__main__`` under -m)


class TrajectoryGenerator:
    """The node's state and callbacks (created inside :func:`main`)."""

    def __init__(self, node: Node, scenario: Scenario, spec: TrajectorySpec, programmed: bool) -> None:
        from rosgraph_msgs.msg import Clock
        from stage_interfaces.msg import MoveGoal, MoveRecord, SampleBlock
        from stage_interfaces.srv import Move
        from std_srvs.srv import Trigger

        from stage_cell.blocks.evaluation import MoveEvaluator
        from stage_cell.blocks.moves import MoveScheduler

        self.node = node
        self.spec = spec
        self.tick_s = scenario.tick_s
        self.T_u = scenario.T_u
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
        # the move log: every accepted move as scheduled (the recorder puts it in the bag)
        self.move_log_topic = scenario.block_topic(spec.name, channels.PORT_MOVE_LOG)
        self.move_log = node.create_publisher(MoveRecord, self.move_log_topic, reliable_qos())
        # true outputs of the tracked axes, in the plant's blocks (for the action's feedback and result)
        # (bounded: the results need the settling window, and a cell may run for hours)
        self.truth_keep_ticks = round(declare(node, "truth_window_s", 10.0) / self.T_u)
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

    def _request(self, request: Move.Request | MoveAction.Goal | MoveGoal, source: str) -> MoveDecision:
        from stage_cell.blocks.moves import MoveRequest

        move = MoveRequest(
            move_id=request.move_id, axes=tuple(request.axes), targets=tuple(float(t) for t in request.targets),
            duration_s=float(request.duration_s), order=int(request.polynomial_order),
            start_tick=int(request.start_tick),
        )
        # what no reader needs any more goes first: requests then cost the queued moves, not the run's
        needed = [self.evaluator.first_tick, *(w.decision.start_tick for w in self._goals)]
        self.scheduler.forget_before(min(needed) if self.evaluator.first_tick >= 0 else 0)
        decision = self.scheduler.request(move)
        log = self.node.get_logger()
        if decision.accepted:
            log.info(f"move {move.move_id!r} accepted: ticks {decision.start_tick} .. {decision.end_tick}")
            self._log_move(move, decision, source)
        else:
            log.warn(f"move {move.move_id!r} rejected: {decision.reason}")
        return decision

    def _log_move(self, move: MoveRequest, decision: MoveDecision, source: str) -> None:
        from stage_interfaces.msg import MoveRecord

        msg = MoveRecord()
        ns = stamp_ns(decision.start_tick, self.tick_s)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        msg.move_id, msg.source = move.move_id, source
        msg.axes, msg.targets = list(move.axes), list(move.targets)
        msg.duration_s, msg.polynomial_order = move.duration_s, move.order
        msg.requested_start_tick = move.start_tick
        msg.start_tick, msg.end_tick = decision.start_tick, decision.end_tick
        msg.window_end_tick = decision.end_tick + self.settle_window_ticks
        self.move_log.publish(msg)

    def on_move(self, request: Move.Request, response: Move.Response) -> Move.Response:
        decision = self._request(request, "service")
        response.accepted = decision.accepted
        response.reason = decision.reason
        response.start_tick = decision.start_tick
        response.end_tick = decision.end_tick
        return response

    def on_move_goal(self, msg: MoveGoal) -> None:
        self._request(msg, "topic")

    def on_start(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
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
        self.evaluator.add_truth(int(msg.tick), data[:, columns])
        self.last_truth_wall = time.monotonic()
        self._update_goals()

    # ---- action -------------------------------------------------------------------------------
    #
    # ROS conventions: a goal is checked and scheduled in the goal callback, and an invalid one is
    # rejected there (its reason logged and published on ~/goal_rejections, since the action protocol
    # carries no reason for a rejection); an accepted goal's execute callback is a coroutine that waits
    # on a future the truth callback completes, publishing feedback once per truth block. Nothing sleeps
    # or polls in an executor callback, so concurrent goals cannot starve /clock or the reference stream.

    def _make_action_server(self) -> None:
        from rclpy.action import ActionServer
        from stage_interfaces.action import Move as MoveAction
        from std_msgs.msg import String

        self._action_type = MoveAction
        self._decisions: dict[int, MoveDecision] = {}  # accepted goals by id() of their request
        self._goals: list[_GoalWatch] = []
        self.rejections = self.node.create_publisher(String, "~/goal_rejections", 10)
        ActionServer(self.node, MoveAction, "~/move", execute_callback=self.execute_move,
                     goal_callback=self.on_goal)
        self.node.create_timer(1.0, self._check_stale)

    def on_goal(self, goal: MoveAction.Goal) -> GoalResponse:
        from rclpy.action import GoalResponse
        from std_msgs.msg import String

        decision = self._request(goal, "action")
        if not decision.accepted:
            self.rejections.publish(String(data=f"{goal.move_id}: {decision.reason}"))
            return GoalResponse.REJECT
        # rclpy hands the execute callback the same request object (ServerGoalHandle.request)
        self._decisions[id(goal)] = decision
        return GoalResponse.ACCEPT

    async def execute_move(self, goal_handle: ServerGoalHandle) -> MoveAction.Result:
        from rclpy.task import Future

        decision = self._decisions.pop(id(goal_handle.request))
        watch = _GoalWatch(goal_handle, decision, list(goal_handle.request.axes),
                           decision.end_tick + self.settle_window_ticks, Future())
        self._goals.append(watch)
        self._update_goals()
        outcome, reason = await watch.future
        result = self._action_type.Result()
        result.start_tick, result.end_tick = decision.start_tick, decision.end_tick
        result.final_error = list(outcome.final_error)
        result.settling_time_s = outcome.settling_time_s
        result.success = True
        result.reason = reason
        goal_handle.succeed()
        return result

    def _update_goals(self, reason: str = "") -> None:
        """Feedback for every running goal; the result of those whose settling window the truth has passed."""
        latest = self.evaluator.latest_tick
        for watch in list(self._goals):
            feedback = self._action_type.Feedback()
            feedback.tick = latest
            feedback.progress = self.evaluator.progress(latest, watch.decision.start_tick, watch.decision.end_tick)
            feedback.current_error = self.evaluator.current_error(watch.axes)
            watch.goal_handle.publish_feedback(feedback)
            if latest >= watch.window_end or reason:
                self._goals.remove(watch)
                outcome = self.evaluator.result(watch.decision.end_tick, watch.window_end, self.spec.tolerances,
                                                watch.axes)
                watch.future.set_result((outcome, reason))

    def _check_stale(self) -> None:
        if self._goals and self.evaluator.latest_tick >= 0 and time.monotonic() - self.last_truth_wall > 5.0:
            self._update_goals("the plant stopped before the settling window ended")


@dataclass
class _GoalWatch:
    """An accepted action goal waiting for the truth to pass its settling window."""

    goal_handle: ServerGoalHandle
    decision: MoveDecision
    axes: list[str]
    window_end: int
    future: Future


def body(node: Node, stack: ExitStack) -> Body:
    scenario, spec = load_block(node, MODULE)
    generator = TrajectoryGenerator(node, scenario, spec, declare(node, "programmed", True))
    subscribers = declare(node, "reference_subscribers", 1)
    move_log_subscribers = declare(node, "move_log_subscribers", 0)
    startup_timeout = declare(node, "startup_timeout_s", 60.0)
    autostart = declare(node, "autostart", True)
    announce_ready(node.get_name())
    yield from wait_for_subscribers(node, [(generator.publisher, subscribers),
                                           (generator.move_log, move_log_subscribers)], startup_timeout)
    if autostart:
        generator.started = True
        generator.publish_ahead()
    # from now on its work is callbacks, run by the host's executor in its one thread (no callback blocks:
    # the action's execute callbacks are coroutines) until SIGINT/SIGTERM, a stop (exit 0)
    yield SPIN_CALLBACKS
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, body, argv)


if __name__ == "__main__":
    sys.exit(main())
