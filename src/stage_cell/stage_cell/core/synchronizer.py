"""Master-slave synchronization (000 Ch. 3): the master's state through its dead time, and its prediction.

The proposed constitution (Ver. 4 of 000 Fig. 3.1) gives the slave's PTC the master's state as
its reference: an observer estimates the master's state although its output arrives with the
dead time ``T_dm = T_dim + T_dom`` (000 Sec. 3.4.2, eq. (3.9)-(3.13)), and a prediction steps that
estimate ``n_s T_y + T_dis - T_dim`` ahead with the master's applied input and its nominal
feedforward inputs (000 Sec. 3.4.3, eq. (3.14)-(3.19)). Pure numpy: no ROS, no blocks.

Groundwork of issue 10: the synchronizer block kind, its node and the master-slave scenarios
build on these functions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stage_cell.core.discretize import zoh_matrices
from stage_cell.core.feedback import ackermann_gain, discrete_poles

Array = NDArray[np.float64]


def _expm(matrix: Array) -> Array:
    from scipy.linalg import expm

    return expm(matrix)


def dead_time_output(
    A_c: ArrayLike, b_c: ArrayLike, c_c: ArrayLike, T_y: float, T_d: float,
) -> tuple[int, Array, float]:
    """``(n_d, c_d, d_d)`` of 000 eq. (3.9)-(3.11): the output sampled at ``k T_y`` through the dead time.

    With ``(n_d - 1) T_y < T_d <= n_d T_y`` the sample ``y[k]`` is
    ``c_d x[k - n_d] + d_d u[k - n_d]``, ``c_d = c e^{A (n_d T_y - T_d)}`` and
    ``d_d = int_0^{n_d T_y - T_d} c e^{A tau} b d tau`` (the input held over a period).
    ``T_d = 0`` gives ``n_d = 0`` and ``(c, 0)``: eq. (3.7)'s case.
    """
    A_c = np.atleast_2d(np.asarray(A_c, dtype=float))
    b_c = np.asarray(b_c, dtype=float).reshape(A_c.shape[0], 1)
    c_c = np.asarray(c_c, dtype=float).reshape(1, A_c.shape[0])
    if not (math.isfinite(T_d) and T_d >= 0 and T_y > 0):
        raise ValueError(f"dead time {T_d} s and period {T_y} s must be finite, T_y > 0, T_d >= 0")
    if T_d == 0:
        return 0, c_c[0].copy(), 0.0
    n_d = math.ceil(T_d / T_y - 1e-12)
    rest = n_d * T_y - T_d
    phi, gamma = zoh_matrices(A_c, b_c, rest) if rest > 0 else (np.eye(A_c.shape[0]), np.zeros_like(b_c))
    return n_d, (c_c @ phi)[0], float((c_c @ gamma)[0, 0])


@dataclass(frozen=True)
class DeadTimeObserver:
    """The estimator of 000 eq. (3.12) for a single-input, single-output master.

    ``A``, ``b``: the master's ZOH model per ``T_y`` (eq. (3.5)); ``c_d``, ``d_d``, ``n_d``: its
    output through the dead time (eq. (3.9)-(3.11)); ``H``: the gain. The error obeys
    ``e[k] = (A^{n_d} - A^{n_d-1} H c_d) e[k - n_d]`` (eq. (3.13)): :meth:`error_matrix`.
    """

    A: Array
    b: Array
    c_d: Array
    d_d: float
    n_d: int
    H: Array

    def error_matrix(self) -> Array:
        """``A^{n_d} - A^{n_d-1} H c_d`` of 000 eq. (3.13)."""
        n = max(self.n_d, 1)
        power = np.linalg.matrix_power(self.A, n - 1)
        return power @ self.A - power @ np.outer(self.H, self.c_d)

    def __post_init__(self) -> None:
        # eq. (3.12)'s constant matrices, once: the estimate runs every T_y (numpy's matrix_power per tick was
        # a third of a master-slave run); the same products in the same order, so the same floats
        n = max(self.n_d, 1)
        powers = [np.linalg.matrix_power(self.A, i) for i in range(n + 1)]
        object.__setattr__(self, "_transition", powers[n])  # A^{n_d}
        object.__setattr__(self, "_input_columns", [powers[n - 1 - j] @ self.b for j in range(n)])  # A^{n-1-j} b
        object.__setattr__(self, "_innovation_gain", powers[n - 1] @ self.H)  # A^{n_d - 1} H

    def estimate(self, x_hat_before: ArrayLike, inputs: Sequence[float], y: float) -> Array:
        """``x_hat[k]`` by eq. (3.12) from ``x_hat[k - n_d]``, ``u[k - n_d] .. u[k - 1]`` and ``y[k]``."""
        n = max(self.n_d, 1)
        if len(inputs) != n:
            raise ValueError(f"eq. (3.12) needs the {n} inputs u[k - {n}] .. u[k - 1], got {len(inputs)}")
        x = np.asarray(x_hat_before, dtype=float)
        out = self._transition @ x
        for column, u in zip(self._input_columns, inputs, strict=True):  # [A^{n-1} b, ..., b] [u[k-n] .. u[k-1]]
            out = out + column * float(u)
        innovation = float(y) - float(self.c_d @ x) - self.d_d * float(inputs[0])
        return out + self._innovation_gain * innovation


def dead_time_observer(
    A_c: ArrayLike, b_c: ArrayLike, c_c: ArrayLike, T_y: float, T_d: float, pole_hz: float | Sequence[float],
) -> DeadTimeObserver:
    """The observer of 000 eq. (3.12) with the eigenvalues of eq. (3.13) at ``pole_hz``.

    000 Sec. 3.6 puts them at "multiple roots of 100 Hz". The error matrix is the transition over
    ``n_d T_y``, so a pole at ``f`` is ``z = exp(-2 pi f n_d T_y)`` (``exp(-2 pi f T_y)`` when there is
    no dead time). ``G = A^{n_d-1} H`` is placed by Ackermann's formula on the dual pair
    ``(A^{n_d}, c_d)``; ``H = A^{-(n_d-1)} G`` (the ZOH transition is invertible).

    Raises
    ------
    ValueError
        If the master's state is not observable through ``c_d``.
    """
    A_c = np.atleast_2d(np.asarray(A_c, dtype=float))
    b_c = np.asarray(b_c, dtype=float).reshape(A_c.shape[0], 1)
    A, b = zoh_matrices(A_c, b_c, T_y)
    n_d, c_d, d_d = dead_time_output(A_c, b_c, c_c, T_y, T_d)
    n = max(n_d, 1)
    span = n * T_y
    transition = np.linalg.matrix_power(A, n)
    poles = discrete_poles(pole_hz, A.shape[0], span)
    try:
        gain = ackermann_gain(transition.T, c_d.reshape(-1, 1), poles, span)
    except ValueError as exc:
        raise ValueError(f"the master's state is not observable through its delayed output: {exc}") from None
    G = np.asarray(gain, dtype=float).reshape(-1)
    H = np.linalg.solve(np.linalg.matrix_power(A, n - 1), G)
    return DeadTimeObserver(A, b[:, 0], c_d, d_d, n_d, H)


def prediction_matrices(A_c: ArrayLike, b_c: ArrayLike, T_y: float, N: int, sigma: float) -> tuple[Array, Array]:
    """``(A_dm, B_dm)`` of 000 eq. (3.14)-(3.18): the state ``(N + sigma) T_y`` ahead.

    ``x[i + N + sigma] = A_dm x[i] + B_dm [u_1, ..., u_N, u_{N+1}]`` with ``u_j`` held over the
    ``j``-th period from ``i`` on (eq. (3.19): ``u_1 = u_m[k]``, the applied input, then the nominal
    feedforward inputs ``u_om[k + j - 1]``) and ``u_{N+1}`` over the last ``sigma T_y``.
    ``A_dm = e^{A (N + sigma) T_y}`` (eq. (3.15)). The columns are exact for that input order:
    ``b_j = e^{A sigma T_y} A_z^{N-j} b_z`` for ``j <= N`` and ``int_0^{sigma T_y} e^{A tau} b d tau``
    for ``N + 1``. Eq. (3.18) prints ``b_j = A_z^{j-1} b_z``, which pairs ``u_1`` with one period only
    and holds for ``sigma = 0`` if the inputs are listed latest first; the order of eq. (3.19) is
    kept here and the columns follow from it (tested against a simulation).
    """
    if N < 0 or not 0 <= sigma < 1:
        raise ValueError(f"need N >= 0 and 0 <= sigma < 1, got N = {N}, sigma = {sigma}")
    A_c = np.atleast_2d(np.asarray(A_c, dtype=float))
    b_c = np.asarray(b_c, dtype=float).reshape(A_c.shape[0], 1)
    A_z, b_z = zoh_matrices(A_c, b_c, T_y)
    A_sigma, b_sigma = zoh_matrices(A_c, b_c, sigma * T_y) if sigma > 0 else (np.eye(A_c.shape[0]),
                                                                              np.zeros_like(b_c))
    columns = [A_sigma @ np.linalg.matrix_power(A_z, N - j) @ b_z for j in range(1, N + 1)]
    columns.append(b_sigma)
    A_dm = _expm(A_c * (N + sigma) * T_y)
    return A_dm, np.hstack(columns)


def prediction_horizon(n_s: int, T_y: float, T_dis: float, T_dim: float) -> tuple[int, float]:
    """``(N, sigma)`` with ``(N + sigma) T_y = n_s T_y + T_dis - T_dim`` (000 Sec. 3.4.3), ``0 <= sigma < 1``.

    A negative horizon (the estimate is already ahead) is a ``ValueError``: 000 then only delays the
    estimate, which is not a prediction.
    """
    horizon = (n_s * T_y + T_dis - T_dim) / T_y
    if horizon < -1e-12:
        raise ValueError(f"the prediction horizon n_s T_y + T_dis - T_dim = {horizon * T_y:g} s is negative")
    N = math.floor(horizon + 1e-12)
    sigma = max(horizon - N, 0.0)
    return N, (0.0 if sigma < 1e-12 else sigma)
