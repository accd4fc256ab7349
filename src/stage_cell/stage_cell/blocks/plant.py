"""Plant simulator block: the truth model integrated exactly over each T_u."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stage_cell.core.discretize import zoh
from stage_cell.core.lti import StateSpace


@dataclass(frozen=True)
class StepDisturbance:
    """A step-type input disturbance (000 Sec. 2.5.5: ball-screw friction) from ``tick`` on."""

    tick: int
    input_index: int
    value: float


@dataclass(frozen=True)
class TruthModel:
    """What the simulator integrates and how it measures.

    ``system`` is continuous; it is held-input exact over T_u (ZOH of the
    augmented matrix exponential). ``input_delay_ticks`` models the dead time
    (000 Table 8.1: 0.6 ms), ``quantization`` the encoder resolution per output,
    ``noise_std`` white measurement noise per output (seeded).
    """

    system: StateSpace
    input_delay_ticks: int = 0
    disturbances: tuple[StepDisturbance, ...] = ()
    quantization: tuple[tuple[str, float], ...] = ()
    noise_std: tuple[tuple[str, float], ...] = ()
    noise_seed: int = 0
    initial_state: tuple[float, ...] = ()


@dataclass
class PlantLog:
    """Truth at every tick of one input block (row ``j`` is tick ``first_tick + j``)."""

    first_tick: int
    states: np.ndarray
    outputs: np.ndarray
    inputs: np.ndarray  # the inputs the plant actually received (delayed, with disturbance)


class PlantBlock:
    """Integrates the truth model at T_u; measures at the current tick.

    Use: ``y = measurement()`` at tick ``k`` (a multiple of ``n_y``), then
    ``advance(u_block)`` with the inputs for ticks ``k .. k + n_y - 1``.
    """

    def __init__(self, truth: TruthModel, tick_period_s: float) -> None:
        self.truth = truth
        discrete = zoh(truth.system, tick_period_s)
        if np.any(discrete.D):
            raise ValueError("the truth model must be strictly proper (D = 0) to be measured before the input")
        n, m = discrete.n_states, discrete.n_inputs
        self._AB = np.hstack([discrete.A, discrete.B])
        self._C = discrete.C
        self.n_states, self.n_inputs, self.n_outputs = n, m, discrete.n_outputs
        self.output_names = discrete.output_names
        self.input_names = discrete.input_names
        self.state_names = discrete.state_names
        q = np.zeros(self.n_outputs)
        for name, step in truth.quantization:
            q[discrete.output_index(name)] = step
        self._quantum = q
        s = np.zeros(self.n_outputs)
        for name, std in truth.noise_std:
            s[discrete.output_index(name)] = std
        self._noise_std = s
        self.reset()

    def reset(self) -> None:
        n, m = self.n_states, self.n_inputs
        self._z = np.zeros(n + m)  # [x; u] so that one product advances the state
        if self.truth.initial_state:
            self._z[:n] = self.truth.initial_state
        self.tick = 0
        self._delay = np.zeros((self.truth.input_delay_ticks, m))
        self._rng = np.random.default_rng(self.truth.noise_seed)

    @property
    def state(self) -> np.ndarray:
        return self._z[: self.n_states].copy()

    def true_outputs(self) -> np.ndarray:
        return self._C @ self._z[: self.n_states]

    def measurement(self) -> np.ndarray:
        """Measured outputs at the current tick: noise, then quantization to the encoder step."""
        y = self.true_outputs()
        if self._noise_std.any():
            y = y + self._noise_std * self._rng.standard_normal(self.n_outputs)
        if self._quantum.any():
            q = self._quantum
            quantized = np.where(q > 0, np.round(y / np.where(q > 0, q, 1.0)) * q, y)
            y = quantized
        return y

    def _applied(self, inputs: np.ndarray) -> np.ndarray:
        d = self.truth.input_delay_ticks
        if d:
            stacked = np.vstack([self._delay, inputs])
            applied, self._delay = stacked[: len(inputs)], stacked[len(inputs):]
        else:
            applied = inputs.copy()
        for dist in self.truth.disturbances:
            start = max(dist.tick - self.tick, 0)
            if start < len(applied):
                applied[start:, dist.input_index] += dist.value
        return applied

    def advance(self, inputs: np.ndarray) -> PlantLog:
        """Hold each row of ``inputs`` over one T_u; log the truth at each tick."""
        inputs = np.asarray(inputs, dtype=float).reshape(-1, self.n_inputs)
        if not np.all(np.isfinite(inputs)):
            raise ValueError(f"non-finite plant input at tick {self.tick}: {inputs.tolist()}")
        applied = self._applied(inputs)
        count, n = len(applied), self.n_states
        states = np.empty((count, n))
        z, AB = self._z, self._AB
        for j in range(count):
            states[j] = z[:n]
            z[n:] = applied[j]
            z[:n] = AB.dot(z)
        log = PlantLog(self.tick, states, states @ self._C.T, applied)
        self.tick += count
        return log
