"""attitude_controller: the AF/LV attitude controller block of the scenario (000 Ch. 4).

Waits for its plant's measurement (the image sensor) at each of its ticks k (multiples of
n_y = 16 in the aflv_* scenarios) on ``<ns>/measurement`` and, with a preview, for the scan
axis's feedforward chunks covering ticks k .. k + n_y + 2 on that block's topic (the thrust
``u_o`` and the nominal scan position the VSPTC target is predicted from, 000 Sec. 4.5); runs
:class:`~stage_cell.blocks.attitude.AttitudeBlock` and publishes the leveling-input block of
ticks k .. k + n_y - 1 on its input topic. The loop is the feedback node's
(:func:`stage_cell.nodes.feedback.run_controller`): same waits, timeouts and logs.

Parameters: ``scenario_file``; ``block`` (default: the only attitude controller);
``feedforward_channels`` (the preview stream's layout, from the launcher); ``duration_ticks``;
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

NAME = "attitude_controller"


def body(node: Node, stack: ExitStack) -> Body:
    return run_controller(node, stack, "attitude_controller", NAME)


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, body, argv)


if __name__ == "__main__":
    sys.exit(main())
