"""Master-slave synchronization (000 Ch. 3) in the offline engine: the four constitutions of Fig. 3.1.

What 000 Sec. 3.6 states and these tests check (predictions of the method, nothing fitted):

- nominal plants: "perfect tracking is achieved in each control system except for real
  position FB": Ver. 2, 3 and 4 synchronize at the slave's frame instants to within 1e-12 of the
  stroke, Ver. 1 is at least 1000 times worse;
- a 0.01 N m input disturbance on the master: the proposed Ver. 4 has the smallest sync error,
  "because the states of Master considering dead-time is obtained as references for Slave faster";
- the observer error of Ver. 4 obeys eq. (3.13), whose eigenvalues are the chosen 100 Hz ones.

The sizes of the errors (6.0e-6 m for Ver. 1, 4.1e-7 m for Ver. 4 disturbed, ...) depend on the
stroke and times chosen for the missing Table 3.1 and are not asserted.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from stage_cell.analysis import sync_metrics
from stage_cell.config import ConfigError
from stage_cell.engine.offline import run_offline
from stage_cell.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
STROKE_M = 0.1  # the move of every master_slave_* scenario


def _sync(name: str, **changes: object) -> dict:
    scenario = load_scenario(name)
    return sync_metrics(run_offline(scenario).run_data(scenario))


def test_nominal_pairs_synchronize_perfectly_except_real_position_fb() -> None:
    sync = {v: _sync(f"master_slave_ver{v}") for v in (1, 2, 3, 4)}
    for v in (2, 3, 4):
        assert sync[v]["max_error_at_frames"] <= 1e-12 * STROKE_M, (v, sync[v])
    worst_perfect = max(sync[v]["max_error_at_frames"] for v in (2, 3, 4))
    assert sync[1]["max_error_at_frames"] >= 1000 * max(worst_perfect, 1e-12 * STROKE_M), sync[1]


def test_the_proposed_observer_synchronizes_best_under_a_master_disturbance() -> None:
    sync = {v: _sync(f"master_slave_ver{v}_disturbed") for v in (1, 2, 3, 4)}
    for key in ("max_error", "rms_error"):
        best = min(sync, key=lambda v: sync[v][key])
        assert best == 4, (key, {v: s[key] for v, s in sync.items()})
    # Sec. 3.3: Ver. 3 feeds the master's real position back, so it beats the independent PTC
    assert sync[3]["max_error"] < sync[2]["max_error"]


def test_the_friction_cases_keep_the_order_of_ver_3_and_4() -> None:
    """000 Sec. 3.7: the ball screw's friction is a plant variation no model has; Ver. 4 stays better."""
    ver3, ver4 = _sync("master_slave_ver3_friction"), _sync("master_slave_ver4_friction")
    assert ver4["max_error"] < ver3["max_error"] and ver4["rms_error"] < ver3["rms_error"]


def test_with_the_masters_friction_ver_4_is_best_and_ver_3_beats_ver_1_and_2() -> None:
    """000 Sec. 3.7, Fig. 3.7, with the master's friction: "Ver. 2 is large, Ver. 3 slightly better than Ver. 1,
    Ver. 4 best". What this model predicts (README, seed table): Ver. 4 best and Ver. 3 below Ver. 1 and Ver. 2,
    as printed. Not as printed: Ver. 3 is far (not slightly) below Ver. 1, and Ver. 1 is the largest. Its error
    is the lag of a feedback-only slave on the chosen move (Table 3.1 is missing: 100 mm in 0.4 s), which is
    there without the friction too (``master_slave_ver1``); Ver. 2's is the friction's alone (2.6e-11 m without
    it, against 6.5e-6 m with it)."""
    sync = {v: _sync(f"master_slave_ver{v}_friction") for v in (1, 2, 3, 4)}
    for key in ("max_error", "rms_error"):
        order = sorted(sync, key=lambda v: sync[v][key])
        assert order == [4, 3, 2, 1], (key, {v: s[key] for v, s in sync.items()})
    nominal = {v: _sync(f"master_slave_ver{v}") for v in (1, 2)}
    assert nominal[1]["max_error"] > 0.5 * sync[1]["max_error"]  # Ver. 1: mostly the lag, friction or not
    assert nominal[2]["max_error"] < 1e-4 * sync[2]["max_error"]  # Ver. 2: the friction's alone


def test_the_disturbance_and_friction_are_in_the_master_truth_only() -> None:
    scenario = load_scenario("master_slave_ver4_disturbed")
    master, slave = scenario.plants["master"].truth, scenario.plants["slave"].truth
    assert master.input_delay_ticks == 1 and slave.input_delay_ticks == 0  # eq. (3.26)
    assert [(d.tick, d.value) for d in master.disturbances] == [(250, 0.01)] and not slave.disturbances
    friction = load_scenario("master_slave_ver4_friction").plants["master"].truth
    assert friction.friction[0].value == 0.02 and dict(friction.quantization) == {"X": 1e-9}


def _observer_check(scenario_name: str) -> tuple[np.ndarray, np.ndarray, list[np.ndarray], np.ndarray]:
    """The Ver. 4 block fed the master's recorded measurement and commanded input, and the true internal state."""
    scenario = load_scenario(scenario_name)
    run = run_offline(scenario)
    master = run.plants["master"]
    block = scenario.build("sync")
    block.estimates = []  # keep every x_hat[k]
    measured = master.signals["measured"]
    commanded = master.signals["inputs"][:, 0]
    for k in range(len(commanded)):
        block.step(k, measured[k], commanded[k])
    # x_m[k] of 000 Fig. 3.2 is the state T_dim = 1 tick after k: the truth's state of tick k + 1
    states = master.signals["states"]
    applied = master.signals["applied_inputs"][:, 0]
    disturbance = applied - np.concatenate([[0.0], commanded[:-1]])  # what the truth adds to the delayed input
    truth = np.column_stack([states[1:], -disturbance[1:]])  # eq. (3.1): the plant sees u - d
    return block.observer.error_matrix(), truth, block.estimates[:-1], np.asarray(block.observer.H)


def test_the_observer_error_obeys_eq_3_13_with_the_chosen_eigenvalues() -> None:
    scenario = load_scenario("master_slave_ver4_disturbed")
    block = scenario.build("sync")
    observer = block.observer
    T_y = scenario.T_u
    # the closed form of eq. (3.13), rebuilt here from the block's A, H and c_d
    n_d = observer.n_d
    A = observer.A
    closed_form = np.linalg.matrix_power(A, n_d) - np.linalg.matrix_power(A, n_d - 1) @ np.outer(observer.H,
                                                                                                  observer.c_d)
    np.testing.assert_allclose(observer.error_matrix(), closed_form, rtol=0, atol=1e-15)
    assert n_d == 1 and A.shape == (3, 3)  # [X, V, d]: the step disturbance of eq. (3.2) is estimated too
    # multiple roots at 100 Hz (000 Sec. 3.6): the characteristic polynomial is (z - p)^3
    p = math.exp(-2 * math.pi * 100.0 * n_d * T_y)
    np.testing.assert_allclose(np.poly(closed_form), np.poly([p, p, p]), rtol=0, atol=1e-12)
    # and the estimate's error follows it step by step through the disturbance's transient
    M, truth, estimates, _ = _observer_check("master_slave_ver4_disturbed")
    errors = truth - np.array(estimates)
    onset = 250  # the step enters the internal state between ticks 248 and 249 (T_dim earlier)
    assert np.abs(errors[:onset - 2]).max() < 1e-12  # nominal until the step
    assert np.abs(errors[onset:onset + 5, 2]).max() > 1e-3  # the disturbance estimate has to catch up
    checked = 0
    for k in range(onset + 1, onset + 60):
        predicted = M @ errors[k - 1]
        np.testing.assert_allclose(errors[k], predicted, rtol=1e-6, atol=1e-13, err_msg=f"tick {k}")
        checked += 1
    assert checked == 59
    assert np.abs(errors[onset + 200:]).max() < 1e-12 * max(np.abs(errors).max(), 1.0) + 1e-13


def test_the_master_tracks_through_its_dead_time_because_u_o_leads() -> None:
    """``feedforward_lead_s = T_dim``: u_o goes out early; without the lead the master lags its target."""
    scenario = load_scenario("master_slave_ver2")
    led = run_offline(scenario).metrics()["master.X"].max_error_at_frames
    lagging = run_offline(scenario.with_block("master_pid", feedforward_lead_ticks=0)).metrics()["master.X"]
    assert led <= 1e-12 * STROKE_M
    assert lagging.max_error_at_frames > 1e4 * 1e-12 * STROKE_M


def _variant(tmp_path: Path, name: str, edit: object) -> Path:
    data = yaml.safe_load((REPO / "config" / "scenarios" / f"{name}.yaml").read_text())
    edit(data)
    path = tmp_path / f"{name}_variant.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_a_longer_prediction_reads_the_master_feedforward(tmp_path: Path) -> None:
    """T_dis = 1 ms makes the horizon n_s T_y + T_dis - T_dim = 2 T_y: eq. (3.19)'s u_om[k + 1] is read.

    Nominally the master's input is its (lead) feedforward, so the prediction made at tick k is the
    master's state at k + n_s + 1 exactly: the sample tagged k + 2 equals the truth of tick k + 3.
    """
    path = _variant(tmp_path, "master_slave_ver4", lambda d: d["blocks"]["sync"].update(
        slave_input_dead_time_s=0.001))
    scenario = load_scenario(str(path))
    block = scenario.build("sync")
    assert block.feedforward_ticks == 1 and block.prediction.B_dm.shape[1] == 3
    run = run_offline(scenario)
    stream = run.topics["/slave/sync_reference"]
    states = run.plants["master"].signals["states"]
    ticks = stream.ticks[1:-1]  # tick 0 is the rest sample
    np.testing.assert_allclose(stream.data[1:-1], states[ticks + 1], rtol=1e-9, atol=1e-12)


def test_the_synchronizer_stream_is_a_recorded_topic_with_the_slave_frame() -> None:
    scenario = load_scenario("master_slave_ver4")
    run = run_offline(scenario)
    stream = run.topics["/slave/sync_reference"]
    assert stream.channels == ("X.d0", "X.d1") and stream.period_ticks == 2
    np.testing.assert_array_equal(stream.ticks, np.arange(0, scenario.duration_ticks, 2))
    ver1 = run_offline(load_scenario("master_slave_ver1")).topics["/slave/sync_reference"]
    assert ver1.channels == ("X.d0",) and ver1.period_ticks == 1


BAD = {
    "period_not_t_u": (lambda d: d["blocks"]["sync"].update(T_y_s=0.002), "blocks.sync.T_y_s", "T_u = T_y"),
    "master_is_slave": (lambda d: d["blocks"]["sync"].update(master="slave"), "blocks.sync.master", "another"),
    "unknown_method": (lambda d: d["blocks"]["sync"].update(method="guess"), "blocks.sync.method", "not one of"),
    "ff_reads_measured": (lambda d: d["blocks"].update(sync={k: v for k, v in d["blocks"]["sync"].items() if k not in (
        "observer_pole_hz", "disturbance_model")} | {"method": "measured_position"}),
                          "blocks.slave_ptc.reference", "dead_time_observer"),
    "observer_key_on_measured": (lambda d: d["blocks"]["sync"].update(method="measured_position"),
                                 "blocks.sync.observer_pole_hz", "unknown key"),
    "nobody_reads": (lambda d: d["blocks"]["slave_ptc"].update(reference="trajectory", plant="slave"),
                     "blocks.sync.method", "no block reads"),
    "dead_time_key_in_additions": (
        lambda d: d["plants"].update(master={"plant": "master_ball_screw_stage",
                                             "truth_additions": {"input_dead_time_s": 0.002}}),
        "plants.master.truth_additions.input_dead_time_s", "plant file"),
    "friction_unknown_output": (
        lambda d: d["plants"].update(master={"plant": "master_ball_screw_stage", "truth_additions": {
            "coulomb_friction": [{"velocity_output": "W", "value": 0.1, "smoothing_velocity": 1e-4}]}}),
        "plants.master.truth_additions.coulomb_friction[0].velocity_output", "not one of"),
    "master_measured_slowly": (lambda d: d["blocks"]["master_pid"].update(T_y_s=0.002),
                               "blocks.sync", "every tick"),
    "lead_not_a_multiple": (lambda d: d["blocks"]["master_pid"].update(feedforward_lead_s=0.0015),
                            "blocks.master_pid.feedforward_lead_s", "multiple"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_master_slave_graph_names_the_key(tmp_path: Path, case: str) -> None:
    edit, key, words = BAD[case]
    path = _variant(tmp_path, "master_slave_ver4", edit)
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert info.value.key == key, info.value
    assert words in info.value.reason, info.value


def test_a_deviation_reference_needs_the_slave_feedforward(tmp_path: Path) -> None:
    path = _variant(tmp_path, "master_slave_ver3", lambda d: d["blocks"]["slave_pid"].pop("feedforward"))
    with pytest.raises(ConfigError, match="needs a feedforward") as info:
        load_scenario(str(path))
    assert info.value.key == "blocks.slave_pid.feedforward"


def test_the_pid_mass_defaults_to_the_rigid_body_model() -> None:
    """P_m = b_pm0 / (s^2 + a_pm1 s) is the mass 1/b_pm0 with viscosity a_pm1/b_pm0 (000 eq. (8.4))."""
    scenario = load_scenario("master_slave_ver4")
    spec = scenario.blocks["master_pid"].controller
    num, den = scenario.plants["master"].config.nominal.transfer_functions[("X", "tau_Nm")]
    assert spec.mass_kg == pytest.approx(1 / num[-1]) and spec.viscosity == pytest.approx(den[1] / num[-1])
    explicit = dataclasses.replace(spec, mass_kg=2 * spec.mass_kg)
    assert explicit != spec


def test_a_streamed_feedforward_takes_frame_boundaries_in_order() -> None:
    from stage_cell.blocks.feedforward import StreamedFeedforward

    scenario = load_scenario("master_slave_ver4")
    streamed = StreamedFeedforward(scenario.build("slave_ptc"), "X")
    streamed.add_sample(0, [0.0, 0.0])
    assert not streamed.ready
    with pytest.raises(ValueError, match="frame boundary"):
        streamed.add_sample(3, [0.0, 0.0])
    streamed.add_sample(2, [1e-6, 1e-3])
    first, rows = streamed.next_frame()
    assert first == 0 and rows.shape == (2, 3)  # u_o.i_A, nominal.X, nominal.V for ticks 0, 1
    with pytest.raises(ValueError, match="needs the samples"):
        streamed.next_frame()


def test_a_feedback_target_replaces_or_adds_to_the_nominal_output() -> None:
    """Ver. 1: the target is the reference (no feedforward, u_o = 0); Ver. 3: it is added to y_os."""
    ver1 = load_scenario("master_slave_ver1")
    block = ver1.build("slave_pid")
    assert not block.has_feedforward and block.has_target and not block.target_adds
    block.add_target(0, [[1e-6]])
    u = block.step(0, [0.0, 0.0])
    assert u[0][0] == pytest.approx(block.last_feedback[0]) and u[0][0] > 0  # pushes towards the master
    with pytest.raises(ValueError, match="no target sample of tick 1"):
        block.step(1, [0.0, 0.0])
    ver3 = load_scenario("master_slave_ver3")
    assert ver3.build("slave_pid").target_adds


def test_synchronizers_in_a_cycle_are_refused(tmp_path: Path) -> None:
    """A master that follows its own slave has no tick order: the scenario names the cycle."""
    def edit(d: dict) -> None:
        d["blocks"]["back"] = {"kind": "synchronizer", "plant": "master", "master": "slave", "T_y_s": 0.001,
                               "method": "measured_position"}
        d["blocks"]["master_pid"]["reference"] = "back"
        d["blocks"]["master_pid"].pop("feedforward_lead_s")

    path = _variant(tmp_path, "master_slave_ver4", edit)
    with pytest.raises(ConfigError, match="cycle") as info:
        load_scenario(str(path))
    assert info.value.key == "blocks"
