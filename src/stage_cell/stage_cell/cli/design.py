"""``stagecell design SPEC [--json] [--plots DIR]``: the design and analysis tools of issue 5."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from stage_cell.json_values import jsonable


def _designs() -> str:
    try:
        from stage_cell.config import available_names

        return ", ".join(available_names("designs")) or "(none)"
    except Exception:  # noqa: BLE001 - help text must never fail
        return "(config/designs not found)"


def cmd_design(args: argparse.Namespace) -> int:
    from stage_cell.config import ConfigError
    from stage_cell.design import run_design

    try:
        result = run_design(args.spec, Path(args.plots) if args.plots else None)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        payload = {"spec": result.spec, "kind": result.kind, **result.data}
        if result.plots:
            payload["plots"] = [str(p) for p in result.plots]
        print(json.dumps(jsonable(payload)))
        return 0
    print(f"design {result.spec} ({result.kind})")
    for line in result.table:
        print(line)
    for plot in result.plots:
        print(f"plot: {plot}")
    return 0


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    design = sub.add_parser(
        "design",
        help="run a controller/observer/filter design spec and report margins, responses, results",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=(
            "Run config/designs/SPEC.yaml (or a spec file given by path): build the plant and the\n"
            "controllers, compute what the spec asks (loop margins, frequency responses, optimization\n"
            "results, simulations through the offline engine) and print a table, or with --json one\n"
            "JSON object. Loop margins have the form {\"stable\", \"gain_margin_db\",\n"
            "\"gain_reduction_margin_db\", \"phase_margin_deg\", \"gain_crossover_hz\",\n"
            "\"phase_crossover_hz\"}; an infinite margin is the string \"inf\".\n\n"
            f"Specs: {_designs()}"
        ),
    )
    design.add_argument("spec", metavar="SPEC", help="design name in config/designs, or a path to a YAML file")
    design.add_argument("--json", action="store_true", help="print one JSON object")
    design.add_argument("--plots", metavar="DIR", help="write Bode, Nyquist and time-response PNGs to DIR")
    design.set_defaults(func=cmd_design)
