"""``stagecell sweep SPEC``: robustness maps and Monte Carlo studies on Dask (issue 13)."""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

from stage_cell.engine.layouts import add_layout_argument
from stage_cell.json_values import jsonable

DEFAULT_OUT = Path("runs") / "sweeps"


def _sweeps() -> str:
    try:
        from stage_cell.config import available_names

        return ", ".join(available_names("sweeps")) or "(none)"
    except Exception:  # noqa: BLE001 - help text must never fail
        return "(config/sweeps not found)"


class ProgressBar:
    """``[#####.....] 120/273 done, 2 failed, ETA 0:12`` on stderr, redrawn in place on a terminal."""

    def __init__(self, stream: object = sys.stderr, width: int = 30) -> None:
        self.stream, self.width = stream, width
        self._tty = getattr(stream, "isatty", lambda: False)()
        self._last = -1.0

    def __call__(self, done: int, total: int, failed: int, eta_s: float) -> None:
        import time

        now = time.monotonic()
        if not self._tty and done < total and now - self._last < 5.0:
            return  # a log, not a terminal: a line every 5 s and at the end
        self._last = now
        filled = int(self.width * done / total) if total else self.width
        eta = "--" if not math.isfinite(eta_s) else f"{int(eta_s) // 60}:{int(eta_s) % 60:02d}"
        line = f"[{'#' * filled}{'.' * (self.width - filled)}] {done}/{total} done, {failed} failed, ETA {eta}"
        end = "\n" if done >= total or not self._tty else ""
        print(("\r" if self._tty else "") + line, end=end, file=self.stream, flush=True)


def _run(args: argparse.Namespace, spec: object, out: Path, workers: int | None, resume: bool) -> object:
    from stage_cell.sweep.runner import run_sweep

    return run_sweep(spec, out, workers=workers, scheduler=args.scheduler, engine=args.engine, resume=resume,
                     timeout_s=args.timeout, layout=args.layout, progress=None if args.quiet else ProgressBar())


def cmd_sweep(args: argparse.Namespace) -> int:
    from stage_cell.config import ConfigError
    from stage_cell.sweep import report
    from stage_cell.sweep.spec import load_sweep

    try:
        spec = load_sweep(args.spec)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else DEFAULT_OUT / spec.name
    bench = None
    try:
        if args.bench:
            # the same points with 1 worker (in a scratch folder) and with N (into DIR), from scratch, in one command
            with tempfile.TemporaryDirectory(prefix="stagecell-sweep-bench-") as scratch:
                one = _run(args, spec, Path(scratch), 1, False)
            count = args.workers or 2
            run = _run(args, spec, out, count, False)
            bench = {"points_per_second": {"1": one.points_per_second, str(count): run.points_per_second},
                     "speedup": run.points_per_second / one.points_per_second if one.points_per_second else None}
        else:
            run = _run(args, spec, out, args.workers, args.resume)
        plots = report.plot(run, out / "plots")
        table = report.write_table(run, out / "results.parquet")
        html = report.write_report(run, out / "report.html", plots)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    info = report.summary(run)
    info.update({"table": str(table), "report": str(html), "plots": [str(p) for p in plots]})
    if bench is not None:
        info["bench"] = bench
    if args.json:
        print(json.dumps(jsonable(info, nan="nan")))
        return 0
    print(f"sweep {spec.name}: {info['total']} points ({info['ran']} run, {info['skipped']} from before), "
          f"{info['failures']} not ok, {info['wall_seconds']:.1f} s, {info['points_per_second']:.2f} points/s "
          f"on {info['workers']} workers")
    for status, count in info["statuses"].items():
        print(f"  {status}: {count}")
    if "ranking" in info:  # the spec's ranking (000 Sec. 6.4.4, Fig. 6.7), most sensitive first
        worst = info["ranking_worst"]
        ranked = ", ".join(f"{c} {worst[str(c)]:.3g}" if worst[str(c)] is not None else f"{c} none"
                           for c in info["ranking"])
        print(f"ranking of {info['ranking_by']} by the worst {info['ranking_figure']}: {ranked}")
        if "text_ranking" in info:
            same = info["ranking_agrees_with_text"]
            print(f"  text: {', '.join(map(str, info['text_ranking']))}"
                  + (" (the same)" if same else f"; differs: {'; '.join(info['ranking_differences'])}"))
    if bench is not None:
        rates = ", ".join(f"{k} worker(s) {v:.2f} points/s" for k, v in bench["points_per_second"].items())
        print(f"bench: {rates}; speed-up {bench['speedup']:.2f} x")
    print(f"table: {table}\nreport: {html}")
    return 0


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    sweep = sub.add_parser(
        "sweep",
        help="robustness maps and Monte Carlo over a scenario or design, on Dask",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=(
            "Run config/sweeps/SPEC.yaml (or a spec file given by path): every point of its axes (grids\n"
            "and Monte Carlo draws over keys of a scenario or design spec and the files they reference)\n"
            "as an independent task on Dask's distributed scheduler: a LocalCluster with one single-\n"
            "threaded worker process per core, or the scheduler at --scheduler. Each point's record goes\n"
            "to DIR/points/<key>.json as it arrives (key: a hash of the point's resolved documents);\n"
            "then DIR/results.parquet (one row per point: axis values, figures, status, reason),\n"
            "DIR/plots/ and DIR/report.html. A point that is rejected, unstable, fails or times out is\n"
            "recorded with its reason; the sweep goes on.\n\n"
            f"Sweeps: {_sweeps()}"
        ),
    )
    sweep.add_argument("spec", metavar="SPEC", help="sweep name in config/sweeps, or a path to a YAML file")
    sweep.add_argument("--workers", type=int, default=None, metavar="N",
                       help="LocalCluster worker processes (default: one per core); with --bench the larger count")
    sweep.add_argument("--scheduler", metavar="ADDRESS",
                       help="use a running Dask scheduler, e.g. tcp://10.0.0.5:8786, instead of a LocalCluster")
    sweep.add_argument("--engine", choices=("offline", "ros"), default="offline",
                       help="run scenario points offline (default) or through ROS, each worker on its own "
                            "ROS_DOMAIN_ID (ROS_DOMAIN_ID + 1 + worker index) with localhost-only discovery")
    add_layout_argument(sweep)
    sweep.add_argument("--out", metavar="DIR", help=f"results folder (default {DEFAULT_OUT}/SPEC)")
    sweep.add_argument("--resume", action="store_true", help="skip the points whose record is already in DIR")
    sweep.add_argument("--json", action="store_true",
                       help='print one JSON object: {"points": [...], "statuses", "failures", "wall_seconds", '
                            '"points_per_second", ...}')
    sweep.add_argument("--bench", action="store_true",
                       help="first run every point with 1 worker and with --workers (default 2), from scratch, "
                            "and report both rates and the speed-up")
    sweep.add_argument("--timeout", type=float, default=600.0, metavar="S",
                       help="seconds a ROS point may take before it is recorded as timed out (default 600)")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    sweep.set_defaults(func=cmd_sweep)
