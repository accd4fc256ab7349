"""``stagecell design`` kind ``peak_filter``: the data-based peak filter design of 003.

spec -> the data files (FRF of ``P`` and ``C``, scanning error regions; never the model) ->
:mod:`stage_cell.core.peak_filter` (problem (18)-(22), CCP (23)-(28), dichotomy on alpha,
independent constraint check, the constraints binding at the optimum (``binding``: slack and duals,
rho/eta against beta), stability from data) -> a :class:`~stage_cell.design.DesignResult`.
The validation then runs the scan scenario through the offline engine without and with the designed
filter in series with ``C_x`` (003 Sec. 4.4-4.5, Fig. 16-17) and compares the error spectra.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from stage_cell import plotting
from stage_cell.config import CONFIG_DIR, ConfigError, Section
from stage_cell.core import peak_filter as pf
from stage_cell.design import DesignResult

if TYPE_CHECKING:
    from stage_cell.scenario import Scenario

SOLVERS = ("CLARABEL", "SCS")


def _path(spec: Section, section: Section, key: str) -> Path:
    path = Path(section.string(key))
    path = path if path.is_absolute() else CONFIG_DIR / "designs" / path
    if not path.exists():
        raise section.error(key, f"file not found: {path}")
    return path


def _load(path: Path, keys: tuple[str, ...], spec: Section, key: str) -> dict:
    with np.load(path, allow_pickle=False) as data:
        missing = [k for k in keys if k not in data]
        if missing:
            raise spec.error(key, f"{path} lacks {missing}")
        return {k: data[k] for k in data.files}


@dataclasses.dataclass
class ProblemData:
    """Problem (18)-(22) of 003 built from the data files, with what the report needs besides it."""

    problem: pf.PeakFilterProblem
    P: np.ndarray
    C: np.ndarray
    sample_time_s: float
    period_s: float | None
    crossover_hz: float
    spectrum_frequency_hz: np.ndarray
    spectrum: np.ndarray
    error_abs: np.ndarray


def problem_from_data(
    frd: dict, scan: dict, axis_index: int, peak_frequency_hz: float, gain_margin_db: float,
    phase_margin_deg: float, beta_db: float, band: tuple[float, float] = (0.5, 2.0),
    implementation: str = "tustin_prewarp",
) -> ProblemData:
    """The data of 003 problem (18)-(22) for axis ``axis_index`` from the loaded ``frd`` and ``scan`` files.

    ``|d_l| = |1 + P_ll C_l| |e_l|`` (eq. (10) with the scan data of axis ``l`` only), ``|W_S| = alpha |d_l|``
    (eq. (12)); ``(sigma, r_m)`` from ``g_m, Phi_m`` (eq. (14)-(15)); ``lambda`` (eq. (16)) on the band
    ``band`` times ``f_c`` (Sec. 4.2); ``beta = 10^(beta_db/20)`` (eq. (22), Sec. 4.2).
    """
    f = np.asarray(frd["frequencies_hz"], dtype=float)
    P, C = np.asarray(frd["P"]), np.asarray(frd["C"])
    T_s = float(frd["sample_time_s"])
    loop = P[:, axis_index, axis_index] * C[:, axis_index]  # P_ll C_l
    spec_f, spec_e = pf.region_spectrum(scan["error_regions"], float(scan["sample_time_s"]))
    e_abs = np.interp(f, spec_f, spec_e)  # |e_l(j w_k)| from the averaged region spectra
    # eq. (10): d = S^{-1} e with S^{-1} = I + P C (no filter); the scan data hold axis l only,
    # so d_l = (1 + P_ll C_l) e_l.
    disturbance = np.abs(1.0 + loop) * e_abs
    sigma, r_m = pf.circle_condition(gain_margin_db, phase_margin_deg)
    f_c = pf.gain_crossover_hz(f, loop)
    lam = pf.gershgorin_lambda(f, pf.interaction_index(P), f_c, (band[0], band[1]))
    period = T_s if implementation == "tustin_prewarp" else None
    problem = pf.PeakFilterProblem(f, loop, disturbance, lam, 2 * math.pi * peak_frequency_hz, sigma, r_m,
                                   10 ** (beta_db / 20), pf.filter_frequency_points(f, peak_frequency_hz, period))
    return ProblemData(problem, P, C, T_s, period, f_c, spec_f, spec_e, e_abs)


def _peak_bin(freqs: np.ndarray, f0: float) -> int:
    return int(np.argmin(np.abs(freqs - f0)))


def _loop_eigenvalues(scenario: Scenario) -> np.ndarray:
    """Closed-loop eigenvalues of the simulated SISO loop (plant ZOH at T_u, servo controller at T_y = T_u)."""
    from stage_cell.core.discretize import zoh
    from stage_cell.scenario import build_servo

    if scenario.periods.n_y != 1 or scenario.truth_model.input_delay_ticks:
        raise ValueError("the loop eigenvalue check needs T_y = T_u and no dead time")
    plant = zoh(scenario.truth_model.system, scenario.periods.T_u)
    loop = build_servo(scenario).loops[0]
    c = loop.controller
    # The loop sees only the plant modes controllable from its input and observable at its sensor (PBH
    # test in modal coordinates); the other axes' open rigid-body modes of the SISO channel are neither
    # and stay at z = 1 whatever the controller.
    values, V = np.linalg.eig(plant.A)
    Bm = np.linalg.solve(V, plant.B)
    Cm = plant.C[list(loop.measured_index)] @ V
    seen = (np.abs(Cm).max(axis=0) * np.abs(Bm).max(axis=1)
            > 1e-12 * np.abs(Cm).max() * np.abs(Bm).max())
    Ap, Bp, Cp = np.diag(values[seen]), Bm[seen], Cm[:, seen]  # e = nominal - measured
    A = np.block([
        [Ap - Bp @ c.D @ Cp, Bp @ c.C],
        [-c.B @ Cp, c.A],
    ])
    return np.linalg.eigvals(A)


def _with_filter(scenario: Scenario, series_filter: dict) -> Scenario:
    """The scan scenario with the peak filter in series with its controller (003 eq. (1))."""
    from stage_cell.kinds.feedback import PeakFilterSpec

    peak = PeakFilterSpec(series_filter["frequency_hz"], series_filter["rho"], series_filter["eta"])
    return scenario.with_block(scenario.feedback.name, series_filter=peak)


def _scan(
    scenario: Scenario, series_filter: dict | None, axis: str, regions: dict,
) -> tuple[np.ndarray, np.ndarray]:
    from stage_cell.design.peak_filter_data import scan_regions
    from stage_cell.engine.offline import run_offline

    if series_filter is not None:
        scenario = _with_filter(scenario, series_filter)
    run = run_offline(scenario)
    error = (run.signals["reference"][:, run.names["reference"].index(axis)]
             - run.signals["measured"][:, run.names["measured"].index(axis)])
    return error, scan_regions(error, scenario.periods.T_u, regions["count"], regions["start_s"], regions["length_s"])


def run(spec: Section, plots_dir: Path | None) -> DesignResult:  # noqa: PLR0915 - 003 Sec. 4.2-4.5 step by step
    spec.raw("description", "")
    data_section = spec.section("data")
    frd_path, scan_path = _path(spec, data_section, "frd"), _path(spec, data_section, "scan_error")
    data_section.done()
    frd = _load(frd_path, ("frequencies_hz", "P", "C", "outputs", "sample_time_s"), spec, "data.frd")
    scan = _load(scan_path, ("error_regions", "sample_time_s", "axis"), spec, "data.scan_error")
    axes = [str(a) for a in frd["outputs"]]
    axis = spec.string("axis", choices=tuple(axes))
    if str(scan["axis"]) != axis:
        raise spec.error("axis", f"the scan error data are of axis {scan['axis']}, not {axis}")
    l = axes.index(axis)  # noqa: E741 - the paper's axis index l
    f0 = spec.number("peak_frequency_hz", positive=True)
    cond = spec.section("conditions")
    gm_db, phim = cond.number("gain_margin_db", positive=True), cond.number("phase_margin_deg", positive=True)
    beta_db = cond.number("beta_db", positive=True)
    beta = 10 ** (beta_db / 20)
    band = cond.numbers("gershgorin_band")
    if len(band) != 2 or not 0 < band[0] < band[1]:
        raise cond.error("gershgorin_band", f"expected [low, high] multiples of f_c, got {band}")
    cond.done()
    init = spec.section("initial")
    rho0, eta0 = init.number("rho", positive=True), init.number("eta", positive=True)
    init.done()
    alpha_section = spec.section("alpha")
    alpha_min, alpha_max = alpha_section.number("min", positive=True), alpha_section.number("max", positive=True)
    stop_ratio = alpha_section.number("stop_ratio", minimum=1.0)
    alpha_section.done()
    if not alpha_min < alpha_max:
        raise spec.error("alpha", f"min {alpha_min} must be below max {alpha_max}")
    solver = spec.string("solver", "CLARABEL", choices=SOLVERS)
    implementation = spec.string("implementation", "tustin_prewarp", choices=("tustin_prewarp", "continuous"))
    validation = spec.section("validation")
    scenario_path = _path(spec, validation, "scenario")
    regions_section = validation.section("scan_regions")
    regions = {"count": regions_section.integer("count", minimum=1), "start_s": regions_section.number("start_s"),
               "length_s": regions_section.number("length_s", positive=True)}
    regions_section.done()
    validation.done()
    spec.done()

    # ---- data (003 Sec. 4.2) ------------------------------------------------------------------
    built = problem_from_data(frd, scan, l, f0, gm_db, phim, beta_db, (band[0], band[1]), implementation)
    problem, P, C, T_s, period, f_c = built.problem, built.P, built.C, built.sample_time_s, built.period_s, \
        built.crossover_hz
    f, loop, disturbance, lam, sigma, r_m = (problem.frequencies_hz, problem.loop, problem.disturbance, problem.lam,
                                             problem.sigma, problem.r_m)
    spec_f, spec_e, e_abs = built.spectrum_frequency_hz, built.spectrum, built.error_abs

    # ---- optimization (003 eq. (18)-(28), Sec. 4.2) ------------------------------------------
    outcome = pf.design_peak_filter(problem, rho0, eta0, alpha_min, alpha_max, stop_ratio, solver)
    rho, eta, alpha = outcome.rho, outcome.eta, outcome.alpha

    # ---- independent check with the implemented filter's own frequency response ----------------
    if period is None:
        implemented = pf.peak_filter_continuous(f0, rho, eta)
    else:
        implemented = pf.peak_filter_discrete(f0, rho, eta, period)
    response = implemented.frequency_response(f)[:, 0, 0]
    check = pf.check_constraints(problem, alpha, rho, eta, response)
    binding = pf.binding_constraints(problem, outcome, response)
    check_initial = pf.check_constraints(problem, alpha_min, rho0, eta0)

    # ---- stability from the data (generalized Nyquist relative to the loop without F) ----------
    eye = np.eye(P.shape[1])
    F = np.ones((len(f), P.shape[1]), dtype=complex)
    F[:, l] = response
    det_with = np.linalg.det(eye + P * (C * F)[:, None, :])
    det_without = np.linalg.det(eye + P * C[:, None, :])
    mimo = pf.stability_from_data(det_with, det_without)
    siso = pf.stability_from_data(1 + loop * response, 1 + loop)

    # ---- validation: the scan through the offline engine, without and with F (Fig. 16-17) -----
    from stage_cell.scenario import load_scenario

    scenario = load_scenario(str(scenario_path))
    if abs(scenario.periods.T_y - T_s) > 1e-15 * T_s and period is not None:
        raise ConfigError(spec.file, "validation.scenario", f"T_y {scenario.periods.T_y} differs from the data's {T_s}")
    series_filter = {"kind": "peak", "frequency_hz": f0, "rho": rho, "eta": eta}
    error_wo, regions_wo = _scan(scenario, None, axis, regions)
    error_w, regions_w = _scan(scenario, series_filter, axis, regions)
    eig_wo = _loop_eigenvalues(scenario)
    eig_w = _loop_eigenvalues(_with_filter(scenario, series_filter))
    sf, amp_wo = pf.region_spectrum(regions_wo, scenario.periods.T_u)
    _, amp_w = pf.region_spectrum(regions_w, scenario.periods.T_u)
    k_peak = _peak_bin(sf, f0)
    reduction_db = 20 * math.log10(amp_w[k_peak] / amp_wo[k_peak])
    k0 = int(np.argmin(np.abs(f - f0)))
    predicted_db = 20 * math.log10(abs((1 + loop[k0]) / (1 + loop[k0] * response[k0])))  # eq. (29): S_w S^-1
    rms_wo, rms_w = float(np.sqrt(np.mean(regions_wo**2))), float(np.sqrt(np.mean(regions_w**2)))
    sim_stable = bool(np.max(np.abs(eig_w)) < 1.0)
    stable = mimo.stable and siso.stable and sim_stable

    data = {
        "axis": axis,
        "peak_frequency_hz": f0,
        "data": {"frd": str(frd_path), "scan_error": str(scan_path), "frequency_points": len(f),
                 "f_min_hz": float(f[0]), "f_max_hz": float(f[-1]), "sample_time_s": T_s,
                 "error_spectrum_max_hz": float(spec_f[np.argmax(spec_e)])},
        "conditions": {"gain_margin_db": gm_db, "phase_margin_deg": phim, "sigma": sigma, "r_m": r_m,
                       "beta": beta, "gain_crossover_hz": f_c, "gershgorin_band_hz": [band[0] * f_c, band[1] * f_c],
                       "lambda_max_in_band": float(lam.max()), "implementation": implementation},
        "initial": {"rho": rho0, "eta": eta0, "check": check_initial.as_dict()},
        "rho": rho, "eta": eta, "alpha": alpha, "alpha_ng": outcome.alpha_ng, "ratio": outcome.ratio,
        # the largest alpha for which the final filter still meets (19): alpha_ng is a verdict of the CCP step
        # from the operating point of its iteration, not a global bound
        "alpha_bound_of_final_filter": float(np.min(np.abs(1 + loop * response) / disturbance)),
        "peak_gain_db": 20 * math.log10(rho / eta),
        # which constraints bind at (alpha, rho, eta): slack <= tolerance (implemented filter's response),
        # cross-checked by the duals of the CCP solve that returned the point; rho/eta against beta (eq. (22))
        "binding": binding.as_dict(),
        "upper_bound_reached": outcome.upper_bound_reached,
        "iterations": [{**dataclasses.asdict(it), "ratio": it.ratio} for it in outcome.iterations],
        "solver": solver, "convex_solves": outcome.solves,
        "constraint_check": {**check.as_dict(), "alpha": alpha,
                             "filter_response": f"{implementation} state space of the designed filter"},
        "stability": {
            "stable": stable,
            "method": "data: winding of det(I+PCF)/det(I+PC) (MIMO) and (1+LF)/(1+L) (axis) must be 0, "
                      "given the loop without F is stable; simulation: eigenvalues of the sampled x loop",
            "mimo_data": mimo.as_dict(), "axis_data": siso.as_dict(),
            "simulated_loop": {"stable": sim_stable, "max_abs_eigenvalue": float(np.max(np.abs(eig_w))),
                               "max_abs_eigenvalue_without_filter": float(np.max(np.abs(eig_wo)))},
        },
        "spectrum": {"frequency_hz": float(sf[k_peak]), "before": float(amp_wo[k_peak]), "after": float(amp_w[k_peak]),
                     "reduction_db": reduction_db, "reduced": bool(amp_w[k_peak] < amp_wo[k_peak]),
                     "predicted_reduction_db": predicted_db, "rms_before": rms_wo, "rms_after": rms_w,
                     "scenario": str(scenario_path)},
    }
    table = _table(data)
    plots = _plots(plots_dir, data, problem, response, f, loop, lam, e_abs, sf, amp_wo, amp_w, error_wo, error_w,
                   scenario.periods.T_u, alpha) if plots_dir is not None else []
    return DesignResult("", "peak_filter", data, table, plots)


def _table(d: dict) -> list[str]:
    c = d["conditions"]
    lines = [
        f"axis {d['axis']}: peak filter at {d['peak_frequency_hz']} Hz (data: {d['data']['frequency_points']} points "
        f"{d['data']['f_min_hz']:g}-{d['data']['f_max_hz']:g} Hz; error spectrum max at "
        f"{d['data']['error_spectrum_max_hz']:.2f} Hz)",
        f"conditions: g_m {c['gain_margin_db']} dB, Phi_m {c['phase_margin_deg']} deg -> sigma {c['sigma']:.4f}, "
        f"r_m {c['r_m']:.4f}; beta {c['beta']:.3f}; f_c {c['gain_crossover_hz']:.2f} Hz, Gershgorin band "
        f"{c['gershgorin_band_hz'][0]:.2f}-{c['gershgorin_band_hz'][1]:.2f} Hz "
        f"(max lambda {c['lambda_max_in_band']:.3f})",
        f"initial: rho {d['initial']['rho']:g}, eta {d['initial']['eta']:g} (feasible: "
        f"{d['initial']['check']['all_satisfied']})",
        f"{'iter':>4} {'alpha':>12} {'result':>8} {'rho':>10} {'eta':>10} {'ccp':>4} {'ng/ok':>8}",
    ]
    for it in d["iterations"]:
        lines.append(f"{it['index']:>4} {it['alpha']:>12.6g} {'ok' if it['feasible'] else 'ng':>8} {it['rho']:>10.6f} "
                     f"{it['eta']:>10.6f} {it['ccp_steps']:>4} {it['ratio']:>8.4f}")
    chk = d["constraint_check"]
    s = d["stability"]
    sp = d["spectrum"]
    lines += [
        f"optimum: alpha {d['alpha']:.6g} (ng {d['alpha_ng']:.6g}, ratio {d['ratio']:.4f}), rho {d['rho']:.6f}, "
        f"eta {d['eta']:.6f}, peak gain {d['peak_gain_db']:.2f} dB ({d['convex_solves']} convex solves, {d['solver']})",
        _binding_line(d["binding"]),
        f"constraint check ({chk['frequency_points']} points, implemented filter): "
        f"{'all satisfied' if chk['all_satisfied'] else 'VIOLATED'}; worst "
        + ", ".join(f"{k} {v:.3g}" for k, v in chk["worst"].items()),
        f"stability: {'stable' if s['stable'] else 'NOT stable'} -- MIMO data {s['mimo_data']['winding_turns']:+.3f} "
        f"turns, axis data {s['axis_data']['winding_turns']:+.3f} turns, simulated loop max|z| "
        f"{s['simulated_loop']['max_abs_eigenvalue']:.6f}",
        f"scan error at {sp['frequency_hz']:.2f} Hz: {sp['before']:.3e} -> {sp['after']:.3e} m "
        f"({sp['reduction_db']:+.2f} dB; predicted by eq. (29) {sp['predicted_reduction_db']:+.2f} dB); "
        f"RMS {sp['rms_before']:.3e} -> {sp['rms_after']:.3e} m",
    ]
    return lines


def _binding_line(b: dict) -> str:
    """``binding at the optimum: ...`` for the table."""
    def name(part: str) -> str:
        where = b["slack_frequency_hz"].get(part)
        return f"{part} at {where:.2f} Hz" if where is not None else part

    r = b["beta_ratio"]
    return (f"binding at the optimum (slack <= {b['tolerance']:g}): " + (", ".join(map(name, b["active"])) or "none")
            + f" (by dual > {b['dual_tolerance']:g}: "
            + (", ".join(b["active_by_dual"]) if b["active_by_dual"] is not None else "no solve") + "); "
            + f"rho/eta {r['rho_over_eta']:.4f} = {r['rho_over_eta_db']:.3f} dB vs beta {r['beta_db']:.3f} dB "
            + f"({r['excess_db']:+.3f} dB, {'binding' if r['binding'] else 'not binding'}); "
            + f"alpha limited by {b['alpha_range']['limited_by']}")


def _plots(plots_dir: Path, d: dict, problem: pf.PeakFilterProblem, response: np.ndarray, f: np.ndarray,
           loop: np.ndarray, lam: np.ndarray, e_abs: np.ndarray, sf: np.ndarray, amp_wo: np.ndarray,
           amp_w: np.ndarray, error_wo: np.ndarray, error_w: np.ndarray, T_u: float, alpha: float) -> list[Path]:
    plots_dir = Path(plots_dir)
    out = []
    lf = loop * response
    # Bode: filter and open loop
    fig, (ax1, ax2) = plotting.figure(2, width=7.0, sharex=True)
    for values, label in ((response, "F (peak filter)"), (loop, "P_xx C_x"), (lf, "P_xx C_x F")):
        ax1.semilogx(f, 20 * np.log10(np.abs(values)), label=label)
        ax2.semilogx(f, np.degrees(np.angle(values)), label=label)
    ax1.set_ylabel("magnitude [dB]")
    ax2.set_ylabel("phase [deg]")
    ax2.set_xlabel("frequency [Hz]")
    ax1.legend()
    ax1.grid(True, which="both")
    ax2.grid(True, which="both")
    ax1.set_title(f"peak filter rho={d['rho']:.5f}, eta={d['eta']:.5f} at {d['peak_frequency_hz']} Hz")
    out.append(plotting.save(fig, plots_dir / "peak_filter_bode.png", dpi=110))
    # Nyquist with the circle condition and the Gershgorin bands (003 Fig. 6, 14)
    fig, (ax,) = plotting.figure(1, 4.8, width=6.0)
    theta = np.linspace(0, 2 * np.pi, 400)
    ax.plot(-problem.sigma + problem.r_m * np.cos(theta), problem.r_m * np.sin(theta), "k--", label="circle condition")
    ax.plot(loop.real, loop.imag, label="without F")
    ax.plot(lf.real, lf.imag, label="with F")
    for k in np.nonzero(lam > 0)[0][::25]:
        r = lam[k] * abs(lf[k])
        ax.plot(lf[k].real + r * np.cos(theta), lf[k].imag + r * np.sin(theta), color="tab:green", lw=0.5)
    ax.plot([-1], [0], "r+", ms=12)
    ax.set_xlim(-3, 1)
    ax.set_ylim(-3, 1)
    ax.set_aspect("equal")
    ax.grid(True)
    ax.legend(loc="lower right")
    ax.set_title("Nyquist (x axis), Gershgorin bands in green")
    out.append(plotting.save(fig, plots_dir / "peak_filter_nyquist.png", dpi=110))
    # sensitivity and weighting (003 Fig. 13)
    fig, (ax,) = plotting.figure(1, 2.8, width=7.0)
    ax.semilogx(f, 20 * np.log10(np.abs(1 / (1 + loop))), label="S without F")
    ax.semilogx(f, 20 * np.log10(np.abs(1 / (1 + lf))), label="S with F")
    ax.semilogx(f, -20 * np.log10(alpha * problem.disturbance), "k--", label="1/W_S (alpha opt)")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("[dB]")
    ax.grid(True, which="both")
    ax.legend()
    out.append(plotting.save(fig, plots_dir / "peak_filter_sensitivity.png", dpi=110))
    # error spectra before / after (003 Fig. 17)
    fig, (ax,) = plotting.figure(1, 2.8, width=7.0)
    ax.plot(sf, amp_wo, label="w/o peak filter")
    ax.plot(sf, amp_w, label="w/ peak filter")
    ax.axvspan(d["peak_frequency_hz"] - 0.5, d["peak_frequency_hz"] + 0.5, color="0.9")
    ax.set_xlim(0, 30)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("amplitude [m]")
    ax.grid(True)
    ax.legend()
    out.append(plotting.save(fig, plots_dir / "peak_filter_error_spectrum.png", dpi=110))
    # time response (003 Fig. 16)
    fig, (ax,) = plotting.figure(1, 2.8, width=7.0)
    t = np.arange(len(error_wo)) * T_u
    ax.plot(t, error_wo, label="w/o peak filter", lw=0.6)
    ax.plot(t, error_w, label="w/ peak filter", lw=0.6)
    ax.set_ylim(-5 * d["spectrum"]["rms_before"], 5 * d["spectrum"]["rms_before"])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("x error [m]")
    ax.grid(True)
    ax.legend()
    out.append(plotting.save(fig, plots_dir / "peak_filter_error_time.png", dpi=110))
    return out
