"""ptc_feedforward: one feedforward block of the scenario, reference chunks in, feedforward chunks out.

Each message on the reference topic of its trajectory block (``/stage/reference`` in the
short form) is one chunk of 64 frames (64 n_r + 1 ticks of reference derivatives,
docs/ros_cell.md); the node runs
:meth:`~stage_cell.blocks.feedforward.FeedforwardBlock.step_chunk` on it, exactly as the
offline engine does, and publishes ``u_o`` and the nominal signals (``y_o``, ``omega_o``,
...) for the chunk's ticks on its feedforward topic (``/stage/feedforward``). Chunks must
arrive in order; a gap or a repeat ends the node with an error. Between chunks it waits until its
plant's clock topic has stood still for twice ``timeout_s``: its stream runs ahead of the plant (the
trajectory generator publishes a chunk when the plant's clock gets near it), so a wait counted from
its start would end while the lockstep still moves, slowly (``--max-real-time-factor``), or before the
stalled lockstep's own timeout, and the plant, which names the stalled controller, would not get to say
so. The plant publishes its clock before it waits (:class:`~stage_cell.nodes.common.PlantClock`), so
that holds while the plant's clock period in wall time (``clock_period_s`` over the real-time factor)
is below ``timeout_s``.

A block whose reference is a synchronizer (000 Ch. 3, Ver. 4) works frame by frame instead:
each sample on the synchronizer's topic is the target state of a frame boundary, the one of the
end of frame i arriving during its first tick, and the node publishes frame i's ``n_r`` rows as
soon as it has it (:class:`~stage_cell.blocks.feedforward.StreamedFeedforward`).

Parameters: ``scenario_file``; ``block`` (default: the only feedforward block);
``duration_ticks``; ``timeout_s``; ``startup_timeout_s``; ``feedforward_subscribers``.
"""

from __future__ import annotations

import sys
from contextlib import ExitStack
from typing import TYPE_CHECKING

import numpy as np

from stage_cell.channels import PORT_FEEDFORWARD
from stage_cell.nodes.common import (
    BlockWriter,
    Body,
    LeanReceiver,
    NodeFailure,
    announce_ready,
    block_array,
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

    from stage_cell.kinds.base import BlockSpec
    from stage_cell.scenario import Scenario

NAME = "ptc_feedforward"
MODULE = "stage_cell.nodes.ptc_feedforward"  # as the kinds name it (``__name__`` is ``__main__`` under -m)
#: The preview chain waits this many lockstep timeouts between chunks (see the module docstring).
PREVIEW_TIMEOUT_FACTOR = 2.0


def body(node: Node, stack: ExitStack) -> Body:

    from rosgraph_msgs.msg import Clock

    from stage_cell.blocks.trajectory import TrajectoryBlock

    scenario, spec = load_block(node, MODULE)
    if scenario.schedule.chain(spec.name).streamed:
        return (yield from _run_streamed(node, stack, scenario, spec))
    name = spec.name
    trajectory = scenario.blocks[spec.reference]
    tick_s = scenario.tick_s
    duration = declare(node, "duration_ticks", -1)
    total = scenario.duration_ticks if duration < 0 else (duration or None)
    timeout = declare(node, "timeout_s", 10.0)
    startup_timeout = declare(node, "startup_timeout_s", 60.0)
    subscribers = declare(node, "feedforward_subscribers", 1)
    feedforward = scenario.build(name)
    chunk_frames = TrajectoryBlock.CHUNK_FRAMES
    chunk_ticks = chunk_frames * spec.period_ticks
    axes = trajectory.axes
    order = trajectory.max_order
    reference_channels = trajectory.channels
    channels = feedforward.channel_names
    # its declared ports (kinds.feedforward.ports) on the topics the schedule joined them to
    ports = open_ports(node, scenario, name)
    (reference_edge,) = ports.edges
    reference_topic = reference_edge.topic
    pub = ports.publisher(PORT_FEEDFORWARD)
    (sub,) = ports.subscriptions
    # the lockstep's progress (see the module docstring); QoS as the plant publishes it (PlantClock)
    clock = node.create_subscription(Clock, scenario.clock_topics(spec.plant)[0], lambda _m: None, 10)
    receiver = LeanReceiver(node, [sub, clock])
    announce_ready(node.get_name())
    yield from wait_for_subscribers(node, [(pub, subscribers)], startup_timeout)
    chunk = 0
    while total is None or chunk * chunk_ticks < total:
        first = chunk * chunk_ticks
        limit = startup_timeout if chunk == 0 else PREVIEW_TIMEOUT_FACTOR * timeout
        msg = yield from receiver.receive(sub, limit, f"{reference_topic} tick {first}", progress=clock)
        if msg.tick != first or msg.num_samples != chunk_ticks + 1:
            raise NodeFailure(
                f"{reference_topic}: got {msg.num_samples} samples from tick {msg.tick}, expected the chunk of "
                f"{chunk_ticks + 1} samples from tick {first}"
            )
        if tuple(msg.channel_names) != reference_channels:
            raise NodeFailure(f"{reference_topic}: channels {list(msg.channel_names)}, "
                              f"expected {list(reference_channels)}")
        data = block_array(msg, len(reference_channels))
        width = order + 1
        reference = {axis: data[:, i * width:(i + 1) * width] for i, axis in enumerate(axes)}
        frames = feedforward.step_chunk(reference, chunk_frames)
        pub.publish(make_block(first, 1, channels, np.hstack([frames.inputs, frames.nominal]), tick_s))
        chunk += 1
    print(f"DONE {NAME} chunks={chunk}", flush=True)
    return (yield from idle(receiver))  # stay up until stopped


def _run_streamed(node: Node, stack: ExitStack, scenario: Scenario, spec: BlockSpec) -> Body:
    """One frame per synchronizer sample of a frame's end (see the module docstring)."""

    from stage_cell.blocks.feedforward import StreamedFeedforward

    source = scenario.blocks[spec.reference]
    duration = declare(node, "duration_ticks", -1)
    total = scenario.duration_ticks if duration < 0 else (duration or None)
    timeout = declare(node, "timeout_s", 10.0)
    startup_timeout = declare(node, "startup_timeout_s", 60.0)
    subscribers = declare(node, "feedforward_subscribers", 1)
    block = scenario.build(spec.name)
    streamed = StreamedFeedforward(block, source.axes[0])
    layout = block.channel_names
    # its declared ports (kinds.feedforward.ports): the synchronizer's stream in, its frames out
    ports = open_ports(node, scenario, spec.name)
    (reference_edge,) = ports.edges
    reference_topic = reference_edge.topic
    pub = ports.publisher(PORT_FEEDFORWARD)
    (sub,) = ports.subscriptions
    receiver = LeanReceiver(node, [sub])
    announce_ready(node.get_name())
    yield from wait_for_subscribers(node, [(pub, subscribers)], startup_timeout)
    writer = BlockWriter(layout, 1, scenario.tick_s)  # one message refilled per frame (hot path)
    frames = 0
    while total is None or streamed.next_frame_tick < total:
        while not streamed.ready:
            what = f"{reference_topic} tick {streamed.next_frame_tick + streamed.frame_ticks}"
            msg = yield from receiver.receive(sub, startup_timeout if frames == 0 else timeout, what)
            if tuple(msg.channel_names) != source.channels or msg.num_samples != 1:
                raise NodeFailure(f"{reference_topic}: {msg.num_samples} samples of {list(msg.channel_names)}, "
                                  f"expected one of {list(source.channels)}")
            try:
                streamed.add_sample(msg.tick, block_array(msg, len(source.channels))[0])
            except ValueError as exc:
                raise NodeFailure(f"{reference_topic}: {exc}") from None
        first, rows = streamed.next_frame()
        pub.publish(writer.block(first, rows.ravel()))
        frames += 1
    print(f"DONE {NAME} frames={frames}", flush=True)
    return (yield from idle(receiver))  # stay up until stopped


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, body, argv)


if __name__ == "__main__":
    sys.exit(main())
