"""``stagecell design aflv_feedback``: AF/LV feedback of 000 Sec. 4.4 and 4.6.1 (Table 4.2).

For one attitude axis of an ``aflv_scan_stage`` plant file the spec builds the continuous
controller ``C(s) = C_PID(s) C_f(s)`` (eq. (4.16)-(4.18)), its multirate observer-regulator
realization (eq. (4.9)-(4.13), :func:`stage_cell.core.aflv.multirate_feedback`) and the single-rate
Tustin discretization of ``C(s)`` at ``T_y``, and reports for each loop the margins (the keys of
:class:`stage_cell.core.margins.Margins`), the bandwidth (the gain crossover) and ``|S|`` at a low
frequency (000: the three are "designed as low frequency characteristic of sensitivity function
corresponds"). The multirate and Tustin loops are broken at the measurement, sampled at ``T_y``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from stage_cell.config import ConfigError, Section
from stage_cell.core import aflv
from stage_cell.core.lti import StateSpace
from stage_cell.core.margins import lti_loop_margins
from stage_cell.design import DesignResult
from stage_cell.design import format_value as _fmt

LOOPS = ("continuous", "multirate", "singlerate_tustin")


def run(spec: Section, plots_dir: Path | None) -> DesignResult:
    from stage_cell.design import spec_plant

    spec.raw("description", "")
    plant_name, plant = spec_plant(spec, "aflv_scan_stage")
    from stage_cell.core.models import AFLV_AXES

    axis_name = spec.string("axis", choices=tuple(AFLV_AXES))
    periods = spec.section("periods")
    tick = periods.exact("T_u_s")
    output_period = periods.exact("T_y_s")
    periods.done()
    if tick <= 0 or output_period <= 0 or output_period % tick:
        raise spec.error("periods", f"T_y = {output_period} s must be a positive multiple of T_u = {tick} s")
    frame_ticks = int(output_period / tick)
    pole_hz = spec.number("pid_pole_hz", positive=True)
    sensitivity_hz = spec.number("sensitivity_check_hz", 1.0, positive=True)
    reference = spec.raw("reference", {}) or {}
    spec.done()

    axis = aflv.attitude_axis(plant.nominal_parameters, axis_name)
    try:
        design = aflv.feedback_designs(axis, pole_hz, float(tick), frame_ticks)
    except ValueError as exc:
        raise ConfigError(spec.file, "", str(exc)) from None
    loops = {key: _evaluate(loop, sensitivity_hz) for key, loop in design["loops"].items()}
    pid_num, pid_den = design["pid"]
    data = {
        "plant": plant_name,
        "axis": axis_name,
        "periods": {"T_u_s": float(tick), "T_y_s": float(output_period), "frame_ticks": frame_ticks,
                    "nyquist_hz": 0.5 / float(output_period)},
        "controller": {
            "pid_pole_hz": pole_hz,
            "b_c2": float(pid_num[0]), "b_c1": float(pid_num[1]), "b_c0": float(pid_num[2]),
            "a_c1": float(pid_den[1]),
            "regulator_poles_hz": _hz(design["regulator_poles"]),
            "observer_poles_hz": _hz(design["observer_poles"]),
        },
        "loops": loops,
        "sensitivity_check_hz": sensitivity_hz,
        "reference": reference,
    }
    plots = _plots(Path(plots_dir), design["loops"], axis_name) if plots_dir is not None else []
    return DesignResult(spec="", kind="", data=data, table=_table(data, reference), plots=plots)


def _evaluate(loop: StateSpace, sensitivity_hz: float) -> dict:
    margins, stability = lti_loop_margins(loop)
    response = complex(loop.frequency_response([sensitivity_hz])[0, 0, 0])
    out = margins.as_dict()
    out["bandwidth_hz"] = out["gain_crossover_hz"]
    out["sensitivity_db_at_check"] = 20.0 * math.log10(abs(1.0 / (1.0 + response)))
    poles = stability.poles
    radius = np.abs(poles) if loop.dt is not None else None
    out["largest_pole_radius"] = None if radius is None else float(np.max(radius))
    out["largest_pole_real_per_s"] = None if loop.dt is not None else float(np.max(poles.real))
    return out


def _plots(folder: Path, loops: dict[str, StateSpace], axis: str) -> list[Path]:
    """000 Fig. 4.7: the open loops and the sensitivity of the three designs (sampled ones up to Nyquist)."""
    from stage_cell import plotting
    from stage_cell.core.margins import loop_frequency_response

    f = np.logspace(-1, 3, 2000)
    fig, (ax_mag, ax_ph, ax_s) = plotting.figure(3, width=8.0)
    for key, loop in loops.items():
        grid = f if loop.dt is None else f[f < 0.5 / loop.dt]
        response = loop_frequency_response(loop, grid)
        style = "-" if loop.dt is None else "--"
        ax_mag.semilogx(grid, 20 * np.log10(np.abs(response)), style, label=key)
        ax_ph.semilogx(grid, np.degrees(np.unwrap(np.angle(response))), style, label=key)
        ax_s.semilogx(grid, 20 * np.log10(np.abs(1.0 / (1.0 + response))), style, label=key)
    ax_mag.axhline(0.0, color="k", lw=0.5)
    ax_ph.axhline(-180.0, color="k", lw=0.5)
    ax_mag.set_ylabel("|L| [dB]")
    ax_ph.set_ylabel("angle L [deg]")
    ax_s.set_ylabel("|S| [dB]")
    ax_s.set_xlabel("frequency [Hz]")
    ax_mag.set_title(f"AF/LV {axis}: loop at the measurement (000 Fig. 4.7)")
    for ax in (ax_mag, ax_ph, ax_s):
        ax.grid(True, which="both", lw=0.3)
    ax_mag.legend(fontsize=7)
    return [plotting.save(fig, folder / f"aflv_feedback_{axis}.png", dpi=110)]


def _hz(poles: np.ndarray) -> list[float]:
    return sorted(round(float(abs(p)) / (2.0 * math.pi), 6) for p in poles)


def _table(data: dict, reference: dict) -> list[str]:
    periods = data["periods"]
    lines = [
        f"axis {data['axis']} of {data['plant']}: T_u = {periods['T_u_s']:.6g} s, T_y = {periods['T_y_s']:.6g} s "
        f"({periods['frame_ticks']} T_u, Nyquist {periods['nyquist_hz']:.2f} Hz); C_PID on multiple poles at "
        f"{data['controller']['pid_pole_hz']:g} Hz",
        f"{'loop':<18} {'stable':<7} {'GM[dB]':>7} {'PM[deg]':>8} {'f_gc[Hz]':>9} "
        f"{'|S|@' + _fmt(data['sensitivity_check_hz'], 1) + 'Hz[dB]':>14}   {'000 Table 4.2 PM':>16}",
    ]
    for key, m in data["loops"].items():
        ref = reference.get(key, "")
        lines.append(
            f"{key:<18} {str(m['stable']):<7} {_fmt(m['gain_margin_db']):>7} {_fmt(m['phase_margin_deg']):>8} "
            f"{_fmt(m['gain_crossover_hz']):>9} {_fmt(m['sensitivity_db_at_check']):>14}   {str(ref):>16}"
        )
    return lines
