"""000 Ch. 6, the PMSM drive's math (stage_cell.core.pmsm): the text's predictions, checked without ROS.

Every figure here is predicted by the equations (Table 6.1 as read in the module docstring); nothing is fitted.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stage_cell.core.discretize import zoh
from stage_cell.core.feedforward import MultirateVSPTC
from stage_cell.core.lti import StateSpace
from stage_cell.core.pmsm import (
    PmsmParameters,
    SinglerateInverseError,
    current_loop_poles,
    current_path,
    current_pi,
    drive_model,
    loop_margins,
    response_figures,
    sampled_zeros,
    singlerate_inverse,
    speed_loop_analysis,
    speed_path,
    speed_pi_cancelling,
    speed_pi_placed,
    zoh_transfer_function,
)

P = PmsmParameters()
MODEL = drive_model(P, angle=False)  # eq. (6.4) and (6.8): [i, w] from V


def _simulate(system: StateSpace, inputs: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
    """Outputs of a discrete system for the input rows given (states from ``x0`` or rest)."""
    x = np.zeros(system.n_states) if x0 is None else x0
    out = np.empty((len(inputs), system.C.shape[0]))
    for k, u in enumerate(inputs):
        out[k] = system.C @ x + system.D @ u
        x = system.A @ x + system.B @ u
    return out


def test_table_6_1_as_read_makes_k_t_twice_k_e_and_a_scaled_k_t_scales_k_e() -> None:
    assert P.K_t_N_m_per_A == 2 * P.K_e_V_s_per_rad  # Sec. 6.4.4
    half = P.scaled(K_t=0.5, J=1.5)
    assert half.K_t_N_m_per_A == 0.22 and half.K_e_V_s_per_rad == 0.11 and half.J_kg_m2 == pytest.approx(6e-4)
    with pytest.raises(ValueError, match="no PMSM parameter"):
        P.scaled(Kt=1.1)
    with pytest.raises(ValueError, match="L_H"):
        PmsmParameters(L_H=math.nan)


def test_the_speed_models_zoh_zero_at_140_us_is_next_to_minus_one_and_its_inverse_is_refused() -> None:
    """Eq. (6.8) has relative degree two: its ZOH model's zero is "almost unstable" (Sec. 6.4), about -0.998."""
    (zero,) = sampled_zeros(MODEL, "omega_rad_per_s", 140e-6)
    print(f"ZOH zero of eq. (6.8) at 140 us: {zero.real:.6f}")
    assert -0.999 < zero.real < -0.997 and zero.imag == 0
    # a single-rate inverse has that zero as its pole: its response alternates sign every sample (Nyquist) and
    # decays by 0.2 % per sample, so a step of the desired speed leaves a ring of hundreds of samples
    ring = zero.real ** np.arange(500)
    assert np.all(np.sign(ring[1::2]) == -1) and abs(ring[-1]) > 0.3
    with pytest.raises(SinglerateInverseError, match="ring at the Nyquist frequency"):
        singlerate_inverse(MODEL, "omega_rad_per_s", 140e-6)


def test_the_current_models_zoh_zero_is_near_the_mapped_mechanical_zero_and_its_inverse_is_stable() -> None:
    """Eq. (6.4)'s zero ``-B/J`` maps to about ``e^{-B T/J}`` (a ZOH maps poles exactly, zeros to O(T^2))."""
    (zero,) = sampled_zeros(MODEL, "i_q_A", 2e-4)
    mapped = math.exp(-P.B_N_m_s_per_rad / P.J_kg_m2 * 2e-4)
    assert zero.imag == 0 and abs(zero.real - mapped) < (P.R_ohm / P.L_H * 2e-4) ** 2
    inverse = singlerate_inverse(MODEL, "i_q_A", 2e-4)
    assert np.max(np.abs(np.linalg.eigvals(inverse.A))) < 1


@pytest.mark.parametrize("carrier_hz", [5000.0, 10000.0])
def test_singlerate_current_feedforward_tracks_at_every_sample_on_the_nominal_plant(carrier_hz: float) -> None:
    """Eq. (6.5)-(6.7): ``C_1 = 1/(z P_i[z])`` fed ``r[k] = i_d[k+1]`` gives ``i[k] = i_d[k]`` on the drive with
    its back-EMF (the full model of Fig. 6.2, not eq. (6.4) alone), from rest, a 100 Hz sine of 1 A."""
    period = 1.0 / carrier_hz
    ticks = np.arange(int(0.05 / period) + 1)
    desired = np.sin(2 * math.pi * 100.0 * ticks * period)
    feedforward = singlerate_inverse(MODEL, "i_q_A", period)
    voltage = _simulate(feedforward, desired[1:, None])
    plant = zoh(drive_model(P), period)
    current = _simulate(plant, voltage)[:, 0]
    assert np.max(np.abs(current - desired[:-1])) <= 1e-12
    assert np.max(np.abs(voltage)) < 200  # about R + j w L of 1 A at 100 Hz: 82 V, plus the back-EMF


def test_the_1_khz_current_pi_with_a_sample_of_delay_is_unstable_at_a_5_khz_carrier_and_stable_at_10_khz() -> None:
    """Sec. 6.3.3: "A bandwidth of 1000 Hz ... cannot be practically achieved for a system with 5-kHz carrier".

    With the computation delay of one sample the pole-cancelled loop is ``K b z^-1 / (z - 1)``, stable while
    ``2 pi f_i T < 1``: 1.26 at 5 kHz, 0.63 at 10 kHz."""
    worst = {(c, d): float(np.max(np.abs(current_loop_poles(P, 1000.0, 1 / c, d))))
             for c in (5000.0, 10000.0) for d in (0, 1)}
    print({k: round(v, 4) for k, v in worst.items()})
    assert worst[(5000.0, 1)] > 1.0
    assert worst[(10000.0, 1)] < 1.0 and worst[(5000.0, 0)] < 1.0 and worst[(10000.0, 0)] < 1.0
    assert max(abs(current_loop_poles(P, 100.0, 1 / 5000.0, 1))) < 1.0  # the 100 Hz loop at 5 kHz is stable


@pytest.mark.parametrize("delay", [0, 1])
def test_the_100_hz_current_loop_gives_the_sine_minus_3_db_and_45_deg_to_a_sample_of_delay(delay: int) -> None:
    """Sec. 6.3.3: the 100 Hz feedback alone shows "a delay of 45 degrees and an attenuation of 3 dB" at 100 Hz,
    eq. (6.3)'s -3.01 dB and -45 deg. The sampled loop (ZOH, Tustin PI) at 5 kHz with a computation delay of
    ``d`` samples is the continuous loop ``e^{-s (d + 1/2) T} / (tau_i s)`` (the ZOH's half sample and the delay):
    the difference from -3.01 dB / -45 deg is that dead time, 3.6 deg of phase at 100 Hz per half sample, and
    the gain it lifts (-2.73 dB with d = 0, -2.11 dB with d = 1)."""
    period = 1 / 5000.0
    num, den = zoh_transfer_function(current_path(P.scaled(K_t=1e-9)), period)  # eq. (6.1): no back-EMF
    c = current_pi(P, 100.0, period)
    z = np.exp(1j * 2 * math.pi * 100.0 * period)
    loop = (c.D[0, 0] + c.C[0, 0] / (z - 1)) * np.polyval(num, z) / np.polyval(den, z) * z ** (-delay)
    sampled = loop / (1 + loop)
    w = 2 * math.pi * 100.0
    continuous = np.exp(-1j * w * (delay + 0.5) * period) / (1j * w / w)  # tau_i = 1 / (2 pi 100 Hz)
    explained = continuous / (1 + continuous)
    gain_db, phase_deg = 20 * math.log10(abs(sampled)), math.degrees(np.angle(sampled))
    print(f"delay {delay}: {gain_db:.3f} dB, {phase_deg:.2f} deg at 100 Hz (with the dead time: "
          f"{20 * math.log10(abs(explained)):.3f} dB, {math.degrees(np.angle(explained)):.2f} deg)")
    assert abs(gain_db - 20 * math.log10(abs(explained))) < 0.05
    assert abs(phase_deg - math.degrees(np.angle(explained))) < 0.3
    assert abs(gain_db + 3.01) < 1.0 and -45 - 3.6 * (2 * delay + 1) - 0.3 < phase_deg < -45


def _cubic_speed(ticks: np.ndarray, period: float, final: float, rise_s: float) -> np.ndarray:
    """omega_d = final (3 s^2 - 2 s^3), s = t / rise (a third-order profile, Sec. 6.4.3), then constant; d0..d3."""
    t = np.minimum(ticks * period, rise_s)
    s = t / rise_s
    moving = ticks * period < rise_s
    return np.column_stack([final * (3 * s**2 - 2 * s**3), final * (6 * s - 6 * s**2) / rise_s * moving,
                            final * (6 - 12 * s) / rise_s**2 * moving, -12 * final / rise_s**3 * moving])


def test_the_multirate_speed_ptc_tracks_at_frames_and_its_nominal_current_is_the_plants() -> None:
    """Eq. (6.12)-(6.14): the multirate PTC on eq. (6.8) with T_r = 2 T_u = 280 us and the extra output
    ``c'_c x`` (the current, eq. (6.4)): on the nominal drive the speed equals the reference at every frame
    instant and the plant's current equals the nominal i_0 at every sample."""
    period = 140e-6
    ff = MultirateVSPTC(speed_path(P), [current_path(P)], period, 3)
    assert ff.frame_ticks == 2 and ff.nominal_names[1] == "i_q_A"
    ticks = np.arange(0, 800)
    reference = _cubic_speed(ticks, period, 100.0, 0.05)
    inputs, nominal = [], []
    for first in range(0, len(ticks) - 2, 2):
        frame = ff.frame({"omega_rad_per_s": reference[first:first + 3]})
        inputs.append(frame.inputs)
        nominal.append(frame.nominal)
    u, nominal = np.vstack(inputs), np.vstack(nominal)
    out = _simulate(zoh(drive_model(P), period), u)
    at_frames = np.arange(0, len(u), 2)
    assert np.max(np.abs(out[at_frames, 1] - reference[at_frames, 0])) <= 1e-12 * 100.0
    assert np.max(np.abs(out[:, 0] - nominal[:, 1])) <= 1e-12 * np.max(np.abs(out[:, 0]))
    assert np.max(np.abs(u)) < 300  # volts for 100 rad/s in 50 ms: within a plausible inverter


def test_the_speed_pis_cancel_the_mechanical_pole_or_place_a_double_pole_at_the_bandwidth() -> None:
    """Eq. (6.10): with the pole cancelled the loop on eq. (6.9) is first order at f_w; eq. (6.18)-(6.20): the
    loop's characteristic polynomial is ``(s + w_cl)^2`` for zeta = 1."""
    period = 1e-6  # near-continuous: the gains are the continuous ones
    w = 2 * math.pi * 10.0
    cancelling = speed_pi_cancelling(P, 10.0, period)
    kp, ki = cancelling.D[0, 0] - cancelling.C[0, 0] / 2, cancelling.C[0, 0] / period
    assert kp / ki == pytest.approx(P.J_kg_m2 / P.B_N_m_s_per_rad) and ki * P.K_t_N_m_per_A / P.B_N_m_s_per_rad \
        == pytest.approx(w)
    placed = speed_pi_placed(P, 10.0, period)
    kp, ki = placed.D[0, 0] - placed.C[0, 0] / 2, placed.C[0, 0] / period
    # J s^2 + (B + K_t kp) s + K_t ki = J (s + w)^2
    np.testing.assert_allclose([P.B_N_m_s_per_rad + P.K_t_N_m_per_A * kp, P.K_t_N_m_per_A * ki],
                               [2 * w * P.J_kg_m2, w * w * P.J_kg_m2], rtol=1e-12)


FREQUENCIES = np.logspace(-1, 3, 4000)


def test_the_proposed_system_tracks_perfectly_on_the_nominal_drive_eq_6_15() -> None:
    """Eq. (6.15) is 1 when the plant is nominal, whichever speed PI."""
    for speed_pi in ("cancelling", "placed"):
        tracking = speed_loop_analysis(P, P, 100.0, 10.0, speed_pi).tracking
        np.testing.assert_allclose(tracking(1j * 2 * math.pi * FREQUENCIES), 1.0, atol=1e-9)


def test_with_50_percent_more_inertia_the_non_cancelling_pi_rejects_the_disturbance_better_with_enough_margin(
) -> None:
    """Sec. 6.4.5, Fig. 6.10-6.13: J + 50 %: ``|w / Delta i_0|`` is smaller without the pole cancellation (the
    mechanical pole -B/J is low), and both speed loops keep positive margins, the non-cancelling one less."""
    true = P.scaled(J=1.5)
    figures, margins = {}, {}
    for speed_pi in ("cancelling", "placed"):
        analysis = speed_loop_analysis(true, P, 100.0, 10.0, speed_pi)
        figures[speed_pi] = response_figures(analysis.from_current, FREQUENCIES)
        margins[speed_pi] = {"J+50%": loop_margins(analysis.speed_loop),
                             "nominal": loop_margins(speed_loop_analysis(P, P, 100.0, 10.0, speed_pi).speed_loop)}
        # eq. (6.17)'s second transfer function as it must read (P_wi P_iu over the denominator), not 1
        assert abs(analysis.from_voltage(1j * 2 * math.pi * 1.0)) < 0.5
    print(figures, margins)
    assert figures["placed"]["at_1_hz"] < figures["cancelling"]["at_1_hz"] / 3
    assert figures["placed"]["peak"] < figures["cancelling"]["peak"]
    for speed_pi in margins:
        for case in margins[speed_pi].values():
            assert case["phase_margin_deg"] > 30 and case["gain_margin_db"] > 6
    assert margins["placed"]["J+50%"]["phase_margin_deg"] < margins["cancelling"]["J+50%"]["phase_margin_deg"]
