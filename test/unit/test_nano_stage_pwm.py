"""The Nano-stage on its inverter (000 Ch. 5): the dq model, and a truth at pulse level or the PWM hold itself."""

from __future__ import annotations

import math
from dataclasses import replace
from fractions import Fraction

import numpy as np
import pytest

from stage_cell.blocks.plant import PlantBlock, StepDisturbance
from stage_cell.config import ConfigError
from stage_cell.core.discretize import pwm_hold
from stage_cell.core.lti import StateSpace
from stage_cell.core.models import pwm_q_axis_model
from stage_cell.plants import load_plant, truth_model

T_U = Fraction(1, 5000)  # 000 Sec. 5.2: the carrier period, 0.2 ms
V_DC = 60.0


def _plant(name: str = "nano_stage_pwm"):  # noqa: ANN202 - PlantConfig
    return load_plant(name)


def test_the_model_is_table_5_1s_motor_with_g_vib_and_its_transfer_functions() -> None:
    """The state space against its own transfer functions (eq. (5.7) and (5.9) per volt of the average
    ``V_dc dT / T_u``, and G_vib of eq. (5.12) on y), and against eq. (5.8)-(5.10)'s q-axis model."""
    plant = _plant()
    system = plant.nominal.system
    assert system.input_names == ("dT_d_s", "dT_q_s") and system.output_names == ("y", "i_d", "i_q")
    f = np.array([0.5, 50.0, 669.96, 689.9, 2000.0])
    response = system.frequency_response(f)
    s = 2j * np.pi * f
    for (output, input_name), (num, den) in plant.nominal.transfer_functions.items():
        expected = np.polyval(num, s) / np.polyval(den, s)
        got = response[:, system.output_index(output), system.input_names.index(input_name)]
        np.testing.assert_allclose(got, expected, rtol=1e-9)
    p = plant.nominal_parameters
    q_axis = pwm_q_axis_model(p["L_H"], p["R_ohm"], p["M_kg"], p["B_N_s_per_m"], p["K_t_N_per_A"],
                              p["K_e_V_s_per_m"])
    volts = p["V_dc_V"] / p["carrier_period_s"]
    g_vib = (0.9429 * s**2 + 32.53 * s + 1.772e7) / (s**2 + 33.5 * s + 1.772e7)
    q = q_axis.frequency_response(f)
    np.testing.assert_allclose(response[:, 0, 1], q[:, 0, 0] * volts * g_vib, rtol=1e-9)  # y / dT_q
    np.testing.assert_allclose(response[:, 2, 1], q[:, 1, 0] * volts, rtol=1e-9)  # i_q / dT_q
    # the d axis is R-L only and moves nothing: i_d / dT_d = (V_dc / T_u) / (L s + R), y / dT_d = 0
    np.testing.assert_allclose(response[:, 1, 0], volts / (p["L_H"] * s + p["R_ohm"]), rtol=1e-9)
    assert np.all(response[:, 0, 0] == 0)


def test_a_pwm_hold_truth_steps_as_eq_5_3_with_e_v_dc() -> None:
    """``hold: pwm``: the truth's step is :func:`pwm_hold` of the per-volt model with ``E = V_dc`` (eq. (5.4)),
    so it is linear (the fused loop may take it) and differs from the averaged ZOH; nano_stage_pwm_hold has no
    resonance (G_vib's zeros on its poles): y is the position."""
    plant = _plant("nano_stage_pwm_hold")
    truth = truth_model(plant, T_U)
    block = PlantBlock(truth, float(T_U))
    system = plant.truth.system
    per_volt = StateSpace(system.A, system.B * (float(T_U) / V_DC), system.C, system.D)
    expected = pwm_hold(per_volt, float(T_U), V_DC)
    np.testing.assert_allclose(block.step_matrix[:, 6:], expected.B, rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(block.step_matrix[:, :6], expected.A, rtol=1e-12, atol=1e-300)
    assert block.linear_step() is not None
    averaged = PlantBlock(replace(truth, inverter=None), float(T_U))
    assert not np.allclose(averaged.step_matrix[:, 6:], block.step_matrix[:, 6:], rtol=1e-6)
    np.testing.assert_array_equal(system.C[0], [0, 0, 1, 0, 0, 0])  # y = p


def _advance(block: PlantBlock, rows: list[tuple[float, float]]) -> np.ndarray:
    block.advance(rows)
    return np.asarray(block.state)


def test_the_space_vector_truth_agrees_with_the_pwm_hold_to_the_pulses_third_order() -> None:
    """``hold: svm``: the pattern's segments integrated exactly. For a q switching time ``w`` at angle 0 (the
    reference at 90 degrees, region II) the q voltage is one centred pulse of ``V_dc / sqrt(2)`` over
    ``sqrt(2) w`` (V_3, V_2, V_3), with the volt-seconds of the PWM hold's ``V_dc w``; both are centred, and
    the PWM-hold truth (the same plant, ``hold: pwm``) is eq. (5.3) itself (first order in the width), so
    they differ by the pattern's third-order term ``e^{A T/2} A^2 b E_2 w_2^3 / 24`` alone (checked to 1 %);
    the d voltages of V_3, V_2, V_3 cancel to second order. Over a 40-period move the
    position of the two truths differs by a small fraction of the motion."""
    from scipy.linalg import expm

    truth = replace(truth_model(_plant(), T_U), quantization=())
    assert truth.inverter is not None and truth.inverter.hold == "svm"
    svm = PlantBlock(truth, float(T_U))
    pwm = PlantBlock(replace(truth, inverter=replace(truth.inverter, hold="pwm")), float(T_U))  # the same plant
    assert svm.linear_step() is None and svm.modifies_input
    width = 0.05 * float(T_U)
    x_svm, x_pwm = _advance(svm, [(0.0, width)]), _advance(pwm, [(0.0, width)])
    system = _plant().truth.system
    A, b_per_volt = system.A, system.B[:, 1] * (float(T_U) / V_DC)
    third = expm(A * float(T_U) / 2) @ A @ A @ b_per_volt
    predicted = third * (V_DC / math.sqrt(2)) * (math.sqrt(2) * width) ** 3 / 24
    np.testing.assert_allclose((x_svm - x_pwm)[1:4], predicted[1:4], rtol=1e-2)  # i_q, p, v
    assert abs(x_svm[0]) < 1e-3 * abs(x_pwm[1])  # i_d: what V_3, V_2, V_3's d voltages leave
    svm.reset(), pwm.reset()
    rows = [(0.0, 0.3 * float(T_U) * math.sin(2 * math.pi * k / 40)) for k in range(40)]
    y_svm = [svm.measure()[0] for _ in [svm.advance([row]) for row in rows]]
    y_pwm = [pwm.measure()[0] for _ in [pwm.advance([row]) for row in rows]]
    motion = max(abs(v) for v in y_pwm)
    assert motion > 1e-7
    assert max(abs(a - b) for a, b in zip(y_svm, y_pwm, strict=True)) < 1e-2 * motion


def test_beyond_the_hexagon_the_inverter_saturates_along_the_reference() -> None:
    """A q switching time of a whole period is beyond the hexagon (its edge is ``T_u / sqrt(2)`` at 90 degrees):
    the truth applies the reference scaled onto the hexagon, as an inverter would, and goes on."""
    truth = replace(truth_model(_plant(), T_U), quantization=())
    full, edge = PlantBlock(truth, float(T_U)), PlantBlock(truth, float(T_U))
    np.testing.assert_allclose(_advance(full, [(0.0, float(T_U))]),
                               _advance(edge, [(0.0, float(T_U) / math.sqrt(2))]), rtol=1e-9, atol=1e-300)
    _, applied = PlantBlock(truth, float(T_U)).advance([(0.0, float(T_U)), (0.0, 0.1 * float(T_U))])
    assert applied[0] == pytest.approx((0.0, float(T_U) / math.sqrt(2)), rel=1e-12)  # what it could give
    assert applied[1] == (0.0, 0.1 * float(T_U))  # inside the hexagon: as commanded
    with pytest.raises(ValueError, match="tick 1 must be 2 finite values"):
        full.advance([(0.0, math.nan)])


def test_an_inverter_needs_its_carrier_period_as_t_u_and_a_pulse_truth_takes_no_input_additions() -> None:
    with pytest.raises(ConfigError, match=r"truth\.inverter: the carrier period 0\.0002 s is not the cell's T_u"):
        truth_model(_plant(), Fraction(1, 10000))
    truth = truth_model(_plant(), T_U)
    with pytest.raises(ValueError, match="takes no input dead time, disturbances"):
        PlantBlock(replace(truth, disturbances=(StepDisturbance(0, 1, 1e-6),)), float(T_U))
    slave = load_plant("slave_nano_stage")  # a current-driven stage: no switching times to pulse
    with pytest.raises(ConfigError, match="model has no V_dc_V and carrier_period_s"):
        truth_model(replace(slave, truth_spec=replace(slave.truth_spec, inverter=("svm", 0.0))), T_U)


def test_the_multirate_pwm_ptc_tracks_exactly_at_frames_on_the_pwm_hold_and_not_on_the_pulses() -> None:
    """000 Sec. 5.4: the multirate PTC designed on the PWM-hold model (``multirate_pwm_ptc``, n = 3: T_r = 3 T_u)
    on a truth that is eq. (5.3) itself tracks the 1 um move at every frame to 1e-12 of the stroke (predicted:
    PTC is exact on its model). On the space-vector truth the pulses' third-order terms and G_vib leave a
    frame error, reported here, not hidden: nanometres on the micrometre move."""
    from stage_cell.engine.offline import run_offline
    from stage_cell.scenario import load_scenario

    scenario = load_scenario("nano_pwm_proposed_hold_ff")
    assert scenario.blocks["feedforward"].period_ticks == 3
    run = run_offline(scenario)
    stroke = 1e-6
    assert run.metrics()["y"].max_error_at_frames < 1e-12 * stroke
    # the d axis's block reads the same feedforward, which gives no u_o on d: its input is 0 throughout, and
    # so is i_d; the q switching time stays inside the carrier (24 V of the 42 V linear range at most)
    inputs = run.signals["inputs"]
    assert not np.any(inputs[:, 0]) and not np.any(run.signals["outputs"][:, 1])
    assert 0 < np.max(np.abs(inputs[:, 1])) < float(T_U) / math.sqrt(2)
    on_pulses = load_scenario("nano_pwm_proposed_hold_ff")
    instance = on_pulses.plants["stage"]
    pulses = replace(truth_model(_plant(), T_U), quantization=())
    on_pulses.plants["stage"] = replace(instance, truth=pulses)
    frame_error = run_offline(on_pulses).metrics()["y"].max_error_at_frames
    assert 1e-12 * stroke < frame_error < 0.1 * stroke, frame_error


def test_the_vsf_on_u_o_takes_the_670_hz_residual_out_of_the_move() -> None:
    """000 Sec. 5.5-5.6: without the VSF the position rings at G_vib's resonance after the move ("residual
    vibrations exist in all methods because of resonance mode at 670 Hz", Spec. 2); with ``VSF[z] = G_vib^-1``
    (Tustin prewarped at 670 Hz) in series on u_o the ring is gone to what the pulses and the 1 nm encoder
    leave. Measured: 11.7 nm after the move (its spectrum peaks at the 670 Hz bin) against 1.2 nm with the VSF.
    The filtered u_o is the plain one through VSF[z], its state kept across frames."""
    from stage_cell.analysis import error_spectrum
    from stage_cell.core.vibration_filter import NANO_STAGE_G_VIB, SecondOrderPair, vibration_suppression_filter
    from stage_cell.engine.offline import run_offline
    from stage_cell.scenario import load_scenario

    runs = {n: run_offline(load_scenario(n)) for n in ("nano_pwm_proposed_ff", "nano_pwm_proposed_vsf_ff")}
    after = {}
    for name, run in runs.items():
        t = run.ticks * run.tick_period_s
        after[name] = run.error("y")[t >= 0.002]  # t_d = 2 ms
    plain, filtered = after["nano_pwm_proposed_ff"], after["nano_pwm_proposed_vsf_ff"]
    frequencies, amplitude = error_spectrum(plain, float(T_U))
    peak = frequencies[1:][np.argmax(amplitude[1:])]
    assert abs(peak - 670.0) <= frequencies[1] and np.max(np.abs(plain)) > 5e-9, (peak, np.max(np.abs(plain)))
    assert np.max(np.abs(filtered)) < 0.2 * np.max(np.abs(plain))
    vsf = vibration_suppression_filter(SecondOrderPair(*NANO_STAGE_G_VIB), float(T_U), 670.0)
    u_plain = runs["nano_pwm_proposed_ff"].signals["ff_inputs"][:, 1]
    x, expected = np.zeros(vsf.n_states), []
    for u in u_plain:
        expected.append(float((vsf.C @ x + vsf.D[:, 0] * u)[0]))
        x = vsf.A @ x + vsf.B[:, 0] * u
    np.testing.assert_allclose(runs["nano_pwm_proposed_vsf_ff"].signals["ff_inputs"][:, 1], expected,
                               rtol=1e-12, atol=1e-12 * np.max(np.abs(u_plain)))


def test_a_vsf_on_a_plant_without_g_vib_is_refused_naming_the_block(tmp_path) -> None:  # noqa: ANN001
    from pathlib import Path

    import yaml

    from stage_cell.scenario import load_scenario

    root = Path(__file__).resolve().parents[2]
    data = yaml.safe_load((root / "config" / "scenarios" / "step_stage_multirate_vsptc.yaml").read_text())
    data["feedforward"]["vibration_suppression_filter"] = {"prewarp_hz": 70.0}
    path = tmp_path / "vsf.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"feedforward.*no resonance factor \(G_vib\)"):
        load_scenario(str(path))


def test_with_the_position_current_cascade_specs_1_and_2_are_within_100_nm_and_the_vsf_ends_the_ring() -> None:
    """000 Sec. 5.6 with the cascade of Fig. 5.6 (PID 100 Hz around the 1 kHz PI current loop, on the errors
    against the nominal y_o, i_o), on the pulse-level truth: Spec. 1 (20 ms) and Spec. 2 (2 ms) within the 100 nm
    tolerance after t_d (predicted); Spec. 2 rings at 670 Hz after the move (15 nm), and with the VSF on u_o (the
    nominal current filtered alike, so that the current loop keeps the filter's input) the ring drops to 3 nm."""
    from stage_cell.analysis import error_spectrum
    from stage_cell.engine.offline import run_offline
    from stage_cell.scenario import load_scenario

    after = {}
    for name, t_d in (("nano_pwm_proposed_spec1", 0.02), ("nano_pwm_proposed_spec2", 0.002),
                      ("nano_pwm_proposed_vsf_spec2", 0.002)):
        run = run_offline(load_scenario(name))
        metrics = run.metrics()["y"]
        assert metrics.settling_time is not None and metrics.settling_time == 0.0, (name, metrics)
        t = run.ticks * run.tick_period_s
        after[name] = run.error("y")[t >= t_d]
        assert np.max(np.abs(after[name])) < 1e-7, name
    ring = after["nano_pwm_proposed_spec2"]
    frequencies, amplitude = error_spectrum(ring, float(T_U))
    assert abs(frequencies[1:][np.argmax(amplitude[1:])] - 670.0) <= frequencies[1]
    assert np.max(np.abs(after["nano_pwm_proposed_vsf_spec2"])) < 0.35 * np.max(np.abs(ring))


def test_the_pulse_stepper_in_eigencoordinates_equals_the_matrix_exponential_of_each_segment() -> None:
    """The space-vector truth steps a period in the eigenbasis of A (distinct eigenvalues, checked); the
    augmented matrix exponential per segment (its fallback) gives the same state to 1e-11 relative."""
    from stage_cell.blocks.plant import _PulseSteps

    truth = truth_model(_plant(), T_U)
    fast, exact = (_PulseSteps(truth.system, truth.inverter, float(T_U)) for _ in range(2))
    assert fast._eigen is not None
    exact._eigen = None
    x = np.array([0.01, 0.05, 2e-7, 1e-4, 1e-9, 3e-6])
    for u in [(0.0, 3e-5), (2e-5, -4e-5), (-1e-5, 1e-5), (0.0, 0.0), (1e-4, 1e-4)]:
        np.testing.assert_allclose(fast.step(x, u)[0], exact.step(x, u)[0], rtol=1e-11,
                                   atol=1e-11 * np.max(np.abs(x)))


def test_sec_5_6_the_more_precise_model_the_better_transient_and_proposed_plus_vsf_best() -> None:
    """000 Sec. 5.6 with the three feedforwards on the pulse-level truth, the cascade of Fig. 5.6 (its current
    loop first order at 1 kHz at the samples) and 1 um moves (chosen A_ref), predicted:

    - Spec. 1 (20 ms): all within 100 nm; "Proposed" best in transient: max error 0.46 nm (Proposed) <
      0.56 (Conventional 2) < 2.75 nm (Conventional 1);
    - Spec. 2 (2 ms): the same order, 15 < 29 < 143 nm: "considering more precise plant model, the transient
      response is better". Conventional 1 is *not* within 100 nm (the text's simulation says all are): it
      is back within 1.4 ms after t_d. Its error scales with the chosen stroke (0.7 um would be 100 nm);
    - the ring of G_vib's resonance in the residual after t_d of every method (the 700 Hz bin of the 10 ms
      window, the one nearest 670 Hz: 9-11 nm; the strongest line of Proposed and Conventional 2, while
      Conventional 1's is its 100 Hz settling), down by more than 5 x with the VSF, and "Proposed + VSF" the
      best of all (3.0 nm)."""
    from stage_cell.analysis import error_spectrum
    from stage_cell.engine.offline import run_offline
    from stage_cell.scenario import load_scenario

    def figures(name: str, t_d: float) -> tuple[float, float, float | None, float]:
        run = run_offline(load_scenario(name))
        error = run.error("y")
        after = error[run.ticks * run.tick_period_s >= t_d]
        frequencies, amplitude = error_spectrum(after, float(T_U))
        ring = float(amplitude[np.argmin(np.abs(frequencies - 670.0))])
        return float(np.max(np.abs(error))), float(np.max(np.abs(after))), run.metrics()["y"].settling_time, ring

    spec1 = {m: figures(f"nano_pwm_{m}_spec1", 0.02) for m in ("conv1", "conv2", "proposed")}
    assert all(max_error < 1e-7 for max_error, *_ in spec1.values()), spec1
    assert spec1["proposed"][0] < spec1["conv2"][0] < spec1["conv1"][0], spec1
    spec2 = {m: figures(f"nano_pwm_{m}_spec2", 0.002) for m in ("conv1", "conv2", "proposed", "conv2_vsf",
                                                                  "proposed_vsf")}
    assert spec2["proposed"][0] < spec2["conv2"][0] < spec2["conv1"][0], spec2
    assert spec2["proposed"][0] < 1e-7 and spec2["conv2"][0] < 1e-7 < spec2["conv1"][0], spec2
    assert spec2["conv1"][2] is not None and 0 < spec2["conv1"][2] < 0.002, spec2["conv1"]  # back within 100 nm
    for method in ("proposed", "conv2", "conv1"):  # the ring is in every method's residual: 9-11 nm
        assert spec2[method][3] > 5e-9, (method, spec2[method])
    for method in ("proposed", "conv2"):
        assert spec2[f"{method}_vsf"][3] < spec2[method][3] / 5, (method, spec2[method], spec2[f"{method}_vsf"])
    assert min(spec2, key=lambda m: spec2[m][0]) == "proposed_vsf", spec2


def test_the_inverter_dead_time_takes_its_volt_seconds_against_the_phase_currents() -> None:
    """000 Sec. 5.7's dead-time effect as a truth addition (``truth_additions: {inverter_dead_time_s: ...}``):
    with i_q > 0 at angle 0 (phase v sources the current, phase u carries none) a q switching time in region II
    switches legs u and v; leg v loses ``t_d`` of high time, so the period applies ``dT_q - t_d / sqrt(2)`` on q
    and ``+ t_d / sqrt(6)`` on d: the same state as the truth without dead time given those switching times, to
    the error's place in the period (spread over it here, at the legs' edges in the inverter: 0.5 % of the
    effect). A plant file without an inverter refuses the addition."""
    from stage_cell.blocks.plant import _PulseSteps

    truth = truth_model(_plant(), T_U)
    dead = 2e-6
    with_dead = replace(truth.inverter, dead_time_s=dead)
    x = np.zeros(6)
    x[1] = 1.0  # i_q = 1 A
    steps, plain = _PulseSteps(truth.system, with_dead, float(T_U)), _PulseSteps(truth.system, truth.inverter,
                                                                                 float(T_U))
    w = 0.2 * float(T_U)
    got = steps.step(x, (0.0, w))[0]
    expected = plain.step(x, (dead / math.sqrt(6), w - dead / math.sqrt(2)))[0]
    effect = plain.step(x, (0.0, w))[0] - expected
    assert abs(effect[1]) > 1e-3  # the dead time moves i_q visibly
    # to 2 % of the effect: the error is spread over the period, not at the legs' edges (0.5 % here)
    np.testing.assert_allclose(got[:2], expected[:2], rtol=0, atol=2e-2 * np.max(np.abs(effect[:2])))
    # the current's sign decides: i_q < 0 gains the time
    x[1] = -1.0
    gained = plain.step(x, (-dead / math.sqrt(6), w + dead / math.sqrt(2)))[0]
    np.testing.assert_allclose(steps.step(x, (0.0, w))[0][:2], gained[:2], rtol=0,
                               atol=2e-2 * np.max(np.abs(effect[:2])))
    with pytest.raises(ConfigError, match="a dead time needs an inverter"):
        truth_model(load_plant("slave_nano_stage"), T_U, additions=replace(_plant().truth_spec, inverter=None,
                                                                           inverter_dead_time_s=dead))


def test_a_wrapped_feedforward_hands_its_methods_attributes_on_and_copies() -> None:
    """The VSF and the current-reference wrappers hand attributes on to the method they hold, and copy like any
    object (before holding one, an attribute they lack is an AttributeError, which ``copy`` relies on)."""
    import copy

    from stage_cell.scenario import load_scenario

    scenario = load_scenario("nano_pwm_conv2_vsf_spec2")
    block = scenario.build("feedforward")
    method = block.method
    assert type(method).__name__ == "SeriesFilteredFeedforward" and type(method.method).__name__ == "InputAsNominal"
    assert method.nominal_names == ("y", "i_q", "i_d") and method.frame_ticks == 3
    twin = copy.deepcopy(method)
    assert twin.frame_ticks == 3 and twin.nominal_names == method.nominal_names
