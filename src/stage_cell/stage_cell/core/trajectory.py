"""Reference trajectories: piecewise polynomials in time, one per axis.

The multirate PTC feedforward needs the target position and its derivatives
(000 Sec. 2.6: "the target velocity and acceleration and jerk trajectories are
given by derivation of the target position trajectory"; 000 Sec. 2.8 likewise),
so a trajectory is stored as polynomial segments with exact analytic derivatives
of any order rather than as samples.

Profiles
--------
* :func:`accel_cruise_decel`: the step-stage move of 000 Sec. 2.6 / Table 2.1, a
  sixth-order position polynomial over the acceleration time ``t_acc``, a constant
  velocity over ``t_con``, the mirrored sixth-order deceleration over ``t_dec``;
  positioning time ``t_d = t_acc + t_con + t_dec``. (The numbers of Table 2.1 are
  not in the extracted text; they are scenario config.)
* :func:`scan`: the gantry scan of 000 Sec. 2.8 / Table 2.2(a), the same
  sixth-order acceleration to ``v_const`` (600 mm/s) over ``t_acc`` (0.706 s),
  after which "v_const does not change".
* :func:`point_to_point`: rest-to-rest moves of order 3 (the "third-order polynomial"
  speed reference of the PMSM experiments, 000 Sec. 6.4.3), 5 (000 Sec. 3.6, Table 3.1),
  6 (the Table 2.1 profile without cruise) and 7 (002 Sec. 4.1: 0 -> 100 um in 20 ms).
* :func:`sine`: a sinusoid over whole ticks, then rest (the 100 Hz sinusoidal current
  reference of 000 Sec. 6.3.3).
* :func:`first_order_step`: the "first-order delayed step-type trajectory" of
  000 Sec. 6.3.3 (time constant 1 ms), then rest.
* :func:`sequence`: multi-axis move lists with dwell, as commanded to the cell.

All times are in seconds and positions in SI units (m or rad).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

POINT_TO_POINT_ORDERS = (3, 5, 6, 7)

# Normalized rest-to-rest shapes p(s) on s in [0, 1], p(0) = 0, p(1) = 1, ascending powers of s.
# Cubic: p' zero at both ends (p'' = +-6 there: the acceleration steps). Quintic: p', p'' zero at
# both ends. Septic: p', p'', p''' zero at both ends.
_CUBIC = (0.0, 0.0, 3.0, -2.0)
_QUINTIC = (0.0, 0.0, 0.0, 10.0, -15.0, 6.0)
_SEPTIC = (0.0, 0.0, 0.0, 0.0, 35.0, -84.0, 70.0, -20.0)
# Sixth-order acceleration shape: the integral of the quintic smoothstep 10 s^3 - 15 s^4 + 6 s^5,
# so velocity goes 0 -> 1 with acceleration and jerk zero at both ends; q(1) = 1/2.
_ACCEL6 = (0.0, 0.0, 0.0, 0.0, 2.5, -3.0, 1.0)

# Tolerances of the continuity check of :meth:`PiecewisePolynomial.concatenate`.
_JOIN_REL_TOL = 1e-9
_JOIN_ABS_TOL = 1e-12

# Degree of the per-tick Taylor segments of :func:`sine` and :func:`first_order_step`.
_TAYLOR_DEGREE = 7
# Relative tolerance of "a whole number of ticks" for their durations.
_WHOLE_TICKS_REL_TOL = 1e-9


# --------------------------------------------------------------------------------------------
# argument validation


def _number(name: str, value: object) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None


def _finite(name: str, value: object) -> float:
    number = _number(name, value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be a finite number, got {number}")
    return number


def _positive(name: str, value: object) -> float:
    number = _number(name, value)
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"{name} must be a positive finite number, got {number}")
    return number


def _non_negative(name: str, value: object) -> float:
    number = _number(name, value)
    if not (math.isfinite(number) and number >= 0.0):
        raise ValueError(f"{name} must be a non-negative finite number, got {number}")
    return number


def _order(name: str, value: object) -> int:
    try:
        order = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        order = None
    if isinstance(value, bool) or order not in POINT_TO_POINT_ORDERS:
        raise ValueError(f"{name} must be one of {', '.join(map(str, POINT_TO_POINT_ORDERS))}, got {value!r}")
    return order


def _derivative_order(value: object) -> int:
    try:
        order = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise ValueError(f"derivative must be a non-negative integer, got {value!r}") from None
    if isinstance(value, bool) or order < 0:
        raise ValueError(f"derivative must be a non-negative integer, got {value!r}")
    return order


def _scaled(
    shape: tuple[float, ...], amplitude: float, duration: float, offset: float = 0.0
) -> tuple[float, ...]:
    """Coefficients in ``tau`` of ``offset + amplitude * shape(tau / duration)``."""
    coefficients = [amplitude * c / duration**k for k, c in enumerate(shape)]
    coefficients[0] += offset
    return tuple(coefficients)


@cache
def _falling_factorials(k: int, size: int) -> Array:
    """``j! / (j - k)!`` for ``j = k .. size - 1``: the factors of the k-th derivative's coefficients."""
    return np.array([float(math.perm(j, k)) for j in range(k, size)])


# --------------------------------------------------------------------------------------------
# segments and piecewise polynomials


@dataclass(frozen=True)
class PolynomialSegment:
    """One polynomial piece ``y(t) = sum_k c_k (t - t_start)^k`` valid on ``[t_start, t_end)``.

    Parameters
    ----------
    t_start : float
        Start time in seconds (finite).
    t_end : float
        End time in seconds, greater than ``t_start``; may be ``math.inf`` for the
        final segment of a trajectory.
    coefficients : tuple of float
        ``c_0, c_1, ...`` in ascending powers of ``tau = t - t_start``, SI units
        (``c_k`` in unit/s^k).

    Notes
    -----
    :meth:`evaluate` evaluates the polynomial at any time, inside the interval or
    not; selecting the segment for a time is :class:`PiecewisePolynomial`'s job.
    """

    t_start: float
    t_end: float
    coefficients: tuple[float, ...] = field(default=(0.0,))

    def __post_init__(self) -> None:
        t_start = _finite("t_start", self.t_start)
        t_end = _number("t_end", self.t_end)
        if not (t_end > t_start):
            raise ValueError(f"t_end must be greater than t_start ({t_start}), got {t_end}")
        coefficients = tuple(float(c) for c in np.atleast_1d(np.asarray(self.coefficients, dtype=float)))
        if not coefficients:
            raise ValueError("coefficients must not be empty")
        if not all(math.isfinite(c) for c in coefficients):
            raise ValueError(f"coefficients must be finite, got {coefficients}")
        object.__setattr__(self, "t_start", t_start)
        object.__setattr__(self, "t_end", t_end)
        object.__setattr__(self, "coefficients", coefficients)

    @property
    def degree(self) -> int:
        """Nominal degree, ``len(coefficients) - 1`` (zero leading coefficients are kept)."""
        return len(self.coefficients) - 1

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start

    def derivative_coefficients(self, derivative: int) -> tuple[float, ...]:
        """Coefficients in ``tau`` of the ``derivative``-th derivative (``(0.0,)`` beyond the degree)."""
        k = _derivative_order(derivative)
        if k > self.degree:
            return (0.0,)
        return tuple(c * math.perm(j, k) for j, c in enumerate(self.coefficients) if j >= k)

    def derivative_matrix(self, max_order: int) -> Array:
        """``(max_order + 1, max(degree, max_order) + 1)``: row k is :meth:`derivative_coefficients` ``(k)``
        (``c_j j! / (j - k)!``, the same products), zero-padded; one numpy row per order, not a Python
        generator per coefficient (a per-tick Taylor reference, 000 Sec. 6.3.3, has a segment per tick)."""
        top = _derivative_order(max_order)
        c = np.asarray(self.coefficients, dtype=float)
        matrix = np.zeros((top + 1, max(self.degree, top) + 1))
        for k in range(min(top, self.degree) + 1):
            matrix[k, : c.size - k] = c[k:] * _falling_factorials(k, c.size)
        return matrix

    def evaluate(self, t: ArrayLike, derivative: int = 0) -> Array:
        """The ``derivative``-th time derivative at times ``t`` (same shape as ``t``).

        Parameters
        ----------
        t : array_like
            Times in seconds.
        derivative : int
            Order of the derivative, ``>= 0``; zero beyond the degree.
        """
        coefficients = self.derivative_coefficients(derivative)
        tau = np.asarray(t, dtype=float) - self.t_start
        result = np.full(tau.shape, coefficients[-1])
        for c in coefficients[-2::-1]:
            result = result * tau + c
        return result

    def derivative_values(self, t: float, max_order: int) -> Array:
        """``[y, y', ..., y^(max_order)]`` at the single time ``t``, shape ``(max_order + 1,)``."""
        top = _derivative_order(max_order)
        return np.array([float(self.evaluate(t, k)) for k in range(top + 1)])

    def shifted(self, dt: float) -> PolynomialSegment:
        """The same segment ``dt`` seconds later (coefficients unchanged, they are in ``tau``)."""
        dt = _finite("dt", dt)
        return replace(self, t_start=self.t_start + dt, t_end=self.t_end + dt)


class PiecewisePolynomial:
    """One axis' reference: contiguous :class:`PolynomialSegment` pieces.

    Parameters
    ----------
    segments : sequence of PolynomialSegment
        Non-empty; each ``t_start`` must equal the previous ``t_end`` exactly.

    Notes
    -----
    Before the first segment's ``t_start`` the value is held at the first
    segment's start value with all derivatives zero. The last segment extrapolates
    its own polynomial past its ``t_end``: moves end in a constant "rest" segment
    with ``t_end = inf``, scans in a linear one. A time equal to a boundary belongs
    to the later segment (segments are half-open ``[t_start, t_end)``).
    """

    def __init__(self, segments: Sequence[PolynomialSegment]) -> None:
        segments = tuple(segments)
        if not segments:
            raise ValueError("segments must contain at least one PolynomialSegment")
        for i, segment in enumerate(segments):
            if not isinstance(segment, PolynomialSegment):
                raise ValueError(f"segments[{i}] must be a PolynomialSegment, got {type(segment).__name__}")
        for i in range(1, len(segments)):
            if segments[i].t_start != segments[i - 1].t_end:
                raise ValueError(
                    f"segments must be contiguous: segments[{i}].t_start = {segments[i].t_start!r} "
                    f"but segments[{i - 1}].t_end = {segments[i - 1].t_end!r}"
                )
        self._segments = segments
        self._starts = np.array([segment.t_start for segment in segments])

    def __repr__(self) -> str:
        return (
            f"PiecewisePolynomial({len(self._segments)} segments, t_start={self.t_start}, "
            f"t_end_of_motion={self.t_end_of_motion}, max_degree={self.max_degree})"
        )

    @property
    def segments(self) -> tuple[PolynomialSegment, ...]:
        return self._segments

    @property
    def t_start(self) -> float:
        """Start time of the first segment in seconds."""
        return self._segments[0].t_start

    @property
    def t_end_of_motion(self) -> float:
        """Start time of the final segment (the rest segment of a move, the cruise of a scan)."""
        return self._segments[-1].t_start

    @property
    def max_degree(self) -> int:
        return max(segment.degree for segment in self._segments)

    @property
    def start_value(self) -> float:
        """The value held before :attr:`t_start`."""
        return self._segments[0].coefficients[0]

    @property
    def end_value(self) -> float:
        """The value at :attr:`t_end_of_motion` (the final position of a move)."""
        return self._segments[-1].coefficients[0]

    def _indices(self, times: Array) -> NDArray[np.intp]:
        return np.searchsorted(self._starts, times, side="right") - 1

    def segment_index(self, t: float) -> int:
        """Index of the segment in force at ``t``, ``-1`` before the first segment."""
        return int(self._indices(np.asarray(_number("t", t))))

    def evaluate(self, t: ArrayLike, derivative: int = 0) -> Array:
        """The ``derivative``-th time derivative at times ``t`` (vectorized, same shape as ``t``)."""
        k = _derivative_order(derivative)
        times = np.asarray(t, dtype=float)
        flat = times.ravel()
        out = np.zeros(flat.shape)
        indices = self._indices(flat)
        if k == 0:
            out[indices < 0] = self.start_value
        for i in np.unique(indices[indices >= 0]):
            mask = indices == i
            out[mask] = self._segments[i].evaluate(flat[mask], k)
        return out.reshape(times.shape)

    def derivatives(self, t: ArrayLike, max_order: int) -> Array:
        """``[y, y', ..., y^(max_order)]`` at times ``t``, shape ``(max_order + 1, len(t))``."""
        top = _derivative_order(max_order)
        times = np.atleast_1d(np.asarray(t, dtype=float))
        return np.stack([self.evaluate(times, k) for k in range(top + 1)])

    def shifted(self, dt: float) -> PiecewisePolynomial:
        """The same trajectory ``dt`` seconds later."""
        dt = _finite("dt", dt)
        return PiecewisePolynomial([segment.shifted(dt) for segment in self._segments])

    def concatenate(self, other: PiecewisePolynomial, checked_orders: int = 2) -> PiecewisePolynomial:
        """This trajectory until ``other.t_start``, then ``other``.

        ``other`` must start no earlier than this trajectory's motion ends
        (``other.t_start >= self.t_end_of_motion``); the final segment of ``self`` is
        cut at ``other.t_start`` (dropped when the two times are equal, so a dwell is
        the gap between them). Position, velocity and acceleration must agree at the
        junction (relative tolerance 1e-9, absolute 1e-12 in SI units), else
        ValueError. Jerk is not checked: the order-5 profile steps in jerk at its ends
        by design. ``checked_orders`` (1 or 2) is the highest derivative checked: 1 for
        the order-3 profile, whose acceleration steps at its ends by design.
        """
        if not isinstance(other, PiecewisePolynomial):
            raise ValueError(f"other must be a PiecewisePolynomial, got {type(other).__name__}")
        if checked_orders not in (1, 2):
            raise ValueError(f"checked_orders must be 1 or 2, got {checked_orders!r}")
        t_join = other.t_start
        if t_join < self.t_end_of_motion:
            raise ValueError(
                f"other.t_start ({t_join}) must not be before t_end_of_motion ({self.t_end_of_motion})"
            )
        last = self._segments[-1]
        left = last.derivative_values(t_join, 2)
        right = other._segments[0].derivative_values(t_join, 2)
        for k, name in enumerate(("position", "velocity", "acceleration")[: checked_orders + 1]):
            if not math.isclose(left[k], right[k], rel_tol=_JOIN_REL_TOL, abs_tol=_JOIN_ABS_TOL):
                raise ValueError(
                    f"other does not continue this trajectory at t = {t_join}: {name} {float(right[k])!r} "
                    f"instead of {float(left[k])!r}"
                )
        head = list(self._segments[:-1])
        if t_join > last.t_start:
            head.append(replace(last, t_end=t_join))
        return PiecewisePolynomial(head + list(other._segments))


# --------------------------------------------------------------------------------------------
# constructors


def hold(position: float, t_start: float = 0.0) -> PiecewisePolynomial:
    """A constant trajectory: one rest segment from ``t_start`` to ``inf``."""
    position = _finite("position", position)
    t_start = _finite("t_start", t_start)
    return PiecewisePolynomial([PolynomialSegment(t_start, math.inf, (position,))])


def _accel_segment(start: float, velocity: float, t_acc: float, t_start: float) -> PolynomialSegment:
    """Sixth-order acceleration from rest to ``velocity`` (000 Sec. 2.6 / 2.8).

    ``v(tau) = V (10 s^3 - 15 s^4 + 6 s^5)``, ``s = tau / t_acc``: acceleration and
    jerk vanish at both ends, peak acceleration ``1.875 V / t_acc`` at ``s = 1/2``,
    distance ``V t_acc / 2``.
    """
    coefficients = _scaled(_ACCEL6, velocity * t_acc, t_acc, start)
    return PolynomialSegment(t_start, t_start + t_acc, coefficients)


def _decel_segment(start: float, velocity: float, t_dec: float, t_start: float) -> PolynomialSegment:
    """Mirror image of :func:`_accel_segment`: from ``velocity`` to rest, distance ``V t_dec / 2``."""
    coefficients = list(_scaled(_ACCEL6, -velocity * t_dec, t_dec, start))
    coefficients[1] += velocity
    return PolynomialSegment(t_start, t_start + t_dec, tuple(coefficients))


def accel_cruise_decel(
    start: float,
    distance: float,
    t_acc: float,
    t_con: float,
    t_dec: float,
    t_start: float = 0.0,
) -> PiecewisePolynomial:
    """Sixth-order accelerate / cruise / decelerate move (000 Sec. 2.6, Table 2.1).

    Parameters
    ----------
    start : float
        Start position.
    distance : float
        Signed travel; the move ends at ``start + distance`` (the ``A^ref`` of Table 2.1
        for a move from zero).
    t_acc, t_con, t_dec : float
        Acceleration, constant-velocity and deceleration times in seconds
        (``t_acc``, ``t_dec`` > 0, ``t_con`` >= 0); the positioning time is
        ``t_d = t_acc + t_con + t_dec``.
    t_start : float
        Time the acceleration begins.

    Returns
    -------
    PiecewisePolynomial
        Acceleration (sixth order), cruise at ``V`` (omitted when ``t_con == 0``),
        deceleration (sixth order), then rest to ``inf``, with
        ``V = distance / (t_acc / 2 + t_con + t_dec / 2)``. Position, velocity,
        acceleration and jerk are continuous everywhere (the fourth derivative is not).
    """
    start = _finite("start", start)
    distance = _finite("distance", distance)
    t_acc = _positive("t_acc", t_acc)
    t_con = _non_negative("t_con", t_con)
    t_dec = _positive("t_dec", t_dec)
    t_start = _finite("t_start", t_start)

    velocity = distance / (0.5 * t_acc + t_con + 0.5 * t_dec)
    # Boundary times from the cumulative durations, so the rest starts at exactly t_start + t_d.
    t_cruise_end = t_start + (t_acc + t_con)
    t_d = t_start + (t_acc + t_con + t_dec)
    accel = _accel_segment(start, velocity, t_acc, t_start)
    segments = [accel]
    position = start + 0.5 * velocity * t_acc
    if t_con > 0.0:
        segments.append(PolynomialSegment(accel.t_end, t_cruise_end, (position, velocity)))
        position += velocity * t_con
    decel = _decel_segment(position, velocity, t_dec, segments[-1].t_end)
    segments.append(replace(decel, t_end=t_d))
    segments.append(PolynomialSegment(t_d, math.inf, (start + distance,)))
    return PiecewisePolynomial(segments)


def back_and_forth(
    start: float, distance: float, t_acc: float, t_con: float, t_dec: float, dwell_s: float, strokes: int = 2,
    t_start: float = 0.0,
) -> PiecewisePolynomial:
    """``strokes`` :func:`accel_cruise_decel` moves of ``distance``, alternately out and back, ``dwell_s`` apart.

    000 Fig. 9.7 (Sec. 9.5): with ``t_acc = t_con = t_dec = 0.5`` s and a 0.5 s dwell the
    acceleration regions are 0-0.5, 1-1.5, 2-2.5 and 3-3.5 s and the velocity is constant in
    0.5-1 and 2.5-3 s. The velocity of each acceleration is the 5th-order polynomial
    ``10 s^3 - 15 s^4 + 6 s^5`` (its position the 6th-order integral).
    """
    strokes = int(strokes)
    if strokes < 1:
        raise ValueError(f"strokes must be >= 1, got {strokes}")
    dwell_s = _non_negative("dwell_s", dwell_s)
    result = accel_cruise_decel(start, distance, t_acc, t_con, t_dec, t_start)
    for i in range(1, strokes):
        t = result.t_end_of_motion + dwell_s
        sign = -1.0 if i % 2 else 1.0
        result = result.concatenate(accel_cruise_decel(result.end_value, sign * distance, t_acc, t_con, t_dec, t))
    return result


def point_to_point(
    start: float, end: float, duration_s: float, order: int, t_start: float = 0.0
) -> PiecewisePolynomial:
    """Rest-to-rest move from ``start`` to ``end`` in ``duration_s`` seconds.

    Parameters
    ----------
    start, end : float
        Start and target positions.
    duration_s : float
        Move time in seconds (> 0).
    order : {3, 5, 6, 7}
        3: cubic ``3 s^2 - 2 s^3``, velocity zero at both ends, the acceleration
        stepping to ``+-6 (end - start) / duration_s^2`` there (the "third-order
        polynomial" speed reference of 000 Sec. 6.4.3). 5: quintic
        ``10 s^3 - 15 s^4 + 6 s^5``, velocity and acceleration zero at
        both ends (the 5th-order polynomial of 000 Sec. 3.6). 7: septic
        ``35 s^4 - 84 s^5 + 70 s^6 - 20 s^7``, velocity, acceleration and jerk zero
        at both ends (002 Sec. 4.1, 0 -> 100 um in 20 ms). 6: the sixth-order
        profile of :func:`accel_cruise_decel` with ``t_con = 0`` and
        ``t_acc = t_dec = duration_s / 2`` (000 Sec. 2.6).
    t_start : float
        Time the move begins.

    Returns
    -------
    PiecewisePolynomial
        The move followed by a rest segment at ``end`` to ``inf``.
    """
    start = _finite("start", start)
    end = _finite("end", end)
    duration_s = _positive("duration_s", duration_s)
    order = _order("order", order)
    t_start = _finite("t_start", t_start)
    if order == 6:
        half = 0.5 * duration_s
        return accel_cruise_decel(start, end - start, half, 0.0, half, t_start)
    shape = {3: _CUBIC, 5: _QUINTIC, 7: _SEPTIC}[order]
    t_end = t_start + duration_s
    move = PolynomialSegment(t_start, t_end, _scaled(shape, end - start, duration_s, start))
    return PiecewisePolynomial([move, PolynomialSegment(t_end, math.inf, (end,))])


def scan(v_const: float, t_acc: float, start: float = 0.0, t_start: float = 0.0) -> PiecewisePolynomial:
    """Gantry scan: accelerate from rest to ``v_const``, then constant velocity (000 Sec. 2.8).

    Parameters
    ----------
    v_const : float
        Constant scan velocity (Table 2.2(a): 0.6 m/s).
    t_acc : float
        Time from the start of acceleration until the acceleration becomes zero
        (Table 2.2(a): 0.706 s); after it "v_const does not change".
    start : float
        Start position.
    t_start : float
        Time the acceleration begins.

    Returns
    -------
    PiecewisePolynomial
        The sixth-order acceleration segment of :func:`accel_cruise_decel` (peak
        acceleration ``1.875 v_const / t_acc``, distance ``v_const t_acc / 2``), then
        a linear segment at ``v_const`` to ``inf``.
    """
    v_const = _finite("v_const", v_const)
    t_acc = _positive("t_acc", t_acc)
    start = _finite("start", start)
    t_start = _finite("t_start", t_start)
    accel = _accel_segment(start, v_const, t_acc, t_start)
    cruise = PolynomialSegment(accel.t_end, math.inf, (start + 0.5 * v_const * t_acc, v_const))
    return PiecewisePolynomial([accel, cruise])


def _whole_ticks(name: str, duration_s: float, tick_period_s: float) -> int:
    """``duration_s / tick_period_s`` as an integer >= 1; ValueError unless whole (relative tolerance 1e-9)."""
    exact = duration_s / tick_period_s
    ticks = round(exact)
    if ticks < 1 or abs(exact - ticks) > _WHOLE_TICKS_REL_TOL * exact:
        raise ValueError(
            f"{name} = {duration_s!r} s is not a whole number of ticks of T_u = {tick_period_s!r} s "
            f"({exact!r} ticks)"
        )
    return ticks


def _taylor_ticks(
    derivatives: Callable[[float], Sequence[float]], ticks: int, tick_period_s: float, t_start: float,
    degree: int = _TAYLOR_DEGREE,
) -> PiecewisePolynomial:
    """A smooth function as one Taylor polynomial per tick of T_u, then rest at its final value.

    Parameters
    ----------
    derivatives : callable
        ``derivatives(elapsed)`` is ``[y, y', ..., y^(degree)]`` (at least ``degree + 1``
        values) at ``t_start + elapsed``; ``elapsed = k T_u`` is formed from the tick ``k``,
        so the function is evaluated at each tick's own time, not at a sum of rounded steps.
    ticks : int
        Number of tick intervals (>= 1).
    tick_period_s, t_start : float
        T_u and the start time in seconds.
    degree : int
        Degree of each segment.

    Returns
    -------
    PiecewisePolynomial
        Segment ``k`` on ``[t_start + k T_u, t_start + (k + 1) T_u)`` with coefficients
        ``y^(j)(t_k) / j!``: value and derivatives up to ``degree`` are the function's own at
        every tick (the rounding of the function aside). At the end of a segment it differs
        from the next one's start by the Taylor remainder; for ``sin(omega t)`` that is at most
        ``(omega T_u)^(degree + 1) / (degree + 1)!`` relative to the amplitude, for
        ``exp(-t / tau)`` ``(T_u / tau)^(degree + 1) / (degree + 1)!``. After the last tick,
        a rest segment at the function's value at ``t_start + ticks T_u`` to ``inf``.
    """
    # Every boundary computed once from its tick and shared by the two segments it separates,
    # so the segments are exactly contiguous.
    boundaries = [t_start + k * tick_period_s for k in range(ticks + 1)]
    factorials = [float(math.factorial(j)) for j in range(degree + 1)]
    segments = []
    for k in range(ticks):
        values = derivatives(k * tick_period_s)
        coefficients = tuple(float(values[j]) / factorials[j] for j in range(degree + 1))
        segments.append(PolynomialSegment(boundaries[k], boundaries[k + 1], coefficients))
    final = float(derivatives(ticks * tick_period_s)[0])
    segments.append(PolynomialSegment(boundaries[-1], math.inf, (final,)))
    return PiecewisePolynomial(segments)


def sine(
    amplitude: float, frequency_hz: float, cycles: float, tick_period_s: float, offset: float = 0.0,
    phase_deg: float = 0.0, t_start: float = 0.0,
) -> PiecewisePolynomial:
    """Sinusoid ``offset + amplitude sin(2 pi f (t - t_start) + phase)`` for ``cycles`` periods, then rest.

    The sinusoidal current reference of the PMSM experiments (000 Sec. 6.3.3: "a
    sinusoidal wave with a frequency of 100 Hz").

    Parameters
    ----------
    amplitude : float
        Amplitude (finite; a negative one is the same as 180 degrees of phase).
    frequency_hz : float
        Frequency ``f`` in Hz (> 0).
    cycles : float
        Number of periods (> 0, not necessarily whole); ``cycles / f`` must be a whole
        number of ticks of ``tick_period_s`` (relative tolerance 1e-9), else ValueError.
    tick_period_s : float
        T_u in seconds (> 0): every segment starts on a tick of it (when ``t_start`` does).
    offset : float
        The value the sinusoid oscillates about.
    phase_deg : float
        Phase at ``t_start`` in degrees.
    t_start : float
        Time the sinusoid begins.

    Returns
    -------
    PiecewisePolynomial
        One degree-7 Taylor segment per tick (see :func:`_taylor_ticks`: the value at tick
        ``k`` is ``offset + amplitude * math.sin(2 pi f k T_u + phase)``), then a rest
        segment at the value reached at ``t_start + cycles / f``. Before ``t_start`` the value
        is held at ``offset + amplitude sin(phase)``. Unless the phase there is +-90 degrees
        the velocity steps at ``t_start`` and at the end (from and to rest).
    """
    amplitude = _finite("amplitude", amplitude)
    frequency_hz = _positive("frequency_hz", frequency_hz)
    cycles = _positive("cycles", cycles)
    tick_period_s = _positive("tick_period_s", tick_period_s)
    offset = _finite("offset", offset)
    phase = math.radians(_finite("phase_deg", phase_deg))
    t_start = _finite("t_start", t_start)
    ticks = _whole_ticks(f"cycles / frequency_hz ({cycles!r} / {frequency_hz!r} Hz)", cycles / frequency_hz,
                         tick_period_s)
    omega = 2.0 * math.pi * frequency_hz

    def derivatives(elapsed: float) -> list[float]:
        angle = omega * elapsed + phase
        s, c = math.sin(angle), math.cos(angle)
        cycle = (s, c, -s, -c)  # d/dt sin = cos, d/dt cos = -sin
        values = [amplitude * omega**j * cycle[j % 4] for j in range(_TAYLOR_DEGREE + 1)]
        values[0] += offset
        return values

    return _taylor_ticks(derivatives, ticks, tick_period_s, t_start)


def first_order_step(
    start: float, end: float, time_constant_s: float, duration_s: float, tick_period_s: float,
    t_start: float = 0.0,
) -> PiecewisePolynomial:
    """First-order delayed step ``start + (end - start)(1 - exp(-(t - t_start) / tau))``, then rest.

    000 Sec. 6.3.3: "a first-order delayed step-type trajectory, in order to test the
    transient response. The time constant of the trajectory is equal to 1 ms."

    Parameters
    ----------
    start, end : float
        Initial value and the value approached as ``t -> inf``.
    time_constant_s : float
        ``tau`` in seconds (> 0).
    duration_s : float
        How long the exponential is followed (> 0, a whole number of ticks of
        ``tick_period_s``, relative tolerance 1e-9, else ValueError).
    tick_period_s : float
        T_u in seconds (> 0).
    t_start : float
        Time the step begins.

    Returns
    -------
    PiecewisePolynomial
        One degree-7 Taylor segment per tick (see :func:`_taylor_ticks`), then a rest
        segment at the value reached at ``t_start + duration_s`` (``end`` only to within
        ``exp(-duration_s / tau)``). The velocity steps at ``t_start`` from 0 to
        ``(end - start) / tau``, as the reference of 000 Sec. 6.3.3 does, and at the end to 0.
    """
    start = _finite("start", start)
    distance = _finite("end", end) - start
    tau = _positive("time_constant_s", time_constant_s)
    duration_s = _positive("duration_s", duration_s)
    tick_period_s = _positive("tick_period_s", tick_period_s)
    t_start = _finite("t_start", t_start)
    ticks = _whole_ticks("duration_s", duration_s, tick_period_s)

    def derivatives(elapsed: float) -> list[float]:
        x = elapsed / tau
        decay = math.exp(-x)
        # 1 - exp(-x) as -expm1(-x): no cancellation near the start
        values = [start - distance * math.expm1(-x)]
        values += [distance * (-1.0) ** (j + 1) * decay / tau**j for j in range(1, _TAYLOR_DEGREE + 1)]
        return values

    return _taylor_ticks(derivatives, ticks, tick_period_s, t_start)


@dataclass(frozen=True)
class Move:
    """One step of a multi-axis move list.

    Parameters
    ----------
    targets : dict of str to float
        Axis name -> absolute target position; axes not named hold their position.
    duration_s : float
        Move time in seconds (> 0), common to all axes.
    order : {3, 5, 6, 7}
        Polynomial order, see :func:`point_to_point`.
    dwell_s : float
        Rest after the move before the next one starts, in seconds (>= 0).
    """

    targets: dict[str, float]
    duration_s: float
    order: int = 7
    dwell_s: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.targets, Mapping):
            raise ValueError(f"targets must be a mapping of axis name to position, got {self.targets!r}")
        targets = {}
        for axis, value in self.targets.items():
            if not isinstance(axis, str):
                raise ValueError(f"targets keys must be axis names (str), got {axis!r}")
            targets[axis] = _finite(f"targets[{axis!r}]", value)
        object.__setattr__(self, "targets", targets)
        object.__setattr__(self, "duration_s", _positive("duration_s", self.duration_s))
        object.__setattr__(self, "order", _order("order", self.order))
        object.__setattr__(self, "dwell_s", _non_negative("dwell_s", self.dwell_s))


def sequence(
    initial: Mapping[str, float], moves: Sequence[Move], t_start: float = 0.0
) -> dict[str, PiecewisePolynomial]:
    """Multi-axis move sequence.

    Parameters
    ----------
    initial : mapping of str to float
        Axis name -> position at ``t_start``; defines the axes.
    moves : sequence of Move
        Executed in order; move ``i + 1`` starts when move ``i``'s dwell ends, i.e.
        ``duration_s + dwell_s`` after move ``i`` started. Every axis gets a segment
        in every move (a constant one for axes the move does not name).
    t_start : float
        Time the first move starts.

    Returns
    -------
    dict of str to PiecewisePolynomial
        One trajectory per axis of ``initial``, each ending in a rest segment
        (a plain :func:`hold` when ``moves`` is empty).
    """
    positions = {axis: _finite(f"initial[{axis!r}]", value) for axis, value in initial.items()}
    t = _finite("t_start", t_start)
    result = {axis: hold(position, t) for axis, position in positions.items()}
    for i, move in enumerate(moves):
        if not isinstance(move, Move):
            raise ValueError(f"moves[{i}] must be a Move, got {type(move).__name__}")
        result = append_move(result, move, t, f"moves[{i}]", first=i == 0)
        # Next start from the rest segment's own start time, so the join is exact.
        t = next(iter(result.values())).t_end_of_motion + move.dwell_s
    return result


def append_move(
    trajectories: Mapping[str, PiecewisePolynomial], move: Move, t_start: float, name: str = "move",
    first: bool = False,
) -> dict[str, PiecewisePolynomial]:
    """The trajectories with ``move`` starting at ``t_start`` (from where each axis rests).

    Every axis gets a segment (a constant one for axes the move does not name).
    ``first`` replaces a pure hold instead of appending to it. This is the one
    construction of moves, used by :func:`sequence` and by the trajectory
    generator node, so a commanded move and a programmed one are the same polynomial.
    """
    unknown = sorted(set(move.targets) - set(trajectories))
    if unknown:
        raise ValueError(
            f"{name} targets unknown axis {', '.join(map(repr, unknown))}; axes are {sorted(trajectories)}"
        )
    t = _finite("t_start", t_start)
    result = {}
    for axis, trajectory in trajectories.items():
        position = trajectory.end_value
        if axis in move.targets:
            step = point_to_point(position, move.targets[axis], move.duration_s, move.order, t)
        else:
            t_end = t + move.duration_s
            still = (position,)
            step = PiecewisePolynomial([PolynomialSegment(t, t_end, still), PolynomialSegment(t_end, math.inf, still)])
        # the order-3 profile steps in acceleration at its ends by design (see point_to_point)
        result[axis] = step if first else trajectory.concatenate(step, 1 if move.order == 3 else 2)
    return result


# --------------------------------------------------------------------------------------------
# sampling on the tick grid


def boundary_ticks(trajectory: PiecewisePolynomial, tick_period_s: float, name: str = "trajectory") -> list[int]:
    """Start tick of every segment; raises unless each boundary lies on a tick of T_u.

    Sampling in integer ticks (DESIGN.md "ticks, not floats") keeps the choice of
    the segment at a boundary exact: tick ``k`` uses the segment with the largest
    start tick ``<= k``.
    """
    ticks = []
    for i, segment in enumerate(trajectory.segments):
        exact = segment.t_start / tick_period_s
        tick = round(exact)
        if abs(exact - tick) > 1e-6:
            raise ValueError(
                f"{name}: segment {i} starts at t = {segment.t_start!r} s, which is not a multiple of "
                f"T_u = {tick_period_s!r} s (move durations and dwell times must be whole ticks)"
            )
        ticks.append(tick)
    return ticks


class TickSampler:
    """``[y, y', ..., y^(d)]`` of a trajectory at integer ticks, with the segment chosen by tick.

    ``tau = (k - k_start) T_u`` is formed from integers, so a boundary tick always
    takes the later segment's right-limit values, whatever the float rounding of
    ``k T_u``.
    """

    def __init__(self, trajectory: PiecewisePolynomial, tick_period_s: float, max_order: int,
                 name: str = "trajectory") -> None:
        self.trajectory = trajectory
        self.tick_period_s = float(tick_period_s)
        self.max_order = int(max_order)
        self._starts = np.array(boundary_ticks(trajectory, tick_period_s, name))
        self._coefficients = [
            [np.array(segment.derivative_coefficients(k)) for k in range(self.max_order + 1)]
            for segment in trajectory.segments
        ]

    @property
    def end_of_motion_tick(self) -> int:
        return int(self._starts[-1])

    def derivatives(self, tick: int) -> Array:
        """Shape ``(max_order + 1,)``: the derivatives at tick ``tick``."""
        i = int(np.searchsorted(self._starts, tick, side="right")) - 1
        out = np.zeros(self.max_order + 1)
        if i < 0:
            out[0] = self.trajectory.start_value
            return out
        tau = (tick - int(self._starts[i])) * self.tick_period_s
        for k, coefficients in enumerate(self._coefficients[i]):
            value = coefficients[-1]
            for c in coefficients[-2::-1]:
                value = value * tau + c
            out[k] = value
        return out

    def block(self, first_tick: int, count: int) -> Array:
        """Shape ``(count, max_order + 1)`` for ticks ``first_tick .. first_tick + count - 1``."""
        return np.stack([self.derivatives(first_tick + j) for j in range(count)])
