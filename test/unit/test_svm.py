"""Space-vector pulses from dq switching times (000 Sec. 5.4.4, eq. (5.11), Tables 5.2-5.3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stage_cell.core.svm import (
    REGION_VECTORS,
    TWO_TO_THREE_PHASE,
    alpha_beta_of_state,
    dq_to_alpha_beta,
    leg_switchings,
    region_of,
    svm_pulses,
    two_phase_times,
    volt_seconds,
)

T_U = 0.2e-3  # 000 Sec. 5.2: the carrier period
V_DC = 60.0  # 000 Sec. 5.6
LINEAR_RADIUS = T_U / math.sqrt(2.0)  # the hexagon's inscribed circle in alpha-beta switching time


def _reference(angle_deg: float, share: float) -> tuple[float, float]:
    """(Delta T_alpha, Delta T_beta) at ``angle_deg`` and ``share`` of the linear range (theta = 0: d = alpha)."""
    radius = share * LINEAR_RADIUS
    return radius * math.cos(math.radians(angle_deg)), radius * math.sin(math.radians(angle_deg))


ANGLES = [5.0 + 10.0 * k for k in range(36)]  # every region, away from and near its edges


@pytest.mark.parametrize("angle", ANGLES)
@pytest.mark.parametrize("share", [0.02, 0.5, 0.999])
def test_the_pulses_volt_seconds_are_v_dc_times_the_alpha_beta_switching_times(angle: float, share: float) -> None:
    """What the PWM-hold model assumes the inverter applies (E = V_dc, Sec. 5.4.4), in all six regions: the
    pattern's alpha-beta volt-seconds equal ``V_dc (Delta T_alpha, Delta T_beta)`` to rounding, the period is
    filled exactly, the pattern is symmetric about its centre, and each step switches one leg (Table 5.3)."""
    alpha, beta = _reference(angle, share)
    pulses = svm_pulses(alpha, beta, 0.0, T_U)
    assert pulses.region == int(angle // 60) + 1
    got = volt_seconds(pulses, V_DC)
    np.testing.assert_allclose(got, (V_DC * alpha, V_DC * beta), rtol=1e-12, atol=1e-15 * V_DC * T_U)
    durations = [segment.duration_s for segment in pulses.segments]
    assert math.isclose(sum(durations), T_U, rel_tol=1e-14) and min(durations) >= 0.0
    assert [s.vector for s in pulses.segments] == [s.vector for s in reversed(pulses.segments)]
    i, j = REGION_VECTORS[pulses.region]
    assert [s.vector for s in pulses.segments] == [0, i, j, i, 0]
    assert leg_switchings(pulses) == 4


@pytest.mark.parametrize("region", range(1, 7))
def test_table_5_2_as_rebuilt_is_the_solution_of_the_two_adjacent_vectors(region: int) -> None:
    """Table 5.2 is partly illegible in the text; the rebuilt closed forms equal the dwell times solved from the
    absolute transform's vectors: ``t_i V_i + t_j V_j = V_dc Delta T_alpha-beta`` and ``t = sqrt(3/2) Delta T``."""
    alpha, beta = _reference(60.0 * (region - 1) + 23.0, 0.7)
    i, j = REGION_VECTORS[region]
    vectors = np.column_stack([alpha_beta_of_state(_state(i), V_DC), alpha_beta_of_state(_state(j), V_DC)])
    dwell = np.linalg.solve(vectors, V_DC * np.array([alpha, beta]))
    np.testing.assert_allclose(TWO_TO_THREE_PHASE * np.array(two_phase_times(region, alpha, beta)), dwell,
                               rtol=1e-12)
    assert np.all(dwell > 0)
    # each active vector is sqrt(2/3) V_dc long, 60 degrees from its neighbours
    for k in range(1, 7):
        a, b = alpha_beta_of_state(_state(k), V_DC)
        assert math.isclose(math.hypot(a, b), math.sqrt(2 / 3) * V_DC, rel_tol=1e-14)
        assert math.isclose(math.degrees(math.atan2(b, a)) % 360, 60.0 * (k - 1), abs_tol=1e-9)


def _state(vector: int) -> tuple[int, int, int]:
    from stage_cell.core.svm import SWITCHING_STATES

    return SWITCHING_STATES[vector]


def test_the_texts_region_vi_example() -> None:
    """000 Sec. 5.4.4, Fig. 5.7: in region VI the pulses are V_0 -> V_1 -> V_6 -> V_1 -> V_0 with
    ``Delta T_1 = sqrt(3/2) Delta T_i`` and ``Delta T_6 = sqrt(3/2) Delta T_j`` (Table 5.2's last column:
    ``Delta T_i = Delta T_alpha + Delta T_beta / sqrt(3)``, ``Delta T_j = -2 Delta T_beta / sqrt(3)``)."""
    alpha, beta = _reference(330.0, 0.6)
    pulses = svm_pulses(alpha, beta, 0.0, T_U)
    assert pulses.region == 6
    assert [s.vector for s in pulses.segments] == [0, 1, 6, 1, 0]
    t_i, t_j = alpha + beta / math.sqrt(3), -2 * beta / math.sqrt(3)
    assert pulses.dwell_times_s == pytest.approx((math.sqrt(1.5) * t_i, math.sqrt(1.5) * t_j), rel=1e-14)
    assert pulses.segments[1].duration_s + pulses.segments[3].duration_s == pytest.approx(math.sqrt(1.5) * t_i)
    assert pulses.segments[2].duration_s == pytest.approx(math.sqrt(1.5) * t_j, rel=1e-14)


def test_eq_5_11_rotates_dq_into_alpha_beta() -> None:
    assert dq_to_alpha_beta(1.0, 0.0, 0.0) == (1.0, 0.0)
    np.testing.assert_allclose(dq_to_alpha_beta(1.0, 0.0, math.pi / 2), (0.0, 1.0), atol=1e-16)
    np.testing.assert_allclose(dq_to_alpha_beta(0.0, 1.0, math.pi / 2), (-1.0, 0.0), atol=1e-16)
    d, q, theta = 3e-5, -4e-5, 1.234
    alpha, beta = dq_to_alpha_beta(d, q, theta)
    assert math.hypot(alpha, beta) == pytest.approx(math.hypot(d, q), rel=1e-15)  # a rotation
    pulses = svm_pulses(d, q, theta, T_U)
    np.testing.assert_allclose(volt_seconds(pulses, V_DC), (V_DC * alpha, V_DC * beta), rtol=1e-12)


def test_the_linear_range_is_the_hexagon_and_beyond_it_the_error_says_how_far() -> None:
    """The inscribed circle (``V_dc / sqrt(2)`` in dq voltage) fits at every angle; the hexagon's corners reach
    ``2 / sqrt(3)`` of it; past the hexagon the pulses do not fit in ``T_u``: refused, with the share."""
    for angle in np.linspace(0.0, 360.0, 73):
        svm_pulses(*_reference(float(angle), 1.0 - 1e-12), 0.0, T_U)
    corner = 2 / math.sqrt(3)
    svm_pulses(*_reference(60.0, corner * (1 - 1e-9)), 0.0, T_U)  # a corner: exactly one active vector
    with pytest.raises(ValueError, match=r"beyond what the inverter can output.*region 1.*1\.0[0-9]* x the linear"):
        svm_pulses(*_reference(30.0, 1.01), 0.0, T_U)
    with pytest.raises(ValueError, match="Delta T_q must be finite"):
        svm_pulses(0.0, math.nan, 0.0, T_U)


def test_regions_are_the_sixty_degree_sectors_counter_clockwise_from_alpha() -> None:
    assert [region_of(math.cos(math.radians(a)), math.sin(math.radians(a))) for a in (1, 61, 121, 181, 241, 301)] \
        == [1, 2, 3, 4, 5, 6]
    assert region_of(1.0, 0.0) == 1 and region_of(1.0, -1e-18) == 6
    pulses = svm_pulses(0.0, 0.0, 0.0, T_U)  # no voltage: the zero vector the whole period
    assert pulses.dwell_times_s == (0.0, 0.0) and volt_seconds(pulses, V_DC) == (0.0, 0.0)


def test_saturate_scales_a_reference_beyond_the_hexagon_onto_it_along_its_direction() -> None:
    """What an inverter does with more than it can output (``saturate=True``, the plant's truth): the same
    direction, the zero vector's time 0, the scale reported."""
    alpha, beta = _reference(30.0, 1.5)  # the edge midpoint of region I, 1.5 x the inscribed radius
    pulses = svm_pulses(alpha, beta, 0.0, T_U, saturate=True)
    assert pulses.scale == pytest.approx(1 / 1.5, rel=1e-12)
    assert pulses.segments[0].duration_s == 0.0 and pulses.segments[-1].duration_s == 0.0
    np.testing.assert_allclose(volt_seconds(pulses, V_DC), (V_DC * alpha / 1.5, V_DC * beta / 1.5), rtol=1e-12)
    assert svm_pulses(*_reference(30.0, 0.5), 0.0, T_U, saturate=True).scale == 1.0
