"""Linear time-invariant systems as plain matrices, and their stateful simulation.

The core passes systems around as :class:`StateSpace` (continuous when ``dt`` is
``None``, discrete with sample time ``dt`` in seconds otherwise) rather than
python-control objects, so that blocks can step them sample by sample with
explicit state and no hidden copies. :func:`to_control` converts for analysis.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:  # python-control is slow to import: only where it is used
    import control

Array = NDArray[np.float64]


def _as_matrix(value: ArrayLike, rows: int | None = None, cols: int | None = None) -> Array:
    matrix = np.atleast_2d(np.asarray(value, dtype=float))
    if matrix.size == 0:
        matrix = np.zeros((rows or 0, cols or 0))
    return matrix


@dataclass(frozen=True)
class StateSpace:
    """``x' = A x + B u, y = C x + D u`` (continuous) or ``x[k+1] = A x[k] + B u[k]``.

    Parameters
    ----------
    A, B, C, D : array_like
        System matrices; shapes ``(n, n)``, ``(n, m)``, ``(p, n)``, ``(p, m)``.
    dt : float or None
        Sample time in seconds for a discrete system, ``None`` for continuous.
    input_names, output_names, state_names : sequence of str, optional
        Signal names (with their SI unit in the name or the plant config).
    """

    A: Array
    B: Array
    C: Array
    D: Array
    dt: float | None = None
    input_names: tuple[str, ...] = field(default=())
    output_names: tuple[str, ...] = field(default=())
    state_names: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        A = _as_matrix(self.A)
        n = A.shape[0]
        B = _as_matrix(self.B, n, 0)
        C = _as_matrix(self.C, 0, n)
        m, p = B.shape[1], C.shape[0]
        D = _as_matrix(self.D, p, m) if np.size(self.D) else np.zeros((p, m))
        if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (p, m):
            raise ValueError(
                f"inconsistent state-space shapes: A {A.shape}, B {B.shape}, C {C.shape}, D {D.shape}"
            )
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "D", D)
        for attr, size in (("input_names", m), ("output_names", p), ("state_names", n)):
            names = tuple(getattr(self, attr)) or tuple(f"{attr[0]}{i}" for i in range(size))
            if len(names) != size:
                raise ValueError(f"{attr} has {len(names)} names for {size} signals")
            object.__setattr__(self, attr, names)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    @property
    def is_discrete(self) -> bool:
        return self.dt is not None

    def output_index(self, name: str) -> int:
        try:
            return self.output_names.index(name)
        except ValueError:
            raise KeyError(f"no output {name!r}; outputs are {list(self.output_names)}") from None

    def select_outputs(self, names: Sequence[str]) -> StateSpace:
        rows = [self.output_index(name) for name in names]
        return StateSpace(
            self.A, self.B, self.C[rows], self.D[rows], self.dt,
            self.input_names, tuple(names), self.state_names,
        )

    def frequency_response(self, frequencies_hz: ArrayLike) -> NDArray[np.complex128]:
        """Complex response ``G`` with shape ``(len(f), p, m)`` at the frequencies in Hz."""
        f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
        out = np.empty((f.size, self.n_outputs, self.n_inputs), dtype=complex)
        eye = np.eye(self.n_states)
        for k, fk in enumerate(f):
            s = 2j * np.pi * fk
            point = np.exp(s * self.dt) if self.dt is not None else s
            out[k] = self.C @ np.linalg.solve(point * eye - self.A, self.B) + self.D
        return out


def series(first: StateSpace, second: StateSpace) -> StateSpace:
    """``second(first(u))``: the outputs of ``first`` drive the inputs of ``second``.

    Both must be in the same time domain (equal ``dt``). States are ``[x_first; x_second]``;
    names are kept (inputs of ``first``, outputs of ``second``).
    """
    if first.dt != second.dt:
        raise ValueError(f"series connection of systems with dt {first.dt} and {second.dt}")
    if first.n_outputs != second.n_inputs:
        raise ValueError(f"{first.n_outputs} outputs cannot drive {second.n_inputs} inputs")
    n1, n2 = first.n_states, second.n_states
    A = np.block([[first.A, np.zeros((n1, n2))], [second.B @ first.C, second.A]])
    B = np.vstack([first.B, second.B @ first.D])
    C = np.hstack([second.D @ first.C, second.C])
    D = second.D @ first.D
    return StateSpace(A, B, C, D, first.dt, first.input_names, second.output_names,
                      (*first.state_names, *second.state_names))


def to_control(system: StateSpace) -> control.StateSpace:
    """The same system as a ``control.StateSpace`` (for margins, Bode plots, ...)."""
    import control

    return control.ss(system.A, system.B, system.C, system.D, system.dt if system.dt else 0)


class DiscreteSimulator:
    """Steps a discrete :class:`StateSpace` one sample at a time, keeping its state.

    ``output(u)`` returns ``y[k] = C x[k] + D u[k]``; ``advance(u)`` then moves to
    ``x[k+1]``. ``step(u)`` does both and returns ``y[k]``.
    """

    def __init__(self, system: StateSpace, x0: ArrayLike | None = None) -> None:
        if system.dt is None:
            raise ValueError("DiscreteSimulator needs a discrete system (dt set)")
        self.system = system
        self.x = np.zeros(system.n_states) if x0 is None else np.array(x0, dtype=float)

    def output(self, u: ArrayLike) -> Array:
        return self.system.C @ self.x + self.system.D @ np.atleast_1d(np.asarray(u, dtype=float))

    def advance(self, u: ArrayLike) -> None:
        self.x = self.system.A @ self.x + self.system.B @ np.atleast_1d(np.asarray(u, dtype=float))

    def step(self, u: ArrayLike) -> Array:
        y = self.output(u)
        self.advance(u)
        return y


def rest_state(system: StateSpace, outputs: Mapping[str, float]) -> tuple[Array, Array]:
    """The state and input at which a continuous system rests with the given outputs.

    Solves ``A x + B u = 0`` (at rest: every derivative zero) together with ``y_j = C_j x`` for
    the named outputs; where the plant has stiffness the input ``u`` is the holding force. The
    system ``[[A, B], [C_o, 0]] [x; u] = [0; y_o]`` is solved exactly when it is square and
    regular (every plant of this project), else in the least-norm sense.

    Raises
    ------
    ValueError
        When no state rests at those outputs (e.g. a velocity that is not zero), naming them.
    """
    if system.is_discrete:
        raise ValueError("rest_state needs the continuous system")
    names = list(outputs)
    rows = np.array([system.C[system.output_index(name)] for name in names]).reshape(len(names), system.n_states)
    n, m = system.n_states, system.n_inputs
    matrix = np.block([[system.A, system.B], [rows, np.zeros((len(names), m))]])
    rhs = np.concatenate([np.zeros(n), [float(outputs[name]) for name in names]])
    if matrix.shape[0] == matrix.shape[1] and np.linalg.matrix_rank(matrix) == matrix.shape[0]:
        solution = np.linalg.solve(matrix, rhs)
    else:
        solution = np.linalg.lstsq(matrix, rhs, rcond=None)[0]
    scale = np.abs(matrix).max() * max(np.abs(solution).max(), np.abs(rhs).max(), 1e-300)
    residual = np.abs(matrix @ solution - rhs).max()
    if residual > 1e-9 * scale:
        wanted = ", ".join(f"{name} = {outputs[name]:g}" for name in names)
        raise ValueError(f"no state of the plant rests at {wanted} (a velocity or a coupled output cannot "
                         f"be held there; residual {residual:.3g})")
    return solution[:n], solution[n:]
