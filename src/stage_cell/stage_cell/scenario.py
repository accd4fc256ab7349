"""Scenarios: the cell as a graph of plant instances and controller blocks, checked before anything runs.

A scenario is one run (DESIGN.md "Configuration", "The cell as a graph"). Two spellings:

- **graph form**: ``plants`` (instances, each from a plant file, with its own truth model
  and initial state) and ``blocks`` (each with a ``kind`` from the registry
  :data:`stage_cell.kinds.KINDS`, the ``plant`` it belongs to, its period as a whole
  multiple of ``periods.T_u_s`` and its kind's keys)::

      periods: {T_u_s: 1/6000}
      duration_s: 0.8
      plants:
        step: {plant: step_stage, truth: modelled}
      blocks:
        step_trajectory: {kind: trajectory, plant: step, T_r_s: 4/6000, profile: {...}}
        step_feedforward: {kind: feedforward, plant: step, T_r_s: 4/6000, reference: step_trajectory, ...}
        step_feedback: {kind: feedback, plant: step, T_y_s: 4/6000, feedforward: step_feedforward, ...}

- **short form** (one loop): ``plant``, ``periods`` (T_u, T_y, T_r), ``trajectory``,
  ``feedforward``, ``feedback``, ``metrics``. It builds the graph with one plant
  instance (namespace ``stage``) and the blocks ``trajectory``, ``feedforward`` and
  ``feedback``, with the names and numbers of the first cell.

:func:`load_scenario` rejects any unknown key, any period that is not a whole multiple of
T_u, any trajectory that is not finite or leaves the travel, any wiring that does not
close (a stream nobody produces, a plant input driven twice or never) and, by building
every block once, any design that cannot be built (a singular index choice), naming the
file and the key. :meth:`Scenario.build` makes a block both engines run.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property
from pathlib import Path
from typing import Any

from stage_cell import channels
from stage_cell.blocks.lockstep import Driver, InputAssembler
from stage_cell.blocks.plant import PlantBlock, TruthModel
from stage_cell.config import ConfigError, Section, load_yaml, resolve, ticks_of
from stage_cell.core import trajectory as tj
from stage_cell.core.lti import rest_state
from stage_cell.core.models import siso_channel
from stage_cell.kinds import KINDS, kind_of
from stage_cell.kinds.base import BlockSpec, ParseContext
from stage_cell.kinds.feedback import FeedbackSpec, parse_law
from stage_cell.kinds.feedforward import FeedforwardSpec, parse_method
from stage_cell.kinds.synchronizer import SynchronizerSpec
from stage_cell.kinds.trajectory import TrajectorySpec, make_spec, parse_profile, parse_tolerances
from stage_cell.plants import PlantConfig, PlantInstance, load_coordinates, load_plant, truth_additions, truth_model
from stage_cell.schedule import PortError, Schedule

__all__ = [
    "Periods", "PlantConfig", "PlantInstance", "Scenario", "build_blocks", "build_feedforward", "build_servo",
    "load_plant", "load_scenario", "scenario_names", "scenario_path",
]


@dataclass(frozen=True)
class Periods:
    """T_u exactly, and T_y, T_r of a single loop as integer multiples of it."""

    tick_s: Fraction
    n_y: int
    n_r: int

    @property
    def T_u(self) -> float:
        return float(self.tick_s)

    @property
    def T_y(self) -> float:
        return float(self.tick_s * self.n_y)

    @property
    def T_r(self) -> float:
        return float(self.tick_s * self.n_r)


@dataclass(frozen=True)
class SyncPair:
    """``synchronization``: the master and slave outputs whose difference ``y_m - y_s`` is the ``sync`` metric.

    000 Sec. 3.6 evaluates every constitution by this position error; ``tolerance`` is its
    settling band (m), ``frame_ticks`` the slave's frame (the samples of ``max_error_at_frames``).
    """

    master: str
    master_output: str
    slave: str
    slave_output: str
    tolerance: float | None
    frame_ticks: int


@dataclass
class Scenario:
    """Everything a run needs, checked: the plants, the blocks by name (in file order), the run length."""

    name: str
    file: str
    description: str
    tick_s: Fraction
    duration_ticks: int
    plants: dict[str, PlantInstance]
    blocks: dict[str, BlockSpec]
    short_form: bool
    sync_pair: SyncPair | None = None

    # ---- the graph -----------------------------------------------------------------------------

    @property
    def T_u(self) -> float:
        return float(self.tick_s)

    @property
    def several_plants(self) -> bool:
        return len(self.plants) > 1

    def of_kind(self, kind: str, plant: str | None = None) -> list[BlockSpec]:
        """The blocks of ``kind`` (on ``plant``), in file order (for the scenario's users; the engines ask
        :attr:`schedule` by role and edge)."""
        return [b for b in self.blocks.values() if b.kind == kind and (plant is None or b.plant == plant)]

    @cached_property
    def schedule(self) -> Schedule:
        """The edges, topics, subscriber counts and tick order derived from the blocks' declared ports."""
        return Schedule.of(self)

    def drivers_of(self, plant: str) -> list[BlockSpec]:
        """The controller blocks driving inputs of ``plant``, in file order."""
        return [b for b in self.blocks.values() if kind_of(b.kind).role == "controller" and b.plant == plant]

    def start_values(self, name: str) -> dict[str, float]:
        """Where the reference of block ``name`` (a trajectory, or a stream that follows a master) starts, per axis."""
        spec = self.blocks[name]
        if kind_of(spec.kind).role == "stream":
            master = {axis: value for t in self.schedule.references(spec.master)
                      for axis, value in self.start_values(t).items()}
            return {spec.output: master.get(spec.master_output, 0.0)}
        return {axis: float(spec.trajectories[axis].start_value) for axis in spec.axes}

    def plant_order(self) -> list[str]:
        """The plants in the order a tick runs them (:attr:`Schedule.ticks`): a synchronizer's master first."""
        return self.schedule.plant_order()

    def input_assembler(self, plant: str) -> InputAssembler:
        instance = self.plants[plant]
        inputs = instance.config.nominal.system.input_names
        return InputAssembler(inputs, [
            Driver(b.name, b.period_ticks, tuple(inputs.index(u) for u in b.drives)) for b in self.drivers_of(plant)
        ], plant)

    def build(self, name: str) -> Any:
        """A fresh block object of block ``name`` (its kind's builder)."""
        spec = self.blocks[name]
        return kind_of(spec.kind).build(spec, self)

    def feedforward_channels(self, name: str) -> tuple[str, ...]:
        """The channel layout of feedforward block ``name``'s stream (its design is built once per scenario)."""
        cache = self.__dict__.setdefault("_feedforward_channels", {})
        if name not in cache:
            cache[name] = self.build(name).channel_names
        return cache[name]

    def plant_block(self, plant: str) -> PlantBlock:
        instance = self.plants[plant]
        block = PlantBlock(instance.truth, float(self.tick_s))
        if block.output_names != instance.config.nominal.system.output_names:
            raise ValueError(f"plant {plant}: truth and nominal models must have the same outputs")
        return block

    def tracked(self) -> list[tuple[TrajectorySpec, str, str]]:
        """``(trajectory block, axis, metric name)`` of every tracked output, in block order.

        The metric name is the axis in a one-plant cell, ``<plant>.<axis>`` otherwise.
        """
        return [
            (spec, axis, channels.qualified_name(spec.plant, axis, self.several_plants))
            for spec in (self.blocks[name] for name in self.schedule.references()) for axis in spec.axes
        ]

    def namespace(self, plant: str) -> str:
        return self.plants[plant].namespace

    def block_topic(self, name: str, port: str | None = None) -> str:
        """The topic block ``name`` publishes on ``port`` (default: its kind's port), see :mod:`stage_cell.channels`."""
        spec = self.blocks[name]
        kind = kind_of(spec.kind)
        # the short name when no other block of the plant publishes on this kind's port (a feedback
        # block and an attitude controller both publish inputs: both are then named)
        alone = sum(1 for b in self.blocks.values() if b.plant == spec.plant and kind_of(b.kind).port == kind.port) == 1
        return channels.topic(self.namespace(spec.plant), port or kind.port, None if alone else name)

    def measurement_topic(self, plant: str, period_ticks: int) -> str:
        """The measurement topic a reader at ``period_ticks`` subscribes to.

        ``<ns>/measurement`` every step of the plant; a controller slower than the plant's step reads
        ``<ns>/measurement_every_<n>``, published at its own ticks only, so its process does not wake for
        the faster controllers' ticks (000 Ch. 4: the image sensor at 16 T_u beside the scan axis at T_u).
        """
        step = self.input_assembler(plant).step_ticks
        if period_ticks == step:
            return self.plant_topic(plant, channels.PORT_MEASUREMENT)
        return self.plant_topic(plant, f"{channels.PORT_MEASUREMENT}_every_{period_ticks}")

    def plant_topic(self, plant: str, port: str) -> str:
        return channels.topic(self.namespace(plant), port)

    def clock_topics(self, plant: str) -> tuple[str, ...]:
        """The ``rosgraph_msgs/Clock`` topics plant ``plant`` publishes: its own, and ``/clock`` for the first plant."""
        own = channels.clock_topic(self.namespace(plant), self.short_form)
        first = next(iter(self.plants)) == plant
        return (own,) if own == "/clock" or not first else (own, "/clock")

    def progress_topic(self, plant: str) -> str:
        """Where plant ``plant`` says (``sensor_msgs/TimeReference``) how far it has simulated, for the other plants'
        lead bound (:class:`~stage_cell.nodes.common.LeadBound`): not its clock, which is throttled in wall time
        for the nodes that spin an executor on it."""
        return self.plant_topic(plant, "progress")

    def node_name(self, name: str) -> str:
        """The ROS node name of block ``name``: its kind's node name if alone of its kind on its plant."""
        spec = self.blocks[name]
        alone = len(self.of_kind(spec.kind, spec.plant)) == 1
        return kind_of(spec.kind).node_name if alone else name

    def node_namespace(self, plant: str) -> str:
        return channels.node_namespace(self.namespace(plant), self.short_form)

    # ---- the single loop (short form, and graphs with one loop) --------------------------------

    def _only(self, kind: str) -> Any:
        found = self.of_kind(kind)
        if len(found) != 1:
            raise ValueError(f"scenario {self.name} has {len(found)} {kind} blocks; name the block")
        return found[0]

    @property
    def feedback(self) -> FeedbackSpec:
        """The only feedback block's spec."""
        return self._only("feedback")

    @property
    def feedforward(self) -> FeedforwardSpec:
        """The only feedforward block's spec."""
        return self._only("feedforward")

    def with_block(self, name: str, **changes: Any) -> Scenario:
        """A copy with block ``name``'s spec changed (``dataclasses.replace``), e.g. a design tool's variant."""
        blocks = dict(self.blocks)
        blocks[name] = dataclasses.replace(blocks[name], **changes)
        return dataclasses.replace(self, blocks=blocks)

    @property
    def plant_instance(self) -> PlantInstance:
        if len(self.plants) != 1:
            raise ValueError(f"scenario {self.name} has plants {list(self.plants)}; use scenario.plants")
        return next(iter(self.plants.values()))

    @property
    def plant(self) -> PlantConfig:
        return self.plant_instance.config

    @property
    def truth_model(self) -> TruthModel:
        return self.plant_instance.truth

    @property
    def trajectory(self) -> TrajectorySpec:
        return self._only("trajectory")

    @property
    def periods(self) -> Periods:
        return Periods(self.tick_s, self._only("feedback").period_ticks, self.trajectory.period_ticks)

    @property
    def trajectories(self) -> dict[str, tj.PiecewisePolynomial]:
        return self.trajectory.trajectories

    @property
    def tracked_outputs(self) -> tuple[str, ...]:
        return self.trajectory.axes

    @property
    def max_trajectory_order(self) -> int:
        return self.trajectory.max_order

    @property
    def tolerances(self) -> dict[str, float]:
        return self.trajectory.tolerances

    @property
    def frame_ticks(self) -> int:
        return self.trajectory.period_ticks

    @cached_property
    def lcm_ticks(self) -> int:
        return math.lcm(*(b.period_ticks for b in self.blocks.values()))


# --------------------------------------------------------------------------------------------
# loading


def load_scenario(name_or_path: str, validate: bool = True) -> Scenario:
    """Read and check a scenario (graph or short form).

    ``validate`` builds every block once, so that an unbuildable design (a singular lifted
    B, a wrong frame) fails here, naming the file and key. The launcher does that before any
    node starts; the nodes then load with ``validate=False`` and build only their own block.
    """
    path = resolve("scenarios", name_or_path)
    root = load_yaml(path)
    scenario = _load_graph(root, path) if root.has("plants") or root.has("blocks") else _load_short_form(root, path)
    _check_wiring(scenario, root)
    _rest_at_start(scenario, root)
    if validate:
        for name, spec in scenario.blocks.items():
            if spec.kind == "feedforward":
                scenario.feedforward_channels(name)  # builds it, and keeps its layout for the feedback blocks
            else:
                scenario.build(name)
        for plant in scenario.plants:
            try:
                scenario.plant_block(plant)
            except ValueError as exc:
                raise ConfigError(root.file, f"plants.{plant}", str(exc)) from None
    return scenario


def _periods_tick(root: Section) -> tuple[Section, Fraction]:
    section = root.section("periods")
    return section, section.exact("T_u_s")


def _duration_ticks(root: Section, tick: Fraction) -> tuple[Fraction, int]:
    duration = root.exact("duration_s")
    return duration, math.ceil(duration / tick)


def _rounded(duration_ticks: int, blocks: dict[str, BlockSpec]) -> int:
    """The run length rounded up to whole periods of every block."""
    lcm = math.lcm(*(b.period_ticks for b in blocks.values()))
    return duration_ticks + (-duration_ticks) % lcm


def _plant_instance(root: Section, key: str, name: str, plant_name: str, tick: Fraction, truth_choice: str,
                    channel: Section | None, initial: Section | None, namespace: str,
                    additions: Section | None = None, coordinates: str = "") -> PlantInstance:
    try:
        plant = load_plant(plant_name)
    except ConfigError as exc:
        if exc.key == "" and ("no plant named" in exc.reason or "file not found" in exc.reason):
            raise root.error(key, f"{exc.file}: {exc.reason}") from None
        raise
    if channel is not None and channel.data:
        # One input of a MIMO plant as a SISO loop (the x-axis scan of 003 in the SISO engine).
        names = plant.nominal.system
        input_name = channel.string("input", choices=names.input_names)
        output_name = channel.string("output", choices=names.output_names)
        channel.done()
        plant = dataclasses.replace(
            plant, nominal=siso_channel(plant.nominal, input_name, output_name),
            truth=siso_channel(plant.truth, input_name, output_name),
        )
    state: tuple[float, ...] = ()
    if initial is not None and initial.data:
        states = plant.truth.system.state_names
        values = [0.0] * len(states)
        for state_name in initial.keys():
            if state_name not in states:
                raise initial.error(state_name, f"{state_name!r} is not a state of {plant.name}: {list(states)}")
            values[states.index(state_name)] = initial.number(state_name)
        state = tuple(values)
    extra = truth_additions(additions, plant) if additions is not None and additions.data else None
    if truth_choice == "nominal":
        if extra is not None:
            raise root.error("truth_additions", "truth: nominal is the nominal model with ideal sensors; "
                                                "additions need truth: modelled")
        # The nominal plant itself, ideal sensors: the setting of 000 Fig. 2.16 and 002 Sec. 4.2.
        truth = TruthModel(system=plant.nominal.system, initial_state=state)
    else:
        truth = truth_model(plant, tick, state, extra)
    design = load_coordinates(coordinates, plant) if coordinates else None
    return PlantInstance(name, plant, truth, tick, namespace, explicit_initial_state=bool(state), coordinates=design)


def _load_short_form(root: Section, path: Path) -> Scenario:
    description = root.string("description", "")
    plant_name = root.string("plant")
    channel = root.section("plant_channel", required=False)
    # the plant is loaded before the periods, so a bad plant file is named first
    periods_section = root.section("periods")
    tick = periods_section.exact("T_u_s")
    n_y = ticks_of(periods_section, "T_y_s", periods_section.exact("T_y_s", str(tick)), tick, "T_y")
    n_r = ticks_of(periods_section, "T_r_s", periods_section.exact("T_r_s", str(tick)), tick, "T_r")
    periods_section.done()
    truth_choice = root.string("truth", "modelled", choices=("nominal", "modelled"))
    instance = _plant_instance(root, "plant", "stage", plant_name, tick, truth_choice, channel, None,
                               channels.SHORT_FORM_NAMESPACE)
    duration, duration_ticks = _duration_ticks(root, tick)
    duration_ticks += (-duration_ticks) % math.lcm(n_y, n_r)
    context = ParseContext(root.file, tick, {"stage": instance}, duration_ticks * float(tick))
    trajectories, profile = parse_profile(root.section("trajectory"), instance.config, float(tick),
                                          duration_ticks * float(tick))
    ff_section = root.section("feedforward")
    feedforward = parse_method(ff_section, "feedforward", "stage", n_r, "trajectory")
    ff_section.done()
    fb_section = root.section("feedback", required=False)
    feedback = parse_law(fb_section, "kind", "feedback", instance, n_y, "feedforward", None)
    fb_section.done()
    metrics = root.section("metrics", required=False)
    tolerances = parse_tolerances(metrics.section("tolerance", required=False), tuple(trajectories))
    metrics.done()
    root.done()
    trajectory = make_spec("trajectory", "stage", n_r, context, trajectories, profile, tolerances, instance.config)
    blocks: dict[str, BlockSpec] = {"trajectory": trajectory, "feedforward": feedforward, "feedback": feedback}
    return Scenario(path.stem, root.file, description, tick, duration_ticks, {"stage": instance}, blocks, True)


def _load_graph(root: Section, path: Path) -> Scenario:
    description = root.string("description", "")
    periods_section, tick = _periods_tick(root)
    periods_section.done()
    duration, duration_ticks = _duration_ticks(root, tick)
    plants_section = root.section("plants")
    plants: dict[str, PlantInstance] = {}
    for name in plants_section.keys():
        _check_name(plants_section, name)
        item = plants_section.section(name)
        plants[name] = _plant_instance(
            item, "plant", name, item.string("plant"), tick,
            item.string("truth", "modelled", choices=("nominal", "modelled")),
            item.section("plant_channel", required=False), item.section("initial_state", required=False),
            _namespace(item, name), item.section("truth_additions", required=False), item.string("coordinates", ""),
        )
        item.done()
    if not plants:
        raise root.error("plants", "a cell needs at least one plant instance")
    plants_section.done()
    blocks_section = root.section("blocks")
    # The run length is known before the blocks; the trajectories are checked over it.
    context = ParseContext(root.file, tick, plants, duration_ticks * float(tick))
    blocks: dict[str, BlockSpec] = {}
    for name in blocks_section.keys():
        _check_name(blocks_section, name)
        item = blocks_section.section(name)
        kind_name = item.string("kind", choices=tuple(KINDS))
        kind = KINDS[kind_name]
        plant = item.string("plant", choices=tuple(plants))
        period = ticks_of(item, kind.period_key, item.exact(kind.period_key), tick, kind.period_key[:-2])
        blocks[name] = kind.parse(item, name, plant, period, context)
    blocks_section.done()
    sync_pair = _sync_pair(root.section("synchronization", required=False), plants, blocks)
    root.done()
    scenario = Scenario(path.stem, root.file, description, tick, _rounded(duration_ticks, blocks), plants, blocks,
                        False, sync_pair)
    return scenario


def _sync_pair(section: Section, plants: dict[str, PlantInstance], blocks: dict[str, BlockSpec]) -> SyncPair | None:
    """``synchronization: {master, slave, master_output, slave_output, tolerance}`` (000 Sec. 3.6's y_m - y_s)."""
    if not section.data:
        return None
    master = section.string("master", choices=tuple(plants))
    slave = section.string("slave", choices=tuple(p for p in plants if p != master))
    outputs = {p: plants[p].config.nominal for p in (master, slave)}
    master_output = section.string("master_output", outputs[master].tracked_outputs[0],
                                   choices=outputs[master].system.output_names)
    slave_output = section.string("slave_output", outputs[slave].tracked_outputs[0],
                                  choices=outputs[slave].system.output_names)
    tolerance = section.number("tolerance", positive=True) if section.has("tolerance") else None
    # the slave PTC's frame; a slave without one (Ver. 1) is compared at the master's frames
    frames = [b.period_ticks for p in (slave, master) for b in blocks.values()
              if b.plant == p and b.kind in ("feedforward", "trajectory")]
    section.done()
    return SyncPair(master, master_output, slave, slave_output, tolerance, frames[0] if frames else 1)


def _rest_at_start(scenario: Scenario, root: Section) -> None:
    """Every plant starts at rest at the start of its trajectories (issue 9: a start that is not 0).

    The nominal rest state and holding input go to the feedforward and the observers; the truth
    model starts at its own rest state there (its parameters may differ), unless the scenario
    names an ``initial_state``. A start no state can rest at is a ConfigError at the trajectory.
    """
    for name, instance in scenario.plants.items():
        trajectories = scenario.of_kind("trajectory", name)
        starts = {axis: spec.trajectories[axis].start_value for spec in trajectories for axis in spec.axes}
        for spec in scenario.of_kind("synchronizer", name):  # a slave rests where its master starts
            starts.setdefault(spec.output, scenario.start_values(spec.name)[spec.output])
        key = "trajectory" if scenario.short_form else (f"blocks.{trajectories[0].name}.profile" if trajectories
                                                        else f"plants.{name}")
        try:
            x0, u0 = rest_state(instance.config.nominal.system, starts)
            truth = instance.truth
            if not instance.explicit_initial_state:
                x_truth = x0 if truth.system is instance.config.nominal.system else rest_state(truth.system, starts)[0]
                truth = dataclasses.replace(truth, initial_state=tuple(float(v) for v in x_truth))
        except ValueError as exc:
            raise ConfigError(root.file, key, f"plant {instance.config.name} cannot start at rest: {exc}") from None
        scenario.plants[name] = dataclasses.replace(
            instance, truth=truth, rest_state=tuple(float(v) for v in x0), rest_input=tuple(float(v) for v in u0),
        )


def _namespace(item: Section, default: str) -> str:
    """``plants.<name>.namespace``: a ROS namespace, ``a`` or ``a/b`` (default: the instance's name)."""
    namespace = item.string("namespace", default)
    parts = namespace.strip("/").split("/")
    if not all(p and p.replace("_", "a").isalnum() and p[0].isalpha() and p.isascii() for p in parts):
        raise item.error("namespace", f"{namespace!r} is not a ROS namespace: names of letters, digits and '_' "
                                      f"starting with a letter, separated by '/'")
    return namespace.strip("/")


def _check_name(section: Section, name: str) -> None:
    if not (name and name.replace("_", "a").isalnum() and name[0].isalpha() and name.isascii()):
        raise section.error(name, "names are ROS names: letters, digits and '_', starting with a letter")


def _check_wiring(scenario: Scenario, root: Section) -> None:
    """Every stream a block reads exists on its plant with matching frames; every plant input is driven once."""
    file = root.file
    blocks = scenario.blocks
    if scenario.short_form:
        def key(name: str, field: str) -> str:
            return name
    else:
        def key(name: str, field: str) -> str:
            return f"blocks.{name}.{field}"

    for spec in blocks.values():
        if isinstance(spec, FeedforwardSpec):
            _check_feedforward(spec, blocks, file, key)
        if isinstance(spec, FeedbackSpec):
            _check_feedback(spec, blocks, file, key)
        if isinstance(spec, SynchronizerSpec):
            readers = [b.name for b in blocks.values() if getattr(b, "reference", None) == spec.name]
            if not readers:
                raise ConfigError(file, key(spec.name, "method"), "no block reads this synchronizer: name it as the "
                                                                  "reference of a slave feedforward or feedback block")
    _check_schedule(scenario, file, key)
    for plant in scenario.plants:
        try:
            scenario.input_assembler(plant)
        except ValueError as exc:
            raise ConfigError(file, "blocks" if not scenario.short_form else "feedback", str(exc)) from None


def _check_schedule(scenario: Scenario, file: str, key: Any) -> None:
    """The schedule derives: every declared input reads a declared output, the plants order without a cycle."""
    try:
        scenario.schedule  # noqa: B018 - derived here, once, to check it
    except PortError as exc:
        raise ConfigError(file, key(exc.block, exc.key), str(exc)) from None
    except ValueError as exc:
        raise ConfigError(file, "blocks", str(exc)) from None


def _check_feedforward(spec: FeedforwardSpec, blocks: dict[str, BlockSpec], file: str, key: Any) -> None:
    """A feedforward block reads a trajectory of its frame, or a dead-time observer's target states."""
    source = blocks.get(spec.reference)
    if isinstance(source, SynchronizerSpec) and source.plant == spec.plant:
        if source.method != "dead_time_observer":
            raise ConfigError(file, key(spec.name, "reference"),
                              f"{spec.reference} gives the master's measured position, the target of a "
                              f"feedback block; a feedforward reads a dead_time_observer's target states")
    elif not isinstance(source, TrajectorySpec) or source.plant != spec.plant:
        raise ConfigError(file, key(spec.name, "reference"),
                          f"{spec.reference!r} is not a trajectory or synchronizer block on plant {spec.plant}")
    elif source.period_ticks != spec.period_ticks:
        raise ConfigError(file, key(spec.name, "T_r_s"),
                          f"T_r = {spec.period_ticks} T_u differs from the frame of {spec.reference} "
                          f"({source.period_ticks} T_u)")


def _check_feedback(spec: FeedbackSpec, blocks: dict[str, BlockSpec], file: str, key: Any) -> None:
    """A feedback block reads a feedforward block and/or a measured-position synchronizer on its plant."""
    source = blocks.get(spec.feedforward)
    if spec.feedforward and (not isinstance(source, FeedforwardSpec) or source.plant != spec.plant):
        raise ConfigError(file, key(spec.name, "feedforward"),
                          f"{spec.feedforward!r} is not a feedforward block on plant {spec.plant}")
    if spec.reference:
        target = blocks.get(spec.reference)
        if not isinstance(target, SynchronizerSpec) or target.plant != spec.plant \
                or target.method == "dead_time_observer":
            raise ConfigError(file, key(spec.name, "reference"),
                              f"{spec.reference!r} is not a measured_position or measured_deviation "
                              f"synchronizer on plant {spec.plant}")
        if target.method == "measured_deviation" and not spec.feedforward:
            raise ConfigError(file, key(spec.name, "feedforward"),
                              f"{spec.reference} gives the master's deviation from its nominal output; "
                              f"the slave adds it to its own, so it needs a feedforward")


# --------------------------------------------------------------------------------------------
# single-loop helpers (the short form, the design tools, the tests)


def build_feedforward(scenario: Scenario, name: str | None = None) -> Any:
    """The feedforward block ``name`` (default: the only one)."""
    return scenario.build(name or scenario._only("feedforward").name)


def build_servo(scenario: Scenario, name: str | None = None) -> Any:
    """The servo (:class:`~stage_cell.blocks.servo.ServoBlock`) of feedback block ``name`` (default: the only one)."""
    return scenario.build(name or scenario._only("feedback").name).servo


def build_blocks(scenario: Scenario) -> tuple[PlantBlock, Any, Any, Any]:
    """Plant, trajectory, feedforward and feedback block of a single-loop scenario."""
    plant = scenario.plant_block(next(iter(scenario.plants)))
    return (plant, scenario.build(scenario.trajectory.name), build_feedforward(scenario),
            scenario.build(scenario._only("feedback").name))


def scenario_names() -> list[str]:
    from stage_cell.config import available_names

    return available_names("scenarios")


def scenario_path(name: str) -> Path:
    return resolve("scenarios", name)
