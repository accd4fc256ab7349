"""G_vib and the vibration suppression filter of 000 Sec. 5.5, eq. (5.12)-(5.13)."""

from __future__ import annotations

import numpy as np
import pytest

from stage_cell.core.vibration_filter import NANO_STAGE_G_VIB, SecondOrderPair, vibration_suppression_filter

T_U = 0.2e-3  # the carrier period, 000 Sec. 5.2


def test_the_printed_coefficients_give_the_printed_resonance_and_anti_resonance() -> None:
    """000 Sec. 5.5: "the primary resonance mode at 670 Hz and the anti-resonance mode at 690 Hz" (Fig. 5.2),
    from the coefficients of eq. (5.12) (a consistency check of the two printed statements)."""
    pair = SecondOrderPair(*NANO_STAGE_G_VIB)
    assert pair.resonance_hz == pytest.approx(670.0, abs=1.0)  # 669.96 Hz
    assert pair.anti_resonance_hz == pytest.approx(690.0, abs=1.0)  # 689.9 Hz
    assert pair.dc_gain == 1.0
    assert 0 < pair.resonance_damping < 0.01 and 0 < pair.anti_resonance_damping < 0.01


def test_the_vsf_is_the_inverse_and_its_tustin_form_matches_it_at_the_prewarp_frequency() -> None:
    pair = SecondOrderPair(*NANO_STAGE_G_VIB)
    vsf = pair.inverse()
    f = np.array([1.0, 100.0, 669.96, 689.9, 2000.0])
    np.testing.assert_allclose(pair.frequency_response(f) * vsf.frequency_response(f), 1.0, rtol=1e-12)
    discrete = vibration_suppression_filter(pair, T_U, prewarp_hz=pair.resonance_hz)
    assert discrete.dt == T_U
    assert np.all(np.abs(np.linalg.eigvals(discrete.A)) < 1)  # stable: G_vib is minimum phase

    def response(frequency_hz: float) -> complex:
        z = np.exp(2j * np.pi * frequency_hz * T_U)
        return complex((discrete.C @ np.linalg.solve(z * np.eye(discrete.n_states) - discrete.A, discrete.B)
                        + discrete.D)[0, 0])

    at = pair.resonance_hz
    assert response(at) == pytest.approx(complex(vsf.frequency_response([at])[0]), rel=1e-9)
    assert response(0.0) == pytest.approx(1.0, rel=1e-12)
    # away from the prewarp frequency Tustin's warping moves the notch: not equal at the anti-resonance
    off = pair.anti_resonance_hz
    assert abs(response(off) / vsf.frequency_response([off])[0] - 1) > 1e-3


def test_a_pair_that_cannot_be_inverted_stably_is_refused() -> None:
    with pytest.raises(ValueError, match="minimum-phase"):
        SecondOrderPair((1.0, -3.0, 1e7), (1.0, 33.5, 1.772e7))  # zeros in the right half plane
    with pytest.raises(ValueError, match="three finite"):
        SecondOrderPair((1.0, float("nan"), 1e7), (1.0, 33.5, 1.772e7))
