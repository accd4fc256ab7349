"""Reference trajectories (000 Sec. 2.6 Table 2.1, 000 Sec. 2.8 Table 2.2, 002 Sec. 4.1)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from numpy.polynomial import Polynomial

from stage_cell.core.trajectory import (
    Move,
    PiecewisePolynomial,
    PolynomialSegment,
    accel_cruise_decel,
    hold,
    point_to_point,
    scan,
    sequence,
)

# 002 Sec. 4.1: seventh-order polynomial 0 -> 100 um in 20 ms.
D_002, T_002 = 100e-6, 0.020
# 000 Table 2.2(a): v_const = 600 mm/s, t_acc = 0.706 s.
V_GANTRY, T_ACC_GANTRY = 0.6, 0.706
# Table 2.1's numbers are not in the extracted text; a plausible step-stage move.
ACD = dict(start=0.01, distance=0.2, t_acc=0.15, t_con=0.1, t_dec=0.25, t_start=0.3)

PROFILES = {
    "p2p5": lambda: point_to_point(0.0, D_002, T_002, 5),
    "p2p6": lambda: point_to_point(-0.02, 0.03, 0.4, 6, t_start=1.0),
    "p2p7": lambda: point_to_point(0.0, D_002, T_002, 7),
    "p2p7_down": lambda: point_to_point(0.5, 0.25, 1.5, 7, t_start=-2.0),
    "acd": lambda: accel_cruise_decel(**ACD),
    "acd_no_cruise": lambda: accel_cruise_decel(0.0, -0.05, 0.1, 0.0, 0.3),
    "scan": lambda: scan(V_GANTRY, T_ACC_GANTRY, start=-0.2, t_start=0.5),
}


def _motion_span(traj: PiecewisePolynomial) -> float:
    span = traj.t_end_of_motion - traj.t_start
    return span if span > 0 else 1.0


def _scales(traj: PiecewisePolynomial, max_order: int = 5) -> np.ndarray:
    """max |y^(k)| over the motion (and one motion span after it), k = 0..max_order."""
    t = np.linspace(traj.t_start, traj.t_end_of_motion + _motion_span(traj), 4001)
    return np.max(np.abs(traj.derivatives(t, max_order)), axis=1)


# --------------------------------------------------------------------------------------------
# PolynomialSegment


def test_segment_evaluate_matches_numpy_polynomial_derivatives() -> None:
    coefficients = (0.3, -1.2, 4.0, 2.5, -0.7, 0.11, 3.0, -1.9)
    segment = PolynomialSegment(0.4, 1.4, coefficients)
    reference = Polynomial(coefficients)
    t = np.linspace(0.4, 1.4, 37)
    for k in range(10):
        expected = reference.deriv(k)(t - 0.4) if k else reference(t - 0.4)
        np.testing.assert_allclose(segment.evaluate(t, k), expected, rtol=1e-12, atol=1e-12)
    assert segment.degree == 7
    np.testing.assert_array_equal(segment.evaluate(t, 8), np.zeros_like(t))


def test_segment_derivative_values_and_shape() -> None:
    segment = PolynomialSegment(1.0, math.inf, (1.0, 2.0, 3.0))  # 1 + 2 tau + 3 tau^2
    values = segment.derivative_values(3.0, 4)
    assert values.shape == (5,)
    np.testing.assert_allclose(values, [1 + 4 + 12, 2 + 12, 6, 0, 0], rtol=1e-15)
    assert segment.evaluate(np.zeros((2, 3))).shape == (2, 3)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(t_start=1.0, t_end=1.0, coefficients=(0.0,)), "t_end"),
        (dict(t_start=math.nan, t_end=1.0, coefficients=(0.0,)), "t_start"),
        (dict(t_start=0.0, t_end=1.0, coefficients=(0.0, math.nan)), "coefficients"),
        (dict(t_start=0.0, t_end=1.0, coefficients=()), "coefficients"),
    ],
)
def test_segment_rejects_bad_arguments(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        PolynomialSegment(**kwargs)


def test_negative_derivative_order_is_rejected() -> None:
    with pytest.raises(ValueError, match="derivative"):
        point_to_point(0.0, 1.0, 1.0, 7).evaluate(0.5, -1)


# --------------------------------------------------------------------------------------------
# PiecewisePolynomial


def test_piecewise_rejects_gaps_and_empty() -> None:
    a = PolynomialSegment(0.0, 1.0, (0.0, 1.0))
    b = PolynomialSegment(1.5, math.inf, (1.0,))
    with pytest.raises(ValueError, match="contiguous"):
        PiecewisePolynomial([a, b])
    with pytest.raises(ValueError, match="segments"):
        PiecewisePolynomial([])


def test_piecewise_holds_before_start_and_extrapolates_last_segment() -> None:
    traj = PiecewisePolynomial(
        [PolynomialSegment(1.0, 2.0, (3.0, 0.0, 1.0)), PolynomialSegment(2.0, 3.0, (4.0, 2.0))]
    )
    assert traj.segment_index(0.5) == -1
    assert traj.segment_index(1.0) == 0
    assert traj.segment_index(1.999) == 0
    assert traj.segment_index(2.0) == 1
    assert traj.segment_index(10.0) == 1
    np.testing.assert_array_equal(traj.evaluate([-5.0, 0.999]), [3.0, 3.0])
    np.testing.assert_array_equal(traj.derivatives([-5.0, 0.999], 3)[1:], np.zeros((3, 2)))
    # the last segment extrapolates past its own t_end = 3: 4 + 2 (5 - 2) = 10
    assert traj.evaluate(5.0) == pytest.approx(10.0, rel=1e-15)
    assert traj.evaluate(5.0, 1) == pytest.approx(2.0, rel=1e-15)
    assert traj.t_start == 1.0 and traj.t_end_of_motion == 2.0 and traj.max_degree == 2
    assert traj.derivatives(np.linspace(0, 4, 7), 3).shape == (4, 7)
    assert traj.evaluate(np.ones((2, 5))).shape == (2, 5)


def test_shifted_is_a_pure_time_shift() -> None:
    traj = accel_cruise_decel(**ACD)
    later = traj.shifted(0.75)
    t = np.linspace(0.0, 1.5, 301)
    for k in range(5):
        np.testing.assert_allclose(later.evaluate(t + 0.75, k), traj.evaluate(t, k), rtol=1e-9, atol=1e-9)
    assert later.t_start == traj.t_start + 0.75
    assert len(later.segments) == len(traj.segments)


def test_concatenate_with_dwell_and_validation() -> None:
    first = point_to_point(0.0, 1.0, 1.0, 7)
    second = point_to_point(1.0, 3.0, 2.0, 5, t_start=1.5)
    joined = first.concatenate(second)
    assert [s.t_start for s in joined.segments] == [0.0, 1.0, 1.5, 3.5]
    assert joined.segments[1].t_end == 1.5  # the rest of `first` is cut at the start of `second`
    t = np.linspace(-1.0, 5.0, 601)
    expected = np.where(t < 1.5, first.evaluate(t), second.evaluate(t))
    np.testing.assert_allclose(joined.evaluate(t), expected, rtol=1e-15, atol=1e-15)
    # no dwell: the rest segment of `first` is dropped
    assert len(first.concatenate(point_to_point(1.0, 3.0, 2.0, 5, t_start=1.0)).segments) == 3
    with pytest.raises(ValueError, match="position"):
        first.concatenate(point_to_point(1.1, 3.0, 2.0, 5, t_start=1.5))
    with pytest.raises(ValueError, match="t_end_of_motion"):
        first.concatenate(point_to_point(1.0, 3.0, 2.0, 5, t_start=0.9))
    with pytest.raises(ValueError, match="velocity"):
        scan(0.6, 0.7).concatenate(hold(0.21 + 0.6, t_start=1.7))


# --------------------------------------------------------------------------------------------
# boundary conditions


@pytest.mark.parametrize("order", [5, 6, 7])
@pytest.mark.parametrize(
    ("start", "end", "duration", "t0"), [(0.0, D_002, T_002, 0.0), (0.3, -0.1, 0.8, 2.5)]
)
def test_point_to_point_boundary_conditions(
    order: int, start: float, end: float, duration: float, t0: float
) -> None:
    traj = point_to_point(start, end, duration, order, t_start=t0)
    scales = _scales(traj)
    size = max(abs(start), abs(end), abs(end - start))
    t1 = t0 + duration
    assert abs(float(traj.evaluate(t0)) - start) <= 1e-12 * size
    assert abs(float(traj.evaluate(t1)) - end) <= 1e-12 * size
    assert abs(float(traj.evaluate(t1 + 100.0)) - end) <= 1e-12 * size
    assert traj.t_end_of_motion == t1
    zero_orders = (1, 2, 3) if order in (6, 7) else (1, 2)
    for k in zero_orders:
        for t in (t0, t1):
            assert abs(float(traj.segments[0 if t == t0 else -2].evaluate(t, k))) <= 1e-9 * scales[k], (k, t)
    if order == 7:
        assert traj.max_degree == 7 and len(traj.segments) == 2
    if order == 6:
        assert traj.max_degree == 6 and len(traj.segments) == 3


def test_order_7_has_zero_end_jerk_but_order_5_does_not() -> None:
    septic = point_to_point(0.0, D_002, T_002, 7)
    quintic = point_to_point(0.0, D_002, T_002, 5)
    jerk_scale = _scales(septic)[3]
    for t in (0.0, T_002):
        assert abs(float(septic.segments[0].evaluate(t, 3))) <= 1e-9 * jerk_scale
        # quintic 10 s^3 - 15 s^4 + 6 s^5: y''' = 60 D / T^3 at both ends
        assert float(quintic.segments[0].evaluate(t, 3)) == pytest.approx(60 * D_002 / T_002**3, rel=1e-9)


@pytest.mark.parametrize(("order", "peak"), [(5, 1.875), (6, 2.0), (7, 2.1875)])
def test_point_to_point_peak_velocity(order: int, peak: float) -> None:
    """Peak velocity at mid-move: 15/8, 2 and 35/16 times D/T for orders 5, 6, 7."""
    traj = point_to_point(0.0, D_002, T_002, order)
    t = np.linspace(0.0, T_002, 4001)
    assert float(traj.evaluate(T_002 / 2, 1)) == pytest.approx(peak * D_002 / T_002, rel=1e-12)
    assert np.max(traj.evaluate(t, 1)) <= peak * D_002 / T_002 * (1 + 1e-12)
    # and the midpoint of the move is half the distance (all three shapes are point-symmetric)
    assert float(traj.evaluate(T_002 / 2)) == pytest.approx(D_002 / 2, rel=1e-12)


def test_accel_cruise_decel_reaches_v_and_covers_distance() -> None:
    traj = accel_cruise_decel(**ACD)
    t0, t_acc, t_con, t_dec = ACD["t_start"], ACD["t_acc"], ACD["t_con"], ACD["t_dec"]
    start, distance = ACD["start"], ACD["distance"]
    velocity = distance / (t_acc / 2 + t_con + t_dec / 2)
    assert len(traj.segments) == 4
    cruise = np.linspace(t0 + t_acc, t0 + t_acc + t_con, 51)
    np.testing.assert_allclose(traj.evaluate(cruise, 1), velocity, rtol=1e-12)
    np.testing.assert_allclose(traj.evaluate(cruise, 2), 0.0, atol=1e-9 * _scales(traj)[2])
    t_d = t0 + t_acc + t_con + t_dec
    assert traj.t_end_of_motion == pytest.approx(t_d, rel=1e-15)
    assert float(traj.evaluate(t_d)) == pytest.approx(start + distance, rel=1e-12)
    assert float(traj.evaluate(t0 + t_acc)) == pytest.approx(start + velocity * t_acc / 2, rel=1e-12)
    # velocity never exceeds V and is never negative for a positive move
    dense = traj.evaluate(np.linspace(t0 - 0.1, t_d + 0.1, 5001), 1)
    assert dense.max() <= velocity * (1 + 1e-12) and dense.min() >= -1e-12 * velocity
    # velocity, acceleration and jerk vanish at both ends of the move
    scales = _scales(traj)
    for k in (1, 2, 3):
        assert abs(float(traj.evaluate(t0, k))) <= 1e-9 * scales[k]
        assert abs(float(traj.segments[-2].evaluate(traj.segments[-2].t_end, k))) <= 1e-9 * scales[k]


def test_accel_cruise_decel_without_cruise_skips_the_segment() -> None:
    traj = accel_cruise_decel(0.0, -0.05, 0.1, 0.0, 0.3)
    assert len(traj.segments) == 3
    velocity = -0.05 / (0.05 + 0.15)
    assert float(traj.evaluate(0.1, 1)) == pytest.approx(velocity, rel=1e-12)
    assert float(traj.evaluate(0.4)) == pytest.approx(-0.05, rel=1e-12)


def test_scan_table_2_2() -> None:
    traj = scan(V_GANTRY, T_ACC_GANTRY)
    peak = 1.875 * V_GANTRY / T_ACC_GANTRY
    after = T_ACC_GANTRY + np.array([0.0, 0.001, 1.0, 100.0])
    np.testing.assert_allclose(traj.evaluate(after, 1), V_GANTRY, rtol=1e-12)
    np.testing.assert_allclose(traj.evaluate(after, 2), 0.0, atol=1e-9 * peak)
    assert float(traj.evaluate(T_ACC_GANTRY / 2, 2)) == pytest.approx(peak, rel=1e-12)
    acceleration = traj.evaluate(np.linspace(-0.1, 2.0, 8001), 2)
    assert acceleration.max() <= peak * (1 + 1e-12)
    assert acceleration.max() >= peak * (1 - 1e-6)
    assert acceleration.min() >= -1e-12 * peak
    assert float(traj.evaluate(T_ACC_GANTRY)) == pytest.approx(V_GANTRY * T_ACC_GANTRY / 2, rel=1e-12)
    assert float(traj.evaluate(3.0)) == pytest.approx(V_GANTRY * (3.0 - T_ACC_GANTRY / 2), rel=1e-12)
    assert float(traj.evaluate(0.0)) == 0.0 and float(traj.evaluate(0.0, 1)) == 0.0
    assert abs(float(traj.evaluate(0.0, 3))) <= 1e-9 * _scales(traj)[3]
    assert traj.segments[-1].t_end == math.inf and traj.t_end_of_motion == T_ACC_GANTRY


def test_hold() -> None:
    traj = hold(0.125, t_start=3.0)
    np.testing.assert_array_equal(traj.evaluate([-1.0, 3.0, 1e9]), [0.125, 0.125, 0.125])
    np.testing.assert_array_equal(traj.evaluate([-1.0, 3.0, 1e9], 1), [0.0, 0.0, 0.0])
    assert len(traj.segments) == 1 and traj.max_degree == 0


# --------------------------------------------------------------------------------------------
# continuity and derivatives


@pytest.mark.parametrize("name", sorted(PROFILES))
def test_continuity_at_every_boundary(name: str) -> None:
    traj = PROFILES[name]()
    scales = _scales(traj)
    # the hold before t_start is the left limit of the first segment
    first = traj.segments[0]
    hold_values = np.array([first.coefficients[0], 0.0, 0.0, 0.0])
    right = first.derivative_values(first.t_start, 3)
    orders = 2 if name == "p2p5" else 3  # the quintic has a jerk step at its ends
    for k in range(orders + 1):
        assert abs(right[k] - hold_values[k]) <= 1e-9 * scales[k], ("start", k)
    for left_segment, right_segment in zip(traj.segments[:-1], traj.segments[1:], strict=True):
        t = left_segment.t_end
        assert right_segment.t_start == t
        left = left_segment.derivative_values(t, 3)
        right = right_segment.derivative_values(t, 3)
        for k in range(orders + 1):
            assert abs(left[k] - right[k]) <= 1e-9 * scales[k], (t, k, left, right)
        # the piecewise evaluation agrees with the limits just either side of the boundary
        eps = 1e-9 * _motion_span(traj)
        for k in range(orders + 1):
            near_left = float(traj.evaluate(t - eps, k))
            near_right = float(traj.evaluate(t + eps, k))
            assert abs(near_left - left[k]) <= 1e-7 * scales[k], ("left", t, k)
            assert abs(near_right - right[k]) <= 1e-7 * scales[k], ("right", t, k)


def test_continuity_check_detects_a_jerk_step() -> None:
    """The quintic's jerk jumps at its ends: the check used above would catch a missing order."""
    traj = point_to_point(0.0, 1.0, 1.0, 5)
    scales = _scales(traj)
    left = traj.segments[0].derivative_values(1.0, 3)
    right = traj.segments[1].derivative_values(1.0, 3)
    assert abs(left[3] - right[3]) > 0.1 * scales[3]


@pytest.mark.parametrize("name", sorted(PROFILES))
def test_analytic_derivatives_match_central_differences(name: str) -> None:
    traj = PROFILES[name]()
    span = _motion_span(traj)
    h = 1e-6 * span
    scales = _scales(traj)
    times = np.concatenate(
        [s.t_start + np.array([0.1, 0.3, 0.5, 0.7, 0.9]) * (s.t_end - s.t_start) for s in traj.segments[:-1]]
        + [traj.t_end_of_motion + np.array([0.25, 2.0]) * span]
    )
    for k in range(4):
        numeric = (traj.evaluate(times + h, k) - traj.evaluate(times - h, k)) / (2 * h)
        analytic = traj.evaluate(times, k + 1)
        np.testing.assert_allclose(
            numeric, analytic, rtol=0, atol=1e-5 * scales[k + 1], err_msg=f"order {k + 1}"
        )
    assert scales[4] > 0  # the fourth derivative is exercised, not identically zero


# --------------------------------------------------------------------------------------------
# sequences


def test_sequence_timing_and_hold_axes() -> None:
    moves = [
        Move({"x": 0.1}, duration_s=0.5, order=7, dwell_s=0.2),
        Move({"x": 0.0, "y": -0.05}, duration_s=0.4, order=5),
        Move({"y": 0.0}, duration_s=0.3, order=6, dwell_s=0.1),
    ]
    trajs = sequence({"x": 0.02, "y": 0.01}, moves, t_start=1.0)
    x, y = trajs["x"], trajs["y"]
    second = 1.0 + 0.5 + 0.2
    third = second + 0.4
    assert x.t_start == 1.0 and y.t_start == 1.0
    assert x.t_end_of_motion == pytest.approx(third + 0.3, rel=1e-15)
    assert y.t_end_of_motion == x.t_end_of_motion
    # the second move starts at duration + dwell: x rests at 0.1 through the dwell, then moves
    assert any(s.t_start == pytest.approx(second, rel=1e-15) for s in x.segments)
    np.testing.assert_allclose(x.evaluate(np.linspace(1.5, second, 11)), 0.1, rtol=1e-12)
    np.testing.assert_allclose(x.evaluate(np.linspace(1.5, second, 11), 1), 0.0, atol=1e-15)
    assert float(x.evaluate(second + 0.01, 1)) < -1e-3
    assert float(x.evaluate(third)) == pytest.approx(0.0, abs=1e-14)
    # y holds through the first move, moves in the second and third
    np.testing.assert_array_equal(y.evaluate(np.linspace(0.0, second, 21)), 0.01)
    assert float(y.evaluate(third)) == pytest.approx(-0.05, rel=1e-12)
    assert float(y.evaluate(third + 0.3 + 5.0)) == pytest.approx(0.0, abs=1e-14)
    # x holds through the third move
    np.testing.assert_allclose(x.evaluate(np.linspace(third, third + 1.0, 11)), 0.0, atol=1e-14)
    # every axis gets a segment in every move
    for traj in trajs.values():
        assert {round(s.t_start, 12) for s in traj.segments} >= {1.0, round(second, 12), round(third, 12)}
    # the joins are smooth (rest to rest)
    for traj in trajs.values():
        for a, b in zip(traj.segments[:-1], traj.segments[1:], strict=True):
            np.testing.assert_allclose(
                a.derivative_values(a.t_end, 2), b.derivative_values(b.t_start, 2), rtol=1e-9, atol=1e-9
            )


def test_sequence_without_moves_holds() -> None:
    trajs = sequence({"x": 0.3}, [], t_start=2.0)
    assert len(trajs["x"].segments) == 1
    assert float(trajs["x"].evaluate(10.0)) == 0.3


def test_sequence_of_the_002_move_matches_point_to_point() -> None:
    trajs = sequence({"x": 0.0, "theta_y": 0.0}, [Move({"x": D_002}, duration_s=T_002)])
    t = np.linspace(-0.01, 0.05, 301)
    np.testing.assert_array_equal(trajs["x"].evaluate(t), point_to_point(0.0, D_002, T_002, 7).evaluate(t))
    np.testing.assert_array_equal(trajs["theta_y"].evaluate(t), 0.0)


# --------------------------------------------------------------------------------------------
# argument validation


@pytest.mark.parametrize(
    ("build", "name", "shown"),
    [
        (lambda: point_to_point(0.0, 1.0, math.nan, 7), "duration_s", "nan"),
        (lambda: point_to_point(0.0, 1.0, math.inf, 7), "duration_s", "inf"),
        (lambda: point_to_point(0.0, 1.0, -0.1, 7), "duration_s", "-0.1"),
        (lambda: point_to_point(0.0, 1.0, 0.0, 7), "duration_s", "0.0"),
        (lambda: point_to_point(0.0, 1.0, 1.0, 4), "order", "4"),
        (lambda: point_to_point(0.0, 1.0, 1.0, 8), "order", "8"),
        (lambda: point_to_point(0.0, 1.0, 1.0, 6.5), "order", "6.5"),
        (lambda: point_to_point(math.nan, 1.0, 1.0, 7), "start", "nan"),
        (lambda: point_to_point(0.0, math.inf, 1.0, 7), "end", "inf"),
        (lambda: point_to_point(0.0, 1.0, 1.0, 7, t_start=math.nan), "t_start", "nan"),
        (lambda: accel_cruise_decel(0.0, 1.0, math.nan, 0.1, 0.1), "t_acc", "nan"),
        (lambda: accel_cruise_decel(0.0, 1.0, 0.1, -0.1, 0.1), "t_con", "-0.1"),
        (lambda: accel_cruise_decel(0.0, 1.0, 0.1, 0.1, math.inf), "t_dec", "inf"),
        (lambda: accel_cruise_decel(0.0, math.nan, 0.1, 0.1, 0.1), "distance", "nan"),
        (lambda: scan(math.nan, 0.7), "v_const", "nan"),
        (lambda: scan(0.6, -0.7), "t_acc", "-0.7"),
        (lambda: hold(math.inf), "position", "inf"),
        (lambda: Move({"x": 1.0}, duration_s=math.nan), "duration_s", "nan"),
        (lambda: Move({"x": 1.0}, duration_s=1.0, order=4), "order", "4"),
        (lambda: Move({"x": 1.0}, duration_s=1.0, dwell_s=-1.0), "dwell_s", "-1.0"),
        (lambda: Move({"x": math.nan}, duration_s=1.0), "targets['x']", "nan"),
        (lambda: sequence({"x": 0.0}, [Move({"z": 1.0}, duration_s=1.0)]), "'z'", "unknown axis"),
        (lambda: sequence({"x": math.inf}, []), "initial['x']", "inf"),
    ],
)
def test_invalid_arguments_name_the_argument(build: Callable[[], object], name: str, shown: str) -> None:
    with pytest.raises(ValueError) as info:
        build()
    message = str(info.value)
    assert name in message and shown in message, message


def test_duration_message_format() -> None:
    with pytest.raises(ValueError, match=r"^duration_s must be a positive finite number, got nan$"):
        point_to_point(0.0, 1.0, math.nan, 7)
