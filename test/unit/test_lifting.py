"""Multirate lifting: 000 eq. (2.2) and the generalized controllability indices of 002 eq. (12)-(16)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from stage_cell.core.discretize import zoh
from stage_cell.core.lifting import LiftingError, hold_pattern, lift
from stage_cell.core.lti import StateSpace
from stage_cell.core.models import xthy_stage

REPO = Path(__file__).resolve().parents[2]
T_U_XTHY = 200e-6  # 002 Sec. 4.1


def _rel_close(actual: np.ndarray, expected: np.ndarray, rtol: float) -> None:
    scale = np.max(np.abs(expected))
    assert np.max(np.abs(np.asarray(actual) - expected)) <= rtol * scale, (actual, expected)


def _fourth_order_siso(seed: int = 11, feedthrough: float = 0.0) -> StateSpace:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(4, 4)) * 50.0
    A -= (np.max(np.linalg.eigvals(A).real) + 5.0) * np.eye(4)
    return zoh(StateSpace(A, rng.normal(size=(4, 1)), rng.normal(size=(1, 4)), [[feedthrough]]), 1e-3)


def _xthy_discrete() -> StateSpace:
    raw = yaml.safe_load((REPO / "config/plants/xthy_stage.yaml").read_text())["nominal"]
    return zoh(xthy_stage(**{k: float(v) for k, v in raw.items()}).system, T_U_XTHY)


def _power(A: np.ndarray, k: int) -> np.ndarray:
    return np.linalg.matrix_power(A, k)


def test_siso_lifting_is_eq_2_2_built_by_hand() -> None:
    plant = _fourth_order_siso()
    A_s, b_s, c_s = plant.A, plant.B, plant.C
    n = 4
    A = _power(A_s, n)
    B = np.hstack([_power(A_s, n - 1 - col) @ b_s for col in range(n)])  # [A^{n-1} b ... A b  b]
    C = np.vstack([c_s @ _power(A_s, j) for j in range(n)])
    D = np.zeros((n, n))
    for j in range(n):
        for col in range(j):  # strictly lower triangular: D[j, l] = c_s A_s^(j-1-l) b_s
            D[j, col] = (c_s @ _power(A_s, j - 1 - col) @ b_s)[0, 0]
    lifted = lift(plant, (n,))
    assert lifted.frame_ticks == n
    _rel_close(lifted.lifted_state_matrix, A, 1e-12)
    _rel_close(lifted.lifted_input_matrix, B, 1e-12)
    _rel_close(lifted.lifted_output_matrix, C, 1e-12)
    _rel_close(lifted.lifted_feedthrough_matrix, D, 1e-12)
    assert np.all(np.triu(lifted.lifted_feedthrough_matrix) == 0.0)
    # Hold pattern of the SISO case: element t drives tick t (000 Fig. 2.2).
    np.testing.assert_array_equal(lifted.hold_pattern[:, 0, :], np.eye(n))


def _simulate(plant: StateSpace, x0: np.ndarray, tick_inputs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x = x0.copy()
    ys = []
    for u in tick_inputs:
        ys.append(plant.C @ x + plant.D @ u)
        x = plant.A @ x + plant.B @ u
    return x, np.array(ys)


@pytest.mark.parametrize("feedthrough", [0.0, 0.7])
def test_siso_lifted_map_reproduces_tick_by_tick_simulation(feedthrough: float) -> None:
    plant = _fourth_order_siso(feedthrough=feedthrough)
    lifted = lift(plant, (4,))
    rng = np.random.default_rng(5)
    for _ in range(5):
        x0, u = rng.normal(size=4), rng.normal(size=4)
        x_end, y = _simulate(plant, x0, u[:, None])
        _rel_close(lifted.lifted_state_matrix @ x0 + lifted.lifted_input_matrix @ u, x_end, 1e-12)
        _rel_close(lifted.frame_outputs(x0, u), y, 1e-12)


# 002 Fig. 5 and the ordering u = [u_11 .. u_1sigma1, u_21 .. u_2sigma2] after eq. (16): input l changes
# sigma_l times per frame of N = max(sigma) ticks, at equal intervals N / sigma_l.
#   tick -> (lifted element driving input 1, lifted element driving input 2, or None for zero)
EXPECTED_TICKS = {
    (2, 2): [(0, 2), (1, 3)],
    (3, 1): [(0, 3), (1, 3), (2, 3)],
    (4, 0): [(0, None), (1, None), (2, None), (3, None)],
}


@pytest.mark.parametrize("indices", list(EXPECTED_TICKS))
def test_mimo_hold_pattern(indices: tuple[int, int]) -> None:
    pattern = hold_pattern(indices)
    N = max(indices)
    assert pattern.shape == (N, 2, 4)
    expected = np.zeros((N, 2, 4))
    for t, elements in enumerate(EXPECTED_TICKS[indices]):
        for channel, element in enumerate(elements):
            if element is not None:
                expected[t, channel, element] = 1.0
    np.testing.assert_array_equal(pattern, expected)


def test_hold_pattern_with_a_longer_frame_holds_each_value_evenly() -> None:
    pattern = hold_pattern((2, 1), frame_ticks=4)
    # input 1: u_0 for ticks 0-1, u_1 for ticks 2-3; input 2: u_2 for all four ticks.
    np.testing.assert_array_equal(pattern[:, 0, :], [[1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0]])
    np.testing.assert_array_equal(pattern[:, 1, :], [[0, 0, 1]] * 4)


def _expected_xthy_B(plant: StateSpace, indices: tuple[int, int]) -> np.ndarray:
    """002 eq. (15): columns sum_{ticks t driven by the element} A_s^{N-1-t} b_sl."""
    A = plant.A
    N = max(indices)
    columns = []
    for channel, sigma in enumerate(indices):
        b = plant.B[:, channel]
        for j in range(sigma):
            hold = N // sigma
            columns.append(sum(_power(A, N - 1 - t) @ b for t in range(j * hold, (j + 1) * hold)))
    return np.column_stack(columns)


@pytest.mark.parametrize("indices", [(2, 2), (3, 1), (4, 0)])
def test_xthy_lifting_is_square_nonsingular_and_matches_eq_15(indices: tuple[int, int]) -> None:
    plant = _xthy_discrete()
    lifted = lift(plant, indices)
    B = lifted.lifted_input_matrix
    assert B.shape == (4, 4)
    assert np.linalg.matrix_rank(B) == 4
    assert np.isfinite(lifted.condition_number) and lifted.condition_number < 1e13
    _rel_close(B, _expected_xthy_B(plant, indices), 1e-12)
    _rel_close(lifted.lifted_state_matrix, _power(plant.A, max(indices)), 1e-12)
    # One frame of PTC inputs from B^-1 reaches an arbitrary target state (002 eq. (16)).
    rng = np.random.default_rng(1)
    x0, target = rng.normal(size=4) * 1e-4, rng.normal(size=4) * 1e-4
    u = np.linalg.solve(B, target - lifted.lifted_state_matrix @ x0)
    x_end, y = _simulate(plant, x0, lifted.tick_inputs(u))
    # Backward-stable bound: the error is rounding relative to the magnitudes summed, |A_s^N x0| + |B| |u|
    # (the equilibrated condition of B, up to ~5e5 for (4, 0), makes |u| large for a random target).
    magnitude = np.abs(lifted.lifted_state_matrix @ x0) + np.abs(B) @ np.abs(u)
    assert np.all(np.abs(x_end - target) <= 1e-12 * magnitude + 1e-15 * np.max(np.abs(target)))
    _rel_close(lifted.frame_outputs(x0, u), y, 1e-12)


def test_xthy_tick_inputs_follow_the_index_semantics_in_simulation() -> None:
    """(3,1): f_x changes every tick, tau_y once per frame; check against a simulation built by hand."""
    plant = _xthy_discrete()
    lifted = lift(plant, (3, 1))
    rng = np.random.default_rng(2)
    x0, u = rng.normal(size=4), rng.normal(size=4)
    by_hand = np.array([[u[0], u[3]], [u[1], u[3]], [u[2], u[3]]])
    np.testing.assert_array_equal(lifted.tick_inputs(u), by_hand)
    x_end, y = _simulate(plant, x0, by_hand)
    _rel_close(lifted.lifted_state_matrix @ x0 + lifted.lifted_input_matrix @ u, x_end, 1e-12)
    _rel_close(lifted.frame_outputs(x0, u), y, 1e-12)


@pytest.mark.parametrize("indices", [(2, 1), (1, 1), (4, 1), (3, 3)])
def test_indices_that_do_not_sum_to_the_plant_order_raise(indices: tuple[int, int]) -> None:
    with pytest.raises(LiftingError, match=f"sum to {sum(indices)}"):
        lift(_xthy_discrete(), indices)


def test_frame_not_divisible_by_an_index_raises_naming_the_indices() -> None:
    with pytest.raises(LiftingError) as info:
        lift(_xthy_discrete(), (3, 2))
    message = str(info.value)
    assert "(3, 2)" in message
    assert "not a multiple of 2" in message


def test_wrong_number_of_indices_raises() -> None:
    with pytest.raises(LiftingError, match="one index per input"):
        lift(_xthy_discrete(), (4,))


def test_lifting_a_continuous_plant_raises() -> None:
    raw = yaml.safe_load((REPO / "config/plants/xthy_stage.yaml").read_text())["nominal"]
    with pytest.raises(ValueError, match="discretized"):
        lift(xthy_stage(**{k: float(v) for k, v in raw.items()}).system, (2, 2))


def _two_decoupled_double_integrators() -> StateSpace:
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    B = np.zeros((4, 2))
    B[1, 0] = B[3, 1] = 1.0
    C = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    return zoh(StateSpace(A, B, C, np.zeros((2, 2))), 1e-3)


def test_singular_index_choice_raises() -> None:
    # Input 2 alone drives the states of the second integrator: with (4, 0) they are unreachable.
    with pytest.raises(LiftingError, match="singular"):
        lift(_two_decoupled_double_integrators(), (4, 0))


def test_decoupled_double_integrators_are_liftable_with_two_samples_each() -> None:
    plant = _two_decoupled_double_integrators()
    lifted = lift(plant, (2, 2))
    T = 1e-3
    # Double integrator, ZOH: A_s = [[1, T], [0, 1]], b_s = [T^2/2, T]; B = [A_s b_s, b_s] per axis.
    axis = np.array([[1.5 * T**2, 0.5 * T**2], [T, T]])
    expected = np.zeros((4, 4))
    expected[:2, :2] = axis
    expected[2:, 2:] = axis
    _rel_close(lifted.lifted_input_matrix, expected, 1e-12)
