"""The PMSM feedforward's robustness sweep (000 Sec. 6.4.4, Fig. 6.7): labelled axes, the ranking, its plot.

``config/sweeps/pmsm_ff_robustness.yaml`` scales each parameter the multirate speed feedforward is
designed on (K_e tied to K_t) by 0.5 .. 1.5, the plant and the feedback unchanged, and ranks the
parameters by their worst max speed error. What the text states and the cell predicts (not fitted):
K_t first, J second, R among the least sensitive. How L and B rank depends on the profile: the
cell's order (B before L on the chosen profile) is reported against the text's, not tuned to it.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from stage_cell.config import ConfigError
from stage_cell.sweep.points import lookup, point_key, points
from stage_cell.sweep.report import plot, summary, write_report, write_table
from stage_cell.sweep.runner import SweepRun, run_sweep
from stage_cell.sweep.spec import load_sweep

PARAMETERS = [["K_t_N_m_per_A", "K_e_V_s_per_rad"], ["J_kg_m2"], ["L_H"], ["B_N_m_s_per_rad"], ["R_ohm"]]
LABELS = ["K_t", "J", "L", "B", "R"]


def _spec(tmp_path: Path, **data: object) -> Path:
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> SweepRun:
    """The shipped spec on factors 0.5, 1.0, 1.5 (15 points, offline, one worker)."""
    spec = load_sweep("pmsm_ff_robustness")
    by, factor = spec.grid
    spec = dataclasses.replace(spec, grid=(by, dataclasses.replace(factor, values=(0.5, 1.0, 1.5))))
    return run_sweep(spec, tmp_path_factory.mktemp("pmsm_sweep") / "out", workers=1)


def test_the_spec_loads_with_a_labelled_axis_and_55_points() -> None:
    spec = load_sweep("pmsm_ff_robustness")
    by, factor = spec.grid
    assert by.name == "parameter" and by.labels == tuple(LABELS) and [list(v) for v in by.values] == PARAMETERS
    assert by.is_categorical and not factor.is_categorical
    assert factor.values[0] == 0.5 and factor.values[-1] == 1.5 and 1.0 in factor.values and len(factor.values) == 11
    assert spec.ranking is not None and spec.ranking.by == "parameter"
    assert spec.ranking.figure == "max_speed_error_rad_per_s" and spec.ranking.text == tuple(LABELS)
    every = points(spec)
    assert len(every) == 55 and len({p.key for p in every}) == 55
    # a list-valued axis goes into the document whole, and the key hashes it
    first = every[0]
    assert lookup(first.document, "blocks.feedforward.design_model") == {
        "parameters": ["K_t_N_m_per_A", "K_e_V_s_per_rad"], "factor": 0.5}
    assert point_key(first.document) == first.key and points(spec)[0].key == first.key


def test_labels_and_ranking_errors_name_the_file_and_key(tmp_path: Path) -> None:
    base = {"run": "pmsm_speed_ptc",
            "fixed": {"blocks.feedforward.design_model": {"parameters": ["J_kg_m2"], "factor": 1.0}},
            "axes": [{"key": "blocks.feedforward.design_model.parameters", "name": "parameter",
                      "values": PARAMETERS, "labels": LABELS},
                     {"key": "blocks.feedforward.design_model.factor", "name": "factor", "values": [0.5, 1.5]}],
            "figures": {"max_error": "metrics.omega_rad_per_s.max_error"},
            "ranking": {"by": "parameter", "figure": "max_error", "text": LABELS}}
    axis = base["axes"][0]
    cases = [
        ({"axes": [{**axis, "labels": LABELS[:4]}, base["axes"][1]]},
         r"sweep\.yaml: axes\[0\]\.labels: 4 labels for 5 values"),
        ({"axes": [{**axis, "labels": ["K_t", "J", "L", "B", "B"]}, base["axes"][1]]},
         r"axes\[0\]\.labels: labels must be distinct; repeated: \['B'\]"),
        ({"axes": [{**axis, "labels": ["K_t", "J", "L", "B", 5]}, base["axes"][1]]},
         r"axes\[0\]\.labels: expected a list of non-empty strings"),
        ({"ranking": {"by": "parameters", "figure": "max_error"}},
         r"sweep\.yaml: ranking\.by: 'parameters' is not a grid axis"),
        ({"ranking": {"by": "parameter", "figure": "rms_error"}}, r"ranking\.figure: 'rms_error' is not a figure"),
        ({"ranking": {"by": "parameter", "figure": "max_error", "text": ["K_t", "J", "L", "B"]}},
         r"ranking\.text: expected the categories of axis 'parameter'"),
        ({"ranking": {"by": "parameter", "figure": "max_error", "order": "max"}}, r"ranking\.order: unknown key"),
    ]
    for change, message in cases:
        with pytest.raises(ConfigError, match=message):
            load_sweep(str(_spec(tmp_path, **{**base, **change})))
    spec = load_sweep(str(_spec(tmp_path, **base)))  # the base itself is fine, and a mark may name a label
    assert spec.ranking.text == tuple(LABELS)
    marked = load_sweep(str(_spec(tmp_path, **base, marks=[{"label": "J low", "values": {"parameter": "J",
                                                                                         "factor": 0.5}}])))
    assert marked.marks[0].values == {"parameter": ["J_kg_m2"], "factor": 0.5}


def test_fig_6_7_ranking_k_t_then_j_and_r_among_the_least_sensitive(small_run: SweepRun) -> None:
    """000 Sec. 6.4.4: "the most sensitive parameter is the torque constant K_t ..., the load inertia J is second".

    Predicted by the cell, not fitted. The text's L third / B fourth is not what the chosen profile
    gives (B before L, measured): the summary says where it differs, the profile is not tuned to the text.
    """
    run = small_run
    assert not run.failures
    info = summary(run)
    ranking = info["ranking"]
    assert sorted(ranking) == sorted(LABELS)
    assert ranking[:2] == ["K_t", "J"], info["ranking_worst"]
    assert ranking.index("R") >= 3, info["ranking_worst"]
    worst = info["ranking_worst"]
    assert list(worst) == LABELS and worst["K_t"] > worst["J"] > max(worst["L"], worst["B"], worst["R"])
    assert info["text_ranking"] == LABELS and "ranking_why" in info
    # at factor 1.0 every category is the nominal design: the same error
    nominal = {p.values["parameter"][0]: run.records[p.key]["figures"]["max_speed_error_rad_per_s"]
               for p in run.points if p.values["factor"] == 1.0}
    assert len(nominal) == 5 and max(nominal.values()) - min(nominal.values()) < 1e-9 * max(nominal.values())
    # reported, not tuned: on the chosen profile B comes before L, and the summary says so
    differences = info["ranking_differences"]
    assert info["ranking_agrees_with_text"] is False
    assert {"B", "L"} <= {d.split(" ", 1)[0] for d in differences}, (differences, worst)
    assert "B is 3rd here, 4th in the text" in differences, (differences, worst)
    assert all(d.split(" ", 1)[0] not in ("K_t", "J") for d in differences)
    json.dumps(info)  # the summary is JSON as it is


def test_the_ranking_plot_the_table_and_the_report(small_run: SweepRun, tmp_path: Path) -> None:
    run = small_run
    paths = plot(run, tmp_path / "plots")
    assert sorted(p.name for p in paths) == ["lines_pmsm_speed_ptc_max_speed_error_rad_per_s.png",
                                             "lines_pmsm_speed_ptc_rms_speed_error_rad_per_s.png"]
    assert all(p.exists() and p.stat().st_size > 10_000 for p in paths)
    table = pq.read_table(write_table(run, tmp_path / "results.parquet"))
    assert str(table.schema.field("parameter").type) == "string" and str(table.schema.field("factor").type) == "double"
    columns = table.to_pydict()
    assert columns["parameter"] == [label for label in LABELS for _ in range(3)]
    assert columns["factor"] == [0.5, 1.0, 1.5] * 5
    html = write_report(run, tmp_path / "report.html", paths).read_text()
    assert "Ranking of parameter by max_speed_error_rad_per_s" in html and "place in the text" in html
    assert html.count('src="data:image/png;base64,') == 2
    assert "B is 3rd here, 4th in the text" in html


def test_list_values_without_labels_are_json_in_the_table_and_name_themselves(tmp_path: Path) -> None:
    """No run: records made up for the points of an unlabelled list-valued axis."""
    spec = load_sweep(str(_spec(tmp_path, **{
        "run": "pmsm_speed_ptc",
        "fixed": {"blocks.feedforward.design_model": {"parameters": ["J_kg_m2"], "factor": 1.0}},
        "axes": [{"key": "blocks.feedforward.design_model.parameters", "name": "parameter",
                  "values": [["J_kg_m2"], ["L_H", "R_ohm"]]},
                 {"key": "blocks.feedforward.design_model.factor", "name": "factor", "values": [0.5, 1.5]}],
        "figures": {"max_error": "metrics.omega_rad_per_s.max_error"},
        "ranking": {"by": "parameter", "figure": "max_error", "text": ['["L_H","R_ohm"]', '["J_kg_m2"]']}})))
    every = points(spec)
    made_up = {("J_kg_m2", 0.5): 3.0, ("J_kg_m2", 1.5): 2.0, ("L_H", 0.5): 1.0, ("L_H", 1.5): float("inf")}
    records = {p.key: {"key": p.key, "base": p.base, "status": "ok", "reason": "", "wall_s": 0.1,
                       "figures": {"max_error": made_up[(p.values["parameter"][0], p.values["factor"])]}}
               for p in every}
    run = SweepRun(spec, every, records)
    info = summary(run)
    assert info["ranking"] == ['["L_H","R_ohm"]', '["J_kg_m2"]']  # +inf is the worst
    assert info["ranking_agrees_with_text"] is True and info["ranking_differences"] == []
    table = pq.read_table(write_table(run, tmp_path / "results.parquet")).to_pydict()
    assert table["parameter"] == ['["J_kg_m2"]', '["J_kg_m2"]', '["L_H","R_ohm"]', '["L_H","R_ohm"]']
    assert [p.name for p in plot(run, tmp_path / "plots")] == ["lines_pmsm_speed_ptc_max_error.png"]
