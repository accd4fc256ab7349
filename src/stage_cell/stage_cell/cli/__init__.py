"""``stagecell``: the command-line entry point of the stage cell.

One module per group of commands, each with an ``add_subcommands`` that registers its commands on
the parser (``set_defaults(func=...)``):

- :mod:`stage_cell.cli.run`: ``run`` and ``bench`` (the offline engine; ``--engine ros`` hands over to
  :mod:`stage_cell.cli.ros`);
- :mod:`stage_cell.cli.ros`: ``demo``, ``exchange``, ``launch``, ``move``, ``soak`` and the ROS side of
  ``run`` and ``bench``;
- :mod:`stage_cell.cli.analysis`: ``analyze``, ``compare``, ``recover`` (recorded bags);
- :mod:`stage_cell.cli.design`: ``design``;
- :mod:`stage_cell.cli.graph`: ``kinds`` and ``schedule`` (the registry, a scenario's schedule);
- :mod:`stage_cell.cli.sweep`: ``sweep``.

What the commands print about a run (its summary, the metric table) is :mod:`stage_cell.analysis`'s,
so that the sweep and the ROS engine use it without importing the command line. Nothing outside
this package imports it (test/unit/test_import_graph.py).
"""

from __future__ import annotations

import argparse
import os

# One BLAS thread per process, set before numpy loads (the user's own setting wins): the cell's matrices
# are small (a few dozen rows), where OpenBLAS's thread pool costs more than it brings (about 10 % of
# the offline engine's time), and the cell already runs one process per node and a sweep one per core.
# The nodes, the sweep's workers and the design tools inherit it. Every module of this package runs
# this first (Python imports a package before its modules).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _scenario_list() -> str:
    try:
        from stage_cell.scenario import scenario_names

        return ", ".join(scenario_names())
    except Exception:  # noqa: BLE001 - help text must never fail
        return "(config/scenarios not found)"


def build_parser(list_scenarios: bool = True) -> argparse.ArgumentParser:
    # the command modules are imported here, not at the top, so that `python -m stage_cell.cli.analysis`
    # runs that module as __main__ without importing it a second time
    from stage_cell.cli import analysis, design, graph, launch_file, ros, run, sweep

    parser = argparse.ArgumentParser(
        prog="stagecell",
        description="Multirate precision-stage cell on ROS 2 Jazzy.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    # the shipped scenarios, named in the help texts: loading them imports the whole graph (0.3-0.5 s), which
    # a command that does not show help (move, analyze, ...) does not need
    scenarios = _scenario_list() if list_scenarios else "see stagecell run --help"
    ros.add_demo_subcommands(sub)
    run.add_subcommands(sub, scenarios)
    ros.add_subcommands(sub, scenarios)
    launch_file.add_subcommands(sub, scenarios)
    analysis.add_subcommands(sub)
    design.add_subcommands(sub)
    graph.add_subcommands(sub, scenarios)
    sweep.add_subcommands(sub)
    return parser


def native_output_to_stderr() -> None:
    """From now on, what native code writes to file descriptor 1 goes to stderr; ``sys.stdout`` keeps stdout.

    A command's stdout is its output (``--json`` summaries, the ``READY`` line that scripts wait for), but the
    DDS middleware of an rclpy node in this process writes its own log lines to fd 1 (Fast DDS's default log
    consumer: ``[RTPS_TRANSPORT_SHM Error] Failed init_port ...`` when a killed process left a shared-memory
    port locked), which would break a reader of the JSON. Children started without their own stdout inherit
    fd 1 and so write to stderr too: pass ``stdout=sys.stdout`` to keep theirs on stdout.
    """
    import io
    import sys

    old = sys.stdout
    if old is None or getattr(old, "_stagecell_saved_stdout", False):
        return
    try:
        fd = old.fileno()
    except (AttributeError, OSError, ValueError):  # not a file: nothing native writes there
        return
    old.flush()
    saved = os.dup(fd)
    os.dup2(2, fd)
    binary = os.fdopen(saved, "wb", buffering=0 if old.write_through else -1)
    new = io.TextIOWrapper(binary, encoding=old.encoding, errors=old.errors, line_buffering=old.line_buffering,
                           write_through=old.write_through)
    new._stagecell_saved_stdout = True  # type: ignore[attr-defined]
    sys.stdout = new


def main(argv: list[str] | None = None) -> int:
    import sys

    if argv is None:  # the process's entry (the console script, python -m): its stdout is the command's
        native_output_to_stderr()
    given = sys.argv[1:] if argv is None else argv
    wants_help = not given or any(a in ("-h", "--help") for a in given)
    args = build_parser(list_scenarios=wants_help).parse_args(argv)
    return int(args.func(args))
