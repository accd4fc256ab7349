"""``stagecell design pmsm_robustness``: 000 Sec. 6.4.5 (Fig. 6.9-6.13) as numbers.

For the PMSM drive of Table 6.1 (:mod:`stage_cell.core.pmsm`; the spec's ``parameters``), the feedforward and
the feedback designed on it, and a true drive whose inertia is ``inertia_factor`` times the nominal one (the
text: J + 50 %), it reports:

- Fig. 6.9: eq. (6.16), ``|Delta i_0 / r|`` and ``|Delta u_0 / r|`` at 1, 10 and 100 Hz;
- Fig. 6.10: eq. (6.17), ``|w / Delta i_0|`` and ``|w / Delta u_0|`` with each speed PI (eq. (6.10), cancelling
  the mechanical pole; eq. (6.18)-(6.19), not): the value at 1 Hz, the peak and its frequency;
- Fig. 6.11: the largest speed error of the continuous tracking response, eq. (6.15), to a third-order speed
  profile (the spec's ``profile``: chosen);
- Fig. 6.12-6.13: the gain and phase margins of the speed loop with each PI, nominal and with the inertia error;
- Fig. 6.7 in the same continuous analysis: each feedforward parameter times each of ``feedforward_factors``
  (K_e tied to K_t), plant and feedback nominal, the largest speed error on the profile, and the parameters
  ranked by their worst one (the text: K_t, J, L, then robust to B and R; how L and B rank depends on the
  profile, which is chosen: the ranking is reported as it comes out, the profile is not tuned to the figure).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stage_cell.config import Section
from stage_cell.design import DesignResult, format_value

PIS = ("cancelling", "placed")


def run(spec: Section, plots_dir: Path | None) -> DesignResult:
    from stage_cell.core import pmsm

    spec.raw("description", "")
    table = spec.section("parameters")
    nominal = pmsm.PmsmParameters(**{name: table.number(name, positive=True) for name in (
        "L_H", "R_ohm", "J_kg_m2", "B_N_m_s_per_rad", "K_t_N_m_per_A", "K_e_V_s_per_rad")})
    table.done()
    current_hz = spec.number("current_loop_hz", positive=True)
    speed_hz = spec.number("speed_loop_hz", positive=True)
    factor = spec.number("inertia_factor", positive=True)
    damping = spec.number("damping", positive=True)
    factors = tuple(spec.numbers("feedforward_factors"))
    profile = spec.section("profile")
    final = profile.number("final_rad_per_s", positive=True)
    rise = profile.number("rise_s", positive=True)
    duration = profile.number("duration_s", positive=True)
    step = profile.number("step_s", positive=True)
    profile.done()
    check_period = spec.number("singlerate_check_period_s", positive=True)
    loop_check = spec.section("current_loop_check")
    check_hz = loop_check.number("bandwidth_hz", positive=True)
    carriers = tuple(loop_check.numbers("carriers_hz"))
    check_delay = loop_check.integer("delay_samples", 1, minimum=0)
    loop_check.done()
    spec.done()

    true = nominal.scaled(J=factor)
    frequencies = np.logspace(-1, 3, 4000)
    variations = pmsm.feedforward_input_variations(true, nominal, np.array([1.0, 10.0, 100.0]))
    times, reference = pmsm.cubic_speed_profile(final, rise, duration, step)
    per_pi = {}
    for speed_pi in PIS:
        perturbed = pmsm.speed_loop_analysis(true, nominal, current_hz, speed_hz, speed_pi, damping)
        exact = pmsm.speed_loop_analysis(nominal, nominal, current_hz, speed_hz, speed_pi, damping)
        per_pi[speed_pi] = {
            "from_current": pmsm.response_figures(perturbed.from_current, frequencies),
            "from_voltage": pmsm.response_figures(perturbed.from_voltage, frequencies),
            "max_speed_error_rad_per_s": pmsm.tracking_error(perturbed.tracking, times, reference),
            "max_speed_error_nominal_rad_per_s": pmsm.tracking_error(exact.tracking, times, reference),
            "margins": {"nominal": pmsm.loop_margins(exact.speed_loop),
                        "inertia_error": pmsm.loop_margins(perturbed.speed_loop)},
        }
    sensitivity = pmsm.feedforward_sensitivity(nominal, current_hz, speed_hz, factors, times, reference)
    worst = {key: max(errors) for key, errors in sensitivity.items()}
    singlerate = _singlerate_speed_inverse(nominal, check_period, final, rise, duration)
    current_poles = {f"{c:g}_hz": float(np.max(np.abs(pmsm.current_loop_poles(nominal, check_hz, 1.0 / c,
                                                                               check_delay))))
                     for c in carriers}
    data = {
        "singlerate_speed_inverse": singlerate,
        "current_loop_check": {"bandwidth_hz": check_hz, "delay_samples": check_delay,
                               "largest_pole_magnitude": current_poles,
                               "stable": {c: m < 1.0 for c, m in current_poles.items()}},
        "feedforward_factors": list(factors),
        "feedforward_sensitivity_rad_per_s": sensitivity,
        "ranking": sorted(worst, key=worst.get, reverse=True),
        "inertia_factor": factor, "current_loop_hz": current_hz, "speed_loop_hz": speed_hz,
        "input_variations": {kind: dict(zip(("1_hz", "10_hz", "100_hz"), map(float, values), strict=True))
                             for kind, values in variations.items()},
        "speed_pis": per_pi,
        "smaller_disturbance_response": min(PIS, key=lambda k: per_pi[k]["from_current"]["at_1_hz"]),
    }
    lines = [f"eq. (6.8) at {check_period * 1e6:g} us: the ZOH zero {singlerate['zero']:.6f}; a single-rate inverse "
             f"forced on the profile rings at the Nyquist frequency: {singlerate['ring_V']:.3g} V alternating "
             f"({singlerate['ring_relative']:.2g} of its input's range), {singlerate['ring_after_V']:.3g} V "
             f"{singlerate['after_s'] * 1e3:g} ms after the profile ends: refused, the speed loop takes the "
             "multirate PTC",
             f"the {check_hz:g} Hz current PI with {check_delay} sample(s) of delay: largest closed-loop pole "
             + ", ".join(f"{m:.4f} at {c.replace('_hz', ' Hz')} ({'stable' if m < 1 else 'UNSTABLE'})"
                         for c, m in current_poles.items()),
             f"J x {factor:g} (true) against the nominal drive; current loop {current_hz:g} Hz, speed loop "
             f"{speed_hz:g} Hz",
             "Fig. 6.9, eq. (6.16): |Delta i_0 / r| (A s/rad) and |Delta u_0 / r| (V s/rad) at 1 / 10 / 100 Hz: "
             + "; ".join(f"{kind} " + " / ".join(f"{v:.3g}" for v in values)
                         for kind, values in variations.items()),
             f"{'speed PI':<12} {'|w/di0| 1 Hz':>13} {'peak':>8} {'at Hz':>7} {'max err':>10} {'PM nom':>7} "
             f"{'PM J err':>8} {'GM J err':>8}"]
    for speed_pi, f in per_pi.items():
        c, m = f["from_current"], f["margins"]
        lines.append(f"{speed_pi:<12} {c['at_1_hz']:13.3f} {c['peak']:8.3f} {c['peak_hz']:7.2f} "
                     f"{f['max_speed_error_rad_per_s']:10.4g} {m['nominal']['phase_margin_deg']:7.1f} "
                     f"{m['inertia_error']['phase_margin_deg']:8.1f} "
                     f"{format_value(m['inertia_error']['gain_margin_db'], 1):>8}")
    lines.append(f"the smaller disturbance response (|w / Delta i_0| at 1 Hz): {data['smaller_disturbance_response']}")
    lines.append(f"Fig. 6.7, the feedforward designed on each parameter x {', '.join(f'{f:g}' for f in factors)} "
                 "(plant and feedback nominal), worst speed error (rad/s): "
                 + ", ".join(f"{key} {worst[key]:.3g}" for key in data["ranking"]))
    return DesignResult("", "", data, lines)


def _singlerate_speed_inverse(nominal: object, period_s: float, final: float, rise: float,
                              duration: float) -> dict[str, float]:
    """000 Sec. 6.4: what a single-rate inverse of eq. (6.8) would do (the cell's ``singlerate_ptc``, built with no
    margin). Its pole is the ZOH model's zero next to -1, so the input it computes on the profile (``r[k] =
    w_d[k+1]``) carries an alternating part, ``(u[k] - 2 u[k+1] + u[k+2]) / 4``, that decays by ``1 - |zero|`` per
    sample: the ringing the text warns of."""
    from stage_cell.core import pmsm
    from stage_cell.core.feedforward import SinglerateInverse

    (zero,) = pmsm.sampled_zeros(pmsm.drive_model(nominal, angle=False), pmsm.SPEED, period_s)
    times, reference = pmsm.cubic_speed_profile(final, rise, duration, period_s)
    inverse = SinglerateInverse(pmsm.speed_path(nominal), [], period_s, reference.size - 1, min_margin=0.0)
    u = inverse.frame({pmsm.SPEED: reference[:, None]}).inputs[:, 0]
    alternating = np.abs(u[:-2] - 2 * u[1:-1] + u[2:]) / 4
    after = min(0.1, duration - rise - 2 * period_s)
    late = times[:-3] >= rise + after
    return {"zero": float(zero.real), "ring_V": float(np.max(alternating)),
            "ring_relative": float(np.max(alternating) / np.ptp(u)),
            "ring_after_V": float(np.max(alternating[late])), "after_s": float(after)}
