"""Sweeps on Dask (``stagecell sweep``): spec checks, points, a LocalCluster equal to one-by-one runs, resume.

The ROS sweep (two cells at once on different domains) is test/ros/test_sweep_ros.py.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from stage_cell.config import ConfigError
from stage_cell.sweep.points import lookup, materialize, point_key, points, resolved_document
from stage_cell.sweep.report import columns, summary, write_table
from stage_cell.sweep.runner import run_point, run_sweep, task_of, worker_domain
from stage_cell.sweep.spec import load_sweep

ROOT = Path(__file__).resolve().parents[2]


def _spec(tmp_path: Path, **data: object) -> Path:
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


SMALL = {
    "run": ["gantry_multirate_vsptc", "gantry_conventional"],
    "axes": [{"key": "feedback.kp_pos", "values": [12.0, 18.0]},
             {"key": "plant.truth.parameters.m_kg", "name": "m_kg", "values": [39.0, 41.0]}],
    "figures": {"max_error_m": "metrics.X2.max_error", "settling_time_s": "metrics.X2.settling_time"},
}


def test_spec_checks_name_the_file_and_key(tmp_path: Path) -> None:
    cases = [
        ({"run": "no_such_scenario"}, r"run: no scenario named 'no_such_scenario'"),
        ({"axes": [{"key": "feedback.kp_pos", "values": []}]}, r"axes\[0\]\.values: expected a non-empty list"),
        ({"axes": [{"key": "feedback.kp_pos", "linspace": [1.0, 2.0, 0]}]}, r"axes\[0\]\.linspace: the axis is empty"),
        ({"axes": [{"key": "feedback.kp_pos", "distribution": "uniform", "low": 2.0, "high": 1.0}], "samples": 3},
         r"axes\[0\]\.high: needs low < high"),
        ({"axes": [{"key": "feedback.kp_pos", "distribution": "cauchy", "low": 1.0, "high": 2.0}], "samples": 3},
         r"axes\[0\]\.distribution"),
        ({"axes": [{"key": "feedback.kp_pos", "distribution": "uniform", "low": 1.0, "high": 2.0}]},
         r"samples: Monte Carlo axes need samples >= 1"),
        ({"figures": {}}, r"figures: name at least one figure"),
        ({"stability": ["stable"]}, r"stability: \['stable'\] are not figures"),
        ({"marks": [{"label": "a", "values": {"kp_pos": 12.0}}]}, r"marks\[0\]\.values: a mark gives one value"),
        ({"marks": [{"label": "a", "values": {"kp_pos": 13.0, "m_kg": 39.0}}]},
         r"marks\[0\]\.values\.kp_pos: 13\.0 is not on the grid"),
    ]
    for change, message in cases:
        with pytest.raises(ConfigError, match=message):
            load_sweep(str(_spec(tmp_path, **{**SMALL, **change})))
    # an unknown key path is rejected when the points are made, before anything runs
    spec = load_sweep(str(_spec(tmp_path, **{**SMALL, "axes": [{"key": "feedbak.kp_pos", "values": [1.0]}]})))
    with pytest.raises(ConfigError, match=r"axes\[0\]\.key: feedbak\.kp_pos: the document has no 'feedbak'"):
        points(spec)
    spec = load_sweep(str(_spec(tmp_path, **{**SMALL, "axes": [
        {"key": "plant.truth.parameters.m_kg", "distribution": "uniform", "low": 0.9, "high": 1.1,
         "relative_to": "plant.nominal.no_such_mass"}], "samples": 2})))
    with pytest.raises(ConfigError, match=r"axes\[0\]\.relative_to: .*has no 'no_such_mass'"):
        points(spec)


def test_a_leaf_the_loader_does_not_know_and_a_missing_figure_stop_the_sweep_before_the_cluster(
    tmp_path: Path,
) -> None:
    spec = load_sweep(str(_spec(tmp_path, **{**SMALL, "axes": [{"key": "feedback.kp_pos_typo", "values": [1.0]}]})))
    with pytest.raises(ConfigError, match=r"does not load: .*feedback\.kp_pos_typo"):
        run_sweep(spec, tmp_path / "out", workers=1)
    spec = load_sweep(str(_spec(tmp_path, **{**SMALL, "figures": {"x": "metrics.P_x.max_error"}})))
    with pytest.raises(ConfigError, match=r"figures: metrics\.P_x\.max_error: metrics has no 'P_x'"):
        run_sweep(spec, tmp_path / "out", workers=1)


def test_points_are_resolved_documents_keyed_by_their_hash(tmp_path: Path) -> None:
    spec = load_sweep(str(_spec(tmp_path, **SMALL)))
    every = points(spec)
    assert len(every) == 8 and len({p.key for p in every}) == 8
    first = every[0]
    assert first.values == {"kp_pos": 12.0, "m_kg": 39.0}
    # the plant file travels inlined, with the axis value written into it
    assert lookup(first.document, "plant.truth.parameters.m_kg") == 39.0
    assert lookup(first.document, "plant")["model"] == "two_inertia_stage"
    assert point_key(first.document) == first.key
    assert points(spec)[0].key == first.key  # the same documents, the same key
    # written back to files, the scenario loads from them alone
    from stage_cell.scenario import load_scenario

    path = materialize(first.document, "scenarios", first.base, tmp_path / "point")
    scenario = load_scenario(str(path))
    assert scenario.name == "gantry_multirate_vsptc"
    assert scenario.plant.truth_spec is not None and scenario.plant.truth.system is not None
    assert resolved_document("scenarios", "gantry_multirate_vsptc")["plant"]["$ref"] == "plants/gantry_stage"


def test_monte_carlo_draws_are_seeded_joint_and_the_same_for_every_base(tmp_path: Path) -> None:
    spec = load_sweep(str(ROOT / "config" / "sweeps" / "gantry_monte_carlo.yaml"))
    every = points(spec)
    assert len(every) == 400
    first, second = every[:200], every[200:]
    assert [p.values for p in first] == [p.values for p in second]
    truth = 27423.0  # the plant file's truth k_theta: the draws are within +-10 % of it
    ks = [p.values["k_theta_N_m_per_rad"] for p in first]
    assert min(ks) >= 0.9 * truth and max(ks) <= 1.1 * truth and len(set(ks)) == 200
    assert [p.values for p in points(spec)] == [p.values for p in every]  # seeded


def test_src_robustness_grid_holds_the_points_of_table_8_2() -> None:
    spec = load_sweep("src_robustness")
    values = [(p.values["k_theta_scale"], p.values["J_scale"]) for p in points(spec)]
    assert len(values) >= 144 and len({v[0] for v in values}) >= 12 and len({v[1] for v in values}) >= 12
    assert (0.5, 1.0) in values and (1.0, 5.0) in values
    marked = {m.label: (m.values["k_theta_scale"], m.values["J_scale"]) for m in spec.marks}
    assert marked["Table 8.2: k x 0.5"] == (0.5, 1.0) and marked["Table 8.2: J x 5"] == (1.0, 5.0)


def test_table_8_2_points_of_the_src_map(tmp_path: Path) -> None:
    """000 Table 8.2 through the sweep (predicted, not fitted): at k x 0.5 and at J x 5 SISO is unstable.

    The SIMO loop keeps 17.8 dB / 35.7 deg there.
    """
    spec = load_sweep("src_robustness")
    k_axis, j_axis = spec.grid
    spec = dataclasses.replace(spec, grid=(dataclasses.replace(k_axis, values=(0.5, 1.0)),
                                           dataclasses.replace(j_axis, values=(1.0, 5.0))))
    run = run_sweep(spec, tmp_path / "out", workers=1)
    got = {(p.values["k_theta_scale"], p.values["J_scale"]): run.records[p.key]["figures"] for p in run.points}
    for point in [(0.5, 1.0), (1.0, 5.0)]:
        figures = got[point]
        assert figures["siso_stable"] is False, point
        assert figures["simo_stable"] is True, point
        assert figures["simo_gain_margin_db"] == pytest.approx(17.8, abs=0.05), point
        assert figures["simo_phase_margin_deg"] == pytest.approx(35.7, abs=0.05), point
    assert got[(1.0, 1.0)]["siso_stable"] is True and got[(1.0, 1.0)]["simo_stable"] is True


def test_a_local_cluster_gives_the_results_of_the_points_run_one_by_one_and_resume_reruns_nothing(
    tmp_path: Path,
) -> None:
    spec = load_sweep(str(_spec(tmp_path, **SMALL)))
    out = tmp_path / "out"
    run = run_sweep(spec, out, workers=2)
    assert run.workers == 2 and len(run.ran) == 8 and not run.failures
    one_by_one = {p.key: run_point(task_of(p, spec, "offline", 60.0, 0)) for p in points(spec)}
    for key, record in run.records.items():
        assert record["figures"] == one_by_one[key]["figures"], key
    assert len({r["worker"] for r in run.records.values()}) >= 2 or len(run.records) < 3
    table = pq.read_table(write_table(run, out / "results.parquet")).to_pydict()
    assert table["kp_pos"] == [12.0, 12.0, 18.0, 18.0] * 2 and table["status"] == ["ok"] * 8
    assert table["max_error_m"] == [one_by_one[k]["figures"]["max_error_m"] for k in table["key"]]
    again = run_sweep(spec, out, workers=2, resume=True)
    assert again.ran == [] and summary(again)["skipped"] == 8
    assert {k: r["figures"] for k, r in again.records.items()} == {k: r["figures"] for k, r in run.records.items()}


def test_a_failing_point_is_recorded_and_the_sweep_goes_on(tmp_path: Path) -> None:
    spec = load_sweep(str(_spec(tmp_path, **{**SMALL, "run": "gantry_multirate_vsptc", "axes": [
        {"key": "feedback.kp_pos", "values": [18.0, -1.0, 1.0e9]}]})))
    run = run_sweep(spec, tmp_path / "out", workers=1)
    statuses = [run.records[p.key]["status"] for p in run.points]
    assert statuses[0] == "ok"
    assert statuses[1] == "rejected" and "kp_pos" in run.records[run.points[1].key]["reason"]
    assert statuses[2] in ("unstable", "failed"), run.records[run.points[2].key]
    assert run.records[run.points[2].key]["reason"]
    table = columns(run)
    assert table["max_error_m"][1] is None and table["status"] == statuses


def test_worker_domains_differ_and_stay_in_range() -> None:
    assert worker_domain(0, 0) != worker_domain(0, 1)
    assert all(1 <= worker_domain(b, w) <= 101 for b in (0, 42, 100) for w in (0, 1, "tcp://10.0.0.5:4000"))


def test_the_command_writes_table_plots_and_report_and_a_running_scheduler_can_be_named(tmp_path: Path) -> None:
    import json
    import subprocess

    from distributed import LocalCluster

    spec_file = _spec(tmp_path, **{**SMALL, "run": "gantry_multirate_vsptc", "axes": [
        {"key": "feedback.kp_pos", "values": [12.0, 18.0]}, {"key": "feedback.kv", "values": [800.0, 1000.0]}],
        "marks": [{"label": "the shipped gains", "values": {"kp_pos": 18.0, "kv": 1000.0}}]})
    out = tmp_path / "out"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        proc = subprocess.run(
            [str(ROOT / ".venv/bin/stagecell"), "sweep", str(spec_file), "--scheduler", cluster.scheduler_address,
             "--out", str(out), "--json"], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    info = json.loads(proc.stdout)
    assert info["total"] == 4 and info["ran"] == 4 and info["failures"] == 0 and info["workers"] == 2
    assert info["points_per_second"] > 0 and info["wall_seconds"] > 0
    assert [(p["kp_pos"], p["kv"]) for p in info["points"]] == [(12.0, 800.0), (12.0, 1000.0), (18.0, 800.0),
                                                                (18.0, 1000.0)]
    names = sorted(Path(p).name for p in info["plots"])
    assert names == ["map_gantry_multirate_vsptc_max_error_m.png", "map_gantry_multirate_vsptc_settling_time_s.png"]
    html = (out / "report.html").read_text()
    assert html.count('src="data:image/png;base64,') == 2 and "Sweep sweep" in html
    # the marked point: in the summary with its figures, and in the report's table
    (mark,) = info["marks"]
    assert mark["label"] == "the shipped gains" and (mark["kp_pos"], mark["kv"]) == (18.0, 1000.0)
    assert mark["max_error_m"] == info["points"][3]["max_error_m"]
    assert "Marked points" in html and "the shipped gains" in html
    assert pq.read_table(out / "results.parquet").num_rows == 4
    # unknown spec: exit code 2 and the reason, nothing run
    bad = subprocess.run([str(ROOT / ".venv/bin/stagecell"), "sweep", "no_such_sweep"], capture_output=True,
                         text=True, timeout=60, cwd=ROOT)
    assert bad.returncode == 2 and "no sweep named 'no_such_sweep'" in bad.stderr
