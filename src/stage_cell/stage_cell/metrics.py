"""Tracking metrics of a run: errors at frame instants and between them, RMS, settling.

Errors are reference minus output in SI units (m or rad). The settling time is
measured from the end of the motion (the start of the trajectory's final
segment: the end of the move, or for a scan the end of the acceleration, like
t_set of 000 Table 2.2) until the error stays inside the tolerance band.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TrackingMetrics:
    max_error_at_frames: float
    max_error: float
    rms_error: float
    three_sigma: float
    settling_time: float | None  # seconds; None if the error never stays inside the band

    def as_dict(self) -> dict[str, float | None]:
        return {
            "max_error_at_frames": self.max_error_at_frames,
            "max_error": self.max_error,
            "rms_error": self.rms_error,
            "three_sigma": self.three_sigma,
            "settling_time": self.settling_time,
        }


def settling_time(error: np.ndarray, start_tick: int, tolerance: float, tick_period_s: float) -> float | None:
    """Seconds from ``start_tick`` until ``|error|`` stays ``<= tolerance`` to the end.

    ``None`` when the last sample is outside the band or there is no sample after
    ``start_tick``; ``0.0`` when the error is inside the band from ``start_tick`` on.
    """
    tail = np.abs(error[start_tick:])
    if tail.size == 0 or not math.isfinite(tolerance) or tail[-1] > tolerance:
        return None
    outside = np.flatnonzero(tail > tolerance)
    if outside.size == 0:
        return 0.0
    return float((outside[-1] + 1) * tick_period_s)


def tracking_metrics(
    error: np.ndarray, frame_ticks: int, tick_period_s: float, settle_start_tick: int, tolerance: float | None,
) -> TrackingMetrics:
    error = np.asarray(error, dtype=float)
    absolute = np.abs(error)
    return TrackingMetrics(
        max_error_at_frames=float(absolute[::frame_ticks].max()),
        max_error=float(absolute.max()),
        rms_error=float(np.sqrt(np.mean(error**2))),
        three_sigma=float(3 * np.std(error)),
        settling_time=(
            settling_time(error, settle_start_tick, tolerance, tick_period_s) if tolerance is not None else None
        ),
    )
