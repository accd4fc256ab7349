"""The ROS cell through real processes: a node that dies, a publisher that stalls, moves sent by hand.

Every test starts ``stagecell launch`` (five node processes, each in a session of its
own) on the ``ros_env`` domain, talks to it only through the CLI and the run folder,
and kills whatever is left (launcher and node process groups) in a ``finally`` block.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import signal
import subprocess
import time
from contextlib import suppress
from pathlib import Path

import numpy as np
import pytest
import yaml

from stage_cell import channels
from stage_cell.bag import TOPIC_REFERENCE, TOPIC_TRUTH, read_moves, read_run_metadata, read_series
from stage_cell.scenario import load_scenario

SCENARIO = "gantry_multirate_vsptc"
AXIS = "X2"
TICKS_PER_S = 3000  # T_u = 1/3000 s in this scenario
SCAN_S = 1.8  # simulated length of the scenario's scan
NODES = ("bag_recorder", "plant_simulator", "trajectory_generator", "ptc_feedforward", "feedback")
READY_TIMEOUT_S = 90.0
#: The tests that kill or stop one node's process run each node in a process of its own (the composed
#: layouts' faults: test/ros/test_layouts.py).
PER_NODE = ("--layout", "per-node")
CLI_TIMEOUT_S = 60.0

_RUN_FOLDER = re.compile(r"^launching .*; run folder (?P<dir>\S+)$", re.MULTILINE)
_PIDS = re.compile(r"^all nodes ready \(pids: (?P<pids>[^)]*)\)$", re.MULTILINE)


class Launch:
    """A ``stagecell launch`` process with stdout and stderr in files (no pipe can fill up and block it)."""

    def __init__(self, repo: Path, env: dict[str, str], out: Path, *args: str, scenario: str = SCENARIO,
                 nodes: tuple[str, ...] = NODES) -> None:
        out.mkdir(parents=True, exist_ok=True)
        self.stdout_path = out / "launch.stdout"
        self.stderr_path = out / "launch.stderr"
        self.pids: dict[str, int] = {}
        self.nodes = nodes
        with open(self.stdout_path, "wb") as stdout, open(self.stderr_path, "wb") as stderr:
            self.proc = subprocess.Popen(
                [str(repo / ".venv" / "bin" / "stagecell"), "launch", scenario, "--out", str(out / "runs"), *args],
                cwd=repo, env=env, stdin=subprocess.DEVNULL, stdout=stdout, stderr=stderr, start_new_session=True,
            )

    @property
    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace")

    @property
    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace")

    def wait_ready(self, timeout_s: float = READY_TIMEOUT_S) -> dict[str, int]:
        """Block until the ``all nodes ready (pids: ...)`` line; return node name -> pid."""
        deadline = time.monotonic() + timeout_s
        while True:
            match = _PIDS.search(self.stdout)
            if match:
                break
            if self.proc.poll() is not None:
                pytest.fail(f"launcher exited ({self.proc.returncode}) before the cell was ready:\n"
                            f"{self.stdout}\n{self.stderr}")
            if time.monotonic() > deadline:
                pytest.fail(f"no 'all nodes ready' line within {timeout_s:g} s:\n{self.stdout}\n{self.stderr}")
            time.sleep(0.05)
        for item in match["pids"].split(","):
            name, pid = item.split()
            self.pids[name] = int(pid)
        assert sorted(self.pids) == sorted(self.nodes), self.stdout
        return self.pids

    @property
    def run_dir(self) -> Path:
        match = _RUN_FOLDER.search(self.stdout)
        assert match, f"no 'run folder' in the launcher's output:\n{self.stdout}"
        return Path(match["dir"])

    def wait(self, timeout_s: float) -> int:
        """The launcher's exit code; fails the test (the launcher hangs) after ``timeout_s``."""
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            pytest.fail(f"launcher still running {timeout_s:g} s later:\n{self.stdout}\n{self.stderr}")

    def kill_everything(self) -> None:
        """SIGKILL the launcher's process group and every node that is still ours (SIGCONT first: it may be stopped)."""
        if self.proc.poll() is None:
            with suppress(ProcessLookupError, PermissionError):
                os.killpg(self.proc.pid, signal.SIGKILL)
        with suppress(subprocess.TimeoutExpired):
            self.proc.wait(timeout=10)
        for pid in self.pids.values():
            if _cmdline(pid) and _node_of_run(pid, self.run_dir):
                for sig in (signal.SIGCONT, signal.SIGKILL):
                    with suppress(ProcessLookupError, PermissionError):
                        os.killpg(pid, sig)


def _cmdline(pid: int) -> bytes:
    """``/proc/PID/cmdline`` (empty for a zombie or a process that is gone)."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def _node_of_run(pid: int, run_dir: Path) -> bool:
    """Whether ``pid`` still is a process of this run (its command names the run folder), not a reused pid.

    A zombie (empty command line) counts as one: nobody has reaped it.
    """
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    command = _cmdline(pid)
    return not command or str(run_dir).encode() in command


def _assert_nodes_gone(pids: dict[str, int], run_dir: Path, within_s: float = 5.0) -> None:
    deadline = time.monotonic() + within_s
    while True:
        alive = {name: pid for name, pid in pids.items() if _node_of_run(pid, run_dir)}
        if not alive:
            return
        if time.monotonic() > deadline:
            states = {name: _proc_state(pid) for name, pid in alive.items()}
            pytest.fail(f"node processes still running {within_s:g} s after the launcher exited: {states}")
        time.sleep(0.1)


def _proc_state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "?"


def _cli(repo: Path, env: dict[str, str], *args: str) -> subprocess.Popen:
    """Start ``stagecell ARGS`` in a session of its own, output piped (collect with :func:`_finish`)."""
    return subprocess.Popen(
        [str(repo / ".venv" / "bin" / "stagecell"), *args], cwd=repo, env=env, stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )


def _finish(proc: subprocess.Popen, timeout_s: float = CLI_TIMEOUT_S) -> tuple[int, str, str]:
    """Wait for a :func:`_cli` process (killing its process group on timeout or error); (code, stdout, stderr)."""
    try:
        out, err = proc.communicate(timeout=timeout_s)
        return proc.returncode, out, err
    except subprocess.TimeoutExpired:
        pytest.fail(f"{proc.args} did not finish within {timeout_s:g} s")
    finally:
        if proc.poll() is None:
            with suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()


def _run_cli(repo: Path, env: dict[str, str], *args: str, timeout_s: float = CLI_TIMEOUT_S) -> tuple[int, str, str]:
    return _finish(_cli(repo, env, *args), timeout_s)


# Once the plant's /clock reaches argv[1] simulated seconds, sends signal argv[4] to pid argv[3] at once (no
# process exit in between) and prints "SIGNALLED <clock ns>"; exits 1 if the clock does not get there in argv[2] s.
_SIGNAL_AT_SIM_TIME = """
import os, sys, time
import rclpy
from rosgraph_msgs.msg import Clock
target_ns, limit, pid, sig = round(float(sys.argv[1]) * 1e9), float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
rclpy.init()
node = rclpy.create_node("test_signal_at_sim_time")
seen = [0]
node.create_subscription(Clock, "/clock", lambda m: seen.append(m.clock.sec * 10**9 + m.clock.nanosec), 10)
deadline = time.monotonic() + limit
while time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.02)
    if max(seen) >= target_ns:
        os.kill(pid, sig)
        print("SIGNALLED", max(seen), flush=True)
        sys.exit(0)
sys.exit(1)
"""


def _signal_at_sim_time(
    python: str, env: dict[str, str], sim_s: float, pid: int, sig: signal.Signals, timeout_s: float = 60.0,
) -> float:
    """Send ``sig`` to ``pid`` as soon as the cell's /clock reaches ``sim_s``; returns the clock then (s).

    The ready line comes before the nodes have found each other, so a fault injected a fixed
    wall time after it may land before the lockstep starts; the clock says it runs.
    """
    proc = subprocess.Popen(
        [python, "-c", _SIGNAL_AT_SIM_TIME, str(sim_s), str(timeout_s), str(pid), str(int(sig))], env=env,
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )
    rc, out, err = _finish(proc, timeout_s + 30.0)
    # a line of its own: Fast DDS may log to the script's stdout before it (a shared-memory port left locked)
    signalled = re.search(r"^SIGNALLED (\d+)", out, re.MULTILINE)
    assert rc == 0 and signalled, f"/clock did not reach {sim_s} s within {timeout_s:g} s: {out}{err}"
    return int(signalled[1]) * 1e-9


def _json_line(stdout: str) -> dict:
    lines = [line for line in stdout.splitlines() if line.startswith("{")]
    assert len(lines) == 1, f"expected one JSON line, got:\n{stdout}"
    return json.loads(lines[0])


def _assert_bag_closed_and_readable(bag: Path, truth_topic: str | None = TOPIC_TRUTH) -> dict[str, int]:
    """The bag is a closed rosbag2 MCAP bag that AnyReader reads to the end; returns messages per topic.

    Closed means metadata.yaml exists and its message count and storage file name are
    those of the file on disk (the writer fills them in only when it closes).
    """
    from rosbags.highlevel import AnyReader

    metadata = bag / "metadata.yaml"
    assert metadata.is_file(), f"{bag} has no metadata.yaml (bag not closed); contents: {list(bag.iterdir())}"
    info = yaml.safe_load(metadata.read_text())["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap"
    files = [entry["path"] for entry in info["files"]]
    assert files and all(name.endswith(".mcap") for name in files), files
    assert all((bag / name).is_file() for name in files), files
    counts: dict[str, int] = {}
    with AnyReader([bag]) as reader:
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.msgtype == "stage_interfaces/msg/MoveRecord":  # the move log
                assert msg.end_tick > msg.start_tick >= 0 and msg.source in ("service", "action", "topic"), msg
            elif connection.msgtype == "sensor_msgs/msg/TimeReference":  # a plant's progress (several plants)
                assert msg.source == connection.topic and msg.time_ref.sec > 0, msg
            else:
                assert msg.num_samples * len(msg.channel_names) == len(msg.data), connection.topic
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    assert sum(counts.values()) == info["message_count"], (counts, info["message_count"])
    if truth_topic is not None:
        assert counts.get(truth_topic, 0) >= 1, f"no {truth_topic} message in the bag: {counts}"
    return counts


def _assert_truth_from_tick_zero(bag: Path) -> np.ndarray:
    """``read_series`` joins the truth without gaps from tick 0; returns its ticks."""
    truth = read_series(bag, [TOPIC_TRUTH])[TOPIC_TRUTH]
    assert truth.problems == [], truth.problems
    assert truth.ticks.size > 0 and truth.ticks[0] == 0
    assert np.all(np.diff(truth.ticks) == 1)
    assert np.all(np.isfinite(truth.channel(channels.OUTPUT + AXIS)))
    return truth.ticks


def test_killing_feedback_ends_launch_naming_the_node(
    repo: Path, python: str, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """A node killed mid-run ends the launch with an error naming it, a closed bag and no node left.

    SIGKILL to ``feedback`` while the scan runs: the launcher must notice (not wait for the
    plant's input timeout of 10 s, nor hang), exit 1 naming ``feedback`` and its exit code
    -9, stop every other node, and stop the recorder last so the bag is closed and complete
    up to where the plant got.
    """
    # --timeout 60: no lockstep wait can time out before the launcher notices the dead node by itself
    launch = Launch(repo, ros_env, tmp_path, "--max-real-time-factor", "0.5", "--timeout", "60", *PER_NODE)
    try:
        pids = launch.wait_ready()
        sim_s = _signal_at_sim_time(python, ros_env, 0.3, pids["feedback"], signal.SIGKILL)  # 0.6 s into 3.6 s
        killed_at = time.monotonic()
        assert sim_s < SCAN_S, sim_s
        rc = launch.wait(30.0)
        took = time.monotonic() - killed_at
        stderr = launch.stderr
        assert "plant finished" not in launch.stdout, "the scan ended before the kill: the test proves nothing"
        assert rc == 1, (rc, launch.stdout, stderr)
        assert "error: node feedback exited with code -9" in stderr, stderr
        # The plant would time out on /stage/input only after 60 s: the launcher saw the exit itself (a
        # generous bound for a busy machine; unloaded it takes about 1 s).
        assert took < 45.0, f"the launcher took {took:.1f} s to notice the dead node"
        assert "timeout after" not in stderr, stderr
        bag = launch.run_dir / "bag"
        assert re.search(rf"^bag \(closed\): {re.escape(str(bag))}\b", stderr, re.MULTILINE), stderr
        _assert_nodes_gone(pids, launch.run_dir)
        counts = _assert_bag_closed_and_readable(bag)
        assert counts.get(TOPIC_REFERENCE, 0) >= 1, counts
        ticks = _assert_truth_from_tick_zero(bag)
        duration = read_run_metadata(bag)["duration_ticks"]
        assert ticks[-1] + 1 < duration, "the truth covers the whole scan although feedback was killed mid-run"
    finally:
        launch.kill_everything()


def test_a_killed_recorder_loses_at_most_a_second_and_recover_makes_the_bag_readable(
    repo: Path, python: str, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """SIGKILL to ``bag_recorder`` mid-scan: the launch fails naming it; the bag has no metadata.yaml, but
    the recorder wrote whole MCAP chunks every simulated second, so ``stagecell recover`` makes it readable
    and ``stagecell analyze`` reads what was recorded and says where the run was cut short."""
    launch = Launch(repo, ros_env, tmp_path, "--max-real-time-factor", "0.5")
    try:
        pids = launch.wait_ready()
        killed_s = _signal_at_sim_time(python, ros_env, 1.3, pids["bag_recorder"], signal.SIGKILL)
        rc = launch.wait(30.0)
        assert rc == 1, (rc, launch.stdout, launch.stderr)
        assert "error: node bag_recorder exited with code -9" in launch.stderr, launch.stderr
        _assert_nodes_gone(pids, launch.run_dir)
    finally:
        launch.kill_everything()
    bag = launch.run_dir / "bag"
    assert not (bag / "metadata.yaml").exists(), "the recorder was killed: nobody closed the bag"
    rc, out, err = _run_cli(repo, ros_env, "recover", str(bag), "--json")
    assert rc == 0, err
    recovered = _json_line(out)
    assert recovered["recovered"] and recovered["topics"].get(TOPIC_TRUTH, 0) >= 1, recovered
    rc, out, err = _run_cli(repo, ros_env, "analyze", str(bag), "--json")
    assert rc == 0, err
    analyzed = _json_line(out)
    cut = [p for p in analyzed["problems"] if p.startswith("the run was cut short: the truth ends at tick ")]
    assert cut, analyzed["problems"]
    last_tick = int(cut[0].split("tick ")[1].split()[0])
    # at most about 1 s of simulated data lost: the last flush, plus one truth block of 64 frames
    assert (killed_s - 1.0) * TICKS_PER_S - 256 <= last_tick < killed_s * TICKS_PER_S, (last_tick, killed_s)
    assert analyzed["metrics"][AXIS]["samples"] == last_tick + 1


GRAPH = "graph_two_rates"  # one plant, feedback_x at T_y = T_u and feedback_theta_y at T_y = 4 T_u
GRAPH_NODES = ("bag_recorder", "xthy.plant_simulator", "xthy.trajectory_generator", "xthy.ptc_feedforward",
               "xthy.feedback_x", "xthy.feedback_theta_y")


def test_killing_a_graph_controller_ends_launch_naming_its_instance(
    repo: Path, python: str, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """In a graph, SIGKILL to the slower of two controllers of one plant ends the run naming that instance.

    ``xthy.feedback_theta_y`` answers every fourth tick; killed mid-run, the launcher exits 1 naming
    it (not its sibling ``xthy.feedback_x``, nor the plant), and the bag of the graph's topics is closed.
    """
    launch = Launch(repo, ros_env, tmp_path, "--max-real-time-factor", "0.02", *PER_NODE, scenario=GRAPH,
                    nodes=GRAPH_NODES)
    try:
        pids = launch.wait_ready()
        sim_s = _signal_at_sim_time(python, ros_env, 0.03, pids["xthy.feedback_theta_y"], signal.SIGKILL)
        assert sim_s < 0.1, sim_s
        rc = launch.wait(30.0)
        stderr = launch.stderr
        assert "finished the scenario" not in launch.stdout, "the run ended before the kill: the test proves nothing"
        assert rc == 1, (rc, launch.stdout, stderr)
        assert "error: node xthy.feedback_theta_y exited with code -9" in stderr, stderr
        _assert_nodes_gone(pids, launch.run_dir)
        bag = launch.run_dir / "bag"
        # the plant sends its truth in blocks of 256 ticks: a run cut short may have none yet
        counts = _assert_bag_closed_and_readable(bag, truth_topic=None)
        assert counts.get("/xthy/reference", 0) >= 1 and counts.get("/xthy/feedforward", 0) >= 1, counts
    finally:
        launch.kill_everything()


def test_a_stalled_graph_controller_times_out_naming_its_input_topic_and_tick(
    repo: Path, python: str, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """SIGSTOP to ``xthy.feedback_theta_y``: the plant waits for its input block at a multiple of 4 ticks and
    fails after ``--timeout`` naming ``/xthy/feedback_theta_y/input`` and that tick."""
    launch = Launch(repo, ros_env, tmp_path, "--max-real-time-factor", "0.02", "--timeout", "2", *PER_NODE,
                    scenario=GRAPH, nodes=GRAPH_NODES)
    try:
        pids = launch.wait_ready()
        _signal_at_sim_time(python, ros_env, 0.03, pids["xthy.feedback_theta_y"], signal.SIGSTOP)
        rc = launch.wait(40.0)
        stderr = launch.stderr
        assert rc == 1, (rc, launch.stdout, stderr)
        match = re.search(r"timeout after 2 s waiting for /xthy/feedback_theta_y/input tick (\d+)", stderr)
        assert match, stderr
        assert int(match[1]) % 4 == 0 and int(match[1]) > 0
        # the plant is the node that timed out on the stalled controller (its error line is shown even if a
        # sibling that timed out waiting for the plant exited first)
        assert re.search(r"ERROR plant_simulator: timeout after 2 s waiting for /xthy/feedback_theta_y/input tick",
                         stderr), stderr
        _assert_nodes_gone(pids, launch.run_dir, within_s=15.0)
        _assert_bag_closed_and_readable(launch.run_dir / "bag", truth_topic=None)
    finally:
        launch.kill_everything()


def test_stopped_upstream_publisher_times_out_naming_topic_and_tick(
    repo: Path, python: str, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """A publisher that stops (SIGSTOP, not dead) makes its consumer time out naming the topic and tick.

    With ``--timeout 2`` and ``ptc_feedforward`` frozen, ``feedback`` runs out of buffered
    feedforward chunks and must fail after 2 s with ``timeout after 2 s waiting for
    /stage/feedforward tick K``; the launcher reports it (with that log line) and stops the
    cell, including the frozen node (SIGTERM cannot end it: the launcher must escalate to
    SIGKILL), within the grace period, and the bag is still closed.
    """
    launch = Launch(repo, ros_env, tmp_path, "--max-real-time-factor", "0.5", "--timeout", "2", *PER_NODE)
    try:
        pids = launch.wait_ready()
        sim_s = _signal_at_sim_time(python, ros_env, 0.3, pids["ptc_feedforward"], signal.SIGSTOP)
        stopped_at = time.monotonic()
        assert sim_s < SCAN_S, sim_s
        rc = launch.wait(40.0)
        took = time.monotonic() - stopped_at
        stderr = launch.stderr
        assert "plant finished" not in launch.stdout, "the scan ended before the stall: the test proves nothing"
        assert rc == 1, (rc, launch.stdout, stderr)
        # feedback times out on the stalled stream; the plant, waiting on feedback, times out within a
        # fraction of a millisecond too, so either may be the first to exit: the launcher shows both errors
        match = re.search(r"ERROR feedback: timeout after 2 s waiting for /stage/feedforward tick (\d+)", stderr)
        assert match, stderr
        assert re.search(r"error: node (feedback|plant_simulator) exited with code 1", stderr), stderr
        # chunks are 256 ticks: the feedback waits at the start of the first chunk it does not have
        assert int(match[1]) > 0 and int(match[1]) % 256 == 0, match[0]
        assert took >= 2.0, f"the cell failed {took:.2f} s after the stall, before the 2 s timeout"
        bag = launch.run_dir / "bag"
        assert re.search(rf"^bag \(closed\): {re.escape(str(bag))}\b", stderr, re.MULTILINE), stderr
        _assert_nodes_gone(pids, launch.run_dir)
        _assert_bag_closed_and_readable(bag)
        _assert_truth_from_tick_zero(bag)
    finally:
        launch.kill_everything()


def _move(repo: Path, env: dict[str, str], *args: str) -> subprocess.Popen:
    return _cli(repo, env, "move", *args, "--json")


def _log_line(path: Path, pattern: str, timeout_s: float) -> re.Match:
    deadline = time.monotonic() + timeout_s
    while True:
        text = path.read_text(errors="replace") if path.exists() else ""
        match = re.search(pattern, text, re.MULTILINE)
        if match:
            return match
        if time.monotonic() > deadline:
            pytest.fail(f"no line matching {pattern!r} in {path} within {timeout_s:g} s:\n{text}")
        time.sleep(0.1)


def test_rejected_moves_then_valid_move(repo: Path, ros_env: dict[str, str], tmp_path: Path) -> None:
    """Invalid moves are rejected with their reason and change nothing; valid ones queue up; Ctrl-C ends cleanly.

    Over the service: beyond the travel, NaN, too fast for the velocity limit and an
    unknown axis each exit 1 with ``accepted: false`` and the matching reason; a valid
    move is accepted for exactly 0.3 s worth of ticks. A move over the action (at a given
    start tick) reports success with a finite final error; a move over the topic sent before
    that move has begun is accepted (as logged) from its end tick on, back to back. The cell
    keeps running throughout; SIGINT stops it with exit 0 and a closed bag whose reference
    never went beyond the valid targets (no rejected move leaked in), which ``stagecell
    analyze`` reads.
    """
    duration_ticks = round(0.3 * TICKS_PER_S)
    launch = Launch(repo, ros_env, tmp_path, "--interactive", "--max-real-time-factor", "1")
    try:
        launch.wait_ready()
        log = launch.run_dir / "logs" / "trajectory_generator.log"

        invalid = {
            "travel": ("X2=5", "--duration", "0.3"),
            "finite": ("X2=nan", "--duration", "0.3"),
            "velocity": ("X2=1.0", "--duration", "0.01"),
            "does not exist": ("Y=0.1", "--duration", "0.3"),
        }
        procs = {
            word: _move(repo, ros_env, *args, "--id", f"bad-{i}") for i, (word, args) in enumerate(invalid.items())
        }
        for word, proc in procs.items():
            rc, out, err = _finish(proc)
            assert rc == 1, (word, rc, out, err)
            answer = _json_line(out)
            assert answer["accepted"] is False, answer
            assert word in answer["reason"], answer
            assert (answer["start_tick"], answer["end_tick"]) == (-1, -1), answer
        assert launch.proc.poll() is None, launch.stderr

        rc, out, err = _run_cli(repo, ros_env, "move", "X2=0.01", "--duration", "0.3", "--id", "svc", "--json")
        assert rc == 0, (out, err)
        service = _json_line(out)
        assert service["accepted"] is True and service["reason"] == "", service
        assert service["end_tick"] - service["start_tick"] == duration_ticks, service
        assert launch.proc.poll() is None, launch.stderr

        # The action's move starts at a given tick, 8 s of cell time ahead (the CLI needs a few seconds to start);
        # the topic move, sent while that move is still ahead, must be queued at its end tick. The tick is one at
        # which start * T_u + 0.3 s is a float above (start + 900) * T_u (about 4 in 10 ticks are).
        tick_s = load_scenario(SCENARIO).periods.T_u
        start = service["end_tick"] + 8 * TICKS_PER_S
        while not start * tick_s + 0.3 > (start + duration_ticks) * tick_s:
            start += 1
        action_proc = _move(repo, ros_env, "X2=0.02", "--duration", "0.3", "--start-tick", str(start),
                            "--via", "action", "--id", "act")
        accepted = _log_line(log, r"move 'act' (accepted|rejected): (.*)$", CLI_TIMEOUT_S)
        assert accepted[2] == f"ticks {start} .. {start + duration_ticks}", accepted[0]
        rc, out, err = _run_cli(repo, ros_env, "move", "X2=0.0", "--duration", "0.3", "--via", "topic",
                                "--id", "tpc", "--json")
        assert rc == 0, (out, err)
        assert _json_line(out)["sent"] is True
        topic = _log_line(log, r"move 'tpc' (accepted|rejected): (.*)$", 20.0)
        rc, out, err = _finish(action_proc)
        assert rc == 0, (out, err)
        action = _json_line(out)
        assert action["success"] is True and action["reason"] == "", action
        assert (action["start_tick"], action["end_tick"]) == (start, start + duration_ticks), action
        final_error = action["final_error"][AXIS]
        assert isinstance(final_error, float) and math.isfinite(final_error) and abs(final_error) < 1e-3, action
        # beside its duration, the wall time the move took (from the feedback's pace; the cell runs at most at
        # real time here, so never much less than the duration: a feedback block of 256 ticks is 0.085 s)
        assert action["duration_s"] == 0.3 and action["wall_s"] > 0.3 - 256 / TICKS_PER_S, action
        for i in range(len(invalid)):
            assert re.search(rf"move 'bad-{i}' rejected: ", log.read_text()), log.read_text()
        assert launch.proc.poll() is None, launch.stderr

        os.kill(launch.proc.pid, signal.SIGINT)
        rc = launch.wait(30.0)
        bag = launch.run_dir / "bag"
        assert rc == 0, (rc, launch.stdout, launch.stderr)
        assert re.search(rf"^bag: {re.escape(str(bag))}$", launch.stdout, re.MULTILINE), launch.stdout
        _assert_nodes_gone(launch.pids, launch.run_dir)
        _assert_bag_closed_and_readable(bag)
        ticks = _assert_truth_from_tick_zero(bag)
        assert ticks[-1] > action["end_tick"], "the plant did not get past the action's move"
        # an open-ended run: the recorder stores the length it recorded
        assert read_run_metadata(bag)["duration_ticks"] == ticks[-1] + 1

        reference = read_series(bag, [TOPIC_REFERENCE])[TOPIC_REFERENCE]
        position = dict(zip(reference.ticks.tolist(), reference.channel(f"{AXIS}.d0").tolist(), strict=True))
        assert position[service["start_tick"]] == pytest.approx(position[0], abs=1e-12)
        assert position[service["end_tick"]] == pytest.approx(0.01, abs=1e-12)
        assert position[action["end_tick"]] == pytest.approx(0.02, abs=1e-12)
        assert max(position.values()) <= 0.02 + 1e-12, "a rejected move got into the reference"

        rc, out, err = _run_cli(repo, ros_env, "analyze", str(bag), "--json")
        assert rc == 0, (out, err)
        analysis = json.loads(out)
        metrics = analysis["metrics"]
        # the move log in the bag: the accepted moves with their source, and per-move results; for the
        # action's move the same final error and settling time as the action's result
        moves = {m["move_id"]: m for m in analysis["moves"]}
        assert sorted(moves) == ["act", "svc", "tpc"], sorted(moves)
        assert [moves[i]["source"] for i in ("svc", "act", "tpc")] == ["service", "action", "topic"]
        assert (moves["svc"]["start_tick"], moves["svc"]["end_tick"]) == (service["start_tick"], service["end_tick"])
        act = moves["act"]
        assert (act["start_tick"], act["end_tick"]) == (action["start_tick"], action["end_tick"])
        assert act["final_error"][AXIS] == action["final_error"][AXIS], (act, action)
        assert act["settling_time_s"] == action["settling_time_s"], (act, action)
        assert act["interrupted_by"] == "tpc"  # queued at its end tick, inside its settling window
        assert analysis["move_summary"]["count"] == 3 and analysis["move_summary"]["sources"] == {
            "service": 1, "action": 1, "topic": 1}
        assert set(metrics) == {AXIS}, metrics
        assert math.isfinite(metrics[AXIS]["max_error"]) and metrics[AXIS]["max_error"] < 1e-3, metrics
        assert metrics[AXIS]["samples"] == ticks[-1] + 1 and metrics[AXIS]["missing_ticks"] == 0, metrics

        # Checked last so that everything above is still verified. Fails because of a bug in
        # stage_cell/blocks/moves.py MoveScheduler.request: the queued move's start time is
        # end_of_motion_tick * T_u, the previous move's end is start * T_u + duration_s; the two
        # floats differ by one ulp here and PiecewisePolynomial.concatenate rejects the move.
        expected = f"ticks {action['end_tick']} .. {action['end_tick'] + duration_ticks}"
        assert (topic[1], topic[2]) == ("accepted", expected), (
            f"a valid move queued right behind the previous one must be accepted ({expected}); "
            f"the generator logged: {topic[0]!r}"
        )
    finally:
        launch.kill_everything()


def test_action_goals_follow_ros_conventions_and_three_at_once_do_not_starve_the_cell(
    repo: Path, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """An invalid action goal is rejected at goal time with its reason; three concurrent goals all run.

    The generator checks and schedules a goal in its goal callback and rejects an invalid one there
    (the client prints the reason, published on ``~/goal_rejections``); accepted goals wait in
    coroutines, not in sleeping executor threads, so three of them at once neither block each other
    nor /clock or the reference stream: all three succeed back to back with their final error and
    settling time, the reference never stops, and a client prints each feedback tick once.
    """
    launch = Launch(repo, ros_env, tmp_path, "--interactive", "--max-real-time-factor", "1")
    try:
        launch.wait_ready()
        rc, out, err = _run_cli(repo, ros_env, "move", "X2=5", "--duration", "0.3", "--via", "action",
                                "--id", "bad-goal", "--json")
        assert rc == 1, (out, err)
        rejected = _json_line(out)
        assert rejected["accepted"] is False and "beyond the travel" in rejected["reason"], rejected
        log = launch.run_dir / "logs" / "trajectory_generator.log"
        assert re.search(r"move 'bad-goal' rejected: ", log.read_text()), log.read_text()

        targets = (0.01, 0.02, 0.015)
        procs = [_move(repo, ros_env, f"X2={t}", "--duration", "0.3", "--via", "action", "--id", f"goal-{i}")
                 for i, t in enumerate(targets)]
        shown = _cli(repo, ros_env, "move", "X2=0.0", "--duration", "0.3", "--via", "action", "--id", "shown")
        answers = []
        for proc in procs:
            rc, out, err = _finish(proc, 120.0)
            assert rc == 0, (out, err)
            answers.append(_json_line(out))
        rc, out, err = _finish(shown, 120.0)
        assert rc == 0, (out, err)
        for answer in answers:
            assert answer["accepted"] is True and answer["success"] is True and answer["reason"] == "", answer
            assert math.isfinite(answer["final_error"][AXIS]) and abs(answer["final_error"][AXIS]) < 1e-3, answer
            assert answer["settling_time_s"] is None or answer["settling_time_s"] >= 0.0, answer
        spans = sorted((a["start_tick"], a["end_tick"]) for a in answers)
        assert all(later[0] >= earlier[1] for earlier, later in itertools.pairwise(spans)), spans  # queued
        ticks_shown = [int(m) for m in re.findall(r"tick (\d+), progress", err)]
        assert ticks_shown and len(ticks_shown) == len(set(ticks_shown)), f"a feedback tick printed twice: {err!r}"
        assert launch.proc.poll() is None, launch.stderr
        os.kill(launch.proc.pid, signal.SIGINT)
        assert launch.wait(30.0) == 0, launch.stderr
    finally:
        launch.kill_everything()
    bag = launch.run_dir / "bag"
    reference = read_series(bag, [TOPIC_REFERENCE])[TOPIC_REFERENCE]
    assert reference.problems == [], reference.problems  # the stream never stopped nor skipped a chunk
    truth = _assert_truth_from_tick_zero(bag)
    assert truth[-1] > max(end for _, end in spans), "the plant did not get past the last goal"
    position = dict(zip(reference.ticks.tolist(), reference.channel(f"{AXIS}.d0").tolist(), strict=True))
    for answer, target in zip(answers, targets, strict=True):
        assert position[answer["end_tick"]] == pytest.approx(target, abs=1e-12)


# ---- faults of a composed process (docs/ros_cell.md, "Process layouts") --------------------------------------

SINGLE_NODES = ("bag_recorder", "plant_simulator", "feedback", "trajectory_generator", "ptc_feedforward")
GRAPH_SINGLE_NODES = ("bag_recorder", "xthy.plant_simulator", "xthy.feedback_x", "xthy.feedback_theta_y",
                      "xthy.trajectory_generator", "xthy.ptc_feedforward")

# A rogue producer: once argv[5] subscribers have matched topic argv[1], publishes one SampleBlock for tick argv[2]
# of argv[4] samples of the one channel argv[3].
_ROGUE = """
import sys, time
import rclpy
from fractions import Fraction
from stage_cell.nodes.common import make_block, reliable_qos
from stage_interfaces.msg import SampleBlock
topic, channel = sys.argv[1], sys.argv[3]
tick, samples, subscribers = int(sys.argv[2]), int(sys.argv[4]), int(sys.argv[5])
rclpy.init()
node = rclpy.create_node("test_rogue_producer")
pub = node.create_publisher(SampleBlock, topic, reliable_qos())
deadline = time.monotonic() + 30
while pub.get_subscription_count() < subscribers and time.monotonic() < deadline:
    time.sleep(0.05)
pub.publish(make_block(tick, 1, [channel], [[0.0]] * samples, Fraction(1, 5000)))
time.sleep(1.0)
print("PUBLISHED", flush=True)
"""


def _rogue(python: str, env: dict[str, str], topic: str, tick: int, channel: str, samples: int,
           subscribers: int) -> None:
    rogue = subprocess.run([python, "-c", _ROGUE, topic, str(tick), channel, str(samples), str(subscribers)],
                           capture_output=True, text=True, env=env, timeout=60)
    assert rogue.returncode == 0, rogue.stderr


def _assert_named_with_its_log(launch: Launch, pids: dict[str, int], label: str, error: str) -> None:
    """The failed node's ERROR line in its own log, ``FAILED <label>`` in the process's; no process left, the
    bag closed and readable."""
    log = (launch.run_dir / "logs" / f"{label}.log").read_text()
    assert error in log, log
    assert f"FAILED {label}" in (launch.run_dir / "logs" / "cell.log").read_text()
    _assert_nodes_gone(pids, launch.run_dir)
    _assert_bag_closed_and_readable(launch.run_dir / "bag", truth_topic=None)


def test_a_node_that_raises_in_a_composed_process_is_named_with_its_log(
    repo: Path, python: str, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """Every node of graph_two_rates in one process; a rogue producer sends an input block for a future tick:
    the plant raises (a protocol violation), and the launcher names ``xthy.plant_simulator`` (not the process
    alone) with its ERROR line, closes the bag and leaves no process behind."""
    launch = Launch(repo, ros_env, tmp_path, "--interactive", "--layout", "single", scenario=GRAPH,
                    nodes=GRAPH_SINGLE_NODES)
    try:
        pids = launch.wait_ready()
        assert len({pids[n] for n in GRAPH_SINGLE_NODES[1:]}) == 1, pids  # one process for the cell
        _rogue(python, ros_env, "/xthy/feedback_theta_y/input", 10**9, "u_fb.theta_y", 4, 1)
        rc = launch.wait(30.0)
        stderr = launch.stderr
        assert rc == 1, (rc, launch.stdout, stderr)
        assert re.search(r"^error: node xthy\.plant_simulator failed: process cell \(holding xthy\.plant_simulator, "
                         r"[^)]*xthy\.feedback_theta_y[^)]*\) exited with code 1", stderr, re.MULTILINE), stderr
        assert re.search(r"ERROR plant_simulator: /xthy/feedback_theta_y/input: input for tick 1000000000 arrived "
                         r"while waiting for tick \d+", stderr), stderr
        _assert_named_with_its_log(launch, pids, "xthy.plant_simulator",
                                   "ERROR plant_simulator: /xthy/feedback_theta_y/input")
    finally:
        launch.kill_everything()


def test_a_controller_stepped_with_its_plant_that_fails_is_named_not_the_plant(
    repo: Path, python: str, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """In the default layout the plant and its feedback are stepped together as one body: a feedforward chunk
    with a foreign channel layout (a rogue publisher on ``/stage/feedforward``) is the feedback's error, and the
    launcher names ``feedback`` (its ERROR line, its log), not the plant the body began with."""
    launch = Launch(repo, ros_env, tmp_path, "--interactive", "--layout", "single", nodes=SINGLE_NODES)
    try:
        pids = launch.wait_ready()
        hosts = yaml.safe_load((launch.run_dir / "hosts" / "cell.yaml").read_text())
        groups = {n["label"]: n.get("lockstep", "") for n in hosts["nodes"]}
        assert groups["plant_simulator"] == groups["feedback"] != "", groups  # one body for the two
        assert groups["ptc_feedforward"] == "", groups
        _rogue(python, ros_env, "/stage/feedforward", 0, "rogue.u", 1, 2)  # the feedback's and the recorder's
        rc = launch.wait(30.0)
        stderr = launch.stderr
        assert rc == 1, (rc, launch.stdout, stderr)
        assert re.search(r"^error: node feedback failed: process cell \(holding [^)]*\) exited with code 1", stderr,
                         re.MULTILINE), stderr
        assert re.search(r"ERROR feedback: /stage/feedforward: channels \['rogue.u'\], expected", stderr), stderr
        _assert_named_with_its_log(launch, pids, "feedback", "ERROR feedback: /stage/feedforward: channels ['rogue.u']")
    finally:
        launch.kill_everything()


def test_a_killed_cell_process_ends_launch_naming_every_node_it_held(
    repo: Path, python: str, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """SIGKILL to the one process of the cell mid-scan: the launcher names the four nodes it held and its exit
    code, the recorder (a process of its own) closes a bag that is readable up to where the plant got."""
    launch = Launch(repo, ros_env, tmp_path, "--max-real-time-factor", "0.5", "--layout", "single",
                    nodes=SINGLE_NODES)
    try:
        pids = launch.wait_ready()
        sim_s = _signal_at_sim_time(python, ros_env, 0.3, pids["plant_simulator"], signal.SIGKILL)
        assert sim_s < SCAN_S, sim_s
        rc = launch.wait(30.0)
        stderr = launch.stderr
        assert "plant finished" not in launch.stdout, "the scan ended before the kill: the test proves nothing"
        assert rc == 1, (rc, launch.stdout, stderr)
        assert re.search(r"^error: nodes plant_simulator, feedback, trajectory_generator, ptc_feedforward stopped "
                         r"with their process cell: exited with code -9", stderr, re.MULTILINE), stderr
        _assert_nodes_gone(pids, launch.run_dir)
        bag = launch.run_dir / "bag"
        _assert_bag_closed_and_readable(bag)
        ticks = _assert_truth_from_tick_zero(bag)
        assert ticks[-1] + 1 < read_run_metadata(bag)["duration_ticks"]
    finally:
        launch.kill_everything()


MS = "master_slave_ver4_disturbed"
MS_NODES = ("bag_recorder", "master.plant_simulator", "master.feedback", "master.trajectory_generator",
            "master.ptc_feedforward", "slave.plant_simulator", "slave.feedback", "slave.synchronizer",
            "slave.ptc_feedforward")


def test_a_stopped_plant_process_times_out_the_other_naming_topic_and_tick(
    repo: Path, python: str, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """Per-plant layout of a master-slave pair; SIGSTOP to the master's process: the slave's process waits for
    the master's signals, times out after --timeout naming a topic and a tick, and the launcher stops the cell
    (SIGKILL for the stopped process) with a closed bag and no process left."""
    # 0.8 s of simulated time at 0.1 x real time: 8 s of wall time, the signal comes well inside it
    launch = Launch(repo, ros_env, tmp_path, "--max-real-time-factor", "0.1", "--timeout", "2",
                    "--layout", "per-plant", scenario=MS, nodes=MS_NODES)
    try:
        pids = launch.wait_ready()
        assert pids["master.plant_simulator"] == pids["master.feedback"] != pids["slave.plant_simulator"], pids
        sim_s = _signal_at_sim_time(python, ros_env, 0.3, pids["master.plant_simulator"], signal.SIGSTOP)
        assert sim_s < 0.8, sim_s
        rc = launch.wait(40.0)
        stderr = launch.stderr
        assert rc == 1, (rc, launch.stdout, stderr)
        match = re.search(r"^error: node (slave\.\w+) failed: process cell_slave \(holding [^)]*\) exited with code 1",
                          stderr, re.MULTILINE)
        assert match, stderr
        assert re.search(r"ERROR \w+: timeout after 2 s waiting for /\w+/\w+(/\w+)? tick \d+", stderr), stderr
        _assert_nodes_gone(pids, launch.run_dir, within_s=15.0)
        _assert_bag_closed_and_readable(launch.run_dir / "bag", truth_topic=None)
    finally:
        launch.kill_everything()


# ---- a stop is a tick (docs/ros_cell.md, "Stopping a live cell") ---------------------------------------------

_MOVE_HINT = re.compile(r"^  stagecell move --domain (?P<domain>\d+) (?P<axis>\S+)=<target> --duration <s>"
                        r"(?: --generator (?P<generator>\S+))?$", re.MULTILINE)
_STOPPED = re.compile(r"^stopped at tick (?P<tick>\d+) \((?P<s>[0-9.e+-]+) s\): every topic is in the bag up to it$",
                      re.MULTILINE)


def _graph_nodes(scenario: str, layout: str) -> tuple[str, ...]:
    """The node labels ``stagecell launch`` prints for ``scenario`` (every layout prints every node)."""
    from stage_cell.engine.ros import CellOptions, cell_nodes

    cell = load_scenario(scenario)
    return tuple(n.label for n in cell_nodes(cell, Path("/nonexistent/bag"), CellOptions(interactive=True,
                                                                                          layout=layout)))


@pytest.mark.parametrize(("scenario", "layout"), [("gantry_multirate_vsptc", "single"),
                                                  ("graph_two_plants", "per-plant"),
                                                  ("gantry_multirate_vsptc", "per-node")])
def test_ctrl_c_stops_a_live_cell_at_one_tick_and_the_bag_holds_every_topic_up_to_it(
    repo: Path, ros_env: dict[str, str], tmp_path: Path, scenario: str, layout: str,
) -> None:
    """An interactive cell, a move, Ctrl-C: every plant runs to one stop tick (``DONE ... ticks=K ... stop=user``),
    every recorded topic holds every sample of ticks 0 .. K-1, the bag says it was stopped there, and
    ``stagecell analyze`` warns of nothing and says "stopped at tick K ... by the user"."""
    launch = Launch(repo, ros_env, tmp_path, "--interactive", "--layout", layout, scenario=scenario,
                    nodes=_graph_nodes(scenario, layout))
    try:
        launch.wait_ready()
        hint = _MOVE_HINT.search(launch.stdout) or _log_line(launch.stdout_path, _MOVE_HINT.pattern, 10.0)
        generator = ("--generator", hint["generator"]) if hint["generator"] else ()
        rc, out, err = _run_cli(repo, ros_env, "move", f"{hint['axis']}=0.01", "--duration", "0.3", *generator,
                                "--json")
        assert rc == 0 and json.loads(out.splitlines()[-1])["accepted"], (out, err)
        time.sleep(1.0)  # the move runs (0.3 s at real time), then the axis holds
        launch.proc.send_signal(signal.SIGINT)
        assert launch.wait(60.0) == 0, (launch.stdout, launch.stderr)
    finally:
        launch.kill_everything()
    stopped = _STOPPED.search(launch.stdout)
    assert stopped, launch.stdout + launch.stderr
    tick = int(stopped["tick"])
    cell = load_scenario(scenario)
    assert tick > 0 and all(tick % cell.input_assembler(p).step_ticks == 0 for p in cell.plants)
    for log in sorted((launch.run_dir / "logs").glob("*plant_simulator.log")):
        done = _log_line(log, r"^DONE plant_simulator .*$", 1.0)[0]
        assert f" ticks={tick} " in done and done.endswith(" stop=user"), (log.name, done)
    bag = launch.run_dir / "bag"
    _assert_bag_closed_and_readable(bag, truth_topic=None)
    metadata = read_run_metadata(bag)
    assert metadata["duration_ticks"] == tick and metadata["stopped"] == {"tick": tick, "by": "user"}
    series = read_series(bag)
    assert len(series) >= 5 * len(cell.plants) - 1, sorted(series)
    for topic, got in series.items():
        assert not got.problems, (topic, got.problems)
        period = max(got.period_ticks, 1)
        np.testing.assert_array_equal(got.ticks[got.ticks < tick], np.arange(0, tick, period), err_msg=topic)
    assert len(read_moves(bag)) == 1, read_moves(bag)
    rc, out, err = _run_cli(repo, ros_env, "analyze", str(bag), "--json")
    assert rc == 0, err
    assert "warning" not in err, err
    analyzed = json.loads(out)
    assert analyzed["problems"] == [] and analyzed["warnings"] == []
    assert analyzed["stopped"] == f"stopped at tick {tick} ({tick * float(cell.T_u):.6g} s) by the user"


def test_a_second_ctrl_c_stops_at_once_where_the_cell_stands(
    repo: Path, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """A cell whose process is frozen (SIGSTOP) cannot hold at a tick; a second Ctrl-C while the launcher waits for
    it stops at once where the cell stands: the launcher says so, exits 0, no node is left (the frozen one is
    killed after the grace period) and the bag is closed and readable."""
    launch = Launch(repo, ros_env, tmp_path, "--interactive")
    try:
        pids = launch.wait_ready()
        _log_line(launch.stdout_path, r"^Ctrl-C stops the cell", 10.0)
        time.sleep(0.5)
        os.kill(pids["plant_simulator"], signal.SIGSTOP)
        launch.proc.send_signal(signal.SIGINT)
        _log_line(launch.stdout_path, r"^stopping at a tick", 10.0)
        time.sleep(0.5)  # the launcher waits for the frozen plant to hold
        launch.proc.send_signal(signal.SIGINT)
        assert launch.wait(30.0) == 0, (launch.stdout, launch.stderr)
        assert "stopped where it stood (a second Ctrl-C)" in launch.stdout, launch.stdout
        assert not _STOPPED.search(launch.stdout), launch.stdout
        _assert_nodes_gone(pids, launch.run_dir)
        _assert_bag_closed_and_readable(launch.run_dir / "bag", truth_topic=None)
    finally:
        launch.kill_everything()


_STATUS = re.compile(r"^status: t = (?P<t>[0-9.]+) s simulated, (?P<rtf>[0-9.]+) x real time \(asked 1000\), "
                     r"0 move\(s\) queued$", re.MULTILINE)
_BEHIND = re.compile(r"^warning: the cell runs at (?P<rtf>[0-9.]+) x real time, below the 1000 x asked for: moves take "
                     r"(?P<factor>[0-9.]+) x their duration in wall time(?:; process (?P<pid>\d+) \((?P<nodes>[^)]*)\) "
                     r"uses (?P<use>\d+)% of a core and bounds the cell)?$", re.MULTILINE)


def test_a_live_cell_prints_its_pace_and_warns_once_when_it_cannot_keep_the_pace_asked_for(
    repo: Path, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """Paced at 1000 x real time, which this cell cannot do: status lines with the achieved pace, and one warning
    with the factor by which moves take longer (and, if one process uses most of a core, that process)."""
    launch = Launch(repo, ros_env, tmp_path, "--interactive", "--max-real-time-factor", "1000", "--status-period", "1")
    try:
        pids = launch.wait_ready()
        _log_line(launch.stdout_path, _STATUS.pattern, 30.0)
        _log_line(launch.stderr_path, _BEHIND.pattern, 30.0)
        time.sleep(2.0)  # more status lines, no second warning
        launch.proc.send_signal(signal.SIGINT)
        assert launch.wait(60.0) == 0, (launch.stdout, launch.stderr)
    finally:
        launch.kill_everything()
    (warning, *more) = list(_BEHIND.finditer(launch.stderr))
    assert not more, launch.stderr
    rtf = float(warning["rtf"])
    assert 0 < rtf < 900 and float(warning["factor"]) == pytest.approx(1000 / rtf, rel=0.06), warning[0]
    if warning["pid"]:
        assert int(warning["pid"]) in pids.values() and 90 <= int(warning["use"]), warning[0]
    lines = list(_STATUS.finditer(launch.stdout))
    assert len(lines) >= 2 and all(float(a["t"]) <= float(b["t"]) for a, b in itertools.pairwise(lines)), lines
    assert all(0 < float(line["rtf"]) < 900 for line in lines[1:]), launch.stdout


_LEAD_PROBE = """
import os, sys, time, signal
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import TimeReference
fast, slow, pid, tick_ns, freeze_s = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5])
rclpy.init()
node = rclpy.create_node("lead_probe")
said = {fast: [], slow: []}  # topic -> (tick, wall ns said)
def on(topic):
    def cb(msg):
        tick = round((msg.header.stamp.sec * 1e9 + msg.header.stamp.nanosec) / tick_ns)
        said[topic].append((tick, msg.time_ref.sec * 1_000_000_000 + msg.time_ref.nanosec))
    return cb
qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
for topic in said:
    node.create_subscription(TimeReference, topic, on(topic), qos)
def spin_until(done, timeout_s):
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.01)
spin_until(lambda: all(said.values()) and min(max(t for t, _ in s) for s in said.values()) >= 100, 60)
os.kill(pid, signal.SIGSTOP)
frozen_ns = time.time_ns()
time.sleep(freeze_s)
thawed_ns = time.time_ns()
os.kill(pid, signal.SIGCONT)
# delivery is reliable and in order per writer, and the probe may lag behind both (a busy machine): take until
# each plant has said something after the thaw, so everything said before it is in
spin_until(lambda: all(s and s[-1][1] > thawed_ns for s in said.values()), 60)
slow_tick = max((t for t, w in said[slow] if w < frozen_ns), default=-1)  # the last the frozen plant said
fast_tick = max((t for t, w in said[fast] if w < thawed_ns), default=-1)  # the furthest the other said, frozen
print("LEAD", fast_tick - slow_tick, slow_tick, fast_tick, flush=True)
print("SAID", *sorted({t for t, w in said[slow] if w < frozen_ns})[-3:], flush=True)  # the frozen plant's last
"""


def test_a_plant_runs_at_most_max_lead_ticks_ahead_of_the_slowest_one(
    python: str, repo: Path, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """Two independent plants in two processes; the one of the step stage is frozen (SIGSTOP) for 1.5 s: the
    gantry, which would run 9000 ticks on at real time, stops at most ``max_lead_ticks`` (the default, two
    chunks of 64 frames: 512 ticks) past what the frozen plant last said on its progress topic, and reaches that
    bound (within a step, over the last tick said or, when the freeze caught that one in delivery, the one
    before); thawed, the cell goes on and a Ctrl-C stops both at one tick. The lead is read from every message
    both said (``time_ref``: when), taken after the thaw: a probe that compared what it had taken so far could
    see the fast plant's latest beside the frozen one's older messages, still queued for it on a busy machine."""
    scenario = "graph_two_plants"
    cell = load_scenario(scenario)
    bound = 2 * 64 * cell.lcm_ticks
    launch = Launch(repo, ros_env, tmp_path, "--interactive", "--layout", "per-plant", scenario=scenario,
                    nodes=_graph_nodes(scenario, "per-plant"))
    try:
        pids = launch.wait_ready()
        probe = subprocess.run(
            [python, "-c", _LEAD_PROBE, cell.progress_topic("gantry"), cell.progress_topic("step"),
             str(pids["step.plant_simulator"]), str(float(cell.tick_s) * 1e9), "1.5"],
            env=ros_env, capture_output=True, text=True, timeout=120)
        assert probe.returncode == 0, probe.stdout + probe.stderr
        lead, slow, fast = (int(v) for v in re.search(r"^LEAD (-?\d+) (-?\d+) (-?\d+)$", probe.stdout, re.M).groups())
        assert lead <= bound, (lead, bound)
        # the bound stopped it, nothing else: waiting, the gantry says its tick, at most a step below the bound
        # over a tick the frozen plant said. Its last or the one before: the freeze can land between the last's
        # stamp and its delivery (a reliable sample is repaired by its writer, and the writer is frozen)
        said = [int(v) for v in re.search(r"^SAID ([\d ]+)$", probe.stdout, re.M)[1].split()]
        step = cell.input_assembler("gantry").step_ticks
        assert said[-1] == slow and any(s + bound - step <= fast <= s + bound for s in said[-2:]), (fast, said)
        time.sleep(0.5)
        launch.proc.send_signal(signal.SIGINT)
        assert launch.wait(60.0) == 0, (launch.stdout, launch.stderr)
    finally:
        launch.kill_everything()
    stopped = _STOPPED.search(launch.stdout)
    assert stopped and int(stopped["tick"]) > fast, launch.stdout


def _lead_from_the_bag(bag: Path, tick_s: float, before_ns: int) -> tuple[int, int]:
    """The largest lead (ticks) of one plant over another, read from the plants' progress in the bag, and the last
    tick said, over what they said before wall time ``before_ns``. Each progress message says a tick a plant had
    simulated (``header.stamp``) and the wall clock then (``time_ref``); at the wall time of each, the other plant
    had simulated at least the last tick it had said before, so the difference is at least the true lead at that
    moment and a bound of it from above."""
    from rosbags.highlevel import AnyReader

    said: dict[str, list[tuple[int, int]]] = {}  # topic -> (wall ns, tick), in wall order
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.msgtype == "sensor_msgs/msg/TimeReference"]
        for connection, _, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            wall = msg.time_ref.sec * 1_000_000_000 + msg.time_ref.nanosec
            if wall < before_ns:
                said.setdefault(connection.topic, []).append((wall, round(stamp * 1e-9 / tick_s)))
    assert len(said) == 2, sorted(said)
    lead, last = 0, 0
    (a, a_said), (b, b_said) = said.items()
    for mine, other in ((sorted(a_said), sorted(b_said)), (sorted(b_said), sorted(a_said))):
        walls = [w for w, _ in other]
        best = np.maximum.accumulate([t for _, t in other])
        for wall, tick in mine:
            j = int(np.searchsorted(walls, wall, side="right")) - 1
            lead = max(lead, tick - (int(best[j]) if j >= 0 else 0))
            last = max(last, tick)
    return lead, last


def test_the_lead_between_two_plants_stays_within_the_bound_in_a_60_s_interactive_run(
    repo: Path, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """``graph_two_plants``, one process per node, as fast as it can for 60 s of wall time with a move: the
    plants run at different speeds (the step stage's blocks take four times the gantry's), and the lead of one
    over the other, read from their progress in the bag, never exceeds ``max_lead_ticks`` (512 by default) until
    the stop is asked for."""
    scenario = "graph_two_plants"
    cell = load_scenario(scenario)
    bound = 2 * 64 * cell.lcm_ticks
    launch = Launch(repo, ros_env, tmp_path, "--interactive", "--max-real-time-factor", "0", "--layout", "per-node",
                    scenario=scenario, nodes=_graph_nodes(scenario, "per-node"))
    try:
        launch.wait_ready()
        hint = _log_line(launch.stdout_path, _MOVE_HINT.pattern, 10.0)
        rc, out, err = _run_cli(repo, ros_env, "move", f"{hint['axis']}=0.01", "--duration", "0.3",
                                *(("--generator", hint["generator"]) if hint["generator"] else ()), "--json")
        assert rc == 0 and json.loads(out.splitlines()[-1])["accepted"], (out, err)
        time.sleep(60.0)
        launch.proc.send_signal(signal.SIGINT)
        assert launch.wait(60.0) == 0, (launch.stdout, launch.stderr)
    finally:
        launch.kill_everything()
    assert _STOPPED.search(launch.stdout), launch.stdout + launch.stderr
    # until the stop was asked for: a stop lifts the bound (a plant waiting on it runs on to its next log block)
    asked = (launch.run_dir / "stop" / "request").stat().st_mtime_ns
    lead, last = _lead_from_the_bag(launch.run_dir / "bag", float(cell.T_u), asked)
    assert last > 20 * bound, last  # the plants ran on well past the bound
    assert 0 < lead <= bound, (lead, bound)
