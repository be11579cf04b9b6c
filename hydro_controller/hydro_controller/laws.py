"""
The control laws, for N joints: torque demands per joint, then each joint's inner torque loop.

- ``nec``: decentralised NEC (eq. 44-51): each axis its own law with M0_j (the keel's J;
  for the crane the mean diagonal of the nominal M(q) along the move, eq. 22-24) and its
  own observer's n_hat; gravity, friction, heel and coupling are all in n_j.
- ``exact_linearization``: computed torque (eq. 6-9) with the full nominal model,
  ``tau = M(q) (q_ddot_d + 2 w_c e_dot + w_c^2 e) + h(q, q_dot, phi) + F(q_dot)``, measured
  q, q_dot and heel; centralised where the joints couple.
- ``pd``: independent-joint PD, ``M0_j (w_c^2 e + 2 w_c e_dot)``.
- ``bls_quadratic``: the bilinear quadratic regulator of eq. 19, valve volts directly
  (one joint only: it is designed on one drive's bilinear model).
"""
from __future__ import annotations

import numpy as np

from hydro_plant import bilinear
from hydro_plant.scenario import Scenario

from .baselines import BLSQuadraticFeedback, nominal_friction, pd_torque
from .nec import NECDesign, NECGains
from .torque_loop import TorqueCommand, TorqueLoop
from .trajectory import joint_references

CONTROLLERS = ("nec", "exact_linearization", "pd", "bls_quadratic")
ONE_JOINT_ONLY = ("bls_quadratic",)


def laws_for(scenario: Scenario) -> tuple[str, ...]:
    """Return the laws that apply to a scenario's system."""
    return (CONTROLLERS if scenario.axes == 1
            else tuple(c for c in CONTROLLERS if c not in ONE_JOINT_ONLY))


def check_law(name: str, scenario: Scenario) -> None:
    """Refuse, in one line naming it, a law that is unknown or does not apply to N joints."""
    if name not in CONTROLLERS:
        raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {name!r}")
    if name not in laws_for(scenario):
        raise ValueError(f"controller {name} applies to one joint only; {scenario.name!r} has "
                         f"{scenario.axes} ({', '.join(scenario.joint_names)}): use "
                         f"{', '.join(laws_for(scenario))}")


class ControlLaw:
    """
    One of `CONTROLLERS` from the nominal system.

    `commands(readings, estimates, references, heel)`.
    """

    def __init__(self, name: str, scenario: Scenario, **overrides) -> None:
        """
        Set up the law `name` for `scenario`.

        `overrides` replace entries of the scenario's controller section (controller_bandwidth,
        ...).
        """
        check_law(name, scenario)
        self.name = name
        c = {**scenario.controller, **overrides}
        self.omega_c = c["controller_bandwidth"]
        self.system = scenario.nominal
        self.mechanics = scenario.nominal.mechanics
        self.drives = scenario.nominal.drives
        self.m0 = scenario.nominal_inertias
        self.torque_loops = [TorqueLoop(d, pressure_bandwidth=c["pressure_bandwidth"],
                                        demand_filter_bandwidth=c["torque_filter_bandwidth"],
                                        control_period=scenario.control_period)
                             for d in self.drives]
        self.needs_observer = name == "nec"
        if name == "nec":
            self.gains = [NECGains(NECDesign(nominal_inertia=float(m),
                                             controller_bandwidth=self.omega_c))
                          for m in self.m0]
        if name == "bls_quadratic":
            self.bls = BLSQuadraticFeedback(bilinear.analytic(self.drives[0]), self.drives[0])

    def torques(self, angles: np.ndarray, speeds: np.ndarray, estimates, references: np.ndarray,
                heel: float = 0.0) -> np.ndarray:
        """Torque demand per joint [N*m]; references (joints, 3) of [q_d, q_dot_d, q_ddot_d]."""
        w = self.omega_c
        if self.name == "nec":
            return np.array([gains.torque(est.angle, est.speed, est.disturbance, tuple(ref))
                             for gains, est, ref in zip(self.gains, estimates, references)])
        e, e_dot = references[:, 0] - angles, references[:, 1] - speeds
        if self.name == "exact_linearization":
            accel = references[:, 2] + 2.0 * w * e_dot + w * w * e
            friction = np.array([nominal_friction(d, s) for d, s in zip(self.drives, speeds)])
            return (self.mechanics.mass_matrix(angles) @ accel
                    + self.mechanics.bias_torques(angles, speeds, heel)
                    + friction)
        return np.array([pd_torque(m * w * w, 2.0 * m * w, q, s, tuple(r))
                         for m, q, s, r in zip(self.m0, angles, speeds, references)])

    def commands(self, readings, estimates, references: np.ndarray,
                 heel: float = 0.0) -> list[TorqueCommand]:
        """One step of the law: a `TorqueCommand` (valve volts, torque demand) per joint."""
        if self.name == "bls_quadratic":
            m, limit = readings[0], self.drives[0].input_voltage_limit
            volts = self.bls.volts(m.angle, m.speed, m.load_pressure, float(references[0, 0]))
            return [TorqueCommand(volts=volts, torque_demand=float("nan"),
                                  saturated=abs(volts) >= limit)]
        angles = np.array([m.angle for m in readings])
        speeds = np.array([m.speed for m in readings])
        tau = self.torques(angles, speeds, estimates, np.asarray(references, dtype=float), heel)
        return [loop.command(t, m.speed, m.load_pressure) for loop, t,
                m in zip(self.torque_loops, tau, readings)]


def decentralisation_margin(scenario: Scenario, samples: int = 101) -> float:
    """
    Return the largest real eigenvalue of M0 M(q)^-1 along the reference.

    For the nominal and the true system (M0: `Scenario.nominal_inertias`).

    With n_hat = F (tau - M0 q_ddot) and M q_ddot = tau - h, the loop the observers close
    through the coupling has the gain F (I - M0 M^-1); small gain needs every eigenvalue of
    M0 M^-1 in (0, 2). Decentralised NEC with diagonal M0 is safe while this stays below 2.
    """
    refs = joint_references(scenario)
    m0 = np.diag(scenario.nominal_inertias)
    worst = 0.0
    for t in np.linspace(0.0, scenario.duration, samples):
        theta = np.array([r.sample(t)[0] for r in refs])
        for system in (scenario.nominal, scenario.truth):
            m = system.mechanics.mass_matrix(theta)
            worst = max(worst, float(np.max(np.linalg.eigvals(m0 @ np.linalg.inv(m)).real)))
    return worst
