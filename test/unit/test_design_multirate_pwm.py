"""``stagecell design multirate_pwm_nano_stage`` (000 Ch. 5): G_vib, the frames, the pulse check, the voltage."""

from __future__ import annotations

import math

import pytest

from stage_cell.design import run_design


def test_the_design_reports_g_vib_the_frames_the_pulse_check_and_the_voltage() -> None:
    """Predicted from the printed numbers (Table 5.1, eq. (5.12), V_dc 60 V) and the chosen move (1 um in 2 ms):
    G_vib at 670 / 690 Hz (Sec. 5.5); T_r = n T_u per method, the VSF's frame n_v = 2 T_u shorter than the
    vibration-suppression PTC's (Sec. 5.5); the pulses' volt-seconds exact to rounding; the move asks about
    24 V of the 42.4 V linear range (the issue's estimate), so the range allows about 1.8 um in 2 ms."""
    result = run_design("multirate_pwm_nano_stage")
    data = result.data
    assert data["g_vib"]["resonance_hz"] == pytest.approx(670.0, abs=0.5)
    assert data["g_vib"]["anti_resonance_hz"] == pytest.approx(690.0, abs=0.5)
    assert data["frame_ticks"] == {"proposed": 3, "conventional_1": 2, "conventional_2": 3,
                                   "vibration_suppression_ptc": 5, "proposed_vsf": 3}
    assert data["vsf_frame_saving_ticks"] == 2
    assert data["T_r_s"]["proposed"] == pytest.approx(0.6e-3)
    assert data["pulse_check"]["max_relative_volt_seconds_error"] < 1e-12
    voltage = data["voltage"]
    assert voltage["linear_range_V"] == pytest.approx(60 / math.sqrt(2))
    assert 20.0 < voltage["asked_V"] < 28.0 and voltage["stroke_m"] == pytest.approx(1e-6)
    assert voltage["stroke_at_linear_range_m"] == pytest.approx(1e-6 * voltage["linear_range_V"] / voltage["asked_V"])
    assert any("n_v T_u" in line for line in result.table)
