"""Issue 15: cells started with the default environment never hear each other; Fast DDS reads the cell's profile.

The test runner's ``ROS_DOMAIN_ID`` and discovery range are removed from these tests'
environment, as a user's shell would have them. The leases go to a folder of the test's own
(``STAGECELL_DOMAIN_DIR``), so a cell someone runs beside the suite is neither seen nor disturbed.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from contextlib import suppress
from pathlib import Path

import pytest

from stage_cell.bag import read_moves
from stage_cell.engine.offline import run_offline
from stage_cell.launch.domain import DISCOVERY_PROFILE, PROFILE_VARIABLES, running_cells
from stage_cell.scenario import load_scenario

READY = re.compile(r"^all nodes ready", re.MULTILINE)
DOMAIN_LINE = re.compile(r"^ROS domain (?P<domain>\d+) \(leased\), localhost only$", re.MULTILINE)
REACH = re.compile(r"^  stagecell move --domain (?P<domain>\d+) X2=<target>", re.MULTILINE)


@pytest.fixture
def user_env(tmp_path: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    env["STAGECELL_DOMAIN_DIR"] = str(tmp_path / "domains")
    return env


def _stagecell(repo: Path) -> str:
    return str(repo / ".venv" / "bin" / "stagecell")


def test_two_runs_at_once_with_the_default_environment_both_give_the_offline_numbers(
    repo: Path, user_env: dict[str, str], tmp_path: Path,
) -> None:
    """The issue's pair: the gantry scan and the step stage, started together (same topic names)."""
    names = ("gantry_multirate_vsptc", "step_stage_multirate_vsptc_fb")
    procs = {name: subprocess.Popen([_stagecell(repo), "run", name, "--engine", "ros", "--json", "--out",
                                     str(tmp_path / name)], cwd=repo, env=user_env, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True) for name in names}
    outputs = {name: proc.communicate(timeout=300) for name, proc in procs.items()}
    for name, proc in procs.items():
        assert proc.returncode == 0, (name, outputs[name][1][-3000:])
        summary = json.loads(outputs[name][0])
        offline = {axis: m.as_dict() for axis, m in run_offline(load_scenario(name)).metrics().items()}
        for axis, metrics in offline.items():
            for key in ("max_error", "rms_error", "max_error_at_frames"):
                assert summary["metrics"][axis][key] == pytest.approx(metrics[key], rel=1e-9, abs=1e-300), (
                    name, axis, key)


class _Interactive:
    def __init__(self, repo: Path, env: dict[str, str], out: Path) -> None:
        out.mkdir(parents=True)
        self.stdout = out / "stdout"
        with open(self.stdout, "wb") as stdout:
            self.proc = subprocess.Popen([_stagecell(repo), "launch", "gantry_multirate_vsptc", "--interactive",
                                          "--out", str(out / "runs")], cwd=repo, env=env, stdout=stdout,
                                         stderr=subprocess.STDOUT, start_new_session=True)

    def text(self) -> str:
        return self.stdout.read_text(errors="replace")

    def wait_ready(self, timeout_s: float = 90.0) -> int:
        deadline = time.monotonic() + timeout_s
        while not READY.search(self.text()):
            assert self.proc.poll() is None, self.text()
            assert time.monotonic() < deadline, self.text()
            time.sleep(0.1)
        reach = REACH.search(self.text())
        assert reach, self.text()
        domain = DOMAIN_LINE.search(self.text())
        assert domain and domain["domain"] == reach["domain"], self.text()
        assert f"export ROS_DOMAIN_ID={reach['domain']} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in self.text()
        return int(reach["domain"])

    def bag(self) -> Path:
        return Path(re.search(r"^bag: (\S+)$", self.text(), re.MULTILINE)[1])

    def stop(self) -> None:
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                with suppress(ProcessLookupError):
                    os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()


def _move(repo: Path, env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([_stagecell(repo), "move", *args, "--duration", "0.3", "--json"], cwd=repo, env=env,
                          capture_output=True, text=True, timeout=120)


def test_two_interactive_cells_a_move_reaches_only_the_one_named(
    repo: Path, user_env: dict[str, str], tmp_path: Path,
) -> None:
    a, b = _Interactive(repo, user_env, tmp_path / "a"), _Interactive(repo, user_env, tmp_path / "b")
    try:
        domain_a, domain_b = a.wait_ready(), b.wait_ready()
        assert domain_a != domain_b
        os.environ["STAGECELL_DOMAIN_DIR"] = user_env["STAGECELL_DOMAIN_DIR"]
        try:
            assert sorted(c["domain"] for c in running_cells()) == sorted([domain_a, domain_b])
        finally:
            del os.environ["STAGECELL_DOMAIN_DIR"]
        # two cells and no --domain: both listed, nothing sent
        listed = _move(repo, user_env, "X2=0.01", "--id", "nowhere")
        assert listed.returncode == 2 and "2 cells are running" in listed.stderr, listed.stderr
        assert f"--domain {domain_a}: gantry_multirate_vsptc" in listed.stderr, listed.stderr
        # --domain reaches that cell only; an explicit matching ROS_DOMAIN_ID reaches the other
        to_a = _move(repo, user_env, "--domain", str(domain_a), "X2=0.01", "--id", "to-a")
        assert to_a.returncode == 0 and json.loads(to_a.stdout)["accepted"], (to_a.stdout, to_a.stderr)
        to_b = _move(repo, {**user_env, "ROS_DOMAIN_ID": str(domain_b), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},
                     "X2=0.02", "--id", "to-b")
        assert to_b.returncode == 0 and json.loads(to_b.stdout)["accepted"], (to_b.stdout, to_b.stderr)
        # a domain no cell is on reaches nothing
        unused = next(d for d in range(90, 101) if d not in (domain_a, domain_b))
        lost = _move(repo, user_env, "--domain", str(unused), "X2=0.03", "--id", "lost", "--timeout", "3")
        assert lost.returncode != 0 and "not available" in lost.stderr, (lost.stdout, lost.stderr)
    finally:
        a.stop()
        b.stop()
    assert [m.move_id for m in read_moves(a.bag())] == ["to-a"]
    assert [m.move_id for m in read_moves(b.bag())] == ["to-b"]


def test_fast_dds_reads_the_cells_profile_without_an_error(ros_env: dict[str, str]) -> None:
    """A misspelt element would make Fast DDS log ``[XMLPARSER Error]`` (to stdout) and run on its own defaults (3 s
    between discovery announcements); the shipped file is read as it is."""
    import sys

    script = ("import rclpy; rclpy.init(); node = rclpy.create_node('profile_probe'); node.destroy_node(); "
              "rclpy.shutdown(); print('created')")
    env = {**ros_env, PROFILE_VARIABLES[0]: str(DISCOVERY_PROFILE)}
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 0 and "created" in proc.stdout, proc.stdout + proc.stderr
    assert "XMLPARSER" not in proc.stdout + proc.stderr, proc.stdout
