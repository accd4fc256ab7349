"""The start-up figures of ``stagecell bench --engine ros --layout all``: each process's CPU, and the bound."""

from __future__ import annotations

import os
import time

import pytest

from stage_cell.cli.ros import startup_bound
from stage_cell.launch.process_group import process_cpu_seconds


def _figures(startup_s: float, cpu: dict[str, float]) -> dict:
    return {"startup_s": startup_s, "startup_cpu_s": cpu}


def test_a_process_cpu_time_is_read_from_proc_and_a_missing_process_is_none() -> None:
    deadline = time.process_time() + 0.1
    while time.process_time() < deadline:  # some CPU of our own to read back
        pass
    used, own = process_cpu_seconds(os.getpid()), time.process_time()
    assert used is not None and abs(used - own) < 0.05  # /proc counts in clock ticks (10 ms)
    assert process_cpu_seconds(2**22 + 12345) is None  # above pid_max: no such process


def test_the_bound_is_the_cpus_over_per_nodes_processes_and_the_measured_ratios_are_per_layout() -> None:
    per_node = _figures(0.8, {"bag_recorder": 0.33, "plant_simulator": 0.39, "feedback": 0.26,
                              "trajectory_generator": 0.28, "ptc_feedforward": 0.38})
    figures = {"single": _figures(0.4, {"cell": 0.4, "bag_recorder": 0.33}), "per-node": per_node}
    bound = startup_bound(figures, cpus=2)
    assert bound["per_node_processes"] == 5 and bound["ratio_floor"] == pytest.approx(0.4)
    assert bound["per_node_cpu_s"] == pytest.approx(1.64)
    assert bound["per_node_busy"] == pytest.approx(1.64 / (2 * 0.8))
    assert bound["measured"] == {"single": pytest.approx(0.5)}
    # more CPUs than processes: no bound below 1; without per-node, nothing to compare with
    assert startup_bound(figures, cpus=8)["ratio_floor"] == 1.0
    assert startup_bound({"single": figures["single"]}, cpus=2) is None
