"""The Nano-stage II of 000 Ch. 9 without the cell: its model, the transforms (9.2)/(9.3), the decoupling term.

Seed facts checked here are structural, from the text: the transforms' shapes and signs (eq. (9.2)-(9.3)),
x / u_x of the form of eq. (9.1), relative degree 2 of both P_thy and G and a biproper, stable
P_thy^-1 G (Sec. 9.4.2), the 500 Hz current loop (Sec. 9.3.2) and the 314 Hz table mode (Fig. 9.4) of
the truth model. 000 prints no coefficient; the numbers are the plant file's choices.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from stage_cell.core import feedback as fb
from stage_cell.core import trajectory as tj
from stage_cell.core import transforms as tr
from stage_cell.core.discretize import zoh
from stage_cell.core.feedforward import decoupling_term
from stage_cell.core.lti import StateSpace
from stage_cell.plants import load_coordinates, load_plant

T_U = 0.0002  # 000 Table 9.1


@pytest.fixture(scope="module")
def plant():  # noqa: ANN201 - PlantConfig
    return load_plant("nano_stage2")


@pytest.fixture(scope="module")
def design(plant):  # noqa: ANN001, ANN201 - PlantConfig, PlantModel
    return load_coordinates("nano_stage2", plant)


def test_transforms_9_2_and_9_3_invert_the_geometry_where_they_should() -> None:
    spans = (0.20, 0.16)
    T = tr.vcm_input_transform(*spans)
    S = tr.vcm_sensor_transform(*spans)
    # (9.2) is a right inverse of the VCMs' force map: the forces sum to u_z, their moments are u_theta_x, u_theta_y
    np.testing.assert_allclose(tr.corner_force_map(*spans) @ T, np.eye(3), atol=1e-15)
    # (9.3) is a left inverse of a rigid table's readings: the pose comes back exactly
    np.testing.assert_allclose(S @ tr.corner_sensor_map(*spans), np.eye(3), atol=1e-15)
    # four actuators and sensors for three axes: the other way round they are projections, not identities
    P = tr.corner_sensor_map(*spans) @ S
    np.testing.assert_allclose(P @ P, P, atol=1e-15)
    assert np.linalg.matrix_rank(P) == 3
    twist = np.array([1.0, -1.0, -1.0, 1.0])  # a table twist: no z, theta_x or theta_y
    np.testing.assert_allclose(S @ twist, 0.0, atol=1e-15)
    np.testing.assert_allclose(tr.corner_force_map(*spans) @ twist, 0.0, atol=1e-15)
    # the printed signs: VCM 1 at (+, +) takes + u_theta_x and + u_theta_y
    assert T[0].tolist() == [0.25, 1 / 0.32, 1 / 0.40]
    # lever arms that are not the stage's leave a coupling (the controller's belief is not the plant)
    wrong = tr.vcm_sensor_transform(0.19, 0.14) @ tr.corner_sensor_map(0.18, 0.14)
    assert abs(wrong[2, 2] - 0.18 / 0.19) < 1e-15


def test_bad_lever_arms_and_splits_are_value_errors() -> None:
    with pytest.raises(ValueError, match="L_xa_m"):
        tr.vcm_input_transform(0.0, 0.1)
    with pytest.raises(ValueError, match="L_ys_m"):
        tr.vcm_sensor_transform(0.1, float("nan"))
    with pytest.raises(ValueError, match="x_split"):
        tr.nano_stage2_transform(0.2, 0.16, 0.18, 0.14, (0.5, 0.6))


def _response(system: StateSpace, output: str, input_name: str, w: np.ndarray) -> np.ndarray:
    sys = control.ss(system.A, system.B, system.C, system.D)
    return control.frequency_response(
        sys[system.output_names.index(output), system.input_names.index(input_name)], w
    ).complex.ravel()


def test_the_axes_model_equals_the_generalized_paths_and_is_decoupled(design) -> None:  # noqa: ANN001
    """The plant seen through (9.2)/(9.3) (S C, B T) has exactly the model's paths, and no z or theta_x coupling."""
    w = 2 * np.pi * np.logspace(-1, 3, 9)
    for (output, input_name), (num, den) in design.transfer_functions.items():
        want = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
        got = _response(design.system, output, input_name, w)
        np.testing.assert_allclose(got, want, rtol=1e-9, err_msg=f"{output}/{input_name}")
    for output, input_name in (("z", "u_x"), ("z", "u_theta_y"), ("theta_x", "u_theta_y"), ("theta_y", "u_z"),
                               ("x", "u_z"), ("theta_y", "u_theta_x")):
        got = _response(design.system, output, input_name, w)
        assert np.max(np.abs(got)) < 1e-15 * np.max(np.abs(_response(design.system, output, output and
                                                                      f"u_{output}", w))), (output, input_name)


def test_x_is_eq_9_1_in_its_decoupled_part_and_g_has_relative_degree_two(plant, design) -> None:  # noqa: ANN001
    p = plant.nominal_parameters
    num, den = design.diagonal_models[("x", "u_x")]
    mass = p["M_x1_kg"] + p["M_x2_kg"]
    # 000 eq. (9.1): b_x0 / (s^2 + a_x1 s) with b_x0 = K_f / M, a_x1 = C / M (u_x: the two motors' current sum)
    np.testing.assert_allclose(np.asarray(den) / den[0], [1.0, p["C_x1_N_s_per_m"] / mass, 0.0], rtol=1e-14)
    assert num[-1] / den[0] == pytest.approx(p["K_f_N_per_A"] / mass, rel=1e-14)
    g_num, g_den = design.transfer_functions[("theta_y", "u_x")]
    p_num, p_den = design.transfer_functions[("theta_y", "u_theta_y")]
    # 000 Sec. 9.4.2: "the relative degrees of both P_thy(s) and G(s) are just 2-order"; G minimum phase
    assert len(g_den) - len(g_num) == 2 and len(p_den) - len(p_num) == 2
    assert np.all(np.roots(g_num).real < 0) and np.all(np.roots(p_num).real < 0)
    assert np.all(np.roots(g_den).real < 0)


def test_decoupling_term_is_biproper_stable_and_cancels_the_coupling(design) -> None:  # noqa: ANN001
    """u_theta_y = -P^-1 G[z] u_x (Tustin) leaves theta_y at a fraction 1e-6 of the coupling's (000 Fig. 9.6)."""
    G = design.transfer_functions[("theta_y", "u_x")]
    P = design.transfer_functions[("theta_y", "u_theta_y")]
    term = decoupling_term(G, P, T_U)
    assert term.n_states == 1 and abs(term.D[0, 0]) > 0  # biproper: first order over first order
    assert np.all(np.abs(np.linalg.eigvals(term.A)) < 1)
    # the sampled plant (ZOH, exact) driven by a smooth x force profile, with and without the term
    plant = zoh(design.system, T_U)
    n = 10000
    t = np.arange(n) * T_U
    u_x = 0.1 * np.sin(np.pi * t / (n * T_U)) ** 2 * np.sin(2 * np.pi * 2.0 * t)
    ix, iy, out = (design.system.input_names.index("u_x"), design.system.input_names.index("u_theta_y"),
                   design.system.output_names.index("theta_y"))
    theta = {}
    for decoupled in (False, True):
        x = np.zeros(plant.n_states)
        xd = np.zeros(term.n_states)
        peak = 0.0
        for k in range(n):
            u = np.zeros(plant.n_inputs)
            u[ix] = u_x[k]
            if decoupled:
                u[iy] = -(term.C @ xd + term.D[:, 0] * u_x[k])[0]
                xd = term.A @ xd + term.B[:, 0] * u_x[k]
            peak = max(peak, abs(plant.C[out] @ x))
            x = plant.A @ x + plant.B @ u
        theta[decoupled] = peak
    assert theta[False] > 1e-6  # the coupling is there
    assert theta[True] < 1e-6 * theta[False], theta


def test_decoupling_term_refuses_an_improper_or_unstable_design() -> None:
    with pytest.raises(ValueError, match="improper"):
        decoupling_term(([1.0, 1.0], [1.0, 2.0, 1.0]), ([1.0], [1.0, 2.0, 1.0]), T_U)  # G rel. degree 1 < 2
    with pytest.raises(ValueError, match="unstable"):
        decoupling_term(([1.0], [1.0, 2.0, 1.0]), ([1.0, -3.0], [1.0, 2.0, 1.0, 1.0]), T_U)  # P has a zero at +3


def test_i_pd_pole_placement_on_a_spring_places_four_poles_at_the_bandwidth(design) -> None:  # noqa: ANN001
    """000 Sec. 9.4.1: I-PD on eq. (9.4) at 50 Hz; with the spring term the closed loop has (s + w)^4."""
    num, den = design.diagonal_models[("z", "u_z")]
    M, C, K = (np.asarray(den) / num[-1]).tolist()
    kp, ki, kd, tau = fb.pid_pole_placement(M, C, 50.0, None, K)
    w = 2 * np.pi * 50.0
    char = [M * tau, M + C * tau, C + K * tau + kp * tau + kd, K + kp + ki * tau, ki]
    # coefficients, not roots: a fourfold root is only determined to eps^(1/4)
    np.testing.assert_allclose(np.asarray(char) / char[0], np.poly(-w * np.ones(4)), rtol=1e-12)
    # without the spring term (the PID of a mass) the poles would be elsewhere
    kp0, ki0, kd0, tau0 = fb.pid_pole_placement(M, C, 50.0)
    char0 = [M * tau0, M + C * tau0, C + K * tau0 + kp0 * tau0 + kd0, K + kp0 + ki0 * tau0, ki0]
    assert np.max(np.abs(np.roots(char0) + w)) > 0.05 * w


def test_truth_model_has_the_current_loop_and_the_314_hz_table_mode(plant) -> None:  # noqa: ANN001
    eig = np.linalg.eigvals(plant.truth.system.A)
    assert np.min(np.abs(eig + 2 * np.pi * 500.0)) < 1e-6  # 000 Sec. 9.3.2
    natural = np.abs(eig) / (2 * np.pi)
    assert np.min(np.abs(natural - 314.0)) < 1e-9  # 000 Fig. 9.4(a)
    assert plant.nominal.system.n_states == 8 and plant.truth.system.n_states == 11
    # the mode is seen by the VCM encoders, not by the pose the metrics read
    system = plant.truth.system
    mode = system.state_names.index("table_mode")
    assert all(system.C[system.output_names.index(f"z{i}"), mode] == 0.8 for i in range(1, 5))
    assert system.C[system.output_names.index("z"), mode] == 0.0


def test_back_and_forth_has_the_acceleration_regions_of_fig_9_7() -> None:
    trajectory = tj.back_and_forth(0.0, 0.1, 0.5, 0.5, 0.5, 0.5)
    t = np.arange(0, 4.0, 0.001) + 0.0005
    values = trajectory.derivatives(t, 2).T
    velocity, acceleration = values[:, 1], values[:, 2]
    accelerating = (t < 0.5) | ((t > 1) & (t < 1.5)) | ((t > 2) & (t < 2.5)) | ((t > 3) & (t < 3.5))
    assert np.all(np.abs(acceleration[accelerating]) > 0)
    assert np.all(np.abs(acceleration[~accelerating]) < 1e-12)
    cruise = ((t > 0.5) & (t < 1)) | ((t > 2.5) & (t < 3))
    np.testing.assert_allclose(np.abs(velocity[cruise]), 0.1, rtol=1e-12)
    assert trajectory.end_value == pytest.approx(0.0, abs=1e-15)
    assert values[np.argmin(np.abs(t - 1.75)), 0] == pytest.approx(0.1, rel=1e-12)
    with pytest.raises(ValueError, match="strokes"):
        tj.back_and_forth(0.0, 0.1, 0.5, 0.5, 0.5, 0.5, strokes=0)
