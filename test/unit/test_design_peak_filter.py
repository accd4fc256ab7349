"""`stagecell design peak_filter_scan_x --json`: the 003 design from data, checked for its shape and claims.

The 6-DOF model is used here only to confirm, independently of the data-based verdict, that the MIMO
closed loop with the designed filter is stable (the design itself never sees the model).

No assertion here reproduces a 003 result. The numbers from 003 Sec. 4.2 that appear (beta = 6 dB,
the alpha range 1e5..1e7, 1000 points on 1..500 Hz, the 6.54 Hz peak, the feasible initial point)
are design inputs copied into the config. 003's optimum (alpha_x = 1482520, rho_x = 0.02325,
eta_x = 0.011653) comes from the FPD stage's measured data, which we do not have: our data are made
from our own 6-DOF model, so it is not comparable and not asserted. The spectrum test checks our
engine against our own data-based prediction (003 eq. (29)), not against a printed value.
"""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from stage_cell.core import feedback as fb
from stage_cell.core import peak_filter as pf
from stage_cell.core.discretize import zoh
from stage_cell.core.lti import series
from stage_cell.scenario import load_plant

REPO = Path(__file__).resolve().parents[2]
STAGECELL = REPO / ".venv" / "bin" / "stagecell"


@pytest.fixture(scope="module")
def design() -> dict:
    done = subprocess.run([str(STAGECELL), "design", "peak_filter_scan_x", "--json"], capture_output=True,
                          text=True, timeout=300, cwd=REPO)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_design_reports_rho_eta_and_the_alpha_dichotomy(design: dict) -> None:
    assert design["kind"] == "peak_filter" and design["spec"] == "peak_filter_scan_x"
    rho, eta = design["rho"], design["eta"]
    beta = design["conditions"]["beta"]
    assert beta == pytest.approx(10 ** (6 / 20))  # input: 003 Sec. 4.2 beta = 6 dB
    assert 0 <= beta * eta <= rho <= 1  # 003 eq. (22)
    iterations = design["iterations"]
    assert len(iterations) >= 2
    assert iterations[-1]["ratio"] <= 1.01 and design["ratio"] <= 1.01
    assert all(it["ratio"] > 1.01 for it in iterations[:-1])
    assert iterations[-1]["rho"] == rho and iterations[-1]["eta"] == eta
    oks = [it["alpha"] for it in iterations if it["feasible"]]
    assert design["alpha"] == max(oks) and 1e5 < design["alpha"] < 1e7  # inside 003's search range (an input)
    assert design["alpha"] <= design["alpha_bound_of_final_filter"]
    assert design["data"]["frequency_points"] == 1000
    assert design["data"]["f_min_hz"] == pytest.approx(1.0) and design["data"]["f_max_hz"] == pytest.approx(500.0)


def test_every_constraint_holds_and_the_loop_is_stable(design: dict) -> None:
    check = design["constraint_check"]
    assert check["all_satisfied"] and check["frequency_points"] == 1000
    assert set(check["worst"]) == set(pf.CONSTRAINTS)
    assert all(v <= 0 for v in check["worst"].values())
    assert all(n == 0 for n in check["violated_points"].values())
    assert design["initial"]["check"]["all_satisfied"]  # 003 Sec. 4.2: the initial point is feasible
    stability = design["stability"]
    assert stability["stable"] and stability["mimo_data"]["stable"] and stability["axis_data"]["stable"]
    assert abs(stability["mimo_data"]["winding_turns"]) < 0.5
    assert stability["simulated_loop"]["max_abs_eigenvalue"] < 1


def test_scan_error_spectrum_is_reduced_at_the_peak(design: dict) -> None:
    spectrum = design["spectrum"]
    assert abs(spectrum["frequency_hz"] - design["peak_frequency_hz"]) < 0.34  # the bin of 6.54 Hz (1/3 Hz bins)
    assert spectrum["reduced"] and spectrum["after"] < spectrum["before"]
    assert spectrum["reduction_db"] < -3.0
    # the engine's result agrees with the data-based prediction of 003 eq. (29)
    assert spectrum["reduction_db"] == pytest.approx(spectrum["predicted_reduction_db"], abs=1.0)


def test_mimo_closed_loop_with_the_filter_is_stable_on_the_model(design: dict) -> None:
    """All six PID loops closed on the 6-DOF truth model with F on x: every eigenvalue inside the unit circle."""
    import yaml

    plant = load_plant("scan_stage_6dof")
    T = design["data"]["sample_time_s"]
    Pd = zoh(plant.truth.system, T)
    generate = yaml.safe_load((REPO / "config/designs/data/peak_filter_scan_x/generate.yaml").read_text())
    scan = yaml.safe_load((REPO / "config/designs/data/peak_filter_scan_x/scan_x.yaml").read_text())["feedback"]
    specs = {"x": {k: scan[k] for k in ("bandwidth_hz", "mass_kg", "viscosity")}, **generate["controllers"]}
    blocks = []
    for axis in Pd.output_names:
        c = specs[axis]
        ctrl = fb.pid_controller(*fb.pid_pole_placement(c["mass_kg"], c["viscosity"], c["bandwidth_hz"]), T)
        if axis == "x":
            peak = pf.peak_filter_discrete(design["peak_frequency_hz"], design["rho"], design["eta"], T)
            ctrl = series(ctrl, peak)
        blocks.append(ctrl)
    # block-diagonal controller, u = Cc e, e = -y
    n = sum(b.n_states for b in blocks)
    Ac, Bc, Cc, Dc = np.zeros((n, n)), np.zeros((n, 6)), np.zeros((6, n)), np.zeros((6, 6))
    i = 0
    for j, b in enumerate(blocks):
        s = slice(i, i + b.n_states)
        Ac[s, s], Bc[s, j], Cc[j, s], Dc[j, j] = b.A, b.B[:, 0], b.C[0], b.D[0, 0]
        i += b.n_states
    A = np.block([[Pd.A - Pd.B @ Dc @ Pd.C, Pd.B @ Cc], [-Bc @ Pd.C, Ac]])
    radius = np.max(np.abs(np.linalg.eigvals(A)))
    assert radius < 1.0, radius
    assert math.isfinite(radius)
