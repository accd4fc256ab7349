"""``stagecell analyze``, ``compare``, ``recover`` and ``export``: metrics, plots, reports and exports of bags.

:func:`add_subcommands` registers them on the ``stagecell`` parser; this module
also runs on its own: ``python -m stage_cell.cli.analysis analyze BAG``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from stage_cell.json_values import jsonable

if TYPE_CHECKING:  # stage_cell.analysis (rosbags, matplotlib) is imported by the commands that need it
    from stage_cell.analysis import RunData

_METRICS_HELP = (
    "Errors are reference (/stage/reference channel <axis>.d0) minus true output\n"
    "(/stage/truth channel y.<axis>) over ticks 0 .. duration_ticks - 1, in SI units (m or rad):\n"
    "  max err @frames   max |error| at the frame instants (ticks that are multiples of T_r/T_u)\n"
    "  max err between   max |error| at the other ticks (between frames)\n"
    "  max err, rms err  over every tick; 3 sigma = 3 x standard deviation of the error\n"
    "  settling [s]      from the end of the motion (metadata settle_start_tick) until |error|\n"
    "                    stays within the axis tolerance; 'never' if it does not, 'no tolerance'\n"
    "                    if the scenario sets none\n"
    "Gaps or disagreeing samples in the bag's topics are reported as warnings on stderr (and in\n"
    "the JSON 'problems' list); metrics are then computed on the samples present.\n"
    "Exit status: 0 ok, 2 when a path is not a readable bag of the cell, 1 when an output cannot be written."
)


def _moves(run: RunData) -> tuple[list[dict], dict] | None:
    """Per-move results and their summary when the bag has a move log with moves; else None."""
    from stage_cell.analysis import BagError, move_results, move_summary
    from stage_cell.bag import read_moves

    try:
        moves = read_moves(run.bag)
    except Exception as exc:  # rosbags raises several unrelated types for broken bags
        raise BagError(f"{run.bag}: cannot read the move log: {type(exc).__name__}: {exc}") from exc
    if not moves:
        return None
    results = move_results(run, moves)
    return results, move_summary(results)


def _describe(run: RunData) -> str:
    meta = run.metadata
    engine = f", engine {meta['engine']}" if "engine" in meta else ""
    return (f"scenario {run.scenario or '?'}{engine}: {run.duration_ticks * run.tick_period_s:.4g} s, "
            f"T_u = {run.tick_period_s * 1e3:.4g} ms, frame = {run.frame_ticks} ticks, "
            f"end of motion at tick {run.settle_start_tick}")


def _warn(run: RunData) -> None:
    for problem in run.problems:
        print(f"warning: {run.bag}: {problem}", file=sys.stderr)


def _load(paths: list[Path]) -> list[RunData]:
    from stage_cell.analysis import load_run

    return [load_run(path) for path in paths]


def _line_text(lines: dict[str, dict[str, float]], above_hz: float) -> list[str]:
    return [f"error line {axis}: {found['frequency_hz']:.4g} Hz, amplitude {found['amplitude']:.4g} "
            f"(strongest above {above_hz:g} Hz)" for axis, found in lines.items()]


def _cmd_analyze(args: argparse.Namespace) -> int:
    from stage_cell.analysis import (
        SYNC_NAME,
        BagError,
        error_lines,
        input_lines,
        input_summary,
        metric_table,
        run_metrics,
        sync_metrics,
        write_plots,
        write_report,
    )

    try:
        show_moves = -1 if args.moves == "all" else int(args.moves)
    except ValueError:
        print(f"error: --moves takes a number or 'all', got {args.moves!r}", file=sys.stderr)
        return 2
    try:
        (run,) = _load([args.bag])
        metrics = run_metrics(run)
        sync = sync_metrics(run)
        moves = _moves(run)
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    _warn(run)
    peaks, warnings = input_summary(run, metrics)
    lines = error_lines(run, args.lines_above_hz)
    summary: dict = {"bag": str(args.bag), "scenario": run.scenario, "metrics": metrics, "inputs": peaks,
                     "error_lines": lines, "warnings": warnings, "problems": run.problems,
                     **({"stopped": run.stopped} if run.stopped else {})}
    if sync is not None:
        summary["sync"] = sync
    if moves is not None:
        summary["moves"], summary["move_summary"] = moves
    try:
        if args.plots:
            summary["plots"] = [str(p) for p in write_plots(run, Path(args.plots))]
        if args.report:
            summary["report"] = str(write_report([run], Path(args.report), Path(args.plots) if args.plots else None))
    except OSError as exc:
        print(f"error: cannot write output: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(jsonable(summary, nan="nan")))
        return 0
    text = [f"{args.bag}", _describe(run), *([run.stopped] if run.stopped else []),
            *metric_table({**metrics, **({SYNC_NAME: sync} if sync is not None else {})}),
            *input_lines(peaks, warnings), *_line_text(lines, args.lines_above_hz)]
    if moves is not None:
        from stage_cell.analysis import move_lines

        text += move_lines(*moves, show_moves)
    if run.problems:
        text.append(f"{len(run.problems)} problem(s) in the bag, see the warnings")
    text += [f"plot: {plot}" for plot in summary.get("plots", [])]
    if "report" in summary:
        text.append(f"report: {summary['report']}")
    print("\n".join(text))
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:  # noqa: C901 - load, plot, report, print: each may fail on its own
    from stage_cell.analysis import SYNC_NAME, BagError, compare, metric_table, run_metrics, sync_metrics, write_report

    if len(args.bags) < 2:
        print("error: compare needs at least two bags", file=sys.stderr)
        return 2
    try:
        runs = _load(args.bags)
        metrics = [run_metrics(run) for run in runs]
        syncs = [sync_metrics(run) for run in runs]
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for run in runs:
        _warn(run)
    summary: dict = {
        "runs": [
            {"bag": str(path), "scenario": run.scenario, "metrics": m, "problems": run.problems,
             **({"sync": sync} if sync is not None else {})}
            for path, run, m, sync in zip(args.bags, runs, metrics, syncs, strict=True)
        ],
    }
    try:
        if args.plots:
            summary["plots"] = [str(p) for p in compare(runs, Path(args.plots)).plots]
        if args.report:
            summary["report"] = str(write_report(runs, Path(args.report), Path(args.plots) if args.plots else None))
    except OSError as exc:
        print(f"error: cannot write output: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(jsonable(summary, nan="nan")))
        return 0
    for number, (path, run, m, sync) in enumerate(zip(args.bags, runs, metrics, syncs, strict=True), start=1):
        if number > 1:
            print()
        print(f"[{number}] {path}")
        print(f"    {_describe(run)}")
        for line in metric_table({**m, **({SYNC_NAME: sync} if sync is not None else {})}):
            print(f"    {line}")
        if run.problems:
            print(f"    {len(run.problems)} problem(s) in the bag, see the warnings")
    for plot in summary.get("plots", []):
        print(f"plot: {plot}")
    if "report" in summary:
        print(f"report: {summary['report']}")
    return 0


def _cmd_recover(args: argparse.Namespace) -> int:
    from stage_cell.bag import recover_bag

    try:
        done = recover_bag(args.bag)
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    summary = {
        "bag": str(done.bag), "file": str(done.file), "recovered": done.recovered, "bytes_kept": done.bytes_kept,
        "bytes_dropped": done.bytes_dropped, "message_count": done.message_count, "topics": done.topics,
    }
    if args.json:
        print(json.dumps(summary))
        return 0
    if not done.recovered:
        print(f"{done.bag}: complete already ({done.message_count} messages); nothing changed")
        return 0
    print(f"{done.bag}: recovered {done.message_count} messages ({done.bytes_kept} bytes kept, "
          f"{done.bytes_dropped} bytes of a record cut off by the crash dropped); metadata.yaml rebuilt")
    for topic, count in sorted(done.topics.items()):
        print(f"  {topic}: {count}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from stage_cell.export import ExportError, export_bag

    try:
        done = export_bag(args.bag, args.out, args.to, args.topics)
    except ExportError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: cannot write output: {exc}", file=sys.stderr)
        return 1
    for note in done.notes:
        print(f"note: {note}", file=sys.stderr)
    summary = {"bag": str(done.bag), "to": done.to, "files": [str(f) for f in done.files], "samples": done.samples,
               "records": done.records, "notes": done.notes}
    if args.json:
        print(json.dumps(summary))
        return 0
    print(f"{done.bag} -> {', '.join(summary['files'])} ({done.to})")
    for topic, count in done.samples.items():
        print(f"  {topic}: {count} samples")
    for topic, count in done.records.items():
        print(f"  {topic}: {count} messages")
    return 0


_EXPORT_HELP = (
    "Write every sample of a bag on its own, for tools that do not know SampleBlock (DESIGN.md\n"
    "'Interfaces': many samples per message, channels named in the message).\n\n"
    "--to mcap (OUT: a new .mcap file)\n"
    "  One JSON message per sample (JSON Schema: Foxglove and PlotJuggler decode it without the\n"
    "  .msg definitions), on the topic it has in the bag, log and publish time = its simulated time\n"
    "  round(tick x T_u x 1e9) ns. Fields: tick, time_s [s] and the channels, split at their dots:\n"
    "  plot /stage/truth.y.X2 (true output X2) or /master/truth.u.tau_Nm (applied input). The\n"
    "  tracking errors (reference minus true output, SI units: m or rad) are /<plant>/error (as the\n"
    "  live view names them), one field per tracked output as analyze names it: /stage/error.X2,\n"
    "  /master/error.master.X. The move logs are JSON messages too. NaN and\n"
    "  infinities (JSON has none) are left out of the fields and named under 'nonfinite'.\n"
    "--to parquet | csv (OUT: a folder)\n"
    "  One table per stream period, OUT/period_<k>_ticks.parquet (.csv): the topics with a sample\n"
    "  every k ticks of T_u joined on the tick, columns tick, time_s [s], <topic>.<channel>; null\n"
    "  (CSV: empty) where a topic has no sample. Units (from the channel names: f_N is in N,\n"
    "  tau_Nm in N m; outputs and states carry none, all values are SI) in the Parquet field\n"
    "  metadata, in a '# units' comment line of the CSV. CSV floats are Python's repr (exact).\n\n"
    "Every value reads back as the bag holds it, bit for bit. Exit status: 0 ok, 2 when BAG is not a\n"
    "readable bag or a topic is not in it, 1 when an output exists already or cannot be written."
)


def add_subcommands(subparsers: argparse._SubParsersAction) -> None:
    """Register ``analyze``, ``compare``, ``recover`` and ``export`` on a parser's subparsers (``set_defaults``)."""
    analyze = subparsers.add_parser(
        "analyze",
        help="tracking metrics, plots and an HTML report of a recorded bag",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=(
            "Read a bag recorded by the cell (a rosbag2 directory, e.g. runs/<stamp>-<scenario>/bag)\n"
            "with only the message definitions stored in it and print the tracking metrics of every\n"
            "tracked axis.\n\n" + _METRICS_HELP
        ),
    )
    analyze.add_argument("bag", metavar="BAG", type=Path, help="rosbag2 bag directory (with metadata.yaml)")
    analyze.add_argument("--json", action="store_true",
                         help='print one JSON object {"bag", "scenario", "metrics": {axis: {...}}, "problems"}; '
                              'infinities as "inf", missing values as null')
    analyze.add_argument("--plots", metavar="DIR",
                         help="write PNG plots to DIR: tracking, error (with tolerance band), inputs, error spectrum")
    analyze.add_argument("--lines-above-hz", metavar="HZ", type=float, default=1.0,
                         help="report each axis's strongest error-spectrum line above HZ (default 1 Hz; a periodic "
                              "disturbance such as a motor's force ripple shows there)")
    analyze.add_argument("--report", metavar="FILE.html",
                         help="write a self-contained HTML report (metric table, run metadata, embedded plots)")
    analyze.add_argument("--moves", metavar="N|all", default="20",
                         help="per-move table of a bag with a move log: the first N moves (default 20; 'all'); "
                              "the summary line and --json always cover every move")
    analyze.set_defaults(func=_cmd_analyze)

    comp = subparsers.add_parser(
        "compare",
        help="tracking metrics of several bags side by side",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=(
            "Read two or more bags recorded by the cell and print one block of tracking metrics per\n"
            "run; optionally plot the tracking error of each axis of all runs overlaid.\n\n" + _METRICS_HELP
        ),
    )
    comp.add_argument("bags", metavar="BAG", type=Path, nargs="+", help="rosbag2 bag directories (two or more)")
    comp.add_argument("--json", action="store_true",
                      help='print one JSON object {"runs": [{"bag", "scenario", "metrics", "problems"}, ...]}')
    comp.add_argument("--plots", metavar="DIR", help="write one overlaid error plot per axis to DIR")
    comp.add_argument("--report", metavar="FILE.html",
                      help="write a self-contained HTML report: metric table of all runs, overlays, per-run plots")
    comp.set_defaults(func=_cmd_compare)

    recover = subparsers.add_parser(
        "recover",
        help="make a bag readable whose recorder died (rebuild metadata.yaml, like `ros2 bag reindex`)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=(
            "A recorder that is killed leaves its bag without metadata.yaml and its MCAP file without\n"
            "an end. The recorder writes whole MCAP chunks every second of simulated time, so what it\n"
            "had written is still there: this reads every complete record (a record cut off by the\n"
            "crash is dropped), writes them again as an indexed MCAP file in time order and rebuilds\n"
            "metadata.yaml (with the run description the recorder stored when it started). `stagecell\n"
            "analyze BAG` then reads what was recorded and says where the run was cut short. A complete\n"
            "bag is left as it is."
        ),
    )
    recover.add_argument("bag", metavar="BAG", type=Path, help="rosbag2 bag directory (holding one .mcap file)")
    recover.add_argument("--json", action="store_true",
                         help='print one JSON object {"bag", "recovered", "message_count", "topics", ...}')
    recover.set_defaults(func=_cmd_recover)

    export = subparsers.add_parser(
        "export",
        help="a bag as MCAP (one JSON message per sample, for Foxglove and PlotJuggler), Parquet or CSV",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=_EXPORT_HELP,
    )
    export.add_argument("bag", metavar="BAG", type=Path, help="rosbag2 bag directory (with metadata.yaml)")
    export.add_argument("out", metavar="OUT", type=Path,
                        help="--to mcap: the MCAP file to write (must not exist); parquet, csv: the folder of the "
                             "tables (created if needed)")
    export.add_argument("--to", choices=("mcap", "parquet", "csv"), default="mcap",
                        help="output format (default mcap)")
    export.add_argument("--topics", metavar="TOPIC", nargs="+",
                        help="topics to export (default: every SampleBlock topic, the derived /<plant>/error when "
                             "the bag has the run metadata, and to mcap the move logs); give them after BAG OUT")
    export.add_argument("--json", action="store_true",
                        help='print one JSON object {"bag", "to", "files", "samples": {topic: n}, "records", "notes"}')
    export.set_defaults(func=_cmd_export)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m stage_cell.cli.analysis",
        description="Analyze bags recorded by the stage cell: metrics, plots, HTML reports.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    add_subcommands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
