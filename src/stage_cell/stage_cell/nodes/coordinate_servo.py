"""coordinate_servo: a stage's loops in its axes, in one node (000 Ch. 9, the Nano-stage II).

Waits for its plant's measurement (the six encoders) at each of its ticks on ``<ns>/measurement``
and for the feedforward chunks covering them, runs
:class:`~stage_cell.blocks.coordinate_servo.CoordinateServo` inside a
:class:`~stage_cell.blocks.feedback.FeedbackBlock` (sensor transform, one loop per axis, the
decoupling terms, actuator transform) and publishes the actuator inputs on its input topic. The
loop is the feedback node's (:func:`stage_cell.nodes.feedback.run_controller`): same waits,
timeouts and logs.

Parameters: ``scenario_file``; ``block`` (default: the only coordinate servo);
``feedforward_channels`` (the stream's layout, from the launcher); ``duration_ticks``;
``timeout_s``; ``startup_timeout_s``; ``log_block_ticks``; ``log_subscribers``.
"""

from __future__ import annotations

import sys
from contextlib import ExitStack
from typing import TYPE_CHECKING

from stage_cell.nodes.common import Body, run_node
from stage_cell.nodes.feedback import run_controller

if TYPE_CHECKING:
    from rclpy.node import Node

NAME = "coordinate_servo"


def body(node: Node, stack: ExitStack) -> Body:
    return run_controller(node, stack, "coordinate_servo", NAME)


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, body, argv)


if __name__ == "__main__":
    sys.exit(main())
