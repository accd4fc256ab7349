"""Desired states of the controllable canonical form from the output trajectory.

Vibration-suppression PTC (000 Sec. 2.5.4) writes the plant ``y/u = N(s)/D(s)``
in controllable canonical form with the *virtual position* ``z`` (eq. (2.13)-(2.15)):
``D(s) z = b_0 u``, ``y = N(s) z / b_0``, states ``x = [z, z', ..., z^(n-1)]``.
The desired states follow from the output trajectory ``y_d`` through the filter
``z/y = b_0 / N(s)`` (eq. (2.16); ``b_0/(b_1 s + b_0)`` for the step stage).

The filter is evaluated exactly ("offline exact" option of the text): with
``w = [z, ..., z^(m-1)]`` (``m = deg N``) and ``Y = [y, y', ..., y^(d)]`` for a
trajectory that is a polynomial of degree <= d between ticks, ``s = [w; Y]``
obeys ``s' = M s`` exactly, so ``s`` is propagated over each T_u by one matrix
exponential and ``z^(k) = c_z M^k s``. Segment boundaries must fall on ticks
(the trajectory block guarantees it), where ``Y`` is re-read from the new
segment while ``w`` stays continuous. The ``tustin`` option instead discretizes
the filter by Tustin at the frame period, as the text does when T_r is much
shorter than the filter's time constant.
"""

from __future__ import annotations

import numpy as np

from stage_cell.core.discretize import tustin
from stage_cell.core.lti import StateSpace


def trim_leading_zeros(poly: np.ndarray, rel_tol: float = 0.0) -> np.ndarray:
    """Drop leading (highest-power) coefficients that are exactly zero."""
    poly = np.atleast_1d(np.asarray(poly, dtype=float))
    nz = np.flatnonzero(np.abs(poly) > rel_tol * np.max(np.abs(poly)))
    return poly[nz[0]:] if nz.size else np.zeros(1)


class VirtualPositionGenerator:
    """Propagates the filter ``z = b_0/N(s) y`` and returns ``x_d = [z, ..., z^(n-1)]``.

    Parameters
    ----------
    numerator : array_like
        ``N(s)`` in descending powers (the tracked output's numerator), ``N(0) != 0``
        and all zeros in the open left half plane.
    plant_order : int
        ``n``, the number of desired states.
    max_trajectory_degree : int
        ``d``: the largest polynomial degree of the trajectory between ticks.
    tick_period_s : float
        T_u.
    method : {"exact", "tustin"}
        Exact propagation per tick, or Tustin at ``frame_ticks * T_u``.
    frame_ticks : int
        Frame length in ticks (used by the Tustin option).
    """

    def __init__(
        self,
        numerator: np.ndarray,
        plant_order: int,
        max_trajectory_degree: int,
        tick_period_s: float,
        method: str = "exact",
        frame_ticks: int = 1,
    ) -> None:
        beta = trim_leading_zeros(numerator)[::-1]  # ascending: beta_0 + beta_1 s + ...
        if beta[0] == 0:
            raise ValueError("numerator N(s) has N(0) = 0: the virtual position filter b0/N(s) is unbounded")
        zeros = np.roots(beta[::-1]) if beta.size > 1 else np.array([])
        if np.any(zeros.real >= 0):
            raise ValueError(
                f"numerator N(s) has zeros {zeros} not in the open left half plane: the stable "
                "inversion z = b0/N(s) y of 000 eq. (2.16) does not exist"
            )
        if method not in ("exact", "tustin"):
            raise ValueError(f"virtual position method must be 'exact' or 'tustin', got {method!r}")
        self.method = method
        self.order = int(plant_order)
        self.filter_order = m = beta.size - 1
        self.trajectory_states = d1 = int(max_trajectory_degree) + 1
        b0 = beta[0]
        size = m + d1
        M = np.zeros((size, size))
        for i in range(m - 1):
            M[i, i + 1] = 1.0
        if m > 0:
            M[m - 1, :m] = -beta[:m] / beta[m]
            M[m - 1, m] = b0 / beta[m]
        for j in range(d1 - 1):
            M[m + j, m + j + 1] = 1.0
        self.generator = M
        c_z = np.zeros(size)
        if m > 0:
            c_z[0] = 1.0
        else:
            c_z[m] = 1.0  # z = (b0 / beta_0) y = y
        rows = [c_z]
        for _ in range(self.order - 1):
            rows.append(rows[-1] @ M)
        self.state_map = np.vstack(rows)  # x_d = state_map @ [w; Y]
        self.tick_period_s = tick_period_s
        from scipy.linalg import expm  # at use: see core.discretize

        self.transition = expm(M * tick_period_s)[:m, :]  # w(t+T_u) from s(t)
        if method == "tustin" and m > 0:
            w_filter = StateSpace(M[:m, :m], M[:m, m:m + 1], np.eye(m), np.zeros((m, 1)))
            self.tustin_filter = tustin(w_filter, frame_ticks * tick_period_s)
            self._tustin_state = np.zeros(m)
        self.frame_ticks = frame_ticks
        # The same recursion over a whole frame in one product:
        # w[N] = Phi_ww^N w[0] + sum_j Phi_ww^(N-1-j) Phi_wY Y[j].
        phi_ww, phi_wy = self.transition[:, :m], self.transition[:, m:]
        powers = [np.eye(m)]
        for _ in range(frame_ticks):
            powers.append(phi_ww @ powers[-1])
        self.frame_transition = np.hstack(
            [powers[frame_ticks]] + [powers[frame_ticks - 1 - j] @ phi_wy for j in range(frame_ticks)]
        )
        self.w = np.zeros(m)

    def reset(self, w0: np.ndarray | None = None, y0: float = 0.0) -> None:
        """Start at rest: ``w = w0`` (default 0); the Tustin filter in steady state for output ``y0``."""
        self.w = np.zeros(self.filter_order) if w0 is None else np.asarray(w0, float).copy()
        if hasattr(self, "_tustin_state"):
            f = self.tustin_filter
            # Steady state of xi[k+1] = A xi + B y0 (the filter has unit DC gain, z = y at rest).
            self._tustin_state = np.linalg.solve(np.eye(self.filter_order) - f.A, f.B[:, 0] * y0)

    def _pad(self, derivatives: np.ndarray) -> np.ndarray:
        if derivatives.shape == (self.trajectory_states,):
            return derivatives
        Y = np.zeros(self.trajectory_states)
        k = min(len(derivatives), self.trajectory_states)
        Y[:k] = derivatives[:k]
        return Y

    def desired_state(self, derivatives: np.ndarray) -> np.ndarray:
        """``x_d`` at the current tick from ``[y, y', ...]`` at that tick (right limit)."""
        return self.state_map @ np.concatenate([self.w, self._pad(derivatives)])

    def advance_tick(self, derivatives: np.ndarray) -> None:
        """Move ``w`` one T_u ahead (exact option), given ``Y`` at the current tick."""
        if self.method == "exact" and self.filter_order:
            self.w = self.transition @ np.concatenate([self.w, self._pad(derivatives)])

    def advance_frame_exact(self, derivatives: np.ndarray) -> None:
        """Move ``w`` one frame ahead (exact option); ``derivatives`` has one row per tick of the frame."""
        if self.method == "exact" and self.filter_order:
            block = np.asarray(derivatives)
            if block.shape != (self.frame_ticks, self.trajectory_states):
                block = np.stack([self._pad(row) for row in block[: self.frame_ticks]])
            self.w = self.frame_transition.dot(np.concatenate([self.w, block.ravel()]))

    def advance_frame(self, y_now: float, y_next: float) -> None:
        """Move ``w`` one frame ahead by the Tustin filter (tustin option)."""
        if self.method == "tustin" and self.filter_order:
            f = self.tustin_filter
            # Tustin realization: w = C xi + D y; xi[k+1] = A xi + B y.
            self._tustin_state = f.A @ self._tustin_state + f.B[:, 0] * y_now
            self.w = f.C @ self._tustin_state + f.D[:, 0] * y_next
