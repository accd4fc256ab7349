"""bag_recorder: the cell's evaluation topics into a rosbag2 bag (MCAP, version 9) with rosbags.

Subscribes raw (the serialized CDR bytes rclpy receives are written as they
are) to the topics of its ``topics`` parameter (the launcher passes every evaluation
topic of the scenario's graph; default :data:`stage_cell.bag.RECORDED_TOPICS`, the
short form's); the bag
timestamp of each message is its header stamp (simulated time), so runs are
reproducible message for message. The bag is closed cleanly on the ``~/stop``
service, on SIGINT/SIGTERM (which is how the launcher stops it, last, after the
other nodes, also when one of them died), and on any error.

When every recorded topic holds samples up to the run's ``duration_ticks`` the node prints
``COMPLETE bag_recorder ...`` once: the launcher stops the cell on that line. A stop the launcher decided
(:mod:`stage_cell.launch.stop_tick`: ``stop_dir/decision``, read every 0.05 s of wall time) makes its tick the
run's end: the recorder completes there, and the bag's run metadata says ``duration_ticks`` = that tick and
``stopped`` = ``{"tick": k, "by": "user"}``.

The recorder puts what it has into the file as complete MCAP chunks every
``flush_period_s`` of simulated time (default 1.0; :meth:`stage_cell.bag.BagWriter.flush`),
so a recorder that crashes loses at most that much; ``stagecell recover BAG`` then makes
the bag readable (:func:`stage_cell.bag.recover_bag`).

Parameters: ``bag_path`` (must not exist), ``topics`` (SampleBlock topics to record),
``move_log_topics`` (MoveRecord topics: the trajectory generators' accepted moves), ``progress_topics``
(the plants' progress in a cell of several, sensor_msgs/TimeReference: the lead between them),
``truth_topics`` (those that carry a plant's truth), ``run_metadata`` (JSON stored in
metadata.yaml ``custom_data``; a ``duration_ticks`` of null, for an open-ended
interactive run, is replaced at close by the end of the recorded truth, or by the stop tick); ``stop_dir``
(the run's stop folder; empty: none).
"""

from __future__ import annotations

import json
import struct
import sys
from contextlib import ExitStack
from pathlib import Path
from typing import TYPE_CHECKING

from stage_cell.bag import MOVE_RECORD, PROGRESS, RECORDED_TOPICS, SAMPLE_BLOCK, TOPIC_TRUTH, BagWriter, Completion
from stage_cell.nodes.common import announce_ready, declare, fail, reliable_qos, spin_until_stopped
from stage_cell.nodes.host import run_node

if TYPE_CHECKING:  # rclpy is imported where it is used (DESIGN.md)
    from rclpy.node import Node

NAME = "bag_recorder"


def header_stamp_ns(data: bytes) -> int:
    """``header.stamp`` of a serialized message whose first field is a std_msgs/Header.

    CDR: a 4-byte encapsulation header (byte 1 is 0x01 for little endian), then
    ``int32 sec``, ``uint32 nanosec``.
    """
    endian = "<" if data[1] == 1 else ">"
    sec, nanosec = struct.unpack_from(f"{endian}iI", data, 4)
    return sec * 1_000_000_000 + nanosec


class _Recording:
    """The bag and what the recorder knows of the run: flushes by simulated time, completion, open end."""

    def __init__(self, writer: BagWriter, metadata: dict, topics: list[str], truth_topics: set[str],
                 flush_period_s: float) -> None:
        self.writer = writer
        self.metadata = metadata
        self.truth_topics = truth_topics
        self.flush_ns = round(flush_period_s * 1e9)
        self.flushed_ns = 0
        # an open-ended run (interactive) learns its length from the truth blocks it recorded
        self.open_ended = metadata.get("duration_ticks") is None
        self.truth_end = 0
        # end-of-run handshake: once every topic holds samples to the run's last tick, say so once
        self.completion = Completion(topics, metadata.get("duration_ticks"))

    def write(self, topic: str, data: bytes) -> None:
        from rclpy.serialization import deserialize_message
        from stage_interfaces.msg import SampleBlock

        stamp = header_stamp_ns(data)
        self.writer.write(topic, stamp, data)
        if stamp - self.flushed_ns >= self.flush_ns:
            self.writer.flush()
            self.flushed_ns = stamp
        if self.completion.complete and not self.open_ended:
            return
        msg = deserialize_message(data, SampleBlock)
        if self.open_ended and topic in self.truth_topics:
            self.truth_end = max(self.truth_end, msg.tick + msg.num_samples)
        if self.completion.add(topic, msg.tick, msg.num_samples, msg.period_ticks):
            self._complete()

    def stop_at(self, tick: int, by: str) -> None:
        """The launcher's stop tick (once): the run ends there; COMPLETE as soon as every topic reaches it."""
        if "stopped" in self.metadata:
            return
        end = self.metadata.get("duration_ticks")
        tick = tick if end is None else min(tick, int(end))
        self.metadata = {**self.metadata, "duration_ticks": tick, "stopped": {"tick": tick, "by": by}}
        self.open_ended = False
        self.writer.set_run_metadata(self.metadata)
        if self.completion.end_at(tick):
            self._complete()

    def _complete(self) -> None:
        self.writer.flush()
        print(f"COMPLETE {NAME} ticks={self.completion.duration_ticks} messages={self.writer.messages}", flush=True)

    def write_record(self, topic: str, data: bytes) -> None:
        """A move log message: into the bag at its header stamp (the move's start)."""
        self.writer.write(topic, header_stamp_ns(data), data)

    def close(self) -> None:
        """On every way out, also after an error."""
        if self.open_ended:
            self.writer.set_run_metadata({**self.metadata, "duration_ticks": self.truth_end})
        self.writer.close()
        print(f"CLOSED {NAME} messages={self.writer.messages}", flush=True)


def _run(node: Node, stack: ExitStack) -> int:
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import TimeReference
    from stage_interfaces.msg import MoveRecord, SampleBlock
    from std_srvs.srv import Trigger

    path = declare(node, "bag_path", "")
    if not path:
        return fail(NAME, "parameter bag_path is required")
    metadata = json.loads(declare(node, "run_metadata", "{}"))
    topics = list(declare(node, "topics", list(RECORDED_TOPICS)))
    move_logs = [t for t in declare(node, "move_log_topics", [""]) if t]
    progress = [t for t in declare(node, "progress_topics", [""]) if t]
    writer = BagWriter(path, {**{topic: SAMPLE_BLOCK for topic in topics}, **{t: MOVE_RECORD for t in move_logs},
                              **{t: PROGRESS for t in progress}})
    writer.set_run_metadata(metadata)
    recording = _Recording(writer, metadata, topics, set(declare(node, "truth_topics", [TOPIC_TRUTH])),
                           declare(node, "flush_period_s", 1.0))
    stack.callback(recording.close)
    qos = reliable_qos()
    stop_requested = []
    for topic in topics:
        node.create_subscription(SampleBlock, topic, lambda data, t=topic: recording.write(t, data), qos, raw=True)
    for topic in move_logs:  # written as they come; not part of the completion handshake
        node.create_subscription(MoveRecord, topic, lambda data, t=topic: recording.write_record(t, data), qos,
                                 raw=True)
    for topic in progress:  # the plants' progress (simulated stamp, wall time_ref): the lead between them
        node.create_subscription(TimeReference, topic, lambda data, t=topic: recording.write_record(t, data),
                                 qos, raw=True)

    def on_stop(_request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        stop_requested.append(True)
        response.success = True
        response.message = f"bag closed with {writer.messages} messages"
        return response

    node.create_service(Trigger, "~/stop", on_stop)
    stop_dir = declare(node, "stop_dir", "")
    if stop_dir:
        from rclpy.clock import Clock, ClockType

        from stage_cell.launch.stop_tick import StopFolder

        folder = StopFolder(Path(stop_dir))

        def look_for_the_stop_tick() -> None:
            decided = folder.decision()
            if decided is not None:
                recording.stop_at(*decided)
                timer.cancel()

        # wall time: the node runs on simulated time (use_sim_time), which stands still once the plants hold
        timer = node.create_timer(0.05, look_for_the_stop_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
    announce_ready(node.get_name())
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spin_until_stopped(node, executor, lambda: bool(stop_requested), poll_s=0.2)
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, _run, argv)


if __name__ == "__main__":
    sys.exit(main())
