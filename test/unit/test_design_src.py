"""``stagecell design src_nano_stage|src_two_inertia --json``: shape and pinned margins (000 Tables 8.2, 8.4).

Each assertion against a seed number says which kind it is (README, "Seed numbers: reproduced or
fitted"):

* regression pin: the SISO notch (zeta, depth) was chosen in ``config/designs/src_*.yaml`` to give
  the SISO nominal margins of Table 8.2 (9.7 dB / 30.1 deg) and Table 8.4 (12.2 dB / 30.2 deg);
  agreement with those is not a reproduction;
* reproduction: predicted, not fitted -- the SIMO margins (Table 8.2, all rows; Table 8.4 under the
  reading without the HPF) and "Unstable" for the perturbed SISO rows of Table 8.2.

Values to three decimals, the sampled loops, the gain-reduction margin and the real-plant reading
have no printed counterpart: they pin our own output.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
STAGECELL = REPO / ".venv" / "bin" / "stagecell"
KEYS = ["stable", "gain_margin_db", "gain_reduction_margin_db", "phase_margin_deg",
        "gain_crossover_hz", "phase_crossover_hz"]


def _design(*args: str) -> dict:
    out = subprocess.run([str(STAGECELL), "design", *args, "--json"], capture_output=True, text=True, timeout=120,
                         cwd=REPO)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.fixture(scope="module")
def nano(tmp_path_factory: pytest.TempPathFactory) -> dict:
    plots = tmp_path_factory.mktemp("plots")
    payload = _design("src_nano_stage", "--plots", str(plots))
    payload["_plots_dir"] = plots
    return payload


# pinned: continuous loop with the exact 0.6 ms dead time, and sampled at 200 us. Regression pins of
# our own values: the SISO rows were fitted to Table 8.2 (notch), the SIMO rows are predicted values
# pinned to 0.005; the text prints neither the third decimal nor the sampled loops
PINNED = {
    ("nominal", "siso"): (True, 9.709, 30.065),
    ("nominal", "simo"): (True, 17.803, 35.653),
    ("nominal", "siso_sampled"): (True, 9.590, 29.810),
    ("nominal", "simo_sampled"): (True, 16.491, 34.617),
}


def test_shape_and_reference(nano: dict) -> None:
    assert nano["spec"] == "src_nano_stage" and nano["kind"] == "self_resonance_cancellation"
    assert set(nano["cases"]) == {"nominal", "k_theta_half", "inertia_x5"}
    for case in nano["cases"].values():
        for loop in ("siso", "simo", "siso_sampled", "simo_sampled"):
            assert list(case[loop]) == KEYS
    # the text's Table 8.2 echoed from the spec (no computation)
    assert nano["reference"]["nominal"]["siso"] == {"gain_margin_db": 9.7, "phase_margin_deg": 30.1}
    assert nano["reference"]["k_theta_half"]["siso"] is None
    assert set(nano["real_plant_cases"]) == {"k_theta_half", "inertia_x5"}
    assert nano["plant"]["dead_time_s"] == pytest.approx(6e-4)


def test_pinned_margins_and_table_8_2(nano: dict) -> None:
    cases = nano["cases"]
    for (case, loop), (stable, gm, pm) in PINNED.items():
        m = cases[case][loop]
        assert m["stable"] is stable
        assert m["gain_margin_db"] == pytest.approx(gm, abs=0.005), (case, loop)
        assert m["phase_margin_deg"] == pytest.approx(pm, abs=0.005), (case, loop)
    # the continuous values round to the text's Table 8.2 nominal row:
    # siso -- regression pin: fitted from Table 8.2 nominal (notch zeta 0.5, depth 0.025), not a reproduction
    # simo -- reproduction: predicted, not fitted (17.8 dB / 35.7 deg)
    for loop in ("siso", "simo"):
        ref = nano["reference"]["nominal"][loop]
        assert round(cases["nominal"][loop]["gain_margin_db"], 1) == ref["gain_margin_db"]
        assert round(cases["nominal"][loop]["phase_margin_deg"], 1) == ref["phase_margin_deg"]
    # SISO conditionally stable: the double integrator's phase dips below -180 deg near 2 Hz
    # (regression pin of our own value; the text prints no gain-reduction margin)
    assert cases["nominal"]["siso"]["gain_reduction_margin_db"] == pytest.approx(14.515, abs=0.005)
    # SIMO unchanged across the cases; SISO unstable in both perturbed ones (continuous and sampled).
    # Reproduction: predicted, not fitted -- Table 8.2 rows k_theta_n = 0.5 k_theta and J_n = 5 J
    # (SIMO 17.8 dB / 35.7 deg, SISO "Unstable"), under the design-model reading of the rows (the one
    # that matches; see test_real_plant_reading_and_simulations for the other)
    for case in ("k_theta_half", "inertia_x5"):
        for loop in ("simo", "simo_sampled"):
            assert cases[case][loop] == cases["nominal"][loop]
        assert cases[case]["siso"]["stable"] is False
        assert cases[case]["siso_sampled"]["stable"] is False
        assert cases[case]["closed_loop"]["siso"]["internally_stable"] is False


def test_real_plant_reading_and_simulations(nano: dict) -> None:
    """The other reading of Table 8.2 (real plant perturbed) and the Fig. 8.12-8.13 runs.

    No assertion here is against a printed number: the real-plant reading does not give the text's
    rows (SISO stays stable, SIMO PM 21.3 deg), so these are regression pins of our own values; the
    SIMO-vs-SISO tracking ratio is the qualitative claim of 000 Sec. 8.6.2 ("improved drastically",
    shown there by experiment), predicted, with a threshold of ours.
    """
    real = nano["real_plant_cases"]
    # the reading (real plant perturbed): the SISO loop stays stable, with a smaller GM
    assert real["k_theta_half"]["siso"]["stable"] is True
    assert real["k_theta_half"]["siso"]["gain_margin_db"] == pytest.approx(6.827, abs=0.005)
    # ... and the SIMO GM is unchanged while the uncancelled residue adds a crossover near the moved resonance
    assert real["k_theta_half"]["simo"]["gain_margin_db"] == pytest.approx(17.80, abs=0.01)
    assert real["k_theta_half"]["simo"]["phase_margin_deg"] == pytest.approx(21.322, abs=0.005)
    sims = nano["simulations"]
    assert set(sims) == {"src_siso_fb", "src_siso_vsptc_fb", "src_simo_fb", "src_simo_vsptc_fb"}
    assert sims["src_simo_vsptc_fb"]["max_error"] < sims["src_siso_vsptc_fb"]["max_error"] / 10
    names = sorted(Path(p).name for p in nano["plots"])
    assert "src_tracking.png" in names and "src_nyquist_nominal.png" in names and "src_bode_nominal.png" in names
    assert all((nano["_plots_dir"] / n).stat().st_size > 1000 for n in names)


def test_two_inertia_table_8_4() -> None:
    data = _design("src_two_inertia")
    nominal = data["cases"]["nominal"]
    # regression pin: fitted from Table 8.4 SISO 12.2 dB / 30.2 deg (notch zeta 1.0, depth 0 chosen
    # for it), not a reproduction
    assert nominal["siso"]["gain_margin_db"] == pytest.approx(12.225, abs=0.005)
    assert nominal["siso"]["phase_margin_deg"] == pytest.approx(30.171, abs=0.005)
    # reproduction: predicted, not fitted -- Table 8.4 SIMO Inf / 43.5 deg, but under a reading chosen to
    # match: the 1 Hz HPF that 000 Sec. 8.7.3 names is dropped
    assert nominal["simo"]["gain_margin_db"] == "inf"
    assert nominal["simo"]["phase_crossover_hz"] is None
    assert nominal["simo"]["phase_margin_deg"] == pytest.approx(43.545, abs=0.005)
    # with the HPF as Sec. 8.7.3 states it: 5.75 dB / 26.2 deg, not the text's Inf / 43.5 (regression pin)
    assert nominal["simo_hpf"]["gain_margin_db"] == pytest.approx(5.753, abs=0.005)
    # the cancelled undamped resonance (61.64 Hz) is a hidden closed-loop mode
    assert nominal["closed_loop"]["simo"]["hidden_modes_hz"] == [pytest.approx(61.640444, abs=1e-5)] * 1
    assert data["reference"]["nominal"]["simo"]["gain_margin_db"] == "inf"
