"""Loop margins: gain, gain-reduction and phase margins of a SISO loop, and its closed-loop stability.

A loop is the transfer ``L`` seen when the feedback is broken at one point (here: the plant
input), closed by unity negative feedback ``u = -L u``. It is given either as frequency-response
data (an array, or a function of the frequency in Hz) or as a :class:`~stage_cell.core.lti.StateSpace`
plus a dead time: ``e^{-s T_d}`` exactly in the frequency response of a continuous loop (as 000
Sec. 8.5 evaluates Table 8.2), ``z^{-N}`` for a sampled loop.

Definitions (for a closed-loop stable loop):

* **gain margin** -- the smallest gain *increase* ``k > 1`` for which ``k L`` is unstable. The
  Nyquist locus crosses the negative real axis at ``-r``; ``k L`` changes its encirclement count
  when ``-1/k`` passes a crossing, so ``GM = 1 / max{r < 1}`` (``inf`` without such a crossing).
* **gain reduction margin** -- where the loop is conditionally stable (a crossing with ``r > 1``),
  the smallest gain *reduction* that destabilizes: ``GRM = min{r > 1}``, reported as a positive
  number of dB (a reduction by that many dB destabilizes). ``None`` when there is no such crossing.
* **phase margin** -- the smallest phase change (lag or lead) that destabilizes:
  ``min_i |wrap(angle L(j w_ci) + 180 deg)|`` over the gain crossovers ``|L(j w_ci)| = 1``
  (``inf`` without a crossover).

For a loop that is not stable these quantities are not robustness margins; :func:`loop_margins`
then reports the classical signed values (the phase crossing with ``|L|`` nearest to 1, the gain
crossover with the smallest wrapped phase distance), so that a table shows how far it is off.

Stability (:func:`closed_loop_stability`) comes from the closed-loop poles: for a continuous loop
the dead time is replaced by a high-order Pade approximation (a cascade of low-order sections),
for a sampled loop it is exact (``N`` delay states). Closed-loop modes that are uncontrollable or
unobservable from the break point (an exact pole-zero cancellation, such as the undamped resonance
cancelled by self resonance cancellation, 000 eq. (8.36)) do not decide the input-output
(Nyquist) stability; they are reported separately as hidden modes.

Public API: :class:`Margins`, :func:`loop_margins`, :func:`lti_loop_margins`,
:class:`ClosedLoopStability`, :func:`closed_loop_stability`, :func:`delay_system`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq

from stage_cell.core.lti import StateSpace, series

Response = Callable[[float], complex]

# A refined phase crossing must have |sin(angle L)| below this (else it was a jump through a pole).
_CROSSING_SIN_TOL = 1e-6
# A closed-loop pole within this relative distance of an open-loop pole is a hidden mode.
_HIDDEN_RTOL = 1e-6
# Phase crossings need |sin(angle L)| above this on both sides (rounding noise near w -> 0 is not a crossing).
_SIN_NOISE = 1e-9


@dataclass(frozen=True)
class Margins:
    """Margins of one loop; :meth:`as_dict` is the JSON form of ``stagecell design``.

    Attributes
    ----------
    stable : bool
        Closed-loop (input-output) stability of the loop with unity negative feedback.
    gain_margin_db : float
        Smallest destabilizing gain increase in dB (``inf`` if none).
    gain_reduction_margin_db : float or None
        Smallest destabilizing gain reduction in dB (positive) where conditionally stable, else ``None``.
    phase_margin_deg : float
        Smallest destabilizing phase change in degrees (``inf`` without a gain crossover).
    gain_crossover_hz : float or None
        Gain crossover at which the phase margin is attained.
    phase_crossover_hz : float or None
        Phase crossover at which the gain margin is attained.
    phase_crossings : tuple of (float, float)
        Every crossing of the negative real axis as ``(frequency_hz, |L|)``.
    gain_crossings : tuple of (float, float)
        Every gain crossover as ``(frequency_hz, angle L in degrees, wrapped to (-180, 180])``.
    """

    stable: bool
    gain_margin_db: float
    gain_reduction_margin_db: float | None
    phase_margin_deg: float
    gain_crossover_hz: float | None
    phase_crossover_hz: float | None
    phase_crossings: tuple[tuple[float, float], ...] = field(default=(), compare=False)
    gain_crossings: tuple[tuple[float, float], ...] = field(default=(), compare=False)

    def as_dict(self) -> dict:
        """``{"stable", "gain_margin_db", "gain_reduction_margin_db", "phase_margin_deg",
        "gain_crossover_hz", "phase_crossover_hz"}`` with ``float('inf')`` for infinite margins."""
        return {
            "stable": bool(self.stable),
            "gain_margin_db": float(self.gain_margin_db),
            "gain_reduction_margin_db": (
                None if self.gain_reduction_margin_db is None else float(self.gain_reduction_margin_db)
            ),
            "phase_margin_deg": float(self.phase_margin_deg),
            "gain_crossover_hz": None if self.gain_crossover_hz is None else float(self.gain_crossover_hz),
            "phase_crossover_hz": None if self.phase_crossover_hz is None else float(self.phase_crossover_hz),
        }


def _wrap_deg(angle_deg: float) -> float:
    """Angle wrapped to (-180, 180]."""
    wrapped = math.fmod(angle_deg + 180.0, 360.0)
    if wrapped <= 0:
        wrapped += 360.0
    return wrapped - 180.0


def _interp_complex(f0: float, f1: float, l0: complex, l1: complex, f: float) -> complex:
    """Log-frequency interpolation of magnitude (in log) and unwrapped phase between two samples."""
    t = (math.log(f) - math.log(f0)) / (math.log(f1) - math.log(f0)) if f1 != f0 else 0.0
    a0, a1 = np.angle(l0), np.angle(l1)
    a1 = a0 + (a1 - a0 + np.pi) % (2 * np.pi) - np.pi
    mag = math.exp((1 - t) * math.log(abs(l0)) + t * math.log(abs(l1)))
    return mag * complex(math.cos((1 - t) * a0 + t * a1), math.sin((1 - t) * a0 + t * a1))


def loop_margins(
    frequency_hz: ArrayLike,
    loop_response: ArrayLike | Response,
    stable: bool,
    nyquist_hz: float | None = None,
) -> Margins:
    """Margins of a SISO loop from its frequency response.

    Parameters
    ----------
    frequency_hz : array_like
        Increasing positive frequencies in Hz covering every crossing (a grid dense enough that
        consecutive crossings are separated by at least one sample).
    loop_response : array_like or callable
        ``L(j 2 pi f)`` at ``frequency_hz`` (complex array), or a function ``f_hz -> L`` that is
        evaluated on the grid and then used to refine each crossing to machine precision. With an
        array the crossings are interpolated (log magnitude and phase, linear in log frequency).
    stable : bool
        Closed-loop stability (e.g. from :func:`closed_loop_stability`); decides the meaning of the
        margins (module docstring).
    nyquist_hz : float, optional
        For a sampled loop: the Nyquist frequency, where ``L`` is real; if ``L`` is negative there,
        that point is a crossing of the negative real axis too (evaluated when ``loop_response``
        is callable).

    Returns
    -------
    Margins
    """
    f = np.asarray(frequency_hz, dtype=float)
    if f.ndim != 1 or f.size < 2 or np.any(np.diff(f) <= 0) or f[0] <= 0:
        raise ValueError("frequency_hz must be an increasing 1-D array of positive frequencies")
    func = loop_response if callable(loop_response) else None
    values = np.array([func(fk) for fk in f]) if func else np.asarray(loop_response, dtype=complex)
    if values.shape != f.shape:
        raise ValueError(f"loop_response has shape {values.shape}, frequency_hz {f.shape}")
    finite = np.isfinite(values) & (values != 0)
    f, values = f[finite], values[finite]

    phase_crossings: list[tuple[float, float]] = []
    gain_crossings: list[tuple[float, float]] = []
    log_mag = np.log(np.abs(values))
    sin_phase = values.imag / np.abs(values)
    for i in range(f.size - 1):
        f0, f1, l0, l1 = f[i], f[i + 1], values[i], values[i + 1]
        # gain crossover: log|L| changes sign
        if log_mag[i] == 0.0 or log_mag[i] * log_mag[i + 1] < 0:
            if func:
                fc = f0 if log_mag[i] == 0.0 else brentq(lambda x: math.log(abs(func(x))), f0, f1, xtol=1e-12 * f0)
                lc = func(fc)
            else:
                t = log_mag[i] / (log_mag[i] - log_mag[i + 1]) if log_mag[i] != log_mag[i + 1] else 0.0
                fc = math.exp(math.log(f0) + t * (math.log(f1) - math.log(f0)))
                lc = _interp_complex(f0, f1, l0, l1, fc)
            gain_crossings.append((float(fc), _wrap_deg(math.degrees(np.angle(lc)))))
        # phase crossover: the locus crosses the real axis (sin of the phase changes sign) on the negative side
        if sin_phase[i] * sin_phase[i + 1] < 0 and min(abs(sin_phase[i]), abs(sin_phase[i + 1])) > _SIN_NOISE:
            if func:
                fp = brentq(lambda x: (lambda v: v.imag / abs(v))(func(x)), f0, f1, xtol=1e-12 * f0)
                lp = func(fp)
            else:
                t = sin_phase[i] / (sin_phase[i] - sin_phase[i + 1])
                fp = math.exp(math.log(f0) + t * (math.log(f1) - math.log(f0)))
                lp = _interp_complex(f0, f1, l0, l1, fp)
                lp = complex(-abs(lp), 0.0) if lp.real < 0 else lp
            if not np.isfinite(lp) or lp == 0:
                continue
            if lp.real < 0 and abs(lp.imag) <= _CROSSING_SIN_TOL * abs(lp):
                phase_crossings.append((float(fp), float(abs(lp))))
    if nyquist_hz is not None and func is not None:
        ln = func(nyquist_hz)
        if np.isfinite(ln) and ln.real < 0 and not any(abs(fp - nyquist_hz) < 1e-9 * nyquist_hz
                                                        for fp, _ in phase_crossings):
            phase_crossings.append((float(nyquist_hz), float(abs(ln))))

    return _margins_from_crossings(stable, phase_crossings, gain_crossings)


def _margins_from_crossings(
    stable: bool, phase_crossings: list[tuple[float, float]], gain_crossings: list[tuple[float, float]]
) -> Margins:
    gm_db, grm_db, pc_hz = math.inf, None, None
    pm_deg, gc_hz = math.inf, None
    if stable:
        below = [(r, fp) for fp, r in phase_crossings if r < 1.0]
        above = [(r, fp) for fp, r in phase_crossings if r > 1.0]
        if below:
            r, pc_hz = max(below)
            gm_db = -20.0 * math.log10(r)
        if above:
            grm_db = 20.0 * math.log10(min(above)[0])
        if gain_crossings:
            pm_abs, gc_hz = min((abs(_wrap_deg(a + 180.0)), fc) for fc, a in gain_crossings)
            pm_deg = pm_abs
    else:
        if phase_crossings:
            r, pc_hz = min(((r, fp) for fp, r in phase_crossings), key=lambda item: abs(math.log(item[0])))
            gm_db = -20.0 * math.log10(r)
        if gain_crossings:
            pm_signed, gc_hz = min(((_wrap_deg(a + 180.0), fc) for fc, a in gain_crossings),
                                   key=lambda item: abs(item[0]))
            pm_deg = pm_signed
    return Margins(
        stable=bool(stable), gain_margin_db=gm_db, gain_reduction_margin_db=grm_db, phase_margin_deg=pm_deg,
        gain_crossover_hz=gc_hz, phase_crossover_hz=pc_hz,
        phase_crossings=tuple(phase_crossings), gain_crossings=tuple(gain_crossings),
    )


# --------------------------------------------------------------------------------------------------
# LTI loops with dead time
# --------------------------------------------------------------------------------------------------


def delay_system(dead_time_s: float, dt: float | None = None, pade_order: int = 12) -> StateSpace:
    """The dead time ``e^{-s T_d}`` as a state-space system.

    Parameters
    ----------
    dead_time_s : float
        Dead time in seconds (> 0).
    dt : float or None
        ``None``: continuous, a Pade approximation of total order ``pade_order`` built as a cascade
        of third-order sections of ``T_d / (pade_order / 3)`` each (well conditioned, accurate in
        phase up to about ``w T_d ~ pade_order``). A sample time: the exact ``z^{-N}``,
        ``N = T_d / dt`` (which must be an integer to 1e-9).
    pade_order : int
        Total Pade order for the continuous case (rounded up to a multiple of 3).
    """
    if not dead_time_s > 0:
        raise ValueError(f"dead time must be > 0, got {dead_time_s}")
    if dt is not None:
        ratio = dead_time_s / dt
        n = round(ratio)
        if abs(ratio - n) > 1e-9 * max(1.0, ratio):
            raise ValueError(f"dead time {dead_time_s} s is not a multiple of the sample time {dt} s")
        A = np.eye(n, k=-1)
        B = np.zeros((n, 1))
        B[0, 0] = 1.0
        C = np.zeros((1, n))
        C[0, -1] = 1.0
        return StateSpace(A, B, C, [[0.0]], dt)
    from scipy.signal import tf2ss

    sections = max(1, math.ceil(pade_order / 3))
    tau = dead_time_s / sections
    # third-order Pade of e^{-s tau}: (1 - x/2 + x^2/10 - x^3/120) / (1 + x/2 + x^2/10 + x^3/120), x = s tau
    num = np.array([-tau**3 / 120, tau**2 / 10, -tau / 2, 1.0])
    den = np.array([tau**3 / 120, tau**2 / 10, tau / 2, 1.0])
    A1, B1, C1, D1 = tf2ss(num / den[0], den / den[0])
    section = StateSpace(A1, B1, C1, D1)
    out = section
    for _ in range(sections - 1):
        out = series(out, section)
    return out


@dataclass(frozen=True)
class ClosedLoopStability:
    """Closed-loop poles of ``u = -L u`` and what they say.

    Attributes
    ----------
    poles : ndarray
        All closed-loop eigenvalues (``s`` in 1/s, or ``z``).
    hidden : ndarray
        Those among the poles on or outside the stability boundary that are uncontrollable or
        unobservable from the break point (exactly cancelled modes; they keep their open-loop value).
    stable : bool
        Input-output stability at the break point (the Nyquist criterion's answer): every pole that
        is not hidden lies strictly inside the stability region.
    internally_stable : bool
        Every pole, hidden ones included, strictly inside.
    """

    poles: np.ndarray
    hidden: np.ndarray
    stable: bool
    internally_stable: bool


def closed_loop_stability(
    loop: StateSpace, dead_time_s: float = 0.0, pade_order: int = 12, tolerance: float = 1e-9
) -> ClosedLoopStability:
    """Stability of the SISO loop ``loop`` (times the dead time) closed by unity negative feedback.

    Parameters
    ----------
    loop : StateSpace
        SISO loop transfer ``L`` (continuous or discrete), without the dead time.
    dead_time_s : float
        Dead time in series (Pade for a continuous loop, exact delay states for a discrete one).
    pade_order : int
        See :func:`delay_system`.
    tolerance : float
        A pole counts as stable if ``Re s < -tolerance * max(1, |s|)`` (continuous) or
        ``|z| < 1 - tolerance`` (discrete).
    """
    if loop.n_inputs != 1 or loop.n_outputs != 1:
        raise ValueError(f"the loop must be SISO, got {loop.n_outputs}x{loop.n_inputs}")
    if dead_time_s < 0:
        raise ValueError(f"dead time must be >= 0, got {dead_time_s}")
    full = series(delay_system(dead_time_s, loop.dt, pade_order), loop) if dead_time_s > 0 else loop
    gain = 1.0 + full.D[0, 0]
    if abs(gain) < 1e-14:
        raise ValueError("1 + L(infinity) = 0: the closed loop is not proper")
    A_cl = full.A - full.B @ full.C / gain
    poles = np.linalg.eigvals(A_cl) if A_cl.size else np.zeros(0, dtype=complex)
    if loop.dt is None:
        inside = poles.real < -tolerance * np.maximum(1.0, np.abs(poles))
    else:
        inside = np.abs(poles) < 1.0 - tolerance
    open_poles = np.linalg.eigvals(full.A) if full.A.size else np.zeros(0, dtype=complex)
    hidden = [p for p, ok in zip(poles, inside, strict=True) if not ok and _is_hidden(p, open_poles)]
    visible_bad = int(np.count_nonzero(~inside)) - len(hidden)
    return ClosedLoopStability(
        poles=poles, hidden=np.array(hidden, dtype=complex), stable=visible_bad == 0,
        internally_stable=bool(np.all(inside)),
    )


def _is_hidden(pole: complex, open_loop_poles: np.ndarray) -> bool:
    """A closed-loop pole that is also an open-loop pole is a hidden (cancelled) mode.

    Feedback moves every mode that is controllable and observable from the break point: its
    closed-loop poles are the zeros of ``1 + L``, which cannot be poles of ``L``. A closed-loop
    eigenvalue equal (to ``_HIDDEN_RTOL``) to an open-loop eigenvalue is therefore a mode the loop
    does not see (e.g. an exactly cancelled resonance).
    """
    if open_loop_poles.size == 0:
        return False
    return bool(np.min(np.abs(open_loop_poles - pole)) <= _HIDDEN_RTOL * max(1.0, abs(pole)))


def loop_frequency_response(loop: StateSpace, frequency_hz: ArrayLike, dead_time_s: float = 0.0) -> np.ndarray:
    """``L(j w) e^{-j w T_d}`` (continuous, exact dead time) or ``L(e^{j w T}) e^{-j w T_d}`` (discrete).

    A frequency exactly at a pole on the stability boundary gives ``inf``.
    """
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    points = 2j * np.pi * f
    if loop.dt is not None:
        points = np.exp(points * loop.dt)
    n = loop.n_states
    out = np.empty(f.size, dtype=complex)
    if n == 0:
        out[:] = loop.D[0, 0]
    else:
        stacked = points[:, None, None] * np.eye(n)[None] - loop.A[None]
        try:
            x = np.linalg.solve(stacked, np.broadcast_to(loop.B, (f.size, n, 1)))
            out[:] = (loop.C[None] @ x)[:, 0, 0] + loop.D[0, 0]
        except np.linalg.LinAlgError:
            for k in range(f.size):
                try:
                    out[k] = (loop.C @ np.linalg.solve(stacked[k], loop.B))[0, 0] + loop.D[0, 0]
                except np.linalg.LinAlgError:
                    out[k] = complex(np.inf, 0.0)
    return out * np.exp(-2j * np.pi * f * dead_time_s)


def default_frequency_grid(loop: StateSpace, points_per_decade: int = 400) -> np.ndarray:
    """A log grid over the loop's dynamics, denser around its lightly damped poles and zeros.

    Continuous: from 1/100 of the slowest nonzero pole (at most 1e-3 Hz) to 100 times the fastest
    (at least 1 kHz). Discrete: up to just below the Nyquist frequency.
    """
    eig = np.linalg.eigvals(loop.A) if loop.n_states else np.zeros(0)
    if loop.dt is not None:
        eig = np.log(eig[np.abs(eig) > 1e-12].astype(complex)) / loop.dt
    if eig.size:
        eig = eig[np.abs(eig) > 1e-6 * max(1.0, float(np.max(np.abs(eig))))]
    freqs = np.abs(eig) / (2 * np.pi)
    lo = max(1e-4, min(1e-3, float(freqs.min()) / 100)) if freqs.size else 1e-3
    if loop.dt is not None:
        hi = 0.5 / loop.dt * (1 - 1e-9)
    else:
        hi = max(1e3, 100 * float(freqs.max())) if freqs.size else 1e3
    decades = math.log10(hi / lo)
    grid = [np.logspace(math.log10(lo), math.log10(hi), int(decades * points_per_decade) + 1)]
    for p in eig:
        zeta = -p.real / abs(p)
        if abs(zeta) < 0.2 and p.imag > 0:
            width = max(abs(zeta), 1e-4)
            f0 = abs(p) / (2 * np.pi)
            offsets = np.geomspace(1e-3, 30.0, 120)
            grid.append(f0 * (1 + width * np.concatenate([-offsets[::-1], offsets])))
    f = np.unique(np.concatenate(grid))
    return f[(f >= lo) & (f <= hi)]


def lti_loop_margins(
    loop: StateSpace,
    dead_time_s: float = 0.0,
    frequency_hz: ArrayLike | None = None,
    pade_order: int = 12,
) -> tuple[Margins, ClosedLoopStability]:
    """Margins and closed-loop stability of an LTI loop with a dead time.

    The frequency response uses the exact dead time; stability comes from
    :func:`closed_loop_stability` (Pade for continuous loops, delay states for discrete ones).

    Parameters
    ----------
    loop : StateSpace
        SISO loop transfer without the dead time, continuous or discrete.
    dead_time_s : float
        Dead time in series with the loop.
    frequency_hz : array_like, optional
        Frequency grid; :func:`default_frequency_grid` if omitted. Crossings are refined on the
        exact response.
    pade_order : int
        Pade order for the continuous stability test.

    Returns
    -------
    (Margins, ClosedLoopStability)
    """
    grid = default_frequency_grid(loop) if frequency_hz is None else np.asarray(frequency_hz, dtype=float)
    stability = closed_loop_stability(loop, dead_time_s, pade_order)
    T = loop.dt

    def response(f_hz: float) -> complex:
        return complex(loop_frequency_response(loop, [f_hz], dead_time_s)[0])

    values = loop_frequency_response(loop, grid, dead_time_s)
    lookup = dict(zip(grid.tolist(), values.tolist(), strict=True))

    def cached(f_hz: float) -> complex:
        value = lookup.get(f_hz)
        return response(f_hz) if value is None else value

    margins = loop_margins(grid, cached, stability.stable, nyquist_hz=None if T is None else 0.5 / T)
    return margins, stability


__all__ = [
    "ClosedLoopStability",
    "Margins",
    "closed_loop_stability",
    "default_frequency_grid",
    "delay_system",
    "lti_loop_margins",
    "loop_frequency_response",
    "loop_margins",
]
