"""The process launcher, with real child processes (tiny node scripts written to tmp_path)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from datetime import datetime, tzinfo
from pathlib import Path
from typing import Any

import pytest
import yaml

from stage_cell import launcher
from stage_cell.launch.process_group import node_command, params_document
from stage_cell.launcher import Cell, CellError, NodeSpec, make_run_dir, supervise

#: The ``spec`` fixture: ``spec(name, module, **NodeSpec fields)``, with the fake nodes' env.
MakeSpec = Callable[..., NodeSpec]

# A helper module shared by the fake nodes: the node name comes from ``-r __node:=NAME``
# exactly as the launcher passes it, and events are timestamped into OUT_DIR.
FAKENODE = """
import os, signal, sys, time

def name():
    for arg in sys.argv:
        if arg.startswith("__node:="):
            return arg.split(":=", 1)[1]
    raise SystemExit("no __node remap in " + repr(sys.argv))

def params_file():
    return sys.argv[sys.argv.index("--params-file") + 1]

def stamp(event):
    path = os.path.join(os.environ["OUT_DIR"], name() + "." + event)
    with open(path, "w") as fh:
        fh.write(repr(time.time()))

def ready():
    print("READY " + name(), flush=True)

def forever():
    while True:
        time.sleep(1)
"""

NODES = {
    # Ready, then runs until killed (default SIGTERM action).
    "n_sleeper": """
        import sys
        from fakenode import *
        print("hello on stdout from " + name())
        print("hello on stderr from " + name(), file=sys.stderr)
        print("PARAMS " + params_file())
        print("ARGV " + " ".join(sys.argv[1:]))
        ready()
        forever()
    """,
    # Ready, then fails on its own.
    "n_exit3": """
        import sys, time
        from fakenode import *
        ready()
        time.sleep(float(os.environ.get("EXIT_AFTER_S", "0.5")))
        print("bye with code 3", file=sys.stderr)
        sys.exit(3)
    """,
    # Fails before it is ready.
    "n_crash": """
        import sys
        from fakenode import *
        print("loading scenario")
        print("ValueError: bad scenario", file=sys.stderr)
        sys.exit(5)
    """,
    # Never ready: 25 numbered lines, then nothing.
    "n_never": """
        from fakenode import *
        for i in range(25):
            print(f"warming up {i}")
        forever()
    """,
    # Ignores SIGTERM: needs SIGKILL.
    "n_stubborn": """
        import signal
        from fakenode import *
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        ready()
        forever()
    """,
    # Takes a while to stop on SIGTERM and stamps its exit.
    "n_slowstop": """
        import signal, sys, time
        from fakenode import *
        def on_term(signum, frame):
            time.sleep(0.3)
            stamp("exited")
            sys.exit(0)
        signal.signal(signal.SIGTERM, on_term)
        ready()
        forever()
    """,
    # Like the bag recorder: on SIGTERM stamps when it got it, "closes" and exits 0.
    "n_closer": """
        import signal, sys
        from fakenode import *
        def on_term(signum, frame):
            stamp("term")
            with open(os.path.join(os.environ["OUT_DIR"], "closed"), "w") as fh:
                fh.write("closed")
            sys.exit(0)
        signal.signal(signal.SIGTERM, on_term)
        ready()
        forever()
    """,
    # Finishes its run by itself.
    "n_finisher": """
        import time
        from fakenode import *
        ready()
        time.sleep(float(os.environ.get("FINISH_AFTER_S", "0.3")))
        print("run complete")
    """,
    # A real rclpy node: reads a parameter from the params file, spins until SIGTERM.
    "n_rclpy": """
        import sys
        import rclpy
        rclpy.init(args=sys.argv)
        node = rclpy.create_node("unnamed")
        node.declare_parameter("gain", 0.0)
        print(f"gain={node.get_parameter('gain').value}", flush=True)
        print("READY " + node.get_name(), flush=True)
        try:
            rclpy.spin(node)
        finally:
            print("spin ended", flush=True)
    """,
}


@pytest.fixture
def nodes_dir(tmp_path: Path) -> Path:
    d = tmp_path / "nodes"
    d.mkdir()
    (d / "fakenode.py").write_text(FAKENODE)
    for module, body in NODES.items():
        (d / f"{module}.py").write_text(textwrap.dedent(body))
    return d


@pytest.fixture
def out_dir(tmp_path: Path) -> Path:
    d = tmp_path / "out"
    d.mkdir()
    return d


@pytest.fixture
def run_dir(tmp_path: Path) -> Path:
    return make_run_dir(tmp_path / "runs", "unit")


@pytest.fixture
def spec(nodes_dir: Path, out_dir: Path) -> MakeSpec:
    def make(name: str, module: str, **kw: Any) -> NodeSpec:
        env = {"PYTHONPATH": str(nodes_dir), "OUT_DIR": str(out_dir), **kw.pop("env", {})}
        return NodeSpec(name=name, module=module, env=env, **kw)

    return make


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def _read_stamp(path: Path) -> float:
    return float(path.read_text())


# -- run folders -----------------------------------------------------------------------------


def test_make_run_dir_names_and_suffixes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    class Frozen(datetime):
        @classmethod
        def now(cls, tz: tzinfo | None = None) -> datetime:
            return datetime(2026, 5, 9, 7, 35, 25)

    monkeypatch.setattr(launcher, "datetime", Frozen)
    root = tmp_path / "runs"
    first = make_run_dir(root, "gantry_multirate_vsptc")
    second = make_run_dir(root, "gantry_multirate_vsptc")
    third = make_run_dir(root, "gantry_multirate_vsptc")
    assert first == root / "20260509-073525-gantry_multirate_vsptc"
    assert second.name == "20260509-073525-gantry_multirate_vsptc-2"
    assert third.name == "20260509-073525-gantry_multirate_vsptc-3"
    for d in (first, second, third):
        assert (d / "params").is_dir() and (d / "logs").is_dir()


def test_make_run_dir_uses_the_current_time(tmp_path: Path) -> None:
    d = make_run_dir(tmp_path, "s1")
    m = re.fullmatch(r"(\d{8}-\d{6})-s1", d.name)
    assert m, d.name
    stamp = datetime.strptime(m.group(1), "%Y%m%d-%H%M%S")
    assert abs((datetime.now() - stamp).total_seconds()) < 5


# -- start, parameters, logs, stop ------------------------------------------------------------


def test_start_writes_params_captures_logs_and_stops(spec: MakeSpec, run_dir: Path) -> None:
    params = {"scenario_file": "/x/y.yaml", "gain": 2.5, "axes": ("X1", "X2"), "nested": {"n_r": 4}}
    specs = [spec("alpha", "n_sleeper", parameters=params), spec("beta", "n_sleeper")]
    cell = Cell(specs, run_dir, ready_timeout_s=10, grace_s=2)
    with cell:
        pids = cell.pids
        assert set(pids) == {"alpha", "beta"} and pids["alpha"] != pids["beta"]
        for pid in pids.values():
            assert os.getpgid(pid) == pid, "each node leads a process group of its own"
            assert os.getsid(pid) == pid
        cell.poll()  # all running: no error

        doc = yaml.safe_load((run_dir / "params" / "alpha.yaml").read_text())
        assert doc == {"alpha": {"ros__parameters": {**params, "axes": ["X1", "X2"]}}}
        assert yaml.safe_load((run_dir / "params" / "beta.yaml").read_text()) == {"beta": {"ros__parameters": {}}}

        log = (run_dir / "logs" / "alpha.log").read_text()
        assert "hello on stdout from alpha" in log
        assert "hello on stderr from alpha" in log
        assert f"PARAMS {run_dir / 'params' / 'alpha.yaml'}" in log
        assert "ARGV --ros-args --params-file" in log and "-r __node:=alpha" in log
        assert "READY alpha" in cell.last_lines("alpha")
        assert cell.last_lines("alpha", 1) == ["READY alpha"]
        assert "READY beta" in (run_dir / "logs" / "beta.log").read_text()

    result = cell.stop()  # already stopped by __exit__: same answer, nothing new
    assert result == {"alpha": -signal.SIGTERM, "beta": -signal.SIGTERM}
    assert cell.stop() == result
    assert all(_gone(pid) for pid in pids.values())
    cell.poll()  # a stopped cell reports nothing


def test_env_overlay_and_unbuffered(spec: MakeSpec, run_dir: Path, nodes_dir: Path) -> None:
    # No flush anywhere: READY reaches the log only because the launcher sets PYTHONUNBUFFERED.
    (nodes_dir / "n_env.py").write_text(
        "import os, time\n"
        "from fakenode import name\n"
        "print('ENV', os.environ['CELL_VAR'], os.environ['NODE_VAR'], os.environ.get('PYTHONUNBUFFERED', '-'))\n"
        "print('READY ' + name())\n"
        "time.sleep(60)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    env.update(CELL_VAR="cell", NODE_VAR="cell")
    with Cell([spec("envy", "n_env", env={"NODE_VAR": "node"})], run_dir, env=env, ready_timeout_s=5) as cell:
        assert cell.last_lines("envy") == ["ENV cell node 1", "READY envy"]


def test_last_lines_of_a_long_log(spec: MakeSpec, run_dir: Path) -> None:
    cell = Cell([spec("plant", "n_sleeper")], run_dir)
    lines = [f"{i:05d} " + "x" * (i % 3000) for i in range(2000)]
    cell.log_path("plant").write_text("\n".join(lines) + "\n")
    assert cell.last_lines("plant") == lines[-20:]
    assert cell.last_lines("plant", 3) == lines[-3:]
    assert cell.last_lines("plant", 5000) == lines
    assert cell.last_lines("plant", 0) == []


# -- failures ---------------------------------------------------------------------------------


def test_required_node_exit_fails_the_cell(spec: MakeSpec, run_dir: Path) -> None:
    cell = Cell([spec("feedback", "n_exit3"), spec("plant", "n_sleeper")], run_dir, ready_timeout_s=10, grace_s=2)
    with cell, pytest.raises(CellError) as info:
        supervise(cell, until=lambda: False, poll_s=0.02, timeout_s=10)
    err = info.value
    assert err.node == "feedback" and err.returncode == 3
    assert "bye with code 3" in err.log_tail
    assert str(err).startswith("node feedback exited with code 3; last log lines:\n")
    assert "bye with code 3" in str(err)
    assert cell.stop()["plant"] == -signal.SIGTERM


def test_optional_node_exit_is_not_a_failure(spec: MakeSpec, run_dir: Path) -> None:
    cell = Cell([spec("helper", "n_exit3", required=False), spec("plant", "n_sleeper")], run_dir, ready_timeout_s=10)
    with cell:
        supervise(cell, until=lambda: cell.returncodes()["helper"] is not None, poll_s=0.02, timeout_s=10)
        cell.poll()
    assert cell.stop() == {"helper": 3, "plant": -signal.SIGTERM}


def test_exit_before_ready_fails_start_at_once(spec: MakeSpec, run_dir: Path) -> None:
    cell = Cell([spec("plant", "n_sleeper"), spec("trajectory", "n_crash")], run_dir, ready_timeout_s=20)
    t0 = time.monotonic()
    with pytest.raises(CellError) as info:
        cell.start()
    assert time.monotonic() - t0 < 10, "must not wait for the readiness timeout"
    err = info.value
    assert err.node == "trajectory" and err.returncode == 5
    assert "ValueError: bad scenario" in err.log_tail
    assert "node trajectory exited with code 5 before it was ready; last log lines:" in str(err)
    pids = cell.pids
    assert all(_gone(pid) for pid in pids.values()), "the other nodes are stopped"
    assert cell.stop()["trajectory"] == 5


def test_readiness_timeout_names_the_node(spec: MakeSpec, run_dir: Path) -> None:
    cell = Cell([spec("plant", "n_sleeper"), spec("ptc_feedforward", "n_never")], run_dir, ready_timeout_s=1.5)
    with pytest.raises(CellError) as info:
        cell.start()
    err = info.value
    assert err.node == "ptc_feedforward" and err.nodes == ("ptc_feedforward",)
    assert err.returncode is None
    assert err.log_tail == [f"warming up {i}" for i in range(5, 25)], "the last 20 lines"
    assert re.match(r"node ptc_feedforward not ready .* within 1.5 s; last log lines:\nwarming up 5\n", str(err))
    assert all(_gone(pid) for pid in cell.pids.values())


def test_readiness_timeout_names_every_missing_node(spec: MakeSpec, run_dir: Path) -> None:
    cell = Cell([spec("a", "n_never"), spec("b", "n_never"), spec("c", "n_sleeper")], run_dir, ready_timeout_s=1.0)
    with pytest.raises(CellError) as info:
        cell.start()
    assert info.value.nodes == ("a", "b")
    assert str(info.value).startswith("nodes a, b not ready")
    assert "--- a ---" in info.value.log_tail and "--- b ---" in info.value.log_tail


# -- stopping -----------------------------------------------------------------------------------


def test_sigkill_after_grace_period(spec: MakeSpec, run_dir: Path) -> None:
    cell = Cell([spec("stubborn", "n_stubborn"), spec("plant", "n_sleeper")], run_dir, ready_timeout_s=10, grace_s=0.5)
    cell.start()
    pid = cell.pids["stubborn"]
    time.sleep(0.2)
    assert not _gone(pid)
    t0 = time.monotonic()
    result = cell.stop()
    elapsed = time.monotonic() - t0
    assert result == {"stubborn": -signal.SIGKILL, "plant": -signal.SIGTERM}
    # at least the grace period; the stubborn node would live for ever, so any finite bound shows the SIGKILL
    # (a generous one: the suite must pass on a busy machine)
    assert 0.5 <= elapsed < 20
    assert _gone(pid)


def test_stop_last_node_is_stopped_after_the_others(spec: MakeSpec, run_dir: Path, out_dir: Path) -> None:
    specs = [
        spec("bag_recorder", "n_closer", stop_last=True),
        spec("feedback", "n_slowstop"),
        spec("plant", "n_slowstop"),
    ]
    with Cell(specs, run_dir, ready_timeout_s=10, grace_s=3) as cell:
        pass
    result = cell.stop()
    assert result == {"bag_recorder": 0, "feedback": 0, "plant": 0}
    assert (out_dir / "closed").read_text() == "closed"
    term = _read_stamp(out_dir / "bag_recorder.term")
    exits = [_read_stamp(out_dir / f"{n}.exited") for n in ("feedback", "plant")]
    assert term >= max(exits), "the recorder got SIGTERM only after the others had exited"


def test_wait_for_a_node_that_finishes(spec: MakeSpec, run_dir: Path) -> None:
    cell = Cell([spec("plant", "n_finisher"), spec("feedback", "n_sleeper")], run_dir, ready_timeout_s=10)
    with cell:
        assert cell.wait_for("plant", timeout_s=10) == 0
        cell.poll()  # the plant's exit was expected
        with pytest.raises(TimeoutError, match="feedback"):
            cell.wait_for("feedback", timeout_s=0.2)
    assert "run complete" in cell.last_lines("plant")
    assert cell.stop() == {"plant": 0, "feedback": -signal.SIGTERM}


def test_wait_for_reports_another_required_node_dying(spec: MakeSpec, run_dir: Path) -> None:
    specs = [
        spec("plant", "n_finisher", env={"FINISH_AFTER_S": "5"}),
        spec("feedback", "n_exit3", env={"EXIT_AFTER_S": "0.3"}),
    ]
    with Cell(specs, run_dir, ready_timeout_s=10) as cell, pytest.raises(CellError) as info:
        cell.wait_for("plant", timeout_s=10)
    assert info.value.node == "feedback" and info.value.returncode == 3
    assert cell.stop()["plant"] == -signal.SIGTERM


def test_wait_for_check_raises_on_nonzero_exit(spec: MakeSpec, run_dir: Path) -> None:
    with Cell([spec("plant", "n_exit3", env={"EXIT_AFTER_S": "0.2"})], run_dir, ready_timeout_s=10) as cell:
        with pytest.raises(CellError) as info:
            cell.wait_for("plant", timeout_s=10, check=True)
    assert info.value.node == "plant" and info.value.returncode == 3


def test_supervise_timeout(spec: MakeSpec, run_dir: Path) -> None:
    with Cell([spec("plant", "n_sleeper")], run_dir, ready_timeout_s=10) as cell:
        with pytest.raises(TimeoutError):
            supervise(cell, until=lambda: False, poll_s=0.02, timeout_s=0.2)
        calls = iter([False, False, True])
        supervise(cell, until=lambda: next(calls), poll_s=0.01)


LAUNCHER_SCRIPT = """
import json, sys
from pathlib import Path
from stage_cell.launcher import Cell, NodeSpec, supervise

run_dir, nodes_dir, out_dir = (Path(a) for a in sys.argv[1:4])
env = {"PYTHONPATH": str(nodes_dir), "OUT_DIR": str(out_dir)}
specs = [
    NodeSpec("bag_recorder", "n_closer", {}, stop_last=True, env=env),
    NodeSpec("plant", "n_sleeper", {}, env=env),
]
cell = Cell(specs, run_dir, ready_timeout_s=10, grace_s=2)
try:
    cell.start()
    print("UP " + json.dumps(cell.pids), flush=True)
    supervise(cell, until=lambda: False)
except KeyboardInterrupt:
    print("STOPPED " + json.dumps(cell.stop()), flush=True)
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_launcher_interrupted_stops_cleanly(sig: signal.Signals, nodes_dir: Path, out_dir: Path, run_dir: Path) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-c", LAUNCHER_SCRIPT, str(run_dir), str(nodes_dir), str(out_dir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        assert line.startswith("UP "), line + proc.stderr.read()
        pids = json.loads(line[3:])
        os.kill(proc.pid, sig)
        out, err = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert json.loads(out.split("STOPPED ", 1)[1]) == {"bag_recorder": 0, "plant": -signal.SIGTERM}
    assert (out_dir / "closed").exists()
    assert all(_gone(pid) for pid in pids.values())


# -- a real rclpy node ------------------------------------------------------------------------


def test_rclpy_node_stops_on_sigterm_within_grace(spec: MakeSpec, run_dir: Path, ros_env: dict[str, str]) -> None:
    cell = Cell(
        [spec("stage_probe", "n_rclpy", parameters={"gain": 2.5})], run_dir, env=ros_env, ready_timeout_s=30, grace_s=8
    )
    with cell:
        pid = cell.pids["stage_probe"]
        assert "gain=2.5" in cell.last_lines("stage_probe"), "the params file reached the node"
        assert "READY stage_probe" in cell.last_lines("stage_probe"), "the node name was remapped"
        t0 = time.monotonic()
    elapsed = time.monotonic() - t0
    rc = cell.stop()["stage_probe"]
    assert rc is not None and rc != -signal.SIGKILL, cell.last_lines("stage_probe")
    assert elapsed < 8
    assert "spin ended" in cell.last_lines("stage_probe")
    assert _gone(pid)


# -- namespaces -------------------------------------------------------------------------------


def test_node_in_the_root_namespace_is_built_as_before(tmp_path: Path) -> None:
    for namespace in ("", "/"):
        spec = NodeSpec("plant_simulator", "pkg.plant", {"gain": 2.5, "axes": ("X1",)}, namespace=namespace)
        assert spec.label == "plant_simulator"
        assert spec.fully_qualified_name == "/plant_simulator"
        params = tmp_path / "params" / "plant_simulator.yaml"
        assert node_command(spec, params, python="PY") == [
            "PY", "-m", "pkg.plant", "--ros-args", "--params-file", str(params), "-r", "__node:=plant_simulator",
        ]
        assert params_document(spec) == {"plant_simulator": {"ros__parameters": {"gain": 2.5, "axes": ["X1"]}}}


@pytest.mark.parametrize(
    ("namespace", "label", "fqn"),
    [
        ("step", "step.plant_simulator", "/step/plant_simulator"),
        ("/step", "step.plant_simulator", "/step/plant_simulator"),
        ("/master/x", "master.x.plant_simulator", "/master/x/plant_simulator"),
    ],
)
def test_node_in_a_namespace_command_and_params_key(namespace: str, label: str, fqn: str, tmp_path: Path) -> None:
    spec = NodeSpec("plant_simulator", "pkg.plant", {"gain": 2.5}, namespace=namespace)
    assert spec.label == label
    assert spec.fully_qualified_name == fqn
    params = tmp_path / f"{label}.yaml"
    assert node_command(spec, params, python="PY") == [
        "PY", "-m", "pkg.plant", "--ros-args", "--params-file", str(params),
        "-r", "__node:=plant_simulator", "-r", f"__ns:={fqn.rsplit('/', 1)[0]}",
    ]
    assert params_document(spec) == {fqn: {"ros__parameters": {"gain": 2.5}}}


def test_namespaces_are_checked(tmp_path: Path) -> None:
    Cell([NodeSpec("plant", "m", namespace="a"), NodeSpec("plant", "m", namespace="b"), NodeSpec("plant", "m")],
         tmp_path)
    with pytest.raises(ValueError, match="duplicate node names: a.plant"):
        Cell([NodeSpec("plant", "m", namespace="a"), NodeSpec("plant", "m", namespace="/a")], tmp_path)
    for bad in ("a/", "//a", "1a", "a//b", "a.b", "a-b"):
        with pytest.raises(ValueError, match="invalid ROS namespace"):
            Cell([NodeSpec("plant", "m", namespace=bad)], tmp_path)


def test_two_namespaced_nodes_of_one_name(spec: MakeSpec, run_dir: Path) -> None:
    specs = [
        spec("plant_simulator", "n_sleeper", parameters={"gain": 1.0}, namespace="master"),
        spec("plant_simulator", "n_exit3", parameters={"gain": 2.0}, namespace="/slave", env={"EXIT_AFTER_S": "1.5"}),
    ]
    cell = Cell(specs, run_dir, ready_timeout_s=10, grace_s=2)
    with cell, pytest.raises(CellError) as info:
        assert set(cell.pids) == {"master.plant_simulator", "slave.plant_simulator"}
        assert cell.params_path("master.plant_simulator") == run_dir / "params" / "master.plant_simulator.yaml"
        assert cell.log_path("slave.plant_simulator") == run_dir / "logs" / "slave.plant_simulator.log"
        doc = yaml.safe_load(cell.params_path("slave.plant_simulator").read_text())
        assert doc == {"/slave/plant_simulator": {"ros__parameters": {"gain": 2.0}}}
        log = cell.last_lines("master.plant_simulator")
        assert "READY plant_simulator" in log, "the READY line carries the bare node name"
        argv = next(line for line in log if line.startswith("ARGV "))
        assert argv.endswith("-r __node:=plant_simulator -r __ns:=/master"), argv
        supervise(cell, until=lambda: False, poll_s=0.02, timeout_s=10)
    assert info.value.node == "slave.plant_simulator" and info.value.returncode == 3
    assert str(info.value).startswith("node slave.plant_simulator exited with code 3")
    assert cell.stop() == {"master.plant_simulator": -signal.SIGTERM, "slave.plant_simulator": 3}


def test_rclpy_node_in_a_namespace_gets_its_params(
    spec: MakeSpec, run_dir: Path, nodes_dir: Path, ros_env: dict[str, str]
) -> None:
    (nodes_dir / "n_rclpy_ns.py").write_text(
        "import sys\n"
        "import rclpy\n"
        "rclpy.init(args=sys.argv)\n"
        "node = rclpy.create_node('unnamed')\n"
        "node.declare_parameter('gain', 0.0)\n"
        "print(f\"gain={node.get_parameter('gain').value}\", flush=True)\n"
        "print('FQN ' + node.get_fully_qualified_name(), flush=True)\n"
        "print('READY ' + node.get_name(), flush=True)\n"
        "try:\n"
        # not rclpy.spin: it can lose a SIGTERM that arrives while it builds its executor
        # (stage_cell.nodes.common.spin_until_stopped says how); that hang was this test's flake
        "    while rclpy.ok():\n"
        "        rclpy.spin_once(node, timeout_sec=0.25)\n"
        "except Exception:\n"
        "    pass\n"
        "finally:\n"
        "    rclpy.try_shutdown()\n"
    )
    cell = Cell(
        [spec("stage_probe", "n_rclpy_ns", parameters={"gain": 2.5}, namespace="step")],
        run_dir,
        env=ros_env,
        ready_timeout_s=30,
        grace_s=8,
    )
    with cell:
        lines = cell.last_lines("step.stage_probe")
        assert "gain=2.5" in lines, "the params file keyed /step/stage_probe reached the node"
        assert "FQN /step/stage_probe" in lines
    assert cell.stop()["step.stage_probe"] not in (None, -signal.SIGKILL)


def test_the_launcher_keeps_off_the_lockstep_cpus_while_the_cell_runs_and_is_put_back_after() -> None:
    """Every thread of the launcher's process runs on the recorder's CPUs inside the context (a thread started
    before it too), and on what it had after it."""
    import os
    import threading

    from stage_cell.engine.ros import off_the_lockstep_cpus

    allowed = sorted(os.sched_getaffinity(0))
    target = (allowed[-1],)
    release = threading.Event()
    seen: list[set[int]] = []
    worker = threading.Thread(target=lambda: (release.wait(10), seen.append(os.sched_getaffinity(0))))
    worker.start()
    nodes = [NodeSpec("bag_recorder", "m", {}, stop_last=True, cpus=target), NodeSpec("plant", "m", {}, cpus=(0,))]
    with off_the_lockstep_cpus(nodes):
        assert os.sched_getaffinity(0) == set(target)
        release.set()
        worker.join(10)
    assert seen == [set(target)]
    assert sorted(os.sched_getaffinity(0)) == allowed


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="pinning needs two CPUs")
def test_a_composed_lockstep_keeps_a_core_and_a_lone_lockstep_of_processes_is_not_pinned() -> None:
    """``engine.ros.cpu_sets``: a lockstep group in one process (or several groups) gets a core of its own, the
    rest the other cores; one group spread over processes (per-node, one plant) is not pinned, nor is anything
    with pinning off (the measurements behind the rule: the function's docstring)."""
    from stage_cell.engine.ros import cpu_sets

    cpus = sorted(os.sched_getaffinity(0))
    assert cpu_sets(True, 1) == ([(cpus[0],)], tuple(cpus[1:]))
    assert cpu_sets(True, 1, one_process_per_node=True) == ([None], None)
    assert cpu_sets(True, 2, one_process_per_node=True)[0] == [(cpus[0],), (cpus[1 % len(cpus)],)]
    assert cpu_sets(False, 1) == ([None], None)
