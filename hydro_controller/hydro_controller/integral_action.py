"""
Integral action with anti-windup, for computed torque (exact linearisation with an integrator).

Computed torque (eq. 6-9) makes each joint a double integrator ``q_ddot = v``; with

    v = q_ddot_d + k_v e_dot + k_p e + k_i int(e),   e = q_d - q,

the error obeys ``e''' + k_v e'' + k_p e' + k_i e = 0``; the tuning rule puts all three poles
at -omega_c: ``k_v = 3 omega_c, k_p = 3 omega_c^2, k_i = omega_c^3`` (the position loop's
poles at omega_c, as for the other laws).

Anti-windup is conditional integration (clamping; Astrom & Hagglund 2006, "Advanced PID
Control", §3.5): while the previous command was saturated, the error is not integrated in
the direction that pushes further into the saturation.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .control_step import clamped_integral


def integral_gains(controller_bandwidth: float) -> tuple[float, float, float]:
    """Return (k_p [1/s^2], k_v [1/s], k_i [1/s^3]) for poles (s + omega_c)^3."""
    w = controller_bandwidth
    return 3.0 * w * w, 3.0 * w, w * w * w


@dataclass
class IntegralAction:
    """The integral of the angle error of each joint [rad*s], with clamping anti-windup."""

    control_period: float                     # [s]
    joints: int

    def __post_init__(self) -> None:
        self.integral = np.zeros(self.joints)
        self.blocked = np.zeros(self.joints)  # the direction of the last step's saturation

    def update(self, errors: np.ndarray) -> np.ndarray:
        """Integrate this step's errors e_k [rad] (forward rectangle) and return the integrals."""
        clamped_integral(self.integral, self.blocked, np.asarray(errors, dtype=float),
                         self.control_period)
        return self.integral

    def saturated(self, directions: np.ndarray) -> None:
        """Record the direction (+1, -1 or 0) in which each joint's command was cut."""
        self.blocked = np.asarray(directions, dtype=float).copy()
