"""The cell's schedule: the blocks' declared ports wired into edges, topics and the order of a tick.

Drake's systems framework is the model (a ``Diagram`` connects the declared input and output
ports of its ``LeafSystem`` s, and one ``Simulator`` decides when each updates): every kind
declares its block's ports (:attr:`stage_cell.kinds.base.BlockKind.ports`: name, period in
ticks, channels, direct feedthrough, the block or plant it reads), and :meth:`Schedule.of`
derives, once per scenario, what both engines execute:

- the **edges**: every input port joined to the output it reads, each with its topic (the
  names of :mod:`stage_cell.channels`);
- the **subscribers** of every topic (its readers, and the recorder where it records the
  topic), which the ROS nodes wait for before the lockstep starts;
- the **order of a tick** (:attr:`Schedule.ticks`): per plant, in an order where a plant
  comes after every plant whose same-tick output a block of its lockstep reads with
  feedthrough (a synchronizer's master before its slave), the plant is measured, the
  controllers due at the tick answer, the plant advances, then the streams that follow it
  make their samples;
- the **preview chains**: a preview block reading another block's stream (a feedforward
  reading a trajectory in chunks ahead of the plant, or a synchronizer's stream frame by
  frame within the tick: the feedthrough case).

The offline engine runs ``ticks`` in one loop with in-memory hand-over; the ROS engine runs
every node's part of it over DDS and composes a process's nodes in the same order
(:func:`stage_cell.engine.ros.compose`). Neither names a kind: they ask the schedule for roles,
edges and topics.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

from stage_cell import channels
from stage_cell.kinds import kind_of
from stage_cell.kinds.base import PLANT_SOURCE, Port, Ports

if TYPE_CHECKING:
    from stage_cell.kinds.base import Graph

__all__ = ["Edge", "PortError", "PreviewChain", "Schedule", "TickStep", "plant_source"]


def plant_source(plant: str) -> str:
    """The name under which plant ``plant`` appears as a port's source (``plant:<name>``)."""
    return PLANT_SOURCE + plant


class PortError(ValueError):
    """An input port reads an output its source does not declare; ``block`` and ``key`` say where it is named."""

    def __init__(self, block: str, key: str, message: str) -> None:
        super().__init__(message)
        self.block = block
        self.key = key


@dataclass(frozen=True)
class Edge:
    """One input port joined to the output it reads, over ``topic``.

    ``writer`` and ``reader`` are block names or ``plant:<name>`` (:func:`plant_source`);
    ``port`` is the writer's output port, ``input`` the reader's input port.
    """

    topic: str
    writer: str
    port: str
    reader: str
    input: str
    period_ticks: int
    feedthrough: bool


@dataclass(frozen=True)
class TickStep:
    """One plant's part of a tick: measure, the controllers due answer, advance; then the streams that follow it."""

    plant: str
    controllers: tuple[str, ...]
    streams: tuple[str, ...]


@dataclass(frozen=True)
class PreviewChain:
    """A preview block reading another block's stream, and the controllers reading its output.

    ``streamed``: its reference is a stream made within the tick (the input has direct
    feedthrough), so it computes one frame per sample of the stream (000 Ch. 3, Ver. 4);
    else it reads its reference chunk by chunk ahead of the plant.
    """

    block: str
    reference: str
    streamed: bool
    consumers: tuple[str, ...]


class Schedule:
    """The ports, edges, topics and tick order of one scenario (see the module docstring).

    Build it with :meth:`Schedule.of`; :attr:`stage_cell.scenario.Scenario.schedule` holds one.
    """

    def __init__(self, graph: Graph, ports: dict[str, Ports], edges: tuple[Edge, ...],
                 ticks: tuple[TickStep, ...], recorded: tuple[str, ...]) -> None:
        self._graph = graph
        #: every block's and plant's (``plant:<name>``) declared ports
        self.ports = ports
        #: every input port joined to its writer, in block order
        self.edges = edges
        #: the order of a tick, one step per plant
        self.ticks = ticks
        #: the topics the bag recorder subscribes to, in block order
        self.recorded = recorded

    # ---- derivation --------------------------------------------------------------------------

    @classmethod
    def of(cls, graph: Graph) -> Schedule:
        """Derive the schedule of ``graph``: ports from the kinds, edges, topics, the tick order.

        Raises ``ValueError`` naming the port when an input reads an output nobody declares, and
        when the feedthrough between plants forms a cycle.
        """
        ports: dict[str, Ports] = {}
        for name, spec in graph.blocks.items():
            ports[name] = kind_of(spec.kind).ports(spec, graph)
        for plant in graph.plants:
            ports[plant_source(plant)] = _plant_ports(graph, plant, ports)
        edges = tuple(_edges(graph, ports))
        recorded = tuple(_recorded_topics(graph))
        ticks = _tick_order(graph, edges)
        return cls(graph, ports, edges, ticks, recorded)

    # ---- topics ------------------------------------------------------------------------------

    def topic(self, writer: str, port: str) -> str:
        """The topic output ``port`` of ``writer`` (a block, or ``plant:<name>``) publishes on."""
        return _topic(self._graph, writer, port)

    def readers(self, topic: str) -> tuple[Edge, ...]:
        """The edges reading ``topic``."""
        return tuple(e for e in self.edges if e.topic == topic)

    def subscribers(self, topic: str) -> int:
        """How many subscriptions ``topic`` has in the cell: its readers, plus the recorder's if recorded."""
        return len(self.readers(topic)) + (topic in self.recorded)

    def inputs_of(self, reader: str) -> tuple[Edge, ...]:
        """The edges into ``reader``, in its declared input order."""
        return tuple(e for e in self.edges if e.reader == reader)

    # ---- roles -------------------------------------------------------------------------------

    def role(self, name: str) -> str:
        """``plant`` for ``plant:<name>``, else the block's kind's role."""
        return "plant" if name.startswith(PLANT_SOURCE) else kind_of(self._graph.blocks[name].kind).role

    def lockstep_role(self, name: str) -> str:
        """Where ``name`` is stepped: ``plant``; ``controller`` (answers its plant within the tick); ``stream``
        (made within the tick from a plant's signals: a synchronizer, or a preview block fed frame by frame by
        one); ``preview`` (runs ahead of the plants, chunk by chunk)."""
        role = self.role(name)
        if role == "preview" and any(c.block == name and c.streamed for c in self.chains):
            return "stream"
        return role

    def of_role(self, role: str, plant: str | None = None) -> list[str]:
        """The blocks of ``role`` (on ``plant``), in block order."""
        return [name for name, spec in self._graph.blocks.items()
                if kind_of(spec.kind).role == role and (plant is None or spec.plant == plant)]

    def references(self, plant: str | None = None) -> list[str]:
        """The preview blocks that read no other block: the trajectories (the tracked references)."""
        return [name for name in self.of_role("preview", plant)
                if not any(not e.writer.startswith(PLANT_SOURCE) for e in self.inputs_of(name))]

    @cached_property
    def chains(self) -> tuple[PreviewChain, ...]:
        """Every preview block reading another block's stream, in block order."""
        found = []
        for name in self.of_role("preview"):
            sources = [e for e in self.inputs_of(name) if not e.writer.startswith(PLANT_SOURCE)]
            if not sources:
                continue
            (source,) = sources
            consumers = tuple(e.reader for e in self.readers(self.topic(name, self.ports[name].outputs[0].name))
                              if self.role(e.reader) == "controller")
            found.append(PreviewChain(name, source.writer, source.feedthrough, consumers))
        return tuple(found)

    def chain(self, name: str) -> PreviewChain:
        """The chain of preview block ``name`` (``KeyError`` if it reads no other block)."""
        for chain in self.chains:
            if chain.block == name:
                return chain
        raise KeyError(f"{name} is not a preview block reading another block")

    def stream_targets(self, stream: str) -> list[str]:
        """The controllers reading ``stream``'s samples directly (as their target, 000 Ch. 3 Ver. 1, 3)."""
        return [e.reader for e in self.edges if e.writer == stream and self.role(e.reader) == "controller"]

    def measurement_periods(self, plant: str) -> dict[int, int]:
        """``period -> readers`` of ``plant``'s measurement: the plant's step and each slower reader period."""
        step = self._graph.input_assembler(plant).step_ticks
        readers: dict[int, int] = {step: 0}
        for e in self.edges:
            if e.writer == plant_source(plant) and e.port == channels.PORT_MEASUREMENT:
                readers[e.period_ticks] = readers.get(e.period_ticks, 0) + 1
        return dict(sorted(readers.items()))

    def plant_order(self) -> list[str]:
        return [step.plant for step in self.ticks]

    def describe(self) -> list[str]:
        """One line per edge and one per tick step: what ``stagecell schedule`` prints."""
        lines = [f"edge {e.topic}: {e.writer}.{e.port} -> {e.reader}.{e.input} every {e.period_ticks} T_u"
                 f"{' (feedthrough)' if e.feedthrough else ''}; subscribers {self.subscribers(e.topic)}"
                 for e in self.edges]
        for index, step in enumerate(self.ticks):
            lines.append(f"step {index + 1} of a tick: measure {step.plant}; controllers "
                         f"{', '.join(step.controllers) or '-'}; advance {step.plant}; streams "
                         f"{', '.join(step.streams) or '-'}")
        return lines


# ---- the derivation's parts --------------------------------------------------------------------


def _plant_ports(graph: Graph, plant: str, ports: dict[str, Ports]) -> Ports:
    """A plant's ports: one input per controller driving it; measurement, truth and log outputs."""
    inputs = []
    for spec in graph.drivers_of(plant):
        out = ports[spec.name].outputs[0]
        inputs.append(Port(out.name, out.period_ticks, out.channels, source=spec.name, source_port=out.name))
    step = graph.input_assembler(plant).step_ticks
    outputs = (Port(channels.PORT_MEASUREMENT, step), Port(channels.PORT_TRUTH, 1),
               Port(channels.PORT_MEASUREMENT_LOG, step))
    return Ports(tuple(inputs), outputs)


def _topic(graph: Graph, writer: str, port: str, period_ticks: int | None = None) -> str:
    if writer.startswith(PLANT_SOURCE):
        plant = writer[len(PLANT_SOURCE):]
        if port == channels.PORT_MEASUREMENT and period_ticks is not None:
            return graph.measurement_topic(plant, period_ticks)
        return graph.plant_topic(plant, port)
    return graph.block_topic(writer, port)


def _edges(graph: Graph, ports: dict[str, Ports]) -> Iterable[Edge]:
    for reader, declared in ports.items():
        for port in declared.inputs:
            writer = port.source
            if writer not in ports:
                raise PortError(reader, port.key or port.name, f"{writer!r} is no block or plant of the cell")
            declared = [out.name for out in ports[writer].outputs]
            if port.source_port not in declared:
                what = graph.blocks[writer].kind if writer in graph.blocks else "plant"
                raise PortError(reader, port.key or port.name,
                                f"{writer!r} is a {what} block and publishes no {port.source_port} (its outputs: "
                                f"{', '.join(declared)}); input {port.name!r} needs one")
            yield Edge(_topic(graph, writer, port.source_port, port.period_ticks), writer, port.source_port, reader,
                       port.name, port.period_ticks, port.feedthrough)


def _recorded_topics(graph: Graph) -> list[str]:
    """Per plant its truth and measurement log; per block its kind's recorded ports."""
    topics = []
    for plant in graph.plants:
        topics += [graph.plant_topic(plant, port) for port in (channels.PORT_TRUTH, channels.PORT_MEASUREMENT_LOG)]
    for name, spec in graph.blocks.items():
        topics += [graph.block_topic(name, port) for port in kind_of(spec.kind).recorded_ports]
    return topics


def _tick_order(graph: Graph, edges: tuple[Edge, ...]) -> tuple[TickStep, ...]:
    """Plants in an order that respects same-tick reads across plants, each with its controllers and streams.

    A stream block runs in the step of the plant whose same-tick output it reads (feedthrough):
    it needs that plant's measurement and input of the tick. Its own plant then comes after.
    """
    stream_home: dict[str, str] = {}
    for e in edges:
        reader = graph.blocks.get(e.reader)
        if e.feedthrough and e.writer.startswith(PLANT_SOURCE) and reader and kind_of(reader.kind).role == "stream":
            stream_home[e.reader] = e.writer[len(PLANT_SOURCE):]
    after: dict[str, set[str]] = {p: set() for p in graph.plants}
    for stream, home in stream_home.items():
        if graph.blocks[stream].plant != home:
            after[graph.blocks[stream].plant].add(home)
    order: list[str] = []
    while len(order) < len(after):
        ready = [p for p in after if p not in order and after[p] <= set(order)]
        if not ready:
            raise ValueError(f"the synchronizers form a cycle among plants {sorted(set(after) - set(order))}")
        order.extend(ready)
    return tuple(
        TickStep(plant, tuple(spec.name for spec in graph.drivers_of(plant)),
                 tuple(n for n in graph.blocks if stream_home.get(n) == plant))
        for plant in order
    )
