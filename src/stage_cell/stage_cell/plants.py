"""Plant files: the physical parameters, the design (nominal) model and the truth model.

``config/plants/*.yaml`` (DESIGN.md "Configuration"): :func:`load_plant` reads one,
builds its nominal and truth models with the builder its ``model`` names
(:data:`stage_cell.core.models.MODEL_BUILDERS`), and rejects unknown keys and
parameters naming the file and key. :func:`truth_model` turns the truth section
into what the simulator integrates, at a given T_u.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from stage_cell.blocks.plant import (
    CoulombFriction,
    Inverter,
    PeriodicDisturbance,
    PositionRipple,
    StepDisturbance,
    TruthModel,
)
from stage_cell.config import ConfigError, Section, load_yaml, resolve
from stage_cell.core.aflv import Asperity, SurfaceShape
from stage_cell.core.models import MODEL_BUILDERS, PlantModel


@dataclass(frozen=True)
class StepDisturbanceSpec:
    """``truth.input_disturbances[i]``: a step of ``value`` on ``input`` from ``time_s`` on (000 Sec. 2.5.5)."""

    input: str
    time_s: float
    value: float
    key: str


@dataclass(frozen=True)
class PeriodicDisturbanceSpec:
    """``truth.periodic_input_disturbances[i]``: ``amplitude sin(2 pi f t + phase)`` on ``input`` (003 Sec. 4.2)."""

    input: str
    frequency_hz: float
    amplitude: float
    phase_deg: float
    key: str


@dataclass(frozen=True)
class FrictionSpec:
    """``truth.coulomb_friction[i]``: ``-value tanh(v / smoothing_velocity)`` on ``input`` (000 Sec. 3.7).

    ``value`` is in the input's unit (N m for a torque input), ``v`` the output ``velocity_output``.
    """

    input: str
    velocity_output: str
    value: float
    smoothing_velocity: float
    key: str


@dataclass(frozen=True)
class PositionRippleSpec:
    """``truth.position_periodic_input_disturbances[i]``: ``amplitude sin(2 pi p / wavelength + phase)`` on
    ``input``, ``p`` the output ``position_output`` (000 Sec. 9.5: a linear motor's force ripple, periodic in
    its position). ``amplitude`` is in the input's unit."""

    input: str
    position_output: str
    wavelength_m: float
    amplitude: float
    phase_deg: float
    key: str


@dataclass(frozen=True)
class TruthSpec:
    """The plant file's ``truth`` section, checked; :func:`truth_model` turns it into ticks of a given T_u."""

    file: str
    input_dead_time_s: Fraction | None = None
    disturbances: tuple[StepDisturbanceSpec, ...] = ()
    periodic: tuple[PeriodicDisturbanceSpec, ...] = ()
    quantization: dict[str, float] = field(default_factory=dict)
    noise: dict[str, float] = field(default_factory=dict)
    noise_seed: int = 0
    friction: tuple[FrictionSpec, ...] = ()
    ripple: tuple[PositionRippleSpec, ...] = ()
    #: ``truth.inverter``: (hold, electrical angle [deg]) of an inverter-fed plant (000 Ch. 5), None: none
    inverter: tuple[str, float] | None = None
    #: ``truth.inverter_dead_time_s`` (000 Sec. 5.7; also a scenario's truth addition), None: none
    inverter_dead_time_s: float | None = None

    def with_additions(self, additions: TruthSpec) -> TruthSpec:
        """This truth model with a scenario's additions: more disturbances and friction, other sensors."""
        return dataclasses.replace(
            self, disturbances=self.disturbances + additions.disturbances, periodic=self.periodic + additions.periodic,
            friction=self.friction + additions.friction, ripple=self.ripple + additions.ripple,
            inverter_dead_time_s=(additions.inverter_dead_time_s if additions.inverter_dead_time_s is not None
                                  else self.inverter_dead_time_s),
            quantization={**self.quantization, **additions.quantization},
            noise={**self.noise, **additions.noise},
            noise_seed=additions.noise_seed if additions.noise else self.noise_seed,
        )


@dataclass
class PlantConfig:
    name: str
    file: str
    model: str
    nominal_parameters: dict[str, float]
    nominal: PlantModel
    truth: PlantModel
    truth_spec: TruthSpec
    velocity_outputs: dict[str, str]
    state_references: list[tuple[str, int]]
    travel_limits: dict[str, tuple[float, float]]
    motion_limits: dict[str, dict[str, float]] = field(default_factory=dict)
    #: largest |u| each actuator can give, in the unit its input name carries (``f_x_N``: N)
    actuator_limits: dict[str, float] = field(default_factory=dict)
    #: where the stage rests at power-up, per tracked output: the default start of every trajectory
    initial_position: dict[str, float] = field(default_factory=dict)
    #: the stage surface the image sensor sees, per output (000 Sec. 4.3, 4.7): in the truth model
    #: with its asperity; its waves are the surface map an AF/LV preview knows
    surface: tuple[SurfaceShape, ...] = ()
    #: the parameters the truth model was built from (the nominal ones with the truth's overrides)
    truth_parameters: dict[str, float] = field(default_factory=dict)


def load_plant(name_or_path: str) -> PlantConfig:
    """A plant file (``config/plants/<name>.yaml``), checked.

    A file with ``base: <plant>`` is that plant with the sections it gives in place of the base's, section by
    section (e.g. the same stage and another ``truth``); its name is its own, its errors name it.
    """
    path = resolve("plants", name_or_path)
    root = _with_base(load_yaml(path))
    description = root.raw("description", "")  # noqa: F841 - documentation only
    model = root.string("model", choices=tuple(MODEL_BUILDERS))
    builder = MODEL_BUILDERS[model]
    nominal_section = root.section("nominal")
    nominal_parameters = {key: nominal_section.number(key) for key in nominal_section.keys()}
    nominal = _build_model(builder, nominal_parameters, nominal_section)
    truth = root.section("truth", required=False)
    truth_params = dict(nominal_parameters)
    overrides = truth.section("parameters", required=False)
    # the nominal model's parameters, and the builder's own options that only a truth model sets (a
    # modelling error such as xthy_stage's g12_error)
    options = [name for name, p in inspect.signature(builder).parameters.items()
               if p.default is not inspect.Parameter.empty and name not in nominal_parameters]
    for key in overrides.keys():
        if key not in nominal_parameters and key not in options:
            raise overrides.error(key, f"unknown parameter; the nominal model has {sorted(nominal_parameters)}"
                                       + (f", and {builder.__name__} takes {options}" if options else ""))
        truth_params[key] = overrides.number(key)
    overrides.done()
    truth_model = _build_model(builder, truth_params, overrides)
    truth_spec = _truth_spec(truth, root.file, nominal.system.input_names, nominal.system.output_names)
    truth.done()
    if root.has("tracked_outputs"):
        # the outputs the cell's trajectories plan, when not the builder's (000 Sec. 6.3: the drive's current)
        tracked = tuple(root.strings("tracked_outputs"))
        unknown = [name for name in tracked if name not in nominal.system.output_names]
        if unknown or not tracked or len(set(tracked)) != len(tracked):
            raise root.error("tracked_outputs", f"expected distinct outputs of {model} "
                                                f"{list(nominal.system.output_names)}, got {list(tracked)}")
        nominal = dataclasses.replace(nominal, tracked_outputs=tracked)
        truth_model = dataclasses.replace(truth_model, tracked_outputs=tracked)
    velocity = root.section("velocity_outputs", required=False)
    velocity_outputs = {key: velocity.string(key) for key in velocity.keys()}
    velocity.done()
    for out, vel in velocity_outputs.items():
        for name in (out, vel):
            if name not in nominal.system.output_names:
                raise velocity.error(
                    out, f"{name!r} is not an output of {model}: {list(nominal.system.output_names)}"
                )
    refs = root.raw("state_references", [])
    state_references: list[tuple[str, int]] = []
    for i, item in enumerate(refs):
        if not (isinstance(item, list) and len(item) == 2 and isinstance(item[0], str) and isinstance(item[1], int)):
            raise ConfigError(root.file, f"state_references[{i}]", f"expected [axis, derivative order], got {item!r}")
        state_references.append((item[0], item[1]))
    travel_limits, motion_limits, actuator_limits = _limits(root, nominal, model)
    position = root.section("initial_position", required=False)
    initial_position = {}
    for key in _named(position, nominal.tracked_outputs, f"a tracked output of {model}"):
        initial_position[key] = position.number(key)
    position.done()
    surface = _surface_shapes(root.section("surface_shape", required=False), nominal.system.output_names)
    root.done()
    return PlantConfig(
        name=path.stem, file=root.file, model=model, nominal_parameters=nominal_parameters, nominal=nominal,
        truth=truth_model, truth_spec=truth_spec, velocity_outputs=velocity_outputs,
        state_references=state_references, travel_limits=travel_limits, motion_limits=motion_limits,
        actuator_limits=actuator_limits, initial_position=initial_position, surface=surface,
        truth_parameters=truth_params,
    )


def _with_base(root: Section) -> Section:
    """``root`` with the sections of the plant its ``base`` names where it gives none (one level)."""
    if not root.has("base"):
        return root
    base_name = root.string("base")
    if base_name == Path(root.file).stem:
        raise root.error("base", "a plant cannot be its own base")
    base = load_yaml(resolve("plants", base_name))
    if base.has("base"):
        raise root.error("base", f"{base_name!r} has a base of its own; one level only")
    merged = Section({**base.data, **{k: v for k, v in root.data.items() if k != "base"}}, root.file)
    return merged


def load_coordinates(name_or_path: str, plant: PlantConfig) -> PlantModel:
    """The design model of ``plant`` in the axes of a coordinates file (``config/coordinates/<name>.yaml``).

    The file names a controller-side transform (:data:`TRANSFORMS`) and its lever arms; the model's
    system is the nominal plant seen through it (:func:`~stage_cell.core.transforms.coordinate_system`),
    its transfer functions and diagonal models are the plant model's generalized paths, which are
    the same when the lever arms are the stage's (a test checks they are for the Nano-stage II).
    """
    from stage_cell.core import transforms

    path = resolve("coordinates", name_or_path)
    root = load_yaml(path)
    root.raw("description", "")
    name = root.string("transform", choices=tuple(TRANSFORMS))
    section = root.section("parameters")
    builder = getattr(transforms, TRANSFORMS[name])
    values = {key: section.numbers(key) if isinstance(section.raw(key), list) else section.number(key)
              for key in section.keys()}
    try:
        transform = builder(**values)
        system = transforms.coordinate_system(plant.nominal.system, transform)
    except (TypeError, ValueError) as exc:
        raise ConfigError(root.file, "parameters", str(exc)) from None
    section.done()
    root.done()
    nominal = plant.nominal
    missing = [o for o in transform.output_names if o not in nominal.tracked_outputs]
    if missing:
        raise ConfigError(root.file, "transform", f"axes {missing} are not tracked outputs of {plant.name}: "
                                                  f"{list(nominal.tracked_outputs)}")
    return PlantModel(system, dict(nominal.transfer_functions), tuple(transform.output_names),
                      dict(nominal.diagonal_models), transform)


#: coordinate transforms a coordinates file may name: ``transform`` -> builder in :mod:`stage_cell.core.transforms`
TRANSFORMS = {"nano_stage2": "nano_stage2_transform"}


def _surface_shapes(section: Section, outputs: tuple[str, ...]) -> tuple[SurfaceShape, ...]:
    """``surface_shape``: ``position_output`` and, per output, ``waves`` and an optional ``asperity``."""
    if not section.data:
        return ()
    position = section.string("position_output", choices=outputs)
    shapes = []
    for key in section.keys():
        if key == "position_output":
            continue
        if key not in outputs:
            raise section.error(key, f"{key!r} is not an output: {list(outputs)}")
        item = section.section(key)
        waves = []
        for wave in _listed(item, "waves"):
            waves.append((wave.number("wavelength_m", positive=True), wave.number("amplitude"),
                          math.radians(wave.number("phase_deg", 0.0))))
            wave.done()
        bump = item.section("asperity", required=False)
        asperity = None
        if bump.data:
            asperity = Asperity(bump.number("first_m"), bump.number("period_m", positive=True),
                                bump.number("width_m", positive=True), bump.number("amplitude"))
            bump.done()
        item.done()
        shapes.append(SurfaceShape(key, position, tuple(waves), asperity))
    section.done()
    return tuple(shapes)


def _named(section: Section, names: tuple[str, ...], what: str) -> list[str]:
    """The keys of ``section``, each one of ``names`` (else a ConfigError naming the key)."""
    for key in section.keys():
        if key not in names:
            raise section.error(key, f"{key!r} is not {what}: {list(names)}")
    return section.keys()


def _limits(
    root: Section, nominal: PlantModel, model: str
) -> tuple[dict[str, tuple[float, float]], dict[str, dict[str, float]], dict[str, float]]:
    """``travel_limits`` (per output), ``motion_limits`` (per output) and ``actuator_limits`` (per input)."""
    limits_section = root.section("travel_limits", required=False)
    travel_limits = {}
    for key in limits_section.keys():
        pair = limits_section.numbers(key)
        if len(pair) != 2 or not pair[0] < pair[1]:
            raise limits_section.error(key, f"expected [lower, upper] with lower < upper, got {pair}")
        travel_limits[key] = (pair[0], pair[1])
    limits_section.done()
    motion_section = root.section("motion_limits", required=False)
    motion_limits = {}
    for key in _named(motion_section, nominal.system.output_names, f"an output of {model}"):
        axis_section = motion_section.section(key)
        motion_limits[key] = {
            name: axis_section.number(name, positive=True)
            for name in ("velocity", "acceleration") if axis_section.has(name)
        }
        axis_section.done()
    motion_section.done()
    actuator_section = root.section("actuator_limits", required=False)
    actuator_limits = {}
    for key in _named(actuator_section, nominal.system.input_names, f"an input of {model}"):
        actuator_limits[key] = actuator_section.number(key, positive=True)
    actuator_section.done()
    return travel_limits, motion_limits, actuator_limits


def _build_model(builder: Callable[..., PlantModel], parameters: dict[str, float], section: Section) -> PlantModel:
    signature = inspect.signature(builder)
    open_ended = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in signature.parameters.values())
    for key in parameters:
        if key not in signature.parameters and not open_ended:
            raise section.error(key, f"unknown parameter of {builder.__name__}; expected {list(signature.parameters)}")
    required = [
        p.name for p in signature.parameters.values()
        if p.default is inspect.Parameter.empty and p.kind is not inspect.Parameter.VAR_KEYWORD
    ]
    missing = [name for name in required if name not in parameters]
    if missing:
        raise ConfigError(section.file, section.path, f"missing parameters {missing} of {builder.__name__}")
    try:
        return builder(**parameters)
    except ValueError as exc:  # a builder that takes per-axis keywords checks them itself
        raise ConfigError(section.file, section.path, str(exc)) from None


def _listed(section: Section, name: str) -> list[Section]:
    items = section.raw(name, [])
    if not isinstance(items, list):
        raise section.error(name, f"expected a list, got {items!r}")
    return [Section(item, section.file, section.key(f"{name}[{i}]")) for i, item in enumerate(items)]


def truth_additions(section: Section, plant: PlantConfig) -> TruthSpec:
    """A scenario's ``plants.<name>.truth_additions``: the keys of a plant file's truth section but the dead time.

    Disturbances and friction are conditions of a run, not of the stage, so a scenario adds them
    to the plant file's truth model (000 Sec. 3.6: a 0.01 N m step on the master during the move).
    """
    for key in ("input_dead_time_s", "parameters", "inverter"):
        if section.has(key):
            raise section.error(key, "the dead time, the parameters and the inverter are the plant's: set them in "
                                     f"its plant file {plant.file}")
    system = plant.nominal.system
    spec = _truth_spec(section, section.file, system.input_names, system.output_names)
    section.done()
    return spec


def _truth_spec(truth: Section, file: str, inputs: tuple[str, ...], outputs: tuple[str, ...]) -> TruthSpec:
    """The ``truth`` section checked at once (unknown keys, inputs and outputs named with their key)."""
    dead = truth.number("input_dead_time_s", 0.0, minimum=0.0)
    disturbances = []
    for item in _listed(truth, "input_disturbances"):
        disturbances.append(StepDisturbanceSpec(
            item.string("input", inputs[0], choices=inputs), item.number("time_s", 0.0, minimum=0.0),
            item.number("value"), item.path,
        ))
        item.done()
    periodic = []
    for item in _listed(truth, "periodic_input_disturbances"):
        periodic.append(PeriodicDisturbanceSpec(
            item.string("input", inputs[0], choices=inputs), item.number("frequency_hz", positive=True),
            item.number("amplitude_N"), item.number("phase_deg", 0.0), item.path,
        ))
        item.done()
    friction = []
    for item in _listed(truth, "coulomb_friction"):
        friction.append(FrictionSpec(
            item.string("input", inputs[0], choices=inputs), item.string("velocity_output", choices=outputs),
            item.number("value", minimum=0.0), item.number("smoothing_velocity", positive=True), item.path,
        ))
        item.done()
    ripple = []
    for item in _listed(truth, "position_periodic_input_disturbances"):
        ripple.append(PositionRippleSpec(
            item.string("input", inputs[0], choices=inputs), item.string("position_output", choices=outputs),
            item.number("wavelength_m", positive=True), item.number("amplitude_N"), item.number("phase_deg", 0.0),
            item.path,
        ))
        item.done()
    inverter = None
    section = truth.section("inverter", required=False)
    if section.data:
        inverter = (section.string("hold", choices=("pwm", "svm")), section.number("electrical_angle_deg", 0.0))
    section.done()
    dead_time = truth.number("inverter_dead_time_s", minimum=0.0) if truth.has("inverter_dead_time_s") else None
    quantization = truth.number_map("output_quantization", {})
    noise = truth.number_map("output_noise_std", {})
    for key in (*quantization, *noise):
        if key not in outputs:
            raise ConfigError(file, "truth", f"output {key!r} does not exist; outputs are {list(outputs)}")
    return TruthSpec(
        file=file, input_dead_time_s=None if dead == 0.0 else truth.exact("input_dead_time_s"),
        disturbances=tuple(disturbances), periodic=tuple(periodic), quantization=quantization, noise=noise,
        noise_seed=truth.integer("noise_seed", 0), friction=tuple(friction), ripple=tuple(ripple), inverter=inverter,
        inverter_dead_time_s=dead_time,
    )


def truth_model(plant: PlantConfig, tick_s: Fraction, initial_state: tuple[float, ...] = (),
                additions: TruthSpec | None = None) -> TruthModel:
    """The truth section of ``plant`` at T_u = ``tick_s`` (dead time, disturbances, friction, quantization, noise).

    ``additions``: a scenario's :func:`truth_additions`, merged into the plant file's section.
    """
    spec = plant.truth_spec if additions is None else plant.truth_spec.with_additions(additions)
    file, T_u = spec.file, float(tick_s)
    delay = 0
    if spec.input_dead_time_s is not None:
        ratio = spec.input_dead_time_s / tick_s
        if ratio.denominator != 1 and abs(float(ratio) - round(ratio)) > 1e-9:
            raise ConfigError(
                file, "truth.input_dead_time_s",
                f"{float(spec.input_dead_time_s)} s is not a multiple of T_u = {T_u} s",
            )
        delay = round(ratio)
    inputs = plant.truth.system.input_names

    def index(item: StepDisturbanceSpec | PeriodicDisturbanceSpec | PositionRippleSpec) -> int:
        if item.input not in inputs:  # a plant_channel kept other inputs only
            raise ConfigError(file, f"{item.key}.input", f"{item.input!r} is not an input here: {list(inputs)}")
        return inputs.index(item.input)

    disturbances = []
    for item in spec.disturbances:
        tick = round(item.time_s / T_u)
        if abs(item.time_s / T_u - tick) > 1e-6:
            raise ConfigError(file, f"{item.key}.time_s", f"{item.time_s} s is not a multiple of T_u = {T_u} s")
        disturbances.append(StepDisturbance(tick, index(item), item.value))
    periodic = []
    for item in spec.periodic:
        # 003 Sec. 4.2: the repetitive scanning disturbance, amplitude_N sin(2 pi f t + phase), held over T_u.
        if item.frequency_hz * T_u >= 0.5:
            raise ConfigError(file, f"{item.key}.frequency_hz",
                              f"{item.frequency_hz} Hz is not below the Nyquist frequency of T_u")
        periodic.append(PeriodicDisturbance(
            index(item), item.amplitude, 2 * math.pi * item.frequency_hz * T_u, math.radians(item.phase_deg),
        ))
    outputs = plant.truth.system.output_names
    friction = tuple(
        CoulombFriction(inputs.index(item.input), tuple(float(c) for c in
                                                         plant.truth.system.C[outputs.index(item.velocity_output)]),
                        item.value, item.smoothing_velocity)
        for item in spec.friction
    )
    ripple = tuple(
        PositionRipple(index(item), tuple(float(c) for c in plant.truth.system.C[outputs.index(item.position_output)]),
                       item.amplitude, 2 * math.pi / item.wavelength_m, math.radians(item.phase_deg))
        for item in spec.ripple
    )
    inverter = _inverter(plant, spec, T_u, inputs)
    C = plant.truth.system.C
    surface = tuple(
        (outputs.index(shape.output), tuple(float(c) for c in C[outputs.index(shape.position_output)]), shape)
        for shape in plant.surface
    )
    return TruthModel(
        system=plant.truth.system, input_delay_ticks=delay, disturbances=tuple(disturbances), friction=friction,
        ripple=ripple, inverter=inverter,
        quantization=tuple(spec.quantization.items()), noise_std=tuple(spec.noise.items()),
        noise_seed=spec.noise_seed, periodic=tuple(periodic), initial_state=tuple(initial_state), surface=surface,
    )


def _inverter(plant: PlantConfig, spec: TruthSpec, T_u: float, inputs: tuple[str, ...]) -> Inverter | None:
    """The truth's :class:`Inverter` of ``truth.inverter`` (000 Ch. 5), checked against the cell's T_u."""
    file = spec.file
    if spec.inverter is not None:
        hold, angle_deg = spec.inverter
        parameters = plant.truth_parameters
        if "V_dc_V" not in parameters or "carrier_period_s" not in parameters:
            raise ConfigError(file, "truth.inverter", f"the {plant.model} model has no V_dc_V and carrier_period_s: "
                                                      "an inverter needs a model whose inputs are switching times")
        if abs(parameters["carrier_period_s"] - T_u) > 1e-12 * T_u:
            raise ConfigError(file, "truth.inverter", f"the carrier period {parameters['carrier_period_s']} s is not "
                                                      f"the cell's T_u = {T_u} s: the switching times are per T_u")
        system = plant.truth.system
        currents = tuple(tuple(float(c) for c in system.C[system.output_names.index(name)]) for name in ("i_d", "i_q"))
        try:
            return Inverter(parameters["V_dc_V"], math.radians(angle_deg), hold,
                            (inputs.index("dT_d_s"), inputs.index("dT_q_s")), spec.inverter_dead_time_s or 0.0,
                            currents)
        except ValueError as exc:
            raise ConfigError(file, "truth.inverter_dead_time_s", str(exc)) from None
    if spec.inverter_dead_time_s:
        raise ConfigError(file, "truth.inverter_dead_time_s", "a dead time needs an inverter (truth.inverter)")
    return None


@dataclass(frozen=True)
class PlantInstance:
    """One mechanical system of the cell: a plant file, its truth model at T_u, its ROS namespace.

    ``rest_state`` and ``rest_input`` are the nominal model's state and (holding) input at rest at
    the start of its trajectories (:func:`stage_cell.core.lti.rest_state`); the truth model starts at
    rest there too (its own rest state), unless the scenario gives an ``initial_state``.
    """

    name: str
    config: PlantConfig
    truth: TruthModel
    tick_s: Fraction
    namespace: str
    rest_state: tuple[float, ...] = ()
    rest_input: tuple[float, ...] = ()
    explicit_initial_state: bool = False
    #: the controllers' design model in their own axes (a ``coordinates`` file, 000 eq. (9.2)-(9.3));
    #: None: they work in the plant's inputs and outputs
    coordinates: PlantModel | None = None

    @property
    def design(self) -> PlantModel:
        """The model the controllers of this plant design on: the coordinates' model, else the nominal one."""
        return self.coordinates if self.coordinates is not None else self.config.nominal

    @property
    def design_rest_input(self) -> tuple[float, ...]:
        """``rest_input`` in the design model's inputs (through the transform's pseudo-inverse)."""
        if self.coordinates is None or not self.rest_input:
            return self.rest_input
        transform = self.coordinates.transform
        columns = [self.config.nominal.system.input_names.index(n) for n in transform.actuator_names]
        u0 = np.asarray(self.rest_input)[columns]
        return tuple(float(v) for v in np.linalg.lstsq(transform.input_matrix, u0, rcond=None)[0])
