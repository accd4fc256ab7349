"""``stagecell design multirate_pwm_nano_stage``: the design figures of 000 Ch. 5's multirate PWM control.

For an inverter-fed plant file (``nano_stage_pwm``) the spec reports:

- G_vib of eq. (5.12): resonance and anti-resonance frequencies and damping (Sec. 5.5: 670 / 690 Hz);
- the frame ``T_r`` of each feedforward, each designed here (the multirate PTC's frame is the order of the
  model it inverts, ``T_r = n T_u``): "Proposed", the multirate PWM PTC on eq. (5.8) (n = 3);
  "Conventional 1" on eq. (5.5) (the rigid stage from the current reference, n = 2); "Conventional 2" on
  eq. (5.6) (with the ideal first-order current loop, n = 3); the vibration-suppression PTC that would
  include G_vib in its model (n = 5); and "Proposed + VSF", whose filter leaves the frame at n = 3, ``n_v T_u``
  shorter (Sec. 5.5: ``n_v = 2``, the order of the resonance mode);
- the pulse check: the space-vector pulses' volt-seconds against ``V_dc Delta T_alpha-beta`` over a grid of
  references in all six regions (:mod:`stage_cell.core.svm`), the largest relative error;
- the voltage the scenario's move asks (its largest q switching time as ``V_dc dT / T_u``) against the linear
  range ``V_dc / sqrt(2)``, and the stroke that range allows at the same positioning time (the feedforward is
  linear in the stroke).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from stage_cell.config import ConfigError, Section
from stage_cell.design import DesignResult


def run(spec: Section, plots_dir: Path | None) -> DesignResult:
    from stage_cell.core import feedforward as ffm
    from stage_cell.core.lifting import LiftingError
    from stage_cell.core.svm import svm_pulses, volt_seconds
    from stage_cell.core.vibration_filter import SecondOrderPair
    from stage_cell.design import spec_plant
    from stage_cell.engine.offline import run_offline
    from stage_cell.scenario import load_scenario

    spec.raw("description", "")
    plant_name, plant = spec_plant(spec, "nano_stage_pwm")
    current_loop_hz = spec.number("current_loop_hz", positive=True)
    scenario_name = spec.string("scenario")
    spec.done()

    p = plant.nominal_parameters
    T_u, v_dc = p["carrier_period_s"], p["V_dc_V"]
    model = plant.nominal
    assert model.resonance is not None
    pair = SecondOrderPair(*model.resonance)
    paths = {
        "proposed": ffm.SisoPath("y", "dT_q_s", *model.diagonal_models[("y", "dT_q_s")]),
        "conventional_1": ffm.current_reference_path(p, "y", None),  # eq. (5.5)
        "conventional_2": ffm.current_reference_path(p, "y", current_loop_hz),  # eq. (5.6)
        "vibration_suppression_ptc": ffm.SisoPath("y", "dT_q_s", *model.transfer_functions[("y", "dT_q_s")]),
    }
    holds = {"proposed": "pwm", "vibration_suppression_ptc": "pwm"}
    frames, unbuildable = {}, {}
    for name, path in paths.items():
        try:
            method = ffm.MultirateVSPTC(path, [], T_u, 7, "exact", 0.0, hold=holds.get(name, "zoh"))
            frames[name] = method.frame_ticks
        except LiftingError as exc:  # its frame is still its model's order; say why it was not built
            frames[name] = int(np.trim_zeros(np.asarray(path.denominator, dtype=float), "f").size - 1)
            unbuildable[name] = str(exc)
    frames["proposed_vsf"] = frames["proposed"]  # the VSF is a filter on u_o: the PTC's model and frame stay

    worst = 0.0
    for angle in np.linspace(0.0, 2 * math.pi, 361)[:-1]:
        for share in (0.05, 0.5, 0.999):
            r = share * T_u / math.sqrt(2)
            a, b = r * math.cos(angle), r * math.sin(angle)
            got = np.asarray(volt_seconds(svm_pulses(a, b, 0.0, T_u), v_dc))
            worst = max(worst, float(np.max(np.abs(got - v_dc * np.array([a, b])))) / (v_dc * r))

    scenario = load_scenario(scenario_name)
    if scenario.plants and next(iter(scenario.plants.values())).config.model != "nano_stage_pwm":
        raise ConfigError(spec.file, "scenario", f"{scenario_name} does not run an inverter-fed Nano-stage")
    run_result = run_offline(scenario)
    inputs = run_result.signals["inputs"][:, list(run_result.names["inputs"]).index("dT_q_s")]
    asked_v = v_dc * float(np.max(np.abs(inputs))) / T_u
    linear_v = v_dc / math.sqrt(2)
    reference = run_result.signals["reference"][:, 0]
    stroke = float(np.max(reference) - np.min(reference))

    data = {
        "plant": plant_name, "T_u_s": T_u, "V_dc_V": v_dc,
        "g_vib": {"resonance_hz": pair.resonance_hz, "anti_resonance_hz": pair.anti_resonance_hz,
                  "resonance_damping": pair.resonance_damping,
                  "anti_resonance_damping": pair.anti_resonance_damping},
        "frame_ticks": frames, "T_r_s": {k: v * T_u for k, v in frames.items()},
        "vsf_frame_saving_ticks": frames["vibration_suppression_ptc"] - frames["proposed_vsf"],
        "not_built": unbuildable,
        "pulse_check": {"max_relative_volt_seconds_error": worst, "references": 360 * 3},
        "voltage": {"scenario": scenario_name, "stroke_m": stroke, "asked_V": asked_v, "linear_range_V": linear_v,
                    "stroke_at_linear_range_m": stroke * linear_v / asked_v if asked_v else math.inf},
    }
    table = [
        f"G_vib (000 eq. (5.12)): resonance {pair.resonance_hz:.1f} Hz (zeta {pair.resonance_damping:.4f}), "
        f"anti-resonance {pair.anti_resonance_hz:.1f} Hz (zeta {pair.anti_resonance_damping:.4f})",
        f"frames T_r = n T_u at T_u = {T_u * 1e3:g} ms:",
        *(f"  {name:<28} n = {n}  T_r = {n * T_u * 1e3:.1f} ms"
          + (f"  (its order; not built: {unbuildable[name]})" if name in unbuildable else "")
          for name, n in frames.items()),
        f"  the VSF keeps the frame {data['vsf_frame_saving_ticks']} T_u shorter than the vibration-suppression PTC's "
        "(000 Sec. 5.5: n_v T_u)",
        f"pulse check: space-vector volt-seconds against V_dc dT_alpha-beta, {360 * 3} references in all six regions: "
        f"largest relative error {worst:.2e}",
        f"{scenario_name}: its {stroke * 1e6:.3g} um move asks {asked_v:.1f} V of the {linear_v:.1f} V linear range "
        f"V_dc / sqrt(2): at that positioning time the range allows "
        f"{data['voltage']['stroke_at_linear_range_m'] * 1e6:.2f} um",
    ]
    return DesignResult("", "", data, table)
