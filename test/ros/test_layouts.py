"""Process layouts (docs/ros_cell.md): the same samples whichever nodes share a process, and the same ROS graph.

``test_cell_equivalence.py`` runs every shipped scenario in the default layout; here a
representative set (a master-slave pair, an AF/LV stage, the 4-DOF stage, two independent
plants, a T_y = 4 T_u loop) runs in every layout, and every recorded sample must be the same
float in all of them (bit for bit: the same node code computes the same numbers in the same
order, only the processes differ) and equal the offline engine's within 1e-12 relative, as in
``test_cell_equivalence.py`` (the offline engine sums some products in another order: the AF/LV
truth differs from it by 3e-23 m).
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from stage_cell.bag import read_moves, read_series
from stage_cell.engine.layouts import LAYOUTS
from stage_cell.engine.offline import run_offline
from stage_cell.scenario import load_scenario

RELATIVE_TO_OFFLINE = 1e-12
REPRESENTATIVE = ("master_slave_ver4_disturbed", "aflv_vsptc", "nano2_ptc_decoupling", "graph_two_plants",
                  "graph_step_ty4")
#: The long ones run their first second here (every node, port and period is in it; one process per node
#: runs them at a third of real time): the whole runs are in test_cell_equivalence.py, in the default layout.
SHORTENED_S = {"aflv_vsptc": 1.0, "nano2_ptc_decoupling": 1.0}


def _run_layouts(repo: Path, scenario: str, out: Path) -> dict[str, dict]:
    """``stagecell run scenario`` in every layout: the two composed ones at once (each on a domain of its own,
    about one core each), then per-node, whose processes want both cores."""
    from conftest import isolated_ros_env

    def start(layout: str) -> subprocess.Popen:
        return subprocess.Popen(
            [str(repo / ".venv/bin/stagecell"), "run", scenario, "--engine", "ros", "--json", "--layout", layout,
             "--out", str(out / layout)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            env=isolated_ros_env(), cwd=repo)

    def finish(layout: str, proc: subprocess.Popen) -> dict:
        stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode == 0, f"stagecell run {scenario} --layout {layout} failed:\n{stderr[-4000:]}"
        return json.loads(stdout)

    composed = {layout: start(layout) for layout in LAYOUTS if layout != "per-node"}
    summaries = {layout: finish(layout, proc) for layout, proc in composed.items()}
    summaries["per-node"] = finish("per-node", start("per-node"))
    return {layout: summaries[layout] for layout in LAYOUTS}


@pytest.mark.parametrize("scenario", REPRESENTATIVE)
def test_every_layout_records_the_same_samples_bit_for_bit(repo: Path, tmp_path: Path, scenario: str) -> None:
    target = scenario
    if scenario in SHORTENED_S:
        data = yaml.safe_load((repo / "config" / "scenarios" / f"{scenario}.yaml").read_text())
        data["duration_s"] = SHORTENED_S[scenario]
        target = str(tmp_path / f"{scenario}_short.yaml")
        Path(target).write_text(yaml.safe_dump(data, sort_keys=False))
    cell = load_scenario(target)
    offline = run_offline(cell).topics
    total = cell.duration_ticks
    first: dict = {}
    for layout, summary in _run_layouts(repo, target, tmp_path).items():
        run_dir = Path(summary["bag"]).parent
        series = read_series(Path(summary["bag"]))
        assert sorted(series) == sorted(offline), layout
        for topic, want in offline.items():
            got = series[topic]
            assert not got.problems, f"{layout} {topic}: {got.problems}"
            keep = got.ticks < total
            np.testing.assert_array_equal(got.ticks[keep], want.ticks, err_msg=f"{layout} {topic}")
            data = got.data[keep]
            if topic not in first:
                first[topic] = data
                bad = np.abs(data - want.data) > RELATIVE_TO_OFFLINE * np.abs(want.data) + 1e-300
                assert not bad.any(), f"{layout} {topic}: {int(bad.sum())} samples differ from the offline engine's"
            else:
                assert np.array_equal(data, first[topic]), (
                    f"{layout} {topic}: not the {LAYOUTS[0]} layout's samples "
                    f"(largest difference {np.max(np.abs(data - first[topic])):.3e})")
        # every node keeps its own parameter file and log whatever process hosts it
        nodes = {p.stem for p in (run_dir / "params").glob("*.yaml")}
        assert len(nodes) == len(cell.blocks) + len(cell.plants) + 1, (layout, sorted(nodes))
        assert {p.stem for p in (run_dir / "logs").glob("*.log")} >= nodes, layout
        hosts = {p.stem: yaml.safe_load(p.read_text()) for p in (run_dir / "hosts").glob("*.yaml")}
        if layout == "per-node":
            assert hosts == {}
        else:
            expected = 1 if layout == "single" else len(cell.plants)
            assert len(hosts) == expected, (layout, sorted(hosts))
            hosted = [n["label"] for h in hosts.values() for n in h["nodes"]]
            assert sorted(hosted) == sorted(nodes - {"bag_recorder"}), (layout, hosted)
            # a composed process steps each plant before the blocks that answer it
            for host in hosts.values():
                labels = [n["label"] for n in host["nodes"]]
                assert labels[0].endswith("plant_simulator"), labels


_GRAPH_PROBE = """
import sys, time, rclpy
rclpy.init()
node = rclpy.create_node("test_layout_probe")
want_nodes, want_topics = set(sys.argv[1].split(",")), set(sys.argv[2].split(","))
deadline = time.monotonic() + 30
seen, topics = set(), set()
while time.monotonic() < deadline:  # nodes and their endpoints are discovered separately: wait for both
    seen = {f"{ns.rstrip('/')}/{name}" for name, ns in node.get_node_names_and_namespaces()}
    topics = {name for name, _ in node.get_topic_names_and_types()}
    if want_nodes <= seen and want_topics <= topics:
        break
    time.sleep(0.2)
print(sorted(seen))
print(sorted(topics))
sys.exit(0 if want_nodes <= seen and want_topics <= topics else 1)
"""


@pytest.mark.parametrize("layout", ["single", "per-plant"])
def test_composed_nodes_are_separate_ros_nodes_and_take_moves(
    repo: Path, python: str, ros_env: dict[str, str], tmp_path: Path, layout: str,
) -> None:
    """In a composed process every node is its own ROS 2 node (the graph lists each by name and namespace)
    and a move over the service, the action and the topic reaches the trajectory generator."""
    out = tmp_path / "launch"
    out.mkdir()
    with open(out / "stdout", "wb") as stdout, open(out / "stderr", "wb") as stderr:
        launch = subprocess.Popen(
            [str(repo / ".venv/bin/stagecell"), "launch", "graph_two_plants", "--interactive", "--layout", layout,
             "--out", str(out / "runs")], cwd=repo, env=ros_env, stdin=subprocess.DEVNULL, stdout=stdout,
            stderr=stderr, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        while "all nodes ready" not in (out / "stdout").read_text():
            assert launch.poll() is None, (out / "stderr").read_text()
            assert time.monotonic() < deadline, (out / "stdout").read_text()
            time.sleep(0.1)
        wanted = [f"/{plant}/{node}" for plant in ("step", "gantry")
                  for node in ("plant_simulator", "trajectory_generator", "ptc_feedforward", "feedback")]
        probe = subprocess.run([python, "-c", _GRAPH_PROBE, ",".join(wanted), "/gantry/truth,/step/measurement"],
                               capture_output=True, text=True, env=ros_env, timeout=60)
        assert probe.returncode == 0, probe.stdout + probe.stderr
        stagecell = str(repo / ".venv/bin/stagecell")
        for via in ("service", "action", "topic"):
            move = subprocess.run(
                [stagecell, "move", "P_x=0.001", "--duration", "0.05", "--via", via, "--generator",
                 "/step/trajectory_generator", "--json"], capture_output=True, text=True, env=ros_env, timeout=90,
                cwd=repo)
            assert move.returncode == 0, (via, move.stdout, move.stderr)
            if via != "topic":
                assert json.loads(move.stdout.splitlines()[-1])["accepted"], (via, move.stdout)
    finally:
        if launch.poll() is None:
            launch.send_signal(2)
        rc = launch.wait(timeout=60)
    assert rc == 0, (out / "stderr").read_text()
    run_dir = next((out / "runs").iterdir())
    # the bag is closed and readable, and its move log holds the three moves, one per way of sending
    assert (run_dir / "bag" / "metadata.yaml").is_file()
    moves = [m for m in read_moves(run_dir / "bag") if m.topic.startswith("/step/")]
    assert sorted(m.source for m in moves) == ["action", "service", "topic"], moves
