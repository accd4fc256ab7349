"""The AF/LV cell of 000 Ch. 4 through the offline engine: the four aflv_* scenarios and the kind's checks.

Seed numbers: Table 4.3 (3 sigma improved by 56.6 % in pitch, 66.7 % in height) was measured on the
real machine; here the improvement follows from choices the plant file states (G_d, the surface map
and its asperity, the truth model's +15 % / -5 % error of G_d), none fitted to the table. The
thresholds are the issue's (>= 50 %, >= 60 %). ROS equals offline: test/ros/test_cell_equivalence.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from stage_cell.config import ConfigError
from stage_cell.engine.offline import CellRun, run_offline
from stage_cell.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
ATTITUDE = ("pitch_rad", "roll_rad", "height_m")
T_U = 1.0 / 3000.0


@pytest.fixture(scope="module")
def runs() -> dict[str, CellRun]:
    return {name: run_offline(load_scenario(name))
            for name in ("aflv_pi", "aflv_vsptc", "aflv_multirate_fb", "aflv_singlerate_fb")}


def _three_sigma(run: CellRun, axis: str) -> float:
    return run.metrics()[axis].three_sigma


def test_vsptc_improves_the_three_sigma_of_table_4_3(runs: dict[str, CellRun]) -> None:
    improvement = {axis: 1 - _three_sigma(runs["aflv_vsptc"], axis) / _three_sigma(runs["aflv_pi"], axis)
                   for axis in ATTITUDE}
    assert improvement["pitch_rad"] >= 0.50, improvement
    assert improvement["height_m"] >= 0.60, improvement
    assert improvement["roll_rad"] > 0.0, improvement
    # the scan axis is the same in both runs: the attitude loop does not disturb it
    assert _three_sigma(runs["aflv_vsptc"], "x_m") == _three_sigma(runs["aflv_pi"], "x_m") < 1e-9


def test_the_pi_alone_leaves_the_acceleration_error_and_the_asperity_remains_with_vsptc(
    runs: dict[str, CellRun],
) -> None:
    """000 Sec. 4.7: PI only: "the big position error exists in acceleration time at 0.5 s"; with VSPTC the
    errors at 0.8 s, 1.2 s, 1.6 s, ... come from the periodical asperity that is not in the target."""
    t = np.arange(runs["aflv_pi"].error("pitch_rad").size) * T_U
    pi, vsptc = runs["aflv_pi"].error("pitch_rad"), runs["aflv_vsptc"].error("pitch_rad")
    accelerating = (t > 0.5) & (t < 0.8)
    assert np.abs(pi[accelerating]).max() > 3 * np.abs(vsptc[accelerating]).max()

    def short(center: float) -> float:
        """The part of the error in +-40 ms that a cubic does not follow: a 6 mm bump, not the slow residual."""
        window = np.abs(t - center) < 0.04
        fit = np.polyval(np.polyfit(t[window] - center, vsptc[window], 3), t[window] - center)
        return float(np.abs(vsptc[window] - fit).max())

    for bump in (0.8, 1.2, 1.6, 2.0):
        assert short(bump) > 5 * short(bump + 0.2), bump


def test_multirate_feedback_is_stable_and_singlerate_tustin_diverges(runs: dict[str, CellRun]) -> None:
    """000 Table 4.2 in the time domain: the same C(s), realized multirate or by Tustin at T_y."""
    multirate = runs["aflv_multirate_fb"].error("pitch_rad")
    tustin = runs["aflv_singlerate_fb"].error("pitch_rad")
    late = slice(-1500, None)  # the last 0.5 s
    assert np.abs(multirate[late]).max() < np.abs(multirate).max()
    assert np.abs(tustin[late]).max() > 10 * np.abs(multirate).max()
    assert np.abs(tustin[late]).max() > 5 * np.abs(tustin[:3000]).max(), "the error grows"
    # the 30 Hz multirate loop rejects the disturbance better than the 1 Hz PI
    assert _three_sigma(runs["aflv_multirate_fb"], "pitch_rad") < 0.5 * _three_sigma(runs["aflv_pi"], "pitch_rad")


def test_the_attitude_input_blocks_span_sixteen_ticks_beside_the_scan_axis_at_one(runs: dict[str, CellRun]) -> None:
    topics = runs["aflv_vsptc"].topics
    assert topics["/stage/attitude/feedback_log"].period_ticks == 16
    assert topics["/stage/scan_feedback/feedback_log"].period_ticks == 1
    inputs = runs["aflv_multirate_fb"].signals["inputs"]
    names = runs["aflv_multirate_fb"].names["inputs"]
    pitch = inputs[:, names.index("u_pitch_rad")]
    # multirate feedback: four sub-inputs per T_y, each held M = 4 T_u (000 Sec. 4.4)
    blocks = pitch[: 16 * (pitch.size // 16)].reshape(-1, 4, 4)
    assert np.all(blocks == blocks[:, :, :1])
    assert np.any(blocks[:, 1:, 0] != blocks[:, :-1, 0])
    # its feedback log has every sub-input (no feedforward on the attitude here: the input is the feedback)
    log = runs["aflv_multirate_fb"].topics["/stage/attitude/feedback_log"]
    assert log.period_ticks == 4
    np.testing.assert_array_equal(log.data[:, log.channels.index("u_fb.u_pitch_rad")], pitch[::4][: log.data.shape[0]])


def _variant(tmp_path: Path, change: dict, name: str = "variant", scan_start: float | None = None) -> Path:
    data = yaml.safe_load((ROOT / "config" / "scenarios" / "aflv_vsptc.yaml").read_text())
    if scan_start is not None:
        data["blocks"]["scan_trajectory"]["profile"]["start"] = scan_start
    for key, value in change.items():
        if value is None:
            data["blocks"]["attitude"].pop(key)
        else:
            data["blocks"]["attitude"][key] = value
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize(("change", "message"), [
    ({"preview": "scan_trajectory"}, "'scan_trajectory' is a trajectory block and publishes no feedforward"),
    ({"T_r_s": "3/3000"}, "T_y = 16 T_u is not a multiple of T_r = 3 T_u"),
    ({"axes": ["pitch_rad", "x_m"]}, "'x_m' is not an attitude output"),
    ({"feedback": "pid"}, "feedback"),
    ({"pi_proportional_gain": 1.5}, "must be below 1"),
    ({"T_r_s": "8/3000"}, "needs frames of 4 T_u"),
    ({"thrust_input": "u_roll_rad"}, "the stream of scan_feedforward has no u_o.u_roll_rad"),
    ({"position_output": "v_x_m_per_s"}, "surface map of pitch_rad is along x_m"),
])
def test_bad_attitude_configuration_is_named(tmp_path: Path, change: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message) as info:
        load_scenario(str(_variant(tmp_path, change)))
    assert "attitude" in str(info.value)


def test_a_surface_map_not_zero_at_the_scan_start_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="surface map of pitch_rad is .* at the scan's start x_m = 0.1"):
        load_scenario(str(_variant(tmp_path, {}, scan_start=0.1)))


def test_a_siso_feedforward_on_the_multi_input_stage_needs_its_path(tmp_path: Path) -> None:
    data = yaml.safe_load((ROOT / "config" / "scenarios" / "aflv_vsptc.yaml").read_text())
    del data["blocks"]["scan_feedforward"]["input"]
    path = tmp_path / "no_input.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(ConfigError, match="name the path with axis: and input:"):
        load_scenario(str(path))
