"""Block kind ``feedback``: a servo at T_y that drives some inputs of a plant (000 Fig. 2.1).

YAML (graph form, under ``blocks.<name>``)::

    kind: feedback
    plant: xthy
    T_y_s: 0.0008               # its period: a whole multiple of T_u
    feedforward: xthy_ff        # the feedforward block whose u_o and nominal signals it reads
    drives: [tau_y]             # the plant inputs it drives (default: all of them)
    feedforward_lead_s: 0.0     # apply u_o this much early: the plant's known input dead time
    reference: sync             # a synchronizer whose stream replaces the nominal output (000 Ch. 3)
    controller: pid             # the control law, see LAWS; its keys follow
    output: theta_y
    bandwidth_hz: 40.0
    mass_kg: 0.1

The short form's ``feedback`` section is the same with the law under ``kind``. Laws:
``none`` (feedforward only), ``pppi`` (000 Sec. 2.5.1: P + LPF position loop around a PI + lead
velocity loop), ``pid`` (pole placement on a mass, 000 eq. (8.3)-(8.4); ``mass_kg`` and ``viscosity`` default to the
rigid-body model of the plant's nominal transfer function), ``i_pd`` (000 Sec. 9.4.1: the same
pole placement on a mass on a spring, ``1 / (M s^2 + C s + K)`` from the transfer function), ``observer_regulator``
(000 Sec. 2.9, eq. (2.22)-(2.24)), ``pid_notch`` and ``src_simo`` (000 Sec. 8.4: self resonance cancellation),
``position_current`` (000 Fig. 5.6: a PID position loop around the pole-zero-cancelling PI current loop of an
inverter-fed plant, both on the errors against the nominal outputs; without ``position_bandwidth_hz`` the current
loop alone, for the d axis), ``pmsm_cascade`` (000 Fig. 6.5: the speed PI of eq. (6.10) or (6.18)-(6.19)
around the current PI of eq. (6.2) with the back-EMF decoupling of Sec. 6.3.1, the speed measured or from the
encoder's two-sample difference of Sec. 6.4.3, a computation delay of 0 or 1 sample; without
``speed_bandwidth_hz`` the current loop alone, Sec. 6.3).
Options: ``disturbance_observer`` (000 Sec. 2.5.5, eq. (2.18)-(2.20)), ``series_filter`` (003
eq. (1): a peak filter after the controller), ``velocity_observer`` (000 Ch. 7: minimum-order,
full-order or LSSCO velocity estimate in the loop). Every law is SISO: it drives one input.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from stage_cell import channels
from stage_cell.blocks.feedback import FeedbackBlock
from stage_cell.blocks.servo import FeedbackLoop, ServoBlock, VelocityEstimate
from stage_cell.config import ConfigError, Section, ticks_of
from stage_cell.core import feedback as fb
from stage_cell.core.discretize import zoh
from stage_cell.kinds.base import BlockKind, BlockSpec, Graph, NodeOptions, ParseContext, controller_ports

if TYPE_CHECKING:
    from stage_cell.core.lti import StateSpace
    from stage_cell.plants import PlantConfig, PlantInstance

LAWS = ("none", "pppi", "pid", "i_pd", "observer_regulator", "pid_notch", "src_simo", "position_current",
        "pmsm_cascade")


@dataclass(frozen=True)
class PPPISpec:
    """000 Sec. 2.5.1: ``kp_pos`` (velocity command per position error), position LPF, PI + lead."""

    output: str
    velocity_output: str
    kp_pos: float
    kv: float
    lpf_hz: float
    integral_hz: float
    lead_zero_hz: float
    lead_pole_hz: float


@dataclass(frozen=True)
class PIDSpec:
    """PID by pole placement on ``mass_kg`` (kg, or kg m^2 for a rotation) with ``viscosity``."""

    output: str
    bandwidth_hz: float
    mass_kg: float
    viscosity: float


@dataclass(frozen=True)
class IPDSpec:
    """000 Sec. 9.4.1: I-PD by pole placement on ``1 / (M s^2 + C s + K)`` (eq. (9.4)-(9.6)).

    In the two-degree-of-freedom structure (000 Fig. 2.1) the reference response is the
    feedforward's and the loop sees only ``e = y_o - y``; I-PD and PID then differ in nothing but
    the reference path, so the three terms act on ``e`` and the loop is the I-PD's. With the table
    axes held at 0 (000 Sec. 9.5) ``y_o = 0`` and it is the I-PD itself.
    """

    output: str
    bandwidth_hz: float
    mass_kg: float
    viscosity: float
    stiffness: float


@dataclass(frozen=True)
class ObserverRegulatorSpec:
    """000 Sec. 2.9, eq. (2.22)-(2.24): state feedback with an observer on the discretized plant."""

    output: str
    observer_pole_hz: float
    regulator_pole_hz: float


@dataclass(frozen=True)
class NotchSpec:
    """000 eq. (8.5)-(8.6); ``frequency_hz`` None: the plant's primary resonance."""

    frequency_hz: float | None
    zeta: float
    depth: float


@dataclass(frozen=True)
class PIDNotchSpec:
    """000 Sec. 8.4.1: PID by pole placement times a notch."""

    output: str
    bandwidth_hz: float
    mass_kg: float
    viscosity: float
    notch: NotchSpec


@dataclass(frozen=True)
class SRCSimoSpec:
    """000 Sec. 8.4.2, eq. (8.19)-(8.24): PID-type controllers on table and carriage."""

    output: str
    bandwidth_hz: float
    auxiliary_output: str
    hpf_hz: float | None


@dataclass(frozen=True)
class DisturbanceObserverSpec:
    measured_output: str
    pole_hz: float


@dataclass(frozen=True)
class PeakFilterSpec:
    """003 eq. (1), Fig. 4: ``C F`` with the peak filter F at ``frequency_hz``."""

    frequency_hz: float
    rho: float
    eta: float


@dataclass(frozen=True)
class VelocityObserverSpec:
    """000 Ch. 7: an observer's velocity estimate replaces the measured velocity in the loops."""

    kind: str
    measured_output: str
    velocity_output: str
    N: int
    poles_hz: tuple[float, ...]
    compensate_disturbance: bool


@dataclass(frozen=True)
class PositionCurrentSpec:
    """000 Fig. 5.6: ``dT = C_PI[z] ((i_o + C_2[z] (y_o - y)) - i)``; ``C_2`` a PID by pole placement at
    ``position_bandwidth_hz`` on ``y / i = K_t / (M s^2 + B s)`` (000 Sec. 5.4.5: 100 Hz), ``C_PI`` the
    pole-zero-cancelling PI at ``current_bandwidth_hz`` (Sec. 5.3.2: 1 kHz; designed on the sampled winding,
    :func:`stage_cell.core.feedback.current_pi`). Without a position bandwidth the
    current loop alone on ``current_output`` (``output`` is then that current)."""

    output: str
    current_output: str
    position_bandwidth_hz: float | None
    current_bandwidth_hz: float


@dataclass(frozen=True)
class PmsmCascadeSpec:
    """000 Fig. 6.5 on the PMSM drive (:func:`stage_cell.core.pmsm.cascade_controller`; parameters from the plant
    file). ``output`` is the speed with a speed loop, else the current; ``encoder_output`` "" : the speed is
    measured (``speed_output``), else it is the encoder's two-sample difference (Sec. 6.4.3)."""

    output: str
    current_output: str
    speed_output: str
    current_bandwidth_hz: float
    speed_bandwidth_hz: float | None
    speed_pi: str
    damping: float
    decoupling: bool
    encoder_output: str
    computation_delay_samples: int


Law = (PPPISpec | PIDSpec | IPDSpec | ObserverRegulatorSpec | PIDNotchSpec | SRCSimoSpec | PositionCurrentSpec
       | PmsmCascadeSpec | None)


@dataclass(frozen=True)
class FeedbackSpec(BlockSpec):
    """A feedback block; ``period_ticks`` is n_y (T_y = n_y T_u)."""

    feedforward: str  # "" : no feedforward (u_o = 0; the reference stream is the target)
    drives: tuple[str, ...]
    law: str
    controller: Law
    disturbance_observer: DisturbanceObserverSpec | None = None
    series_filter: PeakFilterSpec | None = None
    velocity_observer: VelocityObserverSpec | None = None
    file: str = ""
    key: str = ""
    #: ticks by which u_o is applied early (the plant's known input dead time, 000 Sec. 3.6)
    feedforward_lead_ticks: int = 0
    #: a synchronizer block whose same-tick stream is the target of the controlled output (000 Fig. 3.1(a), (c))
    reference: str = ""

    @property
    def nominal_outputs(self) -> tuple[str, ...]:
        """Nominal signals the law needs from the feedforward beyond the tracked output and its velocity."""
        if isinstance(self.controller, PositionCurrentSpec):
            return (self.controller.current_output,)
        if isinstance(self.controller, PmsmCascadeSpec):
            c = self.controller
            return tuple(dict.fromkeys(name for name, used in ((c.current_output, True), (c.speed_output, bool(
                c.decoupling or c.speed_bandwidth_hz))) if used and name != c.output))
        return (self.controller.auxiliary_output,) if isinstance(self.controller, SRCSimoSpec) else ()

    @property
    def reads(self) -> tuple[str, ...]:
        """The plant outputs the block reads from the measurement."""
        names: list[str] = []
        c = self.controller
        if c is not None:
            names.append(c.output)
            if isinstance(c, PPPISpec):
                names.append(c.velocity_output)
            if isinstance(c, SRCSimoSpec):
                names.append(c.auxiliary_output)
            if isinstance(c, PositionCurrentSpec):
                names.append(c.current_output)
            if isinstance(c, PmsmCascadeSpec):
                names.append(c.current_output)
                if c.encoder_output:
                    names.append(c.encoder_output)
                elif c.decoupling or c.speed_bandwidth_hz:
                    names.append(c.speed_output)
        if self.disturbance_observer is not None:
            names.append(self.disturbance_observer.measured_output)
        if self.velocity_observer is not None:
            names.append(self.velocity_observer.measured_output)
        return tuple(dict.fromkeys(names))


def parse_law(
    section: Section, law_key: str, name: str, plant_instance: PlantInstance, period_ticks: int, feedforward: str,
    drives: tuple[str, ...] | None,
) -> FeedbackSpec:
    """The law and options of ``section`` (shared by the graph and the short form)."""
    plant = plant_instance.config
    outputs = plant.nominal.system.output_names
    inputs = plant.nominal.system.input_names
    law = section.string(law_key, "none", choices=LAWS)
    if drives is None:
        drives = inputs
    controller: Law = None
    if law != "none":
        controller = _law(law, section, plant, outputs, inputs, drives)
        if len(drives) != 1:
            raise section.error(law_key, f"the {law} law is SISO: it drives one input, but the block drives "
                                         f"{list(drives)}; name one with drives: [...]")
    dob = section.section("disturbance_observer", required=False)
    disturbance_observer = None
    if dob.data:
        if period_ticks != 1:
            raise ConfigError(dob.file, dob.path, "the disturbance observer runs at T_u and needs T_y = T_u")
        disturbance_observer = DisturbanceObserverSpec(dob.string("measured_output", choices=outputs),
                                                       dob.number("pole_hz", positive=True))
        dob.done()
    series = section.section("series_filter", required=False)
    series_filter = None
    if series.data:
        series.string("kind", choices=("peak",))
        series_filter = PeakFilterSpec(series.number("frequency_hz", positive=True),
                                       series.number("rho", minimum=0.0), series.number("eta", minimum=0.0))
        series.done()
    observer = section.section("velocity_observer", required=False)
    velocity_observer = _velocity_observer_spec(observer, plant, period_ticks) if observer.data else None
    return FeedbackSpec(
        name=name, kind="feedback", plant=plant_instance.name, period_ticks=period_ticks, feedforward=feedforward,
        drives=tuple(drives), law=law, controller=controller, disturbance_observer=disturbance_observer,
        series_filter=series_filter, velocity_observer=velocity_observer, file=str(section.file), key=section.path,
    )


def _law(law: str, section: Section, plant: PlantConfig, outputs: tuple[str, ...], inputs: tuple[str, ...],
         drives: tuple[str, ...]) -> Law:
    """The typed spec of the law ``law`` from its keys in ``section``."""
    output = section.string("output", plant.nominal.tracked_outputs[0], choices=outputs)
    if law == "pppi":
        return PPPISpec(
            output, section.string("velocity_output", plant.velocity_outputs.get(output, ""), choices=outputs),
            section.number("kp_pos", positive=True), section.number("kv", positive=True),
            *(section.number(key, minimum=0.0) for key in ("lpf_hz", "integral_hz", "lead_zero_hz",
                                                            "lead_pole_hz")),
        )
    elif law == "pid":
        mass, viscosity = _rigid_body(plant, output, drives[0] if len(drives) == 1 else inputs[0])
        return PIDSpec(output, section.number("bandwidth_hz", positive=True),
                       section.number("mass_kg", ... if mass is None else mass, positive=True),
                       section.number("viscosity", viscosity, minimum=0.0))
    elif law == "i_pd":
        mass, viscosity, stiffness = _second_order(plant, output, drives[0] if len(drives) == 1 else inputs[0])
        return IPDSpec(output, section.number("bandwidth_hz", positive=True),
                       section.number("mass_kg", ... if mass is None else mass, positive=True),
                       section.number("viscosity", viscosity, minimum=0.0),
                       section.number("stiffness", stiffness))
    elif law == "observer_regulator":
        return ObserverRegulatorSpec(output, section.number("observer_pole_hz", positive=True),
                                     section.number("regulator_pole_hz", positive=True))
    elif law == "position_current":
        current = section.string("current_output", choices=outputs)
        position = section.number("position_bandwidth_hz", positive=True) if section.has(
            "position_bandwidth_hz") else None
        return PositionCurrentSpec(output if position is not None else current, current, position,
                                   section.number("current_bandwidth_hz", positive=True))
    elif law == "pmsm_cascade":
        return _pmsm_cascade_spec(section, plant, outputs)
    elif law == "pid_notch":
        bandwidth = section.number("bandwidth_hz", positive=True)
        mass, viscosity = section.number("mass_kg", positive=True), section.number("viscosity", 0.0, minimum=0.0)
        notch = section.section("notch")
        spec = PIDNotchSpec(output, bandwidth, mass, viscosity, NotchSpec(
            notch.number("frequency_hz", positive=True) if notch.has("frequency_hz") else None,
            notch.number("zeta", positive=True), notch.number("depth", minimum=0.0),
        ))
        notch.done()
        return spec
    else:
        bandwidth = section.number("bandwidth_hz", positive=True)
        auxiliary = section.string("auxiliary_output", choices=outputs)
        hpf = section.raw("hpf_hz", None)
        return SRCSimoSpec(output, bandwidth, auxiliary,
                           None if hpf is None else section.number("hpf_hz", positive=True))


def _pmsm_cascade_spec(section: Section, plant: PlantConfig, outputs: tuple[str, ...]) -> PmsmCascadeSpec:
    """``pmsm_cascade``'s keys (000 Fig. 6.5); the signal names default to the ``pmsm_drive`` model's."""
    from stage_cell.core import pmsm

    if plant.model != "pmsm_drive":
        raise section.error("controller", f"pmsm_cascade needs a pmsm_drive plant (its parameters are the drive's, "
                                          f"000 Table 6.1); {plant.name} is a {plant.model}")
    current = section.string("current_output", pmsm.CURRENT, choices=outputs)
    speed = section.string("speed_output", pmsm.SPEED, choices=outputs)
    speed_hz = section.number("speed_bandwidth_hz", positive=True) if section.has("speed_bandwidth_hz") else None
    measurement = section.string("speed_measurement", "speed", choices=("speed", "encoder"))
    encoder = section.string("encoder_output", pmsm.ANGLE, choices=outputs) if measurement == "encoder" else ""
    if not encoder and section.has("encoder_output"):
        raise section.error("encoder_output", "the encoder's angle is read with speed_measurement: encoder")
    spec = PmsmCascadeSpec(
        speed if speed_hz is not None else current, current, speed, section.number("current_bandwidth_hz",
                                                                                   positive=True),
        speed_hz, section.string("speed_pi", "cancelling", choices=pmsm.SPEED_PIS),
        section.number("damping", 1.0, positive=True), section.boolean("decoupling", True), encoder,
        section.integer("computation_delay_samples", 0, minimum=0),
    )
    if spec.computation_delay_samples > 1:
        raise section.error("computation_delay_samples", f"0 or 1 sample, got {spec.computation_delay_samples}")
    if speed_hz is None:
        for key in ("speed_pi", "damping"):
            if section.has(key):
                raise section.error(key, "a speed PI needs speed_bandwidth_hz (without it: the current loop alone)")
    return spec


def _rigid_body(plant: PlantConfig, output: str, input_name: str) -> tuple[float | None, float]:
    """The default ``(mass, viscosity)`` of a PID: the rigid-body model of ``output / input`` (``b0/(s^2 + a1 s)``)."""
    from stage_cell.core.feedforward import SisoPath, rigid_body_gains

    path = plant.nominal.transfer_functions.get((output, input_name))
    if path is None:
        return None, 0.0
    try:
        mass, viscosity = rigid_body_gains(SisoPath(output, input_name, *path))
    except (IndexError, ZeroDivisionError):
        return None, 0.0
    return (float(mass), float(viscosity)) if mass > 0 and viscosity >= 0 else (None, 0.0)


def _second_order(plant: PlantConfig, output: str, input_name: str) -> tuple[float | None, float, float]:
    """The default ``(mass, viscosity, stiffness)`` of an I-PD: ``output / input = b0 / (a2 s^2 + a1 s + a0)``."""
    path = plant.nominal.transfer_functions.get((output, input_name))
    if path is None:
        return None, 0.0, 0.0
    num, den = (np.trim_zeros(np.asarray(c, dtype=float), "f") for c in path)
    if num.size != 1 or den.size != 3 or num[0] == 0.0:
        return None, 0.0, 0.0
    mass, viscosity, stiffness = den / num[0]
    return (float(mass), float(viscosity), float(stiffness)) if mass > 0 and viscosity >= 0 else (None, 0.0, 0.0)


def _velocity_observer_spec(section: Section, plant: PlantConfig, period_ticks: int) -> VelocityObserverSpec:
    """``velocity_observer``: ``{kind, measured_output, N, poles_hz, compensate_disturbance}``."""
    from stage_cell.core.observers import OBSERVER_KINDS

    if period_ticks != 1:
        raise ConfigError(section.file, section.path, "the velocity observer runs at T_u and needs T_y = T_u")
    outputs = plant.nominal.system.output_names
    kind = section.string("kind", choices=OBSERVER_KINDS)
    measured = section.string("measured_output", plant.nominal.tracked_outputs[0], choices=outputs)
    velocity = plant.velocity_outputs.get(measured)
    if velocity is None:
        raise section.error("measured_output", f"the plant file names no velocity output for {measured!r}")
    spec = VelocityObserverSpec(
        kind, measured, velocity,
        section.integer("N", 4 if kind == "lssco" else 1, minimum=2 if kind == "lssco" else 1),
        tuple(section.numbers("poles_hz")), section.boolean("compensate_disturbance", False),
    )
    section.done()
    return spec


def _parse(section: Section, name: str, plant: str, period_ticks: int, context: ParseContext) -> FeedbackSpec:
    instance = context.plants[plant]
    inputs = instance.config.nominal.system.input_names
    feedforward = section.string("feedforward", "")
    reference = section.string("reference", "")
    if not feedforward and not reference:
        raise section.error("feedforward", "a feedback block reads a feedforward block, a synchronizer reference "
                                           "or both; name one")
    lead = (ticks_of(section, "feedforward_lead_s", section.exact("feedforward_lead_s"), context.tick_s,
                     "the feedforward lead") if section.has("feedforward_lead_s") and
            section.number("feedforward_lead_s", minimum=0.0) > 0 else 0)
    drives = tuple(section.strings("drives", list(inputs)))
    for item in drives:
        if item not in inputs:
            raise section.error("drives", f"{item!r} is not an input of {instance.config.name}: {list(inputs)}")
    if len(set(drives)) != len(drives) or not drives:
        raise section.error("drives", f"expected distinct inputs of {instance.config.name}, got {list(drives)}")
    spec = parse_law(section, "controller", name, instance, period_ticks, feedforward, drives)
    section.done()
    return dataclasses.replace(spec, feedforward_lead_ticks=lead, reference=reference)


# --------------------------------------------------------------------------------------------
# building


def build(
    spec: FeedbackSpec, scenario: Graph, feedforward_channels: tuple[str, ...] | None = None,
) -> FeedbackBlock:
    """The block of ``spec``; ``feedforward_channels`` is the layout of the stream it reads.

    Without it, the feedforward block is built to learn its channel names (the offline
    engine); a node is given the layout by the launcher instead.
    """
    if scenario.plants[spec.plant].coordinates is not None:
        raise ConfigError(spec.file, spec.key, f"plant {spec.plant} is controlled in its axes (its coordinates "
                                               "transform): use a coordinate_servo block, which maps them onto the "
                                               "actuators")
    if feedforward_channels is None:
        feedforward_channels = scenario.feedforward_channels(spec.feedforward) if spec.feedforward else ()
    u_o_list, nominal_names = channels.feedforward_signals(feedforward_channels)
    u_o_names = list(u_o_list)
    target_columns: tuple[int, ...] = ()
    if spec.reference:
        # the synchronizer's stream (position of the slave's output) replaces that nominal signal
        targets = scenario.blocks[spec.reference].axes
        nominal_names = nominal_names or tuple(targets)
        missing = [t for t in targets if t not in nominal_names]
        if missing:
            raise ConfigError(spec.file, spec.key, f"the feedforward has no nominal signal {missing} for the "
                                                   f"reference {spec.reference}; it has {list(nominal_names)}")
        target_columns = tuple(nominal_names.index(t) for t in targets)
    try:
        servo = build_servo(spec, scenario, nominal_names)
    except ValueError as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(spec.file, spec.key, str(exc)) from None
    inputs = scenario.plants[spec.plant].config.nominal.system.input_names
    return FeedbackBlock(
        servo, spec.period_ticks, tuple(inputs.index(u) for u in spec.drives),
        tuple(u_o_names.index(u) if u in u_o_names else -1 for u in spec.drives) if feedforward_channels else (),
        len(u_o_names),
        len(feedforward_channels), spec.feedforward_lead_ticks, target_columns, len(nominal_names),
        bool(spec.reference) and scenario.blocks[spec.reference].method == "measured_deviation",
    )


def build_servo(spec: FeedbackSpec, scenario: Graph, nominal_names: tuple[str, ...],
                instance: PlantInstance | None = None) -> ServoBlock:
    """The servo of ``spec`` at its T_y: loops on ``nominal - measured`` (000 Fig. 2.1 / 2.12).

    ``instance``: the plant as the servo sees it (default: the scenario's instance; a coordinate
    servo passes its plant in axis coordinates).
    """
    instance = instance or scenario.plants[spec.plant]
    plant = instance.config
    system = plant.nominal.system
    outputs = system.output_names
    T_y = float(scenario.tick_s) * spec.period_ticks
    c = spec.controller
    loops = []
    if c is not None:
        controller, measured, nominal = _loop_of(c, plant, nominal_names, T_y)
        if spec.series_filter is not None:
            from stage_cell.core.lti import series
            from stage_cell.core.peak_filter import peak_filter_discrete

            sf = spec.series_filter
            controller = series(controller, peak_filter_discrete(sf.frequency_hz, sf.rho, sf.eta, T_y))
        loops.append(FeedbackLoop(controller, tuple(measured), tuple(nominal), 0))
    observer = None
    observer_index = 0
    observer_initial = None
    if spec.disturbance_observer is not None:
        if system.n_inputs != 1:
            raise ValueError(f"the disturbance observer needs a single-input plant; {plant.name} has "
                             f"{list(system.input_names)}")
        dob = spec.disturbance_observer
        observer = fb.disturbance_observer(zoh(system, T_y), dob.measured_output, dob.pole_hz)
        observer_index = outputs.index(dob.measured_output)
        observer_initial = (*(instance.rest_state or (0.0,) * system.n_states), 0.0)  # at rest, d = 0
    estimate = _velocity_estimate(spec.velocity_observer, instance) if spec.velocity_observer else None
    return ServoBlock(len(spec.drives), spec.period_ticks, loops, observer, observer_index, 0, estimate,
                      observer_initial)


def _loop_of(c: Law, plant: PlantConfig, nominal_names: tuple[str, ...],
             T_y: float) -> tuple[StateSpace, list[int], list[int]]:
    """The law's discrete controller and the (measured, nominal) indices of its errors."""
    assert c is not None
    system = plant.nominal.system
    outputs = system.output_names
    out = c.output
    if out not in nominal_names:
        raise ValueError(f"the feedforward provides no nominal signal for {out}; it has {list(nominal_names)}")
    measured, nominal = [outputs.index(out)], [nominal_names.index(out)]
    if isinstance(c, PPPISpec):
        if c.velocity_output not in nominal_names:
            raise ValueError(
                f"the feedforward provides no nominal velocity {c.velocity_output}; it has {list(nominal_names)}"
            )
        measured.append(outputs.index(c.velocity_output))
        nominal.append(nominal_names.index(c.velocity_output))
        controller = fb.pppi_controller(c.kp_pos, c.lpf_hz, c.kv, c.integral_hz, c.lead_zero_hz, c.lead_pole_hz,
                                        T_y)
    elif isinstance(c, PIDSpec):
        controller = fb.pid_controller(*fb.pid_pole_placement(c.mass_kg, c.viscosity, c.bandwidth_hz), T_y)
    elif isinstance(c, IPDSpec):
        gains = fb.pid_pole_placement(c.mass_kg, c.viscosity, c.bandwidth_hz, None, c.stiffness)
        controller = fb.pid_controller(*gains, T_y)
    elif isinstance(c, PositionCurrentSpec):
        controller = _position_current(c, plant, T_y)
        if c.position_bandwidth_hz is not None:
            if c.current_output not in nominal_names:
                raise ValueError(f"the feedforward provides no nominal current {c.current_output}; it has "
                                 f"{list(nominal_names)}")
            measured.append(outputs.index(c.current_output))
            nominal.append(nominal_names.index(c.current_output))
    elif isinstance(c, PmsmCascadeSpec):
        controller, measured, nominal = _pmsm_cascade(c, plant, nominal_names, T_y)
    elif isinstance(c, PIDNotchSpec | SRCSimoSpec):
        controller, extra_measured, extra_nominal = _src_controller(c, plant, nominal_names, T_y)
        measured += extra_measured
        nominal += extra_nominal
    else:
        if system.n_inputs != 1:
            raise ValueError(f"observer_regulator needs a single-input plant; {plant.name} has "
                             f"{list(system.input_names)}")
        controller = fb.observer_regulator(zoh(system, T_y), out, c.observer_pole_hz, c.regulator_pole_hz)
    return controller, measured, nominal


def _position_current(c: PositionCurrentSpec, plant: PlantConfig, T_y: float) -> StateSpace:
    """000 Fig. 5.6's cascade on an inverter-fed plant (``nano_stage_pwm``): its parameters from the plant file."""
    p = plant.nominal_parameters
    needed = ("L_H", "R_ohm", "M_kg", "B_N_s_per_m", "K_t_N_per_A", "V_dc_V", "carrier_period_s")
    if any(key not in p for key in needed):
        raise ValueError(f"position_current needs an inverter-fed plant ({', '.join(needed)}); {plant.name} is a "
                         f"{plant.model}")
    inner = fb.current_pi(p["L_H"], p["R_ohm"], c.current_bandwidth_hz, p["V_dc_V"] / p["carrier_period_s"], T_y)
    if c.position_bandwidth_hz is None:
        return inner
    # the position loop sees the stage from the current (the current loop taken as ideal): K_t / (M s^2 + B s)
    gains = fb.pid_pole_placement(p["M_kg"] / p["K_t_N_per_A"], p["B_N_s_per_m"] / p["K_t_N_per_A"],
                                  c.position_bandwidth_hz)
    return fb.cascade(fb.pid_controller(*gains, T_y), inner)


def _pmsm_cascade(c: PmsmCascadeSpec, plant: PlantConfig, nominal_names: tuple[str, ...],
                  T_y: float) -> tuple[StateSpace, list[int], list[int]]:
    """000 Fig. 6.5's cascade on a ``pmsm_drive`` plant, and the (measured, nominal) indices of its inputs; a
    nominal signal the stream lacks (a feedback-only loop's current) is 0 (:data:`~stage_cell.blocks.servo.ABSENT`)."""
    from stage_cell.blocks.servo import ABSENT
    from stage_cell.core import pmsm

    p = plant.nominal_parameters  # a pmsm_drive's (checked where the law is read)
    names = ("L_H", "R_ohm", "J_kg_m2", "B_N_m_s_per_rad", "K_t_N_m_per_A", "K_e_V_s_per_rad")
    controller = pmsm.cascade_controller(
        pmsm.PmsmParameters(*(p[key] for key in names)), c.current_bandwidth_hz, T_y, c.speed_bandwidth_hz,
        c.speed_pi, c.damping, c.decoupling, bool(c.encoder_output), c.computation_delay_samples)
    outputs = plant.nominal.system.output_names

    def nominal(name: str) -> int:
        return nominal_names.index(name) if name in nominal_names else ABSENT

    sides = {"current_error": (nominal(c.current_output), outputs.index(c.current_output)),
             "speed_error": (nominal(c.speed_output), outputs.index(c.speed_output)),
             "nominal_speed": (nominal(c.speed_output), ABSENT),
             "angle_error": (ABSENT, outputs.index(c.encoder_output) if c.encoder_output else ABSENT)}
    pairs = [sides[name] for name in controller.input_names]
    if any(i == ABSENT and k == ABSENT for i, k in pairs):
        raise ValueError(f"the encoder speed needs a nominal speed {c.speed_output}; the feedforward gives "
                         f"{list(nominal_names)}")
    return controller, [k for _, k in pairs], [i for i, _ in pairs]


def _velocity_estimate(spec: VelocityObserverSpec, instance: PlantInstance) -> VelocityEstimate:
    """The observer of ``spec`` on the nominal model plus a step disturbance (000 eq. (7.9), (7.21)).

    It knows the truth model's input dead time; the plant block has no output dead time.
    """
    from stage_cell.core import observers as obs

    system = instance.config.nominal.system
    outputs = system.output_names
    c = system.C[outputs.index(spec.measured_output)]
    c_v = system.C[outputs.index(spec.velocity_output)]
    units = np.flatnonzero(c_v)
    if system.n_inputs != 1 or units.size != 1 or c_v[units[0]] != 1.0:
        raise ValueError(f"the velocity observer needs a SISO plant whose {spec.velocity_output} is a state")
    model = obs.augmented_plant(
        system.A, system.B[:, 0], c, [[0.0]], [1.0], float(instance.tick_s), (*system.state_names, "d")
    )
    estimator = obs.observer_estimator(
        model, spec.kind, list(spec.poles_hz), spec.N, 0, instance.truth.input_delay_ticks
    )
    x0 = np.asarray(instance.rest_state) if instance.rest_state else np.zeros(system.n_states)
    u0 = instance.rest_input[0] if instance.rest_input else 0.0
    return VelocityEstimate(
        estimator, outputs.index(spec.measured_output), outputs.index(spec.velocity_output),
        int(units[0]), 0, spec.compensate_disturbance, float(c @ x0), float(u0),
    )


def _src_controller(
    c: PIDNotchSpec | SRCSimoSpec, plant: PlantConfig, nominal_names: tuple[str, ...], period_s: float,
) -> tuple[object, list[int], list[int]]:
    """The discrete SRC controller and the extra (measured, nominal) indices of its inputs."""
    from stage_cell.core import src

    if isinstance(c, PIDNotchSpec):
        frequency = c.notch.frequency_hz or src.primary_resonance_hz(plant.nominal.system)
        design = src.siso_design(c.mass_kg, c.viscosity, c.bandwidth_hz, frequency, c.notch.zeta, c.notch.depth)
        return design.discrete(period_s), [], []
    if plant.model != "two_inertia_stage":
        raise ValueError(f"src_simo needs the two_inertia_stage model (000 eq. (8.22)); {plant.name} is {plant.model}")
    design = src.nano_stage_simo_design(plant.nominal_parameters, c.bandwidth_hz, c.hpf_hz)
    aux = c.auxiliary_output
    # The carriage follows its own nominal signal when the feedforward provides it (VSPTC);
    # otherwise (feedback only) the reference of the table, which it equals at rest.
    nominal_aux = nominal_names.index(aux) if aux in nominal_names else nominal_names.index(c.output)
    return design.discrete(period_s), [plant.nominal.system.output_names.index(aux)], [nominal_aux]


def node_parameters(spec: FeedbackSpec, scenario: Graph, options: NodeOptions) -> dict:
    """The node gets its feedforward stream's channel layout, so it builds no feedforward design.

    Any controller-role spec with a ``feedforward`` (an attitude controller's preview too).
    """
    log_topic = scenario.block_topic(spec.name, channels.PORT_FEEDBACK_LOG)
    return {"timeout_s": options.timeout_s, "log_subscribers": scenario.schedule.subscribers(log_topic),
            "feedforward_channels": list(scenario.feedforward_channels(spec.feedforward)) if spec.feedforward
            else [""]}


KIND = BlockKind(
    name="feedback", spec_type=FeedbackSpec, role="controller", period_key="T_y_s", parse=_parse, build=build,
    node_module="stage_cell.nodes.feedback", node_name="feedback", port=channels.PORT_INPUT,
    ports=controller_ports, recorded_ports=(channels.PORT_FEEDBACK_LOG,), node_parameters=node_parameters,
)
