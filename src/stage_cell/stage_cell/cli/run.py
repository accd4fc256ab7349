"""``stagecell run`` and ``stagecell bench``: a scenario through the offline engine, its metrics or its speed.

With ``--engine ros`` both hand over to :mod:`stage_cell.cli.ros`; what ``run`` prints is
:func:`stage_cell.analysis.summary.run_summary` and :func:`stage_cell.analysis.metric_lines`, which a sweep's
worker uses too.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

from stage_cell.engine.layouts import LAYOUTS, add_intra_process_argument, add_layout_argument
from stage_cell.engine.live_view import add_live_view_argument

BENCH_SCENARIO = "gantry_multirate_vsptc"


def _cmd_run(args: argparse.Namespace) -> int:
    """Each scenario in turn (one JSON object per line with --json); the exit code is the worst one."""
    if args.engine != "ros" and args.live is not None:
        print("error: --live: the live view serves a cell's topics; it needs --engine ros", file=sys.stderr)
        return 2
    worst = 0
    for name in args.scenario:
        rc = _run_one(argparse.Namespace(**{**vars(args), "scenario": name}))
        worst = rc if worst == 0 or rc > worst else worst
        if rc == 130:  # interrupted: do not start the next one
            break
    return worst


def _run_one(args: argparse.Namespace) -> int:
    from stage_cell.cli.ros import load_scenario_or_report

    if args.engine == "ros":
        from stage_cell.cli.ros import cmd_run_ros

        return cmd_run_ros(args)
    scenario = load_scenario_or_report(args.scenario)
    if scenario is None:
        return 2
    from stage_cell.analysis import input_lines, metric_lines
    from stage_cell.analysis.summary import run_summary

    summary, result = run_summary(scenario)
    metrics, peaks, warnings, wall = summary["metrics"], summary["inputs"], summary["warnings"], summary["wall_seconds"]

    if args.out:
        out = Path(args.out)
        path = result.save_npz(out / f"{scenario.name}.npz")
        summary["series"] = str(path)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{scenario.name}: {scenario.description.strip()}")
        print(f"engine offline, {result.sim_seconds:.4g} s simulated in {wall:.3g} s "
              f"({result.sim_seconds / wall:.1f} x real time)")
        for line in metric_lines(metrics, summary.get("sync")):
            print(line)
        for line in input_lines(peaks, warnings):
            print(line)
        if args.out:
            print(f"series saved to {summary['series']}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from stage_cell.cli.ros import load_scenario_or_report
    from stage_cell.engine.offline import run_offline

    if args.engine == "ros":
        from stage_cell.cli.ros import cmd_bench_live, cmd_bench_ros

        return cmd_bench_live(args) if args.live else cmd_bench_ros(args)
    if args.live:
        print("error: --live: the live view serves a cell's topics; it needs --engine ros", file=sys.stderr)
        return 2
    if args.repeat < 1:
        print(f"error: --repeat must be >= 1, got {args.repeat}", file=sys.stderr)
        return 2
    scenario = load_scenario_or_report(args.scenario)
    if scenario is None:
        return 2
    run_offline(scenario)  # warm-up: imports, caches
    walls: list[float] = []
    block_walls: list[float] = []
    sim = 0.0
    for _ in range(args.repeat):
        # with --block-path, the two engines alternate run by run: a busy machine slows both alike
        started = time.perf_counter()
        result = run_offline(scenario)
        walls.append(time.perf_counter() - started)
        sim = result.sim_seconds
        if args.block_path:
            started = time.perf_counter()
            run_offline(scenario, fuse=False)
            block_walls.append(time.perf_counter() - started)
    best, median = min(walls), statistics.median(walls)
    summary = {
        "scenario": scenario.name,
        "engine": "offline",
        "sim_seconds": sim,
        "repeat": args.repeat,
        "wall_seconds_best": best,
        "wall_seconds_median": median,
        "real_time_factor_best": sim / best,
        "real_time_factor_median": sim / median,
    }
    line = (f"{scenario.name} (offline engine): {sim:.4g} s simulated; best of {args.repeat}: {best * 1e3:.1f} ms "
            f"= {sim / best:.1f} simulated s per wall s (median {sim / median:.1f})")
    if args.block_path:
        ratio = statistics.median(b / w for b, w in zip(block_walls, walls, strict=True))
        summary["block_path_real_time_factor_median"] = sim / statistics.median(block_walls)
        summary["fused_over_block_path_median_ratio"] = ratio
        line += (f"\nblock path (every block stepped by itself): median {sim / statistics.median(block_walls):.1f} "
                 f"simulated s per wall s; this engine is {ratio:.2f} x faster (median of the paired runs)")
    print(json.dumps(summary) if args.json else line)
    return 0


def add_subcommands(sub: argparse._SubParsersAction, scenario_list: str) -> None:
    """Register ``run`` and ``bench``; ``scenario_list`` is the list of scenarios ``run --help`` shows."""
    run = sub.add_parser(
        "run",
        help="run a scenario and print its tracking metrics",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=(
            "Run config/scenarios/SCENARIO.yaml (or any scenario file given by path) and print the\n"
            "tracking metrics of every tracked output: errors are reference minus output in SI units\n"
            "(m or rad); max_error_at_frames is taken at the frame instants (multiples of T_r);\n"
            "three_sigma is 3 times the standard deviation of the error over the run (000 Table 4.3);\n"
            "settling_time is measured from the end of the motion (for a scan, the end of the\n"
            "acceleration) until the error stays inside the scenario's tolerance band. A master-slave\n"
            "scenario (000 Ch. 3) adds the line y_m - y_s (JSON: \"sync\"), the master's true position\n"
            "minus the slave's, with the same keys, at the slave's frames. Several scenarios run one\n"
            "after the other (--json: one object per line), e.g. master_slave_ver{1,2,3,4}_disturbed.\n\n"
            f"Scenarios: {scenario_list}"
        ),
    )
    run.add_argument("scenario", metavar="SCENARIO", nargs="+",
                     help="scenario name in config/scenarios, or a path to a YAML file (several: run in turn)")
    run.add_argument("--engine", choices=("offline", "ros"), default="offline",
                     help="offline: the blocks in one Python loop (default); ros: the node processes of the "
                          "cell in lockstep over DDS, recorded to a bag and analyzed (adds \"bag\" and "
                          "\"real_time_factor\" to the JSON)")
    run.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    run.add_argument("--quiet", action="store_true", help="print nothing on success (ros: no progress line)")
    run.add_argument("--out", metavar="DIR",
                     help="offline: save every signal at T_u resolution to DIR/SCENARIO.npz; ros: root of the "
                          "run folders (default runs/)")
    run.add_argument("--network", action="store_true",
                     help="ros: discovery on the subnet (default: localhost only, a leased domain of its own)")
    run.add_argument("--timeout", type=float, default=10.0, metavar="S",
                     help="ros: seconds any lockstep wait may take before the run ends with an error (default 10)")
    add_layout_argument(run)
    add_intra_process_argument(run)
    add_live_view_argument(run)
    run.set_defaults(func=_cmd_run)

    bench = sub.add_parser(
        "bench",
        help="simulated seconds per wall second of a scenario",
        description=f"Time an engine on a scenario (default {BENCH_SCENARIO}). offline: simulated "
        "seconds per wall-clock second (best and median of --repeat runs, after one warm-up run). ros: the bare "
        "rclpy round trip between two processes (default executor and lean WaitSet ping-pong, free to run "
        "anywhere and both on one core; the faster is the floor, and per-node's ratio to the lean one placed as "
        "the cell places its lockstep pair is printed beside it), the cell's wall time per T_y step with every "
        "node and the recorder running as in `stagecell run --engine ros`, their ratio and the real-time factor; "
        "with --layout all, "
        "every process layout in turn, each against its own floor (per-node: two processes; a composed layout: "
        "two nodes in one process and one thread), with start-up and shut-down times, each process's start-up "
        "CPU, the ratios to per-node and the bound on the start-up ratio that the CPUs and processes set.",
    )
    bench.add_argument("--engine", choices=("offline", "ros"), default="offline")
    bench.add_argument("--round-trips", type=int, default=3000, help="ros: ping-pong round trips per mode")
    bench.add_argument("--out", metavar="DIR", help="ros: root of the run folder (default: a temporary folder)")
    bench.add_argument("--scenario", default=BENCH_SCENARIO,
                       help=f"scenario to time (default {BENCH_SCENARIO}); ros: 'all' (or a comma-separated "
                            "list A,B,...) prints every shipped (or each listed) scenario's real-time factor per "
                            "--layout as a Markdown table (docs/ros_cell.md)")
    bench.add_argument("--repeat", type=int, default=15, help="timed runs (default 15)")
    bench.add_argument("--block-path", action="store_true",
                       help="offline: also time the engine with every block stepped by itself (no fused "
                            "plant-servo loop), alternating run by run, and print the ratio")
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    add_layout_argument(bench, (*LAYOUTS, "all"))
    bench.add_argument("--live", action="store_true",
                       help="ros: the cell with and without the live view (a Foxglove WebSocket client subscribed to "
                            "every channel, in this process), --repeat pairs in turn (default 3 here): the median "
                            "time per T_y of each and their ratio")
    bench.set_defaults(func=_cmd_bench)
