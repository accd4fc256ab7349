"""Block kind ``attitude_controller``: AF/LV attitude control of a scan stage (000 Ch. 4).

YAML (graph form, under ``blocks.<name>``)::

    kind: attitude_controller
    plant: stage                  # an aflv_scan_stage plant
    T_y_s: 16/3000                # the image sensor's period (000 Table 4.1)
    axes: [pitch_rad, roll_rad, height_m]   # default: every attitude output
    feedback: pi                  # see FEEDBACK_LAWS
    pi_bandwidth_hz: 1.0          # pi: about 1 Hz (000 Sec. 4.7, Fig. 4.9)
    pi_proportional_gain: 0.5     # pi: kp (ki follows from the bandwidth)
    pid_pole_hz: 26.092           # multirate / singlerate_tustin: C_PID's multiple poles (eq. (4.17))
    preview: scan_feedforward     # the scan axis's feedforward block: r = -d by VSPTC (000 Sec. 4.5)
    T_r_s: 4/3000                 # with preview: the VSPTC frame, n T_u (n = 4, 000 Table 4.1)
    thrust_input: f_x_N           # with preview: the scan thrust in that stream
    position_output: x_m          # with preview: the scan position in that stream (the surface map's argument)

Feedback laws: ``none``; ``pi`` (000 Sec. 4.7: PI by Tustin at T_y); ``multirate`` (000 Sec. 4.4,
4.6.1: ``C(s) = C_PID C_f`` realized as the Gopinath observer and regulator of eq. (4.9)-(4.13),
four sub-inputs per T_y); ``singlerate_tustin`` (the same ``C(s)`` by Tustin at T_y, expected
unstable at that bandwidth, Table 4.2). The block drives ``u_<axis>`` of each axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from stage_cell import channels
from stage_cell.blocks.attitude import AttitudeBlock, AxisFeedback, AxisLoop, AxisPreview
from stage_cell.config import ConfigError, Section
from stage_cell.kinds.base import BlockKind, BlockSpec, Graph, ParseContext, controller_ports
from stage_cell.kinds.feedback import node_parameters as feedback_node_parameters

if TYPE_CHECKING:
    from stage_cell.core.aflv import AttitudeAxis, SurfaceShape
    from stage_cell.plants import PlantConfig

FEEDBACK_LAWS = ("none", "pi", "multirate", "singlerate_tustin")


@dataclass(frozen=True)
class AttitudeSpec(BlockSpec):
    """An attitude controller; ``period_ticks`` is n_y (T_y = n_y T_u), ``frame_ticks`` the VSPTC's n_r."""

    axes: tuple[str, ...]
    drives: tuple[str, ...]
    feedback: str
    pi_bandwidth_hz: float
    pi_proportional_gain: float
    pid_pole_hz: float
    frame_ticks: int
    thrust_input: str
    position_output: str
    #: the scan axis's feedforward block (the preview); "" : no preview
    feedforward: str = ""
    file: str = ""
    key: str = ""
    #: the controller interface of the engines: no synchronizer target, no extra nominal signals
    reference: str = ""
    nominal_outputs: tuple[str, ...] = ()


def _attitude_outputs(outputs: tuple[str, ...]) -> tuple[str, ...]:
    from stage_cell.core.models import AFLV_AXES

    return tuple(f"{axis}_{unit}" for axis, unit in AFLV_AXES.items() if f"{axis}_{unit}" in outputs)


def _parse(section: Section, name: str, plant: str, period_ticks: int, context: ParseContext) -> AttitudeSpec:
    instance = context.plant_of(section, plant)
    config = instance.config
    if config.model != "aflv_scan_stage":
        raise section.error("plant", f"{plant} is a {config.model} plant; the attitude controller needs an "
                                     f"aflv_scan_stage plant (000 Ch. 4)")
    system = config.nominal.system
    attitude = _attitude_outputs(system.output_names)
    axes = tuple(section.strings("axes", list(attitude)))
    for axis in axes:
        if axis not in attitude:
            raise section.error("axes", f"{axis!r} is not an attitude output of {plant}: {list(attitude)}")
    if not axes or len(set(axes)) != len(axes):
        raise section.error("axes", f"expected distinct attitude outputs, got {list(axes)}")
    law = section.string("feedback", "pi", choices=FEEDBACK_LAWS)
    pi_bandwidth = section.number("pi_bandwidth_hz", 1.0, positive=True) if law == "pi" else 0.0
    pi_gain = section.number("pi_proportional_gain", 0.5, minimum=0.0) if law == "pi" else 0.0
    if law == "pi" and pi_gain >= 1.0:
        raise section.error("pi_proportional_gain", f"must be below 1, got {pi_gain}")
    pole = section.number("pid_pole_hz", positive=True) if law in ("multirate", "singlerate_tustin") else 0.0
    preview = section.string("preview", "")
    frame_ticks = context.period(section, "T_r_s", "the VSPTC frame") if preview else 1
    if preview and period_ticks % frame_ticks:
        raise section.error("T_r_s", f"T_y = {period_ticks} T_u is not a multiple of T_r = {frame_ticks} T_u")
    thrust = section.string("thrust_input", "f_x_N", choices=system.input_names) if preview else ""
    position = section.string("position_output", "x_m", choices=system.output_names) if preview else ""
    section.done()
    return AttitudeSpec(
        name=name, kind="attitude_controller", plant=plant, period_ticks=period_ticks, axes=axes,
        drives=tuple(f"u_{axis}" for axis in axes), feedback=law, pi_bandwidth_hz=pi_bandwidth,
        pi_proportional_gain=pi_gain, pid_pole_hz=pole, frame_ticks=frame_ticks, thrust_input=thrust,
        position_output=position, feedforward=preview, file=str(section.file), key=section.path,
    )


def build(spec: AttitudeSpec, scenario: Graph, feedforward_channels: tuple[str, ...] | None = None) -> AttitudeBlock:
    """The block of ``spec``; ``feedforward_channels`` is the layout of the preview stream (else built)."""
    try:
        return _build(spec, scenario, feedforward_channels)
    except ValueError as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(spec.file, spec.key, str(exc)) from None


def _build(spec: AttitudeSpec, scenario: Graph, feedforward_channels: tuple[str, ...] | None) -> AttitudeBlock:
    from stage_cell.core import aflv

    instance = scenario.plants[spec.plant]
    config = instance.config
    system = config.nominal.system
    T_u = float(scenario.tick_s)
    n_y = spec.period_ticks
    thrust_column = position_column = 0
    if spec.feedforward:
        source = scenario.blocks.get(spec.feedforward)
        if source is None or source.kind != "feedforward" or source.plant != spec.plant:
            raise ConfigError(spec.file, f"{spec.key}.preview",
                              f"{spec.feedforward!r} is not a feedforward block on plant {spec.plant}")
    if feedforward_channels is None:
        feedforward_channels = scenario.feedforward_channels(spec.feedforward) if spec.feedforward else ()
    if spec.feedforward:
        thrust_name = channels.FEEDFORWARD_INPUT + spec.thrust_input
        position_name = channels.FEEDFORWARD_NOMINAL + spec.position_output
        for wanted, key in ((thrust_name, "thrust_input"), (position_name, "position_output")):
            if wanted not in feedforward_channels:
                raise ConfigError(spec.file, f"{spec.key}.{key}", f"the stream of {spec.feedforward} has no "
                                                                  f"{wanted}: {list(feedforward_channels)}")
        thrust_column = feedforward_channels.index(thrust_name)
        position_column = feedforward_channels.index(position_name)
    loops = []
    surfaces = _surfaces(spec, scenario) if spec.feedforward else {}
    for output, input_name in zip(spec.axes, spec.drives, strict=True):
        prefix = output.rsplit("_", 1)[0]
        axis = aflv.attitude_axis(config.nominal_parameters, prefix)
        loops.append(AxisLoop(
            system.output_index(output), _feedback(spec, axis, T_u, n_y),
            _preview(spec, config, axis, output, input_name, surfaces.get(output), T_u) if spec.feedforward else None,
        ))
    inputs = system.input_names
    return AttitudeBlock(loops, n_y, spec.frame_ticks, tuple(inputs.index(u) for u in spec.drives), T_u,
                         thrust_column, position_column, len(feedforward_channels) if spec.feedforward else 0)


def _surfaces(spec: AttitudeSpec, scenario: Graph) -> dict[str, SurfaceShape]:
    """The surface maps of the axes, checked against the preview: along its position, zero at the start."""
    config = scenario.plants[spec.plant].config
    surfaces = {shape.output: shape for shape in config.surface if shape.output in spec.axes}
    start = scenario.start_values(scenario.blocks[spec.feedforward].reference).get(spec.position_output, 0.0)
    for output, shape in surfaces.items():
        if shape.position_output != spec.position_output:
            raise ConfigError(spec.file, f"{spec.key}.position_output",
                              f"the surface map of {output} is along {shape.position_output} "
                              f"(plant file {config.file}), not {spec.position_output}")
        at_start = shape.value(start, with_asperity=False)
        if abs(at_start) > 1e-12:
            raise ConfigError(spec.file, f"{spec.key}.preview",
                              f"the surface map of {output} is {at_start:.3g} at the scan's start "
                              f"{spec.position_output} = {start:g}: the VSPTC starts at rest with a zero "
                              f"target, so reference the map to the start (where the leveling was zeroed)")
    return surfaces


def _feedback(spec: AttitudeSpec, axis: AttitudeAxis, T_u: float, n_y: int) -> AxisFeedback | None:
    from stage_cell.core import aflv

    T_y = T_u * n_y
    if spec.feedback == "none":
        return None
    if spec.feedback == "pi":
        c = aflv.pi_controller(spec.pi_bandwidth_hz, spec.pi_proportional_gain, T_y)
        return AxisFeedback(c.A, c.B, c.C, c.D, np.ones((n_y, 1)))
    designs = aflv.feedback_designs(axis, spec.pid_pole_hz, T_u, n_y)
    if spec.feedback == "singlerate_tustin":
        c = designs["tustin"]
        return AxisFeedback(c.A, c.B, c.C, c.D, np.ones((n_y, 1)))
    multirate = designs["multirate"]
    c = multirate.controller
    return AxisFeedback(c.A, c.B, c.C, c.D, multirate.lifted.hold_pattern[:, 0, :])


def _preview(spec: AttitudeSpec, config: PlantConfig, axis: AttitudeAxis, output: str, input_name: str,
             surface: SurfaceShape | None, T_u: float) -> AxisPreview:
    """000 Sec. 4.5: VSPTC on ``P`` with the Tustin target filter ``R[z]`` at T_r, ``G_d`` at T_u."""
    from stage_cell.core import aflv
    from stage_cell.core.feedforward import MultirateVSPTC, SisoPath

    num, den = axis.plant_transfer_function
    feedforward = MultirateVSPTC(SisoPath(output, input_name, num, den), (), T_u, 3, "tustin", 0.0)
    if feedforward.frame_ticks != spec.frame_ticks:
        raise ValueError(f"the VSPTC of {output} needs frames of {feedforward.frame_ticks} T_u (its plant order); "
                         f"T_r_s is {spec.frame_ticks} T_u")
    path = config.nominal.transfer_functions.get((output, spec.thrust_input))
    if path is None:
        raise ValueError(f"the plant has no G_d from {spec.thrust_input} to {output}: name the scan thrust "
                         f"with thrust_input")
    try:
        thrust = aflv.thrust_preview_model(path, T_u)
    except ValueError as exc:
        raise ValueError(f"{output}: {exc}") from None
    return AxisPreview(output, feedforward, thrust, surface)


KIND = BlockKind(
    name="attitude_controller", spec_type=AttitudeSpec, role="controller", period_key="T_y_s", parse=_parse,
    build=build, node_module="stage_cell.nodes.feedback", node_name="attitude_controller",
    port=channels.PORT_INPUT, ports=lambda spec, graph: controller_ports(spec, graph, "preview"),
    recorded_ports=(channels.PORT_FEEDBACK_LOG,),
    node_parameters=feedback_node_parameters,  # the same controller loop (stage_cell.nodes.feedback)
)
