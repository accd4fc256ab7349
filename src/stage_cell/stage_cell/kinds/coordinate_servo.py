"""Block kind ``coordinate_servo``: one node's SISO loops in a stage's axes, with decoupling terms (000 Ch. 9).

YAML (graph form, under ``blocks.<name>``)::

    kind: coordinate_servo
    plant: stage                  # a plant instance with ``coordinates`` (000 eq. (9.2)-(9.3))
    T_y_s: 0.0002                 # 000 Table 9.1
    feedforward: x_feedforward    # its u_o and nominal signals are in the axes
    loops:                        # one loop per axis: a law of the feedback kind, on that axis's input
      x: {input: u_x, controller: pid, bandwidth_hz: 10.0}        # 000 Sec. 9.4.1
      z: {input: u_z, controller: i_pd, bandwidth_hz: 50.0}
      theta_x: {input: u_theta_x, controller: i_pd, bandwidth_hz: 20.0}
      theta_y: {input: u_theta_y, controller: i_pd, bandwidth_hz: 20.0}
    decoupling:                   # 000 Sec. 9.4.2, Fig. 9.6: u_theta_y -= P_thy^-1 G[z] u_x (Tustin)
      - {from: u_x, to: u_theta_y, output: theta_y}

Each loop is parsed by the feedback kind's law parser (:func:`stage_cell.kinds.feedback.parse_law`)
on the plant's decoupled models in the axes (000 eq. (9.1), (9.4)-(9.6)), so a law's defaults (mass,
viscosity, stiffness) come from them. The block drives every actuator of the transform; one node runs
all the loops because every VCM current carries the z, theta_x and theta_y loops' parts and the
decoupling term needs the x loop's input of the same tick (docs/ros_cell.md, "The 4-DOF stage").
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

from stage_cell import channels
from stage_cell.blocks.coordinate_servo import CoordinateServo, Decoupling
from stage_cell.blocks.feedback import FeedbackBlock
from stage_cell.blocks.servo import ServoBlock
from stage_cell.config import ConfigError, Section
from stage_cell.core.feedforward import decoupling_term
from stage_cell.core.models import PlantModel
from stage_cell.kinds.base import BlockKind, BlockSpec, Graph, ParseContext, config_error, controller_ports
from stage_cell.kinds.feedback import FeedbackSpec, build_servo, parse_law
from stage_cell.kinds.feedback import node_parameters as feedback_node_parameters

if TYPE_CHECKING:
    from stage_cell.plants import PlantInstance


@dataclass(frozen=True)
class AxisLoopSpec:
    """The loop of one axis: its law (a feedback spec on the plant in axis coordinates) and its input."""

    axis: str
    input: str
    law: FeedbackSpec


@dataclass(frozen=True)
class DecouplingSpec:
    """``u_target -= P^-1 G u_source`` with ``G = output / source`` and ``P = output / target`` (000 Fig. 9.6)."""

    source: str
    target: str
    output: str


@dataclass(frozen=True)
class CoordinateServoSpec(BlockSpec):
    """A coordinate servo; ``period_ticks`` is n_y (T_y = n_y T_u)."""

    feedforward: str
    drives: tuple[str, ...]
    loops: tuple[AxisLoopSpec, ...]
    decouplings: tuple[DecouplingSpec, ...] = ()
    file: str = ""
    key: str = ""
    #: the controller interface of the engines: no synchronizer target, no extra nominal signals
    reference: str = ""
    nominal_outputs: tuple[str, ...] = ()


def axis_view(instance: PlantInstance) -> PlantInstance:
    """``instance`` as its loops see it: the design model in the axes, with the decoupled models as its paths."""
    design = instance.coordinates
    if design is None:
        raise ValueError(f"plant {instance.name} has no coordinates: name a coordinates file in its plant "
                         f"instance (config/coordinates/)")
    model = PlantModel(design.system, dict(design.diagonal_models), design.tracked_outputs)
    config = dataclasses.replace(instance.config, nominal=model, velocity_outputs={})
    return dataclasses.replace(instance, config=config, coordinates=None)


def _parse(section: Section, name: str, plant: str, period_ticks: int, context: ParseContext) -> CoordinateServoSpec:
    instance = context.plant_of(section, plant)
    try:
        view = axis_view(instance)
    except ValueError as exc:
        raise section.error("plant", str(exc)) from None
    system = view.config.nominal.system
    feedforward = section.string("feedforward")
    loops_section = section.section("loops")
    loops = []
    for axis in loops_section.keys():
        if axis not in system.output_names:
            raise loops_section.error(axis, f"no axis {axis!r}; the axes are {list(system.output_names)}")
        item = loops_section.section(axis)
        input_name = item.string("input", choices=system.input_names)
        if item.string("output", axis) != axis:
            raise item.error("output", f"the loop of {axis} controls {axis}")
        item.data["output"] = axis  # the law's output: its axis (the law parser's default is the first axis)
        law = parse_law(item, "controller", f"{name}.{axis}", view, period_ticks, feedforward, (input_name,))
        if law.disturbance_observer or law.velocity_observer:
            raise item.error("controller", "a coordinate servo's loops take no observers")
        item.done()
        loops.append(AxisLoopSpec(axis, input_name, law))
    loops_section.done()
    used = [loop.input for loop in loops]
    if len(set(used)) != len(used) or not loops:
        raise section.error("loops", f"expected one loop per axis input, got inputs {used}")
    decouplings = []
    for i, raw in enumerate(section.raw("decoupling", [])):
        item = Section(raw, section.file, section.key(f"decoupling[{i}]"))
        decouplings.append(DecouplingSpec(item.string("from", choices=system.input_names),
                                          item.string("to", choices=system.input_names),
                                          item.string("output", choices=system.output_names)))
        item.done()
    section.done()
    return CoordinateServoSpec(
        name=name, kind="coordinate_servo", plant=plant, period_ticks=period_ticks, feedforward=feedforward,
        drives=tuple(instance.coordinates.transform.actuator_names), loops=tuple(loops),
        decouplings=tuple(decouplings), file=str(section.file), key=section.path,
    )


def build(spec: CoordinateServoSpec, scenario: Graph,
          feedforward_channels: tuple[str, ...] | None = None) -> FeedbackBlock:
    """The block of ``spec``; ``feedforward_channels`` is the layout of the stream it reads (else built)."""
    try:
        return _build(spec, scenario, feedforward_channels)
    except ValueError as exc:
        raise config_error(spec.file, spec.key, exc) from None


def _build(spec: CoordinateServoSpec, scenario: Graph,
           feedforward_channels: tuple[str, ...] | None) -> FeedbackBlock:
    instance = scenario.plants[spec.plant]
    view = axis_view(instance)
    design = instance.coordinates
    transform = design.transform
    system = design.system
    if feedforward_channels is None:
        feedforward_channels = scenario.feedforward_channels(spec.feedforward)
    u_o_list, nominal_names = channels.feedforward_signals(feedforward_channels)
    u_o_names = list(u_o_list)
    axes = system.output_names
    holds = _hold_values(spec, scenario, [a for a in axes if a not in nominal_names])
    loops = []
    for loop in spec.loops:
        # each law's servo, on the axes (measured) and on the full nominal vector over the axes
        servo = build_servo(loop.law, scenario, axes, view)
        loops += [dataclasses.replace(part, input_index=system.input_names.index(loop.input))
                  for part in servo.loops]
    T_u = float(scenario.tick_s)
    decouplings = [
        Decoupling(decoupling_term(design.transfer_functions[(d.output, d.source)],
                                   design.transfer_functions[(d.output, d.target)], T_u),
                   system.input_names.index(d.source), system.input_names.index(d.target))
        for d in spec.decouplings
    ]
    outputs = instance.config.nominal.system.output_names
    servo = CoordinateServo(
        ServoBlock(system.n_inputs, spec.period_ticks, loops), tuple(outputs.index(s) for s in transform.sensor_names),
        transform.output_matrix, transform.input_matrix,
        tuple(u_o_names.index(u) if u in u_o_names else -1 for u in system.input_names),
        tuple(nominal_names.index(a) if a in nominal_names else -1 for a in axes),
        tuple(holds.get(a, 0.0) for a in axes), decouplings,
    )
    inputs = instance.config.nominal.system.input_names
    return FeedbackBlock(servo, spec.period_ticks, tuple(inputs.index(u) for u in spec.drives),
                         tuple(range(len(u_o_names))), len(u_o_names), len(feedforward_channels))


def _hold_values(spec: CoordinateServoSpec, scenario: Graph, axes: list[str]) -> dict[str, float]:
    """The constant references of the axes the feedforward gives no nominal signal for; else ConfigError."""
    reference = scenario.blocks[spec.feedforward].reference
    trajectories = getattr(scenario.blocks[reference], "trajectories", {})
    holds = {}
    for axis in axes:
        trajectory = trajectories.get(axis)
        if trajectory is None or trajectory.max_degree > 0:
            raise ConfigError(spec.file, f"{spec.key}.loops.{axis}",
                              f"the feedforward {spec.feedforward} gives no nominal {axis} and its reference does "
                              f"not hold {axis} constant: use a feedforward that covers {axis}")
        holds[axis] = trajectory.end_value
    return holds


KIND = BlockKind(
    name="coordinate_servo", spec_type=CoordinateServoSpec, role="controller", period_key="T_y_s", parse=_parse,
    build=build, node_module="stage_cell.nodes.feedback", node_name="coordinate_servo",
    port=channels.PORT_INPUT, ports=controller_ports, recorded_ports=(channels.PORT_FEEDBACK_LOG,),
    node_parameters=feedback_node_parameters,
)
