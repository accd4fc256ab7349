"""pingpong: the bare rclpy round trip between two processes, the floor of ``stagecell bench --engine ros``.

Two roles: ``echo`` sends every ``/pingpong/ping`` back on ``/pingpong/pong``;
``ping`` sends ``--count`` pings one at a time (the next only after the pong of
the previous one arrived) and prints one JSON line with the median and mean
round trip. Two ways of waiting (DESIGN.md "Building on pip-installed ROS 2"):
``executor`` (a subscription callback on rclpy's default SingleThreadedExecutor)
and ``lean`` (``take_message`` on the subscription handle, WaitSet wait only when
nothing is pending: what the cell's hot loops do). The payload is a SampleBlock
of one sample of two channels, filled by the same :class:`BlockWriter` the cell's
lockstep pair uses, so the floor includes the message cost the cell cannot avoid
either.

A third role, ``composed``, is the floor of a composed process (:mod:`stage_cell.nodes.host`):
the ping node and the echo node in **one** process and one thread, each still its own node;
the ping node publishes, the echo node takes and publishes back, the ping node takes. It also
counts the takes that found nothing (``missed_takes``): zero means that delivery inside the
process is synchronous (a ``publish`` has handed the sample to the readers of the same
context before it returns), which the node host relies on for speed (not for correctness).

    python -m stage_cell.nodes.pingpong echo --mode lean
    python -m stage_cell.nodes.pingpong ping --mode lean --count 3000
    python -m stage_cell.nodes.pingpong composed --count 3000
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from fractions import Fraction
from typing import TYPE_CHECKING

from stage_cell.nodes.common import BlockWriter, LeanReceiver, reliable_qos, run_blocking, wait_for_subscribers

if TYPE_CHECKING:  # rclpy is imported where it is used (DESIGN.md)
    from rclpy.node import Node

PING, PONG = "/pingpong/ping", "/pingpong/pong"
TICK_S = Fraction(1, 3000)


def _echo(node: Node, mode: str, count: int) -> None:
    from stage_interfaces.msg import SampleBlock

    qos = reliable_qos()
    pub = node.create_publisher(SampleBlock, PONG, qos)
    writer = BlockWriter(("a", "b"), 1, TICK_S)
    if mode == "executor":
        import rclpy

        done = []

        def on_ping(msg: SampleBlock) -> None:
            pub.publish(writer.block(msg.tick, (float(msg.tick), 0.0)))
            if msg.tick >= count - 1:
                done.append(True)

        node.create_subscription(SampleBlock, PING, on_ping, qos)
        print("READY echo", flush=True)
        while not done:
            rclpy.spin_once(node, timeout_sec=30.0)
        pub.wait_for_all_acked()
        return
    sub = node.create_subscription(SampleBlock, PING, lambda _m: None, qos)
    receiver = LeanReceiver(node, [sub])
    print("READY echo", flush=True)
    for _ in range(count):
        msg = receiver.receive_blocking(sub, 30.0, PING)
        pub.publish(writer.block(msg.tick, (float(msg.tick), 0.0)))
    from rclpy.duration import Duration

    pub.wait_for_all_acked(Duration(seconds=5))


def _ping(node: Node, mode: str, count: int, warmup: int) -> dict:
    from stage_interfaces.msg import SampleBlock

    qos = reliable_qos()
    pub = node.create_publisher(SampleBlock, PING, qos)
    writer = BlockWriter(("a", "b"), 1, TICK_S)
    times: list[float] = []
    if mode == "executor":
        import rclpy

        got = []
        node.create_subscription(SampleBlock, PONG, lambda msg: got.append(msg.tick), qos)
        run_blocking(wait_for_subscribers(node, [(pub, 1)], 30.0))
        time.sleep(0.2)  # the echo's publisher must also have matched us
        for k in range(count):
            start = time.perf_counter()
            pub.publish(writer.block(k, (float(k), 0.0)))
            while not got:
                rclpy.spin_once(node, timeout_sec=10.0)
            got.clear()
            times.append(time.perf_counter() - start)
    else:
        sub = node.create_subscription(SampleBlock, PONG, lambda _m: None, qos)
        receiver = LeanReceiver(node, [sub])
        run_blocking(wait_for_subscribers(node, [(pub, 1)], 30.0))
        time.sleep(0.2)
        for k in range(count):
            start = time.perf_counter()
            pub.publish(writer.block(k, (float(k), 0.0)))
            receiver.receive_blocking(sub, 10.0, f"{PONG} {k}")
            times.append(time.perf_counter() - start)
    measured = times[warmup:]
    return {
        "mode": mode, "round_trips": len(measured),
        "median_s": statistics.median(measured), "mean_s": statistics.fmean(measured),
    }


def _composed(ping: Node, echo: Node, count: int, warmup: int) -> dict:
    """Two nodes of one process, one thread: publish, take, publish back, take (see the module docstring)."""
    from stage_interfaces.msg import SampleBlock

    qos = reliable_qos()
    pub_ping = ping.create_publisher(SampleBlock, PING, qos)
    sub_ping = echo.create_subscription(SampleBlock, PING, lambda _m: None, qos)
    pub_pong = echo.create_publisher(SampleBlock, PONG, qos)
    sub_pong = ping.create_subscription(SampleBlock, PONG, lambda _m: None, qos)
    at_ping, at_echo = LeanReceiver(ping, [sub_pong]), LeanReceiver(echo, [sub_ping])
    run_blocking(wait_for_subscribers(ping, [(pub_ping, 1)], 30.0))
    run_blocking(wait_for_subscribers(echo, [(pub_pong, 1)], 30.0))
    writer_ping, writer_pong = BlockWriter(("a", "b"), 1, TICK_S), BlockWriter(("a", "b"), 1, TICK_S)
    times: list[float] = []
    missed = 0
    for k in range(count):
        start = time.perf_counter()
        pub_ping.publish(writer_ping.block(k, (float(k), 0.0)))
        msg = at_echo.take(sub_ping)
        if msg is None:
            missed += 1
            msg = at_echo.receive_blocking(sub_ping, 10.0, f"{PING} {k}")
        pub_pong.publish(writer_pong.block(msg.tick, (float(msg.tick), 0.0)))
        if at_ping.take(sub_pong) is None:
            missed += 1
            at_ping.receive_blocking(sub_pong, 10.0, f"{PONG} {k}")
        times.append(time.perf_counter() - start)
    measured = times[warmup:]
    return {
        "mode": "composed", "round_trips": len(measured), "missed_takes": missed, "takes": 2 * count,
        "median_s": statistics.median(measured), "mean_s": statistics.fmean(measured),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m stage_cell.nodes.pingpong", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("role", choices=("echo", "ping", "composed"))
    parser.add_argument("--mode", choices=("executor", "lean"), default="lean")
    parser.add_argument("--count", type=int, default=3000, help="round trips (default 3000)")
    parser.add_argument("--warmup", type=int, default=200, help="first round trips not counted (default 200)")
    args, ros_args = parser.parse_known_args(argv)
    import rclpy

    rclpy.init(args=ros_args)
    node = rclpy.create_node(f"pingpong_{args.role}")
    try:
        if args.role == "composed":
            echo = rclpy.create_node("pingpong_echo")
            try:
                print(json.dumps(_composed(node, echo, args.count, args.warmup)), flush=True)
            finally:
                echo.destroy_node()
        elif args.role == "echo":
            _echo(node, args.mode, args.count)
        else:
            print(json.dumps(_ping(node, args.mode, args.count, args.warmup)), flush=True)
        return 0
    except KeyboardInterrupt:
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
