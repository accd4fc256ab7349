"""``stagecell design SPEC [--json] [--plots DIR]``: the design and analysis tools of issue 5."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path


def jsonable(value: object) -> object:
    """Infinities as the strings "inf"/"-inf", NaN as null, numpy scalars and arrays as numbers and lists."""
    try:
        import numpy as np
    except ImportError:  # pragma: no cover - numpy is a dependency
        np = None
    if np is not None and isinstance(value, np.ndarray):
        return [jsonable(v) for v in value.tolist()]
    if np is not None and isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return value
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return None if math.isnan(value) else value
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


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
