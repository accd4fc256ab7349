"""``stagecell demo`` and ``stagecell bench --engine ros`` through real node processes.

The demo is `make demo`'s job: both gantry scans through the cell and one
comparison report. The bench test checks that the command measures what it
says (both ping-pong styles, the cell's steps, a ratio computed from them); its
speed figures are printed by the command, not asserted here (shared machine).
A command's stdout is its output alone, whatever the DDS middleware of its rclpy node logs.
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

from stage_cell.bag import read_run_metadata


def test_demo_compares_conventional_and_multirate_through_the_cell(
    repo: Path, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """Two recorded ROS runs, a metric table, a report; multirate PTC settles at least twice as fast."""
    proc = subprocess.run(
        [str(repo / ".venv/bin/stagecell"), "demo", "--out", str(tmp_path)],
        capture_output=True, text=True, env=ros_env, timeout=300, cwd=repo,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    out = proc.stdout
    assert "gantry_conventional:" in out and "gantry_multirate_vsptc:" in out
    match = re.search(r"conventional ([0-9.]+) s, multirate PTC ([0-9.]+) s", out)
    assert match, out
    conventional, multirate = float(match[1]), float(match[2])
    assert conventional >= 2 * multirate
    report = Path(re.search(r"^report: (.+)$", out, re.MULTILINE)[1])
    assert report.is_file() and report.parent.parent == tmp_path
    html = report.read_text()
    assert "gantry_conventional" in html and "gantry_multirate_vsptc" in html and "data:image/png;base64," in html
    bags = sorted(report.parent.glob("*/bag"))
    assert [read_run_metadata(b)["scenario"] for b in bags] == ["gantry_conventional", "gantry_multirate_vsptc"]
    assert all(read_run_metadata(b)["engine"] == "ros" for b in bags)


def test_bench_ros_table_of_listed_scenarios_and_an_unknown_name_is_refused(
    repo: Path, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """``--scenario A,B``: the table of docs/ros_cell.md for those scenarios (one row each, its real-time factor
    through ROS beside the offline block path's); a name that is not shipped: exit 2 naming it, nothing run."""
    command = [str(repo / ".venv/bin/stagecell"), "bench", "--engine", "ros", "--layout", "single", "--out",
               str(tmp_path)]
    bad = subprocess.run([*command, "--scenario", "xthy_conventional_1,no_such_cell"], capture_output=True,
                         text=True, env=ros_env, timeout=120, cwd=repo)
    assert bad.returncode == 2 and "no shipped scenario ['no_such_cell']" in bad.stderr, bad.stderr
    assert not list(tmp_path.iterdir())
    proc = subprocess.run([*command, "--scenario", "xthy_conventional_1,xthy_mimo_ptc_22"], capture_output=True,
                          text=True, env=ros_env, timeout=300, cwd=repo)
    assert proc.returncode == 0, proc.stderr[-4000:]
    rows = [line.split(" | ") for line in proc.stdout.splitlines() if line.startswith("| xthy_")]
    assert [row[0] for row in rows] == ["| xthy_conventional_1", "| xthy_mimo_ptc_22"], proc.stdout
    for row in rows:
        assert float(row[1]) == 0.04 and float(row[2]) > 0 and float(row[3]) > 0, row  # sim s, ROS, offline
        assert row[4].startswith("single: "), row


def test_bench_ros_measures_floor_cell_and_ratio_per_layout(repo: Path, ros_env: dict[str, str],
                                                            tmp_path: Path) -> None:
    """--layout all: every layout against its own floor (two processes for per-node, two nodes of one process
    and one thread for a composed layout), the fastest of each kind; the ratios cell / floor and to per-node,
    and per-node's to the lean round trip placed as the cell places its pair."""
    from stage_cell.engine.layouts import DEFAULT_LAYOUT, LAYOUTS

    proc = subprocess.run(
        [str(repo / ".venv/bin/stagecell"), "bench", "--engine", "ros", "--json", "--round-trips", "400",
         "--layout", "all", "--out", str(tmp_path)],
        capture_output=True, text=True, env=ros_env, timeout=300, cwd=repo,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    result = json.loads(proc.stdout)
    trips = result["round_trips_s"]
    assert {"executor/any_cpu", "lean/any_cpu", "composed/one_thread"} <= set(trips)
    assert all(0 < t < 0.1 for t in trips.values())
    between = {m: t for m, t in trips.items() if m != "composed/one_thread"}
    assert 0 <= result["composed_missed_takes"] <= 800
    assert set(result["layouts"]) == set(LAYOUTS)
    for layout, figures in result["layouts"].items():
        if layout == "per-node":
            assert figures["floor_s"] == min(between.values())
            assert figures["floor_mode"] == min(between, key=between.get)
            # one plant per node runs unpinned (engine.ros.cpu_sets): placed as the cell, its pair runs anywhere
            assert (figures["placed_floor_mode"], figures["placed_floor_s"]) == ("lean/any_cpu",
                                                                                 trips["lean/any_cpu"])
            assert figures["ratio_to_placed_floor"] == figures["cell_wall_per_step_s"] / figures["placed_floor_s"]
        else:
            assert (figures["floor_mode"], figures["floor_s"]) == ("composed/one_thread", trips["composed/one_thread"])
        assert figures["steps"] == 5399  # 5400 T_y steps of the scan; the loop time starts with the first input
        assert figures["ratio"] == figures["cell_wall_per_step_s"] / figures["floor_s"]
        assert figures["real_time_factor"] == figures["sim_seconds"] / figures["loop_wall_seconds"]
        assert figures["startup_s"] > 0 and figures["shutdown_s"] > 0
        assert Path(figures["bag"]).is_dir()
    first = result["layouts"][LAYOUTS[0]]
    assert LAYOUTS[0] == DEFAULT_LAYOUT and result["ratio"] == first["ratio"]  # the top level: the default's
    assert result["command_startup_s"] >= first["startup_s"]
    for layout, versus in result["versus_per_node"].items():
        figures, base = result["layouts"][layout], result["layouts"]["per-node"]
        assert versus["wall_per_step"] == figures["cell_wall_per_step_s"] / base["cell_wall_per_step_s"]
        assert versus["startup"] == figures["startup_s"] / base["startup_s"]
    # the start-up CPU of every process of the cell (the recorder has its own in every layout), and the bound
    processes = {layout: set(f["startup_cpu_s"]) for layout, f in result["layouts"].items()}
    assert processes["per-node"] == {"bag_recorder", "plant_simulator", "feedback", "trajectory_generator",
                                     "ptc_feedforward"}
    assert processes["single"] == {"bag_recorder", "cell"} and processes["per-plant"] == {"bag_recorder", "cell_stage"}
    assert all(0 < c < 60 for f in result["layouts"].values() for c in f["startup_cpu_s"].values())
    bound = result["startup_bound"]
    assert bound["per_node_processes"] == 5 and bound["ratio_floor"] == min(1.0, bound["cpus"] / 5)
    assert bound["per_node_cpu_s"] == sum(result["layouts"]["per-node"]["startup_cpu_s"].values())
    assert bound["measured"] == {layout: v["startup"] for layout, v in result["versus_per_node"].items()}


def test_a_json_summary_on_stdout_stays_parseable_when_dds_logs_to_stdout(
    repo: Path, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    """Fast DDS writes its log lines to fd 1 (an unreadable profiles file: ``[XMLPARSER Error]``, as deterministic
    as the shared-memory port errors of a crowded machine are not): ``stagecell run --engine ros --json``, whose
    own rclpy node starts the cell, keeps stdout for the summary, and those lines go to stderr."""
    profiles = tmp_path / "unreadable.xml"
    profiles.write_text("<not xml")
    env = {**ros_env, "FASTRTPS_DEFAULT_PROFILES_FILE": str(profiles)}
    proc = subprocess.run(
        [str(repo / ".venv/bin/stagecell"), "run", "xthy_mimo_ptc_22", "--engine", "ros", "--json",
         "--out", str(tmp_path / "runs")],
        capture_output=True, text=True, env=env, timeout=120, cwd=repo,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "XMLPARSER" in proc.stderr, "Fast DDS logged nothing: the test proves nothing"
    assert "XMLPARSER" not in proc.stdout
    summary = json.loads(proc.stdout)
    assert Path(summary["bag"]).is_dir()
