"""``stagecell design lssco_nano_stage --json``: 000 Table 7.2 and the Fig. 7.9 noise case.

Each assertion against a seed number says which kind it is (README, "Seed numbers: reproduced or
fitted"):

* regression pin: the observer poles (``config/designs/lssco_nano_stage.yaml``) were fitted from
  Table 7.2 rows 1-2 (minimum-order velocity and disturbance, full-order velocity), so agreement
  with those numbers is not a reproduction;
* reproduction: predicted, not fitted -- the full-order disturbance, the order of the rows and the
  Fig. 7.9 noise case.

The LSSCO row itself is deliberately not asserted against the text: ours, 5.58e-5 m/s / 7.46 mN,
is 35 % / 32 % below the printed 8.58e-5 m/s / 11.0 mN (README, "Why the LSSCO row of Table 7.2
is not reproduced").
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
STAGECELL = ROOT / ".venv" / "bin" / "stagecell"
OBSERVERS = ("singlerate_minimum_order", "singlerate_full_order", "lssco")


@pytest.fixture(scope="module")
def result() -> dict:
    done = subprocess.run(
        [str(STAGECELL), "design", "lssco_nano_stage", "--json"], capture_output=True, text=True, timeout=120,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.fixture(scope="module")
def spec() -> dict:
    return yaml.safe_load((ROOT / "config" / "designs" / "lssco_nano_stage.yaml").read_text())


def test_plant_is_table_7_1(result: dict) -> None:
    """Input check: the 000 Table 7.1 values copied into the plant and design files (not a result)."""
    plant = result["plant"]
    assert result["kind"] == "lssco" and result["spec"] == "lssco_nano_stage"
    assert (plant["M_kg"], plant["B_N_s_per_m"], plant["T_u_s"], plant["N"]) == (14.3, 22.8, 0.0005, 4)
    assert plant["input_dead_time_samples"] == 1 and plant["output_dead_time_samples"] == 1
    assert plant["resolution_m"] == 1e-7


def test_table_7_2_has_the_text_values_next_to_ours_and_lssco_is_smallest(result: dict, spec: dict) -> None:
    rows = result["table_7_2"]
    assert set(rows) == set(OBSERVERS)
    # the text's column is echoed from the spec (no computation)
    for name in OBSERVERS:
        text = spec["text_table_7_2"][name]
        assert rows[name]["text_velocity_3sigma_m_s"] == text["velocity_m_s"]
        assert rows[name]["text_disturbance_3sigma_N"] == text["disturbance_N"]
    for key in ("velocity_3sigma_m_s", "disturbance_3sigma_N"):
        values = [rows[name][key] for name in OBSERVERS]
        # 000 Table 7.2: min-order > full-order > LSSCO. Reproduction: predicted, not fitted, for
        # full-order > LSSCO and for the disturbance; the velocity's min-order > full-order is a
        # regression pin (both velocities were fitted: 10.5e-5 and 9.62e-5 m/s)
        assert values[0] > values[1] > values[2] > 0, (key, values)
    assert result["smallest"] == {"velocity": "lssco", "disturbance": "lssco"}
    # reproduction: predicted, not fitted -- the full-order disturbance (the extra pole was fitted to
    # the full-order velocity only) comes out within 5 % of the text's 12.6 mN (ours 12.84 mN)
    full = rows["singlerate_full_order"]
    assert abs(full["disturbance_3sigma_N"] / full["text_disturbance_3sigma_N"] - 1) < 0.05
    # regression pin: fitted from Table 7.2 row 1 (the poles 223 Hz / 1.5 Hz were chosen to give
    # 10.5e-5 m/s and 14.1 mN), not a reproduction
    minimum = rows["singlerate_minimum_order"]
    assert abs(minimum["velocity_3sigma_m_s"] / minimum["text_velocity_3sigma_m_s"] - 1) < 0.05
    assert abs(minimum["disturbance_3sigma_N"] / minimum["text_disturbance_3sigma_N"] - 1) < 0.05


def test_observers_share_the_low_frequency_sensitivity(result: dict) -> None:
    design = result["observers"]
    taus = [design[name]["low_frequency_sensitivity_s"] for name in OBSERVERS]
    assert max(taus) - min(taus) < 1e-6 * taus[0]
    assert design["lssco"]["N"] == 4 and design["lssco"]["kind"] == "minimum_order"
    full = design["singlerate_full_order"]
    assert full["kind"] == "full_order" and len(full["poles_hz"]) == 3


def test_moving_difference_delay_and_noise(result: dict) -> None:
    md = result["moving_difference"]
    # the delay behind the true velocity (no seed number): eq. (7.2) N/2 samples plus the one output
    # dead time, N/2 + n_do = 1.5 and 3.0 samples; the input dead time delays the plant, not its
    # measurement (measured so by the independent check of ../shared/notes/table-7-2.md)
    assert md["moving_difference_N1"]["delay_samples"] == 1.5 and md["moving_difference_N4"]["delay_samples"] == 3.0
    assert md["moving_difference_N4"]["velocity_3sigma_m_s"] < md["moving_difference_N1"]["velocity_3sigma_m_s"] / 2


def test_noise_case_of_fig_7_9_leaves_only_the_lssco_unaffected(result: dict) -> None:
    """Reproduction: predicted, not fitted -- 000 Fig. 7.9 (qualitative): 100 nm at 500 Hz moves the
    singlerate estimates and leaves the LSSCO's (N T_u = 2 ms) unchanged. The thresholds are ours."""
    noise = result["noise_case"]
    assert noise["amplitude_m"] == 1e-7 and noise["frequency_hz"] == 500.0
    methods = noise["methods"]
    clean = result["table_7_2"]
    lssco = methods["lssco"]
    for name in ("singlerate_minimum_order", "singlerate_full_order"):
        other = methods[name]
        # the others' estimates move by more than their quantization error...
        assert other["max_velocity_change_m_s"] > clean[name]["velocity_3sigma_m_s"]
        assert other["max_disturbance_change_N"] > clean[name]["disturbance_3sigma_N"]
        assert other["velocity_3sigma_m_s"] > 2 * clean[name]["velocity_3sigma_m_s"]
        # ...the LSSCO's by a vanishing fraction of that
        assert lssco["max_velocity_change_m_s"] < 1e-5 * other["max_velocity_change_m_s"]
        assert lssco["max_disturbance_change_N"] < 1e-3 * other["max_disturbance_change_N"]
    assert abs(lssco["velocity_3sigma_m_s"] / clean["lssco"]["velocity_3sigma_m_s"] - 1) < 1e-3
    response = noise["response_at_noise_frequency"]
    assert response["lssco"]["velocity_per_position_1_s"] < 1e-9 * response["singlerate_minimum_order"][
        "velocity_per_position_1_s"]


def test_the_reported_delay_is_the_measured_delay_of_the_moving_difference(result: dict) -> None:
    """On a ramp in velocity, v_dif[k] = v(t_k - delay T_u) exactly: the delay the design reports is that one.

    The measured position is the true one ``n_do`` samples late (the output dead time); the input dead
    time shifts the plant's own motion, so it is no part of the estimate's lag behind the true velocity.
    """
    from stage_cell.core.observers import moving_difference

    T = 1 / 2000  # 000 Table 7.1
    n_do = 1  # 000 Table 7.1: one T_u of output dead time
    a = 0.3  # m/s^2, a constant acceleration: the velocity is a ramp
    k = np.arange(200)
    y = 0.5 * a * np.maximum(k - n_do, 0) ** 2 * T**2  # the position measured n_do samples late
    for name, row in result["moving_difference"].items():
        N = int(name.rsplit("N", 1)[1])
        v_dif = moving_difference(y, N, T)[50:]
        measured_delay = k[50:] - v_dif / (a * T)  # v(t - d T) = a (k - d) T
        np.testing.assert_allclose(measured_delay, row["delay_samples"], rtol=0, atol=1e-9)
