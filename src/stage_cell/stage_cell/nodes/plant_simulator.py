"""plant_simulator: the truth model at T_u, owner of simulated time (DESIGN.md "Lockstep protocol").

Every T_y: publish the measurement of tick k on ``/stage/measurement``, wait for
the input block of ticks k .. k + n_y - 1 on ``/stage/input``, advance the
:class:`~stage_cell.blocks.plant.PlantBlock` exactly over those ticks. The truth
(states, true outputs, applied and commanded inputs) and the measurements go to
``/stage/truth`` and ``/stage/measurement_log`` in blocks, off the critical path;
``/clock`` is published every ``clock_period_ticks``.

Parameters: ``scenario_file``; ``duration_ticks`` (-1: the scenario's duration,
0: run until stopped); ``input_timeout_s``; ``startup_timeout_s`` (the first
input may wait for the cell to start); ``log_block_ticks``; ``clock_period_s``
(simulated seconds between ``/clock`` messages, default 0.01); ``max_real_time_factor`` (0: as fast
as possible, 1.0: real time); ``truth_subscribers`` / ``log_subscribers``
(subscribers to wait for before publishing logs).
"""

from __future__ import annotations

import sys
import time
from contextlib import ExitStack

import numpy as np

from stage_cell.bag import TOPIC_INPUT, TOPIC_MEASUREMENT, TOPIC_MEASUREMENT_LOG, TOPIC_TRUTH
from stage_cell.nodes.common import (
    BlockWriter,
    LeanReceiver,
    NodeFailure,
    announce_ready,
    block_rows,
    declare,
    make_block,
    reliable_qos,
    run_node,
    stamp_of,
    wait_acked,
    wait_for_subscribers,
)

NAME = "plant_simulator"


def _run(node, stack: ExitStack) -> int:  # noqa: ANN001, C901, PLR0915 - the node's one loop
    from rosgraph_msgs.msg import Clock
    from stage_interfaces.msg import SampleBlock

    from stage_cell.blocks.plant import PlantBlock
    from stage_cell.scenario import load_scenario

    scenario = load_scenario(declare(node, "scenario_file", ""))
    periods = scenario.periods
    tick_s, n_y = periods.tick_s, periods.n_y
    duration = declare(node, "duration_ticks", -1)
    total = scenario.duration_ticks if duration < 0 else (duration or None)
    input_timeout = declare(node, "input_timeout_s", 10.0)
    startup_timeout = declare(node, "startup_timeout_s", 60.0)
    log_ticks = declare(node, "log_block_ticks", 64 * periods.n_r)
    log_ticks += (-log_ticks) % n_y
    # /clock is coarse (DESIGN.md): every node with an executor wakes for each message
    clock_ticks = max(1, round(declare(node, "clock_period_s", 0.01) / periods.T_u))
    max_rtf = declare(node, "max_real_time_factor", 0.0)
    truth_subscribers = declare(node, "truth_subscribers", 0)
    log_subscribers = declare(node, "log_subscribers", 0)

    plant = PlantBlock(scenario.truth_model, periods.T_u)
    outputs, inputs, states_names = plant.output_names, plant.input_names, plant.state_names
    m = plant.n_inputs
    truth_channels = (
        [f"x.{s}" for s in states_names] + [f"y.{o}" for o in outputs]
        + [f"u.{u}" for u in inputs] + [f"u_cmd.{u}" for u in inputs]
    )
    meas_channels = [f"y_meas.{o}" for o in outputs]
    qos = reliable_qos()
    pub_measurement = node.create_publisher(SampleBlock, TOPIC_MEASUREMENT, qos)
    pub_truth = node.create_publisher(SampleBlock, TOPIC_TRUTH, qos)
    pub_log = node.create_publisher(SampleBlock, TOPIC_MEASUREMENT_LOG, qos)
    pub_clock = node.create_publisher(Clock, "/clock", 10)
    sub_input = node.create_subscription(SampleBlock, TOPIC_INPUT, lambda _m: None, qos)
    receiver = LeanReceiver(node, [sub_input])
    stack.callback(receiver.destroy)
    announce_ready(NAME)
    wait_for_subscribers(
        node, [(pub_measurement, 1), (pub_truth, truth_subscribers), (pub_log, log_subscribers)], startup_timeout
    )

    def publish_clock(tick: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = stamp_of(tick, tick_s)
        pub_clock.publish(msg)

    def flush(first: int, states: list, applied: list, commanded: list, measured: list) -> None:
        if not states:
            return
        x = np.array(states)
        rows = np.hstack([x, plant.outputs_of(x), np.array(applied), np.array(commanded)])
        pub_truth.publish(make_block(first, 1, truth_channels, rows, tick_s))
        pub_log.publish(make_block(first, n_y, meas_channels, np.array(measured), tick_s))

    measurement_writer = BlockWriter(outputs, n_y, tick_s)
    late = 0
    wait_s = 0.0  # time spent waiting for inputs (the rest of the loop is this node's own work)
    k = 0
    log_first, log_states, log_applied, log_commanded, log_measured = 0, [], [], [], []
    publish_clock(0)
    ready_at = wall_start = time.monotonic()
    startup_s = 0.0
    while total is None or k < total:
        y = plant.measure()
        pub_measurement.publish(measurement_writer.block(k, y))
        timeout = startup_timeout if k == 0 else input_timeout
        waited_from = time.perf_counter()
        while True:
            msg = receiver.receive(sub_input, timeout, f"{TOPIC_INPUT} tick {k}")
            if msg.tick == k:
                break
            if msg.tick < k:
                late += 1
                node.get_logger().error(f"{TOPIC_INPUT}: input for past tick {msg.tick} while at tick {k} "
                                        f"(late or duplicate #{late}); ignored")
                continue
            raise NodeFailure(f"{TOPIC_INPUT}: input for tick {msg.tick} arrived while waiting for tick {k}")
        if msg.num_samples != n_y or tuple(msg.channel_names) != inputs:
            raise NodeFailure(
                f"{TOPIC_INPUT} tick {k}: expected {n_y} samples of {list(inputs)}, got {msg.num_samples} "
                f"of {list(msg.channel_names)}"
            )
        if k:
            wait_s += time.perf_counter() - waited_from
        else:  # the lockstep starts with the first input: the wait for it is the cell's start-up
            wall_start = time.monotonic()
            startup_s = wall_start - ready_at
        commanded = block_rows(msg, m)
        states, applied = plant.advance(commanded)
        log_states.extend(states)
        log_applied.extend(applied)
        log_commanded.extend(commanded)
        log_measured.append(y)
        k += n_y
        if k - log_first >= log_ticks:
            flush(log_first, log_states, log_applied, log_commanded, log_measured)
            log_first, log_states, log_applied, log_commanded, log_measured = k, [], [], [], []
        if k % clock_ticks < n_y:
            publish_clock(k)
        if max_rtf > 0:
            ahead = k * periods.T_u / max_rtf - (time.monotonic() - wall_start)
            if ahead > 0:
                time.sleep(ahead)
    loop_end = time.monotonic()
    flush(log_first, log_states, log_applied, log_commanded, log_measured)
    publish_clock(k)
    wait_acked(node, (pub_truth, pub_log, pub_measurement))
    # loop_wall_s: from the first input (tick 0) to the last, i.e. steps - 1 lockstep round trips
    print(f"DONE {NAME} ticks={k} steps={k // n_y} late_inputs={late} startup_s={startup_s:.3f} "
          f"loop_wall_s={loop_end - wall_start:.3f} input_wait_s={wait_s:.3f}", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, _run, argv)


if __name__ == "__main__":
    sys.exit(main())
