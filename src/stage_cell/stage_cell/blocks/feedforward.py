"""Feedforward block: reference frames in, lifted feedforward frames out (any core method)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from stage_cell import channels
from stage_cell.core.feedforward import FeedforwardFrame


@dataclass(frozen=True)
class RestOffset:
    """The rest point the trajectories start from: the methods design for the motion relative to it.

    Every method is linear, so the feedforward of a trajectory that starts at rest at ``y_s`` is
    the holding input ``u_s`` plus the feedforward of the same trajectory shifted to start at 0, and
    its nominal signals are their rest values plus those of the shifted one (DESIGN: a plant starts
    at rest at its trajectory's start, :func:`stage_cell.core.lti.rest_state`). With a start of 0
    the offset is zero and changes nothing.
    """

    reference: dict[str, float]  # start position per axis (channel d0)
    inputs: tuple[float, ...]  # holding input per method input
    nominal: tuple[float, ...]  # rest value per nominal signal

    @property
    def is_zero(self) -> bool:
        return not any(self.reference.values()) and not any(self.inputs) and not any(self.nominal)


class FeedforwardBlock:
    """Runs one of :mod:`stage_cell.core.feedforward`'s methods frame by frame.

    ``step(reference)`` takes the reference frame of frame ``i`` (``n_r + 1``
    ticks per axis) and returns ``u_o`` and the nominal signals for the frame's
    ``n_r`` ticks. Frames must be given in order. With a :class:`RestOffset`, the method
    sees the reference relative to its start and the block adds the rest values back.
    """

    def __init__(self, method: object, frame_ticks: int, offset: RestOffset | None = None) -> None:
        if method.frame_ticks != frame_ticks:
            raise ValueError(
                f"the feedforward frame is {method.frame_ticks} ticks but T_r is {frame_ticks} ticks"
            )
        self.method = method
        self.frame_ticks = frame_ticks
        self.input_names: tuple[str, ...] = tuple(method.input_names)
        self.nominal_names: tuple[str, ...] = tuple(method.nominal_names)
        self.frames_done = 0
        self.offset = None if offset is None or offset.is_zero else offset

    @property
    def channel_names(self) -> tuple[str, ...]:
        """The layout of its stream: ``u_o`` of each input, then each nominal signal (:mod:`stage_cell.channels`)."""
        return channels.feedforward_channels(self.input_names, self.nominal_names)

    def reset(self) -> None:
        self.method.reset()
        self.frames_done = 0

    def _relative(self, reference: Mapping[str, np.ndarray]) -> Mapping[str, np.ndarray]:
        if self.offset is None:
            return reference
        shifted = {}
        for axis, block in reference.items():
            block = np.array(block, dtype=float)
            block[:, 0] -= self.offset.reference.get(axis, 0.0)
            shifted[axis] = block
        return shifted

    def _absolute(self, frame: FeedforwardFrame) -> FeedforwardFrame:
        if self.offset is None:
            return frame
        return FeedforwardFrame(frame.inputs + np.asarray(self.offset.inputs),
                                frame.nominal + np.asarray(self.offset.nominal))

    def step(self, reference: Mapping[str, np.ndarray]) -> FeedforwardFrame:
        """One frame from its reference frame (``n_r + 1`` ticks per axis)."""
        frame = self._absolute(self.method.frame(self._relative(reference)))
        self.frames_done += 1
        return frame

    def step_chunk(self, reference: Mapping[str, np.ndarray], count: int) -> FeedforwardFrame:
        """``count`` consecutive frames from ``count n_r + 1`` reference ticks per axis.

        Engines call this with the trajectory block's chunks (fixed boundaries), so
        every engine performs the same arithmetic and gets the same samples.
        """
        frames = self._absolute(self.method.frames(self._relative(reference), count))
        self.frames_done += count
        return frames


class StreamedFeedforward:
    """A feedforward block whose reference is a stream of frame-boundary samples (a synchronizer's, 000 Ch. 3).

    The stream gives the target state (``d0``, ``d1``) of tick ``i n_r`` for every frame
    boundary, the sample of tick ``(i + 1) n_r`` arriving during tick ``i n_r``; frame ``i`` can be
    computed as soon as it has. The method reads a frame's reference only at its two ends (a plant
    without zeros, checked by the builder), so the ticks in between repeat the start sample.
    Both engines feed it samples in tick order and take frames with :meth:`next_frame`.
    """

    def __init__(self, block: FeedforwardBlock, axis: str) -> None:
        self.block = block
        self.axis = axis
        self.frame_ticks = block.frame_ticks
        self._samples: dict[int, np.ndarray] = {}
        self.next_frame_tick = 0  # first tick of the next frame to compute
        self.sample_end = 0  # one past the last reference tick held

    def add_sample(self, tick: int, row: np.ndarray) -> None:
        """The stream's sample of tick ``tick`` (a frame boundary, after the last one)."""
        if tick % self.frame_ticks or tick < self.sample_end:
            raise ValueError(f"reference sample of tick {tick}: expected a frame boundary (multiple of "
                             f"{self.frame_ticks}) from tick {self.sample_end} on")
        self._samples[tick] = np.asarray(row, dtype=float)
        self.sample_end = tick + 1

    @property
    def ready(self) -> bool:
        """Whether the samples of both ends of the next frame are held."""
        return self.next_frame_tick + self.frame_ticks in self._samples and self.next_frame_tick in self._samples

    def next_frame(self) -> tuple[int, np.ndarray]:
        """``(first tick, rows of u_o and nominal signals)`` of the next frame (:attr:`ready` must hold)."""
        first, n = self.next_frame_tick, self.frame_ticks
        if not self.ready:
            raise ValueError(f"the reference of the frame at tick {first} needs the samples of ticks {first} "
                             f"and {first + n}; held: {sorted(self._samples)}")
        start = self._samples.pop(first)
        rows = np.vstack([np.tile(start, (n, 1)), self._samples[first + n]])
        frame = self.block.step({self.axis: rows})
        self.next_frame_tick = first + n
        return first, np.hstack([frame.inputs, frame.nominal])
