"""
Nonlinearity estimation and compensation, NEC (paper §3.5, eq. 25-51).

Per axis ``x_dot = A x + N n + B u`` (eq. 25-27; ``A`` the double integrator,
``B = -N = [0, 1/M0]``), error ``z = F x + R r`` with ``F = [-1 0], R = 1`` (eq. 29-30),
disturbance model ``W1 = 0, H1 = 1`` (eq. 34) and reference model ``W2`` of eq. 37.
The law is eq. 44, ``u = -K_x x_hat - K_w1 w1_hat - K_w2 w2_hat``, with ``K_x`` by pole
placement (repeated poles allowed) or LQR and ``K_w1``, ``K_w2`` from the regulator
equations 45-48 solved numerically; for this model they reduce to eq. 49-50 and the law
to eq. 51: ``u = M0 (q_ddot_d + k2 (q_dot_d - q_dot_hat) + k1 (q_d - q_hat)) + n_hat``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydro_observer.linear_design import lqr, place, solve_regulator_equations

W2 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])   # eq. 37 with w = 1
H2 = np.array([[1.0, 0.0, 0.0]])
F = np.array([[-1.0, 0.0]])                                          # eq. 30
R = np.array([[1.0]])


@dataclass(frozen=True)
class NECDesign:
    nominal_inertia: float                # M0 [kg*m^2]
    design: str = "poles"                 # poles | lqr
    controller_bandwidth: float = 6.0     # [rad/s]: both closed-loop poles at -omega_c
    lqr_angle_weight: float = 1.0         # [1/rad^2] LQR weight on q (with lqr)
    lqr_speed_weight: float = 0.0         # [s^2/rad^2]
    lqr_torque_weight: float = 1e-12      # [1/(N*m)^2]


class NECGains:
    """K_x, K_w1, K_w2 of eq. 44 for one axis."""

    def __init__(self, design: NECDesign) -> None:
        if design.design not in ("poles", "lqr"):
            raise ValueError(f"NEC design must be 'poles' or 'lqr', got {design.design!r}")
        if not design.nominal_inertia > 0 or not design.controller_bandwidth > 0:
            raise ValueError("NEC needs nominal_inertia > 0 and controller_bandwidth > 0")
        m0 = design.nominal_inertia
        self.A = np.array([[0.0, 1.0], [0.0, 0.0]])
        self.B = np.array([[0.0], [1.0 / m0]])
        self.N = -self.B
        if design.design == "poles":
            self.K_x = place(self.A, self.B, [-design.controller_bandwidth] * 2)
        else:
            Q = np.diag([design.lqr_angle_weight, design.lqr_speed_weight])
            self.K_x = lqr(self.A, self.B, Q, np.array([[design.lqr_torque_weight]]))
        A_cl = self.A - self.B @ self.K_x
        H1, W1 = np.array([[1.0]]), np.zeros((1, 1))
        self.X1, self.K_w1 = solve_regulator_equations(A_cl, self.B, W1, self.N @ H1, F,
                                                       np.zeros((1, 1)))
        self.X2, self.K_w2 = solve_regulator_equations(A_cl, self.B, W2, np.zeros((2, 3)), F,
                                                       -R @ H2)
        self.nominal_inertia = m0

    def torque(self, angle_hat: float, speed_hat: float, disturbance_hat: float,
               reference: tuple[float, float, float]) -> float:
        """
        Eq. 44.

        Motor torque demand [N*m] from the estimates and w2 = (q_d, q_dot_d, q_ddot_d).
        """
        x = np.array([angle_hat, speed_hat])
        u = (-self.K_x @ x - self.K_w1 @ np.array([disturbance_hat])
             - self.K_w2 @ np.asarray(reference))
        return float(u[0])
