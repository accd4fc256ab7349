"""The ROS engine equals the offline engine, sample for sample, through real node processes, for every graph.

``stagecell run SCENARIO --engine ros --json`` launches the cell's nodes (one ROS 2 node per
plant and per block, in the default process layout, plus the recorder's process), commands the
scenario's moves over ``~/move`` (point-to-point kinds) or runs the programmed profiles, records
the bag and analyzes it. Every recorded topic is compared with the same topic of
:func:`stage_cell.engine.offline.run_offline` (same channel layout, :mod:`stage_cell.channels`)
within 1e-12 relative (DESIGN.md: the ROS engine is the offline blocks, wired over DDS); the
analyzed metrics equal the offline ones; for the 15 single-loop scenarios they also equal the
metrics of the cell before the graph (``test/data/metrics_before_graph.json``, a regression pin,
not seed values); and two ROS runs of a graph give identical bags.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from stage_cell.analysis import input_summary
from stage_cell.bag import TOPIC_TRUTH, read_run_metadata, read_series, storage_files
from stage_cell.engine.offline import run_offline
from stage_cell.engine.ros import recorded_topics
from stage_cell.scenario import load_scenario, scenario_names

RELATIVE = 1e-12
REPO = Path(__file__).resolve().parents[2]
BEFORE_GRAPH = json.loads((REPO / "test" / "data" / "metrics_before_graph.json").read_text())["metrics"]
GRAPHS = ("graph_step_ty4", "graph_two_plants", "graph_two_rates")
#: 000 Ch. 3 through ROS: every synchronizer method (Ver. 1: measured position, no slave feedforward;
#: Ver. 3: measured deviation; Ver. 4: the dead-time observer feeding a frame-by-frame PTC), with the
#: master's disturbance.
MASTER_SLAVE_ROS = ("master_slave_ver1_disturbed", "master_slave_ver3_disturbed", "master_slave_ver4_disturbed")
#: The other master-slave scenarios are these graphs with other truth models (nominal; friction and
#: 1 nm encoders, both also in scenarios above), or two independent loops (Ver. 2, as
#: graph_two_plants); the offline engine covers them (test/unit/test_master_slave.py).
MASTER_SLAVE_OFFLINE = ("master_slave_ver1", "master_slave_ver1_friction", "master_slave_ver2",
                        "master_slave_ver2_disturbed", "master_slave_ver2_friction", "master_slave_ver3",
                        "master_slave_ver3_friction", "master_slave_ver4", "master_slave_ver4_friction")
#: 000 Ch. 4 through ROS: the attitude controller at T_y = 16 T_u with the disturbance-preview VSPTC, which
#: reads the scan axis's feedforward stream, beside the scan axis's loop at T_y = T_u on one plant.
AFLV_ROS = ("aflv_vsptc",)
#: Single-loop scenarios added after the metrics of test/data/metrics_before_graph.json were recorded: compared
#: with the offline engine only (issue 25: 000 Sec. 2.7's single-rate case with feedback, Sec. 2.9's
#: observer-regulator).
SINGLE_LOOP_LATER = ("step_stage_singlerate_vsptc_fb", "step_stage_observer_regulator")
#: 002 Sec. 4.3's three methods with a 20 Hz PID on both axes, on the truth with the g_12 error (issue 25): two
#: feedback blocks on one plant, compared with the offline engine (test/unit/test_xthy_feedback.py: the figures).
XTHY_FEEDBACK = ("xthy_fb_conventional_1", "xthy_fb_conventional_2", "xthy_fb_mimo_ptc_22")
#: 000 Ch. 5 (issue 22): the multirate PWM PTC on the inverter-fed Nano-stage, compared with the offline engine
NANO_PWM = ("nano_pwm_conv1_spec1", "nano_pwm_conv1_spec2", "nano_pwm_conv2_spec1", "nano_pwm_conv2_spec2",
            "nano_pwm_conv2_vsf_spec2", "nano_pwm_proposed_ff", "nano_pwm_proposed_hold_ff", "nano_pwm_proposed_spec1",
            "nano_pwm_proposed_spec2", "nano_pwm_proposed_vsf_ff", "nano_pwm_proposed_vsf_spec2")
#: 000 Ch. 6 (issue 23): the PMSM drive's current loop (feedback at 1 kHz / 100 Hz, the 2-DOF single-rate PTC) and
#: speed loop (the cascade, the multirate speed PTC); the figures: test/unit/test_pmsm_cell.py
PMSM = ("pmsm_current_fb1000_sine", "pmsm_current_fb100_sine", "pmsm_current_2dof_sine", "pmsm_current_fb1000_step",
        "pmsm_current_fb100_step", "pmsm_current_2dof_step", "pmsm_speed_cascade", "pmsm_speed_ptc")
#: The same graph with other attitude feedback and no preview; offline: test/unit/test_aflv_cell.py.
AFLV_OFFLINE = ("aflv_pi", "aflv_multirate_fb", "aflv_singlerate_fb")
#: 000 Ch. 9 through ROS: the proposed system on the 4-DOF Nano-stage II, one coordinate_servo process with
#: the four loops, the transforms (9.2)/(9.3) and the decoupling term, driving the six actuators.
NANO2_ROS = ("nano2_ptc_decoupling",)
#: The same graph without the decoupling, with other feedforward or the ripple; offline:
#: test/unit/test_nano_stage2_cell.py.
NANO2_OFFLINE = ("nano2_fb", "nano2_ptc", "nano2_mimo_ptc", "nano2_ptc_ripple")
METRICS = ("max_error_at_frames", "max_error", "rms_error")


def _ros_run(repo: Path, ros_env: dict[str, str], scenario: str, out: Path) -> dict:
    proc = subprocess.run(
        [str(repo / ".venv/bin/stagecell"), "run", scenario, "--engine", "ros", "--json", "--out", str(out)],
        capture_output=True, text=True, env=ros_env, timeout=300, cwd=repo,
    )
    assert proc.returncode == 0, f"stagecell run {scenario} --engine ros failed:\n{proc.stderr[-4000:]}"
    return json.loads(proc.stdout)


def _assert_close(name: str, ros: np.ndarray, offline: np.ndarray) -> None:
    assert ros.shape == offline.shape, f"{name}: shape {ros.shape} in the bag, {offline.shape} offline"
    scale = np.maximum(np.abs(offline), np.finfo(float).tiny)
    worst = float(np.max(np.abs(ros - offline) / scale)) if offline.size else 0.0
    # relative where the value is not tiny, absolute 1e-300 around zero
    bad = np.abs(ros - offline) > RELATIVE * np.abs(offline) + 1e-300
    assert not bad.any(), f"{name}: {int(bad.sum())} samples differ, worst relative {worst:.3e}"


def _compare_with_offline(bag: Path, scenario_name: str, offline: object = None, scenario: object = None) -> None:
    """Every topic of the graph is in the bag, complete, and equal to the offline engine's (``offline``, ``scenario``:
    its run and the loaded scenario, if the caller has them)."""
    scenario = scenario if scenario is not None else load_scenario(scenario_name)
    offline = offline if offline is not None else run_offline(scenario)
    series = read_series(bag)
    total = scenario.duration_ticks
    expected = recorded_topics(scenario)
    assert sorted(series) == sorted(expected) == sorted(offline.topics)
    for topic in expected:
        got, want = series[topic], offline.topics[topic]
        assert not got.problems, f"{topic}: {got.problems}"
        assert got.channels == want.channels, f"{topic}: channels {got.channels}, offline {want.channels}"
        keep = got.ticks < total
        np.testing.assert_array_equal(got.ticks[keep], want.ticks, err_msg=topic)
        for j, channel in enumerate(want.channels):
            _assert_close(f"{topic} {channel}", got.data[keep, j], want.data[:, j])


def _assert_metrics(got: dict, want: dict, what: str, rounding_floor: float = 1e-300) -> None:
    """Metrics equal within 1e-9 relative, or within ``rounding_floor`` absolute (errors at rounding level)."""
    assert set(got) == set(want), f"{what}: outputs {sorted(got)} vs {sorted(want)}"
    for axis, metrics in want.items():
        for key in METRICS:
            assert got[axis][key] == pytest.approx(metrics[key], rel=1e-9, abs=rounding_floor), f"{what} {axis} {key}"
        assert (got[axis]["settling_time"] is None) == (metrics["settling_time"] is None), f"{what} {axis}"
        if metrics["settling_time"] is not None:
            assert got[axis]["settling_time"] == pytest.approx(metrics["settling_time"], rel=1e-9)


def test_the_suite_covers_every_shipped_scenario() -> None:
    assert sorted(scenario_names()) == sorted([*BEFORE_GRAPH, *GRAPHS, *MASTER_SLAVE_ROS, *MASTER_SLAVE_OFFLINE,
                                               *AFLV_ROS, *AFLV_OFFLINE, *NANO2_ROS, *NANO2_OFFLINE,
                                               *SINGLE_LOOP_LATER, *XTHY_FEEDBACK, *NANO_PWM, *PMSM])


#: Every shipped scenario runs through ROS in the default layout (the composed cell makes that affordable; the
#: other layouts run a representative set, test_layouts.py).
EVERY_SCENARIO = [*GRAPHS, *MASTER_SLAVE_ROS, *MASTER_SLAVE_OFFLINE, *AFLV_ROS, *AFLV_OFFLINE, *NANO2_ROS,
                  *NANO2_OFFLINE, *sorted(BEFORE_GRAPH), *SINGLE_LOOP_LATER, *XTHY_FEEDBACK, *NANO_PWM, *PMSM]


@pytest.fixture(scope="module")
def every_run(repo: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict | str]:
    """Every scenario of :data:`EVERY_SCENARIO` through ROS, as ``stagecell run`` runs them.

    Two ``stagecell run A B ... --engine ros --json`` commands run at once, each on a domain of its own,
    each running its cells one after the other (one interpreter start per command instead of one per
    scenario; the two commands share the machine's two cores). Maps each scenario to its summary, or to
    the end of its command's stderr when it printed none.
    """
    from conftest import isolated_ros_env

    out = tmp_path_factory.mktemp("every_scenario")
    halves = [EVERY_SCENARIO[0::2], EVERY_SCENARIO[1::2]]
    procs = [subprocess.Popen([str(repo / ".venv/bin/stagecell"), "run", *half, "--engine", "ros", "--json",
                               "--out", str(out / f"half{index}")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=isolated_ros_env(), cwd=repo)
             for index, half in enumerate(halves)]
    results: dict[str, dict | str] = {}
    for half, proc in zip(halves, procs, strict=True):
        stdout, stderr = proc.communicate(timeout=1800)
        for line in stdout.splitlines():
            if line.startswith("{"):
                summary = json.loads(line)
                results[summary["scenario"]] = summary
        for name in half:
            results.setdefault(name, f"exit code {proc.returncode}:\n{stderr[-4000:]}")
    return results


def _summary_of(every_run: dict[str, dict | str], scenario: str) -> dict:
    summary = every_run[scenario]
    assert isinstance(summary, dict), f"stagecell run {scenario} --engine ros printed no summary: {summary}"
    return summary


@pytest.mark.parametrize("scenario", EVERY_SCENARIO)
def test_ros_engine_equals_offline_engine(every_run: dict[str, dict | str], scenario: str) -> None:
    """Every sample of every recorded topic equals the offline engine's within 1e-12 relative; same metrics.

    ``lssco_nano_stage_fb`` runs the LSSCO (000 Ch. 7) inside the feedback node;
    ``graph_step_ty4`` has input blocks of 4 ticks; ``graph_two_rates`` two controllers at
    T_y = T_u and 4 T_u on one plant; ``graph_two_plants`` two plant processes.
    """
    summary = _summary_of(every_run, scenario)
    assert summary["engine"] == "ros" and summary["scenario"] == scenario
    assert summary["real_time_factor"] > 0
    bag = Path(summary["bag"])
    cell = load_scenario(scenario)
    offline_run = run_offline(cell)
    _compare_with_offline(bag, scenario, offline_run, cell)
    offline = {axis: m.as_dict() for axis, m in offline_run.metrics().items()}
    _assert_metrics(summary["metrics"], offline, "ROS vs offline")
    for axis, metrics in offline.items():  # 000 Table 4.3's figure, in both engines' --json
        assert summary["metrics"][axis]["three_sigma"] == pytest.approx(metrics["three_sigma"], rel=1e-9, abs=1e-300)
    if cell.sync_pair is not None:  # y_m - y_s of a master-slave pair (000 Sec. 3.6)
        from stage_cell.analysis import sync_metrics

        _assert_metrics({"sync": summary["sync"]}, {"sync": sync_metrics(offline_run.run_data(cell))},
                        "sync, ROS vs offline")
        if cell.of_kind("synchronizer"):  # Ver. 2 is two independent loops
            _assert_synchronizer_process(bag.parent, cell)
    if cell.of_kind("attitude_controller"):
        _assert_attitude_process(bag, cell, offline_run)
    if cell.of_kind("coordinate_servo"):
        _assert_coordinate_servo_process(bag, cell)
    peaks, warnings = input_summary(offline_run.run_data(cell))
    assert summary["warnings"] == warnings
    assert set(summary["inputs"]) == set(peaks)
    for name, peak in peaks.items():
        assert summary["inputs"][name]["limit"] == peak["limit"], name
        assert summary["inputs"][name]["max_abs"] == pytest.approx(peak["max_abs"], rel=1e-12, abs=1e-300), name
    if scenario in BEFORE_GRAPH:
        # Perfect tracking leaves errors of 1e-19 m on a 0.1 mm move: rounding, whose digits follow the CPU's
        # BLAS kernels (the pins were taken on another CPU). Below 1e-12 of the cell's largest motion an error
        # is compared absolutely; every physical error of these runs is far above that floor.
        run = offline_run.only
        tracked = [run.names["outputs"].index(axis) for axis in run.names["reference"]]
        motion = max(float(np.max(np.abs(run.signals["reference"]))),
                     float(np.max(np.abs(run.signals["outputs"][:, tracked]))))
        _assert_metrics(summary["metrics"], BEFORE_GRAPH[scenario], "ROS vs before the graph", 1e-12 * motion)
    params = sorted(p.name for p in (bag.parent / "params").glob("*.yaml"))
    assert len(params) == len(cell.blocks) + len(cell.plants) + 1, params


def _assert_synchronizer_process(run_dir: Path, cell: object) -> None:
    """Each stage has its own plant, feedforward and feedback processes; a synchronizer runs between them."""
    params = {p.stem: yaml.safe_load(p.read_text()) for p in (run_dir / "params").glob("*.yaml")}
    slave_ff = {"slave.ptc_feedforward"} if cell.of_kind("feedforward", "slave") else set()
    slave_trajectory = {"slave.trajectory_generator"} if cell.of_kind("trajectory", "slave") else set()
    assert set(params) == {"bag_recorder", "master.plant_simulator", "master.trajectory_generator",
                           "master.ptc_feedforward", "master.feedback", "slave.plant_simulator",
                           "slave.synchronizer", "slave.feedback"} | slave_ff | slave_trajectory, sorted(params)
    sync = params["slave.synchronizer"]["/slave/synchronizer"]["ros__parameters"]
    assert sync["block"] == "sync" and sync["reference_subscribers"] == 2  # the recorder and the slave's reader
    log = run_dir / "logs" / "slave.synchronizer.log"
    assert f"DONE synchronizer block=sync ticks={cell.duration_ticks}" in log.read_text(), log


def _assert_attitude_process(bag: Path, cell: object, offline_run: object) -> None:
    """An attitude_controller process drives the leveling inputs in blocks of 16 ticks (T_y = 16 T_u)."""
    run_dir = bag.parent
    params = {p.stem: yaml.safe_load(p.read_text()) for p in (run_dir / "params").glob("*.yaml")}
    assert set(params) == {"bag_recorder", "stage.plant_simulator", "stage.trajectory_generator",
                           "stage.ptc_feedforward", "stage.feedback", "stage.attitude_controller"}, sorted(params)
    node = params["stage.attitude_controller"]["/stage/attitude_controller"]["ros__parameters"]
    assert node["block"] == "attitude"
    if cell.blocks["attitude"].feedforward:  # the disturbance-preview VSPTC reads the scan axis's stream
        assert any(c.startswith("u_o:f_x_N") or "f_x_N" in c for c in node["feedforward_channels"])
    log = (run_dir / "logs" / "stage.attitude_controller.log").read_text()
    assert f"DONE attitude_controller block=attitude ticks={cell.duration_ticks}" in log
    series = read_series(bag, ["/stage/attitude/feedback_log", "/stage/scan_feedback/feedback_log"])
    # the attitude controller answers every 16 ticks (T_y = 16 T_u); its feedback log is at its own period
    # (a multirate feedback logs every T_r = 4 T_u), as the offline engine logs it
    want = offline_run.topics["/stage/attitude/feedback_log"].period_ticks
    assert series["/stage/attitude/feedback_log"].period_ticks == want and 16 % want == 0
    assert series["/stage/scan_feedback/feedback_log"].period_ticks == 1


def _assert_coordinate_servo_process(bag: Path, cell: object) -> None:
    """One coordinate_servo process runs the four loops and drives the six actuators every tick."""
    run_dir = bag.parent
    params = {p.stem: yaml.safe_load(p.read_text()) for p in (run_dir / "params").glob("*.yaml")}
    assert set(params) == {"bag_recorder", "stage.plant_simulator", "stage.trajectory_generator",
                           "stage.ptc_feedforward", "stage.coordinate_servo"}, sorted(params)
    log = (run_dir / "logs" / "stage.coordinate_servo.log").read_text()
    assert f"DONE coordinate_servo block=servo ticks={cell.duration_ticks}" in log
    log_series = read_series(bag, ["/stage/feedback_log"])["/stage/feedback_log"]
    assert log_series.channels == tuple(f"u_fb.{name}" for name in cell.blocks["servo"].drives)
    assert log_series.period_ticks == 1


def test_the_graphs_name_their_processes_and_outputs(every_run: dict[str, dict | str]) -> None:
    """graph_two_plants: a plant simulator per plant in its namespace; metrics name `<plant>.<output>`."""
    summary = _summary_of(every_run, "graph_two_plants")
    assert set(summary["metrics"]) == {"step.P_x", "gantry.X2"}
    run_dir = Path(summary["bag"]).parent
    params = {p.stem: yaml.safe_load(p.read_text()) for p in (run_dir / "params").glob("*.yaml")}
    # one block of each kind per plant: the nodes keep their kind's name, in the plant's namespace
    assert set(params) == {"bag_recorder"} | {
        f"{plant}.{node}" for plant in ("step", "gantry")
        for node in ("plant_simulator", "trajectory_generator", "ptc_feedforward", "feedback")
    }
    feedback = params["step.feedback"]["/step/feedback"]["ros__parameters"]
    assert feedback["block"] == "step_feedback"
    assert list(params["gantry.plant_simulator"]) == ["/gantry/plant_simulator"]
    assert params["gantry.plant_simulator"]["/gantry/plant_simulator"]["ros__parameters"]["plant"] == "gantry"
    series = read_series(Path(summary["bag"]))
    assert {"/step/truth", "/gantry/truth", "/step/feedback_log", "/gantry/reference"} <= set(series)


def test_bag_is_mcap_with_stored_definitions(every_run: dict[str, dict | str]) -> None:
    """The bag is rosbag2 version 9, MCAP, and opens with AnyReader using only the definitions it stores."""
    from rosbags.highlevel import AnyReader

    summary = _summary_of(every_run, "xthy_mimo_ptc_31")
    bag = Path(summary["bag"])
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    files = storage_files(bag)
    assert files and all(f.read_bytes()[:8] == b"\x89MCAP0\r\n" for f in files)
    with AnyReader([bag]) as reader:  # no typestore given: definitions come from the bag
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types[TOPIC_TRUTH] == "stage_interfaces/msg/SampleBlock"
        assert types["/stage/move_log"] == "stage_interfaces/msg/MoveRecord"  # its moves are commanded
        count = 0
        moves = []
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.msgtype == "stage_interfaces/msg/MoveRecord":
                moves.append(msg)
            else:
                assert msg.num_samples * len(msg.channel_names) == len(msg.data)
            count += 1
    # the scenario's one point-to-point move, sent over the service, as the generator scheduled it
    (move,) = moves
    assert move.source == "service" and move.start_tick == move.requested_start_tick
    assert move.end_tick - move.start_tick == round(move.duration_s / load_scenario("xthy_mimo_ptc_31").T_u)
    assert count == info["message_count"] > 0
    assert read_run_metadata(bag)["scenario"] == "xthy_mimo_ptc_31"


@pytest.mark.parametrize("scenario", ["xthy_mimo_ptc_22", "graph_two_rates"])
def test_two_ros_runs_are_identical(repo: Path, ros_env: dict[str, str], tmp_path: Path, scenario: str) -> None:
    """Lockstep makes a ROS run deterministic: two runs of a scenario record bit-identical samples."""
    first = Path(_ros_run(repo, ros_env, scenario, tmp_path / "a")["bag"])
    second = Path(_ros_run(repo, ros_env, scenario, tmp_path / "b")["bag"])
    a, b = read_series(first), read_series(second)
    assert sorted(a) == sorted(b)
    for topic in a:
        assert a[topic].channels == b[topic].channels
        np.testing.assert_array_equal(a[topic].ticks, b[topic].ticks)
        assert np.array_equal(a[topic].data, b[topic].data), f"{topic}: samples differ between two runs"


def test_controllers_at_n_y_1_and_16_drive_one_plant_through_ros(repo: Path, ros_env: dict[str, str],
                                                                  tmp_path: Path) -> None:
    """graph_two_rates with theta_y's feedback at T_y = 16 T_u: blocks of 16 ticks beside blocks of 1."""
    data = yaml.safe_load((REPO / "config/scenarios/graph_two_rates.yaml").read_text())
    data["blocks"]["feedback_theta_y"]["T_y_s"] = 0.0032  # 16 T_u
    path = tmp_path / "graph_two_rates_16.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    summary = _ros_run(repo, ros_env, str(path), tmp_path / "runs")
    _compare_with_offline(Path(summary["bag"]), str(path))
    log = read_series(Path(summary["bag"]), ["/xthy/feedback_theta_y/feedback_log"])
    assert log["/xthy/feedback_theta_y/feedback_log"].period_ticks == 16


def _start_elsewhere(tmp_path: Path, case: str) -> Path:
    """A shipped scenario whose trajectory does not start at 0 (issue 9: the plant starts at rest there)."""
    if case == "step_from_30_mm":
        data = yaml.safe_load((REPO / "config/scenarios/step_stage_multirate_vsptc.yaml").read_text())
        data["trajectory"].update(start=0.03, distance=0.2)
    else:  # the stiff x/theta_y stage, commanded over ~/move, at rest away from 0 with its holding input
        data = yaml.safe_load((REPO / "config/scenarios/xthy_mimo_ptc_22.yaml").read_text())
        data["trajectory"] = {"kind": "sequence", "initial": {"x_m": -0.001, "theta_y": 0.002}, "t_start_s": 0.004,
                              "moves": [{"targets": {"x_m": -0.0009}, "duration_s": 0.02, "order": 7}]}
    path = tmp_path / f"{case}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize("case", ["step_from_30_mm", "xthy_from_rest_away_from_zero"])
def test_a_start_away_from_zero_tracks_at_frames_through_ros(repo: Path, ros_env: dict[str, str], tmp_path: Path,
                                                           case: str) -> None:
    path = _start_elsewhere(tmp_path, case)
    summary = _ros_run(repo, ros_env, str(path), tmp_path / "runs")
    for axis, metrics in summary["metrics"].items():
        assert metrics["max_error_at_frames"] < 1e-12, (axis, metrics)
    _compare_with_offline(Path(summary["bag"]), str(path))
