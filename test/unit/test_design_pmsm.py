"""``stagecell design pmsm_robustness`` (000 Sec. 6.4.5, Fig. 6.9-6.13): the numbers of the text's figures.

Predicted from Table 6.1, the 100 Hz / 10 Hz loops and J + 50 % (the text's); the speed profile is chosen.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from stage_cell.config import ConfigError
from stage_cell.design import run_design


def test_the_non_cancelling_speed_pi_rejects_the_inertia_error_better_and_both_keep_margins() -> None:
    """Fig. 6.10-6.13: with J + 50 % the PI of eq. (6.18)-(6.19) has the smaller ``|w / Delta i_0|`` (at 1 Hz and
    at its peak) and the smaller speed error on the profile; both loops keep positive margins, the
    non-cancelling one less phase; on the nominal drive both track perfectly (eq. (6.15) = 1)."""
    data = run_design("pmsm_robustness").data
    cancelling, placed = data["speed_pis"]["cancelling"], data["speed_pis"]["placed"]
    assert data["smaller_disturbance_response"] == "placed"
    assert placed["from_current"]["at_1_hz"] < cancelling["from_current"]["at_1_hz"] / 3
    assert placed["from_current"]["peak"] < cancelling["from_current"]["peak"]
    assert placed["max_speed_error_rad_per_s"] < cancelling["max_speed_error_rad_per_s"]
    for pi in (cancelling, placed):
        assert pi["max_speed_error_nominal_rad_per_s"] < 1e-6 * 100.0
        for case in pi["margins"].values():
            assert case["phase_margin_deg"] > 30 and case["gain_margin_db"] > 6
    assert placed["margins"]["inertia_error"]["phase_margin_deg"] < cancelling["margins"]["inertia_error"][
        "phase_margin_deg"]


def test_fig_6_9_the_current_variation_is_the_inertia_error_times_the_acceleration() -> None:
    """Eq. (6.16) with only J wrong: ``Delta i_0 / r = Delta J s / K_t``, 10 times larger per decade."""
    variations = run_design("pmsm_robustness").data["input_variations"]["current"]
    assert variations["1_hz"] == pytest.approx(0.5 * 4.0e-4 * 2 * 3.141592653589793 / 0.44, rel=1e-12)
    assert variations["10_hz"] == pytest.approx(10 * variations["1_hz"], rel=1e-12)


def test_the_command_prints_json_and_a_wrong_key_is_named(repo: Path, tmp_path: Path) -> None:
    proc = subprocess.run([str(repo / ".venv/bin/stagecell"), "design", "pmsm_robustness", "--json"],
                          capture_output=True, text=True, timeout=120, cwd=repo)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["smaller_disturbance_response"] == "placed"
    spec = (repo / "config" / "designs" / "pmsm_robustness.yaml").read_text()
    (tmp_path / "misspelt.yaml").write_text(spec.replace("damping:", "dampng:"))
    with pytest.raises(ConfigError, match="misspelt.yaml: damping: required key is missing"):
        run_design(str(tmp_path / "misspelt.yaml"))
    (tmp_path / "extra.yaml").write_text(spec + "inertia_factr: 2.0\n")
    with pytest.raises(ConfigError, match="inertia_factr"):
        run_design(str(tmp_path / "extra.yaml"))


def test_fig_6_7_k_t_is_the_most_sensitive_feedforward_parameter_then_j_and_r_the_least() -> None:
    """Sec. 6.4.4 in the continuous analysis: K_t (with K_e) first, J second, robust to R (its worst error under a
    tenth of K_t's); L against B is reported as it comes out on the chosen profile (here B before L: the
    viscous torque matters while the speed is held), not asserted."""
    data = run_design("pmsm_robustness").data
    ranking, sensitivity = data["ranking"], data["feedforward_sensitivity_rad_per_s"]
    print(ranking, {k: max(v) for k, v in sensitivity.items()})
    assert ranking[:2] == ["K_t", "J"] and ranking[-1] == "R"
    assert max(sensitivity["R"]) < max(sensitivity["K_t"]) / 10
    assert set(ranking) == {"K_t", "J", "L", "B", "R"}



def test_the_design_shows_the_single_rate_speed_inverse_ringing_and_the_1_khz_current_loop_limit() -> None:
    """000 Sec. 6.4: eq. (6.8)'s ZOH zero at 140 us is next to -1 ("almost unstable"): a single-rate inverse forced on
    the profile carries an alternating input that decays by 0.22 % per sample, so 100 ms (714 samples) after the
    profile it is still about 0.9978^714 = 0.21 of its size; Sec. 6.3.3: the 1 kHz PI with a sample of delay is
    unstable at 5 kHz, stable at 10 kHz."""
    data = run_design("pmsm_robustness").data
    ring = data["singlerate_speed_inverse"]
    assert -0.999 < ring["zero"] < -0.997
    assert ring["ring_relative"] > 0.05
    samples = ring["after_s"] / 1.4e-4
    assert ring["ring_after_V"] / ring["ring_V"] == pytest.approx(abs(ring["zero"]) ** samples, rel=0.1)
    check = data["current_loop_check"]
    assert check["stable"] == {"5000_hz": False, "10000_hz": True}
