"""Controller-side coordinate transforms of a multi-actuator, multi-sensor stage (000 Sec. 9.3.2).

The Nano-stage II is driven by four VCMs under the corners of its table and measured by four
encoders beside them; its controllers work in the table's axes z, theta_x, theta_y. 000 eq. (9.2)
splits the axis inputs over the VCMs, eq. (9.3) combines the encoders into the axes. Both live
on the controllers' side: a plant is simulated at actuator and sensor level, and a controller
that assumes other lever arms than the stage has gets a coupled plant, as a real one would.

- :func:`vcm_input_transform`: eq. (9.2), ``[u_z1..u_z4] = T [u_z, u_theta_x, u_theta_y]``.
- :func:`vcm_sensor_transform`: eq. (9.3), ``[z, theta_x, theta_y] = S [z_1..z_4]``.
- :func:`corner_force_map` and :func:`corner_sensor_map`: the geometry the transforms invert
  (the VCM forces' sum and moments; the encoder readings of a rigid table).
- :class:`CoordinateTransform` and :func:`coordinate_system`: a plant seen in axis coordinates,
  ``S C``, ``B T``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stage_cell.core.lti import StateSpace
from stage_cell.core.models import corner_positions


def _lever_arms(**values: float) -> None:
    for name, value in values.items():
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"lever arm {name} must be a positive length in m, got {value!r}")


def vcm_input_transform(L_xa_m: float, L_ya_m: float) -> np.ndarray:
    """000 eq. (9.2): the 4 x 3 matrix from ``[u_z, u_theta_x, u_theta_y]`` to the VCM inputs ``u_z1..u_z4``.

    ``L_xa``, ``L_ya`` are the VCM spans in x and y (the VCMs at ``(+-L_xa/2, +-L_ya/2)``). It is a
    right inverse of :func:`corner_force_map` with the same spans: the VCM forces then sum to
    ``u_z`` and their moments about x and y are ``u_theta_x`` and ``u_theta_y`` (per unit force constant).
    """
    _lever_arms(L_xa_m=L_xa_m, L_ya_m=L_ya_m)
    ax, ay = 1.0 / (2.0 * L_xa_m), 1.0 / (2.0 * L_ya_m)
    return np.array([
        [0.25, ay, ax],
        [0.25, ay, -ax],
        [0.25, -ay, ax],
        [0.25, -ay, -ax],
    ])


def vcm_sensor_transform(L_xs_m: float, L_ys_m: float) -> np.ndarray:
    """000 eq. (9.3): the 3 x 4 matrix from the VCM encoders ``z_1..z_4`` to ``[z, theta_x, theta_y]``.

    ``L_xs``, ``L_ys`` are the encoder spans (the encoders at ``(+-L_xs/2, +-L_ys/2)``). It is a
    left inverse of :func:`corner_sensor_map` with the same spans: a rigid table's readings give
    back its pose exactly.
    """
    _lever_arms(L_xs_m=L_xs_m, L_ys_m=L_ys_m)
    sx, sy = 1.0 / (2.0 * L_xs_m), 1.0 / (2.0 * L_ys_m)
    return np.array([
        [0.25, 0.25, 0.25, 0.25],
        [sy, sy, -sy, -sy],
        [sx, -sx, sx, -sx],
    ])


def corner_force_map(span_x_m: float, span_y_m: float) -> np.ndarray:
    """The 3 x 4 map from corner forces to ``[F_z, tau_x, tau_y]``: their sum and moments ``y_i``, ``x_i``."""
    corners = corner_positions(span_x_m, span_y_m)
    return np.vstack([np.ones(4), corners[:, 1], corners[:, 0]])


def corner_sensor_map(span_x_m: float, span_y_m: float) -> np.ndarray:
    """The 4 x 3 map from a rigid table's ``[z, theta_x, theta_y]`` to readings ``z + y_i theta_x + x_i theta_y``."""
    corners = corner_positions(span_x_m, span_y_m)
    return np.column_stack([np.ones(4), corners[:, 1], corners[:, 0]])


@dataclass(frozen=True)
class CoordinateTransform:
    """A controller's view of a plant in axis coordinates.

    ``input_matrix`` (plant inputs x axis inputs) turns the axis inputs ``input_names`` into the
    actuator inputs; ``output_matrix`` (axes x ``sensor_names``) turns the sensor readings into the
    axes ``output_names``. ``sensor_names`` are the plant outputs the controller reads; the others
    (a pose the table sensors evaluate) it never sees.
    """

    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    actuator_names: tuple[str, ...]
    sensor_names: tuple[str, ...]
    input_matrix: np.ndarray
    output_matrix: np.ndarray

    def __post_init__(self) -> None:
        shapes = {"input_matrix": (len(self.actuator_names), len(self.input_names)),
                  "output_matrix": (len(self.output_names), len(self.sensor_names))}
        for name, shape in shapes.items():
            matrix = np.asarray(getattr(self, name), dtype=float)
            if matrix.shape != shape or not np.all(np.isfinite(matrix)):
                raise ValueError(f"{name} must be a finite {shape[0]} x {shape[1]} matrix, got shape {matrix.shape}")
            object.__setattr__(self, name, matrix)


def nano_stage2_transform(
    L_xa_m: float, L_ya_m: float, L_xs_m: float, L_ys_m: float, x_split: Sequence[float] = (0.5, 0.5),
) -> CoordinateTransform:
    """The Nano-stage II's axes (000 Sec. 9.3.2): x from both x encoders, z / theta_x / theta_y by eq. (9.3).

    ``u_x`` is split over the twin linear motors by ``x_split`` (default: equal halves, so the motor
    currents sum to ``u_x``); ``u_z, u_theta_x, u_theta_y`` go to the VCMs by eq. (9.2). ``x`` is the
    mean of the two x encoders (000 Sec. 9.3.1: "the center position of the table").
    """
    split = np.asarray(x_split, dtype=float)
    if split.shape != (2,) or not np.all(np.isfinite(split)) or abs(split.sum() - 1.0) > 1e-12:
        raise ValueError(f"x_split must be two finite shares of u_x that sum to 1, got {list(x_split)}")
    inputs = np.zeros((6, 4))
    inputs[:2, 0] = split
    inputs[2:, 1:] = vcm_input_transform(L_xa_m, L_ya_m)
    outputs = np.zeros((4, 6))
    outputs[0, :2] = 0.5
    outputs[1:, 2:] = vcm_sensor_transform(L_xs_m, L_ys_m)
    return CoordinateTransform(
        ("u_x", "u_z", "u_theta_x", "u_theta_y"), ("x", "z", "theta_x", "theta_y"),
        ("u_x1_A", "u_x2_A", "u_z1_A", "u_z2_A", "u_z3_A", "u_z4_A"), ("x1", "x2", "z1", "z2", "z3", "z4"),
        inputs, outputs,
    )


def coordinate_system(system: StateSpace, transform: CoordinateTransform) -> StateSpace:
    """``system`` in the axes of ``transform``: inputs ``B T``, outputs ``S C`` (and ``S D T``).

    The states are the plant's; the outputs are what the controller computes from its sensors.
    """
    missing = [n for n in transform.actuator_names if n not in system.input_names]
    missing += [n for n in transform.sensor_names if n not in system.output_names]
    if missing:
        raise ValueError(f"the transform names {missing}, which the plant does not have "
                         f"(inputs {list(system.input_names)}, outputs {list(system.output_names)})")
    columns = [system.input_names.index(n) for n in transform.actuator_names]
    rows = [system.output_names.index(n) for n in transform.sensor_names]
    B = system.B[:, columns] @ transform.input_matrix
    C = transform.output_matrix @ system.C[rows]
    D = transform.output_matrix @ system.D[np.ix_(rows, columns)] @ transform.input_matrix
    return StateSpace(system.A, B, C, D, system.dt, transform.input_names, transform.output_names,
                      system.state_names)
