"""``stagecell soak``: a live cell under hundreds of queued moves, and what it left behind (issue 14).

It starts ``stagecell launch SCENARIO --interactive --max-real-time-factor 0`` (every node its
own process, the plant as fast as the lockstep goes), then sends ``--moves`` point-to-point
moves of ``--duration`` seconds as fast as the cell answers, cycling over the service, the
action (goal accepted, result awaited later) and the fire-and-forget topic. Each move goes
``--step`` metres (or radians) up or down from the last target, within ``[start, start + 5
steps]`` of the first axis, so every move is valid and they queue back to back.

When the plant has run past the last move's settling window the cell is stopped (SIGINT),
and the soak checks:

- the bag: no warning of the analysis (a gap, a tick sent twice with different data);
- the plant's DONE line (printed when the open-ended run is stopped): ``late_inputs=0``, no late or
  duplicate input;
- memory: every process's resident set (``/proc/PID/status`` VmRSS) at the end against after the
  first 50 moves (within 10 %), and its peak (VmHWM); a process is named by its node, or by the nodes
  it hosts (``--layout single``: ``plant_simulator+feedback+...``);
- per-move metrics for every accepted move (:mod:`stage_cell.analysis.moves`), and the action
  results equal to the analysis' final error and settling time;
- a replay of the recorded move log through the offline engine
  (:func:`stage_cell.blocks.moves.replay_scenario`): the same reference and truth samples
  within 1e-12 relative.

It prints the wall time, the bag's size per simulated minute and the figures above
(``--json``: one object), and exits 1 when a check fails.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from stage_cell.engine.layouts import DEFAULT_LAYOUT

_READY = re.compile(r"^all nodes ready \(pids: (?P<pids>[^)]*)\)$", re.MULTILINE)
_RUN_FOLDER = re.compile(r"^launching .*; run folder (?P<dir>\S+)$", re.MULTILINE)
SOURCES = ("service", "action", "topic")
LEVELS = (1, 2, 3, 4, 5, 4, 3, 2, 1, 0)  # targets: start + level * step
SETTLE_WINDOW_S = 0.5  # the trajectory generator's settle_window_s default: the action result's window
RELATIVE = 1e-12


def _rss_kib(pid: int) -> tuple[int, int]:
    """(VmRSS, VmHWM) of ``pid`` in KiB; (0, 0) when it is gone."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return 0, 0
    values = dict(re.findall(r"^(VmRSS|VmHWM):\s+(\d+) kB", text, re.MULTILINE))
    return int(values.get("VmRSS", 0)), int(values.get("VmHWM", 0))


class _Launch:
    def __init__(self, scenario: str, out: Path, stagecell: str, layout: str) -> None:
        out.mkdir(parents=True, exist_ok=True)
        self.stdout_path = out / "launch.stdout"
        with open(self.stdout_path, "wb") as stdout, open(out / "launch.stderr", "wb") as stderr:
            self.proc = subprocess.Popen(
                [stagecell, "launch", scenario, "--interactive", "--max-real-time-factor", "0", "--out",
                 str(out / "runs"), "--layout", layout],
                stdin=subprocess.DEVNULL, stdout=stdout, stderr=stderr, start_new_session=True)

    def wait_ready(self, timeout_s: float) -> tuple[dict[str, int], Path]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            text = self.stdout_path.read_text(errors="replace")
            ready = _READY.search(text)
            if ready:
                pids = {name: int(pid) for name, pid in (item.split() for item in ready["pids"].split(","))}
                return pids, Path(_RUN_FOLDER.search(text)["dir"])
            if self.proc.poll() is not None:
                raise RuntimeError(f"the launcher exited ({self.proc.returncode}) before the cell was ready:\n{text}")
            time.sleep(0.05)
        raise RuntimeError(f"no 'all nodes ready' line within {timeout_s:g} s")

    def stop(self, timeout_s: float = 60.0) -> int:
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGINT)
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            return self.proc.wait()


def _by_process(pids: dict[str, int]) -> dict[str, int]:
    """Node label -> pid as process name -> pid: a composed process is named by its nodes joined with '+'."""
    nodes: dict[int, list[str]] = {}
    for name, pid in pids.items():
        nodes.setdefault(pid, []).append(name)
    return {"+".join(names): pid for pid, names in nodes.items()}


class _Sender:
    """Persistent service and action clients and the topic publisher of one trajectory generator."""

    def __init__(self, generator: str, timeout_s: float) -> None:
        from rclpy.action import ActionClient
        from stage_interfaces.action import Move as MoveAction
        from stage_interfaces.msg import MoveGoal
        from stage_interfaces.srv import Move

        from stage_cell.engine.ros import CellClient

        self.cell = CellClient(watch_clock=True)
        node = self.cell.node
        self.timeout_s = timeout_s
        self.service = node.create_client(Move, f"{generator}/move")
        self.action = ActionClient(node, MoveAction, f"{generator}/move")
        self.topic = node.create_publisher(MoveGoal, f"{generator}/move_goal", 1000)
        self._types = (Move, MoveAction, MoveGoal)
        if not self.service.wait_for_service(timeout_sec=timeout_s):
            raise RuntimeError(f"service {generator}/move not available")
        if not self.action.wait_for_server(timeout_sec=timeout_s):
            raise RuntimeError(f"action {generator}/move not available")
        deadline = time.monotonic() + timeout_s
        while self.topic.get_subscription_count() < 1:
            if time.monotonic() > deadline:
                raise RuntimeError(f"nobody subscribes to {generator}/move_goal")
            time.sleep(0.01)
        self.results: dict[str, Any] = {}  # action move id -> result future
        self.lock = threading.Lock()

    def _wait(self, future: Any, what: str) -> Any:
        deadline = time.monotonic() + self.timeout_s
        while not future.done():
            if time.monotonic() > deadline:
                raise RuntimeError(f"{what}: nothing within {self.timeout_s:g} s")
            time.sleep(0.0005)
        return future.result()

    def send(self, source: str, request: Any) -> tuple[bool | None, int]:
        """Send one move: (accepted, end tick) over the service; (accepted, -1) as a goal; (None, -1) on the topic."""
        from stage_cell.engine.ros import _fill_move

        Move, MoveAction, MoveGoal = self._types
        if source == "service":
            msg = Move.Request()
            _fill_move(msg, request)
            response = self._wait(self.service.call_async(msg), "move service")
            return bool(response.accepted), int(response.end_tick)
        if source == "action":
            goal = MoveAction.Goal()
            _fill_move(goal, request)
            # on the client's spin thread: rclpy's ActionClient could drop the response otherwise (rclpy#1123)
            handle = self._wait(self.cell.on_spin_thread(self.action.send_goal_async, goal), "move goal")
            if handle.accepted:
                self.results[request.move_id] = self.cell.on_spin_thread(handle.get_result_async)
            return bool(handle.accepted), -1
        msg = MoveGoal()
        _fill_move(msg, request)
        self.topic.publish(msg)
        return None, -1

    def close(self) -> None:
        self.action.destroy()
        self.cell.close()


def soak(scenario_name: str, moves: int, duration_s: float, step: float, out: Path, timeout_s: float = 60.0,
         memory_after: int = 50, layout: str = DEFAULT_LAYOUT) -> dict[str, Any]:
    """Run the soak (see the module docstring); returns the report with ``"ok"`` and ``"failures"``."""
    from stage_cell.blocks.moves import MoveRequest
    from stage_cell.engine.ros import generator_node
    from stage_cell.launch.domain import lease_domain
    from stage_cell.scenario import load_scenario

    scenario = load_scenario(scenario_name)
    spec = scenario.trajectory
    axis = spec.axes[0]
    start = float(spec.trajectories[axis].start_value)
    stagecell = str(Path(sys.executable).with_name("stagecell"))
    # the soak's client and the cell in one domain: leased here, the launcher then takes it as given
    lease = lease_domain(scenario_name, out)
    lease.apply()
    launch = _Launch(scenario_name, out, stagecell, layout)
    failures: list[str] = []
    started = time.monotonic()
    try:
        pids, run_dir = launch.wait_ready(timeout_s * 2)
        pids = _by_process(pids)
        sender = _Sender(generator_node(scenario, spec.name), timeout_s)
        rss_early: dict[str, int] = {}
        sent = {"service": 0, "action": 0, "topic": 0}
        rejected: list[str] = []
        last_end = 0
        send_started = time.monotonic()
        for i in range(moves):
            level = LEVELS[i % len(LEVELS)]  # one step up or down per move
            source = "service" if i == moves - 1 else SOURCES[i % len(SOURCES)]  # the last one's end tick
            request = MoveRequest(f"{source}-{i}", (axis,), (start + level * step,), duration_s, 5, -1)
            accepted, end_tick = sender.send(source, request)
            if accepted is False:
                rejected.append(request.move_id)
            last_end = max(last_end, end_tick)
            sent[source] += 1
            if i + 1 == memory_after:
                rss_early = {name: _rss_kib(pid)[0] for name, pid in pids.items()}
        send_wall = time.monotonic() - send_started
        # the plant runs the queue; the action results come once it has passed each move's settling window
        window_end_s = (last_end + round(SETTLE_WINDOW_S / scenario.T_u) + 1) * scenario.T_u
        queue_deadline = time.monotonic() + timeout_s + 4.0 * max(window_end_s - sender.cell.sim_time_s, 0.0)
        while sender.cell.sim_time_s < window_end_s:
            if time.monotonic() > queue_deadline or launch.proc.poll() is not None:
                raise RuntimeError(f"the plant did not reach {window_end_s:.3f} s of simulated time "
                                   f"(at {sender.cell.sim_time_s:.3f} s)")
            time.sleep(0.05)
        results = {move_id: sender._wait(future, f"result of {move_id}").result
                   for move_id, future in sender.results.items()}
        sender.close()
        memory = {name: _rss_kib(pid) for name, pid in pids.items()}
    finally:
        rc = launch.stop()
        lease.release()
    wall = time.monotonic() - started
    if rc != 0:
        failures.append(f"the launcher exited {rc}")
    report = _check(scenario, run_dir, moves, rejected, results, rss_early, memory, memory_after, failures)
    report.update({"moves_sent": sent, "moves_rejected": len(rejected), "wall_s": wall, "send_wall_s": send_wall,
                   "last_end_tick": last_end})
    return report


def _check(scenario: Any, run_dir: Path, moves: int, rejected: list[str], results: dict[str, Any],
           rss_early: dict[str, int], memory: dict[str, tuple[int, int]], memory_after: int,
           failures: list[str]) -> dict[str, Any]:
    """The bag, the plant's log, the move log against the action results, memory and the replay."""
    from stage_cell.analysis import load_run
    from stage_cell.analysis.moves import move_results, move_summary
    from stage_cell.bag import read_moves

    bag = run_dir / "bag"
    run = load_run(bag)
    logged = read_moves(bag)
    per_move = move_results(run, logged)
    failures += [f"bag: {p}" for p in run.problems]
    plant_logs = "".join(p.read_text(errors="replace") for p in (run_dir / "logs").glob("*plant_simulator*.log"))
    done = re.findall(r"^DONE plant_simulator .*late_inputs=(\d+).*$", plant_logs, re.MULTILINE)
    if not done:
        failures.append("the plant printed no DONE line when it was stopped")
    elif any(int(n) for n in done) or "late or duplicate #" in plant_logs:
        failures.append(f"the plant ignored late or duplicate inputs: late_inputs={done}")
    if len(logged) != moves - len(rejected) or rejected:
        failures.append(f"{len(logged)} moves in the log, {moves} sent, {len(rejected)} rejected ({rejected[:5]})")
    if len(per_move) != len(logged):
        failures.append(f"per-move metrics for {len(per_move)} of {len(logged)} logged moves")
    by_id = {r["move_id"]: r for r in per_move}
    differing = []
    for move_id, result in results.items():
        got = by_id.get(move_id)
        settle = None if np.isnan(result.settling_time_s) else result.settling_time_s
        if got is None or list(got["final_error"].values()) != list(result.final_error) \
                or got["settling_time_s"] != settle:
            differing.append(move_id)
    if differing:
        failures.append(f"{len(differing)} action results differ from the analysis' final error and settling "
                        f"time: {differing[:5]}")
    growth = {name: (memory[name][0] / rss_early[name] - 1.0) if rss_early.get(name) else None for name in memory}
    for name, change in growth.items():
        if change is not None and abs(change) > 0.10:
            failures.append(f"{name}: resident set {rss_early[name]} -> {memory[name][0]} KiB after the first "
                            f"{memory_after} moves ({change:+.0%})")
    replay_worst = _replay(scenario, logged, run, failures)
    sim_s = run.duration_ticks * run.tick_period_s
    size = sum(p.stat().st_size for p in bag.glob("*.mcap"))
    return {
        "scenario": scenario.name, "run_dir": str(run_dir), "bag": str(bag), "moves_logged": len(logged),
        "move_summary": move_summary(per_move), "action_results_compared": len(results), "sim_s": sim_s,
        "bag_bytes": size, "bag_mib_per_sim_minute": size / 2**20 / (sim_s / 60.0) if sim_s else None,
        "rss_kib_after_first_moves": rss_early, "rss_kib_end": {n: m[0] for n, m in memory.items()},
        "peak_rss_kib": {n: m[1] for n, m in memory.items()}, "rss_change": growth,
        "replay_worst_relative": replay_worst, "ok": not failures, "failures": failures,
    }


def _replay(scenario: Any, logged: list, run: Any, failures: list[str]) -> float:
    """The move log through the offline engine: worst relative difference of the reference and truth samples."""
    from stage_cell import channels
    from stage_cell.blocks.moves import replay_scenario
    from stage_cell.engine.offline import run_offline

    try:
        replay = run_offline(replay_scenario(scenario, logged, run.duration_ticks))
    except ValueError as exc:
        failures.append(f"replay: {exc}")
        return float("nan")
    worst = 0.0
    topics = [scenario.block_topic(name) for name in scenario.schedule.references()]
    topics += [scenario.plant_topic(p, channels.PORT_TRUTH) for p in scenario.plants]
    for topic in topics:
        recorded, offline = run.series[topic], replay.topics[topic]
        keep = recorded.ticks < run.duration_ticks
        got, want = recorded.data[keep], offline.data
        if got.shape != want.shape or not np.array_equal(recorded.ticks[keep], offline.ticks):
            failures.append(f"replay: {topic} has {got.shape} samples recorded, {want.shape} offline")
            continue
        diff = np.abs(got - want)
        scale = np.abs(want)
        bad = diff > RELATIVE * scale + 1e-300
        if bad.any():
            failures.append(f"replay: {topic}: {int(bad.sum())} samples differ beyond 1e-12 relative")
        nonzero = scale > 0
        if nonzero.any():
            worst = max(worst, float(np.max(diff[nonzero] / scale[nonzero])))
    return worst


def report_lines(report: dict[str, Any]) -> list[str]:
    s = report["move_summary"]
    lines = [
        f"soak {report['scenario']}: {sum(report['moves_sent'].values())} moves sent "
        f"({', '.join(f'{n} {k}' for k, n in report['moves_sent'].items())}), {report['moves_rejected']} rejected, "
        f"{report['moves_logged']} in the move log",
        f"wall {report['wall_s']:.1f} s ({report['send_wall_s']:.1f} s sending) for {report['sim_s']:.1f} s "
        f"simulated; bag {report['bag_bytes'] / 2**20:.1f} MiB = {report['bag_mib_per_sim_minute']:.2f} MiB per "
        "simulated minute",
        f"moves: {s.get('count', 0)} with metrics, {s.get('settled', 0)} settled, {s.get('interrupted', 0)} "
        f"interrupted by the next; worst max error {s.get('worst_max_error', float('nan')):.3e}",
        f"replay of the move log offline: worst relative difference {report['replay_worst_relative']:.2e}",
    ]
    for name, peak in report["peak_rss_kib"].items():
        change = report["rss_change"].get(name)
        lines.append(f"  {name:<24} peak RSS {peak / 1024:7.1f} MiB; after the first moves -> end "
                     f"{'-' if change is None else f'{change:+.1%}'}")
    lines.append("ok" if report["ok"] else "FAILED:\n  " + "\n  ".join(report["failures"]))
    lines.append(f"run folder: {report['run_dir']}")
    return lines


def main_report(report: dict[str, Any], as_json: bool) -> int:
    from stage_cell.json_values import jsonable

    print(json.dumps(jsonable(report, nan="nan")) if as_json else "\n".join(report_lines(report)))
    return 0 if report["ok"] else 1
