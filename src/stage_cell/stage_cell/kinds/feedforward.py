"""Block kind ``feedforward``: lifted feedforward frames from reference frames (000 Ch. 2, 002).

YAML (graph form, under ``blocks.<name>``)::

    kind: feedforward
    plant: step
    T_r_s: 4/6000             # its frames: the period of the trajectory it reads
    reference: step_trajectory # the trajectory block it consumes, or a synchronizer (000 Ch. 3, Ver. 4)
    method: multirate_vsptc    # see METHODS
    virtual_position: exact    # multirate_vsptc only: exact or tustin (000 Sec. 2.4.3)
    axis: x_m                  # SISO methods: the path axis/input they invert (default: the only one)
    input: f_x_N

Methods: ``none``, ``conventional`` (000 Sec. 2.8: rigid-body acceleration and velocity
feedforward, ``h2``/``h1`` optional), ``singlerate_vsptc`` and ``multirate_vsptc`` (000
Sec. 2.4), ``singlerate_ptc`` (000 Sec. 6.3.2, eq. (6.5)-(6.7): the single-rate inverse of a path of
relative degree one, ``T_r = T_u``, exact at every sample; refused with the reason for a path whose sampled zero
would ring, eq. (6.8)), ``multirate_pwm_ptc`` (000 Sec. 5.4: the multirate PTC on the PWM-hold model of an
inverter-fed plant whose inputs are switching times, eq. (5.3)-(5.8)), ``current_reference_ptc`` (000 Sec.
5.4.2's "Conventional 1" and, with ``current_loop_hz``, "Conventional 2": the multirate PTC on the ZOH model from
the current reference, eq. (5.5)-(5.6), whose output ``i_ref`` the cascade's current loop takes), ``mimo_ptc``
(002 Sec. 2.2: generalized controllability ``indices``),
``independent_siso_ptc`` and ``precompensated_ptc`` (002 Sec. 4.2's comparisons). A SISO method
inverts the plant's path, or with ``model: diagonal`` its decoupled model (000 eq. (9.1): x of the
Nano-stage II without the pitching); ``mimo_ptc`` may name a decoupled part of the plant with
``inputs`` and ``axes`` (the Nano-stage II's (x, theta_y) with indices (2, 2)). On a plant instance
with ``coordinates`` every method works in the controllers' axes (000 eq. (9.2)-(9.3)). The block
produces ``u_o`` for every input of its plant and the nominal signals (``y_o``, ``omega_o``, ...)
that feedback blocks compare with the measurement. ``design_model: {parameters: [J_kg_m2], factor: 1.5}`` makes
the block design on the plant file's nominal parameters with those scaled (000 Sec. 6.4.4: the feedforward's
parameters varied, the plant and the feedback kept).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from stage_cell import channels
from stage_cell.blocks.feedforward import FeedforwardBlock, RestOffset
from stage_cell.config import ConfigError, Section
from stage_cell.core import feedforward as ffm
from stage_cell.core.lifting import LiftingError
from stage_cell.core.lti import StateSpace
from stage_cell.core.models import PlantModel
from stage_cell.kinds.base import BlockKind, BlockSpec, Graph, NodeOptions, ParseContext, Port, Ports, kind_of, role_of

METHODS = (
    "none", "conventional", "singlerate_vsptc", "singlerate_ptc", "multirate_vsptc", "multirate_pwm_ptc",
    "current_reference_ptc", "mimo_ptc", "independent_siso_ptc", "precompensated_ptc",
)
#: Methods that invert one path ``axis / input``
SISO_METHODS = ("none", "conventional", "singlerate_vsptc", "singlerate_ptc", "multirate_vsptc", "multirate_pwm_ptc")


@dataclass(frozen=True)
class FeedforwardSpec(BlockSpec):
    """A feedforward block; ``period_ticks`` is n_r, the frame of the trajectory ``reference``."""

    reference: str
    method: str
    virtual_position: str = "exact"
    indices: tuple[int, ...] = ()
    h2: float | None = None
    h1: float | None = None
    file: str = ""
    key: str = ""
    #: SISO methods on a plant with several inputs or tracked outputs: the path they invert
    axis: str = ""
    input: str = ""
    #: mimo_ptc on a decoupled part of the plant: its inputs and tracked axes (default: all)
    inputs: tuple[str, ...] = ()
    axes: tuple[str, ...] = ()
    #: SISO methods: invert the plant's path (``plant``) or its decoupled model (``diagonal``, 000 eq. (9.1))
    model: str = "plant"
    #: the vibration suppression filter on u_o (000 Sec. 5.5): its Tustin prewarp frequency [Hz] (None: none)
    vsf_prewarp_hz: float | None = None
    #: current_reference_ptc: the first-order current loop it models [Hz] (None: ideal, "Conventional 1")
    current_loop_hz: float | None = None
    #: ``design_model``: the plant file's nominal parameters the block designs on scaled, ``(names, factor)``
    #: (000 Sec. 6.4.4: the feedforward's parameters varied with the feedback fixed); None: the plant's model
    design_scale: tuple[tuple[str, ...], float] | None = None


def parse_method(
    section: Section, name: str, plant: str, period_ticks: int, reference: str, key: str | None = None
) -> FeedforwardSpec:
    """The method keys of ``section`` (shared by the graph and the short form)."""
    method = section.string("method", choices=METHODS)
    virtual_position = "exact"
    indices: tuple[int, ...] = ()
    h2 = h1 = None
    mimo_inputs: tuple[str, ...] = ()
    mimo_axes: tuple[str, ...] = ()
    if method == "multirate_vsptc":
        virtual_position = section.string("virtual_position", "exact", choices=("exact", "tustin"))
    if method == "mimo_ptc":
        raw = section.raw("indices")
        if not (isinstance(raw, list) and raw and all(isinstance(v, int) and not isinstance(v, bool)
                                                      and v >= 0 for v in raw)):
            raise section.error("indices", f"expected a list of non-negative integers (sigma_1, ...), got {raw!r}")
        indices = tuple(raw)
        mimo_inputs = tuple(section.strings("inputs", []))
        mimo_axes = tuple(section.strings("axes", []))
    if method == "conventional":
        h2 = section.number("h2", None) if section.has("h2") else None
        h1 = section.number("h1", None) if section.has("h1") else None
    axis = input_name = ""
    model = "plant"
    vsf_prewarp_hz = None
    current_loop_hz = None
    if method == "current_reference_ptc":
        current_loop_hz = section.number("current_loop_hz", positive=True) if section.has("current_loop_hz") else None
    if method in (*SISO_METHODS, "current_reference_ptc"):
        axis, input_name = section.string("axis", ""), section.string("input", "")
        model = section.string("model", "plant", choices=("plant", "diagonal"))
        vsf = section.section("vibration_suppression_filter", required=False)
        if vsf.data:
            vsf_prewarp_hz = vsf.number("prewarp_hz", positive=True)
        vsf.done()
    design = section.section("design_model", required=False)
    design_scale = None
    if design.data:
        names = tuple(design.strings("parameters"))
        if not names or len(set(names)) != len(names):
            raise design.error("parameters", f"expected distinct parameter names of the plant file, got {list(names)}")
        design_scale = (names, design.number("factor", positive=True))
    design.done()
    return FeedforwardSpec(
        name=name, kind="feedforward", plant=plant, period_ticks=period_ticks, reference=reference, method=method,
        virtual_position=virtual_position, indices=indices, h2=h2, h1=h1, file=str(section.file),
        key=key if key is not None else section.path, axis=axis, input=input_name, inputs=mimo_inputs,
        axes=mimo_axes, model=model, vsf_prewarp_hz=vsf_prewarp_hz, current_loop_hz=current_loop_hz,
        design_scale=design_scale,
    )


def _parse(section: Section, name: str, plant: str, period_ticks: int, context: ParseContext) -> FeedforwardSpec:
    reference = section.string("reference")
    spec = parse_method(section, name, plant, period_ticks, reference)
    section.done()
    return spec


def _siso_path(spec: FeedforwardSpec, inputs: Sequence[str], axes: Sequence[str]) -> tuple[str, str]:
    """The ``(axis, input)`` a SISO method inverts: the given ones, else the only axis and input.

    On a plant with more inputs (the AF/LV scan stage, 000 Ch. 4: the scan axis beside the
    leveling inputs) the other inputs are driven by other blocks; the method gives ``u_o`` of its own.
    """
    if spec.axis and spec.axis not in axes:
        raise ConfigError(spec.file, f"{spec.key}.axis", f"{spec.axis!r} is not an axis of {spec.reference}: "
                                                         f"{list(axes)}")
    if spec.input and spec.input not in inputs:
        raise ConfigError(spec.file, f"{spec.key}.input", f"{spec.input!r} is not an input of the plant: "
                                                          f"{list(inputs)}")
    if not spec.axis and len(axes) != 1 or not spec.input and len(inputs) != 1:
        raise ValueError(f"{spec.method} is a SISO method; the plant has inputs {list(inputs)} and the reference "
                         f"axes {list(axes)}: name the path with axis: and input:")
    return spec.axis or axes[0], spec.input or inputs[0]


def _path(model: PlantModel, output: str, input_name: str, which: str = "plant") -> ffm.SisoPath:
    paths = model.diagonal_models if which == "diagonal" else model.transfer_functions
    try:
        num, den = paths[(output, input_name)]
    except KeyError:
        what = "decoupled (diagonal) model" if which == "diagonal" else "transfer function"
        raise ValueError(f"the plant model has no {what} {output}/{input_name}") from None
    return ffm.SisoPath(output, input_name, num, den)


def build(spec: FeedforwardSpec, scenario: Graph) -> FeedforwardBlock:
    """The feedforward block of ``spec`` on its plant's nominal model (000 Ch. 2, 002 Sec. 2)."""
    try:
        return _build(spec, scenario)
    except (LiftingError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(spec.file, spec.key, str(exc)) from None


def _check_streamed(streamed: bool, method: str) -> None:
    if streamed and method not in ("multirate_vsptc", "multirate_pwm_ptc"):
        raise ValueError(f"a synchronizer gives target states at frame boundaries: use multirate_vsptc (PTC), "
                         f"not {method}")


def _build(spec: FeedforwardSpec, scenario: Graph) -> FeedforwardBlock:
    instance = scenario.plants[spec.plant]
    trajectory = scenario.blocks[spec.reference]  # a trajectory or a synchronizer: axes, max_order
    streamed = trajectory.kind == "synchronizer"
    nominal = _design_model(spec, instance)
    system = nominal.system
    T_u = float(scenario.tick_s)
    n_r = spec.period_ticks
    degree = trajectory.max_order
    velocity = instance.config.velocity_outputs if instance.coordinates is None else {}
    axes = trajectory.axes
    method = spec.method
    _check_streamed(streamed, method)
    if method in SISO_METHODS:
        axis, input_name = _siso_path(spec, system.input_names, axes)
        tracked = _path(nominal, axis, input_name, spec.model)
        vel = velocity.get(axis)
        extras = [_path(nominal, vel, input_name, spec.model)] if vel else []
        extras += [_path(nominal, name, input_name)
                   for name in dict.fromkeys(_wanted(scenario, spec)) if name not in (axis, vel)]
        if method in ("none", "conventional"):
            if method == "none":
                h2, h1 = 0.0, 0.0
            else:
                h2_default, h1_default = ffm.rigid_body_gains(tracked)
                h2 = spec.h2 if spec.h2 is not None else h2_default
                h1 = spec.h1 if spec.h1 is not None else h1_default
            gains = {vel: ffm.low_frequency_velocity_gain(tracked, extras[0])} if vel else {}
            ff = ffm.ConventionalFeedforward(axis, input_name, h2, h1, gains, n_r)
        elif method == "singlerate_vsptc":
            ff = ffm.SinglerateVSPTC(tracked, system, [axis, *([vel] if vel else [])], T_u, n_r)
        elif method == "singlerate_ptc":
            ff = ffm.SinglerateInverse(tracked, extras, T_u, n_r)
        else:
            # the method sees the motion relative to the start (RestOffset): it starts at rest at 0
            hold = "pwm" if method == "multirate_pwm_ptc" else "zoh"
            ff = ffm.MultirateVSPTC(tracked, extras, T_u, degree, spec.virtual_position, 0.0, hold=hold)
            if streamed and ff.generator.filter_order:
                raise ValueError("a synchronizer gives the reference at frame boundaries only, but the plant's "
                                 "zeros make the PTC read it between them (000 eq. (2.16))")
    elif method == "current_reference_ptc":
        ff = _current_reference_ptc(spec, instance.config, T_u, degree, _wanted(scenario, spec))
    elif method == "mimo_ptc":
        if not instance.config.state_references:
            raise ValueError(f"mimo_ptc needs state_references in the plant file {instance.config.file}")
        ff = _mimo_ptc(spec, system, instance.config.state_references, axes, T_u)
    else:
        ff = _diagonal_ptc(method, nominal, instance.config.model, T_u, degree)
    if spec.vsf_prewarp_hz is not None:
        ff = _with_vsf(ff, nominal, spec.vsf_prewarp_hz, T_u)
    if ff.frame_ticks != n_r:
        raise ValueError(
            f"{method} needs frames of {ff.frame_ticks} T_u (T_r = {ff.frame_ticks * T_u:.6g} s), "
            f"but the block has T_r = {n_r} T_u; set its T_r_s accordingly"
        )
    starts = scenario.start_values(spec.reference)
    return FeedforwardBlock(ff, n_r, rest_offset(instance, starts, ff.input_names, ff.nominal_names))


def _design_model(spec: FeedforwardSpec, instance: object) -> PlantModel:
    """The model the block designs on: the plant's (or the controllers' axes of it, 000 eq. (9.2)-(9.3)), or with
    ``design_model`` the plant's built on its nominal parameters with some scaled (000 Sec. 6.4.4, Fig. 6.7: each
    parameter the feedforward is designed on from -50 % to +50 %, the plant and the feedback unchanged)."""
    import dataclasses

    from stage_cell.core.models import MODEL_BUILDERS

    if spec.design_scale is None:
        return instance.design
    config = instance.config
    names, factor = spec.design_scale
    key = f"{spec.key}.design_model.parameters"
    if instance.coordinates is not None:
        raise ConfigError(spec.file, key, "design_model scales the plant's own model; this plant is controlled in "
                                          "the axes of its coordinates file")
    unknown = [n for n in names if n not in config.nominal_parameters]
    if unknown:
        raise ConfigError(spec.file, key, f"{unknown} are not parameters of {config.name}: "
                                          f"{sorted(config.nominal_parameters)}")
    parameters = {n: v * factor if n in names else v for n, v in config.nominal_parameters.items()}
    try:
        model = MODEL_BUILDERS[config.model](**parameters)
    except ValueError as exc:
        raise ConfigError(spec.file, f"{spec.key}.design_model", str(exc)) from None
    return dataclasses.replace(model, tracked_outputs=config.nominal.tracked_outputs)


def _wanted(scenario: Graph, spec: FeedforwardSpec) -> list[str]:
    """Nominal signals the feedback blocks reading ``spec`` ask for (src_simo: the carriage X_1, 000 Sec. 8.4.2;
    the position-current cascade: the currents). The blocks' own fields, not the schedule: the wiring is
    checked after the designs are built."""
    return [name for block in scenario.blocks.values()
            if role_of(block) == "controller" and getattr(block, "feedforward", "") == spec.name
            for name in block.nominal_outputs]


def _diagonal_ptc(method: str, nominal: PlantModel, model: str, T_u: float, degree: int) -> object:
    """002 Sec. 4.2's comparisons on the plant's diagonal SISO models: independent, or with the precompensator."""
    paths = [ffm.SisoPath(out, inp, num, den) for (out, inp), (num, den) in nominal.diagonal_models.items()]
    if not paths:
        raise ValueError(f"{method} needs the plant's diagonal SISO models; {model} has none")
    system = nominal.system
    if method == "independent_siso_ptc":
        return ffm.IndependentSisoPTC(paths, T_u, degree, system.input_names)
    K = ffm.decoupling_precompensator(nominal.transfer_functions, [p.output for p in paths],
                                      [p.input for p in paths], paths)
    return ffm.PrecompensatedPTC(paths, K, T_u, degree, system.input_names)


def _current_reference_ptc(spec: FeedforwardSpec, plant: object, T_u: float, degree: int,
                           wanted: Sequence[str] = ()) -> ffm.InputAsNominal:
    """000 Sec. 5.4.2: the multirate PTC on ``y / i_ref = K_t / (M s^2 + B s)`` (eq. (5.5), the current loop ideal)
    or that times ``1 / (tau s + 1)`` (eq. (5.6), ``tau = 1 / (2 pi current_loop_hz)``), ZOH at T_u; its ``i_ref``
    is handed on as the nominal current ``i_q`` (:class:`~stage_cell.core.feedforward.InputAsNominal`), and the
    other currents its controllers ask for (``i_d``) are 0.

    The text prints eq. (5.5)-(5.6) without ``K_t`` (a current reference in force units); with the plant's
    current input the thrust constant belongs there."""
    p = plant.nominal_parameters
    if any(key not in p for key in ("M_kg", "B_N_s_per_m", "K_t_N_per_A")):
        raise ValueError(f"current_reference_ptc needs an inverter-fed stage (M, B, K_t); {plant.name} is a "
                         f"{plant.model}")
    axis = spec.axis or plant.nominal.tracked_outputs[0]
    path = ffm.current_reference_path(p, axis, spec.current_loop_hz)
    ptc = ffm.MultirateVSPTC(path, [], T_u, degree, spec.virtual_position, 0.0)
    zeros = [name for name in dict.fromkeys(wanted) if name not in (axis, "i_q")]
    return ffm.InputAsNominal(ptc, "i_ref", "i_q", zeros)


def _with_vsf(ff: object, model: PlantModel, prewarp_hz: float, T_u: float) -> ffm.SeriesFilteredFeedforward:
    """``ff`` with ``VSF[z] = G_vib^-1`` in series on its ``u_o`` (000 eq. (5.13), Fig. 5.11), Tustin prewarped."""
    from stage_cell.core.vibration_filter import SecondOrderPair, vibration_suppression_filter

    if model.resonance is None:
        raise ValueError("vibration_suppression_filter: the plant model has no resonance factor (G_vib) to cancel")
    if len(ff.input_names) != 1:
        raise ValueError("vibration_suppression_filter: a SISO feedforward only")
    pair = SecondOrderPair(*(tuple(float(c) for c in part) for part in model.resonance))
    # the resonance is on the tracked output: its nominal stays, the others answer the filtered input filtered
    others = [name for name in ff.nominal_names if name != ff.axis]
    return ffm.SeriesFilteredFeedforward(ff, ff.input_names[0], vibration_suppression_filter(pair, T_u, prewarp_hz),
                                         others)


def _mimo_ptc(spec: FeedforwardSpec, system: StateSpace, references: Sequence[tuple[str, int]],
              axes: Sequence[str], T_u: float) -> ffm.MimoPTC:
    """002's MIMO PTC on the plant, or on the part of it that ``inputs`` and ``axes`` name.

    The part must be decoupled from the rest (its states driven by no other state), so the other
    inputs may do what they like: the Nano-stage II's (x, theta_y) with indices (2, 2) beside z, theta_x.
    """
    if not spec.inputs and not spec.axes:
        return ffm.MimoPTC(system, list(spec.indices), T_u, references, list(axes))
    tracked = list(spec.axes or axes)
    for key, names, known in (("inputs", spec.inputs, system.input_names), ("axes", tracked, axes)):
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ConfigError(spec.file, f"{spec.key}.{key}", f"{unknown} are not among {list(known)}")
    states = [i for i, (axis, _order) in enumerate(references) if axis in tracked]
    others = [i for i in range(system.n_states) if i not in states]
    if np.any(system.A[np.ix_(states, others)]):
        raise ConfigError(spec.file, f"{spec.key}.axes", f"the states of {tracked} are driven by other states: "
                                                         "mimo_ptc needs a decoupled part of the plant")
    inputs = [system.input_names.index(n) for n in (spec.inputs or system.input_names)]
    rows = [system.output_index(a) for a in tracked]
    part = StateSpace(system.A[np.ix_(states, states)], system.B[np.ix_(states, inputs)],
                      system.C[np.ix_(rows, states)], system.D[np.ix_(rows, inputs)], system.dt,
                      tuple(system.input_names[i] for i in inputs), tuple(tracked),
                      tuple(system.state_names[i] for i in states))
    return ffm.MimoPTC(part, list(spec.indices), T_u, [references[i] for i in states], tracked)


def rest_offset(instance, starts: Mapping[str, float], input_names: Sequence[str],  # noqa: ANN001
                nominal_names: Sequence[str]) -> RestOffset:
    """The rest point the block's reference starts from, in the method's inputs and nominal signals."""
    system = instance.design.system
    x0 = np.asarray(instance.rest_state if instance.rest_state else np.zeros(system.n_states))
    u0 = instance.design_rest_input if instance.rest_input else (0.0,) * system.n_inputs
    return RestOffset(
        {axis: float(value) for axis, value in starts.items()},
        # an input that is not the plant's (a current reference, 000 Sec. 5.4.2) is 0 at rest
        tuple(float(u0[system.input_names.index(name)]) if name in system.input_names else 0.0
              for name in input_names),
        tuple(float(system.C[system.output_index(name)] @ x0) for name in nominal_names),
    )


def node_parameters(spec: FeedforwardSpec, scenario: Graph, options: NodeOptions) -> dict:
    readers = scenario.schedule.subscribers(scenario.block_topic(spec.name))
    return {"timeout_s": options.timeout_s, "feedforward_subscribers": readers}


def ports(spec: FeedforwardSpec, graph: Graph) -> Ports:
    """In: its ``reference``, a trajectory's chunks (read ahead) or a synchronizer's stream (feedthrough:
    each frame is computed when the stream's sample for its end arrives, 000 Ch. 3 Ver. 4). Out: its
    stream of ``u_o`` and nominal signals, every T_u sample (the layout comes from the design)."""
    source = graph.blocks[spec.reference]
    kind = kind_of(source.kind)
    streamed = kind.role == "stream"
    reference = Port(channels.PORT_REFERENCE, source.period_ticks if streamed else 1, source=spec.reference,
                     source_port=kind.port, feedthrough=streamed, key="reference")
    return Ports((reference,), (Port(channels.PORT_FEEDFORWARD, 1),))


KIND = BlockKind(
    name="feedforward", spec_type=FeedforwardSpec, role="preview", period_key="T_r_s", parse=_parse, build=build,
    node_module="stage_cell.nodes.ptc_feedforward", node_name="ptc_feedforward", port=channels.PORT_FEEDFORWARD,
    ports=ports, recorded_ports=(channels.PORT_FEEDFORWARD,), node_parameters=node_parameters,
)
