"""feedback: one feedback block of the scenario between its plant's measurement and its input topic.

Waits for the measurement of each of its ticks k (multiples of n_y) on ``<ns>/measurement``
and for the feedforward chunks covering ticks k .. k + n_y - 1 on its feedforward topic,
runs :class:`~stage_cell.blocks.feedback.FeedbackBlock` (which buffers the feedforward by
tick, exactly as the offline engine feeds it) and publishes the input block of the inputs
it drives on its input topic: one round trip per T_y on the critical path. Measurements of
ticks that are not its own (the plant steps faster when another controller runs at a
shorter period) are skipped. The feedback part of the input goes to its ``feedback_log``
topic in blocks. Every wait has a timeout naming the topic and the tick it waited for.

With a ``reference`` (a synchronizer, 000 Ch. 3) it also waits for that stream's sample of
tick k, which the synchronizer makes from the master's signals of the same tick; without a
``feedforward`` it subscribes to none (``u_o = 0``).

Parameters: ``scenario_file``; ``block`` (default: the only feedback block);
``feedforward_channels`` (the layout of the feedforward stream, from the launcher; empty:
build the feedforward block to learn it); ``duration_ticks``; ``timeout_s``;
``startup_timeout_s``; ``log_block_ticks``; ``log_subscribers``.
"""

from __future__ import annotations

import sys
from contextlib import ExitStack
from typing import TYPE_CHECKING

from stage_cell import channels
from stage_cell.nodes.common import (
    BlockWriter,
    Body,
    LeanReceiver,
    NodeFailure,
    announce_ready,
    block_array,
    block_rows,
    declare,
    idle,
    load_block,
    make_block,
    open_ports,
    wait_for_subscribers,
)
from stage_cell.nodes.host import run_node

if TYPE_CHECKING:  # rclpy is imported where it is used (DESIGN.md)
    from rclpy.node import Node

NAME = "feedback"
MODULE = "stage_cell.nodes.feedback"  # as the kinds name it (``__name__`` is ``__main__`` under -m)


def body(node: Node, stack: ExitStack) -> Body:  # noqa: C901, PLR0915 - the node's one loop
    """The loop of a controller-role node: its block between measurement, feedforward and input.

    Every controller kind registers this node (feedback, ``attitude_controller``,
    ``coordinate_servo``): the block's kind builds the block, whose interface is
    :class:`~stage_cell.blocks.feedback.FeedbackBlock`'s, and names the DONE line.
    """
    import time

    from stage_cell.blocks.feedback import StreamError
    from stage_cell.kinds import kind_of

    scenario, spec = load_block(node, MODULE)
    kind = kind_of(spec.kind)
    name = spec.name
    tick_s, n_y = scenario.tick_s, spec.period_ticks
    duration = declare(node, "duration_ticks", -1)
    total = scenario.duration_ticks if duration < 0 else (duration or None)
    timeout = declare(node, "timeout_s", 10.0)
    startup_timeout = declare(node, "startup_timeout_s", 60.0)
    log_ticks = declare(node, "log_block_ticks", 64 * scenario.lcm_ticks)
    log_subscribers = declare(node, "log_subscribers", 0)
    declared = tuple(c for c in declare(node, "feedforward_channels", [""]) if c)
    if not spec.feedforward:
        ff_channels: tuple[str, ...] = ()
    else:
        ff_channels = declared or scenario.feedforward_channels(spec.feedforward)
    block = kind.build(spec, scenario, ff_channels)
    outputs = scenario.plants[spec.plant].config.nominal.system.output_names
    p = len(outputs)
    width = len(ff_channels)
    # its declared ports (kinds.base.controller_ports) on the topics the schedule joined them to
    ports = open_ports(node, scenario, name)
    measurement_topic = ports.edge(channels.PORT_MEASUREMENT).topic
    input_topic = ports.topic(channels.PORT_INPUT)
    pub_input = ports.publisher(channels.PORT_INPUT)
    pub_log = ports.publisher(channels.PORT_FEEDBACK_LOG)
    sub_measurement = ports.subscription(channels.PORT_MEASUREMENT)
    subscriptions = ports.subscriptions
    sub_ff = sub_target = None
    ff_topic = ""
    if spec.feedforward:
        ff_topic = ports.edge(channels.PORT_FEEDFORWARD).topic
        sub_ff = ports.subscription(channels.PORT_FEEDFORWARD)
    if spec.reference:
        target_topic = ports.edge("target").topic
        target_channels = scenario.blocks[spec.reference].channels
        sub_target = ports.subscription("target")
    receiver = LeanReceiver(node, subscriptions)
    announce_ready(node.get_name())
    # the plant and every synchronizer that follows this plant read the input
    yield from wait_for_subscribers(node, [(pub_input, scenario.schedule.subscribers(input_topic)),
                                           (pub_log, log_subscribers)],
                         startup_timeout)

    def drain_target() -> None:
        while sub_target is not None and (msg := receiver.take(sub_target)) is not None:
            if tuple(msg.channel_names) != target_channels:
                raise NodeFailure(f"{target_topic}: channels {list(msg.channel_names)}, "
                                  f"expected {list(target_channels)}")
            try:
                block.add_target(msg.tick, block_array(msg, len(target_channels)))
            except StreamError as exc:
                raise NodeFailure(f"{target_topic}: {exc}") from None

    def drain_feedforward() -> None:
        drain_target()
        while sub_ff is not None:
            msg = receiver.take(sub_ff)
            if msg is None:
                return
            if tuple(msg.channel_names) != ff_channels:
                raise NodeFailure(f"{ff_topic}: channels {list(msg.channel_names)}, expected {list(ff_channels)}")
            try:
                block.add_feedforward(msg.tick, block_array(msg, width))
            except StreamError as exc:
                raise NodeFailure(f"{ff_topic}: {exc}") from None

    log_channels = channels.feedback_channels(spec.drives)
    log_period = block.log_period_ticks
    input_writer = BlockWriter(channels.input_channels(spec.drives), 1, tick_s)
    k = 0
    log_first, log_rows = 0, []
    late = 0
    wait_s = 0.0
    loop_start = time.perf_counter()
    while total is None or k < total:
        limit = startup_timeout if k == 0 else timeout
        deadline = time.monotonic() + limit
        waited_from = time.perf_counter()
        measurement = None
        while measurement is None:
            drain_feedforward()
            msg = receiver.take(sub_measurement)
            if msg is not None:
                if msg.tick < k:
                    if msg.tick % n_y:  # a tick of a faster controller of the same plant
                        continue
                    late += 1
                    node.get_logger().error(f"{measurement_topic}: past tick {msg.tick} at tick {k}; ignored")
                    continue
                if msg.tick > k:
                    raise NodeFailure(f"{measurement_topic}: tick {msg.tick} arrived while waiting for tick {k}")
                measurement = block_rows(msg, p)[0]
                break
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise NodeFailure(f"timeout after {limit:g} s waiting for {measurement_topic} tick {k}")
            yield receiver.until(deadline)
        while block.feedforward_end < block.feedforward_needed(k):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise NodeFailure(
                    f"timeout after {limit:g} s waiting for "
                    f"{ff_topic} tick {block.feedforward_end} (needed for ticks {k} .. {k + n_y - 1})"
                )
            yield receiver.until(deadline)
            drain_feedforward()
        while block.has_target and block.target_end <= k:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise NodeFailure(f"timeout after {limit:g} s waiting for {target_topic} tick {k}")
            yield receiver.until(deadline)
            drain_feedforward()
        if k:
            wait_s += time.perf_counter() - waited_from
        u = block.step(k, measurement)
        pub_input.publish(input_writer.block(k, [v for row in u for v in row]))
        log_rows.extend(list(row) for row in block.feedback_rows)
        k += n_y
        if k - log_first >= log_ticks:
            pub_log.publish(make_block(log_first, log_period, log_channels, log_rows, tick_s))
            log_first, log_rows = k, []
    if log_rows:
        pub_log.publish(make_block(log_first, log_period, log_channels, log_rows, tick_s))
    print(f"DONE {kind.node_name} block={name} ticks={k} late_measurements={late} "
          f"loop_wall_s={time.perf_counter() - loop_start:.3f} wait_s={wait_s:.3f}", flush=True)
    # Stay up until stopped: the launcher treats a required node that exits as a failure.
    return (yield from idle(receiver, drain_feedforward))


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, body, argv)


if __name__ == "__main__":
    sys.exit(main())
