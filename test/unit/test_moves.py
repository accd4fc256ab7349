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


def _queue_while_publishing(gantry: Scenario, count: int) -> tuple[MoveScheduler, dict[int, bytes]]:
    """Moves queued as fast as they come while chunks are published two ahead of a plant that runs on.

    Returns the scheduler and every published reference row by tick (a tick sent twice must hold the same bytes).
    """
    import random

    import numpy as np

    scheduler = MoveScheduler(gantry.trajectory, programmed=False)
    rng = random.Random(7)
    published: dict[int, bytes] = {}
    plant_tick = 0
    target = 0.0
    for i in range(count):
        target = min(max(target + rng.choice((-0.01, 0.01)), 0.0), 0.05)
        assert scheduler.request(MoveRequest(f"m{i}", ("X2",), (target,), 0.2, 5, -1)).accepted
        plant_tick += rng.randint(0, 700)
        while (scheduler.chunks_published - 2) * scheduler.chunk_ticks <= plant_tick:
            first, reference = scheduler.next_chunk()
            for j, row in enumerate(np.hstack([reference[a] for a in scheduler.axes])):
                assert published.setdefault(first + j, row.tobytes()) == row.tobytes(), f"tick {first + j} changed"
    return scheduler, published


def test_a_queue_of_moves_never_changes_a_published_tick(gantry: Scenario) -> None:
    """Issue 14: a chunk's last tick is the next chunk's first; both must be sent with the same bytes.

    At 7b9999f three ticks of such a queue changed in their last bits (the rows came from BLAS products
    whose rounding depends on the row's place in the block); each row is now evaluated on its own.
    """
    scheduler, published = _queue_while_publishing(gantry, 300)
    assert len(scheduler.moves) == 300 and len(published) > 150 * 600  # chunk boundaries inside many moves


def test_a_move_log_replays_to_the_published_reference(gantry: Scenario) -> None:
    import numpy as np

    from stage_cell.bag import MoveLogEntry
    from stage_cell.blocks.moves import replay_scenario
    from stage_cell.blocks.trajectory import TrajectoryBlock

    scheduler, published = _queue_while_publishing(gantry, 40)
    topic = gantry.block_topic(gantry.trajectory.name, "move_log")
    log = [MoveLogEntry(topic, r.move_id, "service", r.axes, r.targets, r.duration_s, r.order, r.start_tick,
                        start, end, end + 1500) for r, start, end in scheduler.moves]
    replay = replay_scenario(gantry, log, max(published) + 1)
    block = replay.build(gantry.trajectory.name)
    assert isinstance(block, TrajectoryBlock)
    for chunk in range(scheduler.chunks_published):
        first = chunk * scheduler.chunk_ticks
        rows = np.hstack([block.chunk(chunk)[a] for a in block.axes])
        assert all(rows[j].tobytes() == published[first + j] for j in range(rows.shape[0])), chunk
    # a log whose second move starts inside the first cannot be what a cell accepted
    overlapping = MoveLogEntry(topic, "late", "topic", ("X2",), (0.02,), 0.2, 5, -1, log[0].start_tick + 1,
                               log[0].end_tick + 1, 0)
    with pytest.raises(ValueError, match="move 'late' .* does not replay"):
        replay_scenario(gantry, [log[0], overlapping], 1000)


def test_forgetting_the_past_keeps_every_later_sample(gantry: Scenario) -> None:
    """A long interactive run drops the segments its readers no longer need; later samples keep their bytes."""
    import numpy as np

    scheduler, published = _queue_while_publishing(gantry, 120)
    segments = len(scheduler.trajectories["X2"].segments)
    cut = (scheduler.chunks_published - 3) * scheduler.chunk_ticks
    dropped = scheduler.forget_before(cut)
    assert dropped > 0 and len(scheduler.trajectories["X2"].segments) == segments - dropped
    later = np.arange(cut, scheduler.chunks_published * scheduler.chunk_ticks)
    rows = np.column_stack([scheduler._block.samplers["X2"].block(int(later[0]), later.size)])
    assert all(rows[i].tobytes() == published[int(t)] for i, t in enumerate(later))
    assert scheduler.forget_before(cut) == 0  # nothing more to drop
    # a tick beyond what is published is clamped: queued moves are never dropped
    scheduler.forget_before(10**9)
    assert scheduler.end_of_motion_tick == scheduler.moves[-1][2]
    last = scheduler.moves[-1][0].targets[0]
    assert scheduler.request(MoveRequest("after", ("X2",), (last + 0.01,), 0.2, 5, -1)).accepted
