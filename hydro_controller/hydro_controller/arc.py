"""
Adaptive robust control, ARC, after Bin Yao (Yao & Tomizuka 1997; Yao, Bu, Reedy & Chiu 2000).

Per joint j on the same inner torque loop as every law, with the nominal inertia M0_j of
eq. 22-24 and the model ``M0 q_ddot = tau - theta_1 g(q, phi) - theta_2 sgn(q_dot) - h_k - d``:
g the nominal model's gravity torque [N*m] (theta_1 its scale, 1 when the payload is as
weighed), theta_2 the Coulomb level [N*m], h_k what else the nominal model knows (viscous
friction, hydrodynamic damping, Coriolis) and d what it does not. With e = q_d - q and the
sliding variable ``s = e_dot + lambda e``:

    tau = M0 (q_ddot_d + lambda e_dot) + phi^T theta_hat + h_k     model compensation
        + k_s1 s + h tanh(s / eps)                                 robust feedback
    theta_hat_dot = Proj(Gamma phi s)                              adaptation

Desired-compensation form (Yao 1997): the regressor ``phi = [g(q_d, phi), tanh(q_dot_d /
v_s)]`` and h_k are taken on the reference, so noise does not enter the adaptation through
them. The projection keeps theta_hat in a declared box (gravity scale 0.5-2, Coulomb level
0-4x nominal; a discontinuous projection, the update stopped at the bound); like the
integrator of `integral_action`, it is also stopped in the direction of a saturated command.

Tuning rule (the position loop's poles at omega_c): lambda = omega_c; the linear gain near
s = 0 is k_s1 + h/eps = 2 M0 omega_c, half of it linear (k_s1 = M0 omega_c) and half the
robust term, whose level h bounds |phi^T (theta_hat - theta)| over the box, so eps = h / (M0
omega_c); each adaptation gain gamma_i = M0 omega_c^2 / phi_i,max^2, so that with the
regressor frozen at its largest value over the range of motion the error dynamics are
(s + omega_c)^3 (the integral laws' rule).

Yao, B., Tomizuka, M. (1997) "Adaptive robust control of SISO nonlinear systems in a
semi-strict feedback form", Automatica 33(5), 893-900; Yao, B. (1997) "High performance
adaptive robust control of nonlinear systems: a general framework and new schemes", CDC;
Yao, B., Bu, F., Reedy, J., Chiu, G. (2000) "Adaptive robust motion control of
single-rod hydraulic actuators", IEEE/ASME T. Mechatronics 5(1), 79-91.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .control_step import arc_torques

GRAVITY_SCALE_BOUNDS = (0.5, 2.0)        # theta_1 [1]
COULOMB_BOUNDS = (0.0, 4.0)              # theta_2 as a multiple of the nominal Coulomb level


@dataclass(frozen=True)
class ARCDesign:
    """The per-joint numbers of one ARC law (arrays over joints, SI)."""

    m0: np.ndarray                 # M0_j [kg*m^2]
    lam: float                     # lambda [1/s]
    k_s1: np.ndarray               # linear robust gain [N*m*s/rad]
    robust_level: np.ndarray       # h [N*m]
    robust_width: np.ndarray       # eps [rad/s]
    gamma: np.ndarray              # (joints, 2) adaptation gains
    lower: np.ndarray              # (joints, 2) projection box
    upper: np.ndarray
    theta0: np.ndarray             # (joints, 2) start: nominal gravity, nominal Coulomb level
    smoothing_speed: np.ndarray    # v_s of tanh(q_dot_d / v_s) [rad/s]
    viscous: np.ndarray            # nominal viscous friction [N*m*s/rad]

    def columns(self) -> np.ndarray:
        """Return the design as `control_step.ARC_COLUMNS`, (joints, 14)."""
        return np.ascontiguousarray(np.column_stack([
            self.m0, self.k_s1, self.robust_level, self.robust_width, self.gamma[:, 0],
            self.gamma[:, 1], self.lower[:, 0], self.upper[:, 0], self.lower[:, 1],
            self.upper[:, 1], self.theta0[:, 0], self.theta0[:, 1], self.smoothing_speed,
            self.viscous]), dtype=float)

    @classmethod
    def for_scenario(cls, scenario, controller_bandwidth: float,
                     max_gravity_torques: np.ndarray) -> "ARCDesign":
        """
        Apply the tuning rule to the scenario's nominal model.

        `max_gravity_torques`: the largest |g_j| over the range of motion [N*m].
        """
        w, m0 = controller_bandwidth, np.asarray(scenario.nominal_inertias, dtype=float)
        drives = scenario.nominal.drives
        coulomb = np.array([0.5 * (d.coulomb_friction_positive + d.coulomb_friction_negative)
                            for d in drives])
        lower = np.stack([np.full(len(m0), GRAVITY_SCALE_BOUNDS[0]),
                          COULOMB_BOUNDS[0] * coulomb], axis=1)
        upper = np.stack([np.full(len(m0), GRAVITY_SCALE_BOUNDS[1]),
                          COULOMB_BOUNDS[1] * coulomb], axis=1)
        gravity = np.asarray(max_gravity_torques, dtype=float)
        # a joint gravity does not load (the crane's slew with the deck level) adapts no scale
        gravity = np.where(gravity > 1e-6 * max(float(gravity.max()), 1.0), gravity, 0.0)
        phi_max = np.stack([gravity, np.ones(len(m0))], axis=1)
        gamma = np.zeros_like(phi_max)
        np.divide(m0[:, None] * w * w, phi_max ** 2, out=gamma, where=phi_max > 0)
        level = np.sum((upper - lower) * phi_max, axis=1)
        return cls(m0=m0, lam=w, k_s1=m0 * w, robust_level=level,
                   robust_width=np.maximum(level, 1e-9) / (m0 * w), gamma=gamma,
                   lower=lower, upper=upper, theta0=np.stack([np.ones(len(m0)), coulomb], axis=1),
                   smoothing_speed=np.array([d.friction_smoothing_velocity for d in drives]),
                   viscous=np.array([d.viscous_friction for d in drives]))


class AdaptiveRobust:
    """The state of one ARC law: theta_hat per joint, and the last step's saturation."""

    def __init__(self, design: ARCDesign, control_period: float) -> None:
        self.design, self.control_period = design, control_period
        self.columns = design.columns()
        self.theta = design.theta0.copy()
        self.blocked = np.zeros(len(design.m0))

    def torques(self, angles: np.ndarray, speeds: np.ndarray, references: np.ndarray,
                gravity: np.ndarray, known: np.ndarray) -> np.ndarray:
        """
        Return this step's torque demands [N*m] and adapt theta_hat for the next step.

        `gravity`: g_j(q_d, heel) [N*m]; `known`: h_k at the reference [N*m]
        (`control_step.arc_torques`, the one implementation).
        """
        tau = np.empty(len(self.design.m0))
        arc_torques(self.columns, float(self.design.lam), self.theta, self.blocked,
                    np.asarray(angles, dtype=float), np.asarray(speeds, dtype=float),
                    np.asarray(references, dtype=float), np.asarray(gravity, dtype=float),
                    np.asarray(known, dtype=float), self.control_period, tau)
        return tau

    def saturated(self, directions: np.ndarray) -> None:
        """Record the direction (+1, -1 or 0) in which each joint's command was cut."""
        self.blocked = np.asarray(directions, dtype=float).copy()


def max_gravity_torques(mechanics, joints, heel: float, points: int = 9) -> np.ndarray:
    """
    Return max |g_j(q)| of the nominal model over the joints' range of motion [N*m].

    On a grid of `points` per joint between the end stops, at the heel `heel` [rad]: the
    regressor's largest value wherever a move goes, so the design does not depend on one run.
    """
    grids = np.meshgrid(*[np.linspace(j.lower, j.upper, points) for j in joints])
    zero = np.zeros(len(joints))
    return np.max([np.abs(mechanics.bias_torques(q, zero, heel))
                   for q in np.array(grids).reshape(len(joints), -1).T], axis=0)
