"""The offline engine's fused plant-servo loop gives the block path's run bit for bit, on every shipped scenario."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

import stage_cell.engine.lockstep as lockstep
import stage_cell.engine.offline as offline
from stage_cell.blocks.servo import ServoBlock
from stage_cell.engine.fused_loop import compile_servo_loop, fusable, rounded_expression
from stage_cell.scenario import load_scenario, scenario_names

ROOT = Path(__file__).resolve().parents[2]

#: Regression pin: the plants that take the fused path, per shipped scenario (every other
#: scenario and plant keeps the block path). Derived once by running every scenario; a plant
#: that silently leaves the fused path (a block declaring no straight-line step where it did,
#: shapes that no longer agree) or joins it fails here. Change it knowingly, with the reason.
#: The step stage and XY-theta scenarios fuse with a feedforward-only servo (no loops).
FUSED_PLANTS: dict[str, tuple[str, ...]] = {
    "gantry_conventional": ("stage",),
    "gantry_multirate_vsptc": ("stage",),
    "graph_two_plants": ("gantry",),  # the step stage: a disturbance and a disturbance observer
    "master_slave_ver2": ("slave",),  # the master: its dead time and the feedforward lead
    "master_slave_ver2_disturbed": ("slave",),
    "master_slave_ver2_friction": ("slave",),
    # 000 Ch. 6: one drive, one linear cascade (its absent error sides: a nominal of 0, the encoder's angle)
    **{f"pmsm_{name}": ("drive",) for name in (
        "current_2dof_sine", "current_2dof_step", "current_fb1000_sine", "current_fb1000_step", "current_fb100_sine",
        "current_fb100_step", "speed_cascade", "speed_ptc")},
    "step_stage_multirate_vsptc": ("stage",),
    "step_stage_singlerate_vsptc": ("stage",),
    "xthy_conventional_1": ("stage",),
    "xthy_conventional_2": ("stage",),
    "xthy_mimo_ptc_22": ("stage",),
    "xthy_mimo_ptc_31": ("stage",),
    "xthy_mimo_ptc_40": ("stage",),
}


def _runs(scenario: object, monkeypatch: pytest.MonkeyPatch) -> tuple[offline.CellRun, offline.CellRun, list[str]]:
    """(fused run, block-path run, the plants that ran fused, in the order they ran); the block-path run is the
    first run itself when no plant fused."""
    running: list[str] = []
    fused_plants: list[str] = []
    real_run, real_fused = lockstep.PlantLoop.run, lockstep.run_fused

    def run(self: lockstep.PlantLoop, total: int, fuse: bool = True) -> None:
        running.append(self.name)
        try:
            real_run(self, total, fuse)
        finally:
            running.pop()

    def spy(*args: object) -> None:
        fused_plants.append(running[-1])
        real_fused(*args)

    monkeypatch.setattr(lockstep.PlantLoop, "run", run)
    monkeypatch.setattr(lockstep, "run_fused", spy)
    fused = offline.run_offline(scenario)
    assert len(fused_plants) == len(set(fused_plants))
    # where no plant ran fused, both runs would be the same block path: nothing to compare
    blocks = offline.run_offline(scenario, fuse=False) if fused_plants else fused
    return fused, blocks, fused_plants


def _assert_same_bits(a: np.ndarray, b: np.ndarray, what: str) -> None:
    """Equal shape, dtype and bytes (so NaN payloads and the sign of zero too)."""
    assert a.shape == b.shape and a.dtype == b.dtype, what
    assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), what
    assert a.tobytes() == b.tobytes(), what


def _assert_identical(a: offline.CellRun, b: offline.CellRun) -> None:
    assert set(a.plants) == set(b.plants)
    for plant in a.plants:
        signals, other = a.plants[plant].signals, b.plants[plant].signals
        assert set(signals) == set(other), plant
        for key, value in signals.items():
            _assert_same_bits(value, other[key], f"{plant} {key}")
    assert set(a.topics) == set(b.topics)
    for topic, series in a.topics.items():
        other_series = b.topics[topic]
        assert series.channels == other_series.channels, topic
        _assert_same_bits(series.ticks, other_series.ticks, f"{topic} ticks")
        _assert_same_bits(series.data, other_series.data, f"{topic} data")


@pytest.mark.parametrize("name", scenario_names())
def test_the_fused_loop_equals_the_block_path(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    fused, blocks, fused_plants = _runs(load_scenario(name), monkeypatch)
    _assert_identical(fused, blocks)
    assert tuple(fused_plants) == FUSED_PLANTS.get(name, ())


def test_the_pinned_scenarios_are_shipped() -> None:
    assert set(FUSED_PLANTS) <= set(scenario_names())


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
    step = plant.linear_step()
    assert controller.period_ticks == 4 and step is not None and step.noise and step.quantization
    fused, blocks, fused_plants = _runs(scenario, monkeypatch)
    assert fused_plants == ["gantry"]  # the step stage has a disturbance observer and keeps the block path
    _assert_identical(fused, blocks)
    # the noise reached the measurement (a noise-free run would quantize to the same 0.5 nm grid)
    measured = fused.plants["gantry"].signals["measured"][:, plant.output_names.index("X2")]
    assert np.any(np.abs(np.diff(measured[::4], 2)) > 1e-9)


def test_non_finite_state_raises_as_the_block_path_does(monkeypatch: pytest.MonkeyPatch) -> None:
    reset = ServoBlock.reset

    def nan_reset(self: ServoBlock) -> None:  # a NaN in the controller: the input, then the plant state
        reset(self)
        self.loop_states = [(math.nan,) * len(state) for state in self.loop_states]

    monkeypatch.setattr(ServoBlock, "reset", nan_reset)
    scenario = load_scenario("gantry_multirate_vsptc")
    messages = []
    for fuse in (True, False):
        with pytest.raises(ValueError, match="non-finite plant input or state in ticks 0 .. 0") as caught:
            offline.run_offline(scenario, fuse=fuse)
        messages.append(str(caught.value))
    assert messages[0] == messages[1]


def test_blocks_without_a_straight_line_step_declare_none() -> None:
    graph = load_scenario("graph_two_plants")
    step_plant = graph.plant_block("step")
    step_servo = graph.build(graph.drivers_of("step")[0].name)
    assert step_plant.linear_step() is None  # a step disturbance on its input
    assert step_servo.linear_law() is None  # a disturbance observer
    assert not fusable(step_plant, step_servo)
    with pytest.raises(ValueError, match="block path"):
        compile_servo_loop(step_plant, step_servo)
    lssco = load_scenario("lssco_nano_stage_fb")  # dead time; a velocity estimate in the servo
    assert lssco.plant_block("stage").linear_step() is None
    assert lssco.build(lssco.drivers_of("stage")[0].name).linear_law() is None
    nano = load_scenario("nano2_ptc")  # loops between the stage's sensor and actuator transforms
    assert nano.build(nano.drivers_of("stage")[0].name).linear_law() is None
    aflv = load_scenario("aflv_pi")  # the surface the image sensor sees; an attitude controller
    assert aflv.plant_block("stage").linear_step() is None
    assert all(aflv.build(spec.name).linear_law() is None
               for spec in aflv.drivers_of("stage") if spec.kind == "attitude_controller")


def test_declarations_whose_shapes_disagree_are_not_fused() -> None:
    scenario = load_scenario("gantry_multirate_vsptc")
    plant, controller = scenario.plant_block("stage"), scenario.build(scenario.drivers_of("stage")[0].name)
    assert fusable(plant, controller)
    other = load_scenario("xthy_conventional_1")  # two inputs against the gantry's one
    assert not fusable(other.plant_block("stage"), controller)
    assert not fusable(plant, other.build(other.drivers_of("stage")[0].name))


def test_the_state_handed_over_is_the_blocks_state() -> None:
    scenario = load_scenario("gantry_multirate_vsptc")
    plant, controller = scenario.plant_block("stage"), scenario.build(scenario.drivers_of("stage")[0].name)
    state = tuple(float(j) for j in range(plant.n_states))
    plant.set_state(state, 12)
    assert plant.state == state and plant.tick == 12
    with pytest.raises(ValueError, match="values"):
        plant.set_state(state[:-1], 0)
    loops = tuple((0.5,) * len(s) for s in controller.loop_states)
    controller.loop_states = loops
    assert controller.loop_states == loops == controller.servo.loop_states
    controller.last_feedback = [0.25]
    assert controller.servo.last_feedback == [0.25]


def test_the_rounding_expression_is_round_half_to_even() -> None:
    rounded = eval(f"lambda v: {rounded_expression('v')}")
    ties = [k + 0.5 for k in range(-6, 6)]
    near = [2.0**51 - 0.5, 2.0**51 - 1.5, -(2.0**51) + 0.5, 2.0**51, 2.0**52 + 2.0, -(2.0**53), 1e300]
    for v in [*ties, 0.49999999999999994, -0.49999999999999994, -0.0, 0.0, 1e-300, 12345.678, -9876.5, *near]:
        assert rounded(v) == round(v) and rounded(v) * 5e-10 == round(v) * 5e-10, v
    assert math.copysign(1.0, rounded(-0.3) * 5e-10) == math.copysign(1.0, round(-0.3) * 5e-10)
    with pytest.raises(ValueError):
        rounded(math.nan)
