"""The reference profiles of the PMSM drive chapter (000 Ch. 6): sine, first-order step, cubic move.

000 Sec. 6.3.3: the current references "a sinusoidal wave with a frequency of 100 Hz" and "a
first-order delayed step-type trajectory ... The time constant of the trajectory is equal to 1 ms".
000 Sec. 6.4.3: "The target speed trajectory was set as a third-order polynomial".
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from stage_cell.blocks.trajectory import TickBlockSampler
from stage_cell.config import CONFIG_DIR, ConfigError, Section
from stage_cell.core.trajectory import (
    POINT_TO_POINT_ORDERS,
    Move,
    PiecewisePolynomial,
    PolynomialSegment,
    TickSampler,
    first_order_step,
    hold,
    point_to_point,
    sequence,
    sine,
)
from stage_cell.kinds.trajectory import PROFILE_KINDS, parse_profile
from stage_cell.plants import PlantConfig, load_plant
from stage_cell.scenario import load_scenario

# 000 Sec. 6.3.3: 100 Hz; T_u = 0.2 ms (the carrier period of the PWM plants), a finer 0.1 ms.
SINE = dict(amplitude=2.5, frequency_hz=100.0, cycles=3, offset=0.3, phase_deg=30.0, t_start=0.01)
# 000 Sec. 6.3.3: time constant 1 ms.
STEP = dict(start=0.2, end=1.2, time_constant_s=1e-3, duration_s=0.01, t_start=0.005)
TICKS = [2e-4, 1e-4, 1 / 6000]


def _remainder(x: float, degree: int = 7) -> float:
    """Bound of the Taylor remainder of sin or exp over a step x (scaled): x^(d+1) / (d+1)!."""
    return x ** (degree + 1) / math.factorial(degree + 1)


def _tick_times(traj: PiecewisePolynomial) -> np.ndarray:
    """The segment starts: the ticks t_start + k T_u, the rest segment's start last."""
    return np.array([segment.t_start for segment in traj.segments])


def _joins(traj: PiecewisePolynomial, derivative: int = 0) -> np.ndarray:
    """|left segment at its t_end - next segment at its t_start| at every join."""
    segments = traj.segments
    return np.array([
        abs(float(left.evaluate(left.t_end, derivative)) - float(right.evaluate(right.t_start, derivative)))
        for left, right in zip(segments[:-1], segments[1:], strict=True)
    ])


# --------------------------------------------------------------------------------------------
# sine (000 Sec. 6.3.3)


def _sine_reference(k: np.ndarray | int, T_u: float, derivative: int = 0) -> np.ndarray:
    """offset + A sin(2 pi f k T_u + phase) and its derivatives."""
    omega = 2.0 * math.pi * SINE["frequency_hz"]
    angle = omega * (np.asarray(k) * T_u) + math.radians(SINE["phase_deg"])
    value = SINE["amplitude"] * omega**derivative * np.sin(angle + derivative * math.pi / 2)
    return value + SINE["offset"] if derivative == 0 else value


def _sine(T_u: float) -> PiecewisePolynomial:
    return sine(SINE["amplitude"], SINE["frequency_hz"], SINE["cycles"], T_u, SINE["offset"], SINE["phase_deg"],
                SINE["t_start"])


@pytest.mark.parametrize("T_u", TICKS)
def test_the_sine_is_one_degree_7_segment_per_tick_then_rest(T_u: float) -> None:
    traj = _sine(T_u)
    ticks = round(SINE["cycles"] / SINE["frequency_hz"] / T_u)
    assert len(traj.segments) == ticks + 1
    assert traj.max_degree == 7
    assert all(segment.degree == 7 for segment in traj.segments[:-1])
    assert traj.segments[-1].coefficients == (traj.end_value,)
    assert traj.segments[-1].t_end == math.inf
    starts = _tick_times(traj)
    # contiguous exactly, each boundary the tick t_start + k T_u
    assert all(left.t_end == right.t_start for left, right in zip(traj.segments[:-1], traj.segments[1:], strict=True))
    np.testing.assert_array_equal(starts, [SINE["t_start"] + k * T_u for k in range(ticks + 1)])


@pytest.mark.parametrize("T_u", TICKS)
def test_the_sine_is_exact_at_every_tick(T_u: float) -> None:
    traj = _sine(T_u)
    k = np.arange(len(traj.segments))
    A = SINE["amplitude"]
    values = traj.evaluate(_tick_times(traj))
    assert np.max(np.abs(values - _sine_reference(k, T_u))) <= 1e-15 * A
    # the constant coefficients themselves: math.sin of the tick's phase
    omega = 2.0 * math.pi * SINE["frequency_hz"]
    phase = math.radians(SINE["phase_deg"])
    for j, segment in enumerate(traj.segments):
        assert segment.coefficients[0] == SINE["offset"] + A * math.sin(omega * (j * T_u) + phase)
    for derivative in (1, 2, 3):
        omega_k = omega**derivative
        got = traj.evaluate(_tick_times(traj)[:-1], derivative)
        np.testing.assert_allclose(got, _sine_reference(k[:-1], T_u, derivative), rtol=0, atol=1e-12 * A * omega_k)


@pytest.mark.parametrize("T_u", TICKS)
def test_the_sine_is_continuous_at_the_joins_and_close_between_ticks(T_u: float) -> None:
    traj = _sine(T_u)
    A, omega = SINE["amplitude"], 2.0 * math.pi * SINE["frequency_hz"]
    bound = _remainder(omega * T_u) * A + 1e-15 * A
    assert np.max(_joins(traj)) <= bound
    if T_u <= 1e-4:
        assert np.max(_joins(traj)) <= 1e-12 * A
    # halfway through every tick: the function to the Taylor remainder
    k = np.arange(len(traj.segments) - 1)
    mid = traj.evaluate(_tick_times(traj)[:-1] + 0.5 * T_u)
    assert np.max(np.abs(mid - _sine_reference(k + 0.5, T_u))) <= bound
    # velocity and acceleration at the joins between ticks (they step at the rest: cos(phase) != 0)
    for derivative in (1, 2):
        remainder = _remainder(omega * T_u, 7 - derivative)
        assert np.max(_joins(traj, derivative)[:-1]) <= (remainder + 1e-13) * A * omega**derivative
    final_velocity = float(_sine_reference(len(traj.segments) - 1, T_u, 1))
    tolerance = (_remainder(omega * T_u, 6) + 1e-13) * A * omega
    assert _joins(traj, 1)[-1] == pytest.approx(abs(final_velocity), abs=tolerance)


def test_the_sine_holds_after_its_last_cycle() -> None:
    T_u = 2e-4
    traj = _sine(T_u)
    ticks = len(traj.segments) - 1
    t_end = SINE["t_start"] + SINE["cycles"] / SINE["frequency_hz"]
    assert traj.t_end_of_motion == pytest.approx(t_end, abs=1e-15)
    final = float(_sine_reference(ticks, T_u))
    assert traj.end_value == final
    later = traj.t_end_of_motion + np.array([0.0, T_u / 3, 0.01, 10.0])
    np.testing.assert_array_equal(traj.evaluate(later), final)
    for derivative in (1, 2, 7):
        np.testing.assert_array_equal(traj.evaluate(later, derivative), 0.0)
    # before t_start: held at offset + A sin(phase)
    start = SINE["offset"] + SINE["amplitude"] * math.sin(math.radians(SINE["phase_deg"]))
    assert traj.start_value == start
    assert float(traj.evaluate(SINE["t_start"] - 0.005)) == start


def test_a_sine_over_fractional_cycles_ends_where_it_is() -> None:
    """2.25 cycles of 100 Hz = 22.5 ms = 225 ticks of 0.1 ms: whole ticks, so accepted."""
    traj = sine(1.0, 100.0, 2.25, 1e-4)
    assert len(traj.segments) == 226
    assert traj.end_value == pytest.approx(1.0, abs=1e-15)  # sin(2.25 * 2 pi)


@pytest.mark.parametrize(("kwargs", "message"), [
    (dict(cycles=3, frequency_hz=130.0), "not a whole number of ticks"),
    (dict(cycles=1, frequency_hz=100.0, tick_period_s=3e-4), "not a whole number of ticks"),
    (dict(cycles=1e-3, frequency_hz=1.0, tick_period_s=2e-3), "not a whole number of ticks"),  # zero ticks
    (dict(frequency_hz=0.0), "frequency_hz must be a positive"),
    (dict(frequency_hz=-100.0), "frequency_hz must be a positive"),
    (dict(cycles=0), "cycles must be a positive"),
    (dict(cycles=math.inf), "cycles must be a positive"),
    (dict(tick_period_s=0.0), "tick_period_s must be a positive"),
    (dict(amplitude=math.nan), "amplitude must be a finite"),
    (dict(offset=math.inf), "offset must be a finite"),
    (dict(phase_deg=math.nan), "phase_deg must be a finite"),
    (dict(t_start=math.inf), "t_start must be a finite"),
    (dict(amplitude="big"), "amplitude must be a number"),
])
def test_bad_sine_arguments_are_refused(kwargs: dict, message: str) -> None:
    arguments = dict(amplitude=1.0, frequency_hz=100.0, cycles=2, tick_period_s=2e-4) | kwargs
    with pytest.raises(ValueError, match=message):
        sine(**arguments)


def test_the_whole_ticks_check_tolerates_rounding_only() -> None:
    # 1/6000 s ticks: 100 Hz is 60 ticks a cycle, rounded floats and all
    assert len(sine(1.0, 100.0, 7, 1 / 6000).segments) == 7 * 60 + 1
    with pytest.raises(ValueError, match="not a whole number of ticks"):
        sine(1.0, 100.0 * (1 + 1e-8), 1, 1e-4)


# --------------------------------------------------------------------------------------------
# first-order step (000 Sec. 6.3.3)


def _step(T_u: float) -> PiecewisePolynomial:
    return first_order_step(STEP["start"], STEP["end"], STEP["time_constant_s"], STEP["duration_s"], T_u,
                            STEP["t_start"])


def _step_reference(k: np.ndarray | int, T_u: float, derivative: int = 0) -> np.ndarray:
    """start + (end - start)(1 - exp(-k T_u / tau)) and its derivatives."""
    tau, distance = STEP["time_constant_s"], STEP["end"] - STEP["start"]
    decay = np.exp(-(np.asarray(k) * T_u) / tau)
    if derivative == 0:
        return STEP["start"] + distance * (1.0 - decay)
    return distance * (-1.0) ** (derivative + 1) * decay / tau**derivative


@pytest.mark.parametrize("T_u", TICKS)
def test_the_first_order_step_is_exact_at_every_tick(T_u: float) -> None:
    traj = _step(T_u)
    ticks = round(STEP["duration_s"] / T_u)
    assert len(traj.segments) == ticks + 1
    assert traj.max_degree == 7
    np.testing.assert_array_equal(_tick_times(traj), [STEP["t_start"] + k * T_u for k in range(ticks + 1)])
    k = np.arange(ticks + 1)
    distance, tau = STEP["end"] - STEP["start"], STEP["time_constant_s"]
    values = traj.evaluate(_tick_times(traj))
    assert np.max(np.abs(values - _step_reference(k, T_u))) <= 1e-15 * abs(distance)
    for derivative in (1, 2, 3):
        got = traj.evaluate(_tick_times(traj)[:-1], derivative)
        np.testing.assert_allclose(got, _step_reference(k[:-1], T_u, derivative), rtol=1e-12,
                                   atol=1e-15 * abs(distance) / tau**derivative)
    # it starts with the exponential's slope (000 Sec. 6.3.3), from rest before t_start
    assert float(traj.evaluate(STEP["t_start"], 1)) == pytest.approx(distance / tau, rel=1e-15)
    assert float(traj.evaluate(STEP["t_start"] - T_u, 1)) == 0.0
    assert traj.start_value == STEP["start"]


@pytest.mark.parametrize("T_u", TICKS)
def test_the_first_order_step_is_continuous_at_the_joins(T_u: float) -> None:
    traj = _step(T_u)
    distance, tau = abs(STEP["end"] - STEP["start"]), STEP["time_constant_s"]
    bound = (_remainder(T_u / tau) + 1e-15) * distance
    assert np.max(_joins(traj)) <= bound
    if T_u <= 1e-4:
        assert np.max(_joins(traj)) <= 1e-12 * distance
    k = np.arange(len(traj.segments) - 1)
    mid = traj.evaluate(_tick_times(traj)[:-1] + 0.5 * T_u)
    assert np.max(np.abs(mid - _step_reference(k + 0.5, T_u))) <= bound
    for derivative in (1, 2):  # between ticks; at the rest the velocity steps to 0
        remainder = _remainder(T_u / tau, 7 - derivative)
        assert np.max(_joins(traj, derivative)[:-1]) <= (remainder + 1e-13) * distance / tau**derivative
    ticks = len(traj.segments) - 1
    final_velocity = float(_step_reference(ticks, T_u, 1))
    last_tick_velocity = float(_step_reference(ticks - 1, T_u, 1))  # the Taylor remainder scales with it
    tolerance = (_remainder(T_u / tau, 6) + 1e-12) * abs(last_tick_velocity)
    assert _joins(traj, 1)[-1] == pytest.approx(abs(final_velocity), abs=tolerance)


def test_the_first_order_step_holds_where_it_got_to() -> None:
    T_u = 2e-4
    traj = _step(T_u)
    decay = math.exp(-STEP["duration_s"] / STEP["time_constant_s"])
    final = STEP["start"] + (STEP["end"] - STEP["start"]) * (1.0 - decay)
    assert traj.end_value == pytest.approx(final, abs=1e-15)
    assert traj.t_end_of_motion == pytest.approx(STEP["t_start"] + STEP["duration_s"], abs=1e-15)
    later = traj.t_end_of_motion + np.array([0.0, 1e-5, 1.0])
    np.testing.assert_array_equal(traj.evaluate(later), traj.end_value)
    np.testing.assert_array_equal(traj.evaluate(later, 1), 0.0)
    # ten time constants: within exp(-10) of the end
    assert abs(traj.end_value - STEP["end"]) == pytest.approx(math.exp(-10.0), rel=1e-12)


def test_a_downward_first_order_step() -> None:
    traj = first_order_step(1.0, -1.0, 1e-3, 5e-3, 1e-4)
    assert traj.start_value == 1.0
    assert float(traj.evaluate(0.0, 1)) == pytest.approx(-2000.0, rel=1e-15)
    assert traj.end_value == pytest.approx(1.0 - 2.0 * (1.0 - math.exp(-5.0)), abs=1e-15)


@pytest.mark.parametrize(("kwargs", "message"), [
    (dict(duration_s=0.01 + 1e-5), "duration_s = .* is not a whole number of ticks"),
    (dict(duration_s=5e-5), "not a whole number of ticks"),
    (dict(duration_s=0.0), "duration_s must be a positive"),
    (dict(time_constant_s=0.0), "time_constant_s must be a positive"),
    (dict(time_constant_s=-1e-3), "time_constant_s must be a positive"),
    (dict(tick_period_s=math.nan), "tick_period_s must be a positive"),
    (dict(start=math.inf), "start must be a finite"),
    (dict(end=math.nan), "end must be a finite"),
])
def test_bad_first_order_step_arguments_are_refused(kwargs: dict, message: str) -> None:
    arguments = dict(start=0.0, end=1.0, time_constant_s=1e-3, duration_s=0.01, tick_period_s=1e-4) | kwargs
    with pytest.raises(ValueError, match=message):
        first_order_step(**arguments)


# --------------------------------------------------------------------------------------------
# the cubic rest-to-rest move (000 Sec. 6.4.3)


def test_order_3_is_a_point_to_point_order() -> None:
    assert 3 in POINT_TO_POINT_ORDERS


def test_the_cubic_move_is_3s2_minus_2s3() -> None:
    start, end, duration, t0 = 0.1, 0.4, 0.2, 0.05
    traj = point_to_point(start, end, duration, 3, t_start=t0)
    move = traj.segments[0]
    assert move.degree == 3
    assert float(traj.evaluate(t0)) == start
    assert float(move.evaluate(t0 + duration)) == pytest.approx(end, abs=1e-15)
    assert traj.end_value == end
    assert float(traj.evaluate(t0 + duration)) == end
    # velocity zero at both ends (the acceleration steps to +-6 D / T^2: not zero)
    assert float(move.evaluate(t0, 1)) == 0.0
    assert float(move.evaluate(t0 + duration, 1)) == pytest.approx(0.0, abs=1e-14)
    distance = end - start
    assert float(move.evaluate(t0, 2)) == pytest.approx(6 * distance / duration**2, rel=1e-14)
    assert float(move.evaluate(t0 + duration, 2)) == pytest.approx(-6 * distance / duration**2, rel=1e-12)
    # half way at half time, peak velocity 1.5 D / T there
    assert float(traj.evaluate(t0 + duration / 2)) == pytest.approx(start + 0.5 * distance, abs=1e-15)
    assert float(traj.evaluate(t0 + duration / 2, 1)) == pytest.approx(1.5 * distance / duration, rel=1e-14)
    s = np.linspace(0.0, 1.0, 11)
    np.testing.assert_allclose(traj.evaluate(t0 + s * duration), start + distance * (3 * s**2 - 2 * s**3),
                               rtol=0, atol=1e-15)


def test_cubic_moves_run_back_to_back_in_a_sequence() -> None:
    """The cubic steps in acceleration at its ends by design: moves are joined on position and velocity."""
    moves = [Move({"x": 0.1}, 0.2, order=3, dwell_s=0.1), Move({"x": -0.1}, 0.4, order=3),
             Move({"x": 0.0}, 0.2, order=5)]
    traj = sequence({"x": 0.0}, moves)["x"]
    assert traj.end_value == 0.0
    for t, value in ((0.2, 0.1), (0.3, 0.1), (0.5, 0.0), (0.7, -0.1), (0.9, 0.0)):
        assert float(traj.evaluate(t)) == pytest.approx(value, abs=1e-15)
    # concatenate: the acceleration step is refused by default, accepted when only velocity is checked
    cubic = point_to_point(0.0, 1.0, 1.0, 3, t_start=1.0)
    with pytest.raises(ValueError, match="acceleration"):
        hold(0.0).concatenate(cubic)
    assert hold(0.0).concatenate(cubic, checked_orders=1).end_value == 1.0
    # a step in velocity is still refused
    ramp = PiecewisePolynomial([PolynomialSegment(2.5, math.inf, (1.0, 2.0))])
    with pytest.raises(ValueError, match="velocity"):
        cubic.concatenate(ramp, checked_orders=1)
    with pytest.raises(ValueError, match="checked_orders must be 1 or 2"):
        cubic.concatenate(ramp, checked_orders=3)


# --------------------------------------------------------------------------------------------
# sampled on the tick grid


@pytest.mark.parametrize("T_u", [2e-4, 1 / 6000])
def test_the_tick_samplers_give_the_exact_tick_values(T_u: float) -> None:
    traj = _sine(T_u)
    first = round(SINE["t_start"] / T_u)
    ticks = len(traj.segments) - 1
    block = TickBlockSampler(traj, T_u, 7, "sine").block(first - 5, ticks + 10)
    sampler = TickSampler(traj, T_u, 7)
    constants = np.array([segment.coefficients[0] for segment in traj.segments])
    # tau = 0 at every tick: the constant coefficient, bit for bit
    np.testing.assert_array_equal(block[5: 5 + ticks + 1, 0], constants)
    np.testing.assert_array_equal([sampler.derivatives(first + k)[0] for k in range(ticks + 1)], constants)
    np.testing.assert_array_equal(block[:5, 0], traj.start_value)
    np.testing.assert_array_equal(block[:5, 1:], 0.0)
    np.testing.assert_array_equal(block[5 + ticks:, 0], traj.end_value)
    k = np.arange(ticks)
    omega = 2.0 * math.pi * SINE["frequency_hz"]
    for derivative in (1, 2):
        np.testing.assert_allclose(block[5: 5 + ticks, derivative], _sine_reference(k, T_u, derivative), rtol=0,
                                   atol=1e-12 * SINE["amplitude"] * omega**derivative)


# --------------------------------------------------------------------------------------------
# YAML: parse_profile and a scenario


T_U_PWM = 2e-4  # the nano_stage_pwm carrier period


@pytest.fixture(scope="module")
def plant() -> PlantConfig:
    return load_plant("nano_stage_pwm")  # tracked output "y", travel +-1 mm


def _parse(plant: PlantConfig, data: dict, duration_s: float = 0.1) -> dict[str, PiecewisePolynomial]:
    trajectories, profile = parse_profile(Section(data, "test.yaml", "trajectory"), plant, T_U_PWM, duration_s)
    assert profile.kind == data["kind"]
    return trajectories


def test_the_new_kinds_are_profile_kinds() -> None:
    assert {"sine", "first_order_step"} <= set(PROFILE_KINDS)


def test_a_sine_profile_from_yaml(plant: PlantConfig) -> None:
    data = {"kind": "sine", "axis": "y", "amplitude": 1e-4, "frequency_hz": 100, "cycles": 2,
            "offset": 2e-4, "phase_deg": 90, "t_start_s": 0.01}
    traj = _parse(plant, data)["y"]
    expected = sine(1e-4, 100.0, 2, T_U_PWM, 2e-4, 90.0, 0.01)
    assert [s.coefficients for s in traj.segments] == [s.coefficients for s in expected.segments]
    assert traj.t_start == 0.01
    assert traj.start_value == pytest.approx(3e-4, abs=1e-18)
    # defaults: offset at the plant's rest position (0 here), phase 0, start at 0
    traj = _parse(plant, {"kind": "sine", "amplitude": 1e-4, "frequency_hz": 50, "cycles": 1})["y"]
    assert traj.t_start == 0.0
    assert traj.start_value == 0.0
    assert len(traj.segments) == 101
    assert float(traj.evaluate(0.005)) == pytest.approx(1e-4, rel=1e-14)


def test_the_sine_offset_defaults_to_the_initial_position(plant: PlantConfig) -> None:
    resting = replace(plant, initial_position={"y": 5e-4})
    traj = _parse(resting, {"kind": "sine", "amplitude": 1e-4, "frequency_hz": 100, "cycles": 1})["y"]
    assert traj.start_value == 5e-4
    step = _parse(resting, {"kind": "first_order_step", "end": 0.0, "time_constant_s": 1e-3, "duration_s": 0.01})
    assert step["y"].start_value == 5e-4


def test_a_first_order_step_profile_from_yaml(plant: PlantConfig) -> None:
    data = {"kind": "first_order_step", "axis": "y", "start": 1e-5, "end": 1e-4, "time_constant_s": 0.001,
            "duration_s": 0.01, "t_start_s": 0.002}
    traj = _parse(plant, data)["y"]
    expected = first_order_step(1e-5, 1e-4, 1e-3, 0.01, T_U_PWM, 0.002)
    assert [s.coefficients for s in traj.segments] == [s.coefficients for s in expected.segments]
    assert traj.start_value == 1e-5
    assert traj.t_end_of_motion == pytest.approx(0.012, abs=1e-15)


@pytest.mark.parametrize(("data", "key", "message"), [
    ({"kind": "sine", "amplitude": 1e-4, "frequency_hz": 100, "cycles": 2, "phase": 90}, "trajectory.phase",
     "unknown key .*phase.*expected one of .*phase_deg"),
    ({"kind": "sine", "amplitude": 1e-4, "frequency": 100, "cycles": 2}, "trajectory.frequency_hz",
     "required key is missing"),
    ({"kind": "sine", "amplitude": 1e-4, "frequency_hz": 0, "cycles": 2}, "trajectory.frequency_hz",
     "must be positive"),
    ({"kind": "sine", "amplitude": 1e-4, "frequency_hz": 100, "cycles": -1}, "trajectory.cycles",
     "must be positive"),
    ({"kind": "sine", "amplitude": 1e-4, "frequency_hz": 130, "cycles": 3}, "trajectory",
     "cycles / frequency_hz .* not a whole number of ticks"),
    ({"kind": "sine", "amplitude": "big", "frequency_hz": 100, "cycles": 3}, "trajectory.amplitude",
     "expected a finite number"),
    ({"kind": "sine", "amplitude": 2e-3, "frequency_hz": 100, "cycles": 1}, "trajectory",
     "leaves the travel"),
    ({"kind": "sine", "amplitude": 1e-4, "frequency_hz": 100, "cycles": 1, "t_start_s": 1e-5}, "trajectory",
     "not a multiple of T_u"),
    ({"kind": "first_order_step", "end": 1e-4, "time_constant_s": 1e-3, "duration_s": 0.01, "tau": 1},
     "trajectory.tau", "unknown key .*tau.*expected one of .*time_constant_s"),
    ({"kind": "first_order_step", "end": 1e-4, "time_constant_s": 0, "duration_s": 0.01},
     "trajectory.time_constant_s", "must be positive"),
    ({"kind": "first_order_step", "end": 1e-4, "time_constant_s": 1e-3}, "trajectory.duration_s",
     "required key is missing"),
    ({"kind": "first_order_step", "end": 1e-4, "time_constant_s": 1e-3, "duration_s": 0.0101}, "trajectory",
     "duration_s = 0.0101 s is not a whole number of ticks"),
    ({"kind": "point_to_point", "end": 1e-4, "duration_s": 0.01, "order": 4}, "trajectory",
     "order must be one of 3, 5, 6, 7"),
])
def test_bad_profile_keys_are_named(plant: PlantConfig, data: dict, key: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message) as info:
        _parse(plant, data)
    assert info.value.file == "test.yaml"
    assert info.value.key == key


def test_an_order_3_point_to_point_profile_from_yaml(plant: PlantConfig) -> None:
    data = {"kind": "point_to_point", "axis": "y", "start": 0.0, "end": 1e-4, "duration_s": 0.02, "order": 3}
    traj = _parse(plant, data)["y"]
    assert traj.segments[0].degree == 3
    assert float(traj.evaluate(0.01)) == pytest.approx(0.5e-4, abs=1e-18)


@pytest.mark.parametrize("profile", [
    {"kind": "sine", "axis": "y", "amplitude": 1.0e-6, "frequency_hz": 100, "cycles": 2, "t_start_s": 0.004},
    {"kind": "first_order_step", "axis": "y", "end": 1.0e-6, "time_constant_s": 0.001, "duration_s": 0.02},
])
def test_a_scenario_with_the_new_profiles_carries_seven_derivatives(tmp_path: Path, profile: dict) -> None:
    """make_spec: max_order = max(degree, 4) = 7."""
    data = yaml.safe_load((CONFIG_DIR / "scenarios" / "nano_pwm_conv1_spec1.yaml").read_text())
    data["blocks"]["trajectory"]["profile"] = profile
    path = tmp_path / "pmsm_profile.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    scenario = load_scenario(str(path))
    spec = scenario.blocks["trajectory"]
    assert spec.max_order == 7
    assert spec.profile.kind == profile["kind"]
