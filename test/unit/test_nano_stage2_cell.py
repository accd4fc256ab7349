"""The 4-DOF Nano-stage II cell of 000 Ch. 9 through the offline engine: the nano2_* scenarios and their checks.

Fig. 9.8's ordering is the seed's qualitative result (measured on the real stage); here it follows from
the plant file's choices (002's coupling, the truth model's errors), nothing fitted to it. The nominal
bounds are the issue's (theta_y < 1e-9 rad with the decoupling, 1e-12 for the MIMO PTC). ROS equals
offline: test/ros/test_cell_equivalence.py.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from stage_cell.analysis import error_lines, error_spectrum
from stage_cell.config import ConfigError
from stage_cell.engine.offline import CellRun, run_offline
from stage_cell.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
AXES = ("x", "z", "theta_x", "theta_y")
T_U = 0.0002
FRAME = 2  # T_r = 2 T_u (000 Table 9.1)


def _variant(tmp_path: Path, name: str, edit: object) -> Path:
    data = yaml.safe_load((ROOT / "config" / "scenarios" / f"{name}.yaml").read_text())
    edit(data)
    path = tmp_path / f"{name}_variant.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _nominal(data: dict) -> None:
    data["plants"]["stage"]["truth"] = "nominal"


@pytest.fixture(scope="module")
def runs() -> dict[str, CellRun]:
    return {name: run_offline(load_scenario(name))
            for name in ("nano2_fb", "nano2_ptc", "nano2_ptc_decoupling", "nano2_mimo_ptc")}


def _in_acceleration_regions(error: np.ndarray) -> np.ndarray:
    t = np.arange(error.size) * T_U
    regions = (t < 0.5) | ((t >= 1) & (t < 1.5)) | ((t >= 2) & (t < 2.5)) | ((t >= 3) & (t < 3.5))
    return np.abs(error[regions])


def test_fig_9_8_ordering_on_the_truth_model(runs: dict[str, CellRun]) -> None:
    """PTC shrinks the x error where the stage accelerates; the decoupling shrinks theta_y's (000 Sec. 9.5)."""
    x = {name: _in_acceleration_regions(run.error("x")).max() for name, run in runs.items()}
    theta_y = {name: _in_acceleration_regions(run.error("theta_y")).max() for name, run in runs.items()}
    assert x["nano2_ptc"] < 0.1 * x["nano2_fb"], x
    assert theta_y["nano2_ptc_decoupling"] < 0.1 * theta_y["nano2_ptc"], theta_y
    # PTC alone does not help theta_y much: the x input still drives the pitching (Fig. 9.8(b))
    assert theta_y["nano2_ptc"] > 0.5 * theta_y["nano2_fb"], theta_y


def test_the_metrics_track_all_four_axes_in_m_and_rad(runs: dict[str, CellRun]) -> None:
    for run in runs.values():
        assert tuple(run.metrics()) == AXES  # the pose, which the table sensors evaluate (000 Sec. 9.3.1)
    data = runs["nano2_ptc"].run_data(load_scenario("nano2_ptc"))
    assert {"x", "z", "theta_x", "theta_y", "x1", "z4"} <= set(data.outputs.names)


def test_decoupling_with_ptc_keeps_theta_y_below_1e_9_rad_on_the_nominal_plant(tmp_path: Path) -> None:
    run = run_offline(load_scenario(str(_variant(tmp_path, "nano2_ptc_decoupling", _nominal))))
    at_frames = np.abs(run.error("theta_y")[::FRAME])
    assert at_frames.max() < 1e-9, at_frames.max()
    # the decoupled x is eq. (9.1) exactly, so the PTC designed on it tracks x at the frames too
    assert np.abs(run.error("x")[::FRAME]).max() < 1e-12
    # without the decoupling term theta_y is orders of magnitude larger on the same plant
    plain = run_offline(load_scenario(str(_variant(tmp_path, "nano2_ptc", _nominal))))
    assert np.abs(plain.error("theta_y")[::FRAME]).max() > 1e3 * at_frames.max()


def test_mimo_ptc_tracks_x_and_theta_y_at_frames_to_1e_12_on_the_nominal_plant(
    tmp_path: Path, runs: dict[str, CellRun],
) -> None:
    run = run_offline(load_scenario(str(_variant(tmp_path, "nano2_mimo_ptc", _nominal))))
    for axis in ("x", "theta_y"):
        assert np.abs(run.error(axis)[::FRAME]).max() < 1e-12, axis
    # on the truth model it inverts the coupling too: theta_y far below PTC on x alone
    theta_y = {name: runs[name].metrics()["theta_y"].max_error for name in ("nano2_mimo_ptc", "nano2_ptc")}
    assert theta_y["nano2_mimo_ptc"] < 0.2 * theta_y["nano2_ptc"], theta_y


def test_compare_plots_the_four_axes_side_by_side(runs: dict[str, CellRun], tmp_path: Path) -> None:
    from stage_cell.analysis import compare

    names = ("nano2_fb", "nano2_ptc", "nano2_ptc_decoupling")
    result = compare([runs[n].run_data(load_scenario(n)) for n in names], tmp_path)
    assert {p.name for p in result.plots} == {"compare_errors.png", *(f"compare_error_{a}.png" for a in AXES)}
    assert [(row["run"], row["axis"]) for row in result.rows] == [(i, a) for i in (1, 2, 3) for a in AXES]


def test_the_ripple_shows_a_5_hz_line_in_the_x_error(runs: dict[str, CellRun]) -> None:
    scenario = load_scenario("nano2_ptc_ripple")
    lines = error_lines(run_offline(scenario).run_data(scenario))
    assert lines["x"]["frequency_hz"] == pytest.approx(5.0, abs=0.25), lines["x"]
    plain = runs["nano2_ptc_decoupling"]
    frequencies, amplitude = error_spectrum(plain.error("x"), T_U)
    at_5_hz = amplitude[np.argmin(np.abs(frequencies - 5.0))]
    assert lines["x"]["amplitude"] > 10 * at_5_hz, (lines["x"], at_5_hz)
    # off by default: the plant file has no ripple
    plain_truth = load_scenario("nano2_ptc_decoupling").plant_instance.truth
    assert not plain_truth.periodic and not plain_truth.ripple
    assert [r.input_index for r in scenario.plant_instance.truth.ripple] == [0, 1]  # u_x1_A, u_x2_A


def test_the_ripple_is_periodic_in_each_movers_position_and_held_over_the_tick() -> None:
    """000 Sec. 9.5: the force ripple of a linear motor is periodic in its mover's position: the applied input is
    ``u + a sin(2 pi p / wavelength)`` with ``p`` the motor's encoder (x1, x2) at the tick's start, ZOH-exact over
    the tick; two positions a wavelength apart get the same force, half a wavelength apart the opposite."""
    from stage_cell.blocks.plant import PlantBlock

    truth = load_scenario("nano2_ptc_ripple").plant_instance.truth
    outputs = truth.system.output_names
    first = truth.ripple[0]
    assert first.position_row == tuple(float(c) for c in truth.system.C[outputs.index("x1")])
    assert first.radians_per_unit == pytest.approx(2 * np.pi / 0.02) and first.amplitude == 0.001
    n = truth.system.n_states

    def applied_at(x1: float) -> tuple[float, ...]:
        # a state whose x1 output is x1 (least squares on the x1 row of C), at rest otherwise
        state = np.linalg.lstsq(truth.system.C[[outputs.index("x1"), outputs.index("x2")]], [x1, x1], rcond=None)[0]
        block = PlantBlock(replace(truth, initial_state=tuple(state), disturbances=(), periodic=(), quantization=(),
                                   noise_std=()), T_U)
        assert len(block.state) == n
        _, applied = block.advance([(0.0,) * truth.system.n_inputs])
        return applied[0]

    quarter = applied_at(0.005)  # a quarter wavelength: the full amplitude on both x motors
    assert quarter[0] == pytest.approx(0.001, rel=1e-9) and quarter[1] == pytest.approx(0.001, rel=1e-9)
    assert all(u == 0.0 for u in quarter[2:])  # the z motors have no ripple here
    np.testing.assert_allclose(applied_at(0.025)[:2], quarter[:2], rtol=1e-9)  # a wavelength on: the same
    np.testing.assert_allclose(applied_at(0.015)[:2], [-0.001, -0.001], rtol=1e-9)  # half on: opposite


def test_the_servo_reads_the_encoders_only_and_drives_the_six_actuators() -> None:
    scenario = load_scenario("nano2_ptc_decoupling")
    spec = scenario.blocks["servo"]
    assert spec.drives == ("u_x1_A", "u_x2_A", "u_z1_A", "u_z2_A", "u_z3_A", "u_z4_A")
    outputs = scenario.plant.nominal.system.output_names
    measurement = [0.0] * len(outputs)
    measurement[outputs.index("z1")] = 1e-6  # corner 1 high: z, theta_x and theta_y errors
    answers = []
    for pose in (0.0, 1.0):  # the pose outputs (the table sensors) must not matter
        block = scenario.build("servo")
        block.add_feedforward(0, np.zeros((4, len(scenario.feedforward_channels("x_feedforward")))))
        values = list(measurement)
        for axis in AXES:
            values[outputs.index(axis)] = pose
        answers.append(block.step(0, values)[0])
    assert answers[0] == answers[1]
    u = np.asarray(answers[0])
    assert np.all(u[:2] == 0.0) and np.all(u[2:] != 0.0)


def test_bad_coordinate_servo_configurations_name_the_key(tmp_path: Path) -> None:
    def no_coordinates(data: dict) -> None:
        del data["plants"]["stage"]["coordinates"]

    with pytest.raises(ConfigError, match=r"blocks\.servo\.plant.*no coordinates"):
        load_scenario(str(_variant(tmp_path, "nano2_ptc_decoupling", no_coordinates)))

    def unknown_axis(data: dict) -> None:
        data["blocks"]["servo"]["loops"]["y"] = data["blocks"]["servo"]["loops"].pop("z")

    with pytest.raises(ConfigError, match=r"blocks\.servo\.loops\.y.*no axis 'y'"):
        load_scenario(str(_variant(tmp_path, "nano2_ptc_decoupling", unknown_axis)))

    def unknown_input(data: dict) -> None:
        data["blocks"]["servo"]["decoupling"][0]["from"] = "u_y"

    with pytest.raises(ConfigError, match=r"decoupling\[0\]\.from"):
        load_scenario(str(_variant(tmp_path, "nano2_ptc_decoupling", unknown_input)))

    def moving_axis_without_nominal(data: dict) -> None:
        data["blocks"]["trajectory"]["profile"]["axis"] = "z"
        data["blocks"]["trajectory"]["profile"]["distance"] = 1e-4

    with pytest.raises(ConfigError, match=r"blocks\.servo\.loops\.z.*does not hold z constant"):
        load_scenario(str(_variant(tmp_path, "nano2_fb", moving_axis_without_nominal)))

    def coupled_mimo_part(data: dict) -> None:
        data["blocks"]["x_feedforward"]["axes"] = ["x"]
        data["blocks"]["x_feedforward"]["inputs"] = ["u_x"]
        data["blocks"]["x_feedforward"]["indices"] = [2]

    with pytest.raises(ConfigError, match=r"x_feedforward\.axes.*driven by other states"):
        load_scenario(str(_variant(tmp_path, "nano2_mimo_ptc", coupled_mimo_part)))

    def plain_feedback(data: dict) -> None:
        data["blocks"]["servo"] = {"kind": "feedback", "plant": "stage", "T_y_s": 0.0002,
                                   "feedforward": "x_feedforward", "controller": "none"}

    with pytest.raises(ConfigError, match=r"blocks\.servo: plant stage is controlled in its axes"):
        load_scenario(str(_variant(tmp_path, "nano2_fb", plain_feedback)))

    def no_coordinates_file(data: dict) -> None:
        data["plants"]["stage"]["coordinates"] = "no_such_stage"

    with pytest.raises(ConfigError, match="no coordinate named 'no_such_stage'"):
        load_scenario(str(_variant(tmp_path, "nano2_fb", no_coordinates_file)))
