"""A sweep through ROS: two cells at once, each worker's on its own ROS_DOMAIN_ID, each equal to its offline run."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from stage_cell.sweep.runner import run_point, run_sweep, task_of
from stage_cell.sweep.spec import load_sweep


def test_a_ros_sweep_runs_two_cells_at_once_on_their_own_domains(ros_env: dict[str, str], tmp_path: Path) -> None:
    path = tmp_path / "two_points.yaml"
    path.write_text(yaml.safe_dump({
        "run": "xthy_mimo_ptc_22",
        "axes": [{"key": "trajectory.end", "name": "end_m", "values": [1.0e-4, 5.0e-5]}],
        "figures": {"x_max_error": "metrics.x_m.max_error", "x_rms_error": "metrics.x_m.rms_error",
                    "theta_y_max_error": "metrics.theta_y.max_error", "engine": "engine"},
    }))
    spec = load_sweep(str(path))
    run = run_sweep(spec, tmp_path / "out", workers=2, engine="ros", ros_domain_base=int(ros_env["ROS_DOMAIN_ID"]),
                    timeout_s=240.0)
    records = [run.records[p.key] for p in run.points]
    assert [r["status"] for r in records] == ["ok", "ok"], [r.get("reason") for r in records]
    assert run.workers == 2 and len({r["worker"] for r in records}) == 2
    assert len({r["ros_domain_id"] for r in records}) == 2
    assert max(r["started"] for r in records) < min(r["finished"] for r in records)  # the two cells overlapped
    for point, record in zip(run.points, records, strict=True):
        assert record["figures"]["engine"] == "ros"
        offline = run_point(task_of(point, spec, "offline", 60.0, 0))["figures"]
        for name in ("x_max_error", "x_rms_error", "theta_y_max_error"):
            assert record["figures"][name] == pytest.approx(offline[name], rel=1e-9, abs=1e-300), name
