"""Scenarios: a plant file plus a scenario file, checked and turned into blocks.

A scenario is one run (DESIGN.md "Configuration"). :func:`load_scenario` reads
``config/scenarios/NAME.yaml`` and the plant file it names, rejects any unknown
key, any period that is not a whole multiple of T_u, any trajectory that is not
finite, any feedforward design that cannot be built (a singular index choice),
naming the file and the key, before anything runs. :func:`build_blocks` then
makes the plant, trajectory, feedforward and servo blocks that both engines use.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from stage_cell.blocks.feedforward import FeedforwardBlock
from stage_cell.blocks.plant import PeriodicDisturbance, PlantBlock, StepDisturbance, TruthModel
from stage_cell.blocks.servo import FeedbackLoop, ServoBlock
from stage_cell.blocks.trajectory import TrajectoryBlock
from stage_cell.config import ConfigError, Section, load_yaml, resolve, ticks_of
from stage_cell.core import feedback as fb
from stage_cell.core import feedforward as ffm
from stage_cell.core import trajectory as tj
from stage_cell.core.discretize import zoh
from stage_cell.core.lifting import LiftingError
from stage_cell.core.models import MODEL_BUILDERS, PlantModel, siso_channel

FEEDFORWARD_METHODS = (
    "none", "conventional", "singlerate_vsptc", "multirate_vsptc", "mimo_ptc",
    "independent_siso_ptc", "precompensated_ptc",
)
FEEDBACK_KINDS = ("none", "pppi", "pid", "observer_regulator", "pid_notch", "src_simo")
TRAJECTORY_KINDS = ("point_to_point", "accel_cruise_decel", "scan", "sequence", "hold")


@dataclass(frozen=True)
class Periods:
    """T_u exactly, and T_y, T_r as integer multiples of it."""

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


@dataclass
class Scenario:
    """Everything a run needs, checked."""

    name: str
    file: str
    description: str
    plant: PlantConfig
    periods: Periods
    duration_ticks: int
    trajectories: dict[str, tj.PiecewisePolynomial]
    feedforward: dict
    feedback: dict
    tolerances: dict[str, float]
    truth_model: TruthModel
    max_trajectory_order: int
    extra: dict = field(default_factory=dict)

    @property
    def tracked_outputs(self) -> tuple[str, ...]:
        return tuple(self.trajectories)

    @property
    def frame_ticks(self) -> int:
        return self.periods.n_r


# --------------------------------------------------------------------------------------------
# plants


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
    root.done()
    return PlantConfig(
        name=path.stem, file=root.file, model=model, nominal_parameters=nominal_parameters, nominal=nominal,
        truth=truth_model, truth_section=truth_spec, velocity_outputs=velocity_outputs,
        state_references=state_references, travel_limits=travel_limits, motion_limits=motion_limits,
    )


def _build_model(builder, parameters: dict[str, float], section: Section) -> PlantModel:  # noqa: ANN001
    import inspect

    signature = inspect.signature(builder)
    for key in parameters:
        if key not in signature.parameters:
            raise section.error(key, f"unknown parameter of {builder.__name__}; expected {list(signature.parameters)}")
    required = [p.name for p in signature.parameters.values() if p.default is inspect.Parameter.empty]
    missing = [name for name in required if name not in parameters]
    if missing:
        raise ConfigError(section.file, section.path, f"missing parameters {missing} of {builder.__name__}")
    return builder(**parameters)


# --------------------------------------------------------------------------------------------
# scenarios


def load_scenario(name_or_path: str) -> Scenario:
    path = resolve("scenarios", name_or_path)
    root = load_yaml(path)
    description = root.string("description", "")
    plant_name = root.string("plant")
    try:
        plant = load_plant(plant_name)
    except ConfigError as exc:
        if exc.key == "" and ("no plant named" in exc.reason or "file not found" in exc.reason):
            raise root.error("plant", f"{exc.file}: {exc.reason}") from None
        raise
    channel = root.section("plant_channel", required=False)
    if channel.data:
        # One input of a MIMO plant as a SISO loop (the x-axis scan of 003 in the SISO engine).
        names = plant.nominal.system
        input_name = channel.string("input", choices=names.input_names)
        output_name = channel.string("output", choices=names.output_names)
        channel.done()
        plant = dataclasses.replace(
            plant, nominal=siso_channel(plant.nominal, input_name, output_name),
            truth=siso_channel(plant.truth, input_name, output_name),
        )
    periods_section = root.section("periods")
    tick = periods_section.exact("T_u_s")
    n_y = ticks_of(periods_section, "T_y_s", periods_section.exact("T_y_s", str(tick)), tick, "T_y")
    n_r = ticks_of(periods_section, "T_r_s", periods_section.exact("T_r_s", str(tick)), tick, "T_r")
    periods_section.done()
    periods = Periods(tick, n_y, n_r)
    duration = root.exact("duration_s")
    duration_ticks = math.ceil(duration / tick)
    duration_ticks += (-duration_ticks) % math.lcm(n_y, n_r)
    trajectories, max_degree, trajectory_spec = _load_trajectories(
        root.section("trajectory"), plant, periods, duration_ticks * float(tick)
    )
    ff_section = root.section("feedforward")
    feedforward = _feedforward_spec(ff_section)
    fb_section = root.section("feedback", required=False)
    feedback = _feedback_spec(fb_section, plant, periods)
    metrics = root.section("metrics", required=False)
    tolerances = metrics.number_map("tolerance", {})
    for axis in tolerances:
        if axis not in trajectories:
            raise metrics.section("tolerance").error(axis, f"no trajectory for {axis!r}; axes are {list(trajectories)}")
    metrics.done()
    truth_choice = root.string("truth", "modelled", choices=("nominal", "modelled"))
    if truth_choice == "nominal":
        # The nominal plant itself, ideal sensors: the setting of 000 Fig. 2.16 and 002 Sec. 4.2.
        truth_model = TruthModel(system=plant.nominal.system)
    else:
        truth_model = _truth_model(plant, periods)
    root.done()
    scenario = Scenario(
        name=path.stem, file=root.file, description=description, plant=plant, periods=periods,
        duration_ticks=duration_ticks, trajectories=trajectories, feedforward=feedforward, feedback=feedback,
        tolerances=tolerances, truth_model=truth_model, max_trajectory_order=max(max_degree, 4),
        extra={"trajectory_spec": trajectory_spec},
    )
    # Build once now so that an unbuildable design (singular B, wrong frame) fails before any run.
    try:
        build_feedforward(scenario)
    except (LiftingError, ValueError) as exc:
        raise ConfigError(root.file, "feedforward", str(exc)) from None
    try:
        build_servo(scenario)
    except ValueError as exc:
        raise ConfigError(root.file, "feedback", str(exc)) from None
    return scenario


def _truth_model(plant: PlantConfig, periods: Periods) -> TruthModel:
    spec = plant.truth_section
    file = spec["file"]
    delay = 0
    if spec["input_dead_time_s"] is not None:
        ratio = spec["input_dead_time_s"] / periods.tick_s
        if ratio.denominator != 1 and abs(float(ratio) - round(ratio)) > 1e-9:
            raise ConfigError(
                file, "truth.input_dead_time_s",
                f"{float(spec['input_dead_time_s'])} s is not a multiple of T_u = {periods.T_u} s",
            )
        delay = round(ratio)
    disturbances = []
    inputs = plant.truth.system.input_names
    for i, item in enumerate(spec["disturbances"]):
        section = Section(item, file, f"truth.input_disturbances[{i}]")
        input_name = section.string("input", inputs[0], choices=inputs)
        t = section.number("time_s", 0.0, minimum=0.0)
        tick = round(t / periods.T_u)
        if abs(t / periods.T_u - tick) > 1e-6:
            raise section.error("time_s", f"{t} s is not a multiple of T_u = {periods.T_u} s")
        disturbances.append(StepDisturbance(tick, inputs.index(input_name), section.number("value")))
        section.done()
    periodic = []
    for i, item in enumerate(spec.get("periodic", [])):
        # 003 Sec. 4.2: the repetitive scanning disturbance, amplitude_N sin(2 pi f t + phase), held over T_u.
        section = Section(item, file, f"truth.periodic_input_disturbances[{i}]")
        input_name = section.string("input", inputs[0], choices=inputs)
        frequency = section.number("frequency_hz", positive=True)
        if frequency * periods.T_u >= 0.5:
            raise section.error("frequency_hz", f"{frequency} Hz is not below the Nyquist frequency of T_u")
        periodic.append(PeriodicDisturbance(
            inputs.index(input_name), section.number("amplitude_N"), 2 * math.pi * frequency * periods.T_u,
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
        noise_seed=spec["noise_seed"], periodic=tuple(periodic),
    )


def _load_trajectories(
    section: Section, plant: PlantConfig, periods: Periods, duration_s: float
) -> tuple[dict[str, tj.PiecewisePolynomial], int, dict]:
    kind = section.string("kind", choices=TRAJECTORY_KINDS)
    outputs = plant.nominal.tracked_outputs
    spec: dict = {"kind": kind}
    try:
        if kind == "sequence":
            initial_section = section.section("initial", required=False)
            initial = {axis: initial_section.number(axis, 0.0) for axis in outputs}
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
            spec.update(t_start_s=t_start, moves=[
                {"targets": dict(mv.targets), "duration_s": mv.duration_s, "order": mv.order, "dwell_s": mv.dwell_s}
                for mv in moves
            ])
        else:
            axis = section.string("axis", outputs[0], choices=outputs)
            t0 = section.number("t_start_s", 0.0, minimum=0.0)
            if kind == "point_to_point":
                start, end = section.number("start"), section.number("end")
                duration_s, order = section.number("duration_s"), section.integer("order", 7)
                main = tj.point_to_point(start, end, duration_s, order, t0)
                spec.update(axis=axis, start=start, end=end, duration_s=duration_s, order=order, t_start_s=t0)
            elif kind == "accel_cruise_decel":
                main = tj.accel_cruise_decel(section.number("start", 0.0), section.number("distance"),
                                             section.number("t_acc_s"), section.number("t_con_s"),
                                             section.number("t_dec_s"), t0)
            elif kind == "scan":
                main = tj.scan(section.number("v_const"), section.number("t_acc_s"),
                               section.number("start", 0.0), t0)
            else:
                main = tj.hold(section.number("position", 0.0), t0)
            trajectories = {axis: main}
            for other in outputs:
                if other != axis:
                    trajectories[other] = tj.hold(0.0)
    except ValueError as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(section.file, section.path, str(exc).rstrip()) from None
    section.done()
    for axis, traj in trajectories.items():
        try:
            tj.boundary_ticks(traj, periods.T_u, f"trajectory of {axis}")
        except ValueError as exc:
            raise ConfigError(section.file, section.path, str(exc)) from None
        _check_travel(plant, axis, traj, section, duration_s)
    degree = max(traj.max_degree for traj in trajectories.values())
    return trajectories, degree, spec


def _check_travel(
    plant: PlantConfig, axis: str, traj: tj.PiecewisePolynomial, section: Section, duration_s: float
) -> None:
    """The trajectory must stay inside the plant's travel over the run (checked on a fine grid)."""
    limits = plant.travel_limits.get(axis)
    if limits is None:
        return
    lo, hi = limits
    edges = [s.t_start for s in traj.segments if s.t_start <= duration_s]
    samples = np.concatenate(
        [np.linspace(s.t_start, min(s.t_end, duration_s), 400) for s in traj.segments if s.t_start <= duration_s]
    )
    values = traj.evaluate(np.concatenate([edges, samples, [duration_s]]))
    if np.any(values < lo - 1e-15) or np.any(values > hi + 1e-15):
        raise ConfigError(
            section.file, section.path,
            f"trajectory of {axis} leaves the travel [{lo}, {hi}] of {plant.name} "
            f"(reaches {values.min():.6g} .. {values.max():.6g})",
        )


def _feedforward_spec(section: Section) -> dict:
    method = section.string("method", choices=FEEDFORWARD_METHODS)
    spec: dict = {"method": method, "file": section.file, "path": section.path}
    if method == "multirate_vsptc":
        spec["virtual_position"] = section.string("virtual_position", "exact", choices=("exact", "tustin"))
    if method == "mimo_ptc":
        indices = section.raw("indices")
        if not (isinstance(indices, list) and indices and all(isinstance(v, int) and not isinstance(v, bool)
                                                              and v >= 0 for v in indices)):
            raise section.error("indices", f"expected a list of non-negative integers (sigma_1, ...), got {indices!r}")
        spec["indices"] = list(indices)
    if method == "conventional":
        spec["h2"] = section.number("h2", None) if section.has("h2") else None
        spec["h1"] = section.number("h1", None) if section.has("h1") else None
    section.done()
    return spec


def _feedback_spec(section: Section, plant: PlantConfig, periods: Periods) -> dict:
    kind = section.string("kind", "none", choices=FEEDBACK_KINDS)
    spec: dict = {"kind": kind, "file": section.file}
    outputs = plant.nominal.system.output_names
    if kind != "none":
        spec["output"] = section.string("output", plant.nominal.tracked_outputs[0], choices=outputs)
    if kind == "pppi":
        spec["velocity_output"] = section.string(
            "velocity_output", plant.velocity_outputs.get(spec["output"], ""), choices=outputs
        )
        for key in ("kp_pos", "kv"):
            spec[key] = section.number(key, positive=True)
        for key in ("lpf_hz", "integral_hz", "lead_zero_hz", "lead_pole_hz"):
            spec[key] = section.number(key, minimum=0.0)
    elif kind == "pid":
        spec["bandwidth_hz"] = section.number("bandwidth_hz", positive=True)
        spec["mass_kg"] = section.number("mass_kg", positive=True)
        spec["viscosity"] = section.number("viscosity", 0.0, minimum=0.0)
    elif kind == "observer_regulator":
        spec["observer_pole_hz"] = section.number("observer_pole_hz", positive=True)
        spec["regulator_pole_hz"] = section.number("regulator_pole_hz", positive=True)
    elif kind in ("pid_notch", "src_simo"):
        spec.update(_src_feedback_spec(section, kind, outputs))
    dob = section.section("disturbance_observer", required=False)
    if dob.data:
        if periods.n_y != 1:
            raise ConfigError(dob.file, dob.path, "the disturbance observer runs at T_u and needs T_y = T_u")
        spec["disturbance_observer"] = {
            "measured_output": dob.string("measured_output", choices=outputs),
            "pole_hz": dob.number("pole_hz", positive=True),
        }
        dob.done()
    series = section.section("series_filter", required=False)
    if series.data:
        # A peak filter in series with the controller output (003 eq. (1), Fig. 4: C F).
        series.string("kind", choices=("peak",))
        spec["series_filter"] = {
            "kind": "peak", "frequency_hz": series.number("frequency_hz", positive=True),
            "rho": series.number("rho", minimum=0.0), "eta": series.number("eta", minimum=0.0),
        }
        series.done()
    velocity_observer = section.section("velocity_observer", required=False)
    if velocity_observer.data:
        spec["velocity_observer"] = _velocity_observer_spec(velocity_observer, plant, periods)
    section.done()
    return spec


# --------------------------------------------------------------------------------------------
# blocks


def _path(model: PlantModel, output: str, input_name: str) -> ffm.SisoPath:
    try:
        num, den = model.transfer_functions[(output, input_name)]
    except KeyError:
        raise ValueError(f"the plant model has no transfer function {output}/{input_name}") from None
    return ffm.SisoPath(output, input_name, num, den)


def build_feedforward(scenario: Scenario) -> FeedforwardBlock:
    spec = scenario.feedforward
    method = spec["method"]
    nominal = scenario.plant.nominal
    system = nominal.system
    T_u = scenario.periods.T_u
    n_r = scenario.periods.n_r
    degree = scenario.max_trajectory_order
    velocity = scenario.plant.velocity_outputs
    if method in ("none", "conventional", "singlerate_vsptc", "multirate_vsptc"):
        if system.n_inputs != 1 or len(scenario.tracked_outputs) != 1:
            raise ValueError(f"{method} is a SISO method; the plant has inputs {list(system.input_names)}")
        axis = scenario.tracked_outputs[0]
        tracked = _path(nominal, axis, system.input_names[0])
        vel = velocity.get(axis)
        extras = [_path(nominal, vel, system.input_names[0])] if vel else []
        # nominal signals a feedback kind asks for (src_simo: the carriage X_1, 000 Sec. 8.4.2)
        extras += [_path(nominal, name, system.input_names[0])
                   for name in scenario.feedback.get("nominal_outputs", ()) if name not in (axis, vel)]
        if method in ("none", "conventional"):
            if method == "none":
                h2, h1 = 0.0, 0.0
            else:
                h2_default, h1_default = ffm.rigid_body_gains(tracked)
                h2 = spec["h2"] if spec["h2"] is not None else h2_default
                h1 = spec["h1"] if spec["h1"] is not None else h1_default
            gains = {vel: ffm.low_frequency_velocity_gain(tracked, extras[0])} if vel else {}
            ff = ffm.ConventionalFeedforward(axis, system.input_names[0], h2, h1, gains, n_r)
        elif method == "singlerate_vsptc":
            ff = ffm.SinglerateVSPTC(tracked, system, [axis, *([vel] if vel else [])], T_u, n_r)
        else:
            start = scenario.trajectories[axis].start_value
            ff = ffm.MultirateVSPTC(tracked, extras, T_u, degree, spec["virtual_position"], start)
    elif method == "mimo_ptc":
        if not scenario.plant.state_references:
            raise ValueError(f"mimo_ptc needs state_references in the plant file {scenario.plant.file}")
        ff = ffm.MimoPTC(system, spec["indices"], T_u, scenario.plant.state_references, list(scenario.tracked_outputs))
    else:
        paths = [
            ffm.SisoPath(out, inp, num, den) for (out, inp), (num, den) in nominal.diagonal_models.items()
        ]
        if not paths:
            raise ValueError(f"{method} needs the plant's diagonal SISO models; {scenario.plant.model} has none")
        if method == "independent_siso_ptc":
            ff = ffm.IndependentSisoPTC(paths, T_u, degree, system.input_names)
        else:
            K = ffm.decoupling_precompensator(
                nominal.transfer_functions, [p.output for p in paths], [p.input for p in paths], paths
            )
            ff = ffm.PrecompensatedPTC(paths, K, T_u, degree, system.input_names)
    if ff.frame_ticks != n_r:
        raise ValueError(
            f"{method} needs frames of {ff.frame_ticks} T_u (T_r = {ff.frame_ticks * T_u:.6g} s), "
            f"but the scenario has T_r = {n_r} T_u; set periods.T_r_s accordingly"
        )
    return FeedforwardBlock(ff, n_r)


def build_servo(scenario: Scenario) -> ServoBlock:
    spec = scenario.feedback
    ff = build_feedforward(scenario)
    system = scenario.plant.nominal.system
    outputs = system.output_names
    T_y = scenario.periods.T_y
    kind = spec["kind"]
    loops = []
    if kind != "none":
        if system.n_inputs != 1:
            raise ValueError(f"feedback kind {kind} is SISO; the plant has inputs {list(system.input_names)}")
        out = spec["output"]
        if out not in ff.nominal_names:
            raise ValueError(f"the feedforward provides no nominal signal for {out}; it has {list(ff.nominal_names)}")
        measured, nominal = [outputs.index(out)], [ff.nominal_names.index(out)]
        if kind == "pppi":
            vel = spec["velocity_output"]
            if vel not in ff.nominal_names:
                raise ValueError(f"the feedforward provides no nominal velocity {vel}; it has {list(ff.nominal_names)}")
            measured.append(outputs.index(vel))
            nominal.append(ff.nominal_names.index(vel))
            controller = fb.pppi_controller(
                spec["kp_pos"], spec["lpf_hz"], spec["kv"], spec["integral_hz"], spec["lead_zero_hz"],
                spec["lead_pole_hz"], T_y,
            )
        elif kind == "pid":
            gains = fb.pid_pole_placement(spec["mass_kg"], spec["viscosity"], spec["bandwidth_hz"])
            controller = fb.pid_controller(*gains, T_y)
        elif kind in ("pid_notch", "src_simo"):
            controller, extra_measured, extra_nominal = _src_controller(spec, scenario, ff.nominal_names, T_y)
            measured += extra_measured
            nominal += extra_nominal
        else:
            plant_d = zoh(system, T_y)
            controller = fb.observer_regulator(plant_d, out, spec["observer_pole_hz"], spec["regulator_pole_hz"])
        if "series_filter" in spec:
            from stage_cell.core.lti import series
            from stage_cell.core.peak_filter import peak_filter_discrete

            sf = spec["series_filter"]
            controller = series(controller, peak_filter_discrete(sf["frequency_hz"], sf["rho"], sf["eta"], T_y))
        loops.append(FeedbackLoop(controller, tuple(measured), tuple(nominal), 0))
    observer = None
    observer_index = 0
    if "disturbance_observer" in spec:
        dob = spec["disturbance_observer"]
        observer = fb.disturbance_observer(zoh(system, T_y), dob["measured_output"], dob["pole_hz"])
        observer_index = outputs.index(dob["measured_output"])
    estimate = _velocity_estimate(spec["velocity_observer"], scenario) if "velocity_observer" in spec else None
    return ServoBlock(system.n_inputs, scenario.periods.n_y, loops, observer, observer_index, 0, estimate)


def build_blocks(scenario: Scenario) -> tuple[PlantBlock, TrajectoryBlock, FeedforwardBlock, ServoBlock]:
    plant = PlantBlock(scenario.truth_model, scenario.periods.T_u)
    if plant.output_names != scenario.plant.nominal.system.output_names:
        raise ValueError("truth and nominal models must have the same outputs")
    trajectory = TrajectoryBlock(
        scenario.trajectories, scenario.periods.T_u, scenario.periods.n_r, scenario.max_trajectory_order
    )
    return plant, trajectory, build_feedforward(scenario), build_servo(scenario)


def scenario_names() -> list[str]:
    from stage_cell.config import available_names

    return available_names("scenarios")


def scenario_path(name: str) -> Path:
    return resolve("scenarios", name)


# --------------------------------------------------------------------------------------------
# velocity observers in the loop (000 Ch. 7: LSSCO)


def _velocity_observer_spec(section: Section, plant: PlantConfig, periods: Periods) -> dict:
    """``feedback.velocity_observer``: ``{kind, measured_output, N, poles_hz, compensate_disturbance}``."""
    from stage_cell.core.observers import OBSERVER_KINDS

    if periods.n_y != 1:
        raise ConfigError(section.file, section.path, "the velocity observer runs at T_u and needs T_y = T_u")
    outputs = plant.nominal.system.output_names
    kind = section.string("kind", choices=OBSERVER_KINDS)
    measured = section.string("measured_output", plant.nominal.tracked_outputs[0], choices=outputs)
    velocity = plant.velocity_outputs.get(measured)
    if velocity is None:
        raise section.error("measured_output", f"the plant file names no velocity output for {measured!r}")
    spec = {
        "kind": kind, "measured_output": measured, "velocity_output": velocity,
        "N": section.integer("N", 4 if kind == "lssco" else 1, minimum=2 if kind == "lssco" else 1),
        "poles_hz": section.numbers("poles_hz"),
        "compensate_disturbance": section.boolean("compensate_disturbance", False),
    }
    section.done()
    return spec


def _velocity_estimate(spec: dict, scenario: Scenario):  # noqa: ANN202 - blocks.servo.VelocityEstimate
    """The observer of ``spec`` on the nominal model plus a step disturbance (000 eq. (7.9), (7.21)).

    It knows the truth model's input dead time; the plant block has no output dead time.
    """
    from stage_cell.blocks.servo import VelocityEstimate
    from stage_cell.core import observers as obs

    system = scenario.plant.nominal.system
    outputs = system.output_names
    c = system.C[outputs.index(spec["measured_output"])]
    c_v = system.C[outputs.index(spec["velocity_output"])]
    units = np.flatnonzero(c_v)
    if system.n_inputs != 1 or units.size != 1 or c_v[units[0]] != 1.0:
        raise ValueError(f"the velocity observer needs a SISO plant whose {spec['velocity_output']} is a state")
    model = obs.augmented_plant(
        system.A, system.B[:, 0], c, [[0.0]], [1.0], scenario.periods.T_u, (*system.state_names, "d")
    )
    estimator = obs.observer_estimator(
        model, spec["kind"], spec["poles_hz"], spec["N"], 0, scenario.truth_model.input_delay_ticks
    )
    return VelocityEstimate(
        estimator, outputs.index(spec["measured_output"]), outputs.index(spec["velocity_output"]),
        int(units[0]), 0, spec["compensate_disturbance"],
    )


# --------------------------------------------------------------------------------------------
# self resonance cancellation feedback (000 Ch. 8)


def _src_feedback_spec(section: Section, kind: str, outputs: tuple[str, ...]) -> dict:
    """``pid_notch``: PID by pole placement x notch (000 Sec. 8.4.1, eq. (8.3)-(8.6));
    ``src_simo``: the two PID-type controllers on table and carriage (000 Sec. 8.4.2, eq. (8.19)-(8.24))."""
    spec: dict = {"bandwidth_hz": section.number("bandwidth_hz", positive=True)}
    if kind == "pid_notch":
        spec["mass_kg"] = section.number("mass_kg", positive=True)
        spec["viscosity"] = section.number("viscosity", 0.0, minimum=0.0)
        notch = section.section("notch")
        spec["notch"] = {
            "frequency_hz": notch.number("frequency_hz", positive=True) if notch.has("frequency_hz") else None,
            "zeta": notch.number("zeta", positive=True),
            "depth": notch.number("depth", minimum=0.0),
        }
        notch.done()
    else:
        spec["auxiliary_output"] = section.string("auxiliary_output", choices=outputs)
        hpf = section.raw("hpf_hz", None)
        spec["hpf_hz"] = None if hpf is None else section.number("hpf_hz", positive=True)
        spec["nominal_outputs"] = (spec["auxiliary_output"],)
    return spec


def _src_controller(
    spec: dict, scenario: Scenario, nominal_names: tuple[str, ...], period_s: float
) -> tuple[object, list[int], list[int]]:
    """The discrete SRC controller and the extra (measured, nominal) indices of its inputs."""
    from stage_cell.core import src

    plant = scenario.plant
    if spec["kind"] == "pid_notch":
        notch = spec["notch"]
        frequency = notch["frequency_hz"] or src.primary_resonance_hz(plant.nominal.system)
        design = src.siso_design(
            spec["mass_kg"], spec["viscosity"], spec["bandwidth_hz"], frequency, notch["zeta"], notch["depth"]
        )
        return design.discrete(period_s), [], []
    if plant.model != "two_inertia_stage":
        raise ValueError(f"src_simo needs the two_inertia_stage model (000 eq. (8.22)); {plant.name} is {plant.model}")
    design = src.nano_stage_simo_design(plant.nominal_parameters, spec["bandwidth_hz"], spec["hpf_hz"])
    aux = spec["auxiliary_output"]
    # The carriage follows its own nominal signal when the feedforward provides it (VSPTC);
    # otherwise (feedback only) the reference of the table, which it equals at rest.
    nominal_aux = nominal_names.index(aux) if aux in nominal_names else nominal_names.index(spec["output"])
    return design.discrete(period_s), [plant.nominal.system.output_names.index(aux)], [nominal_aux]
