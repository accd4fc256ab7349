"""000 Ch. 6 in the cell: the PMSM drive's current and speed loops (offline engine; ROS: test_cell_equivalence).

What is predicted here and what was chosen: the drive is Table 6.1's; the references' amplitudes, the speed
profile, the encoder resolution, the truth's parameter errors and the one-sample computation delay are chosen
(the scenario and plant files say so). Every figure asserted below is a prediction of the equations (eq. (6.2),
(6.5)-(6.7), (6.10), (6.12)-(6.14)) or of the text's sentences; none was fitted to a value of the text.
"""

from __future__ import annotations

import cmath
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from stage_cell.blocks.servo import ABSENT, error_expression
from stage_cell.config import ConfigError
from stage_cell.core import pmsm
from stage_cell.engine.offline import run_offline
from stage_cell.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
NOMINAL = pmsm.PmsmParameters()


def _variant(tmp_path: Path, name: str, plants: dict | None = None, blocks: dict | None = None,
             **top: object) -> Path:
    """``name`` with some keys of its plants, blocks or top level replaced, as a file of its own."""
    data = yaml.safe_load((ROOT / "config" / "scenarios" / f"{name}.yaml").read_text())
    for key, value in (plants or {}).items():
        data["plants"][key].update(value)
    for key, value in (blocks or {}).items():
        data["blocks"][key].update(value)
    data.update(top)
    path = tmp_path / f"{name}_variant.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _run(path: Path | str) -> object:
    return run_offline(load_scenario(str(path))).only


def _signal(run: object, group: str, name: str) -> np.ndarray:
    return run.signals[group][:, run.names[group].index(name)]


# --------------------------------------------------------------------------------------------------
# the cascade controller (pure math)


def _response(system: object, z: complex) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` of a discrete system at ``z``, one column per input."""
    n = system.A.shape[0]
    return (system.C @ np.linalg.solve(z * np.eye(n) - system.A, system.B) + system.D)[0]


def _pi(controller: object, z: complex) -> complex:
    return complex(_response(controller, z)[0])


@pytest.mark.parametrize("speed_pi", pmsm.SPEED_PIS)
def test_the_cascade_is_the_speed_pi_around_the_current_pi_with_the_decoupling(speed_pi: str) -> None:
    """000 Fig. 6.5: ``v = C_i (e_i + C_w e_w) - K_e e_w``, each PI as designed alone (eq. (6.2), (6.10)/(6.18))."""
    T = 140e-6
    cascade = pmsm.cascade_controller(NOMINAL, 100.0, T, 10.0, speed_pi)
    assert cascade.input_names == ("current_error", "speed_error") and cascade.output_names == (pmsm.VOLTAGE,)
    current = pmsm.current_pi(NOMINAL, 100.0, T)
    speed = (pmsm.speed_pi_cancelling(NOMINAL, 10.0, T) if speed_pi == "cancelling"
             else pmsm.speed_pi_placed(NOMINAL, 10.0, T))
    for f in (1.0, 37.0, 900.0):
        z = cmath.exp(2j * math.pi * f * T)
        from_current, from_speed = _response(cascade, z)
        c_i, c_w = _pi(current, z), _pi(speed, z)
        assert from_current == pytest.approx(c_i, rel=1e-9)
        assert from_speed == pytest.approx(c_i * c_w - NOMINAL.K_e_V_s_per_rad, rel=1e-9)


def test_the_encoder_speed_is_the_two_sample_difference_two_samples_late_and_the_delay_a_sample() -> None:
    """000 Sec. 6.4.3: ``w = (theta[k-1] - theta[k-3]) / (2 T)`` against ``w_o[k-2]``; the computation delay
    multiplies every path by ``z^-1``."""
    T = 140e-6
    direct = pmsm.cascade_controller(NOMINAL, 100.0, T, 10.0)
    encoder = pmsm.cascade_controller(NOMINAL, 100.0, T, 10.0, encoder=True, delay_samples=1)
    assert encoder.input_names == ("current_error", "nominal_speed", "angle_error")
    for f in (2.0, 300.0, 3000.0):
        z = cmath.exp(2j * math.pi * f * T)
        from_current, from_speed = _response(direct, z)
        got = _response(encoder, z)
        assert got[0] == pytest.approx(from_current / z, rel=1e-9)
        assert got[1] == pytest.approx(from_speed * z**-3, rel=1e-9)  # w_o two samples late, then the delay
        assert got[2] == pytest.approx(from_speed * (z**-1 - z**-3) / (2 * T) / z, rel=1e-9)


def test_the_current_loop_alone_has_no_speed_pi_and_no_speed_input_without_decoupling() -> None:
    alone = pmsm.cascade_controller(NOMINAL, 100.0, 2e-4, decoupling=False)
    assert alone.input_names == ("current_error",)
    z = cmath.exp(2j * math.pi * 50.0 * 2e-4)
    assert _response(alone, z)[0] == pytest.approx(_pi(pmsm.current_pi(NOMINAL, 100.0, 2e-4), z), rel=1e-12)
    with pytest.raises(ValueError, match="0 or 1 sample"):
        pmsm.cascade_controller(NOMINAL, 100.0, 2e-4, delay_samples=2)


def test_an_error_reads_either_side_alone_but_not_neither() -> None:
    assert error_expression(2, 1) == "nominal[2] - measured[1]"
    assert error_expression(ABSENT, 1, "y") == "-y[1]"
    assert error_expression(0, ABSENT) == "nominal[0]"
    with pytest.raises(ValueError):
        error_expression(ABSENT, ABSENT)


# --------------------------------------------------------------------------------------------------
# the current loop (000 Sec. 6.3)


@pytest.mark.parametrize("reference", ["sine", "step"])
def test_the_single_rate_feedforward_tracks_the_current_at_every_sample_on_the_nominal_drive(
        tmp_path: Path, reference: str) -> None:
    """000 eq. (6.7): ``y_d[k] = y[k]`` in single rate, at every sample (not only at frames), with the 100 Hz
    feedback and the decoupling idle on the nominal drive; the reference moves by its full 0.5 A."""
    run = _run(_variant(tmp_path, f"pmsm_current_2dof_{reference}", plants={"drive": {"truth": "nominal"}}))
    error = run.error(pmsm.CURRENT)
    assert np.ptp(_signal(run, "reference", pmsm.CURRENT)) > 0.49  # the step reaches 0.5 (1 - e^-20)
    assert np.max(np.abs(error)) <= 1e-12 * 0.5, np.max(np.abs(error))
    assert np.max(np.abs(_signal(run, "outputs", pmsm.SPEED))) > 1.0  # the shaft turns: the back-EMF is there


def _steady_sine(run: object, frequency_hz: float, amplitude: float, start_s: float, end_s: float) -> complex:
    """The current's 100 Hz phasor over ``[start_s, end_s)`` per unit of the reference (least squares, with an
    offset and a drift for the shaft's slow mode)."""
    t = run.ticks * run.tick_period_s
    keep = (t >= start_s) & (t < end_s)
    w = 2 * math.pi * frequency_hz
    basis = np.column_stack([np.sin(w * t[keep]), np.cos(w * t[keep]), np.ones(keep.sum()), t[keep]])
    coefficients, *_ = np.linalg.lstsq(basis, _signal(run, "outputs", pmsm.CURRENT)[keep], rcond=None)
    assert np.max(np.abs(basis @ coefficients - _signal(run, "outputs", pmsm.CURRENT)[keep])) < 1e-4 * amplitude
    return complex(coefficients[0], coefficients[1]) / amplitude


@pytest.mark.parametrize("delay", [0, 1])
def test_the_100_hz_feedback_attenuates_and_delays_the_100_hz_sine_as_its_loop_with_the_dead_time_predicts(
        tmp_path: Path, delay: int) -> None:
    """000 Sec. 6.3.3: "a delay of 45 degrees and an attenuation of 3 dB" at 100 Hz with a 100 Hz loop, its
    continuous figure (eq. (6.3): -3.01 dB, -45 deg). Sampled at 5 kHz, the ZOH's half sample and the computation
    delay of ``d`` samples act as a dead time ``(d + 1/2) T`` in the loop ``w_i e^{-s tau} / s`` (eq. (6.2)
    cancels the winding's pole): with d = 1, -2.11 dB / -50.4 deg; with d = 0, -2.73 dB / -46.8 deg. The
    simulated sine (nominal drive, decoupled back-EMF) gives those, not the continuous ones."""
    run = _run(_variant(tmp_path, "pmsm_current_fb100_sine", plants={"drive": {"truth": "nominal"}},
                        blocks={"current_loop": {"computation_delay_samples": delay}}))
    gain = _steady_sine(run, 100.0, 0.5, 0.02, 0.05)
    s, w_i, tau = 2j * math.pi * 100.0, 2 * math.pi * 100.0, (delay + 0.5) * 2e-4
    loop = w_i / s * cmath.exp(-s * tau)
    predicted = loop / (1 + loop)
    db, deg = 20 * math.log10(abs(gain)), math.degrees(cmath.phase(gain))
    assert db == pytest.approx(20 * math.log10(abs(predicted)), abs=0.01)
    assert deg == pytest.approx(math.degrees(cmath.phase(predicted)), abs=0.1)
    assert abs(db + 3.0103) > 0.2 and abs(deg + 45.0) > 1.0  # the sampling and the delay are what is seen


def test_the_2dof_system_at_5_khz_tracks_at_least_as_well_as_the_1_khz_feedback_at_10_khz() -> None:
    """000 Sec. 6.3.3: "comparable or better", on both references, on the truth with the chosen parameter errors
    (R + 20 %, L - 10 %, J + 10 %: the feedforward is not exact there)."""
    for reference in ("sine", "step"):
        two_dof = _run(f"pmsm_current_2dof_{reference}").metrics()[pmsm.CURRENT].max_error
        fast = _run(f"pmsm_current_fb1000_{reference}").metrics()[pmsm.CURRENT].max_error
        slow = _run(f"pmsm_current_fb100_{reference}").metrics()[pmsm.CURRENT].max_error
        assert 1e-4 < two_dof <= fast < slow, (reference, two_dof, fast, slow)


def test_the_1_khz_current_pi_with_a_sample_of_delay_diverges_at_a_5_khz_carrier(tmp_path: Path) -> None:
    """000 Sec. 6.3.3: "A bandwidth of 1000 Hz ... cannot be practically achieved for a system with 5-kHz carrier":
    its loop with the computation delay has a pole outside the unit circle at 5 kHz, inside at 10 kHz
    (:func:`stage_cell.core.pmsm.current_loop_poles`), and the cell's run at 5 kHz diverges."""
    assert max(abs(pmsm.current_loop_poles(NOMINAL, 1000.0, 2e-4, 1))) > 1.0
    assert max(abs(pmsm.current_loop_poles(NOMINAL, 1000.0, 1e-4, 1))) < 1.0
    periods = {"T_r_s": 0.0002}
    path = _variant(tmp_path, "pmsm_current_fb1000_sine", periods={"T_u_s": 0.0002},
                    blocks={"trajectory": periods, "reference": periods, "current_loop": {"T_y_s": 0.0002}})
    error = _run(path).error(pmsm.CURRENT)
    assert not np.all(np.abs(error) < 1e3)
    assert np.max(np.abs(_run("pmsm_current_fb1000_sine").error(pmsm.CURRENT))) < 0.1


# --------------------------------------------------------------------------------------------------
# the speed loop (000 Sec. 6.4)


def test_the_single_rate_inverse_of_the_speed_path_is_refused_naming_its_almost_unstable_zero(tmp_path: Path) -> None:
    """000 Sec. 6.4: the ZOH model of eq. (6.8) at 140 us has its zero at -0.9978; a single-rate inverse would ring
    at the Nyquist frequency, so the feedforward block refuses it with that reason."""
    periods = {"T_r_s": 0.00014}
    path = _variant(tmp_path, "pmsm_speed_ptc", blocks={"trajectory": periods,
                                                        "feedforward": {**periods, "method": "singlerate_ptc"}})
    with pytest.raises(ConfigError) as raised:
        run_offline(load_scenario(str(path)))
    message = str(raised.value)
    assert "blocks.feedforward" in message and "-0.9978" in message and "Nyquist" in message


def test_the_multirate_speed_ptc_tracks_at_frames_on_the_nominal_drive(tmp_path: Path) -> None:
    """000 Sec. 6.4.2: PTC with T_u = T_y = T_r / 2 on eq. (6.12), the nominal current i_o of eq. (6.14) into the
    cascade: perfect tracking at the frames (<= 1e-12 of the 100 rad/s profile) with the speed measured; with the
    encoder's two-sample difference the feedback sees that difference's error and the speed stays within 1e-3."""
    exact = _run(_variant(tmp_path, "pmsm_speed_ptc", plants={"drive": {"truth": "nominal"}},
                          blocks={"servo": {"speed_measurement": "speed"}}))
    metrics = exact.metrics()[pmsm.SPEED]
    assert np.ptp(_signal(exact, "reference", pmsm.SPEED)) == pytest.approx(100.0, rel=1e-12)
    assert metrics.max_error_at_frames <= 1e-12 * 100.0, metrics.max_error_at_frames
    nominal_current = _signal(exact, "nominal", pmsm.CURRENT)
    assert np.max(np.abs(nominal_current - _signal(exact, "outputs", pmsm.CURRENT))) < 1e-9
    encoder = _run(_variant(tmp_path, "pmsm_speed_ptc", plants={"drive": {"truth": "nominal"}}))
    assert 1e-6 < encoder.metrics()[pmsm.SPEED].max_error < 1e-3


def test_the_speed_ptc_errs_far_less_than_the_cascade_on_the_same_profile() -> None:
    """000 Sec. 6.4.3, Fig. 6.6: "The proposed system shows better performances": on the truth with the chosen
    errors and the 20-bit encoder, the PTC's largest speed error is below a tenth of the cascade's."""
    ptc = _run("pmsm_speed_ptc").metrics()[pmsm.SPEED].max_error
    cascade = _run("pmsm_speed_cascade").metrics()[pmsm.SPEED].max_error
    assert ptc < cascade / 10, (ptc, cascade)


def test_the_feedforward_designs_on_scaled_parameters_and_names_a_wrong_one(tmp_path: Path) -> None:
    """``design_model`` (000 Sec. 6.4.4): factor 1 is the plant's own design, bit for bit; K_t x 0.5 (with K_e)
    changes the error; an unknown parameter is named."""
    base = _run("pmsm_speed_ptc")
    same = _run(_variant(tmp_path, "pmsm_speed_ptc", blocks={"feedforward": {"design_model": {
        "parameters": ["J_kg_m2"], "factor": 1.0}}}))
    np.testing.assert_array_equal(same.signals["outputs"], base.signals["outputs"])
    weak = _run(_variant(tmp_path, "pmsm_speed_ptc", blocks={"feedforward": {"design_model": {
        "parameters": ["K_t_N_m_per_A", "K_e_V_s_per_rad"], "factor": 0.5}}}))
    assert weak.metrics()[pmsm.SPEED].max_error > 3 * base.metrics()[pmsm.SPEED].max_error
    with pytest.raises(ConfigError, match=r"design_model\.parameters.*K_x"):
        _run(_variant(tmp_path, "pmsm_speed_ptc", blocks={"feedforward": {"design_model": {
            "parameters": ["K_x"], "factor": 0.5}}}))


def test_the_cascade_refuses_a_plant_that_is_not_the_drive_and_bad_keys(tmp_path: Path) -> None:
    """Its parameters are the drive's (Table 6.1): on the Nano-stage of Ch. 5 it names the block and the model;
    a delay of 2 samples and a speed PI key without a speed loop are named too."""
    path = _variant(tmp_path, "nano_pwm_proposed_ff", blocks={"q_axis": {
        "controller": "pmsm_cascade", "current_output": "i_q", "speed_output": "i_d", "decoupling": False,
        "current_bandwidth_hz": 1000.0}})
    with pytest.raises(ConfigError, match=r"blocks\.q_axis\.controller: pmsm_cascade needs a pmsm_drive plant.*"
                                          r"nano_stage_pwm is a nano_stage_pwm"):
        load_scenario(str(path))
    path = _variant(tmp_path, "pmsm_speed_ptc", blocks={"servo": {"computation_delay_samples": 2}})
    with pytest.raises(ConfigError, match="computation_delay_samples"):
        load_scenario(str(path))
    path = _variant(tmp_path, "pmsm_current_fb100_sine", blocks={"current_loop": {"speed_pi": "placed"}})
    with pytest.raises(ConfigError, match="speed_bandwidth_hz"):
        load_scenario(str(path))
