"""The amplitude spectrum of a tracking error, and its strongest line (a periodic disturbance shows there)."""

from __future__ import annotations

import numpy as np

from stage_cell.analysis.loading import RunData


def error_spectrum(error: np.ndarray, tick_period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum of ``error``: ``(frequencies_hz, amplitude)``.

    Periodic Hann window, amplitude-corrected (divided by the window's sum and
    doubled except at 0 Hz and Nyquist), so a sine of amplitude ``A`` on a bin
    shows a peak of ``A`` (off a bin up to 15 % less: the Hann scalloping loss),
    and a constant ``c`` shows ``c`` at 0 Hz. Units: those of ``error``.
    """
    error = np.asarray(error, dtype=float)
    n = error.size
    if n < 2:
        raise ValueError("the spectrum needs at least two samples")
    window = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / n)
    amplitude = np.abs(np.fft.rfft(error * window)) * (2.0 / window.sum())
    amplitude[0] /= 2
    if n % 2 == 0:
        amplitude[-1] /= 2
    return np.fft.rfftfreq(n, d=tick_period_s), amplitude


def error_lines(run: RunData, above_hz: float = 1.0) -> dict[str, dict[str, float]]:
    """The strongest line of each axis's error spectrum above ``above_hz``: ``{axis: {frequency_hz, amplitude}}``.

    A periodic disturbance shows here (000 Sec. 9.5: the linear motors' 5 Hz ripple in the x error);
    below ``above_hz`` the spectrum of a move's own error dominates. Amplitudes as :func:`error_spectrum`.
    """
    lines = {}
    for axis in run.axes:
        _, error = run.error(axis)
        if error.size < 2:
            continue
        frequencies, amplitude = error_spectrum(error, run.tick_period_s)
        band = np.flatnonzero(frequencies > above_hz)
        if band.size:
            best = band[int(np.argmax(amplitude[band]))]
            lines[axis] = {"frequency_hz": float(frequencies[best]), "amplitude": float(amplitude[best])}
    return lines
