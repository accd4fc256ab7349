"""What every block kind shares: the spec base class, the parsing context, the kind record.

A block kind (DESIGN.md "The cell as a graph") is three things: a typed spec (a frozen
dataclass parsed from the block's YAML section with the strict checks of
:class:`stage_cell.config.Section`), a builder (spec and scenario in, block object out)
and the block itself (:mod:`stage_cell.blocks`). :class:`BlockKind` ties them together
with what the engines need to schedule and name the block; :mod:`stage_cell.kinds`
holds the registry.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Literal, Protocol

from stage_cell.config import ConfigError, Section, ticks_of

if TYPE_CHECKING:
    from stage_cell.blocks.lockstep import InputAssembler
    from stage_cell.plants import PlantInstance

#: ``preview``: produces a tick-tagged stream in chunks ahead of the plant (trajectory,
#: feedforward); ``controller``: answers the plant's measurement at its period with a block
#: of input samples (feedback); ``stream``: turns another plant's measurement and input of a
#: tick into samples of the same tick or later (synchronizer). A feedforward block whose
#: reference is a stream computes each frame when the stream's sample for its end arrives.
Role = Literal["preview", "controller", "stream"]


#: A port's ``source`` naming a plant instance: ``plant:<name>``.
PLANT_SOURCE = "plant:"


@dataclass(frozen=True)
class Port:
    """One declared port of a block or plant (the model: Drake's input and output ports).

    ``name``: an output's last topic name component (:mod:`stage_cell.channels`), an input's
    name in its block. ``period_ticks``: one sample (or block of samples) every so many T_u; a
    stream published in chunks has 1. ``channels``: the sample layout where it is known without
    building a design (a feedforward's comes from its design: ``Scenario.feedforward_channels``).
    Inputs only: ``source`` is the block (or ``plant:<name>``) whose output ``source_port`` it
    reads; ``feedthrough`` says that the block's output of tick ``k`` needs this input's sample
    of tick ``k`` (a controller's measurement, a synchronizer's master signals), so the writer
    updates first within the tick; ``lead_ticks`` how far ahead of the block's tick it reads;
    ``key`` the block's YAML key that names the source (for the error when it names a wrong one).
    """

    name: str
    period_ticks: int
    channels: tuple[str, ...] = ()
    source: str = ""
    source_port: str = ""
    feedthrough: bool = False
    lead_ticks: int = 0
    key: str = ""


@dataclass(frozen=True)
class Ports:
    """A block's declared input and output ports; ``outputs[0]`` is the stream its topic carries."""

    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]


class SubscriberCounts(Protocol):
    """What a kind asks the schedule (:class:`stage_cell.schedule.Schedule` is one): a topic's subscriptions."""

    def subscribers(self, topic: str) -> int: ...


class Graph(Protocol):
    """What a kind reads of the cell's graph (:class:`stage_cell.scenario.Scenario` is one).

    The kinds see the graph through this protocol, so ``stage_cell.kinds`` needs nothing of
    ``stage_cell.scenario`` (which builds on the kinds).
    """

    tick_s: Fraction
    plants: Mapping[str, PlantInstance]
    blocks: Mapping[str, BlockSpec]

    @property
    def schedule(self) -> SubscriberCounts: ...

    def drivers_of(self, plant: str) -> list[BlockSpec]: ...

    def input_assembler(self, plant: str) -> InputAssembler: ...

    def feedforward_channels(self, name: str) -> tuple[str, ...]: ...

    def start_values(self, name: str) -> dict[str, float]: ...

    def block_topic(self, name: str, port: str | None = None) -> str: ...

    def plant_topic(self, plant: str, port: str) -> str: ...

    def measurement_topic(self, plant: str, period_ticks: int) -> str: ...


@dataclass(frozen=True)
class BlockSpec:
    """The fields every block has.

    ``name`` is unique in the cell; ``plant`` names the plant instance whose signals the
    block plans, computes or drives; ``period_ticks`` is the block's period in T_u (T_r of a
    trajectory or feedforward block, T_y of a feedback block).
    """

    name: str
    kind: str
    plant: str
    period_ticks: int


@dataclass(frozen=True)
class ParseContext:
    """What a kind's parser may look at: the file, the base tick, the plants, the run length."""

    file: str
    tick_s: Fraction
    plants: Mapping[str, PlantInstance]
    duration_s: float

    @property
    def T_u(self) -> float:
        return float(self.tick_s)

    def plant_of(self, section: Section, name: str) -> PlantInstance:
        if name not in self.plants:
            raise section.error("plant", f"no plant instance {name!r}; plants are {list(self.plants)}")
        return self.plants[name]

    def period(self, section: Section, key: str, what: str, default: Any = ...) -> int:
        """The period ``key`` (seconds, exact) as a whole number of T_u, or a ConfigError naming the key."""
        period = section.exact(key, default if default is ... else str(default))
        return ticks_of(section, key, period, self.tick_s, what)


@dataclass(frozen=True)
class NodeOptions:
    """How the launcher runs the cell, as a kind's :attr:`BlockKind.node_parameters` sees it."""

    timeout_s: float
    interactive: bool
    commanded: bool  # moves are sent over ~/move (the generators wait for ~/start)
    commanded_blocks: frozenset[str]  # the trajectory blocks whose profile is sent as moves


def no_parameters(spec: BlockSpec, scenario: Graph, options: NodeOptions) -> dict[str, Any]:
    return {}


@dataclass(frozen=True)
class BlockKind:
    """One registered kind: its spec type, parser, builder, role, node and the port it publishes.

    ``parse(section, name, plant, period_ticks, context)`` returns the typed spec (it reads the
    kind-specific keys of ``section`` and calls ``section.done()``); ``build(spec, scenario)``
    returns the block object both engines run. ``node_module`` / ``node_name`` say which rclpy
    node runs the block in the ROS engine; ``port`` is the last name component of the topic it
    publishes (:mod:`stage_cell.channels`); ``period_key`` the YAML key of its period;
    ``recorded_ports`` the ports of its topics the recorder keeps; ``node_parameters(spec,
    scenario, options)`` the ``ros__parameters`` its node needs beyond the common ones (the
    launcher asks the kind, it never names one); ``ports(spec, graph)`` the block's declared
    :class:`Ports`, from which :class:`stage_cell.schedule.Schedule` derives the edges, topics,
    subscriber counts and the order of a tick.
    """

    name: str
    spec_type: type
    role: Role
    period_key: str
    parse: Callable[[Section, str, str, int, ParseContext], BlockSpec]
    build: Callable[[Any, Graph], Any]
    node_module: str
    node_name: str
    port: str
    ports: Callable[[Any, Graph], Ports]
    recorded_ports: tuple[str, ...] = ()
    node_parameters: Callable[[Any, Graph, NodeOptions], dict[str, Any]] = no_parameters


#: The registry (``stage_cell.kinds`` registers every kind of the package here): kind name -> kind.
KINDS: dict[str, BlockKind] = {}


def register(kind: BlockKind) -> None:
    """Add ``kind`` to the registry (its name must be new)."""
    if kind.name in KINDS:
        raise ValueError(f"block kind {kind.name!r} is registered twice")
    KINDS[kind.name] = kind


def kind_of(name: str) -> BlockKind:
    """The registered kind ``name``; a ``KeyError`` lists the kinds there are."""
    try:
        return KINDS[name]
    except KeyError:
        raise KeyError(f"no block kind {name!r}; kinds are {sorted(KINDS)}") from None


def role_of(spec: BlockSpec) -> Role:
    """The role of block ``spec``'s kind."""
    return kind_of(spec.kind).role


def controller_ports(spec: Any, graph: Graph, feedforward_key: str = "feedforward") -> Ports:
    """The ports of a controller-role block (feedback, attitude controller, coordinate servo).

    In: its plant's measurement at its period (direct feedthrough: the input block of tick ``k``
    answers the measurement of tick ``k``), its ``feedforward`` stream if it has one (read ahead
    by its lead), and the synchronizer stream it takes as its ``reference`` target (same tick).
    Out: its input block (``period_ticks`` rows of the inputs it ``drives``) and its feedback log.
    """
    from stage_cell import channels

    inputs = [Port(channels.PORT_MEASUREMENT, spec.period_ticks, source=PLANT_SOURCE + spec.plant,
                   source_port=channels.PORT_MEASUREMENT, feedthrough=True)]
    if spec.feedforward:
        inputs.append(Port(channels.PORT_FEEDFORWARD, 1, source=spec.feedforward, source_port=channels.PORT_FEEDFORWARD,
                           lead_ticks=getattr(spec, "feedforward_lead_ticks", 0), key=feedforward_key))
    if getattr(spec, "reference", ""):
        source = graph.blocks[spec.reference]
        inputs.append(Port("target", source.period_ticks, source=spec.reference, source_port=kind_of(source.kind).port,
                           feedthrough=True, key="reference"))
    outputs = (Port(channels.PORT_INPUT, spec.period_ticks, channels.input_channels(spec.drives)),
               Port(channels.PORT_FEEDBACK_LOG, spec.period_ticks, channels.feedback_channels(spec.drives)))
    return Ports(tuple(inputs), outputs)


def config_error(file: str, key: str, exc: Exception) -> ConfigError:
    """``exc`` as a ConfigError at ``key`` (ConfigErrors pass through unchanged)."""
    if isinstance(exc, ConfigError):
        return exc
    return ConfigError(file, key, str(exc).rstrip())
