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
