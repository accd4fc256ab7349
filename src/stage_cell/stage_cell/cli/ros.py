"""The ROS-side commands of ``stagecell``: ``demo``, ``exchange``, ``launch``, ``move``, ``soak``,
``run --engine ros`` and ``bench --engine ros``.

Every command here imports rclpy before it starts a process (the wheels
re-execute the interpreter at import; see :func:`stage_cell.engine.ros.ensure_rclpy`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

from stage_cell.core.trajectory import POINT_TO_POINT_ORDERS
from stage_cell.engine.layouts import add_intra_process_argument, add_layout_argument, step_together
from stage_cell.engine.live_view import LIVE_RATE_HZ, add_live_view_argument, live_view_option_error
from stage_cell.json_values import jsonable

if TYPE_CHECKING:  # the commands import what they need (rclpy first, see above)
    from collections.abc import Callable

    from stage_interfaces.action import Move as MoveAction

    from stage_cell.engine.ros import RosRun
    from stage_cell.launch.domain import DomainLease
    from stage_cell.launcher import Cell
    from stage_cell.scenario import Scenario

DEFAULT_RUNS = Path("runs")


def _error(message: str, code: int = 2) -> int:
    print(f"error: {message}", file=sys.stderr)
    return code


def load_scenario_or_report(name: str) -> Scenario | None:
    """The scenario ``name``, or None when it is invalid (the error is printed: the command then exits 2)."""
    from stage_cell.config import ConfigError
    from stage_cell.scenario import load_scenario

    try:
        return load_scenario(name)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return None


def _cell_failure(exc: Exception, run_dir: Path | None) -> int:
    print(f"error: {exc}", file=sys.stderr)
    if run_dir is not None:
        # The first node to exit is not always the one that saw the cause (a plant that timed out on a
        # stalled controller may exit after a sibling controller that timed out on the plant): show every
        # node's error line.
        shown = str(exc)
        for log in sorted((run_dir / "logs").glob("*.log")):
            for line in log.read_text(errors="replace").splitlines():
                if line.startswith("ERROR ") and line not in shown:
                    print(f"  also in {log.name}: {line}", file=sys.stderr)
        bag = run_dir / "bag"
        state = "closed" if (bag / "metadata.yaml").exists() else "not written"
        print(f"bag ({state}): {bag}; node logs: {run_dir / 'logs'}", file=sys.stderr)
    return 1


def _interrupted(exc: KeyboardInterrupt, run_dir: Path | None) -> int:
    """A run ended by Ctrl-C: at a tick every plant ran to (:class:`~stage_cell.engine.ros.StoppedAtTick`), or
    where it stood (a second Ctrl-C, or before the cell ran); exit code 130, as a shell has it."""
    from stage_cell.engine.ros import StoppedAtTick

    how = f"the cell {exc}: every topic is in the bag up to it" if isinstance(exc, StoppedAtTick) else \
        "the cell stopped where it stood"
    print(f"\ninterrupted: {how}", file=sys.stderr)
    if run_dir is not None:
        print(f"bag: {run_dir / 'bag'}", file=sys.stderr)
    return 130


def _latest_run_dir(root: Path, scenario: str) -> Path | None:
    candidates = sorted(root.glob(f"*-{scenario}*"), key=lambda p: p.stat().st_mtime) if root.is_dir() else []
    return candidates[-1] if candidates else None


# ---- run --engine ros ---------------------------------------------------------------------------


def cmd_run_ros(args: argparse.Namespace) -> int:
    from stage_cell.engine.ros import CellOptions, RunError, ensure_rclpy, is_commanded, print_progress_line, run_ros
    from stage_cell.launcher import CellError

    ensure_rclpy()
    if (args.through_dds or args.separate_bodies) and args.layout == "per-node":
        flag = "--through-dds" if args.through_dds else "--separate-bodies"
        return _error(f"{flag}: with --layout per-node every node runs its own body and every sample goes through "
                      "DDS already; it applies to the composed layouts (single, per-plant)")
    wrong = live_view_option_error(args)
    if wrong:
        return _error(wrong)
    scenario = load_scenario_or_report(args.scenario)
    if scenario is None:
        return 2
    root = Path(args.out) if args.out else DEFAULT_RUNS
    show = not (args.json or args.quiet) and sys.stderr.isatty()
    options = CellOptions(commanded=is_commanded(scenario), timeout_s=args.timeout,
                          network=getattr(args, "network", False), layout=args.layout,
                          intra_process=not args.through_dds, step_together=step_together(args),
                          live_port=getattr(args, "live", None),
                          live_rate_hz=getattr(args, "live_rate", LIVE_RATE_HZ))
    try:
        run = run_ros(scenario, root, options, progress=print_progress_line if show else None)
    except (CellError, RunError) as exc:
        if show:
            sys.stderr.write("\n")
        return _cell_failure(exc, _latest_run_dir(root, scenario.name))
    except KeyboardInterrupt as exc:
        return _interrupted(exc, _latest_run_dir(root, scenario.name))
    if show:
        sys.stderr.write("\n")
    from stage_cell.analysis import RUN_METRIC_KEYS

    keys = RUN_METRIC_KEYS
    summary = {
        "scenario": scenario.name,
        "engine": "ros",
        "sim_seconds": run.sim_seconds,
        "wall_seconds": run.total_wall_seconds,
        "metrics": {axis: {k: jsonable(m[k]) for k in keys} for axis, m in run.metrics.items()},
        "inputs": jsonable(run.inputs),
        "warnings": run.warnings,
        "bag": str(run.bag),
        "real_time_factor": run.real_time_factor,
    }
    if run.sync is not None:
        summary["sync"] = {k: jsonable(run.sync[k]) for k in keys}
    if args.json:
        print(json.dumps(summary))
        return 0
    if args.quiet:
        return 0
    _print_run(scenario, run)
    return 0


def _print_run(scenario: Scenario, run: RosRun) -> None:
    print(f"{scenario.name}: {scenario.description.strip()}")
    print(f"engine ros, {run.sim_seconds:.4g} s simulated; lockstep loop {run.wall_seconds:.3g} s "
          f"({run.real_time_factor:.3f} x real time, {run.wall_per_step_s * 1e3:.3f} ms per T_y); "
          f"{run.total_wall_seconds:.3g} s from launch to bag closed")
    from stage_cell.analysis import input_lines, metric_lines

    for line in metric_lines(run.metrics, run.sync):
        print(line)
    for line in input_lines(run.inputs, run.warnings):
        print(line)
    for problem in run.problems:
        print(f"warning: {problem}", file=sys.stderr)
    print(f"bag: {run.bag}")


# ---- launch -------------------------------------------------------------------------------------


def cmd_launch(args: argparse.Namespace) -> int:
    from stage_cell.engine.ros import (
        CellOptions,
        RunError,
        cell_nodes,
        ensure_rclpy,
        live_view_url,
        off_the_lockstep_cpus,
        plant_labels,
        wait_recorded,
    )
    from stage_cell.launch.domain import lease_domain
    from stage_cell.launcher import Cell, CellError, make_run_dir

    ensure_rclpy()
    scenario = load_scenario_or_report(args.scenario)
    if scenario is None:
        return 2
    rtf = args.max_real_time_factor
    if rtf is None:
        rtf = 1.0 if args.interactive else 0.0
    wrong = _launch_option_error(args, rtf) or live_view_option_error(args)
    if wrong:
        return _error(wrong)
    options = CellOptions(interactive=args.interactive, max_real_time_factor=rtf, timeout_s=args.timeout,
                          network=args.network, layout=args.layout, intra_process=not args.through_dds,
                          step_together=step_together(args), live_port=args.live, live_rate_hz=args.live_rate)
    run_dir = make_run_dir(Path(args.out) if args.out else DEFAULT_RUNS, scenario.name)
    bag = run_dir / "bag"
    nodes = cell_nodes(scenario, bag, options)
    try:
        lease = lease_domain(scenario.name, run_dir, options.network)
    except RuntimeError as exc:
        return _error(str(exc))
    lease.apply()  # this process's rclpy and every node it starts
    print(f"launching {scenario.name}: {', '.join(n.label for n in nodes)}; run folder {run_dir}", flush=True)
    print(lease.describe(), flush=True)
    try:
        with off_the_lockstep_cpus(nodes), Cell(nodes, run_dir, ready_timeout_s=options.startup_timeout_s) as cell:
            pids = ", ".join(f"{name} {pid}" for name, pid in cell.pids.items())
            print(f"all nodes ready (pids: {pids})", flush=True)
            if options.live_port is not None:
                print(f"live view: {live_view_url(cell)} (in Foxglove: Open connection, Foxglove WebSocket, this "
                      f"URL; README, \"Foxglove, live\")", flush=True)
            if args.interactive:
                _print_how_to_reach(scenario, lease, rtf)
            try:
                if args.interactive:
                    _supervise_live(cell, scenario, rtf, args.status_period)
                else:
                    for label in plant_labels(scenario):
                        cell.wait_for_line(label, "DONE plant_simulator", timeout_s=float("inf"))
                    wait_recorded(cell)
                    print("every plant finished the scenario and the bag holds it; stopping", flush=True)
            except KeyboardInterrupt:
                _stop_at_a_tick(cell, scenario, None if args.interactive else scenario.duration_ticks)
            cell.stop(together=True)
    except (CellError, RunError) as exc:
        return _cell_failure(exc, run_dir)
    except KeyboardInterrupt:
        print("\nstopped where it stood (a second Ctrl-C)", flush=True)
    finally:
        lease.release()
    print(f"bag: {bag}")
    return 0


def _launch_option_error(args: argparse.Namespace, rtf: float) -> str | None:
    """What is wrong with ``stagecell launch``'s options, if anything."""
    if not (math.isfinite(rtf) and rtf >= 0):
        return f"--max-real-time-factor must be >= 0 (0: unlimited), got {rtf}"
    if (args.through_dds or args.separate_bodies) and args.layout == "per-node":
        return "--through-dds, --separate-bodies: they apply to the composed layouts (single, per-plant)"
    if args.status_period is not None and not (math.isfinite(args.status_period) and args.status_period >= 0):
        return f"--status-period must be >= 0 seconds (0: no status line), got {args.status_period}"
    return None


def _supervise_live(cell: Cell, scenario: Scenario, rtf: float, status_period_s: float | None) -> None:
    """Supervise an interactive cell until Ctrl-C: a status line every ``status_period_s`` (default: 5 s on a
    terminal, else none) and the warning when it runs below the pace asked for (stage_cell.engine.live)."""
    from stage_cell.engine.live import LiveStatus
    from stage_cell.engine.ros import CellClient
    from stage_cell.launcher import supervise

    if status_period_s is None:
        status_period_s = 5.0 if sys.stdout.isatty() else 0.0
    processes: dict[int, list[str]] = {}
    for label, pid in cell.pids.items():
        processes.setdefault(pid, []).append(label)
    client = CellClient()
    try:
        status = LiveStatus(client, scenario, rtf, processes, period_s=status_period_s)
        next_poll = [time.monotonic()]

        def report() -> bool:
            if time.monotonic() >= next_poll[0]:
                next_poll[0] += 0.25
                for line, warning in status.poll():
                    print(line, file=sys.stderr if warning else sys.stdout, flush=True)
            return False

        supervise(cell, until=report)
    finally:
        client.close()


def _print_how_to_reach(scenario: Scenario, lease: DomainLease, rtf: float) -> None:
    from stage_cell.engine.ros import generator_node

    for spec in (scenario.blocks[name] for name in scenario.schedule.references()):
        where = "" if scenario.short_form else f" --generator {generator_node(scenario, spec.name)}"
        print(f"cell running at {rtf:g} x real time; axes {', '.join(spec.axes)}. Send moves with e.g.\n"
              f"  stagecell move --domain {lease.domain} {spec.axes[0]}=<target> --duration <s>{where}",
              flush=True)
    print(f"or, for other ROS 2 tools: export ROS_DOMAIN_ID={lease.domain} "
          f"ROS_AUTOMATIC_DISCOVERY_RANGE={lease.discovery}", flush=True)
    print("Ctrl-C stops the cell at a tick every plant runs to (a second Ctrl-C: where it stands).", flush=True)


def _stop_at_a_tick(cell: Cell, scenario: Scenario, duration_ticks: int | None) -> None:
    """The first Ctrl-C (or SIGTERM) of a running cell: every plant runs to one stop tick and the recorder holds
    every topic up to it (:func:`stage_cell.engine.ros.stop_at_a_tick`). If the plants do not agree in time the
    cell stops where it stands, as after a second Ctrl-C."""
    from stage_cell.engine.ros import StopTimeout, stop_at_a_tick

    print("\nstopping at a tick (Ctrl-C again to stop where it stands) ...", flush=True)
    try:
        tick = stop_at_a_tick(cell, scenario, duration_ticks)
    except StopTimeout as exc:
        print(f"warning: {exc}; stopping where it stands", file=sys.stderr, flush=True)
        return
    print(f"stopped at tick {tick} ({tick * scenario.T_u:.6g} s): every topic is in the bag up to it", flush=True)


# ---- move ---------------------------------------------------------------------------------------


def _parse_targets(items: list[str]) -> tuple[tuple[str, ...], tuple[float, ...]] | str:
    axes, targets = [], []
    for item in items:
        axis, sep, value = item.partition("=")
        if not sep or not axis:
            return f"expected AXIS=TARGET, got {item!r}"
        try:
            targets.append(float(value))
        except ValueError:
            return f"target of {axis} is not a number: {value!r}"
        axes.append(axis)
    return tuple(axes), tuple(targets)


def _reach_cell(domain: int | None) -> int | str:
    """Point this process at a cell's domain: ``--domain``, else ``ROS_DOMAIN_ID``, else the one running cell.

    Returns the domain, or the reason (no cell, or several: they are listed) as a string.
    """
    import os

    from stage_cell.launch.domain import running_cells

    if domain is None and os.environ.get("ROS_DOMAIN_ID", "").strip():
        return int(os.environ["ROS_DOMAIN_ID"])
    if domain is None:
        cells = running_cells()
        if not cells:
            return ("no running cell found (start one with `stagecell launch SCENARIO --interactive`), and "
                    "ROS_DOMAIN_ID is not set; give --domain")
        if len(cells) > 1:
            listed = "\n".join(f"  --domain {c['domain']}: {c['scenario']} ({c['run_dir']})" for c in cells)
            return f"{len(cells)} cells are running; choose one with --domain:\n{listed}"
        domain = int(cells[0]["domain"])
        print(f"cell {cells[0]['scenario']} on ROS domain {domain} ({cells[0]['run_dir']})", file=sys.stderr)
    if not 0 <= domain <= 232:
        return f"--domain must be a ROS domain ID in 0 .. 232, got {domain}"
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return domain


def _move_wall_s(paced: list[tuple[float, int]], start_tick: int, end_tick: int) -> float | None:
    """The wall time a move of ticks ``start_tick .. end_tick`` took: its ticks at the pace of the cell between the
    action's first feedback ``(wall s, tick)`` at or after its start and the first at or after its end (feedback
    comes once per truth block); None when the feedback does not span the move."""
    begin = next(((w, t) for w, t in paced if t >= start_tick), None)
    end = next(((w, t) for w, t in paced if t >= end_tick), None)
    if begin is None or end is None or end[1] <= begin[1]:
        return None
    ticks_per_s = (end[1] - begin[1]) / (end[0] - begin[0]) if end[0] > begin[0] else None
    if not ticks_per_s:
        return None
    return (end_tick - start_tick) / ticks_per_s


def cmd_move(args: argparse.Namespace) -> int:  # noqa: C901 - one branch per transport (topic, service, action)
    from stage_cell.blocks.moves import MoveRequest
    from stage_cell.engine.ros import CellClient, RunError, ensure_rclpy

    parsed = _parse_targets(args.targets)
    if isinstance(parsed, str):
        return _error(parsed)
    ensure_rclpy()
    found = _reach_cell(args.domain)
    if isinstance(found, str):
        return _error(found)
    axes, targets = parsed
    request = MoveRequest(args.id or f"cli-{int(time.time() * 1000) % 10**9}", axes, targets, args.duration,
                          args.order, args.start_tick)
    client = CellClient()
    try:
        if args.via == "topic":
            client.move_goal(request, args.timeout, generator=args.generator)
            out = {"move_id": request.move_id, "sent": True, "via": "topic"}
            print(json.dumps(out) if args.json else f"move {request.move_id!r} published (fire and forget)")
            return 0
        if args.via == "service":
            response = client.move(request, args.timeout, generator=args.generator)
            out = {"move_id": request.move_id, "accepted": response.accepted, "reason": response.reason,
                   "start_tick": response.start_tick, "end_tick": response.end_tick}
            if args.json:
                print(json.dumps(out))
            elif response.accepted:
                print(f"move {request.move_id!r} accepted: ticks {response.start_tick} .. {response.end_tick}")
            else:
                print(f"move {request.move_id!r} rejected: {response.reason}")
            return 0 if response.accepted else 1

        shown: list[int] = []

        paced: list[tuple[float, int]] = []  # (wall s, tick) of every feedback: the cell's pace during the move

        def feedback(fb: MoveAction.Feedback) -> None:
            paced.append((time.monotonic(), int(fb.tick)))
            if args.json or (shown and shown[-1] == fb.tick):  # one line per tick of feedback
                return
            shown.append(fb.tick)
            errors = ", ".join(f"{a} {e:+.3e}" for a, e in zip(axes, fb.current_error, strict=False))
            sys.stderr.write(f"\r  tick {fb.tick}, progress {fb.progress:5.1%}, error {errors}   ")
            sys.stderr.flush()

        result = client.move_action(request, args.timeout, feedback, generator=args.generator)
        if not args.json and shown:
            sys.stderr.write("\n")
        if isinstance(result, str):  # rejected at goal time
            out = {"move_id": request.move_id, "accepted": False, "reason": result, "start_tick": -1,
                   "end_tick": -1}
            print(json.dumps(out) if args.json else f"move {request.move_id!r} rejected: {result}")
            return 1
        wall_s = _move_wall_s(paced, result.start_tick, result.end_tick)
        out = jsonable({
            "move_id": request.move_id, "accepted": True, "success": result.success, "reason": result.reason,
            "start_tick": result.start_tick, "end_tick": result.end_tick,
            "final_error": dict(zip(axes, result.final_error, strict=False)),
            "settling_time_s": result.settling_time_s, "duration_s": request.duration_s, "wall_s": wall_s,
        })
        if args.json:
            print(json.dumps(out))
        elif result.success:
            settle = "never" if out["settling_time_s"] is None else f"{result.settling_time_s:.4f} s"
            errors = ", ".join(f"{a} {e:+.3e}" for a, e in zip(axes, result.final_error, strict=False))
            took = "" if wall_s is None else f" took {wall_s:.3g} s of wall time"
            print(f"move {request.move_id!r} done: ticks {result.start_tick} .. {result.end_tick} "
                  f"({request.duration_s:g} s){took}, final error {errors}, settling {settle}")
            if result.reason:
                print(f"note: {result.reason}")
        else:
            print(f"move {request.move_id!r} rejected: {result.reason}")
        return 0 if result.success else 1
    except RunError as exc:
        return _error(str(exc), 1)
    finally:
        client.close()


# ---- bench --engine ros -------------------------------------------------------------------------


def _pingpong(mode: str, count: int, cpus: tuple[int, ...] | None) -> dict:
    """One echo process and one ping process (both on ``cpus`` if given); the ping's JSON line."""
    module = [sys.executable, "-m", "stage_cell.nodes.pingpong"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")

    def pin() -> None:
        if cpus:
            os.sched_setaffinity(0, cpus)

    with tempfile.TemporaryFile() as echo_log:
        echo = subprocess.Popen([*module, "echo", "--mode", mode, "--count", str(count)], stdout=echo_log,
                                stderr=subprocess.STDOUT, env=env, preexec_fn=pin)
        try:
            return _figures_of([*module, "ping", "--mode", mode, "--count", str(count)], env, pin, mode)
        finally:
            try:
                echo.wait(timeout=10)
            except subprocess.TimeoutExpired:
                echo.kill()
                echo.wait()


def _composed_floor(count: int, cpus: tuple[int, ...] | None) -> dict:
    """Two nodes in one process and one thread publishing and taking both ways (pinned to ``cpus`` if given)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")

    def pin() -> None:
        if cpus:
            os.sched_setaffinity(0, cpus)

    return _figures_of([sys.executable, "-m", "stage_cell.nodes.pingpong", "composed", "--count", str(count)], env,
                       pin, "composed")


def _figures_of(command: list[str], env: dict[str, str], pin: Callable[[], None], what: str,
                timeout_s: float = 300.0) -> dict:
    """The JSON line a ping-pong process prints (``stage_cell.nodes.pingpong``), as soon as it is printed.

    The process then has 10 s to exit; one that does not is killed with a note. Measured once on this machine:
    a ping process hung with a core busy in rclpy's ``destroy_node`` after it had printed its figures, which
    are then kept (a teardown does not change them).
    """
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(command, stdout=out, stderr=err, env=env, preexec_fn=pin)
        deadline = time.monotonic() + timeout_s
        try:
            while True:
                out.seek(0)
                lines = [ln for ln in out.read().decode(errors="replace").splitlines() if ln.startswith("{")]
                if lines:
                    figures = json.loads(lines[-1])
                    break
                if proc.poll() is not None or time.monotonic() > deadline:
                    err.seek(0)
                    why = err.read().decode(errors="replace").strip()[-2000:]
                    state = f"exited with code {proc.returncode}" if proc.poll() is not None else \
                        f"printed nothing in {timeout_s:g} s"
                    raise RuntimeError(f"pingpong ({what}) {state}: {why}")
                time.sleep(0.05)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                print(f"note: pingpong ({what}) did not exit within 10 s of printing its figures (its rclpy "
                      "teardown hung); killed, its figures kept", file=sys.stderr)
            return figures
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def _layout_figures(run: RosRun, floor_s: float, floor_mode: str) -> dict:
    per_step = run.wall_per_step_s
    return {
        "layout": run.layout, "floor_s": floor_s, "floor_mode": floor_mode, "cell_wall_per_step_s": per_step,
        "steps": run.steps, "ratio": per_step / floor_s, "real_time_factor": run.real_time_factor,
        "sim_seconds": run.sim_seconds, "loop_wall_seconds": run.wall_seconds, "startup_s": run.startup_s(),
        "shutdown_s": run.shutdown_s(), "bag": str(run.bag), "startup_cpu_s": dict(run.startup_cpu_s),
    }


def _against_floors(runs: dict[str, RosRun], floors: dict, placed_as_the_cell: str) -> dict:
    """:func:`_layout_figures` of each layout's run against its floor: for per-node the fastest round trip between
    two processes (and, beside it, the ratio to ``placed_as_the_cell``, the lean round trip placed as the cell
    places its pair: how much of the ratio is the placement), for a composed layout the composed floor."""
    between = {m: f for m, f in floors.items() if not m.startswith("composed")}
    figures = {}
    for layout, run in runs.items():
        pool = between if layout == "per-node" else {"composed/one_thread": floors["composed/one_thread"]}
        mode = min(pool, key=lambda m: pool[m]["mean_s"])
        figures[layout] = _layout_figures(run, pool[mode]["mean_s"], mode)
        if layout == "per-node":
            placed = floors[placed_as_the_cell]["mean_s"]
            figures[layout].update(placed_floor_mode=placed_as_the_cell, placed_floor_s=placed,
                                   ratio_to_placed_floor=figures[layout]["cell_wall_per_step_s"] / placed)
    return figures


def _versus_per_node(figures: dict) -> dict:
    """``versus_per_node`` (each composed layout's time per T_y and start-up over per-node's) and
    ``startup_bound`` (:func:`startup_bound` on this machine's CPUs), where ``per-node`` ran beside another."""
    if "per-node" not in figures or len(figures) < 2:
        return {}
    base = figures["per-node"]
    versus = {"versus_per_node": {
        layout: {"wall_per_step": f["cell_wall_per_step_s"] / base["cell_wall_per_step_s"],
                 "startup": f["startup_s"] / base["startup_s"]}
        for layout, f in figures.items() if layout != "per-node"}}
    bound = startup_bound(figures, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1)
    if bound is not None:
        versus["startup_bound"] = bound
    return versus


def startup_bound(figures: dict, cpus: int) -> dict | None:
    """How far a composed layout's start-up can fall below ``per-node``'s on ``cpus`` CPUs, from the processes'
    start-up CPU (``figures``: :func:`_layout_figures` by layout; None without ``per-node``).

    Each of per-node's P processes pays a fixed start-up F (the interpreter, numpy, rclpy, a DDS participant)
    before its node's own work W_i, and a composed host pays F once and then every W_i. While per-node keeps
    its CPUs busy (``per_node_busy`` near 1), its start-up is about (P F + W) / N on N CPUs and a host's at
    least F + W, so their ratio is at least N (F + W) / (P F + W) >= N / P, however small the W_i are made:
    ``ratio_floor``. ``measured`` is each composed layout's start-up over per-node's.
    """
    if "per-node" not in figures or not figures["per-node"]["startup_cpu_s"]:
        return None
    per_node = figures["per-node"]
    used = per_node["startup_cpu_s"]
    processes = len(used)
    return {
        "cpus": cpus, "per_node_processes": processes, "per_node_cpu_s": sum(used.values()),
        "per_node_busy": sum(used.values()) / (cpus * per_node["startup_s"]) if per_node["startup_s"] > 0 else 0.0,
        "ratio_floor": min(1.0, cpus / processes),
        "measured": {layout: f["startup_s"] / per_node["startup_s"] for layout, f in figures.items()
                     if layout != "per-node"},
    }


def _bench_table(args: argparse.Namespace, layouts: list[str], names: list[str]) -> int:
    """``--scenario all`` (or ``A,B,...``): each scenario's real-time factor per layout, as a Markdown table.

    Beside them, the offline engine's real-time factor with every block stepped by itself (the
    same block code, no transport: what the computation alone allows) and, for the fastest
    layout, its busiest composed process: the share of the lockstep loop's wall time its bodies
    ran (the host's ``busy_s``) and its two busiest nodes; a share near 100 % means that
    process's own work bounds the cell, not the transport.
    """
    from stage_cell.engine.offline import run_offline
    from stage_cell.engine.ros import CellOptions, RunError, is_commanded, run_ros
    from stage_cell.launcher import CellError
    from stage_cell.scenario import load_scenario

    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="stagecell-bench-"))
    rows = []
    for name in names:
        scenario = load_scenario(name)
        offline = run_offline(scenario, fuse=False)
        row = {"scenario": name, "sim_seconds": scenario.duration_ticks * scenario.T_u,
               "offline_block_path": offline.sim_seconds / offline.wall_seconds, "layouts": {}}
        for layout in layouts:
            try:
                run = run_ros(scenario, root, CellOptions(commanded=is_commanded(scenario), layout=layout))
            except (CellError, RunError) as exc:
                return _cell_failure(exc, _latest_run_dir(root, name))
            row["layouts"][layout] = {"real_time_factor": run.real_time_factor,
                                      "wall_per_step_s": run.wall_per_step_s, "busy": _busiest(run)}
        rows.append(row)
        if not args.json:
            figures = ", ".join(f"{layout} {f['real_time_factor']:.2f}" for layout, f in row["layouts"].items())
            print(f"  {name}: {figures}", file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps({"engine": "ros", "layouts": layouts, "scenarios": rows}))
        return 0
    print("| scenario | sim s | " + " | ".join(f"{layout} x real time" for layout in layouts)
          + " | offline block path x real time | fastest layout: its busiest process's work |")
    print("|---|---:|" + "---:|" * len(layouts) + "---:|---|")
    for row in rows:
        fastest = max(row["layouts"], key=lambda layout: row["layouts"][layout]["real_time_factor"])
        cells = " | ".join(f"{row['layouts'][layout]['real_time_factor']:.2f}" for layout in layouts)
        busy = row["layouts"][fastest]["busy"]
        what = f"{busy['share']:.0%} of the loop ({busy['nodes']})" if busy else "(per-node: not measured)"
        print(f"| {row['scenario']} | {row['sim_seconds']:.3g} | {cells} | {row['offline_block_path']:.1f} | "
              f"{fastest}: {what} |")
    return 0


def _busiest(run: RosRun) -> dict | None:
    """The composed process whose bodies ran longest (``HOST ... busy_s=`` of its log), as a share of the loop."""
    best = None
    for log in (run.run_dir / "logs").glob("cell*.log"):
        for line in log.read_text(errors="replace").splitlines():
            if line.startswith("HOST ") and " done: " in line and "busy_s=" in line:
                field = line.split("busy_s=", 1)[1].split()[0]
                busy = {k: float(v) for k, v in (item.rsplit(":", 1) for item in field.split(","))}
                total = sum(busy.values())
                if best is None or total > best["busy_s"]:
                    top = sorted(busy, key=busy.get, reverse=True)[:2]
                    loop = max(run.wall_seconds, 1e-9)
                    best = {"process": log.stem, "busy_s": total, "share": total / loop,
                            "nodes": ", ".join(f"{n} {busy[n] / loop:.0%}" for n in top)}
    return best


def _print_bench(summary: dict, floors: dict, figures: dict, scenario: str, round_trips: int) -> None:
    """The human-readable form of ``stagecell bench --engine ros``'s figures."""
    command_startup_s = summary["command_startup_s"]
    steps = next(iter(figures.values()))["steps"]
    trips = ", ".join(f"{name} {f['mean_s'] * 1e3:.3f} ms" for name, f in floors.items())
    print(f"bare rclpy round trips (mean of {round_trips}): {trips}")
    if "composed/one_thread" in floors:
        c = floors["composed/one_thread"]
        print(f"inside one process: {c['missed_takes']} of {c['takes']} takes found nothing (0: delivery is "
              f"synchronous)")
    print(f"cell {scenario}, {steps} T_y steps, recorder in its own process:")
    print(f"  {'layout':<10} {'ms/T_y':>8} {'floor ms':>9} {'ratio':>6} {'x real time':>11} {'startup s':>10} "
          f"{'shutdown s':>11}")
    for layout, f in figures.items():
        print(f"  {layout:<10} {f['cell_wall_per_step_s'] * 1e3:8.3f} {f['floor_s'] * 1e3:9.3f} {f['ratio']:6.2f} "
              f"{f['real_time_factor']:11.3f} {f['startup_s']:10.2f} {f['shutdown_s']:11.2f}")
    if "per-node" in figures:
        f = figures["per-node"]
        print(f"  per-node against the lean round trip placed as the cell places its pair ({f['placed_floor_mode']}, "
              f"{f['placed_floor_s'] * 1e3:.3f} ms): ratio {f['ratio_to_placed_floor']:.2f}")
    for key, what in (("single_separate_bodies", "single, each node its own body (--separate-bodies)"),
                      ("single_through_dds", "single, separate bodies, every sample through DDS (--through-dds)")):
        if key in summary:
            f = summary[key]
            print(f"  {what}: {f['cell_wall_per_step_s'] * 1e3:.3f} ms per T_y, ratio {f['ratio']:.2f}, "
                  f"{f['real_time_factor']:.3f} x real time, startup {f['startup_s']:.2f} s")
    for layout, versus in summary.get("versus_per_node", {}).items():
        print(f"  {layout} / per-node: time per T_y {versus['wall_per_step']:.3f}, start-up {versus['startup']:.3f}")
    print(f"start-up: from the launch of the cell to its first tick (this command's own start to the first tick: "
          f"{command_startup_s:.2f} s); shut-down: last tick to bag closed and analyzed")
    cpu = []
    for layout, f in figures.items():
        used = f["startup_cpu_s"]
        if used:
            busiest = max(used, key=used.__getitem__)
            cpu.append(f"{layout} {sum(used.values()):.2f} in {len(used)} (busiest {busiest} {used[busiest]:.2f})")
    if cpu:
        print(f"start-up CPU s of the cell's processes when every node was ready: {'; '.join(cpu)}")
    bound = summary.get("startup_bound")
    if bound is not None and bound["measured"]:
        measured = ", ".join(f"{layout} {ratio:.3f}" for layout, ratio in bound["measured"].items())
        print(f"start-up bound: per-node kept its {bound['cpus']} CPUs {bound['per_node_busy']:.0%} busy; each of its "
              f"{bound['per_node_processes']} processes pays the fixed start-up (interpreter, numpy, rclpy, a "
              f"participant) that a composed host pays once, so a composed layout's start-up cannot go below "
              f"{bound['cpus']} / {bound['per_node_processes']} = {bound['ratio_floor']:.3f} of per-node's on this "
              f"cell, however little the nodes' own work (measured: {measured})")
    for layout, f in figures.items():
        print(f"bag ({layout}): {f['bag']}")


def cmd_bench_live(args: argparse.Namespace) -> int:
    """``stagecell bench --engine ros --live``: the same cell without and with the live view, pairs in turn."""
    import socket
    import statistics

    from stage_cell.engine.layouts import DEFAULT_LAYOUT
    from stage_cell.engine.live_client import LiveViewClient
    from stage_cell.engine.ros import CellOptions, RunError, cpu_sets, ensure_rclpy, is_commanded, run_ros
    from stage_cell.launcher import CellError

    ensure_rclpy()

    if args.scenario == "all" or "," in args.scenario:
        return _error("--live: one --scenario at a time")
    scenario = load_scenario_or_report(args.scenario)
    if scenario is None:
        return 2
    layout = DEFAULT_LAYOUT if args.layout == "all" else args.layout
    repeat = args.repeat if args.repeat != 15 else 3  # 15 is the offline engine's default
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="stagecell-bench-live-"))
    per_step: dict[str, list[float]] = {"without": [], "with": []}
    received: list[int] = []
    for _ in range(repeat):
        for mode in ("without", "with"):
            client = None
            port = None
            if mode == "with":
                with socket.socket() as probe:  # a free port, for the client to connect to as soon as it serves
                    probe.bind(("127.0.0.1", 0))
                    port = probe.getsockname()[1]
                # on the CPUs the cell leaves to its recorder and the rest, as a viewer on this machine would be
                client = LiveViewClient(f"ws://127.0.0.1:{port}", cpus=cpu_sets(True)[1]).start()
            try:
                run = run_ros(scenario, root, CellOptions(commanded=is_commanded(scenario), layout=layout,
                                                          live_port=port))
            except (CellError, RunError) as exc:
                return _cell_failure(exc, _latest_run_dir(root, scenario.name))
            finally:
                if client is not None:
                    client.stop()
            if client is not None:
                if client.error is not None:
                    return _error(f"--live: the WebSocket client failed: {client.error!r}")
                received.append(len(client.samples))
            per_step[mode].append(run.wall_per_step_s)
    without, with_view = (statistics.median(per_step[m]) for m in ("without", "with"))
    summary = {"scenario": scenario.name, "engine": "ros", "layout": layout, "pairs": repeat,
               "wall_per_step_s": {"without": without, "with": with_view}, "ratio": with_view / without,
               "runs_wall_per_step_s": per_step, "live_messages_received": received}
    if args.json:
        print(json.dumps(summary))
        return 0
    print(f"cell {scenario.name}, layout {layout}, {repeat} pairs in turn (median time per T_y):")
    print(f"  without the live view: {without * 1e3:.3f} ms per T_y")
    print(f"  with the live view and a client subscribed to every channel: {with_view * 1e3:.3f} ms per T_y "
          f"(messages received per run: {', '.join(map(str, received))})")
    print(f"  ratio with / without: {with_view / without:.3f} (target: at most 1.10)")
    return 0


def cmd_bench_ros(args: argparse.Namespace) -> int:  # noqa: C901 - the runs, the floors, then the table
    from stage_cell.engine.layouts import LAYOUTS
    from stage_cell.engine.ros import CellOptions, RunError, cpu_sets, ensure_rclpy, is_commanded, run_ros
    from stage_cell.launch.domain import lease_domain
    from stage_cell.launcher import CellError

    ensure_rclpy()
    layouts = list(LAYOUTS) if args.layout == "all" else [args.layout]
    if args.scenario == "all" or "," in args.scenario:
        from stage_cell.scenario import scenario_names

        names = sorted(scenario_names()) if args.scenario == "all" else args.scenario.split(",")
        unknown = [n for n in names if n not in scenario_names()]
        if unknown:
            print(f"error: --scenario: no shipped scenario {unknown}; shipped: {', '.join(scenario_names())}",
                  file=sys.stderr)
            return 2
        return _bench_table(args, layouts, names)
    scenario = load_scenario_or_report(args.scenario)
    if scenario is None:
        return 2
    # The cells run first, so that the first one's start-up counts from the command's start (imports included).
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="stagecell-bench-"))
    runs: dict[str, RosRun] = {}
    shutdowns: dict[str, float] = {}
    command_startup_s = 0.0
    for layout in layouts:
        try:
            run = run_ros(scenario, root, CellOptions(commanded=is_commanded(scenario), layout=layout))
        except (CellError, RunError) as exc:
            return _cell_failure(exc, _latest_run_dir(root, scenario.name))
        shutdowns[layout] = run.shutdown_s()
        if not runs:
            command_startup_s = run.command_startup_s()
        runs[layout] = run
    alternatives: dict[str, RosRun] = {}
    if args.layout == "all":  # the other ways of a composed process, measured in the same command
        for key, kwargs in (("single_separate_bodies", {"step_together": False}),
                            ("single_through_dds", {"step_together": False, "intra_process": False})):
            try:
                alternatives[key] = run_ros(scenario, root, CellOptions(commanded=is_commanded(scenario),
                                                                        layout="single", **kwargs))
            except (CellError, RunError) as exc:
                return _cell_failure(exc, _latest_run_dir(root, scenario.name))
    # The floors: for one process per node, the fastest bare round trip between two processes (each waiting
    # style, free to run anywhere and both on the one core the cell gives its lockstep pair), and beside it the
    # lean one placed as the cell places its pair; for a composed process, two nodes in one process and one
    # thread, publishing and taking both ways.
    groups, _ = cpu_sets(True)
    per_node_groups, _ = cpu_sets(True, len(scenario.plants), one_process_per_node=True)
    placed_as_the_cell = "lean/any_cpu" if per_node_groups[0] is None else "lean/one_cpu"
    critical = groups[0]
    placements = {"any_cpu": None, "one_cpu": critical} if critical else {"any_cpu": None}
    with lease_domain("bench ping-pong", root) as lease:  # the processes alone in a domain, like a cell
        lease.apply()
        floors = {}
        if "per-node" in layouts:
            floors.update({f"{mode}/{where}": _pingpong(mode, args.round_trips, cpus)
                           for mode in ("executor", "lean") for where, cpus in placements.items()})
        if any(layout != "per-node" for layout in layouts):
            floors["composed/one_thread"] = _composed_floor(args.round_trips, critical)
    figures = _against_floors(runs, floors, placed_as_the_cell)
    for layout, f in figures.items():
        f["shutdown_s"] = shutdowns[layout]
    first = figures[layouts[0]]
    figures_other = {}
    for key, run in alternatives.items():
        figures_other[key] = _layout_figures(run, floors["composed/one_thread"]["mean_s"], "composed/one_thread")
        figures_other[key]["shutdown_s"] = run.shutdown_s()
    summary = {
        "scenario": scenario.name, "engine": "ros",
        "round_trips_s": {name: f["mean_s"] for name, f in floors.items()},
        "round_trips_median_s": {name: f["median_s"] for name, f in floors.items()},
        **{k: v for k, v in first.items()}, "command_startup_s": command_startup_s, "layouts": figures,
    }
    if "composed/one_thread" in floors:
        summary["composed_missed_takes"] = floors["composed/one_thread"]["missed_takes"]
    summary.update(figures_other)
    summary.update(_versus_per_node(figures))
    if args.json:
        print(json.dumps(summary))
        return 0
    _print_bench(summary, floors, figures, scenario.name, args.round_trips)
    return 0


# ---- parser -------------------------------------------------------------------------------------


def cmd_soak(args: argparse.Namespace) -> int:
    from stage_cell.engine.ros import ensure_rclpy
    from stage_cell.soak import main_report, soak

    ensure_rclpy()
    if args.moves < 1 or not (math.isfinite(args.duration) and args.duration > 0):
        return _error(f"--moves must be >= 1 and --duration > 0 s, got {args.moves} and {args.duration}")
    if not (math.isfinite(args.step) and args.step != 0):
        return _error(f"--step must be a finite, non-zero distance, got {args.step}")
    if load_scenario_or_report(args.scenario) is None:
        return 2
    try:
        report = soak(args.scenario, args.moves, args.duration, args.step, Path(args.out), layout=args.layout)
    except RuntimeError as exc:
        return _error(f"soak: {exc}")
    return main_report(report, args.json)


def add_subcommands(sub: argparse._SubParsersAction, scenario_list: str) -> None:
    launch = sub.add_parser(
        "launch",
        help="start the cell's node processes for a scenario and supervise them",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=(
            "Start every node of SCENARIO in the processes of --layout (parameter files in RUN/params,\n"
            "a log per node in RUN/logs, the bag in RUN/bag, RUN = --out/<stamp>-<scenario>), wait until\n"
            "all are ready and supervise them: if a process exits, the others are stopped, the bag is\n"
            "closed and the command exits non-zero naming the node that failed (or every node of a\n"
            "process that was killed) and the last log lines. Ctrl-C (or SIGTERM) stops the cell at a\n"
            "tick: every plant runs to one stop tick, the bag holds every topic up to it and says so; a\n"
            "second Ctrl-C stops it where it stands (SIGTERM, then SIGKILL after a grace period).\n\n"
            "Without --interactive the scenario's own trajectory runs to its end. With --interactive\n"
            "every axis holds its initial position, the cell runs paced at real time until Ctrl-C, and\n"
            "moves are sent by hand with `stagecell move`.\n\n"
            f"Scenarios: {scenario_list}"
        ),
    )
    launch.add_argument("scenario", metavar="SCENARIO", help="scenario name in config/scenarios, or a YAML path")
    launch.add_argument("--interactive", action="store_true", help="run until Ctrl-C, paced at real time")
    launch.add_argument("--network", action="store_true",
                        help="discovery on the subnet: the cell is reachable (and can be commanded) from other "
                             "machines; default: localhost only, in a leased domain of its own unless "
                             "ROS_DOMAIN_ID is set")
    launch.add_argument("--max-real-time-factor", type=float, default=None, metavar="X",
                        help="pace the plant at most X times real time (0: unlimited; default 1 with "
                             "--interactive, else 0)")
    launch.add_argument("--out", metavar="DIR", help=f"root of the run folders (default {DEFAULT_RUNS}/)")
    launch.add_argument("--status-period", type=float, default=None, metavar="S",
                        help="--interactive: print a status line (simulated time, achieved real-time factor, lag "
                             "between plants in ticks, moves queued) every S seconds (default 5 on a terminal, "
                             "else 0: none); a cell below 0.9 of the pace asked for is always warned of, once")
    launch.add_argument("--timeout", type=float, default=10.0, metavar="S",
                        help="seconds any lockstep wait may take before the run ends with an error (default 10)")
    add_layout_argument(launch)
    add_intra_process_argument(launch)
    add_live_view_argument(launch)
    launch.set_defaults(func=cmd_launch)

    move = sub.add_parser(
        "move",
        help="send a point-to-point move to a running cell",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=(
            "Send a move to the trajectory_generator of a running cell (`stagecell launch SCENARIO\n"
            "--interactive` in another shell, same ROS_DOMAIN_ID). Targets are absolute, in SI units\n"
            "(m or rad). --via service (default) prints accept/reject with the reason and the start and\n"
            "end ticks; --via action waits for the move and its settling window and prints the final\n"
            "error and settling time; --via topic publishes a MoveGoal and returns.\n\n"
            "Example: stagecell move X2=0.05 --duration 0.5 --order 5 --via action"
        ),
    )
    move.add_argument("targets", metavar="AXIS=TARGET", nargs="+", help="axis and absolute target (m or rad)")
    move.add_argument("--duration", type=float, required=True, metavar="S", help="move duration in seconds")
    move.add_argument("--order", type=int, default=5, choices=POINT_TO_POINT_ORDERS,
                      help="polynomial order (default 5; 3: the cubic speed profile of 000 Sec. 6.4.3)")
    move.add_argument("--start-tick", type=int, default=-1, metavar="K",
                      help="tick (T_u) at which the move starts; -1: as soon as possible (default)")
    move.add_argument("--id", default=None, help="move id (default: generated)")
    move.add_argument("--via", choices=("service", "action", "topic"), default="service")
    move.add_argument("--generator", default="/trajectory_generator", metavar="NODE",
                      help="the trajectory generator to command (default /trajectory_generator, the single-loop "
                           "cell's; a graph's are /<plant>/trajectory_generator or /<plant>/<block>, as "
                           "`stagecell launch` prints)")
    move.add_argument("--timeout", type=float, default=30.0, metavar="S",
                      help="seconds to wait for the cell's answer (default 30)")
    move.add_argument("--domain", type=int, metavar="ID",
                      help="the cell's ROS domain, as `stagecell launch` prints it (default: ROS_DOMAIN_ID if set, "
                           "else the one running cell; with several, they are listed)")
    move.add_argument("--json", action="store_true", help="print one JSON object")
    move.set_defaults(func=cmd_move)

    soak = sub.add_parser(
        "soak",
        help="hundreds of queued moves on a live cell, then the bag, memory and a replay checked",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=(
            "Launch SCENARIO --interactive at --max-real-time-factor 0, send --moves moves of --duration s\n"
            "as fast as the cell answers (service, action and topic in turn; each --step up or down), let the\n"
            "plant run past the last one, stop the cell and check: no bag warning, no late or duplicate\n"
            "input, every node's memory within 10 % of its value after the first 50 moves, per-move metrics\n"
            "for every accepted move equal to the action results, and the move log replayed through the\n"
            "offline engine giving the recorded reference and truth (1e-12 relative). Prints the wall time,\n"
            "the bag size per simulated minute and each node's peak RSS; exit 1 when a check fails."
        ),
    )
    soak.add_argument("scenario", metavar="SCENARIO", nargs="?", default="gantry_multirate_vsptc",
                      help="scenario (default gantry_multirate_vsptc)")
    soak.add_argument("--moves", type=int, default=1000, help="moves to send (default 1000)")
    soak.add_argument("--duration", type=float, default=0.2, metavar="S", help="seconds per move (default 0.2)")
    soak.add_argument("--step", type=float, default=0.005, metavar="M",
                      help="target step per move in SI units of the first axis (default 0.005)")
    soak.add_argument("--out", metavar="DIR", default=str(DEFAULT_RUNS), help=f"run folders (default {DEFAULT_RUNS})")
    soak.add_argument("--json", action="store_true", help="print one JSON object")
    add_layout_argument(soak)
    soak.set_defaults(func=cmd_soak)


# ---- demo and exchange --------------------------------------------------------------------------

DEMO_SCENARIOS = ("gantry_conventional", "gantry_multirate_vsptc")


def cmd_demo(args: argparse.Namespace) -> int:
    """``make demo``: both gantry scans through the ROS cell, then one comparison report."""
    from datetime import datetime

    from stage_cell.analysis import BagError, load_run, metric_table, write_report
    from stage_cell.engine.ros import CellOptions, RunError, ensure_rclpy, is_commanded, print_progress_line, run_ros
    from stage_cell.launcher import CellError

    ensure_rclpy()
    root = Path(args.out) if args.out else DEFAULT_RUNS
    folder = root / f"{datetime.now():%Y%m%d-%H%M%S}-demo"
    show = sys.stderr.isatty()
    runs = []
    for name in DEMO_SCENARIOS:
        scenario = load_scenario_or_report(name)
        if scenario is None:
            return 2
        print(f"running {name} through the ROS cell ...", flush=True)
        try:
            run = run_ros(scenario, folder, CellOptions(commanded=is_commanded(scenario), layout=args.layout),
                          progress=print_progress_line if show else None)
        except (CellError, RunError) as exc:
            return _cell_failure(exc, _latest_run_dir(folder, name))
        except KeyboardInterrupt as exc:
            return _interrupted(exc, _latest_run_dir(folder, name))
        if show:
            sys.stderr.write("\n")
        print(f"  {run.sim_seconds:.4g} s simulated at {run.real_time_factor:.3f} x real time; bag {run.bag}")
        runs.append(run)
    try:
        loaded = [load_run(run.bag) for run in runs]
        report = write_report(loaded, folder / "report.html", folder / "plots")
    except BagError as exc:
        return _error(str(exc), 1)
    print()
    for run, data in zip(runs, loaded, strict=True):
        print(f"{run.scenario}:")
        for line in metric_table(run.metrics):
            print(f"  {line}")
        for problem in data.problems:
            print(f"  warning: {problem}")
    conventional, multirate = (run.metrics["X2"]["settling_time"] for run in runs)
    if conventional is not None and multirate is not None:
        print(f"\nsettling time into s_range after t_acc: conventional {conventional:.3f} s, "
              f"multirate PTC {multirate:.3f} s ({conventional / multirate:.1f} x faster)")
    print(f"report: {report}")
    return 0


def cmd_exchange(args: argparse.Namespace) -> int:
    from stage_cell.demo_exchange import run_demo

    return run_demo(blocks=args.blocks, timeout_s=args.timeout)


def add_demo_subcommands(sub: argparse._SubParsersAction) -> None:
    """Register ``demo`` and ``exchange`` (the first commands ``stagecell --help`` lists)."""
    demo = sub.add_parser(
        "demo",
        help="both gantry scans through the ROS cell and a comparison report (make demo)",
        description=(
            "Run gantry_conventional and gantry_multirate_vsptc through the ROS cell (its nodes in the "
            "processes of --layout, recorded to a bag each), then write one HTML report comparing them under "
            "--out/<stamp>-demo/ and print the metric table and the report's path."
        ),
    )
    demo.add_argument("--out", metavar="DIR", help="root of the run folders (default runs/)")
    add_layout_argument(demo)
    demo.set_defaults(func=cmd_demo)

    exchange = sub.add_parser(
        "exchange",
        help="check the DDS set-up: two processes exchange stage_interfaces messages",
        description=(
            "Start a plant process and a controller process that exchange "
            "stage_interfaces SampleBlock messages in lockstep and one Move service "
            "call over DDS, checking every field; prints what was exchanged."
        ),
    )
    exchange.add_argument("--blocks", type=int, default=5, help="measurement blocks to exchange (default 5)")
    exchange.add_argument("--timeout", type=float, default=20.0, help="seconds to wait for the peer (default 20)")
    exchange.set_defaults(func=cmd_exchange)
