"""
One observer period, written once and compiled: the current-estimator update, NEC's step.

Every observer here runs the discrete current-estimator form of its design
(`estimate.DiscreteObserver`): predict over the last period with the input term held,
``x^- = Phi x + Gamma v``, then correct with the new measurement, ``x = x^- + M (y - C x^-)``.
`predict` and `correct` are that, on arrays, in place; `nec_observer_step` is one period of
NEC's extended observer (`nec_observer`). The Python observers, the observer nodes and the
compiled closed loop (`hydro_controller.batch`) all run these, so they agree bit for bit.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def predict(phi: np.ndarray, gamma: np.ndarray, x: np.ndarray, rate: np.ndarray) -> None:
    """Predict: x <- Phi x + Gamma v, the input term v of x_dot = A x + v held over the period."""
    x[:] = phi @ x + gamma @ rate


@njit(cache=True)
def correct(m: np.ndarray, c: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    """Correct: x <- x + M (y - C x), with this step's measurement y."""
    x[:] = x + m @ (y - c @ x)


@njit(cache=True)
def linear_observer_step(phi: np.ndarray, gamma: np.ndarray, m: np.ndarray, c: np.ndarray,
                         x: np.ndarray, rate: np.ndarray, y: np.ndarray) -> None:
    """One period: `predict` with the input term `rate`, then `correct` with y."""
    predict(phi, gamma, x, rate)
    correct(m, c, x, y)


@njit(cache=True)
def nec_observer_step(phi: np.ndarray, gamma: np.ndarray, m: np.ndarray, c: np.ndarray,
                      b: np.ndarray, x: np.ndarray, held: np.ndarray, started: bool,
                      angle: float, speed: float, motor_torque: float, known_torque: float,
                      measure_speed: bool) -> None:
    """
    One period of NEC's extended observer (eq. 38-43) for one joint, in place.

    x = [q, q_dot, n_r] (n_r: what the known bias h_k does not hold [N*m]); `held` =
    [the last measured torque less h_k, h_k] [N*m]. Measurements q [rad], q_dot [rad/s],
    the motor torque D_m (p_A - p_B) [N*m] and h_k [N*m] of this step; the torque over the
    last period is the mean of its two end samples. The first step starts from the measurement
    with n_r = 0 (n_hat = h_k). The estimate is (x[0], x[1], x[2] + held[1]).
    """
    torque = motor_torque - known_torque
    held[1] = known_torque
    if not started:
        x[0], x[1], x[2] = angle, speed, known_torque - known_torque
    else:
        y = np.empty(2 if measure_speed else 1)
        y[0] = angle
        if measure_speed:
            y[1] = speed
        linear_observer_step(phi, gamma, m, c, x, b * (0.5 * (held[0] + torque)), y)
    held[0] = torque


@njit(cache=True)
def bilinear_input_rate(n_y: np.ndarray, b: np.ndarray, sign_switched: bool, y: np.ndarray,
                        volts: float) -> np.ndarray:
    """Return the bilinear model's input term (N_y y sign(u) + b) u, N x taken from y."""
    s = np.sign(volts) if sign_switched else 1.0
    return (n_y @ y * s + b) * volts


@njit(cache=True)
def bilinear_observer_step(phi: np.ndarray, gamma: np.ndarray, m: np.ndarray, c: np.ndarray,
                           n_y: np.ndarray, b: np.ndarray, sign_switched: bool, x: np.ndarray,
                           y_prev: np.ndarray, y: np.ndarray, volts: float) -> None:
    """
    One period of the bilinear observer (eq. 20-21, `bilinear_observer`) after its first, in place.

    The input term ``(N_y y sign(u) + b) u`` over the last period takes the mean of its two end
    measurements (`y_prev`, this step's `y`) and the valve voltage u [V] applied over it;
    `y_prev` becomes `y`.
    """
    rate = bilinear_input_rate(n_y, b, sign_switched, 0.5 * (y_prev + y), volts)
    linear_observer_step(phi, gamma, m, c, x, rate, y)
    y_prev[:] = y


@njit(cache=True)
def bilinear_disturbance(x: np.ndarray, speed_row: np.ndarray, displacement: float,
                         inertia: float, load_pressure: float, with_disturbance: bool) -> float:
    """
    Return the bilinear observer's n_hat = D_m p_L - J omega_dot_hat [N*m] (NEC's definition).

    `speed_row` the model's row of omega_dot (without the -d/J term), x = [q, omega, p_L, d].
    """
    d = x[3] if with_disturbance else 0.0
    return displacement * load_pressure - inertia * (speed_row @ x[:3]) + d
