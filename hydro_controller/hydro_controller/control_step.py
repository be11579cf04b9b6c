"""
One control step of every torque law and of each joint's inner torque loop, written once.

`control_step` is the whole controller of one control period for N joints: the law's torque
demands (`laws` designs them), then each joint's inner load-pressure loop
(`torque_loop.TorqueLoop` designs it) to valve volts, with the laws' anti-windup. It is
compiled (numba) and takes arrays only: the design (`ControlDesign`, built once), the state
(`ControlState`, advanced in place) and this step's measurements, references and estimates.
`laws.ControlLaw` (so `hydro sim` and the controller node) and the compiled sweep's kernel
(`batch`) all run this one function, so they agree bit for bit.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from hydro_observer.observer_step import linear_observer_step
from hydro_plant import crane
from hydro_plant import dynamics as dyn
from hydro_plant.mechanics import KEEL
from hydro_plant.mechanics import bias_torques as nominal_bias

LAWS = ("nec", "exact_linearization", "exact_linearization_integral", "adrc", "arc", "pd")
NEC, EL, ELI, ADRC, ARC, PD = range(len(LAWS))
LAW_CODE = {name: i for i, name in enumerate(LAWS)}
# the columns of one joint's inner torque loop (`TorqueLoop.columns`)
TORQUE_LOOP_COLUMNS = ("displacement", "k_h", "k_q", "k_qp", "leak", "pressure_bandwidth",
                       "torque_limit", "volt_limit", "filter_gain", "torque_margin",
                       "pressure_span", "authority", "leak_flow", "pressure_integral_bandwidth",
                       "control_period", "rate_feedforward")
# the ARC design per joint (arc.ARCDesign): m0, k_s1, h, eps, gamma_1, gamma_2, lower_1,
# upper_1, lower_2, upper_2, theta0_1, theta0_2, v_s, viscous
ARC_COLUMNS = 14


class ControlDesign(NamedTuple):
    """
    Everything fixed of one law for N joints; SI units.

    `gains` (N, 7): NEC's and ADRC's K_x (2), K_w1, K_w2 (3) of eq. 44 and NEC's K_i on
    int(q_d - q) (`nec.NECGains`; 0: NEC as the paper has it, no integral); `loops` (N, 15) of
    TORQUE_LOOP_COLUMNS; `arc` (N, 14) of ARC_COLUMNS; `eso_*` ADRC's LESO in current-estimator
    form (Phi, Gamma (N, 3, 3), M (N, 3, 1), C (N, 1, 3), B (N, 3)); `nominal_*` the nominal
    mechanics and drive constants (`mechanics.packed`, `dynamics.constants`).
    """

    law: int
    kind: int
    nominal_mech: np.ndarray
    nominal_cs: tuple
    loops: np.ndarray
    gains: np.ndarray
    m0: np.ndarray
    omega_c: float
    k_p: float
    k_v: float
    k_i: float
    control_period: float
    arc: np.ndarray
    eso_phi: np.ndarray
    eso_gamma: np.ndarray
    eso_m: np.ndarray
    eso_c: np.ndarray
    eso_b: np.ndarray


class ControlState(NamedTuple):
    """
    What one law and its torque loops carry from step to step (each array (N, ...)).

    `loops` (N, 3): the demand filter's two stages [N*m] (NaN before the first demand) and the
    load-pressure integral [Pa*s]; `blocked` the direction of the last step's saturation;
    `integral` int(e) [rad*s]; `theta` ARC's theta_hat (N, 2); `eso` ADRC's LESO state
    [q, q_dot, n] (N, 3); `applied` the last step's limited torque demand [N*m]; `started`
    1 once each LESO has been started.
    """

    loops: np.ndarray
    blocked: np.ndarray
    integral: np.ndarray
    theta: np.ndarray
    eso: np.ndarray
    applied: np.ndarray
    started: np.ndarray

    @classmethod
    def initial(cls, design: ControlDesign) -> "ControlState":
        """Return the state before the first step."""
        n = design.m0.shape[0]
        loops = np.zeros((n, 3))
        loops[:, :2] = np.nan
        theta = design.arc[:, 10:12].copy() if design.law == ARC else np.zeros((n, 2))
        return cls(loops=loops, blocked=np.zeros(n), integral=np.zeros(n), theta=theta,
                   eso=np.zeros((n, 3)), applied=np.zeros(n), started=np.zeros(n))

    def copy(self) -> "ControlState":
        """Return a copy that shares no array with this state (to hand over on a redesign)."""
        return ControlState(*(a.copy() for a in self))


@njit(cache=True)
def nominal_torques(kind: int, mech: np.ndarray, cs, q: np.ndarray, w: np.ndarray, heel: float,
                    accel: np.ndarray) -> np.ndarray:
    """Return computed torque's M(q) accel + h(q, q_dot, heel) + F(q_dot), nominal [N*m]."""
    n = q.shape[0]
    if kind == KEEL:
        c = cs[0]
        tau = np.empty(1)
        tau[0] = (c.inertia * accel[0] + nominal_bias(kind, mech, cs, q, w, heel)[0]
                  + dyn.friction_torque(w[0], c))
        return tau
    friction = np.empty(n)
    for j in range(n):
        friction[j] = dyn.friction_torque(w[j], cs[j])
    return crane.mass_matrix(q, mech) @ accel + crane.bias_torques(q, w, mech, heel) + friction


@njit(cache=True)
def torque_cap(c: np.ndarray, torque: float, speed: float) -> float:
    """
    Return the largest |torque| [N*m] the valve gives a demand of this sign at a speed [rad/s].

    Holding or braking: the loop's torque limit; driving: what the flow leaves of the span
    (`torque_loop`). `c`: the loop's TORQUE_LOOP_COLUMNS.
    """
    if torque * speed <= 0.0:
        return c[6]
    flow = c[0] * abs(speed) + c[12]
    return c[9] * c[0] * max(c[10] - c[11] * flow * flow, 0.0)


@njit(cache=True)
def demand_filter(state: np.ndarray, gain: float, torque_demand: float) -> float:
    """
    Return the demand [N*m] through F(s) = (1 + 2 s / w_f) / (1 + s / w_f)^2 (`torque_loop`).

    Two first-order stages state[0], state[1] with the per-step `gain` (1: no filter), output
    2 x1 - x2; started at the first demand (the stages NaN before it).
    """
    if not math.isfinite(state[0]):
        state[0] = torque_demand
        state[1] = torque_demand
    else:
        state[0] += gain * (torque_demand - state[0])
        state[1] += gain * (state[0] - state[1])
    return 2.0 * state[0] - state[1]


@njit(cache=True)
def torque_loop_step(c: np.ndarray, state: np.ndarray, torque_demand: float, speed: float,
                     load_pressure: float) -> tuple:
    """
    One joint's inner loop (`torque_loop`): a torque demand [N*m] to valve volts [V].

    `c` the loop's TORQUE_LOOP_COLUMNS, `state` its (x1, x2, int(p_L,des - p_L)) advanced in
    place. Returns (volts, the demand after the filter and the limit [N*m], cut: the torque or
    the voltage limit acted).
    """
    before = 2.0 * state[0] - state[1]           # the filtered demand a period ago (NaN at first)
    demand = demand_filter(state, c[8], torque_demand)
    cap = torque_cap(c, demand, speed)
    tau = min(max(demand, -cap), cap)
    cut = tau != demand
    p_des = tau / c[0]
    q_des = (c[0] * speed + c[4] * load_pressure
             + c[5] / c[1] * (p_des - load_pressure + c[13] * state[2]))
    if c[15] > 0.0 and not cut and math.isfinite(before):   # p_L,des_dot / k_h (the lag's)
        q_des += c[15] * (demand - before) / (c[14] * c[0] * c[1])
    sign = 1.0 if q_des >= 0.0 else -1.0
    gain = max(c[2] - c[3] * sign * load_pressure, 0.1 * c[2])   # never invert through zero
    volts = q_des / gain
    if abs(volts) > c[7]:
        volts, cut = sign * c[7], True
    if not cut and c[13] > 0.0:
        state[2] += (p_des - load_pressure) * c[14]
    return volts, tau, cut


@njit(cache=True)
def saturation_direction(requested: float, volts: float, tau: float, cut: bool,
                         volt_limit: float) -> float:
    """
    Return the sign in which a command was cut (+1, -1), or 0 if it was not.

    A torque limit cuts in the direction of the requested excess (`requested`: the law's demand
    before the filter); a valve limit in the direction of the voltage.
    """
    if not cut:
        return 0.0
    if tau != requested:
        return math.copysign(1.0, requested - tau)
    return math.copysign(1.0, volts) if abs(volts) >= volt_limit else 0.0


@njit(cache=True)
def eso_step(phi: np.ndarray, gamma: np.ndarray, m: np.ndarray, c: np.ndarray, b: np.ndarray,
             x: np.ndarray, started: bool, angle: float, applied: float) -> None:
    """
    One period of a joint's LESO (`adrc.LinearESO`), x = [q, q_dot, n] advanced in place.

    Predicted with last step's commanded torque u_{k-1} [N*m] held, corrected with q_k [rad];
    the first step starts from [q_0, 0, 0].
    """
    if not started:
        x[0], x[1], x[2] = angle, 0.0, 0.0
        return
    y = np.empty(1)
    y[0] = angle
    linear_observer_step(phi, gamma, m, c, x, b * applied, y)


@njit(cache=True)
def clamped_integral(integral: np.ndarray, blocked: np.ndarray, errors: np.ndarray,
                     dt: float) -> None:
    """
    Integrate each joint's error e_k [rad] over dt (forward rectangle), into `integral`.

    Clamping anti-windup (`integral_action`): not in the direction the last step's saturation
    `blocked` (+1, -1, 0) pushed into.
    """
    for j in range(errors.shape[0]):
        if blocked[j] * errors[j] <= 0.0:
            integral[j] += errors[j] * dt


@njit(cache=True)
def arc_torques(arc: np.ndarray, omega_c: float, theta: np.ndarray, blocked: np.ndarray,
                q: np.ndarray, w: np.ndarray, reference: np.ndarray, gravity: np.ndarray,
                known: np.ndarray, dt: float, tau: np.ndarray) -> None:
    """
    Yao's ARC, desired-compensation form (`arc`): torque demands [N*m] into `tau`.

    `gravity` g_j(q_d, heel), `known` the rest of h_k at the reference [N*m]; theta_hat (N, 2)
    adapts with projection for the next step, not while saturated in its direction.
    """
    for j in range(q.shape[0]):
        a = arc[j]
        w_d = reference[j, 1]
        e_dot = w_d - w[j]
        sv = e_dot + omega_c * (reference[j, 0] - q[j])
        phi1, phi2 = gravity[j], math.tanh(w_d / a[12])
        tau[j] = (a[0] * (reference[j, 2] + omega_c * e_dot)
                  + (phi1 * theta[j, 0] + phi2 * theta[j, 1])
                  + known[j] + a[13] * w_d
                  + a[1] * sv + a[2] * math.tanh(sv / a[3]))
        if blocked[j] * sv <= 0.0:
            theta[j, 0] = min(max(theta[j, 0] + dt * a[4] * phi1 * sv, a[6]), a[7])
            theta[j, 1] = min(max(theta[j, 1] + dt * a[5] * phi2 * sv, a[8]), a[9])


@njit(cache=True)
def law_torques(d: ControlDesign, s: ControlState, q: np.ndarray, w: np.ndarray, heel: float,
                reference: np.ndarray, estimate: np.ndarray, tau: np.ndarray) -> None:
    """
    Write the law's torque demand per joint [N*m] into `tau`; its own state advances a period.

    `reference` (N, 3) of [q_d, q_dot_d, q_ddot_d]; `estimate` (N, 3) of [q_hat, omega_hat,
    n_hat] (NEC: its observer's; ADRC writes its LESO's there).
    """
    n = q.shape[0]
    law = d.law
    if law == ADRC:
        for j in range(n):
            eso_step(d.eso_phi[j], d.eso_gamma[j], d.eso_m[j], d.eso_c[j], d.eso_b[j], s.eso[j],
                     s.started[j] != 0.0, q[j], s.applied[j])
            s.started[j] = 1.0
            estimate[j, 0], estimate[j, 1], estimate[j, 2] = s.eso[j, 0], s.eso[j, 1], s.eso[j, 2]
    if law == NEC or law == ADRC:    # eq. 44 (eq. 51) per joint, NEC's integral if K_i != 0
        if law == NEC and d.gains[0, 6] != 0.0:
            clamped_integral(s.integral, s.blocked, reference[:, 0] - q, d.control_period)
        for j in range(n):
            g = d.gains[j]
            tau[j] = (-(g[0] * estimate[j, 0] + g[1] * estimate[j, 1]) - g[2] * estimate[j, 2]
                      - (g[3] * reference[j, 0] + g[4] * reference[j, 1]
                         + g[5] * reference[j, 2]) - g[6] * s.integral[j])
    elif law == EL or law == ELI:    # computed torque (eq. 6-9), with integral action (ELI)
        e = reference[:, 0] - q
        accel = np.empty(n)
        for j in range(n):
            accel[j] = reference[j, 2] + d.k_v * (reference[j, 1] - w[j]) + d.k_p * e[j]
        if law == ELI:
            clamped_integral(s.integral, s.blocked, e, d.control_period)
            for j in range(n):
                accel[j] += d.k_i * s.integral[j]
        tau[:] = nominal_torques(d.kind, d.nominal_mech, d.nominal_cs, q, w, heel, accel)
    elif law == ARC:
        q_d, w_d = reference[:, 0].copy(), reference[:, 1].copy()
        gravity = nominal_bias(d.kind, d.nominal_mech, d.nominal_cs, q_d, np.zeros(n), heel)
        known = nominal_bias(d.kind, d.nominal_mech, d.nominal_cs, q_d, w_d, heel) - gravity
        arc_torques(d.arc, d.omega_c, s.theta, s.blocked, q, w, reference, gravity, known,
                    d.control_period, tau)
    else:                            # pd: M0_j (w_c^2 e + 2 w_c e_dot) + the nominal gravity
        gravity = nominal_bias(d.kind, d.nominal_mech, d.nominal_cs, q, np.zeros(n), heel)
        w_c = d.omega_c
        for j in range(n):
            tau[j] = ((d.m0[j] * w_c * w_c * (reference[j, 0] - q[j])
                       + 2.0 * d.m0[j] * w_c * (reference[j, 1] - w[j]))
                      + gravity[j])


@njit(cache=True)
def control_step(d: ControlDesign, s: ControlState, q: np.ndarray, w: np.ndarray,
                 torque: np.ndarray, heel: float, reference: np.ndarray, estimate: np.ndarray,
                 tau: np.ndarray, volts: np.ndarray, applied: np.ndarray,
                 saturated: np.ndarray) -> None:
    """
    One control period of a law for N joints: valve volts [V] into `volts`.

    Measured q [rad], q_dot [rad/s], motor torque D_m (p_A - p_B) [N*m] per joint (p_L =
    torque / D_m), the IMU's heel [rad]; `tau` gets the law's demands, `applied` the demands
    after filter and limit [N*m], `saturated` 1 where a limit acted.
    """
    law_torques(d, s, q, w, heel, reference, estimate, tau)
    for j in range(q.shape[0]):
        c = d.loops[j]
        v, t, cut = torque_loop_step(c, s.loops[j], tau[j], w[j], torque[j] / c[0])
        volts[j], applied[j], saturated[j] = v, t, 1.0 if cut else 0.0
        s.blocked[j] = saturation_direction(tau[j], v, t, cut, c[7])
        s.applied[j] = t
