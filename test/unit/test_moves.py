"""The trajectory generator's block: moves accepted, queued and rejected without ROS."""

from __future__ import annotations

import math

import pytest

from stage_cell.blocks.moves import MoveRequest, MoveScheduler
from stage_cell.scenario import Scenario, load_scenario


@pytest.fixture(scope="module")
def gantry() -> Scenario:
    return load_scenario("gantry_multirate_vsptc")


@pytest.mark.parametrize("first", range(1000, 1200))
def test_move_queued_right_behind_another_is_accepted(gantry: Scenario, first: int) -> None:
    """A move with no start tick, and one starting exactly at the previous end tick, join without a gap.

    The previous move ends at ``start * T_u + duration_s`` in floats, which can be one
    ulp above ``end_tick * T_u``; that must not reject the follower (it did for ~40 %
    of start ticks).
    """
    scheduler = MoveScheduler(gantry.trajectory, programmed=False)
    a = scheduler.request(MoveRequest("a", ("X2",), (0.01,), 0.3, 5, first))
    b = scheduler.request(MoveRequest("b", ("X2",), (0.02,), 0.3, 5, -1))
    c = scheduler.request(MoveRequest("c", ("X2",), (0.03,), 0.3, 7, b.end_tick))
    assert a.accepted and b.accepted and c.accepted, (a, b, c)
    assert (b.start_tick, c.start_tick) == (a.end_tick, b.end_tick)
    assert c.end_tick - c.start_tick == round(0.3 / gantry.periods.T_u)
    assert scheduler.position_at("X2", c.end_tick) == pytest.approx(0.03, abs=1e-15)


@pytest.mark.parametrize(
    ("axes", "targets", "duration", "order", "start", "reason"),
    [
        (("X2",), (5.0,), 0.5, 5, -1, "beyond the travel"),
        (("X2",), (math.nan,), 0.5, 5, -1, "not a finite number"),
        (("X2",), (1.0,), 0.01, 5, -1, "too short for the velocity limit"),
        (("Y",), (0.1,), 0.5, 5, -1, "does not exist"),
        (("X2",), (0.1,), 0.5, 4, -1, "polynomial order"),
        (("X2",), (0.1,), math.inf, 5, -1, "positive finite"),
        (("X2",), (0.1,), 0.5, 5, -7, "start tick"),
    ],
)
def test_bad_moves_are_rejected_with_a_reason_and_change_nothing(
    gantry: Scenario, axes: tuple[str, ...], targets: tuple[float, ...], duration: float, order: int, start: int,
    reason: str,
) -> None:
    scheduler = MoveScheduler(gantry.trajectory, programmed=False)
    before = scheduler.position_at("X2", 10_000)
    decision = scheduler.request(MoveRequest("bad", axes, targets, duration, order, start))
    assert not decision.accepted and reason in decision.reason, decision
    assert scheduler.position_at("X2", 10_000) == before and not scheduler.moves
    assert scheduler.request(MoveRequest("good", ("X2",), (0.05,), 0.5, 5, -1)).accepted
