"""A resonance and anti-resonance pair, and its inverse as a vibration suppression filter (000 Sec. 5.5).

000 eq. (5.12) models the Nano-stage's primary resonance (670 Hz) with its anti-resonance (690 Hz)
as the biproper factor ``G_vib(s) = (b_2 s^2 + b_1 s + b_0) / (s^2 + a_1 s + a_0)`` of the plant
(eq. (5.1)). It is minimum phase, so its inverse is stable: the vibration suppression filter
``VSF(s) = G_vib(s)^-1`` (eq. (5.13)), discretized by Tustin prewarped at a frequency of choice at the
short period ``T_u`` and put in series with the feedforward input, cancels the pair in the
feedforward path without a trajectory shaped around the mode.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stage_cell.core.discretize import transfer_function_to_state_space, tustin
from stage_cell.core.lti import StateSpace

#: 000 eq. (5.12): numerator and denominator of G_vib(s), descending powers of s
NANO_STAGE_G_VIB = ((0.9429, 32.53, 17_720_000.0), (1.0, 33.5, 17_720_000.0))


@dataclass(frozen=True)
class SecondOrderPair:
    """``G(s) = (b_2 s^2 + b_1 s + b_0) / (a_2 s^2 + a_1 s + a_0)``: a resonance and an anti-resonance."""

    numerator: tuple[float, float, float]
    denominator: tuple[float, float, float]

    def __post_init__(self) -> None:
        for name, coefficients in (("numerator", self.numerator), ("denominator", self.denominator)):
            if len(coefficients) != 3 or not all(math.isfinite(c) for c in coefficients):
                raise ValueError(f"{name} must be three finite coefficients (s^2, s, 1), got {coefficients!r}")
            if not all(c > 0 for c in coefficients):
                raise ValueError(f"{name} {coefficients!r}: every coefficient must be positive for a stable, "
                                 "minimum-phase pair with an invertible factor")

    @property
    def resonance_hz(self) -> float:
        """Natural frequency of the poles, ``sqrt(a_0 / a_2) / 2 pi``."""
        return math.sqrt(self.denominator[2] / self.denominator[0]) / (2 * math.pi)

    @property
    def anti_resonance_hz(self) -> float:
        """Natural frequency of the zeros, ``sqrt(b_0 / b_2) / 2 pi``."""
        return math.sqrt(self.numerator[2] / self.numerator[0]) / (2 * math.pi)

    @property
    def resonance_damping(self) -> float:
        a2, a1, a0 = self.denominator
        return a1 / (2 * math.sqrt(a0 * a2))

    @property
    def anti_resonance_damping(self) -> float:
        b2, b1, b0 = self.numerator
        return b1 / (2 * math.sqrt(b0 * b2))

    @property
    def dc_gain(self) -> float:
        return self.numerator[2] / self.denominator[2]

    def inverse(self) -> SecondOrderPair:
        """``1 / G(s)``: the vibration suppression filter of 000 eq. (5.13)."""
        return SecondOrderPair(self.denominator, self.numerator)

    def frequency_response(self, frequency_hz: Sequence[float] | np.ndarray) -> np.ndarray:
        s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
        return np.polyval(self.numerator, s) / np.polyval(self.denominator, s)

    def state_space(self) -> StateSpace:
        """A continuous realization (biproper: ``D = b_2 / a_2``)."""
        return transfer_function_to_state_space(self.numerator, self.denominator)


def vibration_suppression_filter(pair: SecondOrderPair, period_s: float, prewarp_hz: float) -> StateSpace:
    """``VSF[z]``: ``pair``'s inverse by Tustin at ``period_s``, prewarped at ``prewarp_hz`` (000 Sec. 5.5).

    At ``prewarp_hz`` the discrete filter's response equals the continuous inverse's exactly; the text
    prewarps without saying where (a choice; the resonance is where the cancellation matters).
    """
    return tustin(pair.inverse().state_space(), period_s, prewarp_hz=prewarp_hz)
