"""Feedforward block: reference frames in, lifted feedforward frames out (any core method)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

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
