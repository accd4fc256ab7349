"""``stagecell launch-file SCENARIO [--layout ...]``: print a ROS 2 Python launch description of the cell.

The file starts what ``stagecell launch SCENARIO --layout LAYOUT`` starts (:mod:`stage_cell.launch.launch_file`),
for users with a full ROS 2 install: the ``launch`` package is not installable here.
"""

from __future__ import annotations

import argparse
import sys

from stage_cell.engine.layouts import DEFAULT_LAYOUT, LAYOUTS


def cmd_launch_file(args: argparse.Namespace) -> int:
    from stage_cell.cli.ros import load_scenario_or_report
    from stage_cell.launch.launch_file import launch_file

    if args.layout not in LAYOUTS:
        print(f"error: unknown layout {args.layout!r}; layouts are {', '.join(LAYOUTS)}", file=sys.stderr)
        return 2
    scenario = load_scenario_or_report(args.scenario)
    if scenario is None:
        return 2
    sys.stdout.write(launch_file(scenario, args.layout))
    return 0


def add_subcommands(sub: argparse._SubParsersAction, scenario_list: str) -> None:
    from stage_cell.launch.launch_file import CAVEAT

    parser = sub.add_parser(
        "launch-file",
        help="print a ROS 2 launch file (Python) that starts the cell of a scenario, for a full ROS 2 install",
        description=(
            "Print a ROS 2 Python launch description (generate_launch_description(), launch and "
            "launch_ros.actions.Node) that starts the nodes `stagecell launch SCENARIO --layout LAYOUT` starts: the "
            "same node names, namespaces, parameters files, composed processes and recorder. "
            f"Use: stagecell launch-file SCENARIO > cell.launch.py; ros2 launch ./cell.launch.py. {CAVEAT} "
            f"Scenarios: {scenario_list}"),
    )
    parser.add_argument("scenario", metavar="SCENARIO", help="scenario name in config/scenarios, or a YAML path")
    # a bad layout is this command's own error (exit 2 naming it), not argparse's choices message
    parser.add_argument("--layout", default=DEFAULT_LAYOUT, metavar="LAYOUT",
                        help=f"process layout, one of {', '.join(LAYOUTS)} (default {DEFAULT_LAYOUT}), as for "
                             "stagecell launch: composed layouts run as one node-host process each")
    parser.set_defaults(func=cmd_launch_file)
