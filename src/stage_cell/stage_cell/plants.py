"""Plant files: the physical parameters, the design (nominal) model and the truth model.

``config/plants/*.yaml`` (DESIGN.md "Configuration"): :func:`load_plant` reads one,
builds its nominal and truth models with the builder its ``model`` names
(:data:`stage_cell.core.models.MODEL_BUILDERS`), and rejects unknown keys and
parameters naming the file and key. :func:`truth_model` turns the truth section
into what the simulator integrates, at a given T_u.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction

from stage_cell.blocks.plant import PeriodicDisturbance, StepDisturbance, TruthModel
from stage_cell.config import ConfigError, Section, load_yaml, resolve
from stage_cell.core.models import MODEL_BUILDERS, PlantModel


@dataclass
class PlantConfig:
    name: str
    file: str
    model: str
    nominal_parameters: dict[str, float]
    nominal: PlantModel
    truth: PlantModel
    truth_section: dict
    velocity_outputs: dict[str, str]
    state_references: list[tuple[str, int]]
    travel_limits: dict[str, tuple[float, float]]
    motion_limits: dict[str, dict[str, float]] = field(default_factory=dict)
    #: largest |u| each actuator can give, in the unit its input name carries (``f_x_N``: N)
    actuator_limits: dict[str, float] = field(default_factory=dict)
    #: where the stage rests at power-up, per tracked output: the default start of every trajectory
    initial_position: dict[str, float] = field(default_factory=dict)


def load_plant(name_or_path: str) -> PlantConfig:
    path = resolve("plants", name_or_path)
    root = load_yaml(path)
    description = root.raw("description", "")  # noqa: F841 - documentation only
    model = root.string("model", choices=tuple(MODEL_BUILDERS))
    builder = MODEL_BUILDERS[model]
    nominal_section = root.section("nominal")
    nominal_parameters = {key: nominal_section.number(key) for key in nominal_section.keys()}
    nominal = _build_model(builder, nominal_parameters, nominal_section)
    truth = root.section("truth", required=False)
    truth_params = dict(nominal_parameters)
    overrides = truth.section("parameters", required=False)
    for key in overrides.keys():
        if key not in nominal_parameters:
            raise overrides.error(key, f"unknown parameter; the nominal model has {sorted(nominal_parameters)}")
        truth_params[key] = overrides.number(key)
    overrides.done()
    truth_model = _build_model(builder, truth_params, overrides)
    truth_spec = {
        "input_dead_time_s": (
            None if truth.number("input_dead_time_s", 0.0, minimum=0.0) == 0.0 else truth.exact("input_dead_time_s")
        ),
        "disturbances": truth.raw("input_disturbances", []),
        "periodic": truth.raw("periodic_input_disturbances", []),
        "quantization": truth.number_map("output_quantization", {}),
        "noise": truth.number_map("output_noise_std", {}),
        "noise_seed": truth.integer("noise_seed", 0),
        "file": root.file,
    }
    truth.done()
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
    for key in position.keys():
        if key not in nominal.tracked_outputs:
            raise position.error(key, f"{key!r} is not a tracked output of {model}: {list(nominal.tracked_outputs)}")
        initial_position[key] = position.number(key)
    position.done()
    root.done()
    return PlantConfig(
        name=path.stem, file=root.file, model=model, nominal_parameters=nominal_parameters, nominal=nominal,
        truth=truth_model, truth_section=truth_spec, velocity_outputs=velocity_outputs,
        state_references=state_references, travel_limits=travel_limits, motion_limits=motion_limits,
        actuator_limits=actuator_limits, initial_position=initial_position,
    )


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
    for key in motion_section.keys():
        if key not in nominal.system.output_names:
            raise motion_section.error(key, f"{key!r} is not an output of {model}: {list(nominal.system.output_names)}")
        axis_section = motion_section.section(key)
        motion_limits[key] = {
            name: axis_section.number(name, positive=True)
            for name in ("velocity", "acceleration") if axis_section.has(name)
        }
        axis_section.done()
    motion_section.done()
    actuator_section = root.section("actuator_limits", required=False)
    actuator_limits = {}
    for key in actuator_section.keys():
        if key not in nominal.system.input_names:
            raise actuator_section.error(key, f"{key!r} is not an input of {model}: {list(nominal.system.input_names)}")
        actuator_limits[key] = actuator_section.number(key, positive=True)
    actuator_section.done()
    return travel_limits, motion_limits, actuator_limits


def _build_model(builder: Callable[..., PlantModel], parameters: dict[str, float], section: Section) -> PlantModel:
    signature = inspect.signature(builder)
    for key in parameters:
        if key not in signature.parameters:
            raise section.error(key, f"unknown parameter of {builder.__name__}; expected {list(signature.parameters)}")
    required = [p.name for p in signature.parameters.values() if p.default is inspect.Parameter.empty]
    missing = [name for name in required if name not in parameters]
    if missing:
        raise ConfigError(section.file, section.path, f"missing parameters {missing} of {builder.__name__}")
    return builder(**parameters)


def truth_model(plant: PlantConfig, tick_s: Fraction, initial_state: tuple[float, ...] = ()) -> TruthModel:
    """The truth section of ``plant`` at T_u = ``tick_s`` (dead time, disturbances, quantization, noise)."""
    spec = plant.truth_section
    file = spec["file"]
    delay = 0
    if spec["input_dead_time_s"] is not None:
        ratio = spec["input_dead_time_s"] / tick_s
        if ratio.denominator != 1 and abs(float(ratio) - round(ratio)) > 1e-9:
            raise ConfigError(
                file, "truth.input_dead_time_s",
                f"{float(spec['input_dead_time_s'])} s is not a multiple of T_u = {float(tick_s)} s",
            )
        delay = round(ratio)
    disturbances = []
    inputs = plant.truth.system.input_names
    for i, item in enumerate(spec["disturbances"]):
        section = Section(item, file, f"truth.input_disturbances[{i}]")
        input_name = section.string("input", inputs[0], choices=inputs)
        t = section.number("time_s", 0.0, minimum=0.0)
        tick = round(t / float(tick_s))
        if abs(t / float(tick_s) - tick) > 1e-6:
            raise section.error("time_s", f"{t} s is not a multiple of T_u = {float(tick_s)} s")
        disturbances.append(StepDisturbance(tick, inputs.index(input_name), section.number("value")))
        section.done()
    periodic = []
    for i, item in enumerate(spec.get("periodic", [])):
        # 003 Sec. 4.2: the repetitive scanning disturbance, amplitude_N sin(2 pi f t + phase), held over T_u.
        section = Section(item, file, f"truth.periodic_input_disturbances[{i}]")
        input_name = section.string("input", inputs[0], choices=inputs)
        frequency = section.number("frequency_hz", positive=True)
        if frequency * float(tick_s) >= 0.5:
            raise section.error("frequency_hz", f"{frequency} Hz is not below the Nyquist frequency of T_u")
        periodic.append(PeriodicDisturbance(
            inputs.index(input_name), section.number("amplitude_N"), 2 * math.pi * frequency * float(tick_s),
            math.radians(section.number("phase_deg", 0.0)),
        ))
        section.done()
    outputs = plant.truth.system.output_names
    for key in (*spec["quantization"], *spec["noise"]):
        if key not in outputs:
            raise ConfigError(file, "truth", f"output {key!r} does not exist; outputs are {list(outputs)}")
    return TruthModel(
        system=plant.truth.system, input_delay_ticks=delay, disturbances=tuple(disturbances),
        quantization=tuple(spec["quantization"].items()), noise_std=tuple(spec["noise"].items()),
        noise_seed=spec["noise_seed"], periodic=tuple(periodic), initial_state=tuple(initial_state),
    )
