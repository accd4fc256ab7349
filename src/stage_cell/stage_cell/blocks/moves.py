"""Move commanding: the trajectory generator's block (no ROS).

A :class:`MoveScheduler` holds one trajectory per tracked axis, accepts or
rejects moves with a reason, and hands out reference chunks in order through a
:class:`~stage_cell.blocks.trajectory.TrajectoryBlock`. Moves may only change
ticks that have not been published yet, so what a consumer received never
changes; a move must also start after the previous one ends (a queue, not a
blend).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from stage_cell.blocks.trajectory import TrajectoryBlock
from stage_cell.core import trajectory as tj
from stage_cell.kinds.trajectory import TrajectorySpec

if TYPE_CHECKING:
    from stage_cell.bag import MoveLogEntry
    from stage_cell.scenario import Scenario

#: Trajectory kinds that ``stagecell run --engine ros`` sends as moves over the
#: commanding interfaces; the other kinds (scan, accel_cruise_decel) are programmed.
COMMANDED_KINDS = ("point_to_point", "sequence", "hold")


@dataclass(frozen=True)
class MoveDecision:
    accepted: bool
    reason: str
    start_tick: int = -1
    end_tick: int = -1


@dataclass(frozen=True)
class MoveRequest:
    move_id: str
    axes: tuple[str, ...]
    targets: tuple[float, ...]
    duration_s: float
    order: int
    start_tick: int  # -1: as soon as possible


class MoveScheduler:
    """Trajectories that grow by commanded moves, sampled in chunks.

    Parameters
    ----------
    spec : TrajectorySpec
        The trajectory block: T_u, T_r, axes, the plant's travel and motion limits; the
        trajectory is the block's own when ``programmed`` is true, else each axis holds its
        initial position.
    programmed : bool
        Start from the block's trajectory (profiles that are not moves).
    """

    def __init__(self, spec: TrajectorySpec, programmed: bool) -> None:
        self.spec = spec
        self.T_u = spec.tick_s
        self.n_r = spec.frame_ticks
        self.axes = spec.axes
        self.max_order = spec.max_order
        self.travel_limits = spec.plant_config.travel_limits
        self.motion_limits = spec.plant_config.motion_limits
        if programmed:
            self.trajectories = dict(spec.trajectories)
        else:
            self.trajectories = {axis: tj.hold(traj.start_value) for axis, traj in spec.trajectories.items()}
        self.chunk_ticks = TrajectoryBlock.CHUNK_FRAMES * self.n_r
        self.chunks_published = 0
        self._block = self._make_block()
        self.moves: list[tuple[MoveRequest, int, int]] = []

    def _make_block(self) -> TrajectoryBlock:
        previous = getattr(self, "_block", None)
        return TrajectoryBlock(self.trajectories, self.T_u, self.n_r, self.max_order, reuse=previous)

    def forget_before(self, tick: int) -> int:
        """Drop the segments that end at or before ``tick``; no sample before it is asked for again.

        A cell that runs for hours accumulates a segment or two per move; what is published and
        older than every reader's window (the action's truth window) is not needed. The samples
        at and after ``tick`` are unchanged (each is its own segment's). Returns the number of
        segments dropped; ``tick`` is clamped to what is published.
        """
        tick = min(tick, self.chunks_published * self.chunk_ticks)
        t = tick * self.T_u
        dropped = 0
        trimmed = {}
        for axis, trajectory in self.trajectories.items():
            segments = trajectory.segments
            keep = 0
            while keep + 1 < len(segments) and segments[keep].t_end <= t:
                keep += 1
            trimmed[axis] = tj.PiecewisePolynomial(segments[keep:]) if keep else trajectory
            dropped += keep
        if dropped:
            self.trajectories = trimmed
            self._block = self._make_block()
        return dropped

    @property
    def end_of_motion_tick(self) -> int:
        return self._block.end_of_motion_tick

    @property
    def earliest_start_tick(self) -> int:
        """First tick a new move may change: after everything published (chunks overlap by one tick)."""
        return self.chunks_published * self.chunk_ticks + (1 if self.chunks_published else 0)

    def next_chunk(self) -> tuple[int, dict[str, np.ndarray]]:
        """``(first tick, reference)`` of the next chunk; the chunk is then published for good."""
        chunk = self.chunks_published
        reference = self._block.chunk(chunk)
        self.chunks_published += 1
        return chunk * self.chunk_ticks, reference

    def position_at(self, axis: str, tick: int) -> float:
        return float(self._block.samplers[axis].block(tick, 1)[0, 0])

    def positions(self, axis: str, first_tick: int, count: int) -> np.ndarray:
        """Reference positions of ``axis`` at ticks ``first_tick ..`` (the samples the chunks hold)."""
        return self._block.samplers[axis].block(first_tick, count)[:, 0]

    def request(self, request: MoveRequest) -> MoveDecision:
        """Accept (and schedule) or reject a move; a rejected move changes nothing."""
        reason = self._check(request)
        if reason:
            return MoveDecision(False, reason)
        start = request.start_tick
        if start < 0:
            start = max(self.earliest_start_tick, self.end_of_motion_tick)
        ticks = round(request.duration_s / self.T_u)
        move = tj.Move(dict(zip(request.axes, request.targets, strict=True)), request.duration_s, request.order)
        t_start = start * self.T_u
        if start >= self.end_of_motion_tick:
            # The previous move ends at prev_start * T_u + duration_s, which may round one ulp
            # above its end tick * T_u: a move queued right behind it must not be rejected for that.
            t_start = max(t_start, *(trajectory.t_end_of_motion for trajectory in self.trajectories.values()))
        try:
            updated = tj.append_move(self.trajectories, move, t_start, f"move {request.move_id!r}")
        except ValueError as exc:
            return MoveDecision(False, str(exc))
        limit_reason = self._check_limits(updated, start, start + ticks)
        if limit_reason:
            return MoveDecision(False, limit_reason)
        self.trajectories = updated
        self._block = self._make_block()
        self.moves.append((request, start, start + ticks))
        return MoveDecision(True, "", start, start + ticks)

    def _check(self, r: MoveRequest) -> str:  # noqa: C901 - one check per rule
        if not r.axes:
            return "no axis given"
        if len(r.axes) != len(r.targets):
            return f"{len(r.axes)} axes but {len(r.targets)} targets"
        for axis in r.axes:
            if axis not in self.axes:
                return f"axis {axis!r} does not exist; axes are {list(self.axes)}"
        if len(set(r.axes)) != len(r.axes):
            return f"an axis is given twice: {list(r.axes)}"
        for axis, target in zip(r.axes, r.targets, strict=True):
            if not math.isfinite(target):
                return f"target of {axis} is not a finite number ({target})"
            limits = self.travel_limits.get(axis)
            if limits and not limits[0] <= target <= limits[1]:
                return f"target {target} of {axis} is beyond the travel [{limits[0]}, {limits[1]}]"
        if not (math.isfinite(r.duration_s) and r.duration_s > 0):
            return f"duration must be a positive finite number of seconds, got {r.duration_s}"
        ticks = r.duration_s / self.T_u
        if abs(ticks - round(ticks)) > 1e-6 * max(1.0, ticks):
            return f"duration {r.duration_s} s is not a whole number of T_u = {self.T_u:.6g} s"
        if r.order not in tj.POINT_TO_POINT_ORDERS:
            return f"polynomial order must be one of {list(tj.POINT_TO_POINT_ORDERS)}, got {r.order}"
        if r.start_tick >= 0:
            if r.start_tick < self.earliest_start_tick:
                return (f"start tick {r.start_tick} is already published; the earliest start is tick "
                        f"{self.earliest_start_tick}")
            if r.start_tick < self.end_of_motion_tick:
                return (f"start tick {r.start_tick} overlaps the previous move, which ends at tick "
                        f"{self.end_of_motion_tick}")
        elif r.start_tick != -1:
            return f"start tick must be >= 0 or -1 (as soon as possible), got {r.start_tick}"
        return ""

    def _check_limits(self, trajectories: dict[str, tj.PiecewisePolynomial], start: int, end: int) -> str:
        limits = self.motion_limits
        times = (start + np.linspace(0.0, end - start, 400)) * self.T_u
        for axis, trajectory in trajectories.items():
            values = trajectory.evaluate(times)
            travel = self.travel_limits.get(axis)
            if travel and (values.min() < travel[0] - 1e-15 or values.max() > travel[1] + 1e-15):
                return f"{axis} would leave the travel [{travel[0]}, {travel[1]}]"
            for key, derivative, unit in (("velocity", 1, "/s"), ("acceleration", 2, "/s^2")):
                bound = limits.get(axis, {}).get(key)
                if bound is None:
                    continue
                peak = float(np.max(np.abs(trajectory.evaluate(times, derivative))))
                if peak > bound * (1 + 1e-9):
                    return (f"duration too short for the {key} limit of {axis}: the move needs {peak:.4g}{unit}, "
                            f"the limit is {bound:.4g}{unit}")
        return ""


def requests_for_trajectory(spec: TrajectorySpec) -> list[MoveRequest]:
    """A trajectory block's profile as moves (for ``stagecell run --engine ros``), with explicit start ticks.

    ``point_to_point`` is one move at its start time; ``sequence`` is its moves
    back to back with their dwells. Other kinds are programmed, not commanded.
    """
    profile = spec.profile
    T_u = spec.tick_s
    requests: list[MoveRequest] = []
    if profile.kind == "point_to_point":
        requests.append(MoveRequest(
            "move-1", (profile.axis,), (profile.end,), profile.duration_s, profile.order,
            round(profile.t_start_s / T_u),
        ))
    elif profile.kind == "sequence":
        t = profile.t_start_s
        for i, move in enumerate(profile.moves):
            axes = tuple(move.targets)
            requests.append(MoveRequest(
                f"move-{i + 1}", axes, tuple(move.targets[a] for a in axes), move.duration_s, move.order,
                round(t / T_u),
            ))
            t = round(t / T_u) * T_u + move.duration_s + move.dwell_s
    return requests


def requests_for_scenario(scenario: Scenario) -> list[MoveRequest]:
    """The moves of the only trajectory block of ``scenario`` (see :func:`requests_for_trajectory`)."""
    return requests_for_trajectory(scenario.trajectory)


def replay_scenario(scenario: Scenario, moves: Sequence[MoveLogEntry], duration_ticks: int) -> Scenario:
    """``scenario`` with each trajectory block holding the moves of a recorded move log, for the offline engine.

    Every logged move is requested again at its logged start tick, in the logged order, from the
    block's rest position (an interactive cell holds every axis until moved); it must be accepted
    at the same ticks. The published reference of a live cell depends only on the moves it
    accepted, not on when they came, so the offline engine then gives the recorded samples.
    Raises ``ValueError`` naming the move when the log does not replay.
    """
    from dataclasses import replace

    from stage_cell.channels import PORT_MOVE_LOG

    blocks = dict(scenario.blocks)
    for spec in (scenario.blocks[name] for name in scenario.schedule.references()):
        topic = scenario.block_topic(spec.name, PORT_MOVE_LOG)
        scheduler = MoveScheduler(spec, programmed=False)
        for move in (m for m in moves if m.topic == topic):
            decision = scheduler.request(MoveRequest(move.move_id, move.axes, move.targets, move.duration_s,
                                                     move.polynomial_order, move.start_tick))
            if not decision.accepted or (decision.start_tick, decision.end_tick) != (move.start_tick, move.end_tick):
                raise ValueError(f"move {move.move_id!r} of {topic} does not replay at ticks {move.start_tick} .. "
                                 f"{move.end_tick}: {decision.reason or (decision.start_tick, decision.end_tick)}")
        blocks[spec.name] = replace(spec, trajectories=scheduler.trajectories)
    return replace(scenario, blocks=blocks, duration_ticks=duration_ticks)


def axes_and_targets(axes: Sequence[str], targets: Sequence[float]) -> str:
    return ", ".join(f"{a} -> {t:g}" for a, t in zip(axes, targets, strict=False))
