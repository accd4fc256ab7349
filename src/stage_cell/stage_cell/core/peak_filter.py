"""Frequency-response-data-based peak filter design by convex optimization (003).

Everything here works on frequency response data only (003 Sec. 3, "Requirement 1"): the MIMO
plant ``P(j w_k)`` (003 eq. (2)), the fixed diagonal controller ``C(j w_k)`` (eq. (3)) and the
output-disturbance spectrum ``d(j w_k)`` estimated from a scan, eq. (10). No model is used.

* :func:`peak_filter_continuous`, :func:`peak_filter_discrete`, :func:`filter_numerator`,
  :func:`filter_denominator` -- the peak filter ``F = F_n(rho) / F_d(eta)`` of 003 eq. (1), (4).
* :func:`circle_condition` -- centre ``-sigma`` and radius ``r_m`` of the gain/phase-margin circle,
  003 eq. (14)-(15).
* :func:`interaction_index`, :func:`gershgorin_lambda` -- the DNA interaction index of eq. (16)
  and its restriction to ``f_c/2 <= f < 2 f_c`` (003 Sec. 4.2).
* :class:`PeakFilterProblem` -- the data of problem (18)-(22) for one axis ``l``.
* :func:`check_constraints` -- an independent check (plain numpy, the unmultiplied forms (19)-(22))
  of every constraint at every frequency point for a given filter response.
* :class:`LinearizedProblem` -- the concave-convex-procedure step: constraints multiplied by
  ``|F_d|`` (eq. (23)-(25)) and their concave parts linearized at the previous point (eq. (26)-(28)),
  a convex second-order-cone program in cvxpy (open solvers Clarabel or SCS in place of the
  paper's YALMIP + MOSEK).
* :func:`design_peak_filter` -- the dichotomy on ``alpha`` (003 Sec. 4.2) until
  ``alpha_ng / alpha_ok <= 1.01``.
* :func:`constraint_slacks`, :func:`binding_constraints` -- which constraints bind at the returned
  optimum: the slack of each part of (19)-(22) (and of the alpha range), cross-checked with the
  solver's dual values, and the peak gain ``rho/eta`` against ``beta`` (eq. (22)).
* :func:`winding_number`, :func:`stability_from_data` -- closed-loop stability from the data by the
  (generalized) Nyquist criterion relative to the loop without the filter.

The filter is implemented discretely (Tustin with prewarp at its centre frequency). Its response at
``w_k`` is then exactly the continuous eq. (1) at the warped frequency
``w~_k = (w / tan(w T/2)) tan(w_k T/2)`` (:func:`filter_frequency_points`), so the design and the
check are exact for the implemented filter; with ``period_s=None`` the points are ``w_k`` (eq. (1) as
printed).

cvxpy is imported only when a problem is solved, so the scenario loader can build filters without it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stage_cell.core.discretize import tustin
from stage_cell.core.lti import StateSpace

Complex = NDArray[np.complex128]
Real = NDArray[np.float64]

#: names of the constraints of 003 problem (18)-(22), in the order checked
CONSTRAINTS = ("sensitivity_19", "circle_20", "gershgorin_21", "parameters_22")
#: the parts reported by :func:`binding_constraints`: (19)-(21), and (22) ``0 <= beta eta <= rho <= 1``
#: split into ``0 <= beta eta`` (``eta_min_22``), ``beta eta <= rho`` (``beta_22``: peak gain
#: ``rho/eta >= beta``) and ``rho <= 1`` (``rho_max_22``)
CONSTRAINT_PARTS = ("sensitivity_19", "circle_20", "gershgorin_21", "eta_min_22", "beta_22", "rho_max_22")
#: bounds of the dichotomy's search range (003 Sec. 4.2: ``alpha_x^min``, ``alpha_x^max``)
ALPHA_BOUNDS = ("alpha_min", "alpha_max")
#: a constraint part is reported active when its slack (the scaled values of
#: :func:`constraint_values`, dimensionless) is at most this; the CCP step keeps a margin of 1e-7
#: (relative to ``|F_d(j w_k, 1)|``), so an active part shows a slack of order 1e-7
ACTIVE_TOL = 1e-5
#: a constraint part is active by the solver when the sum of its dual values exceeds this (the
#: objective of the CCP step is ``rho``; active parts have duals of order 0.1-10, inactive ones 1e-8)
DUAL_TOL = 1e-6


# --------------------------------------------------------------------------------------------------
# the peak filter, 003 eq. (1)
# --------------------------------------------------------------------------------------------------


def _check_filter(frequency_hz: float, rho: float, eta: float) -> None:
    if not (math.isfinite(frequency_hz) and frequency_hz > 0):
        raise ValueError(f"peak filter frequency must be positive, got {frequency_hz!r}")
    if not (math.isfinite(rho) and math.isfinite(eta) and rho >= 0 and eta >= 0):
        raise ValueError(f"peak filter damping coefficients must be finite and >= 0, got rho={rho!r}, eta={eta!r}")


def peak_filter_continuous(frequency_hz: float, rho: float, eta: float) -> StateSpace:
    """``F(s) = (s^2 + 2 rho w s + w^2) / (s^2 + 2 eta w s + w^2)``, 003 eq. (1), ``w = 2 pi frequency_hz``.

    A peak filter for ``eta < rho`` (gain ``rho/eta`` at ``w``), a notch for ``rho < eta``.
    Realization: ``F = 1 + 2 (rho - eta) w s / (s^2 + 2 eta w s + w^2)``.
    """
    _check_filter(frequency_hz, rho, eta)
    w = 2 * math.pi * frequency_hz
    return StateSpace(
        [[0.0, 1.0], [-w * w, -2 * eta * w]], [[0.0], [1.0]], [[0.0, 2 * (rho - eta) * w]], [[1.0]], None,
        ("v",), ("u",), ("peak_filter_q", "peak_filter_q_dot"),
    )


def peak_filter_discrete(frequency_hz: float, rho: float, eta: float, period_s: float) -> StateSpace:
    """:func:`peak_filter_continuous` by Tustin with prewarp at ``frequency_hz`` (exact gain ``rho/eta`` there)."""
    return tustin(peak_filter_continuous(frequency_hz, rho, eta), period_s, prewarp_hz=frequency_hz)


def filter_frequency_points(frequencies_hz: ArrayLike, frequency_hz: float, period_s: float | None) -> Real:
    """Angular frequencies at which eq. (1) equals the implemented filter at ``frequencies_hz``.

    ``period_s=None``: ``w_k = 2 pi f_k`` (the continuous eq. (1)). Otherwise the Tustin map prewarped
    at ``frequency_hz``: ``w~_k = (w / tan(w T / 2)) tan(w_k T / 2)``.
    """
    w_k = 2 * np.pi * np.asarray(frequencies_hz, dtype=float)
    if period_s is None:
        return w_k
    if np.any(w_k * period_s >= np.pi):
        raise ValueError("frequency points must lie below the Nyquist frequency of the filter")
    w = 2 * math.pi * frequency_hz
    return w / math.tan(w * period_s / 2) * np.tan(w_k * period_s / 2)


def filter_numerator(points: Real, omega: float, rho: float | Real) -> Complex:
    """``F_n(j w_k, rho) = (w^2 - w_k^2) + j 2 rho w w_k``, 003 eq. (1)."""
    return (omega**2 - points**2) + 2j * np.asarray(rho) * omega * points


def filter_denominator(points: Real, omega: float, eta: float | Real) -> Complex:
    """``F_d(j w_k, eta) = (w^2 - w_k^2) + j 2 eta w w_k``, 003 eq. (1)."""
    return (omega**2 - points**2) + 2j * np.asarray(eta) * omega * points


# --------------------------------------------------------------------------------------------------
# robust-stability data: circle condition (14)-(15), interaction index (16)
# --------------------------------------------------------------------------------------------------


def circle_condition(gain_margin_db: float, phase_margin_deg: float) -> tuple[float, float]:
    """``(sigma, r_m)`` of 003 eq. (14)-(15): the circle centred at ``-sigma`` with radius ``r_m``.

    An open loop that does not enter the circle has at least the gain margin ``g_m`` and the phase
    margin ``Phi_m``: the circle passes through ``-1/g_m`` and ``-e^{-j Phi_m}`` (tests check both).
    """
    g = 10 ** (gain_margin_db / 20)
    phi = math.radians(phase_margin_deg)
    denominator = 2 * g * (g * math.cos(phi) - 1)
    if not (g > 1 and denominator > 0):
        raise ValueError(f"no circle condition for g_m = {gain_margin_db} dB, Phi_m = {phase_margin_deg} deg")
    sigma = (g * g - 1) / denominator
    r_m = ((g - 1) ** 2 + 2 * g * (1 - math.cos(phi))) / denominator
    return sigma, r_m


def interaction_index(P: Complex) -> Real:
    """``lambda(j w_k | P)``: the largest eigenvalue of ``M_lm = |P_lm / P_mm|`` (``l != m``), 003 eq. (16).

    ``M`` is non-negative, so its largest eigenvalue is the Perron root, the spectral radius.
    ``P`` has shape ``(K, n, n)``.
    """
    P = np.asarray(P)
    diagonal = np.einsum("kmm->km", P)
    M = np.abs(P / diagonal[:, None, :])
    n = P.shape[1]
    M[:, np.arange(n), np.arange(n)] = 0.0
    return np.max(np.abs(np.linalg.eigvals(M)), axis=1)


def gain_crossover_hz(frequencies_hz: Real, loop: Complex) -> float:
    """The (last) frequency where ``|L|`` falls through 1, interpolated in log-log between data points."""
    mag = np.abs(loop)
    above = mag >= 1.0
    falls = np.nonzero(above[:-1] & ~above[1:])[0]
    if falls.size == 0:
        raise ValueError("the open loop has no gain crossover inside the data")
    k = falls[-1]
    lf, lm = np.log(frequencies_hz[k:k + 2]), np.log(mag[k:k + 2])
    return float(np.exp(lf[0] + (0.0 - lm[0]) * (lf[1] - lf[0]) / (lm[1] - lm[0])))


def gershgorin_lambda(
    frequencies_hz: Real, lam: Real, crossover_hz: float, band: tuple[float, float] = (0.5, 2.0)
) -> Real:
    """``lambda`` kept on ``band[0] f_c <= f < band[1] f_c`` and 0 elsewhere (003 Sec. 4.2)."""
    f = np.asarray(frequencies_hz)
    inside = (f >= band[0] * crossover_hz) & (f < band[1] * crossover_hz)
    return np.where(inside, lam, 0.0)


# --------------------------------------------------------------------------------------------------
# the problem (18)-(22) for one axis, and the independent check
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PeakFilterProblem:
    """Data of 003 problem (18)-(22) for axis ``l``.

    ``loop`` is ``P_ll(j w_k) C_l(j w_k)``; ``disturbance`` is ``|d_l(j w_k)|`` (eq. (10)), so that
    ``|W_S| = alpha |d_l|`` (eq. (12)); ``lam`` is the interaction index with the band applied
    (zero where the Gershgorin condition is not imposed); ``points`` are the angular frequencies at
    which eq. (1) is evaluated (:func:`filter_frequency_points`).
    """

    frequencies_hz: Real
    loop: Complex
    disturbance: Real
    lam: Real
    omega: float
    sigma: float
    r_m: float
    beta: float
    points: Real

    def filter_response(self, rho: float, eta: float) -> Complex:
        """``F(j w~_k, rho, eta)`` by eq. (1)."""
        return filter_numerator(self.points, self.omega, rho) / filter_denominator(self.points, self.omega, eta)


@dataclass
class ConstraintCheck:
    """Result of :func:`check_constraints`: the worst value of each constraint (``<= 0`` satisfied)."""

    satisfied: bool
    worst: dict[str, float]
    worst_frequency_hz: dict[str, float | None]
    violations: dict[str, int]
    points: int

    def as_dict(self) -> dict:
        return {
            "all_satisfied": self.satisfied, "frequency_points": self.points, "worst": self.worst,
            "worst_frequency_hz": self.worst_frequency_hz, "violated_points": self.violations,
        }


def constraint_values(
    problem: PeakFilterProblem, alpha: float, response: Complex, rho: float, eta: float
) -> dict[str, Real]:
    """Left-hand sides of 003 (19)-(22) at every frequency point (``<= 0`` means satisfied).

    Uses the unmultiplied forms with the given filter response ``F(j w_k)`` (``response``), which
    may come from any realization (e.g. the discrete filter's state space), so it does not share the
    solver's algebra. (19)-(21) are scaled by ``1 + |L F|`` (a positive factor, the sign is what counts).
    """
    lf = problem.loop * response
    scale = 1.0 + np.abs(lf)
    w_s = alpha * problem.disturbance
    return {
        "sensitivity_19": (w_s - np.abs(lf + 1.0)) / scale,
        "circle_20": (problem.r_m - np.abs(lf + problem.sigma)) / scale,
        "gershgorin_21": (problem.lam * np.abs(lf) - np.abs(lf + 1.0)) / scale,
        # 0 <= beta eta <= rho <= 1, as three inequalities g <= 0
        "parameters_22": np.array([-problem.beta * eta, problem.beta * eta - rho, rho - 1.0]),
    }


def check_constraints(
    problem: PeakFilterProblem, alpha: float, rho: float, eta: float, response: Complex | None = None
) -> ConstraintCheck:
    """Every constraint of (19)-(22) at every frequency point, strictly (``<= 0``, no tolerance)."""
    if response is None:
        response = problem.filter_response(rho, eta)
    values = constraint_values(problem, alpha, response, rho, eta)
    worst, where, count = {}, {}, {}
    for name, v in values.items():
        i = int(np.argmax(v))
        worst[name] = float(v[i])
        where[name] = float(problem.frequencies_hz[i]) if name != "parameters_22" else None
        count[name] = int(np.count_nonzero(v > 0))
    return ConstraintCheck(all(c == 0 for c in count.values()), worst, where, count, len(problem.frequencies_hz))


# --------------------------------------------------------------------------------------------------
# the concave-convex procedure step, eq. (23)-(28)
# --------------------------------------------------------------------------------------------------


class LinearizedProblem:
    """One CCP step of 003 Sec. 3.5 as a cvxpy second-order-cone program (built once, DPP parameters).

    With ``F_d`` multiplied through, (19)-(21) become (23)-(25):
    ``alpha |d| |F_d(eta)| <= |L F_n(rho) + F_d(eta)|``, ``r_m |F_d(eta)| <= |L F_n(rho) + sigma F_d(eta)|``,
    ``lambda |L F_n(rho)| <= |L F_n(rho) + F_d(eta)|`` (eq. (17): ``r_g |F_d| = lambda |L F_n|``).
    Each right side ``|g(rho, eta)|`` (``g`` affine) is convex; replacing it by its supporting
    plane ``Re(g(x0)^* g(x) / |g(x0)|) <= |g(x)|`` at the previous point ``x0 = (rho_{i-1}, eta_{i-1})``
    (eq. (26)-(28)) gives convex constraints whose feasible set lies inside the original one, and
    ``x0`` itself stays feasible (the plane touches at ``x0``): the objective never worsens and every
    iterate satisfies (19)-(21). Each constraint ``k`` is divided by ``|F_d(j w_k, 1)|`` for scaling;
    ``margin`` (relative to that scale) keeps the solution strictly inside, so that the solver's
    tolerance does not show up as a violation in the strict independent check; the parameter
    constraints (22) keep the same margin (``margin <= beta eta <= rho - margin``, ``rho <= 1 - margin``)
    so that a binding ``beta`` passes the strict check too.

    After each feasible solve, :attr:`duals` holds the sum of the dual values of each part of
    :data:`CONSTRAINT_PARTS` and :attr:`dual_frequency_hz` the frequency of the largest one.

    Objective at fixed ``alpha``: maximize ``rho`` ("the feasible set of the parameter with larger
    rho in the current operating point", 003 Sec. 4.2).
    """

    def __init__(self, problem: PeakFilterProblem, solver: str = "CLARABEL", margin: float = 1e-7) -> None:
        import cvxpy as cp

        self.problem, self.solver, self.margin = problem, solver, margin
        p = problem
        c = p.omega**2 - p.points**2  # Re F_n = Re F_d
        h = 2 * p.omega * p.points  # Im F_d = h eta, Im F_n = h rho
        self._scale = np.hypot(c, h)  # |F_d(j w_k, 1)|
        cn, hn = c / self._scale, h / self._scale
        self._a = p.loop * c / self._scale  # L F_n(rho) / scale = a + b rho
        self._b = p.loop * 1j * h / self._scale
        self._c, self._e = cn, 1j * hn  # F_d(eta) / scale = c + e eta
        K = len(c)
        self.rho = cp.Variable(name="rho")
        self.eta = cp.Variable(name="eta")
        self.alpha = cp.Parameter(nonneg=True, name="alpha")
        # linearized right sides: q0 + q1 rho + q2 eta (for g1 = L F_n + F_d and g2 = L F_n + sigma F_d)
        self.q = {name: cp.Parameter(K, name=name) for name in ("g1_0", "g1_rho", "g1_eta", "g2_0", "g2_rho", "g2_eta")}
        fd = cp.vstack([cn + 0 * self.eta, hn * self.eta])  # (2, K): [Re, Im] of F_d(eta)/scale
        lin1 = self.q["g1_0"] + self.q["g1_rho"] * self.rho + self.q["g1_eta"] * self.eta
        lin2 = self.q["g2_0"] + self.q["g2_rho"] * self.rho + self.q["g2_eta"] * self.eta
        dis = p.disturbance
        named = {
            # (26): |W_S F_d| <= Re(...) ; W_S = alpha |d|
            "sensitivity_19": cp.SOC(lin1 - margin, self.alpha * cp.vstack([dis * cn + 0 * self.eta,
                                                                            cp.multiply(dis * hn, self.eta)])),
            # (27): r_m |F_d| <= Re(...)
            "circle_20": cp.SOC(lin2 - margin, p.r_m * fd),
            # (22): 0 <= beta eta <= rho <= 1, with the margin
            "eta_min_22": margin <= p.beta * self.eta,
            "beta_22": p.beta * self.eta <= self.rho - margin,
            "rho_max_22": self.rho <= 1 - margin,
        }
        self._points = {name: np.arange(K) for name in ("sensitivity_19", "circle_20")}
        use = np.nonzero(p.lam > 0)[0]
        if use.size:
            lam = p.lam[use]
            lf = cp.vstack([
                lam * self._a[use].real + cp.multiply(lam * self._b[use].real, self.rho),
                lam * self._a[use].imag + cp.multiply(lam * self._b[use].imag, self.rho),
            ])
            # (28): r_g |F_d| = lambda |L F_n| <= Re(...)
            named["gershgorin_21"] = cp.SOC(lin1[use] - margin, lf)
            self._points["gershgorin_21"] = use
        self._named = named
        self._cvx = cp.Problem(cp.Maximize(self.rho), list(named.values()))
        self.solves = 0
        self.duals: dict[str, float] = {}
        self.dual_frequency_hz: dict[str, float | None] = {}

    def linearize(self, rho0: float, eta0: float) -> None:
        """Set the planes of eq. (26)-(28) at ``(rho0, eta0)``."""
        for prefix, s in (("g1", 1.0), ("g2", self.problem.sigma)):
            const, d_rho, d_eta = self._a + s * self._c, self._b, s * self._e
            g0 = const + d_rho * rho0 + d_eta * eta0
            u = np.conj(g0) / np.abs(g0)
            self.q[f"{prefix}_0"].value = np.real(u * const)
            self.q[f"{prefix}_rho"].value = np.real(u * d_rho)
            self.q[f"{prefix}_eta"].value = np.real(u * d_eta)

    def solve(self, alpha: float, rho0: float, eta0: float) -> tuple[float, float] | None:
        """The CCP step from ``(rho0, eta0)`` at ``alpha``: ``(rho, eta)``, or ``None`` if infeasible."""
        import cvxpy as cp

        self.alpha.value = alpha
        self.linearize(rho0, eta0)
        self.solves += 1
        try:
            self._cvx.solve(solver=self.solver)
        except cp.error.SolverError:
            return None
        if self._cvx.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or self.rho.value is None:
            return None
        self._record_duals()
        return float(self.rho.value), float(self.eta.value)

    def _record_duals(self) -> None:
        """Sum (and place of the largest) of the dual values of each constraint part after a solve."""
        duals: dict[str, float] = dict.fromkeys(CONSTRAINT_PARTS, 0.0)
        where: dict[str, float | None] = dict.fromkeys(CONSTRAINT_PARTS)
        for name, constraint in self._named.items():
            value = constraint.dual_value
            if isinstance(value, list):  # SOC: [multipliers of the cone heights t_k, of the vectors]
                t = np.asarray(value[0], dtype=float)
                duals[name] = float(np.sum(t))
                where[name] = float(self.problem.frequencies_hz[self._points[name][int(np.argmax(t))]])
            else:
                duals[name] = float(value)
        self.duals, self.dual_frequency_hz = duals, where


# --------------------------------------------------------------------------------------------------
# the dichotomy on alpha (003 Sec. 4.2)
# --------------------------------------------------------------------------------------------------


@dataclass
class AlphaIteration:
    """One step of the dichotomy: the tried ``alpha``, whether it was feasible, the point after it."""

    index: int
    alpha: float
    feasible: bool
    rho: float
    eta: float
    ccp_steps: int
    alpha_ok: float
    alpha_ng: float

    @property
    def ratio(self) -> float:
        return self.alpha_ng / self.alpha_ok


@dataclass
class DesignOutcome:
    """Result of :func:`design_peak_filter`."""

    alpha: float
    rho: float
    eta: float
    alpha_ng: float
    iterations: list[AlphaIteration] = field(default_factory=list)
    solves: int = 0
    upper_bound_reached: bool = False
    alpha_min: float = math.nan
    alpha_max: float = math.nan
    #: dual values of the CCP solve that returned ``(rho, eta)`` (:attr:`LinearizedProblem.duals`);
    #: empty when no trial alpha was feasible (the point is the initial one, never solved for)
    duals: dict[str, float] = field(default_factory=dict)
    dual_frequency_hz: dict[str, float | None] = field(default_factory=dict)

    @property
    def ratio(self) -> float:
        return self.alpha_ng / self.alpha


def ccp_iterate(
    step: LinearizedProblem, alpha: float, rho: float, eta: float, max_steps: int = 30, tol: float = 1e-6
) -> tuple[float, float, int, list[float]] | None:
    """CCP steps at fixed ``alpha`` from ``(rho, eta)`` until ``rho`` stops growing (relative ``tol``).

    Returns ``(rho, eta, steps, [rho after each step])`` or ``None`` if the first step is infeasible.
    """
    history: list[float] = []
    for steps in range(1, max_steps + 1):
        result = step.solve(alpha, rho, eta)
        if result is None:
            if steps == 1:
                return None
            break
        new_rho, new_eta = result
        history.append(new_rho)
        done = abs(new_rho - rho) <= tol * max(abs(rho), 1e-12)
        rho, eta = new_rho, new_eta
        if done:
            break
    return rho, eta, len(history), history


def design_peak_filter(
    problem: PeakFilterProblem,
    rho0: float,
    eta0: float,
    alpha_min: float,
    alpha_max: float,
    ratio_stop: float = 1.01,
    solver: str = "CLARABEL",
    max_ccp_steps: int = 30,
) -> DesignOutcome:
    """Maximize ``alpha`` (003 eq. (18)) by dichotomy between ``alpha_min`` (feasible) and ``alpha_max``.

    Each trial ``alpha = sqrt(alpha_ok alpha_ng)`` (bisection in ``log alpha``; the range spans two
    decades) runs CCP steps (:func:`ccp_iterate`) from the current operating point: feasible -> it is
    the new ``alpha_ok`` and the point moves; infeasible -> the new ``alpha_ng``. Stops when
    ``alpha_ng / alpha_ok <= ratio_stop`` (003 Sec. 4.2: 1.01). The initial point must satisfy every
    constraint at ``alpha_min`` (003 Sec. 4.2: "the initial condition is set to be a feasible
    solution"); this is checked with :func:`check_constraints`.
    """
    initial = check_constraints(problem, alpha_min, rho0, eta0)
    if not initial.satisfied:
        raise ValueError(f"the initial point rho={rho0}, eta={eta0} is not feasible at alpha={alpha_min}: "
                         f"{initial.worst}")
    step = LinearizedProblem(problem, solver)
    ok, ng, rho, eta = alpha_min, alpha_max, rho0, eta0
    iterations: list[AlphaIteration] = []
    duals: dict[str, float] = {}
    dual_frequency: dict[str, float | None] = {}
    while ng / ok > ratio_stop:
        alpha = math.sqrt(ok * ng)
        result = ccp_iterate(step, alpha, rho, eta, max_ccp_steps)
        if result is None:
            ng, steps, feasible = alpha, 1, False
        else:
            rho, eta, steps, _ = result
            ok, feasible = alpha, True
            # the last feasible solve of ccp_iterate is the one that gave (rho, eta)
            duals, dual_frequency = dict(step.duals), dict(step.dual_frequency_hz)
        iterations.append(AlphaIteration(len(iterations) + 1, alpha, feasible, rho, eta, steps, ok, ng))
    return DesignOutcome(ok, rho, eta, ng, iterations, step.solves, upper_bound_reached=ng == alpha_max
                         and all(it.feasible for it in iterations), alpha_min=alpha_min, alpha_max=alpha_max,
                         duals=duals, dual_frequency_hz=dual_frequency)


# --------------------------------------------------------------------------------------------------
# which constraints bind at the optimum
# --------------------------------------------------------------------------------------------------


def constraint_slacks(
    problem: PeakFilterProblem, alpha: float, rho: float, eta: float, response: Complex | None = None
) -> tuple[dict[str, float], dict[str, float | None]]:
    """Slack of each part of :data:`CONSTRAINT_PARTS` (``>= 0`` satisfied) and where it is smallest.

    The slack is minus the largest value of :func:`constraint_values` over the frequency points
    for (19)-(21) (dimensionless: scaled by ``1 + |L F|``), and minus the value of each of the three
    inequalities of (22) ``0 <= beta eta <= rho <= 1`` (``rho, eta`` are at most 1).

    Returns ``(slack, frequency_hz)``; the frequency is ``None`` for the parts of (22).
    """
    if response is None:
        response = problem.filter_response(rho, eta)
    values = constraint_values(problem, alpha, response, rho, eta)
    slack: dict[str, float] = {}
    where: dict[str, float | None] = {}
    for name in CONSTRAINT_PARTS[:3]:
        k = int(np.argmax(values[name]))
        slack[name], where[name] = -float(values[name][k]), float(problem.frequencies_hz[k])
    for name, value in zip(CONSTRAINT_PARTS[3:], values["parameters_22"], strict=True):
        slack[name], where[name] = -float(value), None
    return slack, where


@dataclass
class BindingConstraints:
    """Which constraints bind at the optimum of :func:`design_peak_filter` (:func:`binding_constraints`)."""

    active: list[str]
    active_by_dual: list[str] | None
    slack: dict[str, float]
    slack_frequency_hz: dict[str, float | None]
    dual: dict[str, float]
    dual_frequency_hz: dict[str, float | None]
    alpha_range: dict[str, float | bool | str | None]
    rho_over_eta: float
    rho_over_eta_db: float
    beta: float
    beta_db: float
    tolerance: float
    dual_tolerance: float

    def as_dict(self) -> dict:
        return {
            "active": self.active, "active_by_dual": self.active_by_dual,
            "tolerance": self.tolerance, "dual_tolerance": self.dual_tolerance,
            "slack": self.slack, "slack_frequency_hz": self.slack_frequency_hz,
            "dual": self.dual, "dual_frequency_hz": self.dual_frequency_hz, "alpha_range": self.alpha_range,
            "beta_ratio": {"rho_over_eta": self.rho_over_eta, "rho_over_eta_db": self.rho_over_eta_db,
                           "beta": self.beta, "beta_db": self.beta_db,
                           "excess_db": self.rho_over_eta_db - self.beta_db,
                           "binding": "beta_22" in self.active},
        }


def binding_constraints(
    problem: PeakFilterProblem,
    outcome: DesignOutcome,
    response: Complex | None = None,
    tol: float = ACTIVE_TOL,
    dual_tol: float = DUAL_TOL,
) -> BindingConstraints:
    """The constraints active at the returned optimum ``(alpha, rho, eta)`` of :func:`design_peak_filter`.

    ``active`` lists the parts of :data:`CONSTRAINT_PARTS` whose slack (:func:`constraint_slacks`,
    with ``response``, e.g. the implemented filter's, or eq. (1)) is at most ``tol``, followed by an
    alpha bound of the search range (003 Sec. 4.2) when it stopped the dichotomy: ``alpha_max`` when
    no trial was infeasible (``alpha_ng`` is still ``alpha_max``), ``alpha_min`` when none was
    feasible (the optimum is the initial point). ``active_by_dual`` lists the parts whose summed
    dual value in the CCP solve that returned the point exceeds ``dual_tol`` (``None`` if no solve
    returned it).

    ``alpha_range["limited_by"]`` says what stopped alpha: ``alpha_max`` / ``alpha_min`` as above;
    ``final_point`` when the returned filter itself fails a constraint at ``alpha_ng`` (the active
    constraints bound alpha there); ``earlier_operating_point`` when the returned filter meets every
    constraint at ``alpha_ng``: the CCP step that failed at ``alpha_ng`` started from the operating
    point of an earlier iteration, and 003's dichotomy (Sec. 4.2) never retries an ``alpha_ng``.

    The peak gain ``rho/eta`` (the gain of eq. (1) at ``w``) is reported against ``beta``: eq. (22)
    ``beta eta <= rho`` is ``rho/eta >= beta``, the "minimum gain of the peak filter" of 003 Sec. 4.2.
    """
    slack, where = constraint_slacks(problem, outcome.alpha, outcome.rho, outcome.eta, response)
    active = [name for name in CONSTRAINT_PARTS if slack[name] <= tol]
    at_max = outcome.alpha_ng >= outcome.alpha_max
    at_min = outcome.alpha <= outcome.alpha_min
    active += [name for name, hit in zip(ALPHA_BOUNDS, (at_min, at_max), strict=True) if hit]
    by_dual = [name for name in CONSTRAINT_PARTS if outcome.duals[name] > dual_tol] if outcome.duals else None
    feasible_at_ng: bool | None = None
    if at_max or at_min:
        limited_by = "alpha_max" if at_max else "alpha_min"
    else:
        if response is None:
            response = problem.filter_response(outcome.rho, outcome.eta)
        feasible_at_ng = check_constraints(problem, outcome.alpha_ng, outcome.rho, outcome.eta, response).satisfied
        limited_by = "earlier_operating_point" if feasible_at_ng else "final_point"
    ratio = outcome.rho / outcome.eta if outcome.eta > 0 else math.inf
    return BindingConstraints(
        active, by_dual, slack, where, dict(outcome.duals), dict(outcome.dual_frequency_hz),
        {"min": outcome.alpha_min, "max": outcome.alpha_max, "alpha": outcome.alpha, "alpha_ng": outcome.alpha_ng,
         "at_min": at_min, "at_max": at_max, "final_point_feasible_at_alpha_ng": feasible_at_ng,
         "limited_by": limited_by},
        ratio, 20 * math.log10(ratio), problem.beta, 20 * math.log10(problem.beta), tol, dual_tol,
    )


# --------------------------------------------------------------------------------------------------
# stability from data (Nyquist criterion relative to the loop without the filter)
# --------------------------------------------------------------------------------------------------


def winding_number(values: Complex) -> tuple[float, float]:
    """``(turns, largest phase step)`` of the curve ``values`` about 0 (counter-clockwise positive)."""
    steps = np.angle(values[1:] / values[:-1])
    return float(np.sum(steps) / (2 * np.pi)), float(np.max(np.abs(steps)))


@dataclass
class StabilityVerdict:
    """Closed-loop stability with the filter, given a stable loop without it (:func:`stability_from_data`)."""

    stable: bool
    turns: float
    largest_phase_step_rad: float
    end_deviation: float
    detail: str

    def as_dict(self) -> dict:
        return {"stable": self.stable, "winding_turns": self.turns,
                "largest_phase_step_rad": self.largest_phase_step_rad, "end_deviation": self.end_deviation,
                "detail": self.detail}


def stability_from_data(with_filter: Complex, without_filter: Complex) -> StabilityVerdict:
    """Stability of ``det(I + P C F)`` relative to ``det(I + P C)`` on the data grid.

    The argument principle (generalized Nyquist criterion): the number of unstable closed-loop poles
    is ``Z = N + P_o``, ``N`` the clockwise encirclements of 0 by ``det(I + L)`` over the Nyquist
    contour, ``P_o`` the unstable open-loop poles. A stable filter (``eta > 0``) adds no unstable
    open-loop pole, so ``Z_F - Z_0`` is the winding number of ``det(I + L F) / det(I + L)``. The peak
    filter is 1 far from its centre, so this ratio is 1 outside the data range (checked: the ratio's
    deviation from 1 at both ends must be below 0.5) and the winding over the data is the winding
    over the whole axis (the mirror half doubles it, which does not change zero). With the loop
    without the filter stable (003 Sec. 4.2: the machine runs with ``C``), the loop with the filter
    is stable iff the winding is 0. The grid must resolve the phase (steps below pi/2).
    """
    ratio = np.asarray(with_filter) / np.asarray(without_filter)
    turns, largest = winding_number(ratio)
    end = float(max(abs(ratio[0] - 1), abs(ratio[-1] - 1)))
    resolved = largest < np.pi / 2 and end < 0.5
    stable = resolved and abs(turns) < 0.5
    detail = (f"winding of det(I+PCF)/det(I+PC) over the data = {turns:+.3f} turns, largest phase step "
              f"{largest:.3f} rad, |ratio - 1| at the ends {end:.2e}")
    if not resolved:
        detail += " (not resolved: the verdict is not stable)"
    return StabilityVerdict(bool(stable), turns, largest, end, detail)


# --------------------------------------------------------------------------------------------------
# error spectra of the scan (003 Sec. 4.2, Fig. 9, 17)
# --------------------------------------------------------------------------------------------------


def amplitude_spectrum(signal: ArrayLike, period_s: float) -> tuple[Real, Real]:
    """Single-sided amplitude spectrum with a Hann window, scaled so a sinusoid of amplitude A reads A.

    The mean is removed first. Returns ``(frequencies_hz, amplitude)``.
    """
    x = np.asarray(signal, dtype=float)
    x = x - x.mean()
    window = np.hanning(x.size)
    spectrum = np.fft.rfft(x * window)
    amplitude = 2 * np.abs(spectrum) / window.sum()
    return np.fft.rfftfreq(x.size, period_s), amplitude


def region_spectrum(regions: ArrayLike, period_s: float) -> tuple[Real, Real]:
    """The amplitude spectra of equal-length scan regions (rows), averaged (003 Sec. 4.2)."""
    regions = np.atleast_2d(np.asarray(regions, dtype=float))
    spectra = [amplitude_spectrum(row, period_s) for row in regions]
    return spectra[0][0], np.mean([s[1] for s in spectra], axis=0)
