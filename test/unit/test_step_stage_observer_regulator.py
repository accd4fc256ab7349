"""Step stage: the observer-regulator feedback of 000 Sec. 2.9 against the P-PI (offline engine).

000 Sec. 2.9, eq. (2.22)-(2.24), Fig. 2.23 states two things for the step stage:

1. "The tracking error in the acceleration and deceleration time (0 ~ 0.5 sec) is dramatically
   suppressed" by the observer-regulator feedback, "because of the high bandwidth";
2. "However, the positional settling time is not shortened", which the text puts down to the ball
   screw at rest: "the group of balls acts as a non-linear spring in the positional settling time".

``step_stage_observer_regulator`` and ``step_stage_multirate_vsptc_fb`` are the same cell (plant,
truth model, periods, move, multirate VSPTC feedforward) with the two feedbacks. Measured here
(observer and regulator poles at 100 Hz, the first a value of 000 Sec. 2.5.5, the second chosen):

- the largest error during the acceleration (``0 <= t < t_acc_s``) is 3.23 um with the P-PI and
  1.13 um with the observer-regulator, a ratio of 2.85 (3.26 / 0.93 = 3.5 without the friction);
  over the whole move (``0 <= t < t_d``, the text's "0 ~ 0.5 sec") 3.27 / 1.13 = 2.9; asserted:
  at least 2 in each case. The observer-regulator's 1.13 um is its answer, at 12 ms, to the
  friction torque the truth model switches on at t = 0; without it its largest error is 0.93 um
  at the peak acceleration (t = 0.1 s);
- the settling time into 0.5 um after the move is 36.8 ms with the P-PI and 0 with the
  observer-regulator (its error stays below 0.07 um after the move): the model shortens it, so
  statement 2 is *not* reproduced;
- without the truth model's friction (the step-type torque of 000 Sec. 2.5.5, the only friction the
  plant file has) both settling times are the same ticks: both feedbacks estimate and cancel a
  step torque, so it is not what would keep the settling time from shortening; the model has no
  friction that acts differently at rest (the text's balls that stop rolling).

``python test/unit/test_step_stage_observer_regulator.py`` prints the table.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from stage_cell.core.discretize import zoh
from stage_cell.core.feedback import observer_regulator
from stage_cell.engine.offline import run_offline
from stage_cell.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[2]
PPPI = "step_stage_multirate_vsptc_fb"
OBSERVER_REGULATOR = "step_stage_observer_regulator"
AXIS = "P_x"
#: the sections the two scenarios share (all but the description and the feedback)
SHARED = ("plant", "truth", "periods", "duration_s", "trajectory", "feedforward", "metrics")


@dataclasses.dataclass(frozen=True)
class Figures:
    """Errors of one run in m and its settling time in s (None: not settled by the end)."""

    max_error_acceleration: float  # 0 <= t < t_acc_s
    max_error_move: float  # 0 <= t < t_d = t_acc + t_con + t_dec
    max_error: float
    settling_time: float | None


def _yaml(name: str) -> dict:
    return yaml.safe_load((ROOT / "config" / "scenarios" / f"{name}.yaml").read_text())


def _without_friction(scenario: Scenario) -> Scenario:
    """The scenario with its truth model's step-type friction torque removed (in memory only)."""
    instance = scenario.plants["stage"]
    disturbances = instance.truth.disturbances
    # the plant file's friction: one step torque on the motor from t = 0 (000 Sec. 2.5.5)
    assert len(disturbances) == 1 and disturbances[0].tick == 0 and disturbances[0].value < 0, disturbances
    assert not instance.truth.friction and not instance.truth.periodic
    scenario.plants["stage"] = dataclasses.replace(
        instance, truth=dataclasses.replace(instance.truth, disturbances=()))
    return scenario


def figures(name: str, friction: bool = True) -> Figures:
    scenario = load_scenario(name)
    if not friction:
        scenario = _without_friction(scenario)
    run = run_offline(scenario)
    error = np.abs(run.error(AXIS))
    t = np.arange(error.size) * run.tick_period_s
    move = _yaml(name)["trajectory"]  # it starts at t = 0
    t_acc = float(move["t_acc_s"])
    t_d = t_acc + float(move["t_con_s"]) + float(move["t_dec_s"])
    metrics = run.metrics()[AXIS]
    return Figures(float(error[t < t_acc].max()), float(error[t < t_d].max()), metrics.max_error,
                   metrics.settling_time)


@pytest.fixture(scope="module")
def runs() -> dict[tuple[str, bool], Figures]:
    return {(name, friction): figures(name, friction)
            for name in (PPPI, OBSERVER_REGULATOR) for friction in (True, False)}


def test_the_two_scenarios_differ_in_the_feedback_only() -> None:
    pppi, regulator = _yaml(PPPI), _yaml(OBSERVER_REGULATOR)
    assert {key: pppi[key] for key in SHARED} == {key: regulator[key] for key in SHARED}
    assert set(pppi) == set(regulator) == {*SHARED, "description", "feedback"}
    assert pppi["feedback"]["kind"] == "pppi" and regulator["feedback"]["kind"] == "observer_regulator"
    # the disturbance estimate is part of eq. (2.22) (F_d d_hat): no second disturbance observer
    assert "disturbance_observer" not in regulator["feedback"]


def test_the_feedback_is_c2_of_eq_2_24_on_the_nominal_model_at_t_y() -> None:
    """000 eq. (2.24): ``C2 = [A_f - H_f c_f + b_f F | -H_f ; F | 0]`` on the ZOH nominal model at T_y = T_u."""
    scenario = load_scenario(OBSERVER_REGULATOR)
    block = scenario.build("feedback")
    (loop,) = block.servo.loops
    plant = scenario.plants["stage"].config
    section = _yaml(OBSERVER_REGULATOR)["feedback"]
    expected = observer_regulator(zoh(plant.nominal.system, float(scenario.tick_s)), AXIS,
                                  section["observer_pole_hz"], section["regulator_pole_hz"])
    assert block.period_ticks == 1 and loop.controller.dt == float(scenario.tick_s)
    for matrix in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(getattr(loop.controller, matrix), getattr(expected, matrix), matrix)
    # u[k] = F x_hat[k] (eq. (2.22)): the estimate of eq. (2.19) uses y up to k-1, no direct feedthrough
    assert not np.any(loop.controller.D)
    assert loop.controller.C[0, -1] == -1.0  # F_d: d_hat is subtracted from u (000 Sec. 2.5.5, Fig. 2.13)


def test_the_error_during_acceleration_is_much_smaller_with_the_observer_regulator(
    runs: dict[tuple[str, bool], Figures],
) -> None:
    """000 Sec. 2.9, Fig. 2.23 (a), (c): "dramatically suppressed". Measured: 3.23 um / 1.13 um = 2.85."""
    for friction in (True, False):
        pppi, regulator = runs[PPPI, friction], runs[OBSERVER_REGULATOR, friction]
        ratio = pppi.max_error_acceleration / regulator.max_error_acceleration
        assert ratio >= 2.0, (friction, pppi, regulator, ratio)
        # the text's window, the whole move (acceleration and deceleration): 3.27 um / 1.13 um = 2.9
        assert pppi.max_error_move >= 2.0 * regulator.max_error_move, (friction, pppi, regulator)


def test_the_model_shortens_the_settling_time_and_the_step_friction_is_not_why(
    runs: dict[tuple[str, bool], Figures],
) -> None:
    """000 Sec. 2.9's "the positional settling time is not shortened" is not reproduced.

    With the observer-regulator the error stays inside 0.5 um from the end of the move on (0 s),
    the P-PI needs 36.8 ms (from 2.46 um at the end of the move). Removing the truth model's
    (step-type) friction changes neither.
    """
    tick = 1.0 / 6000.0
    for friction in (True, False):
        pppi, regulator = runs[PPPI, friction], runs[OBSERVER_REGULATOR, friction]
        assert pppi.settling_time is not None and regulator.settling_time is not None, (pppi, regulator)
        assert pppi.settling_time >= 10e-3, pppi  # the P-PI does need to settle: there is something to shorten
        assert regulator.settling_time <= 0.5 * pppi.settling_time, (friction, pppi, regulator)
    for name in (PPPI, OBSERVER_REGULATOR):
        with_friction, without = runs[name, True].settling_time, runs[name, False].settling_time
        assert with_friction is not None and without is not None
        assert abs(with_friction - without) <= tick, (name, with_friction, without)


if __name__ == "__main__":
    print(f"{'scenario':<30} {'friction':<8} {'max|e| 0..t_acc':>15} {'max|e| 0..t_d':>13} {'max|e|':>9} "
          f"{'settling 0.5 um':>15}")
    for name in (PPPI, OBSERVER_REGULATOR):
        for friction in (True, False):
            f = figures(name, friction)
            settle = "never" if f.settling_time is None else f"{f.settling_time * 1e3:.2f} ms"
            print(f"{name:<30} {'yes' if friction else 'removed':<8} {f.max_error_acceleration * 1e6:12.3f} um"
                  f" {f.max_error_move * 1e6:10.3f} um {f.max_error * 1e6:6.3f} um {settle:>15}")
