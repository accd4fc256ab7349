"""``stagecell design lssco_nano_stage``: the long-sampling short-cycle observer of 000 Ch. 7.

Spec -> core -> result. The plant of 000 Table 7.1 (a ``single_mass_stage`` plant file) is
simulated open loop by the plant block (ZOH-exact, input dead time, step disturbance) under the
input of 000 Sec. 7.5.1; the encoder quantizes the position (plus the sinusoidal sensor noise of
Fig. 7.9 in the noise case) and delivers it after the output dead time. The moving differences
(000 eq. (7.1)-(7.5)) and the three observers of :func:`stage_cell.core.observers.matched_observers`
(singlerate minimum order, singlerate full order, LSSCO; 000 eq. (7.11)-(7.19)) run on the
delivered samples, and the 3 sigma of their velocity and disturbance errors are compared with
000 Table 7.2.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from stage_cell import plotting
from stage_cell.blocks.plant import PlantBlock, StepDisturbance, TruthModel
from stage_cell.config import ConfigError, Section
from stage_cell.core import observers as obs
from stage_cell.design import DesignResult
from stage_cell.scenario import PlantConfig, load_plant

OBSERVERS = ("singlerate_minimum_order", "singlerate_full_order", "lssco")
LABELS = {
    "singlerate_minimum_order": "Singlerate min-order",
    "singlerate_full_order": "Singlerate full-order",
    "lssco": "LSSCO",
}


@dataclass
class Spec:
    plant: str
    T_u: Fraction
    n_do: int
    N: int
    duration_s: float
    evaluate_from_s: float
    input_amplitude: float
    input_frequency_hz: float
    disturbance: float
    min_poles_hz: list[float]
    full_extra_pole_hz: float
    moving_difference_N: list[int]
    noise_amplitude_m: float
    noise_frequency_hz: float
    frequency_grid: tuple[float, float, int]
    text: dict[str, dict[str, float]]


def _ticks(section: Section, key: str, value: Fraction, tick: Fraction) -> int:
    ratio = value / tick
    if ratio.denominator != 1:
        raise section.error(key, f"{float(value)} s is not a whole number of T_u = {float(tick)} s")
    return int(ratio)


def read_spec(spec: Section) -> Spec:
    """Read and check the whole spec (unknown keys rejected with file and key)."""
    spec.string("kind")
    spec.raw("description", "")
    plant = spec.string("plant")
    tick = spec.exact("T_u_s")
    n_do = 0
    if spec.number("output_dead_time_s", 0.0, minimum=0.0) > 0:
        n_do = _ticks(spec, "output_dead_time_s", spec.exact("output_dead_time_s"), tick)
    N = spec.integer("N", minimum=2)
    sim = spec.section("simulation")
    duration = sim.number("duration_s", positive=True)
    start = sim.number("evaluate_from_s", 0.0, minimum=0.0)
    if start >= duration:
        raise sim.error("evaluate_from_s", f"must be below duration_s = {duration}")
    values = (sim.number("input_amplitude_N"), sim.number("input_frequency_hz", minimum=0.0),
              sim.number("disturbance_N"))
    sim.done()
    observers = spec.section("observers")
    poles = observers.numbers("minimum_order_poles_hz")
    extra = observers.number("full_order_extra_pole_hz", positive=True)
    observers.done()
    md = spec.raw("moving_difference_N", [1, N])
    if not (isinstance(md, list) and all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in md)):
        raise spec.error("moving_difference_N", f"expected a list of positive integers, got {md!r}")
    noise = spec.section("noise_case")
    noise_values = (noise.number("amplitude_m", minimum=0.0), noise.number("frequency_hz", positive=True))
    noise.done()
    fr = spec.section("frequency_response", required=False)
    grid = (fr.number("f_min_hz", 0.1, positive=True), fr.number("f_max_hz", 0.5 / float(tick), positive=True),
            fr.integer("points", 300, minimum=2))
    fr.done()
    text_section = spec.section("text_table_7_2", required=False)
    text = {}
    for name in text_section.keys():
        if name not in OBSERVERS:
            raise text_section.error(name, f"not one of {list(OBSERVERS)}")
        row = text_section.section(name)
        text[name] = {"velocity_m_s": row.number("velocity_m_s"), "disturbance_N": row.number("disturbance_N")}
        row.done()
    text_section.done()
    spec.done()
    return Spec(plant, tick, n_do, N, duration, start, *values, poles, extra, list(md), *noise_values, grid, text)


def observer_plant(plant_name: str, tick_s: float, file: str) -> tuple[obs.AugmentedPlant, object]:
    """The nominal model of the plant file augmented with the step disturbance (000 eq. (7.9), (7.21))."""
    plant = load_plant(plant_name)
    system = plant.nominal.system
    axis = plant.nominal.tracked_outputs[0]
    if system.n_inputs != 1:
        raise ConfigError(file, "plant", f"the LSSCO design is SISO; {plant.name} has inputs {system.input_names}")
    c = system.C[system.output_index(axis)]
    model = obs.augmented_plant(system.A, system.B[:, 0], c, [[0.0]], [1.0], tick_s, (*system.state_names, "d"))
    return model, plant


def simulate(spec: Spec, plant_cfg: PlantConfig, file: str) -> dict[str, np.ndarray]:
    """Open-loop run of 000 Sec. 7.5.1 through the plant block; encoder readings with and without noise."""
    T = float(spec.T_u)
    dead = plant_cfg.truth_spec.input_dead_time_s
    n_di = 0 if dead is None else _ticks(Section({}, file), "plant input_dead_time_s", dead, spec.T_u)
    axis = plant_cfg.nominal.tracked_outputs[0]
    resolution = plant_cfg.truth_spec.quantization.get(axis, 0.0)
    # the plant sees b_cp (u - d) (000 eq. (7.6)): an input disturbance of -d from tick 0
    truth = TruthModel(plant_cfg.truth.system, n_di, (StepDisturbance(0, 0, -spec.disturbance),))
    block = PlantBlock(truth, T)
    index = block.output_names.index(axis)
    ticks = int(round(spec.duration_s / T))
    t = np.arange(ticks) * T
    u = spec.input_amplitude * np.sin(2 * np.pi * spec.input_frequency_hz * t)
    noise = spec.noise_amplitude_m * np.sin(2 * np.pi * spec.noise_frequency_hz * t)
    states = np.empty((ticks, block.n_states))
    readings = np.empty((ticks, 2))

    def encoder(value: float) -> float:
        # the plant block's rounding (half to even) to the resolution, applied to position + sensor noise
        return round(value / resolution) * resolution if resolution else value

    for k in range(ticks):
        states[k] = block.state
        position = block.true_outputs()[index]
        readings[k] = encoder(position), encoder(position + noise[k])
        block.advance([(float(u[k]),)])
    # output dead time: the sample read at tick k is delivered at tick k + n_do (0 before the first reading)
    delivered = np.vstack([np.zeros((spec.n_do, 2)), readings])[:ticks]
    return {
        "t": t, "u": u, "states": states, "y": delivered[:, 0], "y_noise": delivered[:, 1],
        "n_di": np.array(n_di), "resolution": np.array(resolution),
    }


def _three_sigma(error: np.ndarray) -> float:
    return float(3.0 * np.std(error))


def run(spec: Section, plots_dir: Path | None) -> DesignResult:
    s = read_spec(spec)
    T = float(s.T_u)
    model, plant_cfg = observer_plant(s.plant, T, spec.file)
    sim = simulate(s, plant_cfg, spec.file)
    n_di = int(sim["n_di"])
    matched = obs.matched_observers(model, s.N, s.min_poles_hz, s.full_extra_pole_hz, s.n_do, n_di)
    t, u = sim["t"], sim["u"]
    v_true = sim["states"][:, 1]
    d_true = np.full_like(t, s.disturbance)  # the text's d(t): the step of 0.05 from t = 0
    window = t >= s.evaluate_from_s
    estimates = {name: m.estimator.run(sim["y"], u) for name, m in matched.items()}
    noisy = {name: m.estimator.run(sim["y_noise"], u) for name, m in matched.items()}
    differences = {
        f"moving_difference_N{n}": obs.moving_difference(sim["y"], n, T) for n in s.moving_difference_N
    }
    differences_noisy = {
        f"moving_difference_N{n}": obs.moving_difference(sim["y_noise"], n, T) for n in s.moving_difference_N
    }

    table_rows = {}
    for name, x_hat in estimates.items():
        row = {
            "velocity_3sigma_m_s": _three_sigma((x_hat[:, 1] - v_true)[window]),
            "disturbance_3sigma_N": _three_sigma((x_hat[:, 2] - d_true)[window]),
        }
        if name in s.text:
            row["text_velocity_3sigma_m_s"] = s.text[name]["velocity_m_s"]
            row["text_disturbance_3sigma_N"] = s.text[name]["disturbance_N"]
        table_rows[name] = row
    md_rows = {
        name: {"velocity_3sigma_m_s": _three_sigma((v - v_true)[window]),
               # behind the true velocity: N/2 samples of the difference (eq. (7.2)) plus the output dead time;
               # the input dead time delays the plant itself, not its measurement (../shared/notes/table-7-2.md)
               "delay_samples": 0.5 * int(name.rsplit("N", 1)[1]) + s.n_do}
        for name, v in differences.items()
    }
    noise_rows = {}
    for name, x_hat in noisy.items():
        noise_rows[name] = {
            "velocity_3sigma_m_s": _three_sigma((x_hat[:, 1] - v_true)[window]),
            "disturbance_3sigma_N": _three_sigma((x_hat[:, 2] - d_true)[window]),
            "max_velocity_change_m_s": float(np.max(np.abs(x_hat[:, 1] - estimates[name][:, 1])[window])),
            "max_disturbance_change_N": float(np.max(np.abs(x_hat[:, 2] - estimates[name][:, 2])[window])),
        }
    for name, v in differences_noisy.items():
        noise_rows[name] = {
            "velocity_3sigma_m_s": _three_sigma((v - v_true)[window]),
            "max_velocity_change_m_s": float(np.max(np.abs(v - differences[name])[window])),
        }
    smallest = {
        key: min(table_rows, key=lambda n, key=key: table_rows[n][key])
        for key in ("velocity_3sigma_m_s", "disturbance_3sigma_N")
    }

    at_noise = {}
    for name, m in matched.items():
        response = m.estimator.output_response([s.noise_frequency_hz])[0]
        at_noise[name] = {"velocity_per_position_1_s": float(abs(response[1])),
                          "disturbance_per_position_N_m": float(abs(response[2]))}
    design = {
        name: {
            "kind": m.estimator.design.kind, "N": m.estimator.N, "poles_hz": list(m.poles_hz),
            "discrete_poles_zN": [float(p.real) for p in m.estimator.design.poles],
            "gain": m.estimator.design.gain[:, 0].tolist(),
            "pole_scale": m.scale, "low_frequency_sensitivity_s": m.low_frequency_sensitivity_s,
        }
        for name, m in matched.items()
    }
    data = {
        "plant": {
            "file": plant_cfg.file, "M_kg": plant_cfg.nominal_parameters.get("M_kg"),
            "B_N_s_per_m": plant_cfg.nominal_parameters.get("B_N_s_per_m"), "T_u_s": T, "N": s.N,
            "input_dead_time_samples": n_di, "output_dead_time_samples": s.n_do,
            "resolution_m": float(sim["resolution"]),
        },
        "simulation": {
            "duration_s": s.duration_s, "evaluate_from_s": s.evaluate_from_s,
            "input_amplitude_N": s.input_amplitude, "input_frequency_hz": s.input_frequency_hz,
            "disturbance_N": s.disturbance,
        },
        "observers": design,
        "table_7_2": table_rows,
        "smallest": {"velocity": smallest["velocity_3sigma_m_s"], "disturbance": smallest["disturbance_3sigma_N"]},
        "moving_difference": md_rows,
        "noise_case": {
            "amplitude_m": s.noise_amplitude_m, "frequency_hz": s.noise_frequency_hz,
            "methods": noise_rows, "response_at_noise_frequency": at_noise,
        },
    }
    table = _table(data)
    plots = _plots(plots_dir, s, sim, matched, estimates, noisy, differences, d_true) if plots_dir else []
    return DesignResult("", "lssco", data, table, plots)


def _table(data: dict) -> list[str]:
    p = data["plant"]
    lines = [
        f"plant {p['file']}: M = {p['M_kg']} kg, B = {p['B_N_s_per_m']} N/(m/s), T_u = {p['T_u_s']:.6g} s, "
        f"N = {p['N']}, dead time in/out {p['input_dead_time_samples']}/{p['output_dead_time_samples']} T_u, "
        f"resolution {p['resolution_m'] * 1e6:g} um",
        "observer poles (Hz), matched low-frequency disturbance sensitivity tau (000 Sec. 7.5.3):",
    ]
    for name, d in data["observers"].items():
        poles = ", ".join(f"{f:.4g}" for f in d["poles_hz"])
        tau = d["low_frequency_sensitivity_s"]
        lines.append(f"  {LABELS[name]:<22} N={d['N']}  poles [{poles}]  tau = {tau:.6g} s")
    lines.append("3 sigma of the estimation errors (000 Table 7.2; text values in parentheses):")
    lines.append(f"  {'method':<22} {'velocity [m/s]':>26} {'disturbance [mN]':>22}")
    for name, row in data["table_7_2"].items():
        tv = row.get("text_velocity_3sigma_m_s")
        td = row.get("text_disturbance_3sigma_N")
        vel = f"{row['velocity_3sigma_m_s']:.3g}" + (f" ({tv:.3g})" if tv is not None else "")
        dist = f"{row['disturbance_3sigma_N'] * 1e3:.3g}" + (f" ({td * 1e3:.3g})" if td is not None else "")
        lines.append(f"  {LABELS[name]:<22} {vel:>26} {dist:>22}")
    for name, row in data["moving_difference"].items():
        lines.append(f"  {name:<22} {row['velocity_3sigma_m_s']:>26.3g} {'-':>22}"
                     f"   (delay {row['delay_samples']:g} T_u)")
    lines.append(f"smallest: velocity {data['smallest']['velocity']}, disturbance {data['smallest']['disturbance']}")
    nc = data["noise_case"]
    lines.append(f"sensor noise {nc['amplitude_m'] * 1e9:g} nm at {nc['frequency_hz']:g} Hz (000 Fig. 7.9): "
                 "3 sigma with noise, largest change of the estimate caused by the noise")
    for name, row in nc["methods"].items():
        label = LABELS.get(name, name)
        if "disturbance_3sigma_N" in row:
            lines.append(
                f"  {label:<22} v {row['velocity_3sigma_m_s']:.3g} m/s (change {row['max_velocity_change_m_s']:.3g})"
                f"  d {row['disturbance_3sigma_N'] * 1e3:.3g} mN (change {row['max_disturbance_change_N'] * 1e3:.3g})"
            )
        else:
            lines.append(f"  {label:<22} v {row['velocity_3sigma_m_s']:.3g} m/s "
                         f"(change {row['max_velocity_change_m_s']:.3g})")
    return lines


def _plots(directory: Path, s: Spec, sim: dict, matched: dict, estimates: dict, noisy: dict,
           differences: dict, d_true: np.ndarray) -> list[Path]:
    directory = Path(directory)
    t, v_true = sim["t"], sim["states"][:, 1]
    paths = []
    # 000 Fig. 7.5 / 7.8: velocity and disturbance estimates and their errors
    figure, axes = plotting.figure(4)
    for name, v in differences.items():
        axes[0].plot(t, v * 1e3, lw=0.6, label=name)
    for name, x_hat in estimates.items():
        axes[0].plot(t, x_hat[:, 1] * 1e3, lw=0.6, label=LABELS[name])
        axes[1].plot(t, (x_hat[:, 1] - v_true) * 1e3, lw=0.6, label=LABELS[name])
        axes[2].plot(t, x_hat[:, 2] * 1e3, lw=0.6, label=LABELS[name])
        axes[3].plot(t, (x_hat[:, 2] - d_true) * 1e3, lw=0.6, label=LABELS[name])
    axes[0].plot(t, v_true * 1e3, "k", lw=1.0, label="true")
    axes[2].plot(t, d_true * 1e3, "k", lw=1.0, label="true")
    for ax, label in zip(axes, ("velocity [mm/s]", "velocity error [mm/s]", "disturbance [mN]",
                                "disturbance error [mN]"), strict=True):
        ax.set_ylabel(label)
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(True, alpha=0.3)
    axes[1].set_ylim(-0.3, 0.3)
    axes[3].set_ylim(-40, 40)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"000 Fig. 7.5 / 7.8: estimates from the 0.1 um encoder, N = {s.N}")
    paths.append(plotting.save(figure, directory / "lssco_time_response.png"))
    # 000 Fig. 7.9: with the 500 Hz sensor noise
    figure, axes = plotting.figure(2)
    zoom = (t >= s.evaluate_from_s) & (t < s.evaluate_from_s + 0.05)
    for name, x_hat in noisy.items():
        axes[0].plot(t[zoom], x_hat[zoom, 1] * 1e3, lw=0.8, label=LABELS[name])
        axes[1].plot(t[zoom], x_hat[zoom, 2] * 1e3, lw=0.8, label=LABELS[name])
    axes[0].plot(t[zoom], v_true[zoom] * 1e3, "k", lw=1.0, label="true")
    axes[1].plot(t[zoom], d_true[zoom] * 1e3, "k", lw=1.0, label="true")
    axes[0].set_ylabel("velocity [mm/s]")
    axes[1].set_ylabel("disturbance [mN]")
    axes[1].set_xlabel("time [s]")
    axes[0].set_title(f"000 Fig. 7.9: sensor noise {s.noise_amplitude_m * 1e9:g} nm at {s.noise_frequency_hz:g} Hz")
    for ax in axes:
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(True, alpha=0.3)
    paths.append(plotting.save(figure, directory / "lssco_noise_case.png"))
    # 000 Fig. 7.4 / 7.6 / 7.7: responses from y to the estimates, and the disturbance sensitivity
    f = np.logspace(np.log10(s.frequency_grid[0]), np.log10(min(s.frequency_grid[1], 0.5 / float(s.T_u))),
                    s.frequency_grid[2])
    f = np.union1d(f, [s.noise_frequency_hz])  # show the notch of the LSSCO at 1/(N T_u)
    figure, axes = plotting.figure(3)
    for n in s.moving_difference_N:
        axes[0].loglog(f, np.abs(obs.MovingDifference(n, float(s.T_u)).frequency_response(f)), "--", lw=0.8,
                       label=f"moving difference N={n}")
    for name, m in matched.items():
        response = m.estimator.output_response(f)
        axes[0].loglog(f, np.abs(response[:, 1]), lw=0.8, label=LABELS[name])
        axes[1].loglog(f, np.abs(response[:, 2]), lw=0.8, label=LABELS[name])
        axes[2].loglog(f, np.abs(m.estimator.disturbance_sensitivity(f)), lw=0.8, label=LABELS[name])
    for ax, label in zip(axes, ("|v_hat / y| [1/s]", "|d_hat / y| [N/m]", "|S| = |1 - d_hat/d|"), strict=True):
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
        ax.grid(True, which="both", alpha=0.3)
    axes[-1].set_xlabel("frequency [Hz]")
    paths.append(plotting.save(figure, directory / "lssco_frequency_response.png"))
    return paths
