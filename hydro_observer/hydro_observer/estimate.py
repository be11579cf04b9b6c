"""What every observer delivers, and the discrete core they run on."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

from .linear_design import discretize, observer_gain
from .observer_step import correct, predict


@dataclass(frozen=True)
class Estimate:
    """
    Observer output at one control step.

    ``disturbance`` is the lumped nonlinearity of eq. 23-24, ``n = tau_m - M0 q_ddot``
    [N*m]: everything but the nominal inertia (gravity, friction, damping, impacts,
    inertia mismatch). Every observer reports it in this one definition, so that the
    NEC law can use any of them and a swap does not change its meaning.
    """

    angle: float          # q_hat [rad]
    speed: float          # omega_hat [rad/s]
    disturbance: float    # n_hat [N*m]

    def as_array(self) -> np.ndarray:
        return np.array([self.angle, self.speed, self.disturbance])


class DiscreteObserver:
    """
    Current-estimator form of a continuous observer design at the control period.

    The model is discretised exactly (``Phi = e^{A T}``, ``Gamma = int_0^T e^{A s} ds``,
    inputs held over each period), so the discrete observer keeps the continuous
    model's signal structure (constants, ramps) without a discretisation bias. Each step:
    predict over the last period with the input held over it, then correct with the new
    measurement, ``x_k = x_k^- + M (y_k - C x_k^-)``. The estimation error then obeys
    ``e_k = (I - M C) Phi e_{k-1}``; `from_poles` makes its eigenvalues ``e^{lambda T}``
    for the continuous design's poles, `from_kalman` is the discrete Kalman filter of
    the continuous noise intensities.
    """

    def __init__(self, A: np.ndarray, C: np.ndarray, control_period: float, M: np.ndarray) -> None:
        self.A, self.C = np.asarray(A, dtype=float), np.asarray(C, dtype=float)
        self.control_period = float(control_period)
        n = self.A.shape[0]
        self.Phi, self.Gamma = (np.ascontiguousarray(a) for a in
                                discretize(self.A, np.eye(n), self.control_period))
        self.M = np.ascontiguousarray(M, dtype=float)
        self.C = np.ascontiguousarray(self.C)
        self.x = np.zeros(n)

    @classmethod
    def from_poles(cls, A: np.ndarray, C: np.ndarray, control_period: float,
                   poles) -> "DiscreteObserver":
        T = control_period
        Phi, _ = discretize(A, np.eye(A.shape[0]), T)
        z = np.exp(np.asarray(poles, dtype=complex) * T)
        # eig(Phi - L_d C) = z  <=>  eig((Phi - I)/T - (L_d/T) C) = (z - 1)/T: the shifted
        # form is as well conditioned as A, where Phi itself is nearly the identity
        L_d = T * observer_gain((Phi - np.eye(A.shape[0])) / T, C, (z - 1.0) / T)
        return cls(A, C, T, np.linalg.solve(Phi, L_d))

    @classmethod
    def from_kalman(cls, A: np.ndarray, C: np.ndarray, control_period: float,
                    process_intensity: np.ndarray,
                    measurement_noise_std: np.ndarray,
                    state_scale: np.ndarray) -> "DiscreteObserver":
        """
        Return the Kalman gain for process noise intensity Q [unit^2/s].

        The measurement noise is given as a per-sample std.
        """
        T = control_period
        Phi, _ = discretize(A, np.eye(A.shape[0]), T)
        s = np.asarray(state_scale, dtype=float)
        d = np.asarray(measurement_noise_std, dtype=float)
        Phi_s = Phi * (1.0 / s)[:, None] * s[None, :]
        C_s = C * s[None, :] / d[:, None]
        Q_s = process_intensity * T / np.outer(s, s)
        R_s = np.eye(C.shape[0])
        P = solve_discrete_are(Phi_s.T, C_s.T, Q_s, R_s)          # prior covariance (scaled)
        M_s = P @ C_s.T @ np.linalg.inv(C_s @ P @ C_s.T + R_s)
        return cls(A, C, control_period, s[:, None] * M_s / d[None, :])

    @property
    def error_transition(self) -> np.ndarray:
        """(I - M C) Phi: one step of the estimation error."""
        return (np.eye(self.A.shape[0]) - self.M @ self.C) @ self.Phi

    @property
    def equivalent_poles(self) -> np.ndarray:
        """Continuous-time poles of the discrete error dynamics, log(z)/T [1/s]."""
        return (np.log(np.linalg.eigvals(self.error_transition).astype(complex))
                / self.control_period)

    def rise_time_90(self, component: int, horizon: float = 10.0) -> float:
        """Return steps x T until a unit jump of state `component` is 90 % estimated [s]."""
        e = np.zeros(self.A.shape[0])
        e[component] = 1.0
        e = (np.eye(len(e)) - self.M @ self.C) @ e
        for k in range(int(horizon / self.control_period)):
            if e[component] <= 0.1:
                return k * self.control_period
            e = self.error_transition @ e
        return float("inf")

    def predict(self, rate: np.ndarray) -> None:
        """
        x^- = Phi x + Gamma v.

        V the input term of x_dot = A x + v, held over the last period.
        """
        x = self.x.copy()
        predict(self.Phi, self.Gamma, x, np.asarray(rate, dtype=float))
        self.x = x

    def correct(self, y: np.ndarray) -> np.ndarray:
        """Correct: x = x^- + M (y - C x^-) with this step's measurement y."""
        x = self.x.copy()
        correct(self.M, self.C, x, np.asarray(y, dtype=float))
        self.x = x
        return self.x

    def get_state(self) -> np.ndarray:
        """Return a copy of the internal state (to save, hand over or restore)."""
        return self.x.copy()

    def set_state(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=float)
        if x.shape != self.x.shape or not np.all(np.isfinite(x)):
            raise ValueError(f"observer state must be {self.x.shape[0]} finite numbers, got {x!r}")
        self.x = x.copy()
