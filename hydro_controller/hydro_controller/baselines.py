"""
Comparison controllers (paper §3.1, §3.3, §3.6).

- `exact_linearization_torque`: computed torque / exact linearisation, eq. 9, on the
  *nominal* model: ``u = M (q_ddot_d + k_v (q_dot_d - q_dot) + k_p (q_d - q)) + h(q, q_dot)``
  with measured q, q_dot; it needs M and h exactly, which a mismatch scenario denies it.
- `pd_torque`: independent joint control, a plain PD on the measured angle and speed.
- `BLSQuadraticFeedback`: state feedback for the bilinear model for regulation, eq. 19
  with a stabilising linear part, ``u = -k^T e - alpha (N_s x + b)^T Q e``, where ``Q``
  solves the Lyapunov equation of ``A - b k^T``; it commands the valve directly.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from hydro_observer.linear_design import lqr
from hydro_plant.bilinear import BilinearModel
from hydro_plant.parameters import PlantParameters


def nominal_friction(params: PlantParameters, speed: float) -> float:
    """Return the nominal Armstrong friction torque of a drive at `speed` [rad/s] [N*m]."""
    p = params
    sgn = math.tanh(speed / p.friction_smoothing_velocity)
    coulomb = 0.5 * (p.coulomb_friction_positive + p.coulomb_friction_negative) + \
        0.5 * (p.coulomb_friction_positive - p.coulomb_friction_negative) * sgn
    r = speed / p.stribeck_velocity
    return (coulomb + (p.static_friction - coulomb)
            * math.exp(-r * r)) * sgn + p.viscous_friction * speed


def nominal_h(params: PlantParameters, angle: float, speed: float, heel: float = 0.0) -> float:
    """
    h(q, q_dot) of eq. 3 for the keel from the nominal parameters [N*m].

    gravity, friction, damping.
    """
    p = params
    return (p.gravity_moment * math.sin(angle - heel) + nominal_friction(p, speed)
            + p.hydro_damping * speed * abs(speed))


def exact_linearization_torque(params: PlantParameters, k_p: float, k_v: float, angle: float,
                               speed: float,
                               reference: tuple[float, float, float], heel: float = 0.0) -> float:
    """Eq. 9 with the nominal M = J and h; k_p [1/s^2], k_v [1/s] per unit inertia."""
    q_d, w_d, a_d = reference
    return params.inertia * (a_d + k_v * (w_d - speed) + k_p
                             * (q_d - angle)) + nominal_h(params, angle, speed, heel)


def pd_torque(k_p: float, k_d: float, angle: float, speed: float,
              reference: tuple[float, float, float]) -> float:
    """Decentralised PD: k_p [N*m/rad] (q_d - q) + k_d [N*m*s/rad] (q_dot_d - q_dot)."""
    q_d, w_d, _ = reference
    return k_p * (q_d - angle) + k_d * (w_d - speed)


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
