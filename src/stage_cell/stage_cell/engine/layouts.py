"""The process layouts of the ROS cell: which nodes share a process (docs/ros_cell.md, "Process layouts").

ROS 2 composition is the model: several nodes in one process, each still its own node (own
name, namespace, parameters and topics, seen by every ROS tool as before). This module only
names the layouts; :func:`stage_cell.engine.ros.compose` places a cell's nodes and
:mod:`stage_cell.nodes.host` runs a composed process. No rclpy here.
"""

from __future__ import annotations

import argparse

#: The process layouts (docs/ros_cell.md, "Process layouts"): ``per-node`` one process per node;
#: ``per-plant`` each plant with the blocks of its lockstep (its controllers, streams and preview chain)
#: in one process; ``single`` every node but the recorder in one process. Every node stays its own ROS 2
#: node (name, namespace, parameters, topics) in every layout.
LAYOUTS = ("single", "per-plant", "per-node")
DEFAULT_LAYOUT = "single"
#: Where a role's nodes come in a composed process's schedule: the plant, what answers it within the
#: tick, the streams made from its signals, then the preview chain that runs ahead.
ROLE_ORDER = {"controller": 1, "stream": 2, "preview": 3}


def process_of(layout: str, plant: str) -> str:
    """The composed process that hosts ``plant``'s nodes in ``layout`` (``""``: a process per node)."""
    if layout not in LAYOUTS:
        raise ValueError(f"unknown layout {layout!r}; layouts are {', '.join(LAYOUTS)}")
    if layout == "per-node":
        return ""
    return "cell" if layout == "single" else f"cell_{plant}"


def add_layout_argument(parser: argparse.ArgumentParser, choices: tuple[str, ...] = ()) -> None:
    """``--layout``: which nodes of the ROS cell share a process (docs/ros_cell.md, "Process layouts")."""
    parser.add_argument(
        "--layout", choices=choices or LAYOUTS, default=DEFAULT_LAYOUT,
        help=f"ros: process layout (default {DEFAULT_LAYOUT}): single = every node in one process, stepped in "
             "schedule order in one thread; per-plant = each plant with the nodes of its lockstep in one process; "
             "per-node = one process per node. The recorder always has a process of its own, and every node "
             "stays its own ROS 2 node (name, namespace, parameters, topics) in every layout")


def add_intra_process_argument(parser: argparse.ArgumentParser) -> None:
    """``--separate-bodies`` and ``--through-dds``: the slower ways of a composed process, for comparison."""
    parser.add_argument(
        "--separate-bodies", action="store_true",
        help="ros, composed layouts: every node runs its own body and hands its samples to the next as messages "
             "(default: the nodes of a lockstep whole in one process, a plant with its controllers and streams, "
             "are stepped together in memory in schedule order, each still its own ROS 2 node, every topic "
             "still on DDS for anyone else)")
    parser.add_argument(
        "--through-dds", action="store_true",
        help="ros, composed layouts: separate bodies with every sample through DDS, also between the nodes of one "
             "process (with --separate-bodies alone: handed to the readers of the same process directly while "
             "nobody else listens, as rclcpp's intra-process manager does)")


def step_together(args: argparse.Namespace) -> bool:
    """Whether a composed process steps its lockstep nodes together (neither ``--separate-bodies`` nor
    ``--through-dds``)."""
    return not (getattr(args, "separate_bodies", False) or getattr(args, "through_dds", False))
