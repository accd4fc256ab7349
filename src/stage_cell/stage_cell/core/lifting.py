"""Multirate lifting of a plant sampled at T_u (000 eq. (2.2); 002 eq. (5)-(6), (12)-(16)).

A frame of ``N`` ticks of T_u carries one lifted input vector. Which tick-level
input each lifted element drives is a *hold pattern*: input ``l`` changes
``sigma_l`` times per frame at equal intervals ``T_f / sigma_l`` (002 Fig. 5,
"generalized sampling periods"), and ``sigma_l = 0`` leaves it at zero. The SISO
case of 000 eq. (2.2) is ``sigma = (n,)``, ``N = n``.

With the hold pattern ``H_t`` (tick ``t`` input = ``H_t @ u_lifted``) the frame map is

- ``A = A_s^N``                                  (lifted state matrix)
- ``B = sum_t A_s^(N-1-t) B_s H_t``              (lifted input matrix, square for PTC)
- ``y_t = C_s A_s^t x + sum_{t'<t} C_s A_s^(t-1-t') B_s H_t' u + D_s H_t u``

which for the SISO pattern is exactly eq. (2.2), ``B = [A_s^{n-1} b_s ... b_s]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stage_cell.core.lti import StateSpace

#: Reject a lifted input matrix whose equilibrated condition number exceeds this:
#: the PTC input would then carry no trustworthy digit beyond ~1e-3 relative.
MAX_LIFTED_CONDITION = 1e13


class LiftingError(ValueError):
    """An index choice that does not give a usable square lifted input matrix."""


@dataclass(frozen=True)
class LiftedSystem:
    """The frame-rate model ``x[i+1] = A x[i] + B u[i]``, ``y[i] = C x[i] + D u[i]``.

    ``y[i]`` stacks the outputs at every tick of the frame, tick-major:
    ``y[i][t * p + o]`` is output ``o`` at tick ``t`` of frame ``i``.
    """

    lifted_state_matrix: np.ndarray  # A = A_s^N
    lifted_input_matrix: np.ndarray  # B
    lifted_output_matrix: np.ndarray  # C, (N p, n)
    lifted_feedthrough_matrix: np.ndarray  # D, (N p, n_u)
    hold_pattern: np.ndarray  # (N, m, n_u): tick input = hold_pattern[t] @ u_lifted
    frame_ticks: int  # N
    controllability_indices: tuple[int, ...]  # sigma

    @property
    def condition_number(self) -> float:
        """Condition number of B after row/column equilibration (see :func:`equilibrated_condition`)."""
        return equilibrated_condition(self.lifted_input_matrix)

    def __post_init__(self) -> None:
        N, m, n_u = self.hold_pattern.shape
        flat = self.hold_pattern.reshape(N * m, n_u)
        # The SISO pattern (one input, one value per tick) is the identity: skip the product.
        object.__setattr__(self, "_hold_flat", None if (m == 1 and np.array_equal(flat, np.eye(N))) else flat)
        object.__setattr__(
            self, "_output_map", np.hstack([self.lifted_output_matrix, self.lifted_feedthrough_matrix])
        )

    @property
    def has_hold(self) -> bool:
        """False for the SISO pattern, where the lifted vector is the tick inputs themselves."""
        return self._hold_flat is not None

    def tick_inputs(self, u_lifted: np.ndarray) -> np.ndarray:
        """Inputs at each tick of the frame, shape ``(N, m)``."""
        N, m, _ = self.hold_pattern.shape
        if self._hold_flat is None:
            return u_lifted.reshape(N, 1)
        return self._hold_flat.dot(u_lifted).reshape(N, m)

    def frame_outputs(self, x: np.ndarray, u_lifted: np.ndarray) -> np.ndarray:
        """Outputs at each tick of the frame, shape ``(N, p)`` (eq. (2.4)): ``C x + D u``."""
        return self._output_map.dot(np.concatenate([x, u_lifted])).reshape(self.frame_ticks, -1)


def equilibrated_condition(matrix: np.ndarray) -> float:
    """2-norm condition number after scaling rows, then columns, to unit norm.

    Row scaling is a change of state units and column scaling a change of input
    units; neither changes what PTC can do, so the raw condition number of B (which
    for a canonical form at a short T_u can exceed 1e12 with every digit of the
    solution still good, LU being backward stable) says little. The equilibrated
    one measures how close the chosen input samples are to being dependent.
    """
    scaled = np.asarray(matrix, dtype=float)
    rows = np.linalg.norm(scaled, axis=1, keepdims=True)
    if np.any(rows == 0):
        return float("inf")
    scaled = scaled / rows
    cols = np.linalg.norm(scaled, axis=0, keepdims=True)
    if np.any(cols == 0):
        return float("inf")
    return float(np.linalg.cond(scaled / cols))


def hold_pattern(indices: Sequence[int], frame_ticks: int | None = None) -> np.ndarray:
    """Hold pattern of generalized controllability indices ``sigma`` (002 eq. (12)-(14)).

    Input ``l`` takes ``sigma_l`` values per frame, each held for
    ``N / sigma_l`` ticks, with ``N = max(sigma)`` unless given.
    """
    sigma = tuple(int(s) for s in indices)
    if any(s < 0 for s in sigma) or sum(sigma) == 0:
        raise LiftingError(f"controllability indices {sigma} must be non-negative and not all zero")
    N = max(sigma) if frame_ticks is None else int(frame_ticks)
    for channel, s in enumerate(sigma):
        if s and N % s:
            raise LiftingError(
                f"controllability indices {sigma}: input {channel} changes {s} times per frame of {N} ticks; "
                f"{N} is not a multiple of {s}, so its hold interval is not a whole number of T_u"
            )
    n_u = sum(sigma)
    pattern = np.zeros((N, len(sigma), n_u))
    column = 0
    for channel, s in enumerate(sigma):
        if s == 0:
            continue
        hold = N // s
        for j in range(s):
            pattern[j * hold:(j + 1) * hold, channel, column + j] = 1.0
        column += s
    return pattern


def lift(
    plant: StateSpace, indices: Sequence[int], frame_ticks: int | None = None, require_square: bool = True
) -> LiftedSystem:
    """Lift a plant discretized at T_u over a frame (000 eq. (2.2), 002 eq. (15)).

    Parameters
    ----------
    plant : StateSpace
        Discrete plant at T_u (ZOH), states of any realization.
    indices : sequence of int
        Generalized controllability indices ``sigma``, one per input; for a
        SISO plant of order n, ``(n,)``.
    frame_ticks : int, optional
        Frame length N in ticks of T_u; default ``max(sigma)``.
    require_square : bool
        Raise :class:`LiftingError` unless ``sum(sigma)`` equals the plant order
        and the lifted input matrix is nonsingular and well conditioned.
    """
    if plant.dt is None:
        raise ValueError("lift needs the plant discretized at T_u")
    sigma = tuple(int(s) for s in indices)
    if len(sigma) != plant.n_inputs:
        raise LiftingError(
            f"controllability indices {sigma}: one index per input needed, the plant has "
            f"{plant.n_inputs} inputs {list(plant.input_names)}"
        )
    pattern = hold_pattern(sigma, frame_ticks)
    N = pattern.shape[0]
    n, p = plant.n_states, plant.n_outputs
    n_u = pattern.shape[2]
    if require_square and n_u != n:
        raise LiftingError(
            f"controllability indices {sigma} sum to {n_u}, but the plant order is {n}: "
            "the lifted input matrix B must be square"
        )
    powers = [np.eye(n)]
    for _ in range(N):
        powers.append(plant.A @ powers[-1])
    B = sum(powers[N - 1 - t] @ plant.B @ pattern[t] for t in range(N))
    C = np.vstack([plant.C @ powers[t] for t in range(N)])
    D = np.zeros((N * p, n_u))
    for t in range(N):
        block = plant.D @ pattern[t]
        for t_prev in range(t):
            block = block + plant.C @ powers[t - 1 - t_prev] @ plant.B @ pattern[t_prev]
        D[t * p:(t + 1) * p] = block
    lifted = LiftedSystem(powers[N], np.asarray(B), C, D, pattern, N, sigma)
    if require_square:
        _check_invertible(lifted)
    return lifted


def _check_invertible(lifted: LiftedSystem) -> None:
    B = lifted.lifted_input_matrix
    sigma = lifted.controllability_indices
    rank = np.linalg.matrix_rank(B)
    if rank < B.shape[0]:
        raise LiftingError(
            f"controllability indices {sigma}: the lifted input matrix B is singular "
            f"(rank {rank} of {B.shape[0]}); the chosen input samples cannot reach every state "
            "in one frame"
        )
    cond = equilibrated_condition(B)
    if not np.isfinite(cond) or cond > MAX_LIFTED_CONDITION:
        raise LiftingError(
            f"controllability indices {sigma}: the lifted input matrix B has (equilibrated) condition number "
            f"{cond:.3g} > {MAX_LIFTED_CONDITION:.0e}; the PTC input would be numerically useless"
        )
