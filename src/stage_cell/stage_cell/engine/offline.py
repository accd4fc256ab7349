"""The offline engine: the blocks wired in one Python loop, integer ticks throughout.

Per T_y period starting at tick ``k`` (DESIGN.md lockstep order): make sure the
feedforward covers ticks ``k .. k + n_y - 1`` (computing reference and
feedforward frames in order as needed), measure the plant at ``k``, let the
servo compute the input block, advance the plant over it. Every signal is kept
at T_u resolution. The ROS engine runs the same blocks in separate processes
and must reproduce these samples.
"""

from __future__ import annotations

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


def run_offline(scenario: Scenario) -> RunResult:
    """Run ``scenario`` through the blocks; returns every signal at T_u."""
    started = time.perf_counter()
    plant, trajectory, feedforward, servo = build_blocks(scenario)
    periods = scenario.periods
    n_y, total = periods.n_y, scenario.duration_ticks
    frame = feedforward.frame_ticks
    m, n, p = plant.n_inputs, plant.n_states, plant.n_outputs
    q = len(feedforward.nominal_names)
    buffer_ticks = total + frame
    ff_inputs = np.zeros((buffer_ticks, m))
    ff_nominal = np.zeros((buffer_ticks, q))
    inputs = np.zeros((total, m))
    applied = np.zeros((total, m))
    states = np.zeros((total, n))
    measured = np.zeros((total // n_y, p))
    feedback = np.zeros((total // n_y, m))
    covered = 0
    frame_index = 0
    for block, k in enumerate(range(0, total, n_y)):
        while covered < k + n_y:
            ff = feedforward.step(trajectory.frame(frame_index))
            ff_inputs[covered:covered + frame] = ff.inputs
            ff_nominal[covered:covered + frame] = ff.nominal
            covered += frame
            frame_index += 1
        y = plant.measurement()
        u = servo.step(y, ff_inputs[k:k + n_y], ff_nominal[k:k + n_y])
        log = plant.advance(u)
        inputs[k:k + n_y] = u
        applied[k:k + n_y] = log.inputs
        states[k:k + n_y] = log.states
        measured[block] = y
        feedback[block] = servo.last_feedback
    outputs = states @ plant._C.T
    reference = trajectory.positions(0, total)
    wall = time.perf_counter() - started
    return RunResult(
        scenario=scenario.name,
        tick_period_s=periods.T_u,
        frame_ticks=frame,
        signals={
            "tick": np.arange(total, dtype=np.int64),
            "reference": reference,
            "outputs": outputs,
            "states": states,
            "inputs": inputs,
            "applied_inputs": applied,
            "ff_inputs": ff_inputs[:total],
            "nominal": ff_nominal[:total],
            "measured": measured,
            "feedback": feedback,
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
        wall_seconds=wall,
    )
