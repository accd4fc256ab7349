"""Block kind ``trajectory``: the reference of a plant's tracked outputs, in frames at T_r.

YAML (graph form, under ``blocks.<name>``)::

    kind: trajectory
    plant: step                 # the plant instance whose tracked outputs it plans
    T_r_s: 4/6000               # frame period, a whole multiple of T_u
    profile: {kind: accel_cruise_decel, axis: P_x, start: 0.0, distance: 0.2, ...}
    tolerance: {P_x: 0.5e-6}    # settling band per axis (optional)

The short form's ``trajectory`` and ``metrics.tolerance`` sections are the same two
sections. Profiles: ``point_to_point`` (000 eq. (2.41): order 5-7 polynomial; order 3, the
"third-order polynomial" speed reference of 000 Sec. 6.4.3), ``accel_cruise_decel`` (000 Sec. 2.7),
``back_and_forth`` (000 Fig. 9.7: such moves out and back, ``strokes`` of them ``dwell_s`` apart),
``scan`` (000 Sec. 2.8), ``sequence`` (moves back to back with dwells), ``hold``, and the current
references of 000 Sec. 6.3.3: ``sine`` ("a sinusoidal wave with a frequency of 100 Hz") and
``first_order_step`` ("a first-order delayed step-type trajectory ... time constant ... 1 ms")::

    profile: {kind: sine, axis: y, amplitude: 1.0e-6, frequency_hz: 100, cycles: 3,
              offset: 0.0, phase_deg: 0.0, t_start_s: 0.01}    # offset: the plant's initial position
    profile: {kind: first_order_step, axis: y, start: 0.0, end: 1.0e-6, time_constant_s: 0.001,
              duration_s: 0.01, t_start_s: 0.01}              # start: the plant's initial position

Both are followed for a whole number of ticks of T_u (``cycles / frequency_hz``, ``duration_s``),
one degree-7 Taylor polynomial per tick, then held. Every trajectory is checked against the plant's
travel.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from stage_cell import channels
from stage_cell.blocks.trajectory import TrajectoryBlock
from stage_cell.config import ConfigError, Section
from stage_cell.core import trajectory as tj
from stage_cell.kinds.base import (
    PLANT_SOURCE,
    BlockKind,
    BlockSpec,
    Graph,
    NodeOptions,
    ParseContext,
    Port,
    Ports,
    config_error,
)
from stage_cell.plants import PlantConfig

PROFILE_KINDS = (
    "point_to_point", "accel_cruise_decel", "back_and_forth", "scan", "sequence", "hold", "sine", "first_order_step",
)


@dataclass(frozen=True)
class TrajectoryProfile:
    """How the trajectory was specified: what ``stagecell run --engine ros`` commands as moves.

    ``point_to_point`` fills ``axis``, ``start``, ``end``, ``duration_s``, ``order``,
    ``t_start_s``; ``sequence`` fills ``t_start_s`` and ``moves``; the other kinds are
    programmed profiles and only name their ``kind``.
    """

    kind: str
    axis: str = ""
    start: float = 0.0
    end: float = 0.0
    duration_s: float = 0.0
    order: int = 7
    t_start_s: float = 0.0
    moves: tuple[tj.Move, ...] = ()


@dataclass(frozen=True)
class TrajectorySpec(BlockSpec):
    """A trajectory block: one piecewise polynomial per tracked output of its plant.

    ``period_ticks`` is n_r (T_r = n_r T_u); ``max_order`` the highest derivative every
    reference frame carries (at least 4: what the PTC designs read); ``tolerances`` the
    settling band per axis (m or rad).
    """

    tick_s: float
    axes: tuple[str, ...]
    trajectories: dict[str, tj.PiecewisePolynomial]
    max_order: int
    profile: TrajectoryProfile
    tolerances: dict[str, float]
    plant_config: PlantConfig

    @property
    def frame_ticks(self) -> int:
        return self.period_ticks

    @property
    def channels(self) -> tuple[str, ...]:
        return channels.reference_channels(self.axes, self.max_order)

    @cached_property
    def end_of_motion_tick(self) -> int:
        """The tick the motion ends (the last segment starts): once per spec, not per use."""
        return TrajectoryBlock(self.trajectories, self.tick_s, self.period_ticks, self.max_order).end_of_motion_tick


def parse_profile(  # noqa: C901 - one branch per profile kind
    section: Section, plant: PlantConfig, T_u: float, duration_s: float
) -> tuple[dict[str, tj.PiecewisePolynomial], TrajectoryProfile]:
    """The trajectories of every tracked output of ``plant`` (untracked ones hold 0) from ``section``."""
    kind = section.string("kind", choices=PROFILE_KINDS)
    outputs = plant.nominal.tracked_outputs
    rest = plant.initial_position  # where the stage rests at power-up: the default start
    try:
        if kind == "sequence":
            initial_section = section.section("initial", required=False)
            initial = {axis: initial_section.number(axis, rest.get(axis, 0.0)) for axis in outputs}
            initial_section.done()
            moves = []
            for i, item in enumerate(section.raw("moves")):
                move = Section(item, section.file, section.key(f"moves[{i}]"))
                targets = move.number_map("targets")
                for axis in targets:
                    if axis not in outputs:
                        raise move.section("targets").error(axis, f"no axis {axis!r}; axes are {list(outputs)}")
                moves.append(tj.Move(targets, move.number("duration_s"), move.integer("order", 7),
                                     move.number("dwell_s", 0.0)))
                move.done()
            t_start = section.number("t_start_s", 0.0)
            trajectories = tj.sequence(initial, moves, t_start)
            profile = TrajectoryProfile(kind, t_start_s=t_start, moves=tuple(moves))
        else:
            axis = section.string("axis", outputs[0], choices=outputs)
            t0 = section.number("t_start_s", 0.0, minimum=0.0)
            profile = TrajectoryProfile(kind, axis=axis, t_start_s=t0)
            if kind == "point_to_point":
                start, end = section.number("start", rest.get(axis, 0.0)), section.number("end")
                duration, order = section.number("duration_s"), section.integer("order", 7)
                main = tj.point_to_point(start, end, duration, order, t0)
                profile = TrajectoryProfile(kind, axis, start, end, duration, order, t0)
            elif kind == "accel_cruise_decel":
                main = tj.accel_cruise_decel(section.number("start", rest.get(axis, 0.0)), section.number("distance"),
                                             section.number("t_acc_s"), section.number("t_con_s"),
                                             section.number("t_dec_s"), t0)
            elif kind == "back_and_forth":
                main = tj.back_and_forth(section.number("start", rest.get(axis, 0.0)), section.number("distance"),
                                         section.number("t_acc_s"), section.number("t_con_s"),
                                         section.number("t_dec_s"), section.number("dwell_s", 0.0),
                                         section.integer("strokes", 2, minimum=1), t0)
            elif kind == "scan":
                main = tj.scan(section.number("v_const"), section.number("t_acc_s"),
                               section.number("start", rest.get(axis, 0.0)), t0)
            elif kind == "sine":  # 000 Sec. 6.3.3: the sinusoidal current reference
                main = tj.sine(section.number("amplitude"), section.number("frequency_hz", positive=True),
                               section.number("cycles", positive=True), T_u,
                               section.number("offset", rest.get(axis, 0.0)), section.number("phase_deg", 0.0), t0)
            elif kind == "first_order_step":  # 000 Sec. 6.3.3: the first-order delayed step
                main = tj.first_order_step(section.number("start", rest.get(axis, 0.0)), section.number("end"),
                                           section.number("time_constant_s", positive=True),
                                           section.number("duration_s", positive=True), T_u, t0)
            else:
                main = tj.hold(section.number("position", rest.get(axis, 0.0)), t0)
            trajectories = {axis: main}
            for other in outputs:
                if other != axis:
                    trajectories[other] = tj.hold(rest.get(other, 0.0))
    except ValueError as exc:
        raise config_error(section.file, section.path, exc) from None
    section.done()
    for axis, traj in trajectories.items():
        try:
            tj.boundary_ticks(traj, T_u, f"trajectory of {axis}")
        except ValueError as exc:
            raise ConfigError(section.file, section.path, str(exc)) from None
        check_travel(plant, axis, traj, section, duration_s)
    return trajectories, profile


def check_travel(
    plant: PlantConfig, axis: str, traj: tj.PiecewisePolynomial, section: Section, duration_s: float
) -> None:
    """The trajectory must stay inside the plant's travel over the run (checked on a fine grid)."""
    limits = plant.travel_limits.get(axis)
    if limits is None:
        return
    lo, hi = limits
    # Each segment on its own samples, its start included: a sine or a first-order step has one
    # segment per tick (thousands), and the whole trajectory's evaluate would scan all the samples
    # once per segment.
    values = np.concatenate(
        [traj.evaluate(np.array([duration_s]))]
        + [s.evaluate(np.linspace(s.t_start, min(s.t_end, duration_s), 400)) for s in traj.segments
           if s.t_start <= duration_s]
    )
    if np.any(values < lo - 1e-15) or np.any(values > hi + 1e-15):
        raise ConfigError(
            section.file, section.path,
            f"trajectory of {axis} leaves the travel [{lo}, {hi}] of {plant.name} "
            f"(reaches {values.min():.6g} .. {values.max():.6g})",
        )


def parse_tolerances(section: Section, axes: tuple[str, ...]) -> dict[str, float]:
    """``{axis: band}`` from a ``tolerance`` mapping; an axis that is not tracked is an error."""
    tolerances = {}
    for axis in section.keys():
        if axis not in axes:
            raise section.error(axis, f"no trajectory for {axis!r}; axes are {list(axes)}")
        tolerances[axis] = section.number(axis, positive=True)
    return tolerances


def _parse(section: Section, name: str, plant: str, period_ticks: int, context: ParseContext) -> TrajectorySpec:
    instance = context.plants[plant]
    trajectories, profile = parse_profile(
        section.section("profile"), instance.config, context.T_u, context.duration_s
    )
    axes = tuple(trajectories)
    tolerances = parse_tolerances(section.section("tolerance", required=False), axes)
    section.done()
    return make_spec(name, plant, period_ticks, context, trajectories, profile, tolerances, instance.config)


def make_spec(
    name: str, plant: str, period_ticks: int, context: ParseContext, trajectories: dict, profile: TrajectoryProfile,
    tolerances: dict[str, float], plant_config: PlantConfig,
) -> TrajectorySpec:
    degree = max(traj.max_degree for traj in trajectories.values())
    return TrajectorySpec(
        name=name, kind="trajectory", plant=plant, period_ticks=period_ticks, tick_s=context.T_u,
        axes=tuple(trajectories), trajectories=trajectories, max_order=max(degree, 4), profile=profile,
        tolerances=tolerances, plant_config=plant_config,
    )


def build(spec: TrajectorySpec, scenario: object) -> TrajectoryBlock:
    return TrajectoryBlock(spec.trajectories, spec.tick_s, spec.period_ticks, spec.max_order)


def node_parameters(spec: TrajectorySpec, scenario: Graph, options: NodeOptions) -> dict:
    """The generator holds until moves come (``programmed`` false) when its profile is commanded or the
    cell is interactive; it waits for ``~/start`` when the run sends moves."""
    return {
        "programmed": not (spec.name in options.commanded_blocks or options.interactive),
        "autostart": not options.commanded,
        "reference_subscribers": scenario.schedule.subscribers(scenario.block_topic(spec.name)),
        # the recorder: a move accepted before it matched would be missing from the bag's move log
        "move_log_subscribers": 1,
    }


def ports(spec: TrajectorySpec, graph: Graph) -> Ports:
    """In: its plant's truth (the move action's feedback). Out: the reference (every T_u, in chunks), the move log."""
    truth = Port(channels.PORT_TRUTH, 1, source=PLANT_SOURCE + spec.plant, source_port=channels.PORT_TRUTH)
    return Ports((truth,), (Port(channels.PORT_REFERENCE, 1, spec.channels), Port(channels.PORT_MOVE_LOG, 1)))


KIND = BlockKind(
    name="trajectory", spec_type=TrajectorySpec, role="preview", period_key="T_r_s", parse=_parse, build=build,
    node_module="stage_cell.nodes.trajectory_generator", node_name="trajectory_generator",
    port=channels.PORT_REFERENCE, ports=ports, recorded_ports=(channels.PORT_REFERENCE,),
    node_parameters=node_parameters,
)
