"""``stagecell kinds`` and ``stagecell schedule``: the registry of block kinds and a scenario's schedule."""

from __future__ import annotations

import argparse

from stage_cell.json_values import jsonable


def add_subcommands(sub: argparse._SubParsersAction, scenario_list: str) -> None:
    kinds = sub.add_parser(
        "kinds", help="list the registered block kinds (stage_cell.kinds.KINDS)",
        description="The registry of block kinds: per kind its role, the YAML key of its period, its spec "
                    "type, the node module that runs it, its default ROS node name and the ports the bag "
                    "recorder keeps. A new kind is its spec module, its block module and one register line.")
    kinds.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    kinds.set_defaults(func=_cmd_kinds)
    schedule = sub.add_parser(
        "schedule", help="show a scenario's ports, edges, topics and the order of a tick",
        description="The schedule both engines execute (docs/ros_cell.md, 'The schedule'): every block's "
                    "declared ports, every edge (topic, writer.port -> reader.input, period in T_u, direct "
                    "feedthrough, subscriber count) and, per tick, the order: measure a plant, its controllers "
                    "answer, advance it, then the streams made from its signals.")
    schedule.add_argument("scenario", help=f"scenario name or YAML path; shipped: {scenario_list}")
    schedule.add_argument("--json", action="store_true", help="print one JSON object instead of the lines")
    schedule.set_defaults(func=_cmd_schedule)


def _cmd_kinds(args: argparse.Namespace) -> int:
    import json

    from stage_cell.kinds import KINDS

    rows = [{"kind": k.name, "role": k.role, "period_key": k.period_key,
             "spec": f"{k.spec_type.__module__}.{k.spec_type.__name__}", "node_module": k.node_module,
             "node_name": k.node_name, "recorded_ports": list(k.recorded_ports)} for k in KINDS.values()]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    columns = ("kind", "role", "period_key", "node_module", "node_name", "recorded_ports")
    cells = [[", ".join(r[c]) if isinstance(r[c], list) else str(r[c]) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    print("  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True)).rstrip())
    for row in cells:
        print("  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)).rstrip())
    return 0


def _cmd_schedule(args: argparse.Namespace) -> int:
    import json
    import sys

    from stage_cell.config import ConfigError
    from stage_cell.scenario import load_scenario

    try:
        scenario = load_scenario(args.scenario, validate=False)
        schedule = scenario.schedule
    except (ConfigError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(jsonable({
            "scenario": scenario.name,
            "ports": {name: {"inputs": [vars(p) for p in ports.inputs], "outputs": [vars(p) for p in ports.outputs]}
                      for name, ports in schedule.ports.items()},
            "edges": [dict(vars(e), subscribers=schedule.subscribers(e.topic)) for e in schedule.edges],
            "ticks": [vars(step) for step in schedule.ticks],
            "recorded": list(schedule.recorded),
        }), indent=2))
        return 0
    print(f"scenario {scenario.name}: T_u = {scenario.T_u:.6g} s, {len(scenario.plants)} plant(s), "
          f"{len(scenario.blocks)} block(s)")
    for name, ports in schedule.ports.items():
        role = schedule.role(name)
        ins = ", ".join(f"{p.name}<-{p.source}.{p.source_port}/{p.period_ticks}{'*' if p.feedthrough else ''}"
                        for p in ports.inputs) or "-"
        outs = ", ".join(f"{p.name}/{p.period_ticks}" for p in ports.outputs)
        print(f"ports {name} ({role}): in {ins}; out {outs}")
    for line in schedule.describe():
        print(line)
    print("(/n: every n T_u; *: direct feedthrough, the writer updates first within the tick)")
    return 0
