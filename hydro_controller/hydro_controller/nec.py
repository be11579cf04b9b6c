"""
Nonlinearity estimation and compensation, NEC (paper §3.5, eq. 25-51).

Per axis ``x_dot = A x + N n + B u`` (eq. 25-27; ``A`` the double integrator,
``B = -N = [0, 1/M0]``), error ``z = F x + R r`` with ``F = [-1 0], R = 1`` (eq. 29-30),
disturbance model ``W1 = 0, H1 = 1`` (eq. 34) and reference model ``W2`` of eq. 37.
The law is eq. 44, ``u = -K_x x_hat - K_w1 w1_hat - K_w2 w2_hat``, with ``K_x`` by pole
placement (repeated poles allowed) or LQR and ``K_w1``, ``K_w2`` from the regulator
equations 45-48 solved numerically; for this model they reduce to eq. 49-50 and the law
to eq. 51: ``u = M0 (q_ddot_d + k2 (q_dot_d - q_dot_hat) + k1 (q_d - q_hat)) + n_hat``.

With ``integral_bandwidth`` w_i > 0 the error's integral ``xi_dot = q_d - q`` (measured q)
is a third state (the internal model of a constant, Francis & Wonham): ``K_x`` places the
augmented loop's poles at (s + w_c)^2 (s + w_i) and ``K_i`` is its last entry, so on this
model the law is ``M0 (q_ddot_d + k_v e_dot + k_p e + k_i xi) + n_hat`` with k_v = 2 w_c +
w_i, k_p = w_c^2 + 2 w_c w_i, k_i = w_c^2 w_i (w_i = w_c: computed torque's (s + w_c)^3).
n_hat removes what the observer sees (gravity, friction, the sea, the model error M - M0);
what it cannot see, the inner load-pressure loop's torque error (it acts after the
measured torque), the integral removes.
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
    integral_bandwidth: float = 0.0       # [rad/s] w_i: int(q_d - q)'s pole; 0: none (eq. 51)
    lqr_integral_weight: float = 0.0      # [1/(rad*s)^2] LQR weight on int(q_d - q)


class NECGains:
    """K_x, K_w1, K_w2 of eq. 44 for one axis, and K_i on int(q_d - q) (0 without it)."""

    def __init__(self, design: NECDesign) -> None:
        if design.design not in ("poles", "lqr"):
            raise ValueError(f"NEC design must be 'poles' or 'lqr', got {design.design!r}")
        if not design.nominal_inertia > 0 or not design.controller_bandwidth > 0:
            raise ValueError("NEC needs nominal_inertia > 0 and controller_bandwidth > 0")
        if not design.integral_bandwidth >= 0:
            raise ValueError(f"NEC's integral_bandwidth must be >= 0 rad/s (0: none), got "
                             f"{design.integral_bandwidth}")
        integral = design.integral_bandwidth > 0
        m0 = design.nominal_inertia
        self.A = np.array([[0.0, 1.0], [0.0, 0.0]])
        self.B = np.array([[0.0], [1.0 / m0]])
        self.N = -self.B
        # xi_dot = q_d - q: the augmented state [q, q_dot, xi] (its q_d part is the reference's)
        A = np.block([[self.A, np.zeros((2, 1))], [F, np.zeros((1, 1))]]) if integral else self.A
        B = np.vstack([self.B, np.zeros((1, 1))]) if integral else self.B
        if design.design == "poles":
            K = place(A, B, [-design.controller_bandwidth] * 2
                      + [-design.integral_bandwidth] * integral)
        else:
            weights = [design.lqr_angle_weight, design.lqr_speed_weight]
            Q = np.diag(weights + [design.lqr_integral_weight] * integral)
            K = lqr(A, B, Q, np.array([[design.lqr_torque_weight]]))
        self.K_x, self.K_i = K[:, :2], float(K[0, 2]) if integral else 0.0
        A_cl = self.A - self.B @ self.K_x
        H1, W1 = np.array([[1.0]]), np.zeros((1, 1))
        self.X1, self.K_w1 = solve_regulator_equations(A_cl, self.B, W1, self.N @ H1, F,
                                                       np.zeros((1, 1)))
        self.X2, self.K_w2 = solve_regulator_equations(A_cl, self.B, W2, np.zeros((2, 3)), F,
                                                       -R @ H2)
        self.nominal_inertia = m0

    def torque(self, angle_hat: float, speed_hat: float, disturbance_hat: float,
               reference: tuple[float, float, float], error_integral: float = 0.0) -> float:
        """
        Eq. 44.

        Motor torque demand [N*m] from the estimates, w2 = (q_d, q_dot_d, q_ddot_d) and
        int(q_d - q) [rad*s] (with an integral).
        """
        x = np.array([angle_hat, speed_hat])
        u = (-self.K_x @ x - self.K_w1 @ np.array([disturbance_hat])
             - self.K_w2 @ np.asarray(reference) - self.K_i * error_integral)
        return float(u[0])
