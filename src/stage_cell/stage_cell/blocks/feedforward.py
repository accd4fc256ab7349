"""Feedforward block: reference frames in, lifted feedforward frames out (any core method)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from stage_cell.core.feedforward import FeedforwardFrame


class FeedforwardBlock:
    """Runs one of :mod:`stage_cell.core.feedforward`'s methods frame by frame.

    ``step(reference)`` takes the reference frame of frame ``i`` (``n_r + 1``
    ticks per axis) and returns ``u_o`` and the nominal signals for the frame's
    ``n_r`` ticks. Frames must be given in order.
    """

    def __init__(self, method: object, frame_ticks: int) -> None:
        if method.frame_ticks != frame_ticks:
            raise ValueError(
                f"the feedforward frame is {method.frame_ticks} ticks but T_r is {frame_ticks} ticks"
            )
        self.method = method
        self.frame_ticks = frame_ticks
        self.input_names: tuple[str, ...] = tuple(method.input_names)
        self.nominal_names: tuple[str, ...] = tuple(method.nominal_names)
        self.frames_done = 0

    def reset(self) -> None:
        self.method.reset()
        self.frames_done = 0

    def step(self, reference: Mapping[str, np.ndarray]) -> FeedforwardFrame:
        """One frame from its reference frame (``n_r + 1`` ticks per axis)."""
        frame = self.method.frame(reference)
        self.frames_done += 1
        return frame

    def step_chunk(self, reference: Mapping[str, np.ndarray], count: int) -> FeedforwardFrame:
        """``count`` consecutive frames from ``count n_r + 1`` reference ticks per axis.

        Engines call this with the trajectory block's chunks (fixed boundaries), so
        every engine performs the same arithmetic and gets the same samples.
        """
        frames = self.method.frames(reference, count)
        self.frames_done += count
        return frames
