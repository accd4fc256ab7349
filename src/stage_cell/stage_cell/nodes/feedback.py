"""feedback: the servo block at T_y on y_o - y, plus the feedforward, to the plant.

Waits for the measurement of tick k on ``/stage/measurement`` and for the
feedforward chunk covering ticks k .. k + n_y - 1 on ``/stage/feedforward``
(buffered by tick), runs :class:`~stage_cell.blocks.servo.ServoBlock` and
publishes the input block on ``/stage/input``: one round trip per T_y on the
critical path. The feedback part of the input goes to ``/stage/feedback_log`` in
blocks. Every wait has a timeout naming the topic and the tick it waited for.
"""

from __future__ import annotations

import sys
from collections import deque
from contextlib import ExitStack

from stage_cell.bag import TOPIC_FEEDBACK_LOG, TOPIC_FEEDFORWARD, TOPIC_INPUT, TOPIC_MEASUREMENT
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
    wait_acked,
    wait_for_subscribers,
)

NAME = "feedback"


def _run(node, stack: ExitStack) -> int:  # noqa: ANN001, C901, PLR0915 - the node's one loop
    import time

    from stage_interfaces.msg import SampleBlock

    from stage_cell.scenario import build_feedforward, build_servo, load_scenario

    scenario = load_scenario(declare(node, "scenario_file", ""))
    periods = scenario.periods
    tick_s, n_y = periods.tick_s, periods.n_y
    duration = declare(node, "duration_ticks", -1)
    total = scenario.duration_ticks if duration < 0 else (duration or None)
    timeout = declare(node, "timeout_s", 10.0)
    startup_timeout = declare(node, "startup_timeout_s", 60.0)
    log_ticks = declare(node, "log_block_ticks", 64 * periods.n_r)
    log_subscribers = declare(node, "log_subscribers", 0)
    servo = build_servo(scenario)
    ff_names = build_feedforward(scenario)
    inputs = scenario.plant.nominal.system.input_names
    outputs = scenario.plant.nominal.system.output_names
    m, p = len(inputs), len(outputs)
    q = len(ff_names.nominal_names)
    ff_channels = tuple(
        [f"u_o.{u}" for u in ff_names.input_names] + [f"nominal.{s}" for s in ff_names.nominal_names]
    )
    qos = reliable_qos()
    pub_input = node.create_publisher(SampleBlock, TOPIC_INPUT, qos)
    pub_log = node.create_publisher(SampleBlock, TOPIC_FEEDBACK_LOG, qos)
    sub_measurement = node.create_subscription(SampleBlock, TOPIC_MEASUREMENT, lambda _m: None, qos)
    sub_ff = node.create_subscription(SampleBlock, TOPIC_FEEDFORWARD, lambda _m: None, qos)
    receiver = LeanReceiver(node, [sub_measurement, sub_ff])
    stack.callback(receiver.destroy)
    announce_ready(NAME)
    wait_for_subscribers(node, [(pub_input, 1), (pub_log, log_subscribers)], startup_timeout)

    ff_inputs: deque[list[float]] = deque()  # rows from tick ff_first on
    ff_nominal: deque[list[float]] = deque()
    ff_first = 0
    ff_end = 0
    log_first, log_rows = 0, []
    late = 0

    def drain_feedforward() -> None:
        nonlocal ff_end
        while True:
            msg = receiver.take(sub_ff)
            if msg is None:
                return
            if msg.tick != ff_end:
                raise NodeFailure(f"{TOPIC_FEEDFORWARD}: chunk at tick {msg.tick}, expected tick {ff_end}")
            if tuple(msg.channel_names) != ff_channels:
                raise NodeFailure(
                    f"{TOPIC_FEEDFORWARD}: channels {list(msg.channel_names)}, expected {list(ff_channels)}"
                )
            for row in block_rows(msg, m + q):
                ff_inputs.append(row[:m])
                ff_nominal.append(row[m:])
            ff_end += msg.num_samples

    input_writer = BlockWriter(inputs, 1, tick_s)
    k = 0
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
                    late += 1
                    node.get_logger().error(f"{TOPIC_MEASUREMENT}: past tick {msg.tick} at tick {k}; ignored")
                    continue
                if msg.tick > k:
                    raise NodeFailure(f"{TOPIC_MEASUREMENT}: tick {msg.tick} arrived while waiting for tick {k}")
                measurement = block_rows(msg, p)[0]
                break
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise NodeFailure(f"timeout after {limit:g} s waiting for {TOPIC_MEASUREMENT} tick {k}")
            receiver.wait(remaining)
        while ff_end < k + n_y:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise NodeFailure(
                    f"timeout after {limit:g} s waiting for "
                    f"{TOPIC_FEEDFORWARD} tick {ff_end} (needed for ticks {k} .. {k + n_y - 1})"
                )
            receiver.wait(remaining)
            drain_feedforward()
        if k:
            wait_s += time.perf_counter() - waited_from
        while ff_first < k:  # drop rows of ticks already served
            ff_inputs.popleft()
            ff_nominal.popleft()
            ff_first += 1
        rows = [ff_inputs[j] for j in range(n_y)]
        u = servo.step(measurement, rows, ff_nominal[0])
        pub_input.publish(input_writer.block(k, [v for row in u for v in row]))
        log_rows.append(list(servo.last_feedback))
        k += n_y
        if k - log_first >= log_ticks:
            pub_log.publish(make_block(log_first, n_y, [f"u_fb.{u_}" for u_ in inputs], log_rows, tick_s))
            log_first, log_rows = k, []
    if log_rows:
        pub_log.publish(make_block(log_first, n_y, [f"u_fb.{u_}" for u_ in inputs], log_rows, tick_s))
    wait_acked(node, (pub_log, pub_input))
    print(f"DONE {NAME} ticks={k} late_measurements={late} loop_wall_s={time.perf_counter() - loop_start:.3f} "
          f"wait_s={wait_s:.3f}", flush=True)
    # Stay up until stopped: the launcher treats a required node that exits as a failure.
    while True:
        receiver.wait(1.0)
        drain_feedforward()


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, _run, argv)


if __name__ == "__main__":
    sys.exit(main())
