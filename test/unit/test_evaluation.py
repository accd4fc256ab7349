"""The trajectory generator's error and settling evaluation, without ROS."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stage_cell.blocks.evaluation import MoveEvaluator
from stage_cell.blocks.moves import MoveRequest, MoveScheduler
from stage_cell.scenario import load_scenario

T = 0.25  # exact in binary: settling times compare exactly


def zero_reference(_axis: str, _first: int, count: int) -> np.ndarray:
    return np.zeros(count)


def evaluator_with_errors(errors: dict[str, np.ndarray], first_tick: int = 0, block: int = 7) -> MoveEvaluator:
    """An evaluator whose tracking error at tick ``first_tick + i`` is ``errors[axis][i]`` (reference 0)."""
    axes = tuple(errors)
    evaluator = MoveEvaluator(axes, T, 10**9, zero_reference)
    outputs = -np.column_stack([errors[a] for a in axes])  # e = r - y = -y
    for i in range(0, outputs.shape[0], block):
        evaluator.add_truth(first_tick + i, outputs[i:i + block])
    return evaluator


def old_inline_result(
    evaluator: MoveEvaluator, end_tick: int, window_end: int, tolerances: dict[str, float], axes: list[str],
) -> tuple[list[float], float]:
    """The computation that ``TrajectoryGenerator.execute_move`` did inline before the block."""
    ticks, errors = evaluator.errors_between(end_tick, window_end)
    final_error = [float(errors[a][-1]) if errors[a].size else math.nan for a in axes]
    settle = 0.0
    for axis in axes:
        tolerance = tolerances.get(axis)
        e = np.abs(errors[axis])
        if tolerance is None or not e.size or e[-1] > tolerance:
            settle = math.nan
            break
        outside = np.flatnonzero(e > tolerance)
        if outside.size:
            settle = max(settle, float((ticks[outside[-1]] + 1 - end_tick) * T))
    return final_error, settle


# ---- settling -------------------------------------------------------------------------------------


@pytest.mark.parametrize("last_outside", [100, 101, 137, 199])
def test_settling_time_is_from_the_end_tick_to_the_tick_after_the_last_one_outside(last_outside: int) -> None:
    """The error is last outside the band at ``last_outside``: settled ``last_outside + 1 - end`` ticks later."""
    end = 100
    e = np.full(300, 0.1)
    e[: last_outside + 1] = 2.0  # outside the band (tolerance 1) up to and including last_outside
    e[last_outside - 3] = -5.0  # either sign
    evaluator = evaluator_with_errors({"x": e})
    outcome = evaluator.result(end, 250, {"x": 1.0}, ["x"])
    assert outcome.settling_time_s == (last_outside + 1 - end) * T
    assert outcome.final_error == (0.1,)


def test_settling_time_is_zero_when_inside_from_the_end_on_and_ignores_what_came_before() -> None:
    e = np.full(300, 0.5)
    e[:100] = 9.0  # during the move: irrelevant
    outcome = evaluator_with_errors({"x": e}).result(100, 250, {"x": 1.0}, ["x"])
    assert outcome.settling_time_s == 0.0


def test_settling_time_is_the_largest_over_the_move_axes() -> None:
    a, b = np.zeros(300), np.zeros(300)
    a[:120] = 1.0
    b[:160] = -1.0
    c = np.full(300, 5.0)  # never settles, but is not an axis of the move
    evaluator = evaluator_with_errors({"a": a, "b": b, "c": c})
    outcome = evaluator.result(100, 250, {"a": 0.5, "b": 0.5, "c": 0.5}, ["b", "a"])
    assert outcome.settling_time_s == 60 * T
    assert outcome.final_error == (0.0, 0.0)  # in the order of the move's axes


def test_band_edge_counts_as_inside() -> None:
    e = np.full(300, 1.0)
    e[:110] = 1.0 + 1e-12
    assert evaluator_with_errors({"x": e}).result(100, 250, {"x": 1.0}, ["x"]).settling_time_s == 10 * T


@pytest.mark.parametrize(
    ("tolerances", "window_end", "case"),
    [
        ({"x": 1.0}, 250, "outside at the last sample"),
        ({}, 250, "no tolerance"),
        ({"x": math.inf}, 250, "no finite tolerance"),
        ({"x": 1.0}, 250, "no sample after the end"),
    ],
)
def test_settling_time_is_nan_when_it_cannot_be_told(tolerances: dict[str, float], window_end: int, case: str) -> None:
    e = np.zeros(300)
    if case == "outside at the last sample":
        e[250] = 3.0
    evaluator = evaluator_with_errors({"x": e}, first_tick=0 if case != "no sample after the end" else -400)
    outcome = evaluator.result(100, window_end, tolerances, ["x"])
    assert math.isnan(outcome.settling_time_s), case
    if case == "outside at the last sample":
        assert outcome.final_error == (3.0,)
    if case == "no sample after the end":
        assert math.isnan(outcome.final_error[0])


def test_one_axis_without_tolerance_makes_the_whole_settling_time_nan() -> None:
    evaluator = evaluator_with_errors({"a": np.zeros(300), "b": np.zeros(300)})
    assert math.isnan(evaluator.result(100, 250, {"a": 1.0}, ["a", "b"]).settling_time_s)
    assert evaluator.result(100, 250, {"a": 1.0}, ["a"]).settling_time_s == 0.0


def test_a_non_finite_error_counts_as_outside_the_band() -> None:
    e = np.zeros(300)
    e[130] = math.nan
    evaluator = evaluator_with_errors({"x": e})
    assert evaluator.result(100, 250, {"x": 1.0}, ["x"]).settling_time_s == 31 * T
    e[250] = math.inf
    assert math.isnan(evaluator_with_errors({"x": e}).result(100, 250, {"x": 1.0}, ["x"]).settling_time_s)


def test_the_evaluation_window_ends_at_window_end() -> None:
    e = np.zeros(300)
    e[200] = 0.25
    e[201:] = 7.0  # after the window: not looked at
    outcome = evaluator_with_errors({"x": e}).result(100, 200, {"x": 1.0}, ["x"])
    assert outcome.final_error == (0.25,) and outcome.settling_time_s == 0.0


def test_the_window_may_end_before_window_end_when_the_plant_stopped() -> None:
    e = np.zeros(150)
    e[:120] = 2.0
    e[149] = -0.5
    outcome = evaluator_with_errors({"x": e}).result(100, 250, {"x": 1.0}, ["x"])
    assert outcome.final_error == (-0.5,) and outcome.settling_time_s == 20 * T


def test_ticks_the_window_lacks_do_not_count_as_outside_as_before() -> None:
    """Truth that starts after the end tick, or has a gap, is judged on its own ticks (as the inline code did)."""
    evaluator = MoveEvaluator(("x",), T, 10**9, zero_reference)
    evaluator.add_truth(120, -np.array([[2.0]] * 6 + [[0.0]] * 10))  # ticks 120..135, outside up to 125
    evaluator.add_truth(160, np.zeros((40, 1)))  # ticks 136..159 missing
    outcome = evaluator.result(100, 250, {"x": 1.0}, ["x"])
    assert outcome.settling_time_s == 26 * T
    assert old_inline_result(evaluator, 100, 250, {"x": 1.0}, ["x"]) == (list(outcome.final_error), 26 * T)


@pytest.mark.parametrize("seed", range(40))
def test_result_equals_the_old_inline_computation(seed: int) -> None:
    """With contiguous truth (what the plant publishes), the block gives the former action result exactly."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(50, 400))
    errors = {a: rng.normal(0.0, 1.0, n) * np.exp(-np.arange(n) / rng.uniform(5, 100)) for a in ("a", "b")}
    evaluator = evaluator_with_errors(errors, first_tick=int(rng.integers(0, 50)), block=int(rng.integers(1, 40)))
    end = int(rng.integers(0, 300))
    window_end = end + int(rng.integers(0, 200))
    tolerances = {"a": float(rng.uniform(0.001, 0.5)), "b": float(rng.uniform(0.001, 0.5))}
    for axes in (["a"], ["b"], ["a", "b"], ["b", "a"]):
        final_error, settle = old_inline_result(evaluator, end, window_end, tolerances, axes)
        outcome = evaluator.result(end, window_end, tolerances, axes)
        np.testing.assert_array_equal(outcome.final_error, final_error)
        assert outcome.settling_time_s == settle or (math.isnan(settle) and math.isnan(outcome.settling_time_s))


# ---- the window and the errors ------------------------------------------------------------------


@pytest.mark.parametrize(("keep", "first_kept"), [(15, 80), (19, 80), (20, 70), (29, 70), (30, 60)])
def test_window_drops_blocks_whose_last_tick_is_older_than_keep_ticks(keep: int, first_kept: int) -> None:
    evaluator = MoveEvaluator(("x",), T, keep, zero_reference)
    for first in range(0, 100, 10):  # blocks 0..9, 10..19, ..., 90..99
        evaluator.add_truth(first, np.full((10, 1), float(first)))
    # newest tick 99: a block is kept while 99 - its last tick <= keep (e.g. keep 19: 79 is dropped, 89 kept)
    assert evaluator.first_tick == first_kept and evaluator.latest_tick == 99
    ticks, errors = evaluator.errors_between(0, 1000)
    np.testing.assert_array_equal(ticks, np.arange(first_kept, 100))
    np.testing.assert_array_equal(errors["x"], -np.repeat(np.arange(first_kept, 100, 10, dtype=float), 10))
    assert evaluator.errors_between(0, first_kept - 1)[0].size == 0


def test_window_keeps_the_newest_block_even_with_a_zero_bound() -> None:
    evaluator = MoveEvaluator(("x",), T, 0, zero_reference)
    evaluator.add_truth(0, np.zeros((5, 1)))
    evaluator.add_truth(5, np.ones((50, 1)))
    assert evaluator.first_tick == 5
    np.testing.assert_array_equal(evaluator.errors_between(0, 100)[0], np.arange(5, 55))


def test_add_truth_copies_and_checks_the_rows() -> None:
    evaluator = MoveEvaluator(("x", "y"), T, 100, zero_reference)
    rows = np.ones((3, 2))
    evaluator.add_truth(0, rows)
    rows[:] = 5.0
    np.testing.assert_array_equal(evaluator.errors_between(0, 2)[1]["y"], [-1.0, -1.0, -1.0])
    evaluator.add_truth(3, np.zeros((0, 2)))  # empty: ignored
    assert evaluator.latest_tick == 2
    with pytest.raises(ValueError, match="shape"):
        evaluator.add_truth(3, np.zeros((4, 3)))
    with pytest.raises(ValueError, match="keep_ticks"):
        MoveEvaluator(("x",), T, -1, zero_reference)


def test_errors_are_reference_minus_output_at_the_held_ticks_even_across_a_gap() -> None:
    def ramp(axis: str, first: int, count: int) -> np.ndarray:
        return (first + np.arange(count)) * (2.0 if axis == "b" else 1.0)

    evaluator = MoveEvaluator(("a", "b"), T, 1000, ramp)
    evaluator.add_truth(10, np.column_stack([np.full(5, 1.0), np.full(5, 3.0)]))  # ticks 10..14
    evaluator.add_truth(40, np.column_stack([np.full(5, 1.0), np.full(5, 3.0)]))  # ticks 40..44 (a gap)
    ticks, errors = evaluator.errors_between(12, 42)
    np.testing.assert_array_equal(ticks, [12, 13, 14, 40, 41, 42])
    np.testing.assert_array_equal(errors["a"], ticks - 1.0)
    np.testing.assert_array_equal(errors["b"], 2.0 * ticks - 3.0)
    assert evaluator.current_error(["b", "a"]) == [2.0 * 44 - 3.0, 44 - 1.0]


def test_no_truth_yet_gives_nan_and_zero_progress() -> None:
    evaluator = MoveEvaluator(("x",), T, 100, zero_reference)
    assert evaluator.latest_tick == -1 and evaluator.first_tick == -1
    assert math.isnan(evaluator.current_error(["x"])[0])
    ticks, errors = evaluator.errors_between(0, 10)
    assert ticks.size == 0 and errors["x"].size == 0
    assert evaluator.progress(evaluator.latest_tick, 0, 100) == 0.0


@pytest.mark.parametrize(
    ("tick", "start", "end", "expected"),
    [(-1, 10, 20, 0.0), (10, 10, 20, 0.0), (15, 10, 20, 0.5), (20, 10, 20, 1.0), (99, 10, 20, 1.0),
     (10, 10, 10, 0.0), (11, 10, 10, 1.0)],
)
def test_progress_is_the_clipped_fraction_of_the_move(tick: int, start: int, end: int, expected: float) -> None:
    assert MoveEvaluator.progress(tick, start, end) == expected


# ---- with the trajectory generator's scheduler ------------------------------------------------------


def test_the_schedulers_reference_follows_its_moves_and_a_perfect_plant_settles_at_once() -> None:
    scenario = load_scenario("gantry_multirate_vsptc")
    scheduler = MoveScheduler(scenario.trajectory, programmed=False)
    reference = scheduler.positions
    before = reference("X2", 0, 3)
    decision = scheduler.request(MoveRequest("a", ("X2",), (0.01,), 0.3, 5, -1))
    assert decision.accepted
    T_u = scenario.periods.T_u
    evaluator = MoveEvaluator(scenario.tracked_outputs, T_u, 10_000, reference)
    window_end = decision.end_tick + 150
    positions = reference("X2", 0, window_end + 1)  # after the move was accepted: the move's reference
    assert positions[-1] == pytest.approx(0.01, abs=1e-15) and before[-1] != positions[-1]
    offset = np.where(np.arange(window_end + 1) < decision.end_tick + 40, 1e-6, 1e-8)  # X2 tolerance: 5e-7
    for first in range(0, window_end + 1, 64):
        evaluator.add_truth(first, (positions - offset)[first:first + 64, None])
    outcome = evaluator.result(decision.end_tick, window_end, scenario.tolerances, ["X2"])
    assert outcome.final_error[0] == pytest.approx(1e-8, rel=1e-6)
    assert outcome.settling_time_s == pytest.approx(40 * T_u, rel=1e-12)
    # the reference the evaluator reads is the one the published chunks hold
    first, chunk = scheduler.next_chunk()
    np.testing.assert_array_equal(reference("X2", first, chunk["X2"].shape[0]), chunk["X2"][:, 0])
