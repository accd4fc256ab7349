"""Space-vector pulses of a three-phase inverter from dq switching times (000 Sec. 5.4.4).

The multirate PWM controller (000 Ch. 5) designs on the dq model discretized by the PWM hold
(:func:`stage_cell.core.discretize.pwm_hold`, ``E = V_dc``): its inputs are the switching times
``Delta T_d``, ``Delta T_q``, volt-seconds ``V_dc Delta T`` per carrier period on each axis. A
three-phase inverter cannot output them directly; it outputs one of the eight switching states of
its three legs. This module turns the two switching times into the symmetric pulse pattern of one
carrier period whose volt-seconds in the alpha-beta plane are exactly ``V_dc Delta T_alpha-beta``:

1. dq -> alpha-beta, 000 eq. (5.11): ``[Delta T_alpha, Delta T_beta] = R(theta) [Delta T_d, Delta T_q]``.
2. The region (Fig. 5.8, not in the text: the six 60-degree sectors, region I from 0 to 60 degrees
   counter-clockwise) picks the two active vectors ``V_i``, ``V_j`` next to the reference (Table 5.2).
3. Their dwell times are ``sqrt(3/2) Delta T_i`` and ``sqrt(3/2) Delta T_j`` (Table 5.2, rebuilt below:
   the printed table is partly illegible), the zero vector ``V_0`` takes the rest of the period.
4. The order ``V_0 -> V_i -> V_j -> V_i -> V_0`` (Table 5.3) switches one leg at a time; the pattern is
   symmetric about the period's centre, as the PWM hold assumes.

The transforms are the absolute (power-invariant) ones the text names: ``v_alpha-beta =
sqrt(2/3) [[1, -1/2, -1/2], [0, sqrt(3)/2, -sqrt(3)/2]] v_uvw``, so an active vector is
``sqrt(2/3) V_dc`` long, and ``sqrt(3/2)`` is the factor from two-phase to three-phase time.

Table 5.2 rebuilt (``s = sqrt(3)``; ``V_1`` = (u, v, w) = (1, 0, 0) at 0 degrees, then 60 degrees apart
counter-clockwise: ``V_2`` (1, 1, 0), ``V_3`` (0, 1, 0), ``V_4`` (0, 1, 1), ``V_5`` (0, 0, 1), ``V_6`` (1, 0, 1)):

========  =========  ==============================  ==============================
region    V_i, V_j   Delta T_i                       Delta T_j
========  =========  ==============================  ==============================
I         V_1, V_2   Delta T_a - Delta T_b / s       2 Delta T_b / s
II        V_3, V_2   -Delta T_a + Delta T_b / s      Delta T_a + Delta T_b / s
III       V_3, V_4   2 Delta T_b / s                 -Delta T_a - Delta T_b / s
IV        V_5, V_4   -2 Delta T_b / s                -Delta T_a + Delta T_b / s
V         V_5, V_6   -Delta T_a - Delta T_b / s      Delta T_a - Delta T_b / s
VI        V_1, V_6   Delta T_a + Delta T_b / s       -2 Delta T_b / s
========  =========  ==============================  ==============================

``V_i`` is always the vector with one leg high (odd), so each step of Table 5.3 switches one leg. The
linear range is the hexagon's inscribed circle: ``|Delta T_alpha-beta| <= T_u / sqrt(2)``, a dq voltage
of ``V_dc / sqrt(2)``; :func:`svm_pulses` refuses a reference outside the hexagon
(``sqrt(3/2) (Delta T_i + Delta T_j) > T_u``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: the switching states (leg u, v, w high = 1) of the basic vectors V_0 .. V_7
SWITCHING_STATES: tuple[tuple[int, int, int], ...] = (
    (0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 1, 1), (0, 0, 1), (1, 0, 1), (1, 1, 1),
)
#: region (1 .. 6) -> (i, j): the two active vectors of Table 5.2, the one-leg vector first
REGION_VECTORS: dict[int, tuple[int, int]] = {1: (1, 2), 2: (3, 2), 3: (3, 4), 4: (5, 4), 5: (5, 6), 6: (1, 6)}
_SQRT3 = math.sqrt(3.0)
#: sqrt(3/2): two-phase switching time -> three-phase dwell time (000 Sec. 5.4.4)
TWO_TO_THREE_PHASE = math.sqrt(1.5)


@dataclass(frozen=True)
class Segment:
    """One interval of a carrier period: the basic vector ``vector`` (0 .. 7) for ``duration_s``."""

    vector: int
    duration_s: float

    @property
    def state(self) -> tuple[int, int, int]:
        """Legs (u, v, w) high (1) or low (0)."""
        return SWITCHING_STATES[self.vector]


@dataclass(frozen=True)
class SvmPulses:
    """The pulse pattern of one carrier period (:func:`svm_pulses`)."""

    region: int  # 1 .. 6 (I .. VI)
    alpha_beta_s: tuple[float, float]  # (Delta T_alpha, Delta T_beta), eq. (5.11)
    two_phase_times_s: tuple[float, float]  # (Delta T_i, Delta T_j) of Table 5.2
    segments: tuple[Segment, ...]  # V_0 -> V_i -> V_j -> V_i -> V_0, Table 5.3
    #: the reference lay beyond the hexagon and was scaled onto it (``saturate=True``): the factor (1: none)
    scale: float = 1.0

    @property
    def dwell_times_s(self) -> tuple[float, float]:
        """Time of ``V_i`` and of ``V_j`` in the period: ``sqrt(3/2) Delta T_i``, ``sqrt(3/2) Delta T_j``."""
        return (TWO_TO_THREE_PHASE * self.two_phase_times_s[0], TWO_TO_THREE_PHASE * self.two_phase_times_s[1])


def dq_to_alpha_beta(d: float, q: float, theta_rad: float) -> tuple[float, float]:
    """000 eq. (5.11): ``[a, b] = [[cos, -sin], [sin, cos]] [d, q]`` at the electrical angle ``theta_rad``."""
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    return c * d - s * q, s * d + c * q


def region_of(alpha: float, beta: float) -> int:
    """The 60-degree sector (1 .. 6) of ``(alpha, beta)``; a boundary belongs to the sector it starts."""
    angle = math.atan2(beta, alpha) % (2 * math.pi)
    return min(int(angle // (math.pi / 3)) + 1, 6)


def two_phase_times(region: int, alpha: float, beta: float) -> tuple[float, float]:
    """``(Delta T_i, Delta T_j)`` of Table 5.2 (rebuilt, see the module docstring) in ``region``."""
    table = {
        1: (alpha - beta / _SQRT3, 2 * beta / _SQRT3),
        2: (-alpha + beta / _SQRT3, alpha + beta / _SQRT3),
        3: (2 * beta / _SQRT3, -alpha - beta / _SQRT3),
        4: (-2 * beta / _SQRT3, -alpha + beta / _SQRT3),
        5: (-alpha - beta / _SQRT3, alpha - beta / _SQRT3),
        6: (alpha + beta / _SQRT3, -2 * beta / _SQRT3),
    }
    return table[region]


def svm_pulses(d_s: float, q_s: float, theta_rad: float, period_s: float, saturate: bool = False) -> SvmPulses:
    """The symmetric space-vector pattern of one carrier period for the switching times ``(d_s, q_s)``.

    Parameters
    ----------
    d_s, q_s : float
        ``Delta T_d``, ``Delta T_q`` in seconds (volt-seconds over ``V_dc``), the PWM-hold model's inputs.
    theta_rad : float
        Electrical angle of the d axis.
    period_s : float
        Carrier period ``T_u``.
    saturate : bool
        Beyond the hexagon, scale the reference onto it along its direction (what an inverter can do: the
        zero vector's time is then 0), instead of raising.

    Returns
    -------
    SvmPulses
        Region, the alpha-beta times, Table 5.2's times and the five segments of Table 5.3 (zero-length
        segments kept, so every pattern has the same shape).

    Raises
    ------
    ValueError
        If a time is not finite, or the reference lies outside the hexagon (over-modulation): the
        message gives the dq voltage's share of the linear range ``V_dc / sqrt(2)``.
    """
    for name, value in (("Delta T_d", d_s), ("Delta T_q", q_s), ("theta", theta_rad), ("T_u", period_s)):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
    if not period_s > 0:
        raise ValueError(f"the carrier period must be positive, got {period_s!r} s")
    alpha, beta = dq_to_alpha_beta(d_s, q_s, theta_rad)
    region = region_of(alpha, beta)
    t_i, t_j = two_phase_times(region, alpha, beta)
    # the sector's times are >= 0 up to rounding; clip the rounding so that a duration is never negative
    t_i, t_j = max(t_i, 0.0), max(t_j, 0.0)
    dwell_i, dwell_j = TWO_TO_THREE_PHASE * t_i, TWO_TO_THREE_PHASE * t_j
    zero = period_s - dwell_i - dwell_j
    scale = 1.0
    if zero < -1e-12 * period_s and saturate:
        scale = period_s / (dwell_i + dwell_j)
        t_i, t_j, dwell_i, dwell_j, zero = t_i * scale, t_j * scale, dwell_i * scale, dwell_j * scale, 0.0
        alpha, beta = alpha * scale, beta * scale
    if zero < -1e-12 * period_s:
        share = math.hypot(alpha, beta) / (period_s / math.sqrt(2.0))
        raise ValueError(
            f"switching times (d, q) = ({d_s:.6g}, {q_s:.6g}) s are beyond what the inverter can output in "
            f"T_u = {period_s:.6g} s (region {region}: active {dwell_i + dwell_j:.6g} s > T_u; "
            f"{share:.3g} x the linear range V_dc / sqrt(2))")
    zero = max(zero, 0.0)
    i, j = REGION_VECTORS[region]
    segments = (Segment(0, zero / 2), Segment(i, dwell_i / 2), Segment(j, dwell_j), Segment(i, dwell_i / 2),
                Segment(0, zero / 2))
    return SvmPulses(region, (alpha, beta), (t_i, t_j), segments, scale)


def alpha_beta_of_state(state: Sequence[int], v_dc: float) -> tuple[float, float]:
    """The alpha-beta voltage of a switching state (absolute transform of the leg voltages ``v_dc s``)."""
    u, v, w = (v_dc * float(x) for x in state)
    k = math.sqrt(2.0 / 3.0)
    return k * (u - v / 2 - w / 2), k * (_SQRT3 / 2) * (v - w)


def volt_seconds(pulses: SvmPulses, v_dc: float) -> tuple[float, float]:
    """The pattern's alpha-beta volt-seconds over the period: ``V_dc (Delta T_alpha, Delta T_beta)`` by design."""
    total = np.zeros(2)
    for segment in pulses.segments:
        total += np.asarray(alpha_beta_of_state(segment.state, v_dc)) * segment.duration_s
    return float(total[0]), float(total[1])


def leg_switchings(pulses: SvmPulses) -> int:
    """How many leg transitions the pattern makes inside the period (Table 5.3's order: one per step)."""
    states = [segment.state for segment in pulses.segments]
    return sum(sum(a != b for a, b in zip(s, t, strict=True)) for s, t in zip(states, states[1:], strict=False))
