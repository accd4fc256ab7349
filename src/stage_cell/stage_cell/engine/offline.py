"""The offline engine: the cell's blocks wired in one Python loop, integer ticks throughout.

It runs the graph of :class:`~stage_cell.scenario.Scenario` in the order of the lockstep
(DESIGN.md "Lockstep, generalized"). Every plant steps by the greatest common divisor of
its controllers' periods (:class:`~stage_cell.blocks.lockstep.InputAssembler`); at the
start of a step at tick ``k`` it is measured, every controller whose period divides ``k``
computes its input block from that measurement (pulling the reference and feedforward
chunks it needs first, in chunk order, exactly as the ROS nodes receive them), and the
plant advances over the step. Every signal is kept at T_u resolution, and every topic the
ROS cell records is produced here as well (:attr:`CellRun.topics`, same channel layout,
:mod:`stage_cell.channels`): the ROS engine runs the same blocks in separate processes and
must reproduce these samples.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from stage_cell import channels
from stage_cell.bag import Series
from stage_cell.blocks.feedforward import StreamedFeedforward
from stage_cell.blocks.trajectory import TrajectoryBlock
from stage_cell.engine.lockstep import PlantLoop, PreviewChain, StreamChain, Synchronization
from stage_cell.metrics import TrackingMetrics, tracking_metrics
from stage_cell.scenario import Scenario

if TYPE_CHECKING:
    from stage_cell.analysis import RunData


@dataclass
class RunResult:
    """All signals of one plant of a run at T_u resolution; row ``k`` is tick ``k``.

    ``measured`` and ``feedback`` are at the plant's step (T_u when one controller runs
    at T_u; T_y = n_y T_u for a single controller at n_y).
    """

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


@dataclass
class CellRun:
    """A run of a whole cell: one :class:`RunResult` per plant and every recorded topic.

    With one plant, ``signals``, ``names``, ``error`` and the other :class:`RunResult`
    members are that plant's. :meth:`metrics` names the tracked outputs ``<output>`` in a
    one-plant cell and ``<plant>.<output>`` otherwise (:func:`stage_cell.channels.qualified_name`).
    """

    scenario: str
    tick_period_s: float
    plants: dict[str, RunResult]
    make_topics: Callable[[], dict[str, Series]] = field(repr=False, default=dict)
    wall_seconds: float = 0.0

    @cached_property
    def topics(self) -> dict[str, Series]:
        """Every topic the ROS cell records, with the samples of ticks ``0 .. duration - 1`` (built on first use)."""
        return self.make_topics()

    @property
    def only(self) -> RunResult:
        if len(self.plants) != 1:
            raise AttributeError(f"{self.scenario} has plants {list(self.plants)}; use .plants[name]")
        return next(iter(self.plants.values()))

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_") or name in ("plants", "topics", "make_topics"):
            raise AttributeError(name)
        return getattr(self.only, name)

    @property
    def sim_seconds(self) -> float:
        return next(iter(self.plants.values())).sim_seconds

    def metrics(self) -> dict[str, TrackingMetrics]:
        several = len(self.plants) > 1
        return {
            channels.qualified_name(plant, axis, several): m
            for plant, run in self.plants.items() for axis, m in run.metrics().items()
        }

    def run_data(self, scenario: Scenario) -> RunData:
        """The run as :mod:`stage_cell.analysis` sees a bag of it (same topics, same metadata)."""
        from stage_cell.analysis import run_data
        from stage_cell.engine.ros import run_metadata

        total = int(next(iter(self.plants.values())).signals["tick"].size)
        return run_data(Path(f"<offline {self.scenario}>"), run_metadata(scenario, total, "offline"), self.topics)

    def save_npz(self, path: Path) -> Path:
        """One plant: its signals as before; several: ``<plant>/<signal>`` keys."""
        if len(self.plants) == 1:
            return self.only.save_npz(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, np.ndarray] = {}
        for plant, run in self.plants.items():
            for key, value in run.signals.items():
                arrays[f"{plant}/{key}"] = value
            for key, names in run.names.items():
                arrays[f"{plant}/{key}_names"] = np.array(names)
            arrays[f"{plant}/frame_ticks"] = np.array(run.frame_ticks)
        arrays["tick_period_s"] = np.array(self.tick_period_s)
        np.savez(path, **arrays)
        return path


def _to_array(rows: list, width: int) -> np.ndarray:
    """Rows of floats as a ``(len(rows), width)`` array (``fromiter`` beats ``np.array`` on tuples)."""
    flat = np.fromiter(itertools.chain.from_iterable(rows), dtype=float, count=len(rows) * width)
    return flat.reshape(len(rows), width)


def run_offline(scenario: Scenario, fuse: bool = True) -> CellRun:
    """Run ``scenario`` through its blocks; returns every signal at T_u and every topic.

    ``fuse``: run a plant driven by one plain servo as one generated loop
    (:mod:`stage_cell.engine.fused_loop`, bit for bit the same samples); ``False`` steps every
    block by itself (``stagecell bench --block-path`` times both).
    """
    started = time.perf_counter()
    total = scenario.duration_ticks
    schedule = scenario.schedule
    built = {name: scenario.build(name) for name in scenario.blocks}
    chains: dict[str, Any] = {}
    streams: dict[str, list[StreamedFeedforward]] = {}
    for chain in schedule.chains:
        consumers = [built[c] for c in chain.consumers]
        if chain.streamed:
            streamed = StreamedFeedforward(built[chain.block], scenario.blocks[chain.reference].axes[0])
            streams.setdefault(chain.reference, []).append(streamed)
            chains[chain.block] = StreamChain(streamed, consumers)
        else:
            chains[chain.block] = PreviewChain(built[chain.reference], built[chain.block], consumers)
    # the schedule's order of a tick: per plant, measure, its controllers answer, advance, its streams
    loops: dict[str, PlantLoop] = {}
    for step in schedule.ticks:
        feedforward = [_feedforward_of(schedule, name) for name in step.controllers]
        loops[step.plant] = PlantLoop(step.plant, scenario.plant_block(step.plant),
                                       scenario.input_assembler(step.plant), [built[n] for n in step.controllers],
                                       [chains.get(f) for f in feedforward], list(step.controllers), feedforward)
    syncs = [_synchronization(scenario, name, built, loops, chains, streams)
             for step in schedule.ticks for name in step.streams]
    if not syncs:
        # Plants not coupled by streams: each runs its lockstep to the end in turn.
        for loop in loops.values():
            loop.run(total, fuse)
    else:
        for sync in syncs:
            sync.deliver(sync.block.initial_samples())
        hooks = {step.plant: [s for s in syncs if s.spec.name in step.streams] for step in schedule.ticks}
        order = list(loops.values())
        step = math.gcd(*(loop.assembler.step_ticks for loop in order))
        for k in range(0, total, step):
            for loop in order:
                if k % loop.assembler.step_ticks == 0:
                    loop.step_at(k)
                    for sync in hooks[loop.name]:
                        sync.after_master_tick(k)
    wall = time.perf_counter() - started
    plants = {name: _plant_result(scenario, loop, built, chains, total, wall) for name, loop in loops.items()}
    return CellRun(scenario.name, scenario.T_u, plants,
                   lambda: _topics(scenario, list(loops.values()), built, chains, syncs, total), wall)


def _feedforward_of(schedule: Any, name: str) -> str:
    """The preview block whose stream block ``name`` reads as its feedforward ("" if none)."""
    return next((e.writer for e in schedule.inputs_of(name) if e.input == channels.PORT_FEEDFORWARD), "")


def _synchronization(scenario: Scenario, name: str, built: dict, loops: dict[str, PlantLoop], chains: dict,
                     streams: dict[str, list[StreamedFeedforward]]) -> Synchronization:
    """A stream block in its master's step: it reads the master's measurement, input (and feedforward) of the tick."""
    schedule, spec = scenario.schedule, scenario.blocks[name]
    edges = {e.input: e for e in schedule.inputs_of(name)}
    master = loops[next(step.plant for step in schedule.ticks if name in step.streams)]
    index = master.plant.input_names.index(spec.master_input)
    targets = [built[reader] for reader in schedule.stream_targets(name)]
    sync = Synchronization(spec, built[name], master, index, streams.get(name, []), targets)
    if sync.block.master_feedforward_columns is not None:
        chain = chains[edges["master_feedforward"].writer]

        def rows(ticks: list[int]) -> np.ndarray:
            # the master's feedforward stream as its nodes publish it, chunk by chunk
            while len(chain.feedforward_chunks) * chain.chunk_ticks <= max(ticks):
                chain.next_chunk()
            return np.vstack(chain.feedforward_chunks)[ticks]

        sync.master_feedforward = rows
    return sync


def _reference_positions(trajectory: TrajectoryBlock, chains: dict, total: int) -> np.ndarray:
    """The positions of ``trajectory``'s axes at ticks ``0 .. total - 1``, shape ``(total, axes)``.

    From the chunks it published when a feedforward read all of them (the samples the cell
    ran on, not evaluated again); else evaluated.
    """
    for chain in chains.values():
        if (isinstance(chain, PreviewChain) and chain.trajectory is trajectory
                and len(chain.reference_chunks) * chain.chunk_ticks >= total):
            rows = np.vstack([c[:chain.chunk_ticks] for c in chain.reference_chunks])
            return rows[:total, ::trajectory.max_order + 1]
    return trajectory.positions(0, total)


def _plant_result(scenario: Scenario, loop: PlantLoop, built: dict, chains: dict, total: int,
                  wall: float) -> RunResult:
    plant = loop.plant
    states = _to_array(loop.states, plant.n_states)
    inputs = _to_array(loop.inputs, plant.n_inputs)
    trajectories = [scenario.blocks[name] for name in scenario.schedule.references(loop.name)]
    axes = tuple(axis for spec in trajectories for axis in spec.axes)
    reference = (np.hstack([_reference_positions(built[spec.name], chains, total) for spec in trajectories])
                 if trajectories else np.zeros((total, 0)))
    # u_o of each input from the feedforward its driver reads; nominal signals of every feedforward block
    ff_inputs = np.zeros((total, plant.n_inputs))
    nominal_names: list[str] = []
    nominal_columns: list[np.ndarray] = []
    seen: set[str] = set()
    for controller, ff_name in zip(loop.controllers, loop.feedforward_names, strict=True):
        if not ff_name:
            continue
        chain = chains[ff_name]
        rows = np.vstack(chain.feedforward_chunks)[:total] if chain.feedforward_chunks else np.zeros((0, 0))
        ff = built[ff_name]
        for i in controller.driven:
            if plant.input_names[i] in ff.input_names:  # not an attitude controller's leveling input
                ff_inputs[:, i] = rows[:, ff.input_names.index(plant.input_names[i])]
        if ff_name not in seen:
            seen.add(ff_name)
            nominal_names.extend(ff.nominal_names)
            nominal_columns.append(rows[:, len(ff.input_names):])
    nominal = np.hstack(nominal_columns) if nominal_columns else np.zeros((total, 0))
    step = loop.assembler.step_ticks
    feedback = np.zeros((len(loop.measured), plant.n_inputs))
    for controller, log in zip(loop.controllers, loop.feedback, strict=True):
        values = _to_array(log, controller.n_inputs)
        # the feedback log at the plant's step: held (a log period longer than the step) or sampled
        period = controller.log_period_ticks
        held = (np.repeat(values, period // step, axis=0) if period >= step else values[::step // period]
                )[: len(loop.measured)]
        feedback[:, list(controller.driven)] = held
    first = trajectories[0] if trajectories else None
    return RunResult(
        scenario=scenario.name,
        tick_period_s=scenario.T_u,
        frame_ticks=first.frame_ticks if first else 1,
        signals={
            "tick": np.arange(total, dtype=np.int64),
            "reference": reference,
            "outputs": plant.outputs_of(states),
            "states": states,
            "inputs": inputs,
            "applied_inputs": _to_array(loop.applied, plant.n_inputs) if plant.modifies_input else inputs,
            "ff_inputs": ff_inputs,
            "nominal": nominal,
            "measured": _to_array(loop.measured, plant.n_outputs),
            "feedback": feedback,
        },
        names={
            "reference": axes,
            "outputs": plant.output_names,
            "states": plant.state_names,
            "inputs": plant.input_names,
            "applied_inputs": plant.input_names,
            "ff_inputs": plant.input_names,
            "nominal": tuple(nominal_names),
            "measured": plant.output_names,
            "feedback": plant.input_names,
        },
        settle_start_tick=max((built[s.name].end_of_motion_tick for s in trajectories), default=0),
        tolerances={axis: t for s in trajectories for axis, t in s.tolerances.items()},
        wall_seconds=wall,
    )


def _series(topic: str, channel_names: tuple[str, ...], first: int, period: int, data: np.ndarray,
            tick_s: float) -> Series:
    ticks = first + period * np.arange(data.shape[0], dtype=np.int64)
    return Series(topic, tuple(channel_names), ticks, np.asarray(data, dtype=float), tick_s, period)


def _chunks_series(topic: str, channel_names: tuple[str, ...], chunks: list[np.ndarray], chunk_ticks: int,
                   total: int, tick_s: float) -> Series:
    """Chunks of ``chunk_ticks`` (+1 overlapping tick for the reference) joined, ticks below ``total``."""
    rows = np.vstack([c[:chunk_ticks] for c in chunks]) if chunks else np.zeros((0, len(channel_names)))
    return _series(topic, channel_names, 0, 1, rows[:total], tick_s)


def _topics(scenario: Scenario, loops: list[PlantLoop], built: dict, chains: dict, syncs: list[Synchronization],
            total: int) -> dict[str, Series]:
    """Every topic the ROS cell records, with the samples of ticks ``0 .. total - 1``."""
    T_u = scenario.T_u
    topics: dict[str, Series] = {}
    for loop in loops:
        plant = loop.plant
        states = _to_array(loop.states, plant.n_states)
        inputs = _to_array(loop.inputs, plant.n_inputs)
        applied = _to_array(loop.applied, plant.n_inputs) if plant.modifies_input else inputs
        truth = np.hstack([states, plant.outputs_of(states), applied, inputs])
        name = scenario.plant_topic(loop.name, channels.PORT_TRUTH)
        topics[name] = _series(name, channels.truth_channels(plant.state_names, plant.output_names,
                                                             plant.input_names), 0, 1, truth, T_u)
        name = scenario.plant_topic(loop.name, channels.PORT_MEASUREMENT_LOG)
        topics[name] = _series(name, channels.measurement_log_channels(plant.output_names), 0,
                               loop.assembler.step_ticks, _to_array(loop.measured, plant.n_outputs), T_u)
        for controller, block, log in zip(loop.controllers, loop.controller_names, loop.feedback, strict=True):
            name = scenario.block_topic(block, channels.PORT_FEEDBACK_LOG)
            driven = [plant.input_names[i] for i in controller.driven]
            topics[name] = _series(name, channels.feedback_channels(driven), 0, controller.log_period_ticks,
                                   _to_array(log, controller.n_inputs), T_u)
    for sync in syncs:
        name = scenario.block_topic(sync.spec.name)
        kept = [(tick, row) for tick, row in sync.samples if tick < total]
        stride = sync.block.stride_ticks
        data = np.array([row for _, row in kept], dtype=float).reshape(len(kept), len(sync.spec.channels))
        topics[name] = _series(name, sync.spec.channels, 0, stride, data, T_u)
    for preview in scenario.schedule.chains:
        chain, reference = chains[preview.block], scenario.blocks[preview.reference]
        name = scenario.block_topic(preview.reference)
        if name not in topics:
            topics[name] = _chunks_series(name, reference.channels, chain.reference_chunks, chain.chunk_ticks,
                                          total, T_u)
        block = built[preview.block]
        name = scenario.block_topic(preview.block)
        topics[name] = _chunks_series(name, block.channel_names,
                                      chain.feedforward_chunks, chain.chunk_ticks, total, T_u)
    return topics
