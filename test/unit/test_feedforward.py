"""Feedforward methods through the offline engine (000 Sec. 2.5-2.8, 002 Sec. 4), and their parts.

Perfect tracking (000 eq. (2.3), 002 eq. (16)) means zero error at every frame instant on the nominal plant;
the singlerate PTC (Tustin-discretized N(s), eq. (2.10)-(2.12)) and 002's conventional methods 1 and 2 do not
have that property, which is what the comparisons check.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from stage_cell.core.feedforward import SisoPath, canonical_realization
from stage_cell.core.models import step_stage
from stage_cell.core.trajectory import TickSampler, accel_cruise_decel
from stage_cell.core.virtual_position import VirtualPositionGenerator
from stage_cell.engine.offline import RunResult, run_offline
from stage_cell.metrics import TrackingMetrics
from stage_cell.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
MIMO_PTC = ("xthy_mimo_ptc_22", "xthy_mimo_ptc_31", "xthy_mimo_ptc_40")


@cache
def _run(name: str) -> RunResult:
    return run_offline(load_scenario(name))


def _metrics(name: str) -> dict[str, TrackingMetrics]:
    return _run(name).metrics()


# --------------------------------------------------------------------------------------------
# perfect tracking and its absence


@pytest.mark.parametrize("name", ["step_stage_multirate_vsptc", *MIMO_PTC])
def test_multirate_ptc_tracks_perfectly_at_frame_instants(name: str) -> None:
    metrics = _metrics(name)
    assert set(metrics) == set(load_scenario(name).tracked_outputs)
    for axis, m in metrics.items():
        assert m.max_error_at_frames <= 1e-12, (name, axis, m.max_error_at_frames)


def test_multirate_ptc_reference_actually_moves() -> None:
    """Guard against a vacuous pass: the references span their full strokes (0.2 m, 100 um)."""
    step = _run("step_stage_multirate_vsptc")
    assert np.ptp(step.signals["reference"][:, 0]) == pytest.approx(0.2, rel=1e-12)
    for name in MIMO_PTC:
        run = _run(name)
        x_m = run.signals["reference"][:, run.names["reference"].index("x_m")]
        assert np.ptp(x_m) == pytest.approx(1e-4, rel=1e-12)


def test_singlerate_vsptc_is_not_perfect() -> None:
    single = _metrics("step_stage_singlerate_vsptc")["P_x"].max_error_at_frames
    multi = _metrics("step_stage_multirate_vsptc")["P_x"].max_error_at_frames
    assert single >= 1000 * multi
    assert single > 1e-9  # a real error, not rounding


@pytest.mark.parametrize(("name", "axes"), [("xthy_conventional_1", ("x_m", "theta_y")),
                                            ("xthy_conventional_2", ("x_m",))])
def test_xthy_conventional_methods_are_not_perfect(name: str, axes: tuple[str, ...]) -> None:
    metrics = _metrics(name)
    for axis in axes:
        best_ptc = max(_metrics(ptc)[axis].max_error_at_frames for ptc in MIMO_PTC)
        assert metrics[axis].max_error_at_frames >= 1000 * best_ptc, (name, axis)
        assert metrics[axis].max_error_at_frames > 1e-12


def test_gantry_multirate_vsptc_settles_at_least_twice_as_fast_as_conventional() -> None:
    proposed = _metrics("gantry_multirate_vsptc")["X2"].settling_time
    conventional = _metrics("gantry_conventional")["X2"].settling_time
    assert proposed is not None
    if conventional is not None:
        assert 2 * proposed <= conventional, (proposed, conventional)


def test_step_stage_with_feedback_settles_within_the_000_spec() -> None:
    """000 Sec. 2.6: into 0.5 um within 150 ms, on the truth model with friction and parameter errors."""
    scenario = load_scenario("step_stage_multirate_vsptc_fb")
    assert scenario.tolerances == {"P_x": 0.5e-6}
    settle = _metrics("step_stage_multirate_vsptc_fb")["P_x"].settling_time
    assert settle is not None and settle < 0.15


def test_step_stage_with_feedback_the_single_rate_method_errs_more_and_settles_later() -> None:
    """000 Sec. 2.7, Fig. 2.17: with feedback, the single-rate method settles into 0.5 um after more than 200 ms,
    the multirate one in 15 ms. This model predicts the order (README, seed table): the single-rate method errs
    17 x more during the move (55 against 3.3 um) and settles later, 42.0 against 36.8 ms after the move. Not the
    200 ms: see the next test, the loop's bandwidth does not explain it."""
    single, multi = _metrics("step_stage_singlerate_vsptc_fb")["P_x"], _metrics("step_stage_multirate_vsptc_fb")["P_x"]
    assert single.max_error > 10 * multi.max_error, (single.max_error, multi.max_error)
    assert single.settling_time is not None and multi.settling_time is not None
    assert single.settling_time > multi.settling_time, (single.settling_time, multi.settling_time)


def _step_stage_variant(tmp_path: Path, name: str, trajectory: dict | None = None, feedback: dict | None = None,
                        duration_s: float | None = None) -> RunResult:
    """``name`` with some trajectory or feedback keys changed (a scenario file of its own in ``tmp_path``)."""
    data = yaml.safe_load((REPO / "config" / "scenarios" / f"{name}.yaml").read_text())
    data["trajectory"].update(trajectory or {})
    data["feedback"].update(feedback or {})
    if duration_s is not None:
        data["duration_s"] = duration_s
    path = tmp_path / f"{name}_variant.yaml"
    path.write_text(yaml.safe_dump(data))
    return run_offline(load_scenario(str(path)))


def _after_the_move(run: RunResult, t_d: float) -> float:
    """Largest |P_x error| from the positioning time ``t_d`` on."""
    return float(np.max(np.abs(run.error("P_x")[run.ticks * run.tick_period_s >= t_d])))


def test_singlerate_vsptc_errs_by_the_holds_half_sample_and_what_is_left_after_the_move_grows_with_the_jerk(
    tmp_path: Path,
) -> None:
    """000 Sec. 2.6, Fig. 2.16: "After 0.5 s, the tracking error of the singlerate vibration suppression PTC is
    over 0.5 um". Not reproduced (README, seed table), and why. During the move the error is the zero-order
    hold's half sample: the input sampled from the continuous inverse (000 eq. (2.10)-(2.11)) acts T_u / 2 late,
    so the error is v T_u / 2 (predicted 55.6 um at the chosen move's 0.667 m/s, 55.2 um here). What is left
    after the move (Tustin's N[z] against N(s)) scales with the move's peak jerk, 0.7-1.25e-9 m per m/s^3 on
    this plant: 82 nm on the chosen move (jerk 96 m/s^3), 79 nm on the full stroke of 0.3 m over the 0.5 s that
    000 Sec. 2.9 calls the acceleration and deceleration time (t_con = 0, jerk 111 m/s^3), and over 0.5 um
    only on a move of 0.05 s ramps (jerk 1026 m/s^3, 1.28 um), which the text does not support. It also grows
    with the motor's viscosity C_ms, which the text does not print (chosen, config/plants/step_stage.yaml)."""
    name = "step_stage_singlerate_vsptc"
    shipped = _run(name)
    spec = load_scenario(name).T_u
    move = yaml.safe_load((REPO / "config" / "scenarios" / f"{name}.yaml").read_text())["trajectory"]
    moves = {"chosen": (move["distance"], move["t_acc_s"], move["t_con_s"], move["t_dec_s"]),
             "full stroke, t_con 0": (0.3, 0.25, 0.0, 0.25), "0.05 s ramps": (0.2, 0.05, 0.4, 0.05)}

    def peak(derivative: int, args: tuple[float, float, float, float]) -> float:
        grid = np.linspace(0.0, sum(args[1:]), 200_001)
        return float(np.max(np.abs(accel_cruise_decel(0.0, *args).evaluate(grid, derivative))))

    v_max = peak(1, moves["chosen"])
    assert float(np.max(np.abs(shipped.error("P_x")))) == pytest.approx(v_max * spec / 2, rel=0.01)
    left = {label: _after_the_move(shipped if label == "chosen" else _step_stage_variant(
        tmp_path, name, dict(zip(("distance", "t_acc_s", "t_con_s", "t_dec_s"), args, strict=True))), sum(args[1:]))
        for label, args in moves.items()}
    jerk = {label: peak(3, args) for label, args in moves.items()}
    assert left["chosen"] < 0.5e-6 and left["full stroke, t_con 0"] < 0.5e-6 < left["0.05 s ramps"], left
    for label in moves:  # 0.7-1.25e-9 m per m/s^3 of peak jerk on the three: it scales with it, not exactly
        assert 0.5e-9 < left[label] / jerk[label] < 2e-9, (label, left[label], jerk[label])


def _pppi_position_bandwidth_hz(name: str, kp_pos: float | None = None) -> float:
    """-3 dB bandwidth of the step stage's P-PI loop from y_ref to y (000 Fig. 2.9 (b)), continuous, on the
    nominal plant: u = C_w(s) (C_Px(s) (y_ref - y) - omega) (000 Sec. 2.5.1, Fig. 2.8)."""
    import control

    from stage_cell.core.feedback import pppi_continuous
    from stage_cell.core.lti import to_control

    data = yaml.safe_load((REPO / "config" / "scenarios" / f"{name}.yaml").read_text())["feedback"]
    system = load_scenario(name).plant.nominal.system
    plant = to_control(system)[[system.output_names.index("P_x"), system.output_names.index("omega")], :]
    controller = to_control(pppi_continuous(kp_pos or data["kp_pos"], data["lpf_hz"], data["kv"],
                                            data["integral_hz"], data["lead_zero_hz"], data["lead_pole_hz"]))
    loop = control.feedback(plant * controller, np.eye(2))
    assert max(control.poles(loop).real) < 0
    return float(control.bandwidth(loop[0, 0])) / (2 * math.pi)


def test_the_step_stages_p_pi_loop_is_11_hz_and_at_the_texts_3_hz_both_methods_settle_in_about_140_ms(
    tmp_path: Path,
) -> None:
    """000 Sec. 2.5.1: the experiment's loop is "only about 3 Hz" (Fig. 2.9 (b)); the chosen gains give 10.7 Hz.
    With kp_pos 11000 (3 Hz, nothing else changed) the multirate method settles in 140 ms and the single-rate one
    in 149 ms after the move (36.8 and 42.0 ms at 10.7 Hz): the order stays, neither reaches the text's 15 ms
    and > 200 ms. What sets the settling here is the chosen truth model's parameter errors (with the nominal
    parameters both settle at the positioning time, with or without the friction, which the 100 Hz disturbance
    observer takes out); the text's 15 ms needs a feedforward "sufficiently adjusted" to the real stage
    (000 Sec. 2.9). The scenarios keep the 10.7 Hz loop (config/plants/step_stage.yaml says why)."""
    assert _pppi_position_bandwidth_hz("step_stage_multirate_vsptc_fb") == pytest.approx(10.7, abs=0.1)
    assert _pppi_position_bandwidth_hz("step_stage_multirate_vsptc_fb", 11000.0) == pytest.approx(2.95, abs=0.05)
    settle = {}
    for name in ("step_stage_singlerate_vsptc_fb", "step_stage_multirate_vsptc_fb"):
        run = _step_stage_variant(tmp_path, name, feedback={"kp_pos": 11000.0}, duration_s=1.2)
        settle[name] = run.metrics()["P_x"].settling_time
        assert settle[name] is not None and 0.12 < settle[name] < 0.16, settle
    assert settle["step_stage_singlerate_vsptc_fb"] > settle["step_stage_multirate_vsptc_fb"], settle


# --------------------------------------------------------------------------------------------
# the virtual position (000 eq. (2.13)-(2.16))


def _step_stage_path(output: str = "P_x") -> SisoPath:
    raw = yaml.safe_load((REPO / "config/plants/step_stage.yaml").read_text())["nominal"]
    model = step_stage(**{k: float(v) for k, v in raw.items()})
    num, den = model.transfer_functions[(output, "T_Nm")]
    return SisoPath(output, "T_Nm", num, den)


def test_virtual_position_generator_exact_matches_output_equation_and_ode() -> None:
    tracked = _step_stage_path()
    b1, b0 = (float(c) for c in np.trim_zeros(tracked.numerator, "f"))
    T_u = 1 / 6000
    degree = 6
    trajectory = accel_cruise_decel(0.0, 0.2, 0.2, 0.1, 0.2)  # the step-stage scenario's move
    ticks = 4800  # 0.8 s
    sampler = TickSampler(trajectory, T_u, degree)
    generator = VirtualPositionGenerator(tracked.numerator, 4, degree, T_u, "exact")
    generator.reset(np.array([trajectory.start_value]))
    x_d = np.empty((ticks, 4))
    y_d = np.empty((ticks, degree + 1))
    for k in range(ticks):
        y_d[k] = sampler.derivatives(k)
        x_d[k] = generator.desired_state(y_d[k])
        generator.advance_tick(y_d[k])

    # Output equation y = c_c x with c_c = [1, b1/b0, 0, 0] (000 eq. (2.15)).
    c_c = np.array([1.0, b1 / b0, 0.0, 0.0])
    assert np.max(np.abs(x_d @ c_c - y_d[:, 0])) <= 1e-12 * 0.2

    # z_d against an independent high-accuracy solution of b1 z' + b0 z = b0 y_d, segment by segment
    # (y_d is smooth inside a segment; z is continuous across the boundaries).
    times = np.arange(ticks + 1) * T_u
    z_ref = np.full(ticks, np.nan)
    z0 = trajectory.start_value
    for segment in trajectory.segments:
        first = round(segment.t_start / T_u)
        last = min(round(segment.t_end / T_u), ticks) if math.isfinite(segment.t_end) else ticks
        t_eval = times[first:last + 1]  # ticks of the segment plus the next boundary
        solution = solve_ivp(
            lambda t, z, seg=segment: (b0 / b1) * (seg.evaluate(t) - z), (t_eval[0], t_eval[-1]), [z0],
            method="DOP853", t_eval=t_eval, rtol=1e-12, atol=1e-16,
        )
        assert solution.success
        z_ref[first:last] = solution.y[0, :-1]
        z0 = solution.y[0, -1]
    assert np.all(np.isfinite(z_ref))
    scale = np.max(np.abs(z_ref))
    assert scale == pytest.approx(0.2, rel=1e-6)
    assert np.max(np.abs(x_d[:, 0] - z_ref)) <= 1e-9 * scale
    # The filter lags the position by ~ v b1/b0 (~1e-4 m here): z_d = y_d would not pass.
    assert np.max(np.abs(z_ref - y_d[:, 0])) > 1e5 * 1e-9 * scale


def _tf_response(path: SisoPath, f: np.ndarray) -> np.ndarray:
    s = 2j * np.pi * f
    return np.polyval(path.numerator, s) / np.polyval(path.denominator, s)


def test_canonical_realization_reproduces_tracked_and_extra_paths() -> None:
    tracked, omega = _step_stage_path("P_x"), _step_stage_path("omega")
    system, b0 = canonical_realization(tracked, [omega])
    assert system.output_names == ("P_x", "omega")
    f = np.logspace(-1, 3, 50)
    response = system.frequency_response(f)
    for row, path in enumerate((tracked, omega)):
        expected = _tf_response(path, f)
        assert np.max(np.abs(response[:, row, 0] - expected) / np.abs(expected)) <= 1e-9
    # Structure of 000 eq. (2.15) and (2.17).
    a4, a3, a2, a1, a0 = tracked.denominator
    b1, b0_printed = np.trim_zeros(tracked.numerator, "f")
    bw3, bw2, bw1, _ = omega.numerator
    assert b0 == pytest.approx(b0_printed, rel=1e-15)
    np.testing.assert_allclose(system.A[3], [-a0 / a4, -a1 / a4, -a2 / a4, -a3 / a4], rtol=1e-14, atol=0)
    np.testing.assert_array_equal(system.A[:3], np.eye(4)[1:])
    np.testing.assert_allclose(system.B[:, 0], [0, 0, 0, b0 / a4], rtol=1e-14, atol=0)
    np.testing.assert_allclose(system.C[0], [1.0, b1 / b0, 0, 0], rtol=1e-14, atol=0)
    np.testing.assert_allclose(system.C[1], [0.0, bw1 / b0, bw2 / b0, bw3 / b0], rtol=1e-14, atol=0)


def test_canonical_realization_matches_the_physical_model() -> None:
    """The canonical form and the physical-coordinates model have the same response (same plant)."""
    raw = yaml.safe_load((REPO / "config/plants/step_stage.yaml").read_text())["nominal"]
    physical = step_stage(**{k: float(v) for k, v in raw.items()}).system.select_outputs(["P_x", "omega"])
    canonical, _ = canonical_realization(_step_stage_path("P_x"), [_step_stage_path("omega")])
    f = np.logspace(-1, 3, 50)
    a, b = canonical.frequency_response(f), physical.frequency_response(f)
    assert np.max(np.abs(a - b) / np.abs(b)) <= 1e-9
    assert math.isfinite(float(np.max(np.abs(a))))


# --------------------------------------------------------------------------------------------
# at rest away from zero: no input


def _at_rest_inputs(method: str, position: float) -> float:
    from stage_cell.core.feedforward import MultirateVSPTC

    ff = MultirateVSPTC(_step_stage_path(), [_step_stage_path("omega")], 1 / 6000, 4, method, position)
    reference = {"P_x": np.tile([position, 0.0, 0.0, 0.0, 0.0], (ff.frame_ticks + 1, 1))}
    frames = [ff.frame(reference) for _ in range(5)]
    for frame in frames:
        np.testing.assert_allclose(frame.nominal[:, 0], position, rtol=1e-9)
    return max(float(np.max(np.abs(frame.inputs))) for frame in frames)


def _negligible_torque_Nm() -> float:
    """Rigid-body torque that moves the step stage 1 pm within one frame T_r = 4 T_u (from rest).

    Effective inertia at the motor J_ms + BE M_px (SP/2pi)^2; P_x = (SP/2pi) theta; theta = u T^2 / (2 J_eff).
    """
    raw = yaml.safe_load((REPO / "config/plants/step_stage.yaml").read_text())["nominal"]
    p = {k: float(v) for k, v in raw.items()}
    rho = p["SP_m_per_rev"] / (2 * math.pi)
    inertia = p["J_ms_kg_m2"] + p["BE"] * p["M_px_kg"] * rho**2
    frame_s = 4 / 6000
    return 2 * inertia * 1e-12 / (rho * frame_s**2)


def test_multirate_vsptc_exact_at_rest_at_nonzero_position_needs_no_input() -> None:
    # The plant is at rest at 0.05 m: any input beyond rounding noise would move it.
    assert _at_rest_inputs("exact", 0.05) <= _negligible_torque_Nm()


def test_multirate_vsptc_tustin_at_rest_at_nonzero_position_needs_no_input() -> None:
    # Regression: the Tustin filter state used to start at zero whatever the initial output (~2.5e8 N m at 0.05 m).
    assert _at_rest_inputs("tustin", 0.05) <= _negligible_torque_Nm()


@pytest.mark.parametrize("name", ["step_stage_multirate_vsptc", "gantry_multirate_vsptc", "xthy_mimo_ptc_31",
                                  "xthy_conventional_2", "step_stage_singlerate_vsptc"])
def test_chunked_frames_equal_frame_by_frame(name: str) -> None:
    """The engines compute feedforward in chunks; the chunk path must be the same equations as frame().

    The PTC input u = B^-1 (x_d[i+1] - A x_d[i]) is ill-conditioned in the canonical
    coordinates (raw cond(B) ~ 1e12), so the two evaluation orders may differ in u by
    cond(B) eps; what both must agree on to machine precision is what the plant does
    with it: the outputs of the nominal plant driven by each input sequence.
    """
    from stage_cell.blocks.trajectory import TrajectoryBlock
    from stage_cell.core.discretize import zoh
    from stage_cell.scenario import build_feedforward

    scenario = load_scenario(name)
    periods = scenario.periods
    trajectory = TrajectoryBlock(scenario.trajectories, periods.T_u, periods.n_r, scenario.max_trajectory_order)
    chunked, single = build_feedforward(scenario), build_feedforward(scenario)
    count = trajectory.CHUNK_FRAMES
    blocks, frames = [], []
    for chunk in range(2):
        blocks.append(chunked.step_chunk(trajectory.chunk(chunk), count))
        frames.extend(single.step(trajectory.frame(chunk * count + i)) for i in range(count))
    u_chunked = np.vstack([b.inputs for b in blocks])
    u_single = np.vstack([f.inputs for f in frames])
    assert u_chunked.shape == u_single.shape == (2 * count * periods.n_r, scenario.plant.nominal.system.n_inputs)
    plant = zoh(scenario.plant.nominal.system, periods.T_u)

    def outputs(u: np.ndarray) -> np.ndarray:
        x = np.zeros(plant.n_states)
        y = []
        for row in u:
            y.append(plant.C @ x)
            x = plant.A @ x + plant.B @ row
        return np.array(y)

    y_chunked, y_single = outputs(u_chunked), outputs(u_single)
    scale = np.max(np.abs(y_single), axis=0)
    scale[scale == 0] = 1.0
    absolute = np.max(np.abs(y_chunked - y_single), axis=0)
    tracked = [plant.output_index(axis) for axis in scenario.tracked_outputs]
    # Tracked outputs to machine precision of the largest tracked signal (x_m and a theta_y that
    # stays near zero share one SI scale); internal speeds (motor speed, velocities), which react
    # to the ill-determined high-frequency part of u, to 1e-9 of their own scale.
    assert np.all(absolute[tracked] <= 1e-12 * np.max(scale[tracked])), absolute
    assert np.all(absolute / scale <= 1e-9), absolute / scale
    assert np.max(np.abs(u_chunked - u_single)) <= 1e-6 * np.max(np.abs(u_single))
    nominal_chunked = np.vstack([b.nominal for b in blocks])
    nominal_single = np.vstack([f.nominal for f in frames])
    nominal_scale = np.max(np.abs(nominal_single), axis=0)
    nominal_scale[nominal_scale == 0] = 1.0
    assert np.all(np.max(np.abs(nominal_chunked - nominal_single), axis=0) <= 1e-9 * nominal_scale)
