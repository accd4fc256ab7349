"""``stagecell``: the command-line entry point of the stage cell."""

from __future__ import annotations

import argparse
import sys


def _cmd_demo(args: argparse.Namespace) -> int:
    from stage_cell.demo_exchange import run_demo

    return run_demo(blocks=args.blocks, timeout_s=args.timeout)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="stagecell",
        description="Multirate precision-stage cell on ROS 2 Jazzy.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    demo = sub.add_parser(
        "demo",
        help="two processes exchange stage_interfaces messages over DDS",
        description=(
            "Start a plant process and a controller process that exchange "
            "stage_interfaces SampleBlock messages in lockstep and one Move service "
            "call over DDS, checking every field; prints what was exchanged."
        ),
    )
    demo.add_argument("--blocks", type=int, default=5, help="measurement blocks to exchange (default 5)")
    demo.add_argument("--timeout", type=float, default=20.0, help="seconds to wait for the peer (default 20)")
    demo.set_defaults(func=_cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
