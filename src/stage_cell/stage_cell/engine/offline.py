"""The offline engine: the blocks wired in one Python loop, integer ticks throughout.

Per T_y period starting at tick ``k`` (DESIGN.md lockstep order): make sure the
feedforward covers ticks ``k .. k + n_y - 1`` (computing reference and
feedforward frames in order as needed), measure the plant at ``k``, let the
servo compute the input block, advance the plant over it. Every signal is kept
at T_u resolution. The ROS engine runs the same blocks in separate processes
and must reproduce these samples.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stage_cell.metrics import TrackingMetrics, tracking_metrics
from stage_cell.scenario import Scenario, build_blocks


@dataclass
class RunResult:
    """All signals of a run at T_u resolution; row ``k`` is tick ``k``."""

    scenario: str
    tick_period_s: float
    frame_ticks: int
    signals: dict[str, np.ndarray]
    names: dict[str, tuple[str, ...]]
    settle_start_tick: int
    tolerances: dict[str, float]
    wall_seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def ticks(self) -> np.ndarray:
        return self.signals["tick"]

    @property
    def sim_seconds(self) -> float:
        return len(self.signals["tick"]) * self.tick_period_s

    def error(self, axis: str) -> np.ndarray:
        """Reference minus true output of ``axis``, SI units."""
        ref = self.signals["reference"][:, self.names["reference"].index(axis)]
        out = self.signals["outputs"][:, self.names["outputs"].index(axis)]
        return ref - out

    def metrics(self) -> dict[str, TrackingMetrics]:
        return {
            axis: tracking_metrics(
                self.error(axis), self.frame_ticks, self.tick_period_s, self.settle_start_tick,
                self.tolerances.get(axis),
            )
            for axis in self.names["reference"]
        }

    def save_npz(self, path: Path) -> Path:
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {key: value for key, value in self.signals.items()}
        for key, names in self.names.items():
            arrays[f"{key}_names"] = np.array(names)
        arrays["tick_period_s"] = np.array(self.tick_period_s)
        arrays["frame_ticks"] = np.array(self.frame_ticks)
        np.savez(path, **arrays)
        return path


def _to_array(rows: list, width: int) -> np.ndarray:
    """Rows of floats as a ``(len(rows), width)`` array (``fromiter`` beats ``np.array`` on tuples)."""
    flat = np.fromiter(itertools.chain.from_iterable(rows), dtype=float, count=len(rows) * width)
    return flat.reshape(len(rows), width)


def run_offline(scenario: Scenario) -> RunResult:
    """Run ``scenario`` through the blocks; returns every signal at T_u."""
    started = time.perf_counter()
    plant, trajectory, feedforward, servo = build_blocks(scenario)
    n_y, total = scenario.periods.n_y, scenario.duration_ticks
    ff_inputs: list[list[float]] = []
    ff_nominal: list[list[float]] = []
    inputs: list[tuple[float, ...]] = []
    applied: list[tuple[float, ...]] = []
    modifies_input = plant.modifies_input
    states: list[tuple[float, ...]] = []
    measured: list[list[float]] = []
    feedback: list[list[float]] = []
    chunk_index = 0
    for k in range(0, total, n_y):
        while len(ff_inputs) < k + n_y:
            ff = feedforward.step_chunk(trajectory.chunk(chunk_index), trajectory.CHUNK_FRAMES)
            ff_inputs.extend(ff.inputs.tolist())
            ff_nominal.extend(ff.nominal.tolist())
            chunk_index += 1
        y = plant.measure()
        u = servo.step(y, ff_inputs[k:k + n_y] if n_y > 1 else (ff_inputs[k],), ff_nominal[k])
        block_states, block_applied = plant.advance(u)
        states.extend(block_states)
        if modifies_input:
            applied.extend(block_applied)
        inputs.extend(u)
        measured.append(y)
        feedback.append(servo.last_feedback)
    states_array = _to_array(states, plant.n_states)
    inputs_array = _to_array(inputs, plant.n_inputs)
    return RunResult(
        scenario=scenario.name,
        tick_period_s=scenario.periods.T_u,
        frame_ticks=feedforward.frame_ticks,
        signals={
            "tick": np.arange(total, dtype=np.int64),
            "reference": trajectory.positions(0, total),
            "outputs": plant.outputs_of(states_array),
            "states": states_array,
            "inputs": inputs_array,
            "applied_inputs": _to_array(applied, plant.n_inputs) if modifies_input else inputs_array,
            "ff_inputs": _to_array(ff_inputs[:total], plant.n_inputs),
            "nominal": _to_array(ff_nominal[:total], len(feedforward.nominal_names)),
            "measured": _to_array(measured, plant.n_outputs),
            "feedback": _to_array(feedback, plant.n_inputs),
        },
        names={
            "reference": trajectory.axes,
            "outputs": plant.output_names,
            "states": plant.state_names,
            "inputs": plant.input_names,
            "applied_inputs": plant.input_names,
            "ff_inputs": feedforward.input_names,
            "nominal": feedforward.nominal_names,
            "measured": plant.output_names,
            "feedback": plant.input_names,
        },
        settle_start_tick=trajectory.end_of_motion_tick,
        tolerances=dict(scenario.tolerances),
        wall_seconds=time.perf_counter() - started,
    )
