"""The offline engine's fused plant-servo loop gives the block path's run bit for bit."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

import stage_cell.engine.offline as offline
from stage_cell.blocks.servo import ServoBlock
from stage_cell.engine.fused_loop import compile_servo_loop, fusable, rounded_expression
from stage_cell.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]


def _runs(scenario: object, monkeypatch: pytest.MonkeyPatch) -> tuple[offline.CellRun, offline.CellRun, int]:
    """(fused run, block-path run, number of loops that ran fused)."""
    fused_calls = []
    real = offline.run_fused

    def spy(*args: object) -> None:
        fused_calls.append(1)
        real(*args)

    monkeypatch.setattr(offline, "run_fused", spy)
    fused = offline.run_offline(scenario)
    blocks = offline.run_offline(scenario, fuse=False)
    return fused, blocks, len(fused_calls)


def _assert_identical(a: offline.CellRun, b: offline.CellRun) -> None:
    for plant in a.plants:
        for key, value in a.plants[plant].signals.items():
            other = b.plants[plant].signals[key]
            assert value.shape == other.shape and value.tobytes() == other.tobytes(), f"{plant} {key}"
    assert set(a.topics) == set(b.topics)
    for topic, series in a.topics.items():
        other = b.topics[topic]
        assert np.array_equal(series.ticks, other.ticks), topic
        assert series.data.tobytes() == other.data.tobytes(), topic


@pytest.mark.parametrize("name", ["gantry_multirate_vsptc", "gantry_conventional", "master_slave_ver2"])
def test_fused_loop_equals_the_block_path(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    fused, blocks, calls = _runs(load_scenario(name), monkeypatch)
    assert calls == 1
    _assert_identical(fused, blocks)


def _variant(tmp_path: Path) -> Path:
    """graph_two_plants with the gantry's servo at T_y = 4 T_u and a noisy encoder (both paths of the code)."""
    data = yaml.safe_load((ROOT / "config" / "scenarios" / "graph_two_plants.yaml").read_text())
    data["blocks"]["gantry_feedback"]["T_y_s"] = "4/6000"
    data["plants"]["gantry"]["truth_additions"] = {"output_noise_std": {"X2": 2.0e-9}, "noise_seed": 7}
    path = tmp_path / "graph_two_plants_ty4_noise.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_fused_loop_with_a_slower_servo_and_noise_equals_the_block_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    scenario = load_scenario(str(_variant(tmp_path)))
    plant = scenario.plant_block("gantry")
    controller = scenario.build(scenario.drivers_of("gantry")[0].name)
    assert controller.period_ticks == 4 and plant._noise and plant._quantization
    fused, blocks, calls = _runs(scenario, monkeypatch)
    assert calls == 1  # the gantry; the step stage has a disturbance observer and keeps the block path
    _assert_identical(fused, blocks)
    # the noise reached the measurement (a noise-free run would quantize to the same 0.5 nm grid)
    measured = fused.plants["gantry"].signals["measured"][:, plant.output_names.index("X2")]
    assert np.any(np.abs(np.diff(measured[::4], 2)) > 1e-9)


def test_non_finite_state_raises_as_the_block_path_does(monkeypatch: pytest.MonkeyPatch) -> None:
    reset = ServoBlock.reset

    def nan_reset(self: ServoBlock) -> None:  # a NaN in the controller: the input, then the plant state
        reset(self)
        self._fused[0][1] = (math.nan,) * len(self._fused[0][1])

    monkeypatch.setattr(ServoBlock, "reset", nan_reset)
    scenario = load_scenario("gantry_multirate_vsptc")
    messages = []
    for fuse in (True, False):
        with pytest.raises(ValueError, match="non-finite plant input or state in ticks 0 .. 0") as caught:
            offline.run_offline(scenario, fuse=fuse)
        messages.append(str(caught.value))
    assert messages[0] == messages[1]


def test_plants_the_loop_does_not_cover_are_refused() -> None:
    scenario = load_scenario("graph_two_plants")
    step_plant = scenario.plant_block("step")
    step_servo = scenario.build(scenario.drivers_of("step")[0].name)
    assert not fusable(step_plant, step_servo)  # its servo has a disturbance observer
    with pytest.raises(ValueError, match="block path"):
        compile_servo_loop(step_plant, step_servo)


def test_the_rounding_expression_is_round_half_to_even() -> None:
    rounded = eval(f"lambda v: {rounded_expression('v')}")
    ties = [k + 0.5 for k in range(-6, 6)]
    near = [2.0**51 - 0.5, 2.0**51 - 1.5, -(2.0**51) + 0.5, 2.0**51, 2.0**52 + 2.0, -(2.0**53), 1e300]
    for v in [*ties, 0.49999999999999994, -0.49999999999999994, -0.0, 0.0, 1e-300, 12345.678, -9876.5, *near]:
        assert rounded(v) == round(v) and rounded(v) * 5e-10 == round(v) * 5e-10, v
    assert math.copysign(1.0, rounded(-0.3) * 5e-10) == math.copysign(1.0, round(-0.3) * 5e-10)
    with pytest.raises(ValueError):
        rounded(math.nan)
