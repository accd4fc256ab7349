"""Time the offline engine of this checkout against the one of an earlier commit, in one process.

Usage: ``.venv/bin/python scripts/bench_offline_against.py REV [--scenario S] [--pairs N] [--cli ROUNDS]``

The package and ``config/`` of REV are extracted (``git archive``) into a temporary folder
and imported under another name (``stage_cell_at_rev``), so both engines run in this
process. They alternate run by run, after one warm-up run each, on the same scenario; a
busy or throttled machine then slows both alike, and the median of the paired ratios
(old wall time / new wall time) is the figure to quote. It prints the median and best
real-time factors of both and that ratio.

``--cli ROUNDS`` instead alternates the two commands ``stagecell bench --json`` as users
run them (each in its own process, with its own environment defaults, REV's package first
on ``PYTHONPATH``), ROUNDS times, and prints the median of the per-round ratios of their
median real-time factors.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import re
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "src/stage_cell/stage_cell"
ALIAS = "stage_cell_at_rev"


def _extract(rev: str, into: Path, rename: bool = True) -> None:
    archive = subprocess.run(["git", "-C", str(REPO), "archive", "--format=tar", rev, PACKAGE, "config"],
                             check=True, capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    if not rename:
        return
    package = into / PACKAGE
    renamed = package.with_name(ALIAS)
    package.rename(renamed)
    for source in renamed.rglob("*.py"):  # its imports of itself, under the new name
        text = source.read_text()
        source.write_text(re.sub(r"\bstage_cell(?=[.\s]|$)", ALIAS, text, flags=re.MULTILINE))


def _timed(run: object, scenario: object) -> float:
    started = time.perf_counter()
    run(scenario)
    return time.perf_counter() - started


def _cli_bench(rev: str, scenario: str, rounds: int) -> int:
    stagecell = str(REPO / ".venv" / "bin" / "stagecell")
    with tempfile.TemporaryDirectory(prefix="stagecell-bench-against-") as scratch:
        _extract(rev, Path(scratch), rename=False)
        old_env = {**os.environ, "PYTHONPATH": str(Path(scratch) / "src/stage_cell")}
        ratios, factors = [], {"old": [], "new": []}
        for _ in range(rounds):
            for name, env in (("old", old_env), ("new", dict(os.environ))):
                done = subprocess.run([stagecell, "bench", "--scenario", scenario, "--repeat", "15", "--json"],
                                      check=True, capture_output=True, text=True, env=env, cwd=REPO)
                factors[name].append(json.loads(done.stdout.splitlines()[-1])["real_time_factor_median"])
            ratios.append(factors["new"][-1] / factors["old"][-1])
    print(f"{scenario}: stagecell bench --json (median of 15 runs), {rounds} rounds alternating")
    for name, label in (("old", rev), ("new", "this checkout")):
        print(f"  {label:>14}: median factors {', '.join(f'{v:.1f}' for v in factors[name])}")
    print(f"  this checkout is {statistics.median(ratios):.2f} x faster (median of the per-round ratios)")
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("rev", help="the earlier commit (anything git names: 7b9999f, main~3, a tag)")
    parser.add_argument("--scenario", default="gantry_multirate_vsptc")
    parser.add_argument("--pairs", type=int, default=40, help="alternating runs of each engine (default 40)")
    parser.add_argument("--cli", type=int, metavar="ROUNDS", default=0,
                        help="alternate the two `stagecell bench` commands ROUNDS times instead")
    args = parser.parse_args()
    if args.cli:
        return _cli_bench(args.rev, args.scenario, args.cli)
    with tempfile.TemporaryDirectory(prefix="stagecell-bench-against-") as scratch:
        _extract(args.rev, Path(scratch))
        sys.path.insert(0, str(Path(scratch) / "src/stage_cell"))
        old_offline = importlib.import_module(f"{ALIAS}.engine.offline")
        old_scenario = importlib.import_module(f"{ALIAS}.scenario").load_scenario(args.scenario)
        from stage_cell.engine.offline import run_offline
        from stage_cell.scenario import load_scenario

        new_scenario = load_scenario(args.scenario)
        sim = run_offline(new_scenario).sim_seconds
        old_offline.run_offline(old_scenario)
        old, new = [], []
        for _ in range(args.pairs):
            old.append(_timed(old_offline.run_offline, old_scenario))
            new.append(_timed(run_offline, new_scenario))
    ratio = statistics.median(a / b for a, b in zip(old, new, strict=True))
    print(f"{args.scenario}, {sim:.4g} s simulated, {args.pairs} runs each, alternating")
    for name, walls in ((args.rev, old), ("this checkout", new)):
        print(f"  {name:>14}: median {sim / statistics.median(walls):6.1f}, best {sim / min(walls):6.1f} "
              "simulated s per wall s")
    print(f"  this checkout is {ratio:.2f} x faster (median of the paired ratios)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
