"""
Comparison controllers (paper §3.1, §3.3, §3.6).

- computed torque / exact linearisation (eq. 9) and the PD baseline are laws of `laws`, their
  step `control_step` (written once for every engine).
- `BLSQuadraticFeedback`: state feedback for the bilinear model for regulation, eq. 19
  with a stabilising linear part, ``u = -k^T e - alpha (N_s x + b)^T Q e``, where ``Q``
  solves the Lyapunov equation of ``A - b k^T``; it commands the valve directly.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from hydro_observer.linear_design import lqr
from hydro_plant.bilinear import BilinearModel
from hydro_plant.parameters import PlantParameters


class BLSQuadraticFeedback:
    """Eq. 19 regulation to the set point q_d, valve voltage out; Q is the Lyapunov matrix."""

    SCALE = np.array([1e-2, 5e-2, 1e6])      # rad, rad/s, Pa: typical errors, for conditioning

    def __init__(self, model: BilinearModel, params: PlantParameters, alpha: float = 0.1,
                 angle_weight: float = 100.0, volt_weight: float = 0.05) -> None:
        """
        alpha: the feedback factor of eq. 21 [V^2*s].

        Weights in scaled units (0.01 rad, 1 V).
        """
        self.model, self.alpha = model, alpha
        s = self.SCALE
        A_s = model.A * (1.0 / s)[:, None] * s[None, :]
        b_s = (model.b / s)[:, None]
        k_s = lqr(A_s, b_s, np.diag([angle_weight, 0.0, 0.0]), np.array([[volt_weight]]))
        self.k = (k_s / s[None, :]).ravel()                     # [V per unit of x]
        A_bar_s = A_s - b_s @ k_s
        Q_s = solve_continuous_lyapunov(A_bar_s.T, -np.eye(3))  # A_bar^T Q + Q A_bar = -I (scaled)
        self.Q = Q_s / np.outer(s, s)                           # the Lyapunov matrix in x units
        self.gravity_per_displacement = params.gravity_moment / params.displacement
        self.volt_limit = params.input_voltage_limit

    def set_point(self, q_d: float) -> np.ndarray:
        """
        Equilibrium of the bilinear model at q_d.

        At rest with p_L holding the linearised gravity.
        """
        return np.array([q_d, 0.0, self.gravity_per_displacement * q_d])

    def volts(self, angle: float, speed: float, load_pressure: float, q_d: float) -> float:
        x = np.array([angle, speed, load_pressure])
        e = x - self.set_point(q_d)
        u_lin = -float(self.k @ e)
        n_s = self.model.N * (np.sign(u_lin) if self.model.sign_switched else 1.0)
        u = u_lin - self.alpha * float((n_s @ x + self.model.b) @ self.Q @ e)
        return min(max(u, -self.volt_limit), self.volt_limit)
