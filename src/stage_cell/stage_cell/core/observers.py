"""Velocity and disturbance estimation from a quantized encoder (000 Ch. 7).

* :class:`MovingDifference` -- ``v_dif[k] = (y[k] - y[k-N]) / (N T_u)``, 000 eq. (7.1)-(7.5).
* :func:`augmented_plant` / :func:`single_mass_plant` -- the plant with a step disturbance as an
  extra state, continuous (000 eq. (7.6)-(7.9), (7.20)-(7.21)) and ZOH at ``T_u`` (eq. (7.10)).
* :func:`multirate_model` -- the plant over ``N`` samples, ``[A | B] = [A_s^N | A_s^{N-1} b_s ... b_s]``
  (000 eq. (7.11)-(7.12)); :func:`dead_time_model` is the same over ``n_do`` samples (eq. (7.19)).
* :func:`minimum_order_observer` -- the minimum-order observer (eq. (7.15)) of the ``N``-sample
  model; ``N = 1`` is the singlerate minimum-order observer.
* :func:`full_order_observer` -- the full-order (prediction) observer (eq. (7.13)) of the same model.
* :class:`StateEstimator` -- runs either design per short sample ``T_u`` with the moving update
  (000 Fig. 7.1, eq. (7.14), (7.16)): the LSSCO for ``N > 1``, the ordinary singlerate observer for
  ``N = 1``, and extends it over the output dead time with eq. (7.17)-(7.19).

Timing at tick ``k``: the encoder delivers ``y[k] = c x[k - n_do]`` (output dead time ``n_do``
samples); the plant applies ``u[k - n_di]`` (input dead time ``n_di`` samples) plus the disturbance.
The observer therefore runs on observer time ``j = k - n_do`` with the applied inputs
``u_a[j] = u[j - n_di]`` and predicts the current state with eq. (7.18). All estimates are the
full augmented state ``[position, velocity, disturbance]`` of eq. (7.9) at tick ``k``.
The disturbance enters as ``b_cp (u - d)`` (eq. (7.6)), so ``d > 0`` opposes a positive ``u``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from stage_cell.core.discretize import zoh_matrices
from stage_cell.core.feedback import ackermann_gain
from stage_cell.core.lti import Array
from stage_cell.core.straightline import compile_matrix

_TWO_PI = 2.0 * np.pi


# --------------------------------------------------------------------------------------------------
# Moving difference (000 Sec. 7.3)
# --------------------------------------------------------------------------------------------------


class MovingDifference:
    """Velocity by the moving difference over ``N`` samples, 000 eq. (7.4).

    ``v_dif[k] = (y[k] - y[k-N]) / (N T_u)``; ``N = 1`` is the ordinary difference of eq. (7.1).
    It equals the true velocity delayed by ``N/2`` samples for a ramp (eq. (7.2), (7.5)), plus the
    output dead time. The history starts at ``y_initial``.

    Parameters
    ----------
    N : int
        Difference length in samples (>= 1).
    period_s : float
        Short sampling period ``T_u`` in seconds.
    y_initial : float
        Value of ``y[k]`` for ``k < 0``.
    """

    def __init__(self, N: int, period_s: float, y_initial: float = 0.0) -> None:
        if int(N) != N or N < 1:
            raise ValueError(f"N must be a positive integer, got {N!r}")
        if not period_s > 0:
            raise ValueError(f"period must be positive, got {period_s!r}")
        self.N = int(N)
        self.period_s = float(period_s)
        self._gain = 1.0 / (self.N * self.period_s)
        self.reset(y_initial)

    def reset(self, y_initial: float = 0.0) -> None:
        """Forget the history: ``y[k] = y_initial`` for ``k < 0``."""
        self._history = [float(y_initial)] * self.N
        self._index = 0

    def step(self, y: float) -> float:
        """``v_dif[k]`` from the new sample ``y[k]``."""
        old = self._history[self._index]
        self._history[self._index] = float(y)
        self._index = (self._index + 1) % self.N
        return (float(y) - old) * self._gain

    def frequency_response(self, frequencies_hz: ArrayLike) -> np.ndarray:
        """``(z^N - 1) / (z^N N T_u)`` at ``z = exp(j 2 pi f T_u)`` (000 eq. (7.4), Fig. 7.4)."""
        zN = np.exp(1j * _TWO_PI * np.asarray(frequencies_hz, dtype=float) * self.period_s * self.N)
        return (zN - 1.0) / (zN * self.N * self.period_s)


def moving_difference(y: ArrayLike, N: int, period_s: float, y_initial: float = 0.0) -> np.ndarray:
    """:class:`MovingDifference` applied to a whole sequence (``y[k] = y_initial`` for ``k < 0``)."""
    y = np.asarray(y, dtype=float)
    past = np.concatenate([np.full(int(N), float(y_initial)), y])[: y.size]
    return (y - past) / (int(N) * period_s)


# --------------------------------------------------------------------------------------------------
# Plant models (000 Sec. 7.4.1)
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AugmentedPlant:
    """Plant plus step disturbance, continuous (000 eq. (7.8)-(7.9)) and ZOH at ``T_u`` (eq. (7.10)).

    Attributes
    ----------
    A_c, b_c, c_c : ndarray
        Continuous augmented model, shapes ``(n, n)``, ``(n,)``, ``(n,)``; ``x = [x_p; x_d]``.
    A_s, b_s : ndarray
        ZOH discretization at ``period_s``.
    period_s : float
        Short sampling period ``T_u``.
    n_plant : int
        Number of plant states (the disturbance states follow).
    b_d : ndarray
        ZOH input vector of ``d`` as an external input to the plant part (``x_p[k+1] = A x_p + b (u - d)``),
        used for the disturbance sensitivity.
    state_names : tuple of str
    """

    A_c: Array
    b_c: Array
    c_c: Array
    A_s: Array
    b_s: Array
    period_s: float
    n_plant: int
    state_names: tuple[str, ...]

    @property
    def n_states(self) -> int:
        return self.A_c.shape[0]


def augmented_plant(
    A_cp: ArrayLike, b_cp: ArrayLike, c_cp: ArrayLike, A_cd: ArrayLike, c_cd: ArrayLike, period_s: float,
    state_names: Sequence[str] = (),
) -> AugmentedPlant:
    """000 eq. (7.9): ``[[A_cp, -b_cp c_cd], [0, A_cd]]``, ``b_c = [b_cp; 0]``, ``c_c = [c_cp, 0]``, then ZOH.

    Parameters
    ----------
    A_cp, b_cp, c_cp : array_like
        Continuous plant (eq. (7.6)), single input and output.
    A_cd, c_cd : array_like
        Disturbance model (eq. (7.7)); ``[[0]], [1]`` is the step disturbance of eq. (7.21).
    period_s : float
        ``T_u`` for the ZOH model of eq. (7.10).
    """
    A_cp = np.atleast_2d(np.asarray(A_cp, dtype=float))
    n_p = A_cp.shape[0]
    b_cp = np.asarray(b_cp, dtype=float).reshape(n_p)
    c_cp = np.asarray(c_cp, dtype=float).reshape(n_p)
    A_cd = np.atleast_2d(np.asarray(A_cd, dtype=float))
    n_d = A_cd.shape[0]
    c_cd = np.asarray(c_cd, dtype=float).reshape(n_d)
    n = n_p + n_d
    A_c = np.zeros((n, n))
    A_c[:n_p, :n_p] = A_cp
    A_c[:n_p, n_p:] = -np.outer(b_cp, c_cd)
    A_c[n_p:, n_p:] = A_cd
    b_c = np.concatenate([b_cp, np.zeros(n_d)])
    c_c = np.concatenate([c_cp, np.zeros(n_d)])
    A_s, b_s = zoh_matrices(A_c, b_c, period_s)
    names = tuple(state_names) or tuple(f"x{i}" for i in range(n))
    if len(names) != n:
        raise ValueError(f"{len(names)} state names for {n} states")
    return AugmentedPlant(A_c, b_c, c_c, A_s, b_s[:, 0], float(period_s), n_p, names)


def single_mass_plant(M_kg: float, B_N_s_per_m: float, period_s: float) -> AugmentedPlant:
    """The Table 7.1 stage: ``[[0, 1], [0, -B/M]]``, ``b = [0, 1/M]``, ``c = [1, 0]`` (000 eq. (7.20))
    with the step disturbance ``A_cd = 0``, ``c_cd = 1`` (eq. (7.21)); states ``[X, V, d]``."""
    if not (M_kg > 0 and B_N_s_per_m >= 0):
        raise ValueError(f"need M > 0 and B >= 0, got M = {M_kg!r}, B = {B_N_s_per_m!r}")
    A_cp = [[0.0, 1.0], [0.0, -B_N_s_per_m / M_kg]]
    return augmented_plant(A_cp, [0.0, 1.0 / M_kg], [1.0, 0.0], [[0.0]], [1.0], period_s, ("X", "V", "d"))


def multirate_model(A_s: ArrayLike, b_s: ArrayLike, N: int) -> tuple[Array, Array]:
    """``(A, B) = (A_s^N, [A_s^{N-1} b_s, ..., A_s b_s, b_s])``, 000 eq. (7.11)-(7.12).

    ``x[k] = A x[k-N] + B [u[k-N], ..., u[k-1]]``. ``N = 0`` gives ``(I, n x 0)``.
    """
    A_s = np.atleast_2d(np.asarray(A_s, dtype=float))
    b_s = np.asarray(b_s, dtype=float).reshape(A_s.shape[0])
    if int(N) != N or N < 0:
        raise ValueError(f"N must be a non-negative integer, got {N!r}")
    columns = []
    power = np.eye(A_s.shape[0])
    for _ in range(int(N)):
        columns.insert(0, power @ b_s)
        power = A_s @ power
    B = np.column_stack(columns) if columns else np.zeros((A_s.shape[0], 0))
    return power, B


def dead_time_model(A_s: ArrayLike, b_s: ArrayLike, n_do: int) -> tuple[Array, Array]:
    """``(A_1, B_1)`` of 000 eq. (7.19): the prediction ``x[k] = A_1 x[k-n_do] + B_1 [u[k-n_do] .. u[k-1]]``."""
    return multirate_model(A_s, b_s, n_do)


def discrete_pole(pole_hz: float, period_s: float) -> float:
    """``exp(-2 pi f T)``: the discrete pole of the continuous pole ``-2 pi f`` sampled at ``T``."""
    return float(np.exp(-_TWO_PI * pole_hz * period_s))


def observer_gain(A: ArrayLike, c: ArrayLike, poles: ArrayLike, period_s: float) -> Array:
    """Column ``L`` with ``eig(A - L c) = poles`` (Ackermann on the dual pair; repeated poles allowed).

    Raises ``ValueError`` if ``(A, c)`` is not observable.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    c = np.asarray(c, dtype=float).reshape(1, A.shape[0])
    try:
        gain = ackermann_gain(A.T, c.T, np.asarray(poles, dtype=complex), period_s)
    except ValueError as exc:
        raise ValueError("the pair (A, c) is not observable; the observer poles cannot be placed") from exc
    return gain.T


# --------------------------------------------------------------------------------------------------
# Observer designs (000 Sec. 7.4.2)
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ObserverDesign:
    """One observer of the ``N``-sample model as the linear map run by :class:`StateEstimator`.

    The observer state ``s`` (``xi`` of eq. (7.15), or ``x_hat`` of eq. (7.13)) is updated over
    ``N`` short samples from the observer time ``j - N`` to ``j``:

    ``s[j] = F_s s[j-N] + f_y y[j-N] + F_u [u_a[j-N] .. u_a[j-1]]``

    and the estimate is ``x_hat[j] = G_s s[j] + g_y y[j]``.

    Attributes
    ----------
    kind : str
        ``"minimum_order"`` or ``"full_order"``.
    N : int
        Long sampling ratio (``N T_u`` is the long sampling period); 1 for a singlerate observer.
    F_s, f_y, F_u, G_s, g_y : ndarray
        The matrices above: for the minimum-order observer ``A_hat, B_hat, J_hat, C_hat, D_hat`` of
        eq. (7.15); for the full-order observer ``A - H c_s, H, B, I, 0`` of eq. (7.13).
    gain : ndarray
        ``L`` (minimum order, ``xi = w - L y``) or ``H`` (full order).
    poles : ndarray
        The designed eigenvalues of ``F_s`` (in the long-sample ``z^N`` domain).
    model : tuple of ndarray
        ``(A, B)`` of eq. (7.12) the design used.
    """

    kind: str
    N: int
    F_s: Array
    f_y: Array
    F_u: Array
    G_s: Array
    g_y: Array
    gain: Array
    poles: Array
    model: tuple[Array, Array]

    @property
    def n_observer_states(self) -> int:
        return self.F_s.shape[0]

    def error_dynamics(self) -> Array:
        """``F_s``: the estimation error of the unmeasured states evolves by it every ``N`` samples."""
        return self.F_s.copy()


def _check_measured_first(plant: AugmentedPlant) -> None:
    expected = np.zeros(plant.n_states)
    expected[0] = 1.0
    if not np.array_equal(plant.c_c, expected):
        raise ValueError(f"the minimum-order observer needs y = x[0] (c = {expected.tolist()}), got {plant.c_c}")


def minimum_order_observer(plant: AugmentedPlant, N: int, poles: ArrayLike) -> ObserverDesign:
    """Minimum-order observer of the ``N``-sample model, 000 eq. (7.15) (Gopinath form).

    With ``x = [y; w]`` and ``[A | B]`` of eq. (7.12) partitioned accordingly, ``xi = w_hat - L y``:

    ``A_hat = A_ww - L A_yw``, ``B_hat = A_hat L + A_wy - L A_yy``, ``J_hat = B_w - L B_y``,
    ``C_hat = [0; I]``, ``D_hat = [1; L]``,

    so that the error of ``w`` obeys ``e[i+1] = A_hat e[i]`` exactly.

    Parameters
    ----------
    plant : AugmentedPlant
        Measured output must be the first state (``c = [1, 0, ...]``, as eq. (7.20)).
    N : int
        Long sampling ratio; 1 gives the singlerate minimum-order observer.
    poles : array_like
        ``n - 1`` eigenvalues of ``A_hat`` in the ``z^N`` domain (``exp(-2 pi f N T_u)`` for ``f`` Hz).
    """
    _check_measured_first(plant)
    A, B = multirate_model(plant.A_s, plant.b_s, N)
    n = plant.n_states
    poles = np.asarray(poles, dtype=complex).reshape(-1)
    if poles.size != n - 1:
        raise ValueError(f"a minimum-order observer of {n} states has {n - 1} poles, got {poles.size}")
    A_yy, A_yw, A_wy, A_ww = A[0, 0], A[0, 1:], A[1:, 0], A[1:, 1:]
    B_y, B_w = B[0], B[1:]
    L = observer_gain(A_ww, A_yw, poles, N * plant.period_s)[:, 0]
    A_hat = A_ww - np.outer(L, A_yw)
    B_hat = A_hat @ L + A_wy - L * A_yy
    J_hat = B_w - np.outer(L, B_y)
    C_hat = np.vstack([np.zeros((1, n - 1)), np.eye(n - 1)])
    D_hat = np.concatenate([[1.0], L])
    return ObserverDesign(
        "minimum_order", int(N), A_hat, B_hat, J_hat, C_hat, D_hat, L[:, None], poles, (A, B)
    )


def full_order_observer(plant: AugmentedPlant, N: int, poles: ArrayLike) -> ObserverDesign:
    """Full-order (prediction) observer of the ``N``-sample model, 000 eq. (7.13)-(7.14).

    ``x_hat[j] = A x_hat[j-N] + B [u[j-N] .. u[j-1]] + H (y[j-N] - c_s x_hat[j-N])``; the estimate
    uses ``y`` up to ``j - N`` only. ``N = 1`` is the singlerate full-order observer.

    Parameters
    ----------
    poles : array_like
        ``n`` eigenvalues of ``A - H c_s`` in the ``z^N`` domain.
    """
    A, B = multirate_model(plant.A_s, plant.b_s, N)
    n = plant.n_states
    poles = np.asarray(poles, dtype=complex).reshape(-1)
    if poles.size != n:
        raise ValueError(f"a full-order observer of {n} states has {n} poles, got {poles.size}")
    H = observer_gain(A, plant.c_c, poles, N * plant.period_s)[:, 0]
    F_s = A - np.outer(H, plant.c_c)
    return ObserverDesign("full_order", int(N), F_s, H, B, np.eye(n), np.zeros(n), H[:, None], poles, (A, B))


# --------------------------------------------------------------------------------------------------
# Runtime estimator: moving update (Fig. 7.1) and dead-time extension (eq. (7.17)-(7.19))
# --------------------------------------------------------------------------------------------------


class StateEstimator:
    """An :class:`ObserverDesign` updated every short sample with the moving update, plus dead time.

    The moving update (000 Fig. 7.1) runs ``N`` interleaved long-sampling observers: the state at
    observer time ``j`` is computed from the one at ``j - N`` (eq. (7.14) for the full-order and
    eq. (7.16) for the minimum-order observer), so every encoder sample is used and the estimate
    is refreshed every ``T_u``. With ``N = 1`` this is the ordinary singlerate observer.

    The observer sees ``y[j] = c x[j]`` at observer time ``j = k - n_do`` and the applied inputs
    ``u_a[i] = u[i - n_di]``; eq. (7.17)-(7.18) then predict ``x_hat[k] = A_1 x_hat[k - n_do] +
    B_1 [u_a[k - n_do] .. u_a[k - 1]]``. The whole map from the stored history to
    ``(s[j], x_hat[k])`` is one fixed matrix, evaluated as straight-line code.

    Use per tick ``k``: ``x_hat = estimate(y_k)`` (needs inputs up to ``u[k-1]``), then
    ``commit(u_k)`` with the input issued at ``k``. :meth:`step` does both for a known input.

    Parameters
    ----------
    design : ObserverDesign
    plant : AugmentedPlant
        The model the design was made on (for ``A_s, b_s`` of eq. (7.19)).
    output_dead_time : int
        ``n_do`` in samples (>= 0).
    input_dead_time : int
        ``n_di`` in samples (>= 0).
    """

    def __init__(
        self, design: ObserverDesign, plant: AugmentedPlant, output_dead_time: int = 0, input_dead_time: int = 0
    ) -> None:
        for name, value in (("output_dead_time", output_dead_time), ("input_dead_time", input_dead_time)):
            if int(value) != value or value < 0:
                raise ValueError(f"{name} must be a non-negative integer number of samples, got {value!r}")
        self.design = design
        self.plant = plant
        self.N = design.N
        self.n_do = int(output_dead_time)
        self.n_di = int(input_dead_time)
        self.n_states = plant.n_states
        ns, N, n_do = design.n_observer_states, self.N, self.n_do
        A1, B1 = dead_time_model(plant.A_s, plant.b_s, n_do)
        # operands: [s[j-N] (ns), y[j-N], y[j], u_a[j-N] .. u_a[j-1] (N), u_a[j] .. u_a[k-1] (n_do)]
        width = ns + 2 + N + n_do
        s_row = np.zeros((ns, width))
        s_row[:, :ns] = design.F_s
        s_row[:, ns] = design.f_y
        s_row[:, ns + 2:ns + 2 + N] = design.F_u
        x_obs = design.G_s @ s_row
        x_obs[:, ns + 1] += design.g_y
        x_now = A1 @ x_obs
        x_now[:, ns + 2 + N:] += B1
        self.update_matrix = np.vstack([s_row, x_now])
        self._update = compile_matrix(self.update_matrix, "lssco_update" if N > 1 else "observer_update")
        self._ns = ns
        self._u_length = N + n_do + self.n_di
        self.reset()

    def reset(self, y_initial: float = 0.0, u_initial: float = 0.0) -> None:
        """History of a plant at rest before tick 0: ``y = y_initial``, ``u = u_initial``.

        ``s`` starts at the fixed point of ``s[j] = F_s s[j-N] + f_y y + F_u u`` for those constant
        samples, ``(I - F_s)^{-1} (f_y y + F_u u)`` (``F_s`` is stable), so an observer of a plant that
        rests away from 0 starts without a transient; both 0 (the default) give the zero history.
        """
        d = self.design
        if y_initial == 0.0 and u_initial == 0.0:
            s0 = np.zeros(self._ns)
        else:
            rhs = d.f_y * float(y_initial) + d.F_u @ np.full(self.N, float(u_initial))
            s0 = np.linalg.solve(np.eye(self._ns) - d.F_s, rhs)
        self._s: list[tuple[float, ...]] = [tuple(float(v) for v in s0)] * self.N
        self._y: list[float] = [float(y_initial)] * self.N
        self._u: list[float] = [float(u_initial)] * self._u_length  # u[k - n_di - N - n_do] .. u[k-1]
        self._slot = 0
        self.x_hat: tuple[float, ...] = (0.0,) * self.n_states

    def estimate(self, y: float) -> tuple[float, ...]:
        """``x_hat[k] = [position, velocity, disturbance]`` from the sample ``y[k]`` delivered at tick ``k``."""
        slot = self._slot
        u = self._u
        applied = u[: self.N + self.n_do] if self.n_di else u
        out = self._update((*self._s[slot], self._y[slot], y, *applied))
        ns = self._ns
        self._s[slot] = out[:ns]
        self._y[slot] = y
        self._slot = (slot + 1) % self.N
        self.x_hat = out[ns:]
        return self.x_hat

    def commit(self, u: float) -> None:
        """Record the input ``u[k]`` issued at tick ``k`` (after :meth:`estimate` of that tick)."""
        self._u.pop(0)
        self._u.append(float(u))

    def step(self, y: float, u: float) -> tuple[float, ...]:
        """``estimate(y)`` then ``commit(u)``; returns ``x_hat[k]``."""
        x_hat = self.estimate(y)
        self.commit(u)
        return x_hat

    def run(self, y: ArrayLike, u: ArrayLike) -> np.ndarray:
        """Estimates for whole sequences from a reset state; shape ``(len(y), n_states)``."""
        self.reset()
        y = np.asarray(y, dtype=float)
        u = np.asarray(u, dtype=float)
        return np.array([self.step(float(yk), float(uk)) for yk, uk in zip(y, u, strict=True)])

    # -- frequency domain ----------------------------------------------------------------------

    def output_response(self, frequencies_hz: ArrayLike) -> np.ndarray:
        """Response from the delivered samples ``y`` to ``x_hat`` (``u = 0``), shape ``(len(f), n_states)``.

        ``s = (z^N I - F_s)^{-1} f_y y`` and ``x_hat = A_1 (G_s s + g_y y)``: a function of ``z^N``
        (times the constant ``A_1``), which is what lets the LSSCO cancel a noise of frequency
        ``1/(N T_u)`` and its multiples (000 Fig. 7.6, 7.9).
        """
        f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
        d = self.design
        A1, _ = dead_time_model(self.plant.A_s, self.plant.b_s, self.n_do)
        out = np.empty((f.size, self.n_states), dtype=complex)
        eye = np.eye(d.n_observer_states)
        for i, fi in enumerate(f):
            zN = np.exp(1j * _TWO_PI * fi * self.plant.period_s * self.N)
            s = np.linalg.solve(zN * eye - d.F_s, d.f_y)
            out[i] = A1 @ (d.G_s @ s + d.g_y)
        return out

    def disturbance_sensitivity(self, frequencies_hz: ArrayLike, index: int = -1) -> np.ndarray:
        """``S = 1 - d_hat/d`` for the disturbance state ``index`` with ``u = 0`` (000 Fig. 7.7).

        ``d`` enters the plant part as ``b (u - d)`` (not delayed), ``y`` is delayed by ``n_do``.
        """
        f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
        p = self.plant
        n_p = p.n_plant
        A_p = p.A_s[:n_p, :n_p]
        b_d = p.A_s[:n_p, n_p]  # ZOH of -b_cp c_cd: x_p[k+1] = A_p x_p[k] + b_s u[k] + b_d d[k]
        c_p = p.c_c[:n_p]
        response = self.output_response(f)[:, index]
        out = np.empty(f.size, dtype=complex)
        eye = np.eye(n_p)
        for i, fi in enumerate(f):
            z = np.exp(1j * _TWO_PI * fi * p.period_s)
            y_per_d = c_p @ np.linalg.solve(z * eye - A_p, b_d) * z ** (-self.n_do)
            out[i] = 1.0 - response[i] * y_per_d
        return out

    def low_frequency_sensitivity(self, index: int = -1, frequency_hz: float = 1e-2) -> float:
        """``tau`` with ``S(j w) ~ j w tau`` at low frequency: the slope matched between designs.

        ``Im S(j w) / w = tau + O(w^2)``, evaluated at ``f`` and ``2 f`` and extrapolated to ``w -> 0``
        (Richardson); much lower frequencies lose digits in the cancellation ``1 - d_hat/d``.
        """
        f = np.array([frequency_hz, 2.0 * frequency_hz])
        slope = self.disturbance_sensitivity(f, index).imag / (_TWO_PI * f)
        return float((4.0 * slope[0] - slope[1]) / 3.0)


def matched_pole_hz(
    make: Callable[[float], StateEstimator], target_tau: float, low_hz: float, high_hz: float, index: int = -1
) -> float:
    """Parameter ``f`` with ``make(f).low_frequency_sensitivity() == target_tau`` (Brent's method).

    ``make(f)`` builds a :class:`StateEstimator` (``f`` a pole frequency or a scale of all of them);
    faster poles give a smaller ``tau``. This is how
    000 Sec. 7.5.3 designs the observers: "as the sensitivity function in the low frequency
    bandwidth is same".
    """
    from scipy.optimize import brentq

    def residual(f: float) -> float:
        return make(f).low_frequency_sensitivity(index) - target_tau

    lo, hi = residual(low_hz), residual(high_hz)
    if lo * hi > 0:
        raise ValueError(
            f"no pole in [{low_hz}, {high_hz}] Hz matches the low-frequency sensitivity {target_tau:.6g} s "
            f"(gives {lo + target_tau:.6g} .. {hi + target_tau:.6g} s)"
        )
    return float(brentq(residual, low_hz, high_hz, xtol=1e-10, rtol=1e-12))


# --------------------------------------------------------------------------------------------------
# Builders from pole frequencies, and the matched set of 000 Sec. 7.5.3
# --------------------------------------------------------------------------------------------------

OBSERVER_KINDS = ("minimum_order", "full_order", "lssco")


def observer_estimator(
    plant: AugmentedPlant,
    kind: str,
    poles_hz: Sequence[float],
    N: int = 1,
    output_dead_time: int = 0,
    input_dead_time: int = 0,
) -> StateEstimator:
    """A :class:`StateEstimator` from continuous pole frequencies.

    Parameters
    ----------
    kind : {"minimum_order", "full_order", "lssco"}
        ``"lssco"`` is the minimum-order observer of the ``N``-sample model with the moving update
        (000 eq. (7.16)); ``"minimum_order"`` / ``"full_order"`` are the singlerate observers of
        eq. (7.15) / (7.13) (with ``N > 1`` also given the moving update, eq. (7.14)).
    poles_hz : sequence of float
        One frequency per observer pole (``n - 1`` for minimum order, ``n`` for full order); each
        becomes ``exp(-2 pi f N T_u)``, the continuous pole ``-2 pi f`` sampled at the long period.
    """
    if kind not in OBSERVER_KINDS:
        raise ValueError(f"observer kind {kind!r} is not one of {list(OBSERVER_KINDS)}")
    freqs = [float(f) for f in poles_hz]
    if not all(np.isfinite(f) and f > 0 for f in freqs):
        raise ValueError(f"pole frequencies must be positive and finite, got {freqs}")
    if kind == "lssco" and N < 2:
        raise ValueError(f"the LSSCO needs a long sampling ratio N >= 2, got {N!r}")
    period = N * plant.period_s
    poles = [discrete_pole(f, period) for f in freqs]
    design = (full_order_observer if kind == "full_order" else minimum_order_observer)(plant, N, poles)
    return StateEstimator(design, plant, output_dead_time, input_dead_time)


@dataclass(frozen=True)
class MatchedObserver:
    """One observer of the comparison: its estimator, pole frequencies and low-frequency sensitivity."""

    name: str
    estimator: StateEstimator
    poles_hz: tuple[float, ...]
    scale: float
    low_frequency_sensitivity_s: float


def matched_observers(
    plant: AugmentedPlant,
    N: int,
    minimum_order_poles_hz: Sequence[float],
    full_order_extra_pole_hz: float,
    output_dead_time: int = 0,
    input_dead_time: int = 0,
) -> dict[str, MatchedObserver]:
    """The three observers of 000 Sec. 7.5.3 with the same low-frequency sensitivity.

    The singlerate minimum-order observer has the poles ``minimum_order_poles_hz``. The
    singlerate full-order observer behaves as that observer followed by a first-order LPF
    (000 Sec. 7.5.3), so its poles are the same ones plus ``full_order_extra_pole_hz``; the LSSCO
    behaves as the minimum-order observer discretized at ``N T_u``, so it has the same
    continuous poles. Each of the two is then scaled by a common factor so that the slope ``tau``
    of its disturbance sensitivity ``S ~ j w tau`` equals the minimum-order observer's ("each
    observer was designed by pole-placement as the sensitivity function in the low frequency
    bandwidth is same", 000 Sec. 7.5.3, Fig. 7.7).
    """
    base = tuple(float(f) for f in minimum_order_poles_hz)
    reference = observer_estimator(plant, "minimum_order", base, 1, output_dead_time, input_dead_time)
    tau = reference.low_frequency_sensitivity()
    out = {"singlerate_minimum_order": MatchedObserver("singlerate_minimum_order", reference, base, 1.0, tau)}
    patterns = {
        "singlerate_full_order": ("full_order", (*base, float(full_order_extra_pole_hz)), 1),
        "lssco": ("lssco", base, int(N)),
    }
    for name, (kind, pattern, n_long) in patterns.items():
        def make(scale: float, kind: str = kind, pattern: tuple = pattern, n_long: int = n_long) -> StateEstimator:
            return observer_estimator(
                plant, kind, [scale * f for f in pattern], n_long, output_dead_time, input_dead_time
            )

        scale = matched_pole_hz(make, tau, 0.25, 4.0)
        estimator = make(scale)
        out[name] = MatchedObserver(
            name, estimator, tuple(scale * f for f in pattern), scale, estimator.low_frequency_sensitivity()
        )
    return out
