"""
The control laws, for N joints: torque demands per joint, then each joint's inner torque loop.

Every torque law is tuned by one rule, the position loop's poles at omega_c
(``controller_bandwidth``): (s + omega_c)^2 for the laws without integral action,
(s + omega_c)^3 for those with it. Each has the same sensors: q, q_dot, the motor torque
(p_A - p_B) and the heel as the IMU gives it.

- ``nec``: decentralised NEC (eq. 44-51): each axis its own law with M0_j (the keel's J;
  for the crane the mean diagonal of the nominal M(q) along the move, eq. 22-24) and its
  own observer's n_hat; gravity, friction, heel and coupling are all in n_j.
- ``exact_linearization``: computed torque (eq. 6-9) with the full nominal model,
  ``tau = M(q) (q_ddot_d + 2 w_c e_dot + w_c^2 e) + h(q, q_dot, phi) + F(q_dot)``, measured
  q, q_dot and heel; centralised where the joints couple.
- ``exact_linearization_integral``: the same with integral action and anti-windup
  (`integral_action`), ``v = q_ddot_d + 3 w_c e_dot + 3 w_c^2 e + w_c^3 int(e)``.
- ``adrc``: linear ADRC (`adrc`): Gao's LESO at the observer bandwidth, b0 = 1/M0_j.
- ``arc``: adaptive robust control after Yao (`arc`): gravity scale and Coulomb level
  adapted with projection, with a robust feedback term.
- ``pd``: independent-joint PD with the nominal gravity fed forward,
  ``M0_j (w_c^2 e + 2 w_c e_dot) + g_j(q, phi)``.
- ``bls_quadratic``: the bilinear quadratic regulator of eq. 19, valve volts directly
  (one joint only: it is designed on one drive's bilinear model).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from hydro_plant import bilinear
from hydro_plant.scenario import Scenario

from .adrc import LinearESO
from .arc import AdaptiveRobust, ARCDesign, max_gravity_torques
from .baselines import BLSQuadraticFeedback, nominal_friction, pd_torque
from .integral_action import IntegralAction, integral_gains, saturation_direction
from .nec import NECDesign, NECGains
from .torque_loop import TorqueCommand, TorqueLoop
from .trajectory import joint_references

CONTROLLERS = ("nec", "exact_linearization", "exact_linearization_integral", "adrc", "arc", "pd",
               "bls_quadratic")
# the strongest baselines with NEC's information: what NEC is compared with (docs/laws.md)
STRONG_BASELINES = ("exact_linearization_integral", "adrc", "arc")
# the laws that use the heel (the IMU's): the nominal model's gravity about the heeled vertical
HEEL_LAWS = ("exact_linearization", "exact_linearization_integral", "arc", "pd")
ONE_JOINT_ONLY = ("bls_quadratic",)


def paper_form(scenario: Scenario) -> Scenario:
    """
    Return the scenario with NEC and its inner loop as the paper prints them.

    Everything in n (no known bias: n_hat converges from 0, Fig. 3) and a proportional
    load-pressure loop; hydro's defaults add both (docs/laws.md).
    """
    return dataclasses.replace(
        scenario, observer={**scenario.observer, "known_bias": False},
        controller={**scenario.controller, "pressure_integral_bandwidth": 0.0})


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

    `commands(readings, estimates, references, heel)`. What differs from law to law (its
    torque demands and the state it keeps) is in `strategy`, one class per law below.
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
                                        pressure_integral_bandwidth=c[
                                            "pressure_integral_bandwidth"],
                                        demand_filter_bandwidth=c["torque_filter_bandwidth"],
                                        control_period=scenario.control_period)
                             for d in self.drives]
        self.control_period = scenario.control_period
        self.strategy = _STRATEGIES[name](self, c, scenario)
        self.needs_observer = self.strategy.needs_observer

    @property
    def internal_estimates(self) -> list | None:
        """Return the estimates a law makes itself (ADRC's LESO), for the log; else None."""
        return self.strategy.internal_estimates

    def gravity(self, angles: np.ndarray, heel: float) -> np.ndarray:
        """Return the nominal model's gravity torque g(q, phi) per joint [N*m]."""
        return self.mechanics.bias_torques(angles, np.zeros(len(angles)), heel)

    def torques(self, angles: np.ndarray, speeds: np.ndarray, estimates, references: np.ndarray,
                heel: float = 0.0) -> np.ndarray:
        """
        Torque demand per joint [N*m]; references (joints, 3) of [q_d, q_dot_d, q_ddot_d].

        A law with a state of its own (the integrator, the LESO, theta_hat) advances it by one
        control period here.
        """
        return self.strategy.torques(angles, speeds, estimates, references, heel)

    def commands(self, readings, estimates, references: np.ndarray,
                 heel: float = 0.0) -> list[TorqueCommand]:
        """One step of the law: a `TorqueCommand` (valve volts, torque demand) per joint."""
        return self.strategy.commands(readings, estimates, np.asarray(references, dtype=float),
                                      heel)

    def get_state(self) -> dict[str, np.ndarray]:
        """Return the law's state and its torque loops', to hand over on a redesign."""
        return {"torque_loops": np.array([t.get_state() for t in self.torque_loops]),
                **self.strategy.get_state()}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Continue from `get_state()` of the same law (a redesign keeps what was learnt)."""
        for loop, loop_state in zip(self.torque_loops, state["torque_loops"]):
            loop.set_state(tuple(loop_state))
        self.strategy.set_state(state)


class _TorqueLaw:
    """A law's torque demands, made valve commands by each joint's inner torque loop."""

    needs_observer = False
    internal_estimates: list | None = None

    def __init__(self, law: ControlLaw, c: dict, scenario: Scenario) -> None:
        self.law = law

    def torques(self, angles: np.ndarray, speeds: np.ndarray, estimates, references: np.ndarray,
                heel: float) -> np.ndarray:
        raise NotImplementedError

    def commands(self, readings, estimates, references: np.ndarray,
                 heel: float) -> list[TorqueCommand]:
        angles = np.array([m.angle for m in readings])
        speeds = np.array([m.speed for m in readings])
        tau = self.torques(angles, speeds, estimates, references, heel)
        commands = [loop.command(t, m.speed, m.load_pressure) for loop, t,
                    m in zip(self.law.torque_loops, tau, readings)]
        self.commanded(tau, commands)
        return commands

    def commanded(self, tau: np.ndarray, commands: list[TorqueCommand]) -> None:
        """See what the torque loops made of the demand `tau` (a cut, the applied torque)."""

    def cut(self, tau: np.ndarray, commands: list[TorqueCommand]) -> np.ndarray:
        """Return per joint the direction a saturated command cut the demand (0: none)."""
        return np.array([saturation_direction(t, c, loop.volt_limit) for t, c,
                         loop in zip(tau, commands, self.law.torque_loops)])

    def get_state(self) -> dict[str, np.ndarray]:
        return {}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        pass


class _NEC(_TorqueLaw):
    """Eq. 44-51 per joint on the observer's estimates."""

    needs_observer = True

    def __init__(self, law: ControlLaw, c: dict, scenario: Scenario) -> None:
        super().__init__(law, c, scenario)
        self.gains = [NECGains(NECDesign(nominal_inertia=float(m),
                                         controller_bandwidth=law.omega_c))
                      for m in law.m0]

    def torques(self, angles, speeds, estimates, references, heel):
        return np.array([gains.torque(est.angle, est.speed, est.disturbance, tuple(ref))
                         for gains, est, ref in zip(self.gains, estimates, references)])


class _ADRC(_NEC):
    """NEC's law on the estimates of its own LESO, fed the torque demand it applied."""

    needs_observer = False

    def __init__(self, law: ControlLaw, c: dict, scenario: Scenario) -> None:
        super().__init__(law, c, scenario)
        self.observer_bandwidth = float(c["adrc_observer_bandwidth"])
        self.esos = [LinearESO(float(m), self.observer_bandwidth, law.control_period)
                     for m in law.m0]
        self.applied = np.zeros(scenario.axes)  # last step's torque demand after the limit [N*m]

    def torques(self, angles, speeds, estimates, references, heel):
        self.internal_estimates = [eso.update(q, u)
                                   for eso, q, u in zip(self.esos, angles, self.applied)]
        return super().torques(angles, speeds, self.internal_estimates, references, heel)

    def commanded(self, tau, commands):
        self.applied = np.array([c.torque_demand for c in commands])

    def get_state(self):
        return {"eso": np.array([e.core.get_state() for e in self.esos]),
                "initialised": np.array([e.initialised for e in self.esos], dtype=float),
                "applied": self.applied.copy()}

    def set_state(self, state):
        for eso, x, started in zip(self.esos, state["eso"], state["initialised"]):
            eso.core.set_state(x)
            eso.initialised = bool(started)
        self.applied = np.array(state["applied"], dtype=float)


class _ExactLinearization(_TorqueLaw):
    """Computed torque (eq. 6-9) with the full nominal model, poles (s + w_c)^2."""

    def acceleration(self, e: np.ndarray, e_dot: np.ndarray, references: np.ndarray) -> np.ndarray:
        w = self.law.omega_c
        return references[:, 2] + 2.0 * w * e_dot + w * w * e

    def torques(self, angles, speeds, estimates, references, heel):
        law = self.law
        accel = self.acceleration(references[:, 0] - angles, references[:, 1] - speeds,
                                  references)
        friction = np.array([nominal_friction(d, s) for d, s in zip(law.drives, speeds)])
        return (law.mechanics.mass_matrix(angles) @ accel
                + law.mechanics.bias_torques(angles, speeds, heel) + friction)


class _ExactLinearizationIntegral(_ExactLinearization):
    """The same with integral action and clamping anti-windup, poles (s + w_c)^3."""

    def __init__(self, law: ControlLaw, c: dict, scenario: Scenario) -> None:
        super().__init__(law, c, scenario)
        self.k_p, self.k_v, self.k_i = integral_gains(law.omega_c)
        self.integral = IntegralAction(law.control_period, scenario.axes)

    def acceleration(self, e, e_dot, references):
        return (references[:, 2] + self.k_v * e_dot + self.k_p * e
                + self.k_i * self.integral.update(e))

    def commanded(self, tau, commands):
        self.integral.saturated(self.cut(tau, commands))

    def get_state(self):
        return {"integral": self.integral.integral.copy(),
                "blocked": self.integral.blocked.copy()}

    def set_state(self, state):
        self.integral.integral = np.array(state["integral"], dtype=float)
        self.integral.blocked = np.array(state["blocked"], dtype=float)


class _ARC(_TorqueLaw):
    """Yao's adaptive robust control: gravity scale and Coulomb level adapted."""

    def __init__(self, law: ControlLaw, c: dict, scenario: Scenario) -> None:
        super().__init__(law, c, scenario)
        self.arc = AdaptiveRobust(
            ARCDesign.for_scenario(scenario, law.omega_c, max_gravity_torques(
                law.mechanics, law.system.joints, scenario.heel[0])), law.control_period)

    def torques(self, angles, speeds, estimates, references, heel):
        law = self.law
        gravity = law.gravity(references[:, 0], heel)
        known = law.mechanics.bias_torques(references[:, 0], references[:, 1], heel) - gravity
        return self.arc.torques(angles, speeds, references, gravity, known)

    def commanded(self, tau, commands):
        self.arc.saturated(self.cut(tau, commands))

    def get_state(self):
        return {"theta": self.arc.theta.copy(), "blocked": self.arc.blocked.copy()}

    def set_state(self, state):
        self.arc.theta = np.array(state["theta"], dtype=float)
        self.arc.blocked = np.array(state["blocked"], dtype=float)


class _PD(_TorqueLaw):
    """Independent-joint PD with the nominal gravity fed forward."""

    def torques(self, angles, speeds, estimates, references, heel):
        law, w = self.law, self.law.omega_c
        return np.array([pd_torque(m * w * w, 2.0 * m * w, q, s, tuple(r))
                         for m, q, s, r in zip(law.m0, angles, speeds, references)]) + \
            law.gravity(angles, heel)


class _BLSQuadratic(_TorqueLaw):
    """Eq. 19: valve volts from the bilinear model directly, no torque loop (one joint)."""

    def __init__(self, law: ControlLaw, c: dict, scenario: Scenario) -> None:
        super().__init__(law, c, scenario)
        self.bls = BLSQuadraticFeedback(bilinear.analytic(law.drives[0]), law.drives[0])

    def commands(self, readings, estimates, references, heel):
        m, limit = readings[0], self.law.drives[0].input_voltage_limit
        volts = self.bls.volts(m.angle, m.speed, m.load_pressure, float(references[0, 0]))
        return [TorqueCommand(volts=volts, torque_demand=float("nan"),
                              saturated=abs(volts) >= limit)]


_STRATEGIES = {"nec": _NEC, "exact_linearization": _ExactLinearization,
               "exact_linearization_integral": _ExactLinearizationIntegral, "adrc": _ADRC,
               "arc": _ARC, "pd": _PD, "bls_quadratic": _BLSQuadratic}
assert set(_STRATEGIES) == set(CONTROLLERS)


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
