"""Discretization: zero-order hold, PWM hold, Tustin with optional prewarp (000 Sec. 2.5, 5.4.1).

ZOH is the exact sampled plant under a held input (000 eq. (2.1), 002 eq. (3)-(4):
``A_s = e^{A_c T_u}``, ``b_s = int_0^T_u e^{A_c tau} b_c dtau``), computed from one
matrix exponential of the augmented matrix ``[[A, B], [0, 0]] T``. The PWM hold is the
sampled plant whose input is the width of a pulse of fixed height ``E`` centred in the
carrier period (000 eq. (5.3)-(5.4), Fig. 5.4): what an inverter can output is 0 or
``+-E``, not an arbitrary held value. Tustin is the bilinear transform used for the
controllers and the filters ``N(s)`` (eq. 2.11) and the LPF of eq. (2.16).
"""

from __future__ import annotations

import numpy as np

from stage_cell.core.lti import StateSpace


def zoh_matrices(A: np.ndarray, B: np.ndarray, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A_s, B_s)`` of the zero-order-hold discretization with period ``period_s``."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n, m = B.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n] = A
    augmented[:n, n:] = B
    from scipy.linalg import expm  # here: scipy.linalg costs 0.2 s at import, and not every node discretizes

    phi = expm(augmented * period_s)
    return phi[:n, :n], phi[:n, n:]


def zoh(system: StateSpace, period_s: float) -> StateSpace:
    """Zero-order-hold discretization of a continuous system.

    Parameters
    ----------
    system : StateSpace
        Continuous-time system.
    period_s : float
        Sampling period in seconds (> 0).
    """
    _check_continuous(system, period_s)
    Ad, Bd = zoh_matrices(system.A, system.B, period_s)
    return StateSpace(
        Ad, Bd, system.C, system.D, period_s,
        system.input_names, system.output_names, system.state_names,
    )


def pwm_hold(system: StateSpace, period_s: float, amplitude: float,
             input_names: tuple[str, ...] | None = None) -> StateSpace:
    """PWM-hold discretization (000 eq. (5.3)-(5.4)): the input is the switching time ``Delta T[k]``.

    Over each carrier period ``T_u`` the input is a pulse of height ``E`` (``amplitude``, V) and width
    ``|Delta T[k]|`` centred in the period (``-E`` when ``Delta T[k] < 0``), zero otherwise (Fig. 5.4).
    Then ``A_s = e^{A_c T_u}``, ``b_s = e^{A_c T_u / 2} b_c E``, ``c_s = c_c``: the pulse's effect on
    the state at the end of the period to first order in its width. The centred pulse makes the
    second-order term vanish (:func:`pwm_pulse_input_matrix` is the exact one: they differ by
    ``A_c^2 b_c E Delta T^3 / 24`` and higher odd powers), so the model is linear in ``Delta T``.

    Parameters
    ----------
    system : StateSpace
        Continuous-time system whose inputs are the voltages the pulses apply (no feedthrough).
    period_s : float
        The carrier period ``T_u`` in seconds.
    amplitude : float
        The pulse height ``E`` (the inverter's DC voltage, ``V_dc`` for a dq model, Sec. 5.4.4).
    input_names : tuple of str, optional
        Names of the switching-time inputs (default ``<input>_switching_time_s``).
    """
    _check_continuous(system, period_s)
    if not (np.isfinite(amplitude) and amplitude > 0):
        raise ValueError(f"pulse amplitude E must be a positive number of volts, got {amplitude!r}")
    if np.any(system.D):
        raise ValueError("a PWM-hold model needs a system without direct feedthrough (D = 0)")
    from scipy.linalg import expm  # at use: see zoh_matrices

    half = expm(system.A * (period_s / 2))
    names = input_names if input_names is not None else tuple(f"{n}_switching_time_s" for n in system.input_names)
    return StateSpace(
        half @ half, half @ system.B * amplitude, system.C, system.D, period_s,
        names, system.output_names, system.state_names,
    )


def pwm_pulse_input_matrix(A: np.ndarray, B: np.ndarray, period_s: float, amplitude: float,
                           switching_time_s: float) -> np.ndarray:
    """The exact effect of one centred pulse on the state at the end of the carrier period.

    ``x[k+1] = e^{A T_u} x[k] + (this) 1``: the integral of ``e^{A (T_u - tau)} B E sign(Delta T)`` over
    ``tau`` in ``[(T_u - |Delta T|) / 2, (T_u + |Delta T|) / 2]``, from one augmented matrix exponential
    of width ``|Delta T|`` (the ZOH of the pulse) carried over the last ``(T_u - |Delta T|) / 2``.
    :func:`pwm_hold`'s ``b_s Delta T`` is its first-order term. ``|Delta T| <= T_u``.
    """
    width = abs(float(switching_time_s))
    if not width <= period_s:
        raise ValueError(f"switching time {switching_time_s!r} s exceeds the carrier period {period_s} s")
    A = np.atleast_2d(np.asarray(A, dtype=float))
    _, pulse = zoh_matrices(A, B, width)
    from scipy.linalg import expm  # at use: see zoh_matrices

    return expm(A * ((period_s - width) / 2)) @ pulse * (amplitude * np.sign(switching_time_s))


def tustin(system: StateSpace, period_s: float, prewarp_hz: float | None = None) -> StateSpace:
    """Bilinear (Tustin) discretization, ``s = (2/T) (z - 1)/(z + 1)``.

    With ``prewarp_hz`` the map is scaled so that the continuous and discrete
    responses agree exactly at that frequency: ``s = (w / tan(w T / 2)) (z-1)/(z+1)``.
    The state-space form is the one of ``scipy.signal.cont2discrete(method='bilinear')``
    (alpha = 1/2), so states keep their meaning up to that transformation.
    """
    _check_continuous(system, period_s)
    if prewarp_hz is None:
        gain = 2.0 / period_s
    else:
        if not prewarp_hz > 0 or prewarp_hz * period_s >= 0.5:
            raise ValueError(
                f"prewarp frequency {prewarp_hz} Hz must be in (0, Nyquist = {0.5 / period_s} Hz)"
            )
        w = 2 * np.pi * prewarp_hz
        gain = w / np.tan(w * period_s / 2)
    # Tustin with an equivalent period T' = 2/gain (gain = 2/T' ).
    t_eq = 2.0 / gain
    n = system.n_states
    eye = np.eye(n)
    left = eye - (t_eq / 2) * system.A
    Ad = np.linalg.solve(left, eye + (t_eq / 2) * system.A)
    Bd = np.linalg.solve(left, system.B) * t_eq
    Cd = np.linalg.solve(left.T, system.C.T).T
    Dd = system.D + (t_eq / 2) * system.C @ np.linalg.solve(left, system.B)
    return StateSpace(
        Ad, Bd, Cd, Dd, period_s, system.input_names, system.output_names, system.state_names
    )


def _check_continuous(system: StateSpace, period_s: float) -> None:
    if system.dt is not None:
        raise ValueError("system is already discrete")
    if not (isinstance(period_s, int | float) and np.isfinite(period_s) and period_s > 0):
        raise ValueError(f"sampling period must be a positive finite number of seconds, got {period_s!r}")


def transfer_function_to_state_space(
    numerator: list[float] | np.ndarray, denominator: list[float] | np.ndarray
) -> StateSpace:
    """Controllable canonical realization of a proper SISO ``num(s)/den(s)``.

    Coefficients are in descending powers of ``s``.
    """
    from scipy.signal import tf2ss

    A, B, C, D = tf2ss(np.asarray(numerator, float), np.asarray(denominator, float))
    return StateSpace(A, B, C, D)
