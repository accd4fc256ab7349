"""The lockstep of a tick, executed in memory: the plants, the controllers that answer them, the streams.

One implementation for both engines (the schedule, :mod:`stage_cell.schedule`, says the order): the
offline engine (:mod:`stage_cell.engine.offline`) runs a whole scenario through these classes, and a
composed ROS process runs the lockstep nodes it holds through them (:mod:`stage_cell.nodes.lockstep_group`),
handing every sample to its readers in memory while its nodes' publishers carry it to everyone else. Drake's
systems framework is the model: the blocks are stepped by one simulator in the order their ports imply,
their state stays in the blocks, and the wiring is the schedule's, not the engine's.

- :class:`PlantLoop`: one plant and its controllers, measured, answered and advanced tick by tick;
- :class:`PreviewChain`: a trajectory and its feedforward block, chunk by chunk, ahead of the plant;
- :class:`StreamChain`: a feedforward block fed frame by frame by a synchronizer (000 Ch. 3, Ver. 4);
- :class:`Synchronization`: a synchronizer in its master's step, delivering its samples to its readers.

No rclpy here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stage_cell.blocks.feedforward import StreamedFeedforward
from stage_cell.blocks.trajectory import TrajectoryBlock
from stage_cell.engine.fused_loop import fusable, run_fused


class PreviewChain:
    """A feedforward block and its trajectory, advanced chunk by chunk; every chunk goes to all consumers."""

    def __init__(self, trajectory: TrajectoryBlock, feedforward: Any, consumers: list[Any]) -> None:
        self.trajectory = trajectory
        self.feedforward = feedforward
        self.consumers = consumers
        self.chunk_index = 0
        self.chunk_ticks = TrajectoryBlock.CHUNK_FRAMES * trajectory.frame_ticks
        self.reference_chunks: list[np.ndarray] = []
        self.feedforward_chunks: list[np.ndarray] = []

    def next_chunk(self) -> None:
        reference = self.trajectory.chunk(self.chunk_index)
        frames = self.feedforward.step_chunk(reference, TrajectoryBlock.CHUNK_FRAMES)
        rows = np.hstack([frames.inputs, frames.nominal])
        first = self.chunk_index * self.chunk_ticks
        for consumer in self.consumers:
            consumer.add_feedforward(first, rows)
        self.reference_chunks.append(np.hstack([reference[axis] for axis in self.trajectory.axes]))
        self.feedforward_chunks.append(rows)
        self.chunk_index += 1


class StreamChain:
    """A feedforward block fed by a synchronizer (000 Ch. 3, Ver. 4): one frame per call, in the tick."""

    def __init__(self, streamed: StreamedFeedforward, consumers: list[Any]) -> None:
        self.streamed = streamed
        self.consumers = consumers
        self.chunk_ticks = streamed.frame_ticks
        self.reference_chunks: list[np.ndarray] = []
        self.feedforward_chunks: list[np.ndarray] = []

    def next_chunk(self) -> None:
        first, rows = self.streamed.next_frame()
        for consumer in self.consumers:
            consumer.add_feedforward(first, rows)
        self.feedforward_chunks.append(rows)


@dataclass
class Synchronization:
    """A synchronizer block between its master's loop and its readers, with the samples it made."""

    spec: Any
    block: Any
    master: PlantLoop
    input_index: int  # the master input it reads, in the plant's inputs
    streams: list[StreamedFeedforward]
    targets: list[Any]  # feedback blocks closing on the stream
    master_feedforward: Callable[[list[int]], np.ndarray] | None = None  # rows of the master's ff stream
    samples: list[tuple[int, list[float]]] = field(default_factory=list)

    def deliver(self, samples: list[tuple[int, list[float]]]) -> None:
        for tick, row in samples:
            self.samples.append((tick, row))
            for stream in self.streams:
                stream.add_sample(tick, row)
            for target in self.targets:
                target.add_target(tick, [row])

    def after_master_tick(self, k: int) -> None:
        """The master measured tick ``k`` and its feedback set ``u_m[k]``: make the stream's samples."""
        loop = self.master
        y = loop.measured[-1]
        u = loop.inputs[-loop.assembler.step_ticks][self.input_index]  # the row of tick k (lists may be flushed)
        ticks = self.block.feedforward_ticks_read(k)
        self.deliver(self.block.step_on(k, y, u, self.master_feedforward(ticks) if ticks else ()))


class PlantLoop:
    """One plant and the controllers driving it, stepped in lockstep (see the module docstring)."""

    def __init__(self, name: str, plant: Any, assembler: Any, controllers: list[Any], chains: list[Any],
                 controller_names: list[str], feedforward_names: list[str]) -> None:
        self.name = name
        self.plant = plant
        self.assembler = assembler
        self.controllers = controllers
        self.chains = chains
        self.controller_names = controller_names
        self.feedforward_names = feedforward_names  # the preview block each controller reads ("" if none)
        self.states: list[tuple[float, ...]] = []
        self.applied: list[tuple[float, ...]] = []
        self.inputs: list[tuple[float, ...]] = []
        self.measured: list[list[float]] = []
        self.feedback: list[list[list[float]]] = [[] for _ in controllers]
        self._pairs = list(zip(self.controllers, self.chains, self.feedback, strict=True))

    def run(self, total: int, fuse: bool = True) -> None:
        only = self.controllers[0]
        if self.assembler.passthrough and only.has_feedforward and not (only.lead_ticks or only.has_target):
            self._run_single(total, fuse)
            return
        for k in range(0, total, self.assembler.step_ticks):
            self.step_at(k)

    def step_at(self, k: int) -> None:
        """Measure at tick ``k``, let the controllers due at ``k`` answer, advance over the plant's step."""
        plant, assembler = self.plant, self.assembler
        y = plant.measure()
        self.measured.append(y)
        for j in assembler.due(k):
            controller, chain, log = self._pairs[j]
            need = controller.feedforward_needed(k)
            while controller.feedforward_end < need:
                chain.next_chunk()
            assembler.set_block(j, k, controller.step(k, y))
            log.extend(controller.feedback_rows)
        u = assembler.rows(k)
        block_states, block_applied = plant.advance(u)
        self.states.extend(block_states)
        if plant.modifies_input:
            self.applied.extend(block_applied)
        self.inputs.extend(u)

    def _run_single(self, total: int, fuse: bool = True) -> None:
        """One controller driving every input: its input blocks go to the plant as they are."""
        plant, controller, chain, log = self.plant, self.controllers[0], self.chains[0], self.feedback[0]
        states, inputs, measured, applied = self.states, self.inputs, self.measured, self.applied
        if fuse and fusable(plant, controller):
            run_fused(plant, controller, chain, total, states, inputs, measured, log)
            return
        modifies_input = plant.modifies_input
        n = controller.period_ticks
        # bound once: this loop is the offline engine's cost per tick (bench: a few us)
        measure, advance, step = plant.measure, plant.advance, controller.step
        add_states, add_inputs, add_measured, add_log = states.extend, inputs.extend, measured.append, log.append
        servo = controller.servo
        for k in range(0, total, n):
            while controller.feedforward_end < k + n:
                chain.next_chunk()
            y = measure()
            u = step(k, y)
            block_states, block_applied = advance(u)
            add_states(block_states)
            if modifies_input:
                applied.extend(block_applied)
            add_inputs(u)
            add_measured(y)
            add_log(servo.last_feedback)
