"""
The control laws, for N joints: torque demands per joint, then each joint's inner torque loop.

Every torque law is tuned by one rule, the position loop's poles at omega_c
(``controller_bandwidth``): (s + omega_c)^2 for the laws without integral action,
(s + omega_c)^3 for those with it. Each has the same sensors: q, q_dot, the motor torque
(p_A - p_B) and the heel as the IMU gives it.

- ``nec``: decentralised NEC (eq. 44-51): each axis its own law with M0_j (the keel's J;
  for the crane the mean diagonal of the nominal M(q) along the move, eq. 22-24) and its
  own observer's n_hat; gravity, friction, heel and coupling are all in n_j. With
  ``controller.nec_integral_bandwidth`` omega_i > 0 integral action on q_d - q as well
  (`nec`), poles (s + omega_c)^2 (s + omega_i) and the same anti-windup as computed torque's;
  0: eq. 51 as the paper has it.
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
import math

import numpy as np

from hydro_observer.estimate import Estimate
from hydro_plant import bilinear
from hydro_plant import dynamics as dyn
from hydro_plant.compiled import bound
from hydro_plant.scenario import Scenario

from .adrc import LinearESO
from .arc import ARCDesign, max_gravity_torques
from .baselines import BLSQuadraticFeedback
from .control_step import (ARC_COLUMNS, LAW_CODE, ControlDesign, ControlState, control_step,
                           law_torques)
from .integral_action import integral_gains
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

    Everything in n (no known bias: n_hat converges from 0, Fig. 3), eq. 51 without integral
    action and a proportional load-pressure loop; hydro's defaults add all three
    (docs/laws.md). A `tuning:` entry for nec loses the keys this sets.
    """
    paper = {"pressure_integral_bandwidth": 0.0, "nec_integral_bandwidth": 0.0}
    tuning = {**scenario.tuning}
    if "nec" in tuning:
        tuning["nec"] = {k: v for k, v in tuning["nec"].items() if k not in paper}
    return dataclasses.replace(
        scenario, observer={**scenario.observer, "known_bias": False},
        controller={**scenario.controller, **paper}, tuning=tuning)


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

    `step(...)` runs one control period on arrays (`control_step.control_step`, the one
    implementation every engine and the controller node run); `commands(readings, estimates,
    references, heel)` is the same on readings. The design is built once (`design`), the
    state (`state`) carries the filter, integrators, LESO and theta_hat from step to step.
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
                                        control_period=scenario.control_period,
                                        rate_feedforward=float(c["torque_rate_feedforward"]))
                             for d in self.drives]
        self.control_period = scenario.control_period
        self.needs_observer = name == "nec"
        self.bls = (BLSQuadraticFeedback(bilinear.analytic(self.drives[0]), self.drives[0])
                    if name == "bls_quadratic" else None)
        self.design: ControlDesign | None = None if self.bls else _design(self, c, scenario)
        self.state: ControlState | None = (None if self.design is None
                                           else ControlState.initial(self.design))
        n = scenario.axes
        self._tau, self._volts = np.empty(n), np.empty(n)
        self._applied, self._saturated = np.empty(n), np.empty(n)
        self._estimate = np.zeros((n, 3))
        self.internal_estimates: list | None = None   # ADRC's LESO's, for the log
        if self.design is not None:                   # the step, typed once (compiled.bound)
            self._control_step = bound(control_step, self.design, self.state, self._tau,
                                       self._tau, self._tau, 0.0, self._estimate,
                                       self._estimate, self._tau, self._volts, self._applied,
                                       self._saturated)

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
        tau = np.empty(len(angles))
        est = self._estimate if estimates is None else _estimate_array(estimates)
        assert self.design is not None and self.state is not None   # not bls_quadratic's
        law_torques(self.design, self.state, np.asarray(angles, dtype=float),
                    np.asarray(speeds, dtype=float), float(heel),
                    np.asarray(references, dtype=float), est, tau)
        return tau

    def step(self, angles: np.ndarray, speeds: np.ndarray, torques: np.ndarray, heel: float,
             references: np.ndarray, estimates: np.ndarray | None) -> np.ndarray:
        """
        One control period on arrays: valve volts [V] per joint.

        Measured q [rad], q_dot [rad/s], motor torque [N*m] (N,), the IMU's heel [rad],
        references (N, 3), the observer's estimates (N, 3) of [q_hat, omega_hat, n_hat] (None
        for a law without one). `last_demands`, `last_saturated` hold this step's torque
        demands after the limit [N*m] and where a limit acted.
        """
        if self.bls is not None:
            limit = self.drives[0].input_voltage_limit
            volts = self.bls.volts(float(angles[0]), float(speeds[0]),
                                   float(torques[0]) / self.drives[0].displacement,
                                   float(references[0][0]))
            self._volts[0], self._applied[0] = volts, math.nan
            self._saturated[0] = float(abs(volts) >= limit)
            return self._volts
        contiguous = np.ascontiguousarray
        est = self._estimate if estimates is None else contiguous(estimates, dtype=float)
        self._control_step(self.design, self.state, contiguous(angles, dtype=float),
                           contiguous(speeds, dtype=float), contiguous(torques, dtype=float),
                           float(heel), contiguous(references, dtype=float), est, self._tau,
                           self._volts, self._applied, self._saturated)
        if self.name == "adrc":
            self.internal_estimates = [Estimate(*row) for row in est.tolist()]
        return self._volts

    @property
    def last_demands(self) -> np.ndarray:
        """Return the last step's torque demands after the filter and the limit [N*m]."""
        return self._applied

    @property
    def last_saturated(self) -> np.ndarray:
        """Return 1 per joint whose last command a limit cut, else 0."""
        return self._saturated

    def commands(self, readings, estimates, references: np.ndarray,
                 heel: float = 0.0) -> list[TorqueCommand]:
        """One step of the law: a `TorqueCommand` (valve volts, torque demand) per joint."""
        angles = np.array([m.angle for m in readings])
        speeds = np.array([m.speed for m in readings])
        torques = np.array([m.motor_torque for m in readings])
        volts = self.step(angles, speeds, torques, heel, np.asarray(references, dtype=float),
                          None if estimates is None else _estimate_array(estimates))
        return [TorqueCommand(volts=float(v), torque_demand=float(t), saturated=bool(s))
                for v, t, s in zip(volts, self._applied, self._saturated)]

    def get_state(self) -> dict[str, np.ndarray]:
        """Return the law's state and its torque loops', to hand over on a redesign."""
        if self.state is None:
            return {"torque_loops": np.array([t.get_state() for t in self.torque_loops])}
        s = self.state
        return {"torque_loops": s.loops.copy(),
                **{key: getattr(s, field).copy() for key, field in self._state_keys()}}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """
        Continue from `get_state()` of the same law (a redesign keeps what was learnt).

        An entry the old design did not have (NEC's integral, switched on) starts at 0.
        """
        if self.state is None:
            return
        self.state.loops[:] = np.asarray(state["torque_loops"], dtype=float)
        for key, field in self._state_keys():
            if key in state:
                getattr(self.state, field)[:] = np.asarray(state[key], dtype=float)

    def _state_keys(self) -> tuple:
        """Return the entries of this law's state and their ControlState fields."""
        if self.name == "nec" and self.design is not None and self.design.gains[0, 6] != 0.0:
            return _INTEGRAL_KEYS
        return _STATE_KEYS[self.name]


# the entries of each law's state in `get_state`, and the ControlState field each is; NEC with
# its integral (K_i != 0) carries the integral laws' entries
_INTEGRAL_KEYS = (("integral", "integral"), ("blocked", "blocked"))
_STATE_KEYS = {
    "nec": (), "exact_linearization": (), "pd": (),
    "exact_linearization_integral": _INTEGRAL_KEYS,
    "adrc": (("eso", "eso"), ("initialised", "started"), ("applied", "applied")),
    "arc": (("theta", "theta"), ("blocked", "blocked")),
}


def _estimate_array(estimates) -> np.ndarray:
    """Return estimates (`Estimate` per joint) as the (N, 3) array the step takes."""
    return np.array([[e.angle, e.speed, e.disturbance] for e in estimates], dtype=float)


def _design(law: ControlLaw, c: dict, scenario: Scenario) -> ControlDesign:
    """Return the `ControlDesign` of a torque law: its gains and the torque loops' columns."""
    name, n, w = law.name, scenario.axes, law.omega_c
    gains = np.zeros((n, 7))
    eso = [np.zeros((n, 3, 3)), np.zeros((n, 3, 3)), np.zeros((n, 3, 1)), np.zeros((n, 1, 3)),
           np.zeros((n, 3))]
    if name in ("nec", "adrc"):
        for j, m in enumerate(law.m0):
            g = NECGains(NECDesign(nominal_inertia=float(m), controller_bandwidth=w,
                                   integral_bandwidth=float(c["nec_integral_bandwidth"])
                                   if name == "nec" else 0.0))
            gains[j] = [g.K_x[0, 0], g.K_x[0, 1], g.K_w1[0, 0], *g.K_w2[0], g.K_i]
    if name == "adrc":
        esos = [LinearESO(float(m), float(c["adrc_observer_bandwidth"]), law.control_period)
                for m in law.m0]
        eso = [np.array([e.core.Phi for e in esos]), np.array([e.core.Gamma for e in esos]),
               np.array([e.core.M for e in esos]), np.array([e.core.C for e in esos]),
               np.array([e.B for e in esos])]
    k_p, k_v, k_i = w * w, 2 * w, 0.0
    if name == "exact_linearization_integral":
        k_p, k_v, k_i = integral_gains(w)
    arc = np.zeros((n, ARC_COLUMNS))
    if name == "arc":
        arc = ARCDesign.for_scenario(scenario, w, max_gravity_torques(
            law.mechanics, law.system.joints, scenario.heel[0])).columns()
    nominal = scenario.nominal
    return ControlDesign(
        law=LAW_CODE[name], kind=nominal.mechanics.kind,
        nominal_mech=np.ascontiguousarray(nominal.mechanics.packed(), dtype=float),
        nominal_cs=tuple(dyn.constants(d) for d in nominal.drives),
        loops=np.array([t.columns for t in law.torque_loops]), gains=gains,
        m0=np.asarray(law.m0, dtype=float), omega_c=float(w), k_p=float(k_p), k_v=float(k_v),
        k_i=float(k_i), control_period=float(law.control_period), arc=arc,
        eso_phi=np.ascontiguousarray(eso[0]), eso_gamma=np.ascontiguousarray(eso[1]),
        eso_m=np.ascontiguousarray(eso[2]), eso_c=np.ascontiguousarray(eso[3]),
        eso_b=np.ascontiguousarray(eso[4]))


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
