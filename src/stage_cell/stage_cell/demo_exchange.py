"""Two-process exchange of ``stage_interfaces`` messages over DDS.

The bootstrap demo and the smoke test of the interface build: a *plant* process
publishes measurement blocks (:class:`stage_interfaces.msg.SampleBlock`) tagged
with their tick and waits for the *controller* process to answer each with an
input block covering the next ``n_y`` ticks, as in the lockstep protocol of
``DESIGN.md``; then it sends one move over the ``Move`` service. Every field of
every received message is compared with the value the sender must have put
there, so a broken type support, a wrong field mapping or a lost message makes
the receiving process exit non-zero.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # rclpy and the rosidl types are imported where they are used (DESIGN.md)
    from rclpy.qos import QoSProfile
    from stage_interfaces.msg import SampleBlock

BASE_PERIOD_S = 1.0 / 3000.0  # T_u of the gantry stage (000 Sec. 2.4.2), any T_u will do
MEASUREMENT_PERIOD_TICKS = 4  # n_y: one measurement every 4 T_u
MEASUREMENT_TOPIC = "/demo/measurement"
INPUT_TOPIC = "/demo/input"
MOVE_SERVICE = "/demo_controller/move"
MEASUREMENT_CHANNELS = ("x_m", "theta_y_rad")
INPUT_CHANNELS = ("f_x_N", "tau_y_Nm")


@dataclass(frozen=True)
class BlockFields:
    """The content of a ``SampleBlock`` as plain Python values."""

    frame_id: str
    stamp_sec: int
    stamp_nanosec: int
    tick: int
    period_ticks: int
    num_samples: int
    base_period_s: float
    channel_names: tuple[str, ...]
    data: tuple[float, ...]


def _stamp(tick: int) -> tuple[int, int]:
    """Header stamp of a tick: tick * T_u, split exactly into sec and nanosec."""
    nanoseconds = round(tick * BASE_PERIOD_S * 1e9)
    return nanoseconds // 1_000_000_000, nanoseconds % 1_000_000_000


def expected_measurement(tick: int) -> BlockFields:
    """The measurement block the plant sends for ``tick`` (one sample, two channels)."""
    sec, nanosec = _stamp(tick)
    t = tick * BASE_PERIOD_S
    return BlockFields(
        frame_id="stage",
        stamp_sec=sec,
        stamp_nanosec=nanosec,
        tick=tick,
        period_ticks=MEASUREMENT_PERIOD_TICKS,
        num_samples=1,
        base_period_s=BASE_PERIOD_S,
        channel_names=MEASUREMENT_CHANNELS,
        data=(1e-4 * math.sin(2 * math.pi * 10 * t), -2.5e-6 * tick),
    )


def expected_input(tick: int) -> BlockFields:
    """The input block the controller answers with: ticks ``tick .. tick + n_y - 1``."""
    sec, nanosec = _stamp(tick)
    data: list[float] = []
    for j in range(MEASUREMENT_PERIOD_TICKS):
        data.extend((0.5 * (tick + j), -1e-3 * (tick + j)))
    return BlockFields(
        frame_id="stage",
        stamp_sec=sec,
        stamp_nanosec=nanosec,
        tick=tick,
        period_ticks=1,
        num_samples=MEASUREMENT_PERIOD_TICKS,
        base_period_s=BASE_PERIOD_S,
        channel_names=INPUT_CHANNELS,
        data=tuple(data),
    )


def to_message(fields: BlockFields) -> SampleBlock:
    """Build a ``SampleBlock`` message from plain fields."""
    from stage_interfaces.msg import SampleBlock

    msg = SampleBlock()
    msg.header.frame_id = fields.frame_id
    msg.header.stamp.sec = fields.stamp_sec
    msg.header.stamp.nanosec = fields.stamp_nanosec
    msg.tick = fields.tick
    msg.period_ticks = fields.period_ticks
    msg.num_samples = fields.num_samples
    msg.base_period_s = fields.base_period_s
    msg.channel_names = list(fields.channel_names)
    msg.data = list(fields.data)
    return msg


def from_message(msg: SampleBlock) -> BlockFields:
    """Read every field of a received ``SampleBlock``."""
    return BlockFields(
        frame_id=msg.header.frame_id,
        stamp_sec=msg.header.stamp.sec,
        stamp_nanosec=msg.header.stamp.nanosec,
        tick=msg.tick,
        period_ticks=msg.period_ticks,
        num_samples=msg.num_samples,
        base_period_s=msg.base_period_s,
        channel_names=tuple(msg.channel_names),
        data=tuple(float(v) for v in msg.data),
    )


def field_mismatches(received: BlockFields, expected: BlockFields) -> list[str]:
    """Names and values of every field that differs (exact comparison)."""
    problems = []
    for name in BlockFields.__dataclass_fields__:
        got, want = getattr(received, name), getattr(expected, name)
        if got != want:
            problems.append(f"{name}: received {got!r}, expected {want!r}")
    return problems


def _describe(direction: str, topic: str, fields: BlockFields) -> str:
    values = ", ".join(f"{v:.6g}" for v in fields.data)
    return (
        f"{direction} {topic}: tick={fields.tick} period_ticks={fields.period_ticks} "
        f"num_samples={fields.num_samples} stamp={fields.stamp_sec}.{fields.stamp_nanosec:09d} "
        f"channels={list(fields.channel_names)} data=[{values}]"
    )


def _reliable_qos() -> QoSProfile:
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST
    )


def run_talker(blocks: int, timeout_s: float) -> int:
    """Plant side: publish measurements, wait for each input block, then call ``Move``."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from stage_interfaces.msg import SampleBlock
    from stage_interfaces.srv import Move

    rclpy.init()
    node = rclpy.create_node("demo_plant")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    received: dict[int, BlockFields] = {}
    errors: list[str] = []

    def on_input(msg: SampleBlock) -> None:
        fields = from_message(msg)
        print(_describe("plant received", INPUT_TOPIC, fields), flush=True)
        problems = field_mismatches(fields, expected_input(fields.tick))
        errors.extend(f"{INPUT_TOPIC} tick {fields.tick}: {p}" for p in problems)
        received[fields.tick] = fields

    publisher = node.create_publisher(SampleBlock, MEASUREMENT_TOPIC, _reliable_qos())
    node.create_subscription(SampleBlock, INPUT_TOPIC, on_input, _reliable_qos())
    client = node.create_client(Move, MOVE_SERVICE)

    def wait_for(condition: Callable[[], bool], what: str) -> bool:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                errors.append(f"timeout after {timeout_s} s waiting for {what}")
                return False
            executor.spin_once(timeout_sec=0.05)
        return True

    try:
        if wait_for(
            lambda: publisher.get_subscription_count() > 0
            and node.count_publishers(INPUT_TOPIC) > 0
            and client.service_is_ready(),
            f"the controller on {MEASUREMENT_TOPIC}, {INPUT_TOPIC} and {MOVE_SERVICE}",
        ):
            for k in range(blocks):
                tick = k * MEASUREMENT_PERIOD_TICKS
                fields = expected_measurement(tick)
                publisher.publish(to_message(fields))
                print(_describe("plant sent", MEASUREMENT_TOPIC, fields), flush=True)
                if not wait_for(lambda t=tick: t in received, f"{INPUT_TOPIC} tick {tick}"):
                    break
            request = Move.Request(
                move_id="demo-1",
                axes=["x_m"],
                targets=[1e-4],
                duration_s=0.02,
                polynomial_order=7,
                start_tick=blocks * MEASUREMENT_PERIOD_TICKS,
            )
            future = client.call_async(request)
            if wait_for(future.done, f"the response of {MOVE_SERVICE}"):
                response = future.result()
                print(
                    f"plant received {MOVE_SERVICE} response: accepted={response.accepted} "
                    f"reason={response.reason!r} start_tick={response.start_tick} "
                    f"end_tick={response.end_tick}",
                    flush=True,
                )
                want_end = request.start_tick + round(request.duration_s / BASE_PERIOD_S)
                got = (response.accepted, response.reason, response.start_tick, response.end_tick)
                if got != (True, "", request.start_tick, want_end):
                    errors.append(f"{MOVE_SERVICE}: response {got}, expected accepted with end {want_end}")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    for error in errors:
        print(f"plant error: {error}", file=sys.stderr, flush=True)
    return 1 if errors else 0


def run_listener(blocks: int, timeout_s: float) -> int:
    """Controller side: check each measurement, answer with an input block, serve ``Move``."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from stage_interfaces.msg import SampleBlock
    from stage_interfaces.srv import Move

    rclpy.init()
    node = rclpy.create_node("demo_controller")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    errors: list[str] = []
    measured: list[int] = []
    moves: list[str] = []
    publisher = node.create_publisher(SampleBlock, INPUT_TOPIC, _reliable_qos())

    def on_measurement(msg: SampleBlock) -> None:
        fields = from_message(msg)
        print(_describe("controller received", MEASUREMENT_TOPIC, fields), flush=True)
        problems = field_mismatches(fields, expected_measurement(fields.tick))
        errors.extend(f"{MEASUREMENT_TOPIC} tick {fields.tick}: {p}" for p in problems)
        measured.append(fields.tick)
        answer = expected_input(fields.tick)
        publisher.publish(to_message(answer))
        print(_describe("controller sent", INPUT_TOPIC, answer), flush=True)

    def on_move(request: Move.Request, response: Move.Response) -> Move.Response:
        print(
            f"controller received {MOVE_SERVICE} request: move_id={request.move_id!r} "
            f"axes={list(request.axes)} targets={list(request.targets)} "
            f"duration_s={request.duration_s} order={request.polynomial_order} "
            f"start_tick={request.start_tick}",
            flush=True,
        )
        want = ("demo-1", ["x_m"], [1e-4], 0.02, 7, blocks * MEASUREMENT_PERIOD_TICKS)
        got = (
            request.move_id,
            list(request.axes),
            list(request.targets),
            request.duration_s,
            request.polynomial_order,
            request.start_tick,
        )
        if got != want:
            errors.append(f"{MOVE_SERVICE} request {got}, expected {want}")
        response.accepted = True
        response.reason = ""
        response.start_tick = request.start_tick
        response.end_tick = request.start_tick + round(request.duration_s / BASE_PERIOD_S)
        moves.append(request.move_id)
        return response

    node.create_subscription(SampleBlock, MEASUREMENT_TOPIC, on_measurement, _reliable_qos())
    node.create_service(Move, MOVE_SERVICE, on_move)
    deadline = time.monotonic() + timeout_s
    try:
        while len(measured) < blocks or not moves:
            if time.monotonic() > deadline:
                errors.append(
                    f"timeout after {timeout_s} s: {len(measured)}/{blocks} measurements on "
                    f"{MEASUREMENT_TOPIC}, {len(moves)}/1 calls of {MOVE_SERVICE}"
                )
                break
            executor.spin_once(timeout_sec=0.05)
        # Let the last response leave before the node goes away.
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    expected_ticks = [k * MEASUREMENT_PERIOD_TICKS for k in range(blocks)]
    if measured[: len(expected_ticks)] != expected_ticks:
        errors.append(f"measurement ticks {measured}, expected {expected_ticks} in order")
    for error in errors:
        print(f"controller error: {error}", file=sys.stderr, flush=True)
    return 1 if errors else 0


def _parser(role: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=f"stagecell-demo-{role}",
        description=f"The {role} side of the two-process stage_interfaces exchange.",
    )
    parser.add_argument("--blocks", type=int, default=5, help="measurement blocks to exchange (default 5)")
    parser.add_argument(
        "--timeout", type=float, default=20.0, help="seconds to wait for the peer (default 20)"
    )
    return parser


def talker_main(argv: list[str] | None = None) -> int:
    args = _parser("talker").parse_args(argv)
    return run_talker(args.blocks, args.timeout)


def listener_main(argv: list[str] | None = None) -> int:
    args = _parser("listener").parse_args(argv)
    return run_listener(args.blocks, args.timeout)


def run_demo(blocks: int = 5, timeout_s: float = 20.0) -> int:
    """Start listener and talker as two processes; both must exit 0."""
    import subprocess

    common = ["--blocks", str(blocks), "--timeout", str(timeout_s)]
    module = "stage_cell.demo_exchange"
    # stdout=sys.stdout: the command's stdout (stage_cell.cli.native_output_to_stderr moved fd 1 to stderr)
    listener = subprocess.Popen([sys.executable, "-m", module, "listener", *common], stdout=sys.stdout)
    talker = subprocess.Popen([sys.executable, "-m", module, "talker", *common], stdout=sys.stdout)
    try:
        talker_rc = talker.wait(timeout=timeout_s + 15)
        listener_rc = listener.wait(timeout=timeout_s + 15)
    except subprocess.TimeoutExpired:
        for process in (talker, listener):
            process.kill()
        print("demo: a process did not finish in time", file=sys.stderr)
        return 1
    print(f"demo: plant process exited {talker_rc}, controller process exited {listener_rc}")
    return 0 if talker_rc == 0 and listener_rc == 0 else 1


if __name__ == "__main__":
    role = sys.argv[1] if len(sys.argv) > 1 else ""
    if role == "talker":
        sys.exit(talker_main(sys.argv[2:]))
    if role == "listener":
        sys.exit(listener_main(sys.argv[2:]))
    print("usage: python -m stage_cell.demo_exchange {talker|listener} [--blocks N]", file=sys.stderr)
    sys.exit(2)
