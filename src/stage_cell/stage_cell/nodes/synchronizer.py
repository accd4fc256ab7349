"""synchronizer: one synchronizer block between a master plant and its slave (000 Ch. 3).

At every tick k it waits for the master's measurement of tick k on ``/<master>/measurement``
and the input block its feedback published for tick k (``/<master>/input``: ``u_m[k]``, what
the master's truth plant applies ``T_dim`` later) and, where the method reads them, the
master's feedforward rows (``y_om[k]``; ``u_om`` of a prediction longer than a period). It runs
:class:`~stage_cell.blocks.synchronizer.SynchronizerBlock` and publishes the samples it makes
on its reference topic (``/<slave>/sync_reference``), one message per sample, tagged with the
tick the sample is the reference of and the stream's stride. This is one hop of the critical
path within a tick: master plant -> master feedback -> synchronizer -> slave feedforward or
feedback -> slave plant. Every wait has a timeout naming the topic and the tick.

Parameters: ``scenario_file``; ``block`` (default: the only synchronizer); ``duration_ticks``;
``timeout_s``; ``startup_timeout_s``; ``reference_subscribers``.
"""

from __future__ import annotations

import sys
import time
from contextlib import ExitStack
from typing import TYPE_CHECKING

from stage_cell import channels
from stage_cell.nodes.common import (
    BlockWriter,
    Body,
    LeanReceiver,
    NodeFailure,
    announce_ready,
    block_rows,
    declare,
    idle,
    load_block,
    open_ports,
    wait_for_subscribers,
)
from stage_cell.nodes.host import run_node

if TYPE_CHECKING:  # rclpy is imported where it is used (DESIGN.md)
    from rclpy.node import Node

NAME = "synchronizer"
MODULE = "stage_cell.nodes.synchronizer"  # as the kinds name it (``__name__`` is ``__main__`` under -m)


class _TickBuffer:
    """Rows of a tick-tagged stream by tick (messages of one or more consecutive ticks)."""

    def __init__(self, topic: str, width: int, channel_names: tuple[str, ...] | None = None) -> None:
        self.topic = topic
        self.width = width
        self.channel_names = channel_names
        self.rows: dict[int, list[float]] = {}
        self.end = 0  # one past the last tick held

    def add(self, msg: object) -> None:
        if self.channel_names is not None and tuple(msg.channel_names) != self.channel_names:
            raise NodeFailure(f"{self.topic}: channels {list(msg.channel_names)}, expected {list(self.channel_names)}")
        if msg.tick != self.end:
            raise NodeFailure(f"{self.topic}: got tick {msg.tick}, expected tick {self.end}")
        for j, row in enumerate(block_rows(msg, self.width)):
            self.rows[msg.tick + j] = row
        self.end = msg.tick + msg.num_samples

    def trim(self, below: int) -> None:
        for tick in [t for t in self.rows if t < below]:
            del self.rows[tick]


def body(node: Node, stack: ExitStack) -> Body:  # noqa: C901, PLR0915 - the node's one loop

    scenario, spec = load_block(node, MODULE)
    name = spec.name
    tick_s = scenario.tick_s
    duration = declare(node, "duration_ticks", -1)
    total = scenario.duration_ticks if duration < 0 else (duration or None)
    timeout = declare(node, "timeout_s", 10.0)
    startup_timeout = declare(node, "startup_timeout_s", 60.0)
    subscribers = declare(node, "reference_subscribers", 1)
    block = scenario.build(name)
    master = scenario.plants[spec.master].config.nominal.system
    # its declared ports, joined by the schedule: the master's measurement, the input its feedback sets, and
    # (when that feedback has one) its feedforward, subscribed always, so its publisher counts this node whatever
    # the method; out, its stream
    ports = open_ports(node, scenario, name)
    driver = scenario.blocks[ports.edge("master_input").writer]
    input_column = driver.drives.index(spec.master_input)
    measurement_topic = ports.edge(channels.PORT_MEASUREMENT).topic
    input_topic = ports.edge("master_input").topic
    pub = ports.publisher(scenario.schedule.ports[name].outputs[0].name)
    sub_measurement = ports.subscription(channels.PORT_MEASUREMENT)
    sub_input = ports.subscription("master_input")
    subscriptions = ports.subscriptions
    measured = _TickBuffer(measurement_topic, master.n_outputs)
    inputs = _TickBuffer(input_topic, len(driver.drives), channels.input_channels(driver.drives))
    feedforward = None
    if any(e.input == "master_feedforward" for e in ports.edges):
        ff_name, ff_topic = ports.edge("master_feedforward").writer, ports.edge("master_feedforward").topic
        layout = scenario.feedforward_channels(ff_name)
        sub_ff = ports.subscription("master_feedforward")
        feedforward = _TickBuffer(ff_topic, len(layout), tuple(layout))
    receiver = LeanReceiver(node, subscriptions)
    announce_ready(node.get_name())
    yield from wait_for_subscribers(node, [(pub, subscribers)], startup_timeout)

    def drain() -> None:
        for sub, buffer in ((sub_measurement, measured), (sub_input, inputs)):
            while (msg := receiver.take(sub)) is not None:
                buffer.add(msg)
        if feedforward is not None:
            while (msg := receiver.take(sub_ff)) is not None:
                feedforward.add(msg)

    writer = BlockWriter(spec.channels, block.stride_ticks, tick_s)  # one message refilled per sample (hot path)

    def publish(samples: list[tuple[int, list[float]]]) -> None:
        for tick, row in samples:
            pub.publish(writer.block(tick, row))

    publish(block.initial_samples())
    k = 0
    wait_s = 0.0
    loop_start = time.perf_counter()
    while total is None or k < total:
        limit = startup_timeout if k == 0 else timeout
        deadline = time.monotonic() + limit
        waited_from = time.perf_counter()
        ff_ticks = block.feedforward_ticks_read(k)
        needs = [(measured, k), (inputs, k)] + ([(feedforward, max(ff_ticks))] if ff_ticks else [])
        drain()
        for buffer, tick in needs:
            while buffer.end <= tick:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise NodeFailure(f"timeout after {limit:g} s waiting for {buffer.topic} tick {tick}")
                yield receiver.until(deadline)
                drain()
        if k:
            wait_s += time.perf_counter() - waited_from
        y, u = measured.rows[k], inputs.rows[k][input_column]
        samples = block.step_on(k, y, u, [feedforward.rows[t] for t in ff_ticks] if ff_ticks else ())
        if feedforward is not None:
            feedforward.trim(k + 1)
        publish(samples)
        measured.trim(k + 1)
        inputs.trim(k + 1)
        k += 1
    print(f"DONE {NAME} block={name} ticks={k} loop_wall_s={time.perf_counter() - loop_start:.3f} "
          f"wait_s={wait_s:.3f}", flush=True)
    return (yield from idle(receiver, drain))  # stay up until stopped


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, body, argv)


if __name__ == "__main__":
    sys.exit(main())
