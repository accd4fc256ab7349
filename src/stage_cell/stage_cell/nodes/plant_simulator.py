"""plant_simulator: one plant instance's truth model at T_u, owner of its simulated time.

The generalized lockstep (DESIGN.md; :class:`~stage_cell.blocks.lockstep.InputAssembler`):
the plant steps by the gcd of its controllers' periods. At the start of each step at tick
k it publishes the measurement of tick k on ``<ns>/measurement`` (and on
``<ns>/measurement_every_<n>`` when k is a tick of a controller slower than the step,
:meth:`~stage_cell.scenario.Scenario.measurement_topic`), then waits for the input
block of tick k from every controller whose period divides k (one input topic per
controller, a block of n_y samples of the inputs it drives), and advances the
:class:`~stage_cell.blocks.plant.PlantBlock` exactly over the step. The truth (states, true
outputs, applied and commanded inputs) and the measurements go to ``<ns>/truth`` and
``<ns>/measurement_log`` in blocks, off the critical path; ``rosgraph_msgs/Clock`` goes to
the plant's clock topics every ``clock_period_s`` of simulated time. Topic names come from
the scenario (:mod:`stage_cell.channels`).

After its last tick the node prints ``DONE plant_simulator ...`` and stays up until it is stopped; an
open-ended (interactive) run prints its ``DONE ... late_inputs=N stopped=1`` line when it is stopped where
it stood (a second Ctrl-C, or no launcher). The launcher's stop is a tick (:mod:`stage_cell.launch.stop_tick`):
after each log block the plant looks into ``stop_dir`` for a request, holds, and runs to the stop tick the
launcher chose, which becomes its last (``DONE ... stop=user``).

Parameters: ``scenario_file``; ``plant`` (instance name; default the only one);
``duration_ticks`` (-1: the scenario's duration, 0: run until stopped); ``input_timeout_s``;
``startup_timeout_s`` (the first input may wait for the cell to start); ``log_block_ticks``;
``clock_period_s`` (default 0.01) and ``clock_min_wall_s`` (default 0.01: ``/clock`` wakes every node with
an executor, so a cell far faster than real time publishes it at most this often in wall time, and always
before it waits); ``max_real_time_factor`` (0: as fast as possible, 1.0: real
time); ``truth_subscribers`` / ``log_subscribers`` (subscribers to wait for before publishing logs);
``stop_dir`` (the run's stop folder; empty: none); ``max_lead_ticks`` (how far the plant may run ahead of the
slowest other plant of the cell, by their clock topics; default the preview window, 128 frames).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Generator
from contextlib import ExitStack
from typing import TYPE_CHECKING

import numpy as np

from stage_cell import channels
from stage_cell.nodes.common import (
    BlockWriter,
    Body,
    LeadBound,
    LeanReceiver,
    NodeFailure,
    PlantClock,
    StopWatch,
    Wait,
    announce_ready,
    block_rows,
    cell_scenario,
    declare,
    idle,
    make_block,
    open_ports,
    sleep_until,
    wait_for_subscribers,
)
from stage_cell.nodes.host import run_node
from stage_cell.schedule import plant_source

if TYPE_CHECKING:  # rclpy is imported where it is used (DESIGN.md)
    from rclpy.node import Node

NAME = "plant_simulator"


def body(node: Node, stack: ExitStack) -> Body:  # noqa: C901, PLR0915 - the node's one loop

    scenario = cell_scenario(node)
    plant_name = declare(node, "plant", next(iter(scenario.plants)))
    if plant_name not in scenario.plants:
        raise NodeFailure(f"parameter plant: no plant instance {plant_name!r}; plants are {list(scenario.plants)}")
    tick_s = scenario.tick_s
    duration = declare(node, "duration_ticks", -1)
    total = scenario.duration_ticks if duration < 0 else (duration or None)
    input_timeout = declare(node, "input_timeout_s", 10.0)
    startup_timeout = declare(node, "startup_timeout_s", 60.0)
    assembler = scenario.input_assembler(plant_name)
    step = assembler.step_ticks
    frame = scenario.lcm_ticks
    log_ticks = declare(node, "log_block_ticks", 64 * frame)
    log_ticks += (-log_ticks) % step
    # /clock is coarse (DESIGN.md): every node with an executor wakes for each message
    clock_ticks = max(1, round(declare(node, "clock_period_s", 0.01) / scenario.T_u))
    clock_min_wall_s = declare(node, "clock_min_wall_s", 0.01)  # ... and at most this often in wall time
    max_rtf = declare(node, "max_real_time_factor", 0.0)
    truth_subscribers = declare(node, "truth_subscribers", 0)
    log_subscribers = declare(node, "log_subscribers", 0)
    stop = StopWatch(declare(node, "stop_dir", ""))  # the launcher's stop tick (stage_cell.launch.stop_tick)
    # at most this far ahead of the cell's other plants (default: the preview window, two chunks of 64 frames)
    max_lead = declare(node, "max_lead_ticks", 2 * 64 * frame)
    if max_lead < step:
        raise NodeFailure(f"parameter max_lead_ticks: {max_lead} is below the plant's step of {step} ticks")

    plant = scenario.plant_block(plant_name)
    outputs, inputs = plant.output_names, plant.input_names
    drivers = scenario.drivers_of(plant_name)
    truth_channels = channels.truth_channels(plant.state_names, outputs, inputs)
    meas_channels = channels.measurement_log_channels(outputs)
    # its declared ports (schedule.plant_source's): one measurement topic per reader period
    # (Scenario.measurement_topic), the truth and the log; one input per controller, in the drivers' order
    ports = open_ports(node, scenario, plant_source(plant_name))
    readers = sorted(scenario.schedule.measurement_periods(plant_name).items())
    pub_measurements = [(period, pub, BlockWriter(outputs, period, tick_s), count)
                        for (period, count), (_, pub) in zip(readers, ports.publishers[channels.PORT_MEASUREMENT],
                                                             strict=True)]
    pub_truth = ports.publisher(channels.PORT_TRUTH)
    pub_log = ports.publisher(channels.PORT_MEASUREMENT_LOG)
    clock = PlantClock(node, scenario.clock_topics(plant_name), tick_s, clock_ticks, clock_min_wall_s)
    lead = LeadBound([(node, scenario.progress_topic(plant_name))],
                     [scenario.progress_topic(p) for p in scenario.plants if p != plant_name], tick_s, max_lead)
    subs = [ports.subscription_from(d.name) for d in drivers]
    input_topics = [next(e.topic for e in ports.edges if e.writer == d.name) for d in drivers]
    expected_channels = [channels.input_channels(d.drives) for d in drivers]
    receiver = LeanReceiver(node, subs)
    announce_ready(node.get_name())
    yield from wait_for_subscribers(
        node, [*((pub, count) for _, pub, _, count in pub_measurements),
               (pub_truth, truth_subscribers), (pub_log, log_subscribers)],
        startup_timeout,
    )

    def flush(first: int, states: list, applied: list, commanded: list, measured: list) -> None:
        if not states:
            return
        x = np.array(states)
        rows = np.hstack([x, plant.outputs_of(x), np.array(applied), np.array(commanded)])
        pub_truth.publish(make_block(first, 1, truth_channels, rows, tick_s))
        pub_log.publish(make_block(first, step, meas_channels, np.array(measured), tick_s))

    def receive_input(j: int, k: int, limit: float, deadline: float) -> Generator[Wait, None, list]:
        """Driver j's input block of tick k; the wait for every driver of tick k ends at one deadline.

        The deadline starts when the measurement of tick k goes out, before any controller can
        start waiting for the next one, so when one controller stalls the plant is the first to
        time out and names the stalled controller's topic (not a sibling waiting for tick k + 1).
        """
        nonlocal late
        topic, driver = input_topics[j], drivers[j]
        while True:
            msg = receiver.take(subs[j])
            if msg is None:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise NodeFailure(f"timeout after {limit:g} s waiting for {topic} tick {k}")
                clock.before_wait()
                yield receiver.until(deadline)
                continue
            if msg.tick == k:
                break
            if msg.tick < k:
                late += 1
                node.get_logger().error(f"{topic}: input for past tick {msg.tick} while at tick {k} "
                                        f"(late or duplicate #{late}); ignored")
                continue
            raise NodeFailure(f"{topic}: input for tick {msg.tick} arrived while waiting for tick {k}")
        if msg.num_samples != driver.period_ticks or tuple(msg.channel_names) != expected_channels[j]:
            raise NodeFailure(
                f"{topic} tick {k}: expected {driver.period_ticks} samples of {list(expected_channels[j])}, "
                f"got {msg.num_samples} of {list(msg.channel_names)}"
            )
        return block_rows(msg, len(driver.drives))

    late = 0
    wait_s = 0.0  # time spent waiting for inputs (the rest of the loop is this node's own work)
    k = 0
    log_first, log_states, log_applied, log_commanded, log_measured = 0, [], [], [], []
    clock.publish(0)
    ready_at = wall_start = time.monotonic()
    first_input_boot = 0.0
    startup_s = 0.0
    try:
        while total is None or k < total:
            if not lead.allows(k + step):
                yield from lead.wait(k + step, k, input_timeout, startup_timeout, stop)
            y = plant.measure()
            for period, pub, writer, _ in pub_measurements:
                if k % period == 0:
                    pub.publish(writer.block(k, y))
            waited_from = time.perf_counter()
            limit = startup_timeout if k == 0 else input_timeout
            deadline = time.monotonic() + limit
            for j in assembler.due(k):
                assembler.set_block(j, k, (yield from receive_input(j, k, limit, deadline)))
            if k:
                wait_s += time.perf_counter() - waited_from
            else:  # the lockstep starts with the first input: the wait for it is the cell's start-up
                wall_start = time.monotonic()
                first_input_boot = time.clock_gettime(time.CLOCK_BOOTTIME)
                startup_s = wall_start - ready_at
            commanded = assembler.rows(k)
            states, applied = plant.advance(commanded)
            log_states.extend(states)
            log_applied.extend(applied)
            log_commanded.extend(commanded)
            log_measured.append(y)
            k += step
            if k - log_first >= log_ticks:
                flush(log_first, log_states, log_applied, log_commanded, log_measured)
                log_first, log_states, log_applied, log_commanded, log_measured = k, [], [], [], []
                if stop.requested():  # a stop is a tick: hold here, then run to the one the launcher chose
                    clock.before_wait()
                    total = yield from stop.hold([(plant_name, step)], k)
            clock.advanced(k, step)
            lead.advanced(k)
            if max_rtf > 0:
                ahead = k * scenario.T_u / max_rtf - (time.monotonic() - wall_start)
                if ahead > 0:
                    yield from sleep_until(time.monotonic() + ahead)
    except BaseException as exc:
        if total is None and (isinstance(exc, KeyboardInterrupt) or not node.context.ok()):
            # an open-ended (interactive) run ends when it is stopped: its DONE line, with the counts, first
            print(f"DONE {NAME} plant={plant_name} ticks={k} steps={k // step} late_inputs={late} stopped=1",
                  flush=True)
        raise
    loop_end = time.monotonic()
    last_tick_boot = time.clock_gettime(time.CLOCK_BOOTTIME)
    flush(log_first, log_states, log_applied, log_commanded, log_measured)
    clock.publish(k)
    # loop_wall_s: from the first input (tick 0) to the last, i.e. steps - 1 lockstep round trips
    print(f"DONE {NAME} plant={plant_name} ticks={k} steps={k // step} late_inputs={late} startup_s={startup_s:.3f} "
          f"loop_wall_s={loop_end - wall_start:.3f} input_wait_s={wait_s:.3f} lead_waits={lead.waits} "
          f"lead_wait_s={lead.wait_s:.3f} "
          f"first_input_boot_s={first_input_boot:.6f} last_tick_boot_s={last_tick_boot:.6f}"
          + (f" stop={stop.by}" if stop.by else ""), flush=True)
    # Stay up until stopped, so that the reliable topics deliver what this node published last (waiting
    # for the acknowledgements instead takes up to a DDS heartbeat period, seconds); the launcher stops the
    # cell once the recorder says it holds every topic to the end (docs/ros_cell.md, "End of a run").
    return (yield from idle(receiver))


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, body, argv)


if __name__ == "__main__":
    sys.exit(main())
