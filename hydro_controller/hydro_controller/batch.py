"""
The offline closed loop compiled: many scenarios at once, for the robustness sweep.

`closed_loop.run` is the reference: readable, one Python call per control step, and what
the ROS nodes compute bit for bit. Here the same loop for N joints (the truth plant's
compiled `plant.advance`, seeded sensors, one NEC extended observer per joint, the NEC
law, exact linearisation with the full nominal M(q) and h, or PD, each joint's inner
torque loop) runs as one numba kernel per scenario, with every design (observer and
controller gains, valve coefficients) taken from the very objects `closed_loop.run`
builds. The kernel releases the GIL, so scenarios run in parallel threads, one per core.

Why not NumPy broadcasting across scenarios: a control step is a few hundred scalar
operations; as NumPy calls on arrays of scenarios each costs ~1 us of dispatch, more than
the whole step costs compiled. The batch is vectorised the other way round: one compiled
loop per scenario, all of them in flight together.

Only the figures are kept (sums and extremes, not the per-step log), so a sweep's memory
does not grow with its length. Agreement with `closed_loop.run` is tested to 1e-9
relative in the figures, for the keel and the crane.
"""
from __future__ import annotations

import dataclasses
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numba import njit

from hydro_observer.factory import make_observers, takes_known_bias
from hydro_plant import crane
from hydro_plant import dynamics as dyn
from hydro_plant.mechanics import KEEL
from hydro_plant.plant import HydrostaticPlant, advance, system_rhs
from hydro_plant.scenario import Scenario

from .laws import ControlLaw, check_law
from .trajectory import joint_references
from .valve_figures import limit_cycle, window_steps

LAWS = ("nec", "exact_linearization", "exact_linearization_integral", "adrc", "arc", "pd")
_LAW_CODE = {name: i for i, name in enumerate(LAWS)}
NEC, EL, ELI, ADRC, ARC, PD = range(len(LAWS))
# the ARC design per joint as the kernel's columns (arc.ARCDesign; lower/upper/theta0 per
# parameter): m0, k_s1, h, eps, gamma_1, gamma_2, lower_1, upper_1, lower_2, upper_2,
# theta0_1, theta0_2, v_s, viscous
# the figures the kernel returns per joint, in this order
AXIS_FIGURES = ("rms_error_rad", "max_error_rad", "rms_disturbance_error_Nm",
                "valve_saturation_fraction",
                "max_pressure_Pa", "min_angle_rad", "max_angle_rad", "valve_chatter_V")


@njit(cache=True)
def _quantise(value: float, step: float) -> float:
    return np.round(value / step) * step if step > 0.0 else value


@njit(cache=True)
def _end_point(kind: int, mech: np.ndarray, bulb_arm: float, q: np.ndarray) -> np.ndarray:
    """Eq. 59's point: the keel's bulb (x = l sin q, z = -l cos q) or the crane's jib tip [m]."""
    if kind == KEEL:
        out = np.zeros(3)
        out[0] = bulb_arm * math.sin(q[0])
        out[2] = -bulb_arm * math.cos(q[0])
        return out
    return crane.end_point(q, mech)


@njit(cache=True)
def _nominal_bias(kind: int, mech: np.ndarray, cs, q: np.ndarray, w: np.ndarray,
                  heel: float) -> np.ndarray:
    """Return the nominal h(q, q_dot, heel) without friction, as `mechanics.bias_torques` [N*m]."""
    if kind == KEEL:
        c = cs[0]
        out = np.empty(1)
        out[0] = c.gravity_moment * math.sin(q[0] - heel) + c.hydro_c * w[0] * abs(w[0])
        return out
    return crane.bias_torques(q, w, mech, heel)


@njit(cache=True)
def _nominal_torques(kind: int, mech: np.ndarray, cs, q: np.ndarray, w: np.ndarray, heel: float,
                     accel: np.ndarray) -> np.ndarray:
    """
    Return exact linearisation's M(q) accel + h(q, q_dot, heel) + F(q_dot) [N*m].

    On the nominal model, with the same arithmetic as `laws.ControlLaw.torques`.
    """
    n = q.shape[0]
    if kind == KEEL:
        c = cs[0]
        tau = np.empty(1)
        tau[0] = (c.inertia * accel[0]
                  + (c.gravity_moment * math.sin(q[0] - heel) + c.hydro_c * w[0] * abs(w[0]))
                  + dyn.friction_torque(w[0], c))
        return tau
    friction = np.empty(n)
    for j in range(n):
        friction[j] = dyn.friction_torque(w[j], cs[j])
    return crane.mass_matrix(q, mech) @ accel + crane.bias_torques(q, w, mech, heel) + friction


@njit(cache=True, nogil=True)
def _closed_loop(x0, kind, mech, cs, zeros, heel, impacts, sea, heel_measured, substeps, dt,
                 reference, noise,
                 noise_std,
                 resolution, disp, law, obs_phi, obs_gamma, obs_m, obs_c, obs_b, measure_speed,
                 k_x, k_w1, k_w2,
                 tl, nominal_mech, nominal_cs, k_p, k_v, k_i, omega_c, m0, bulb_arm, arc,
                 known_bias, tail_steps):
    """
    One scenario's run over N joints.

    Returns (axes (N, 8) of AXIS_FIGURES, end point (8,): rms and max |error|, rms x y z, max |x|
    |y| |z| [m], tail (N, tail_steps): the tracking error of the last steps [rad], for the
    limit-cycle detector). `tl` (N, 14) = torque loops (displacement, k_h, k_q, k_qp, leak,
    pressure_bandwidth, torque_limit, volt_limit, filter_gain, torque_margin, pressure_span,
    authority, leak_flow, pressure_integral_bandwidth); `arc` (N, 14) the ARC design
    (`_arc_columns`); `known_bias`: NEC's observers take the nominal h as known;
    `heel_measured` (steps,) the heel the IMU gives at each step [rad]
    (`HydrostaticPlant.measured_heel_series`), what the laws read.
    """
    steps, n = reference.shape[0], reference.shape[1]
    x = x0.copy()
    z = np.zeros((n, 3))
    dx = np.empty(x.size)
    u0 = np.zeros(n)
    last_torque = np.zeros(n)
    applied = np.zeros(n)          # ADRC: last step's torque demand after the limit [N*m]
    integral = np.zeros(n)         # exact_linearization_integral: int(e) [rad*s]
    blocked = np.zeros(n)          # direction of last step's saturation (anti-windup)
    p_int = np.zeros(n)            # each torque loop's int(p_L,des - p_L) dt [Pa*s]
    known = np.zeros(n)            # NEC with known_bias: the nominal h at the measurements [N*m]
    n_hat = np.zeros(n)            # the observers' n_hat [N*m]
    theta = arc[:, 10:12].copy() if law == ARC else np.zeros((n, 2))
    zero_speed = np.zeros(n)
    observed = law == NEC or law == ADRC
    initialised = False
    q_m, w_m, torque_m, p_l = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    tau, volts, q_true, tau_f = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    tau_f2 = np.empty(n)
    ny = obs_c.shape[1]
    y = np.empty(ny)
    # sum e^2, max |e|, sum dn^2, saturated steps, max p, min q, max q, sum (u_k - u_k-1)^2
    sums = np.zeros((n, 8))
    last_volts = np.zeros(n)
    tail = np.empty((n, tail_steps))
    tail_start = steps - tail_steps
    sums[:, 4] = -np.inf
    sums[:, 5] = np.inf
    sums[:, 6] = -np.inf
    # sum |d|^2, max |d|, sum dx^2, dy^2, dz^2, max |dx|, |dy|, |dz|
    point = np.zeros(8)
    for k in range(steps):
        t = k * dt
        # --- sensors: Gaussian noise, then quantisation (hydro_plant.sensors.SensorModel); the
        # readings take p_L = torque / D_m (hydro_plant.system.DriveSystem.readings)
        for j in range(n):
            b = 6 * j
            q_m[j] = _quantise(x[b] + noise_std[j, 0] * noise[k, j, 0], resolution[j, 0])
            w_m[j] = _quantise(x[b + 1] + noise_std[j, 1] * noise[k, j, 1], resolution[j, 1])
            pa_m = _quantise(x[b + 2] + noise_std[j, 2] * noise[k, j, 2], resolution[j, 2])
            pb_m = _quantise(x[b + 3] + noise_std[j, 3] * noise[k, j, 3], resolution[j, 3])
            torque_m[j] = cs[j].disp * (pa_m - pb_m)
            p_l[j] = torque_m[j] / disp[j]
        hl = heel_measured[k]           # the IMU's heel (the truth plant's own is in `heel`)
        # --- NEC's extended observers (hydro_observer.nec_observer, current-estimator form) or
        # ADRC's LESO (adrc.LinearESO: the commanded torque held, y = q)
        if observed:
            if known_bias:
                # NEC's known input: the nominal h(q, q_dot, heel) at the measurements
                known[:] = _nominal_bias(kind, nominal_mech, nominal_cs, q_m, w_m, hl)
            for j in range(n):
                if not initialised:
                    z[j, 0], z[j, 1], z[j, 2] = q_m[j], w_m[j] if law == NEC else 0.0, 0.0
                else:
                    v = (0.5 * (last_torque[j] + torque_m[j] - known[j]) if law == NEC
                         else applied[j])
                    z[j] = obs_phi[j] @ z[j] + obs_gamma[j] @ (obs_b[j] * v)
                    y[0] = q_m[j]
                    if measure_speed:
                        y[1] = w_m[j]
                    z[j] = z[j] + obs_m[j] @ (y - obs_c[j] @ z[j])
                last_torque[j] = torque_m[j] - known[j]
                n_hat[j] = z[j, 2] + known[j]
                tau[j] = (-(k_x[j, 0] * z[j, 0] + k_x[j, 1] * z[j, 1]) - k_w1[j] * n_hat[j]
                          - (k_w2[j, 0] * reference[k, j, 0] + k_w2[j, 1] * reference[k, j, 1]
                             + k_w2[j, 2] * reference[k, j, 2]))
            initialised = True
        elif law == EL or law == ELI:
            accel = np.empty(n)
            for j in range(n):
                e, e_dot = reference[k, j, 0] - q_m[j], reference[k, j, 1] - w_m[j]
                accel[j] = reference[k, j, 2] + k_v * e_dot + k_p * e
                if law == ELI:
                    if blocked[j] * e <= 0.0:
                        integral[j] += e * dt
                    accel[j] += k_i * integral[j]
            tau[:] = _nominal_torques(kind, nominal_mech, nominal_cs, q_m, w_m, hl, accel)
        elif law == ARC:
            # arc.AdaptiveRobust.torques, desired-compensation form
            q_d, w_d = reference[k, :, 0].copy(), reference[k, :, 1].copy()
            gravity = _nominal_bias(kind, nominal_mech, nominal_cs, q_d, zero_speed, hl)
            known_ref = _nominal_bias(kind, nominal_mech, nominal_cs, q_d, w_d, hl) - gravity
            for j in range(n):
                a = arc[j]
                e_dot = w_d[j] - w_m[j]
                sv = e_dot + omega_c * (q_d[j] - q_m[j])
                phi1, phi2 = gravity[j], math.tanh(w_d[j] / a[12])
                tau[j] = (a[0] * (reference[k, j, 2] + omega_c * e_dot)
                          + (phi1 * theta[j, 0] + phi2 * theta[j, 1])
                          + known_ref[j] + a[13] * w_d[j]
                          + a[1] * sv + a[2] * math.tanh(sv / a[3]))
                if blocked[j] * sv <= 0.0:
                    theta[j, 0] = min(max(theta[j, 0] + dt * a[4] * phi1 * sv, a[6]), a[7])
                    theta[j, 1] = min(max(theta[j, 1] + dt * a[5] * phi2 * sv, a[8]), a[9])
        else:
            # baselines.pd_torque with M0_j (w_c^2, 2 w_c) and the nominal gravity, as laws
            gravity = _nominal_bias(kind, nominal_mech, nominal_cs, q_m, zero_speed, hl)
            for j in range(n):
                tau[j] = ((m0[j] * omega_c * omega_c * (reference[k, j, 0] - q_m[j])
                           + 2.0 * m0[j] * omega_c * (reference[k, j, 1] - w_m[j]))
                          + gravity[j])
        # --- each joint's inner torque loop (hydro_controller.torque_loop), its ramp-invariant
        # demand filter F(s) = (1 + 2 s / w_f) / (1 + s / w_f)^2 first
        for j in range(n):
            c = tl[j]
            if k == 0 or not math.isfinite(tau_f[j]):
                tau_f[j] = tau[j]
                tau_f2[j] = tau[j]
            else:
                tau_f[j] += c[8] * (tau[j] - tau_f[j])
                tau_f2[j] += c[8] * (tau_f[j] - tau_f2[j])
            demand = 2.0 * tau_f[j] - tau_f2[j]
            cap = c[6]                      # torque_cap: holding or braking
            if demand * w_m[j] > 0.0:       # driving: what the flow leaves of the span
                flow = c[0] * abs(w_m[j]) + c[12]
                cap = c[9] * c[0] * max(c[10] - c[11] * flow * flow, 0.0)
            tau_lim = min(max(demand, -cap), cap)
            p_des = tau_lim / c[0]
            q_des = (c[0] * w_m[j] + c[4] * p_l[j]
                     + c[5] / c[1] * (p_des - p_l[j] + c[13] * p_int[j]))
            sign = 1.0 if q_des >= 0.0 else -1.0
            gain = max(c[2] - c[3] * sign * p_l[j], 0.1 * c[2])
            volts[j] = q_des / gain
            cut = tau_lim != demand
            if abs(volts[j]) > c[7]:
                volts[j], cut = sign * c[7], True
            if not cut and c[13] > 0.0:
                p_int[j] += (p_des - p_l[j]) * dt
            # integral_action.saturation_direction (tau[j]: the law's demand, before the filter)
            if not cut:
                blocked[j] = 0.0
            elif tau_lim != tau[j]:
                blocked[j] = math.copysign(1.0, tau[j] - tau_lim)
            else:
                blocked[j] = math.copysign(1.0, volts[j]) if abs(volts[j]) >= c[7] else 0.0
            applied[j] = tau_lim
        # --- figures at this step (true state, as closed_loop.run logs it)
        if observed:
            system_rhs(x, u0, t, kind, mech, cs, zeros, heel, impacts, sea, dx)
        for j in range(n):
            b = 6 * j
            q_true[j] = x[b]
            e = reference[k, j, 0] - x[b]
            sums[j, 0] += e * e
            sums[j, 1] = max(sums[j, 1], abs(e))
            if observed:
                n_true = cs[j].disp * (x[b + 2] - x[b + 3]) - m0[j] * dx[b + 1]
                sums[j, 2] += (n_hat[j] - n_true) ** 2
            if abs(volts[j]) >= tl[j, 7]:
                sums[j, 3] += 1.0
            sums[j, 4] = max(sums[j, 4], x[b + 2], x[b + 3])
            sums[j, 5] = min(sums[j, 5], x[b])
            sums[j, 6] = max(sums[j, 6], x[b])
            if k > 0:
                sums[j, 7] += (volts[j] - last_volts[j]) ** 2
            last_volts[j] = volts[j]
            if k >= tail_start:
                tail[j, k - tail_start] = e
        d = _end_point(kind, mech, bulb_arm,
                       reference[k, :, 0].copy()) - _end_point(kind, mech, bulb_arm, q_true)
        norm2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        point[0] += norm2
        point[1] = max(point[1], math.sqrt(norm2))
        for i in range(3):
            point[2 + i] += d[i] * d[i]
            point[5 + i] = max(point[5 + i], abs(d[i]))
        # --- the truth plant over one period
        x = advance(x, volts, t, dt, substeps, kind, mech, cs, zeros, heel, impacts, sea)
    axes = np.empty((n, 8))
    for j in range(n):
        axes[j, 7] = math.sqrt(sums[j, 7] / (steps - 1)) if steps > 1 else np.nan
        axes[j, 0] = math.sqrt(sums[j, 0] / steps)
        axes[j, 1] = sums[j, 1]
        axes[j, 2] = math.sqrt(sums[j, 2] / steps) if observed else np.nan
        axes[j, 3] = sums[j, 3] / steps
        axes[j, 4] = sums[j, 4]
        axes[j, 5] = sums[j, 5]
        axes[j, 6] = sums[j, 6]
    out = np.empty(8)
    out[0] = math.sqrt(point[0] / steps)
    out[1] = point[1]
    for i in range(3):
        out[2 + i] = math.sqrt(point[2 + i] / steps)
        out[5 + i] = point[5 + i]
    return axes, out, tail


@dataclass
class Prepared:
    """Everything a kernel call needs, built from the Python objects closed_loop.run uses."""

    args: tuple
    joints: list[str]
    control_period: float = 1e-3       # s


def sampled_reference(scenario: Scenario) -> np.ndarray:
    """Return (steps, joints, 3) of [q_d, q_dot_d, q_ddot_d] of each joint at each control step."""
    refs = joint_references(scenario)
    return np.array([[r.sample(k * scenario.control_period) for r in refs]
                     for k in range(scenario.steps)])


def prepare(scenario: Scenario, controller: str, reference: np.ndarray | None = None) -> Prepared:
    """
    Return the kernel's arguments for one scenario and law.

    The reference is the sampled trajectories, shared by scenarios that differ only in their
    truth.
    """
    if controller not in LAWS:
        raise ValueError(f"the compiled loop runs {', '.join(LAWS)}, not {controller!r}")
    check_law(controller, scenario)
    scenario = scenario.for_law(controller)            # the bandwidths `hydro design` chose
    plant = HydrostaticPlant.for_scenario(scenario)
    steps, n = scenario.steps, scenario.axes
    if reference is None:
        reference = sampled_reference(scenario)
    noise = np.stack([s.draw_noise(steps) for s in plant.sensors], axis=1)
    noise_std = np.array([s.noise_std for s in plant.sensors])
    resolution = np.array([s.resolution for s in plant.sensors])
    law = ControlLaw(controller, scenario)
    observers = make_observers("nec", scenario)
    cores = [o.core for o in observers]
    obs_b = np.array([o.B[:, 0] for o in observers])
    measure_speed = bool(observers[0].config.measure_speed)
    if controller == "adrc":
        cores, obs_b, measure_speed = [e.core for e in law.strategy.esos], np.array(
            [e.B for e in law.strategy.esos]), False
    if controller in ("nec", "adrc"):
        k_x = np.array([g.K_x[0] for g in law.strategy.gains])
        k_w1 = np.array([float(g.K_w1[0, 0]) for g in law.strategy.gains])
        k_w2 = np.array([g.K_w2[0] for g in law.strategy.gains])
    else:
        k_x, k_w1, k_w2 = np.zeros((n, 2)), np.zeros(n), np.zeros((n, 3))
    tl = np.array([[t.displacement, t.k_h, t.k_q, t.k_qp, t.leak, t.pressure_bandwidth,
                    t.torque_limit,
                    t.volt_limit, t.filter_gain, t.torque_margin, t.pressure_span, t.authority,
                    t.leak_flow, t.pressure_integral_bandwidth] for t in law.torque_loops])
    nominal = scenario.nominal
    w = law.omega_c
    k_p, k_v, k_i = (w * w, 2 * w, 0.0)
    if controller == "exact_linearization_integral":
        k_p, k_v, k_i = law.strategy.k_p, law.strategy.k_v, law.strategy.k_i
    bulb_arm = scenario.truth.drives[0].bulb_arm
    return Prepared(args=(plant.state.copy(), plant.kind, plant.mech, plant.constants, plant.zeros,
                          plant.heel, plant.impacts, plant.sea,
                          plant.measured_heel_series(steps), plant.substeps,
                          scenario.control_period,
                          np.ascontiguousarray(reference),
                          np.ascontiguousarray(noise), noise_std, resolution,
                          np.array([d.displacement for d in nominal.drives]),
                          _LAW_CODE[controller],
                          np.array([c.Phi for c in cores]), np.array([c.Gamma for c in cores]),
                          np.array([c.M for c in cores]), np.array([c.C for c in cores]),
                          obs_b, measure_speed,
                          np.ascontiguousarray(k_x), k_w1, np.ascontiguousarray(k_w2), tl,
                          np.ascontiguousarray(nominal.mechanics.packed(), dtype=float),
                          tuple(dyn.constants(d) for d in nominal.drives), k_p, k_v, k_i, w,
                          law.m0, bulb_arm, _arc_columns(law, n),
                          controller == "nec" and takes_known_bias("nec", scenario),
                          window_steps(scenario.control_period, steps)),
                    joints=scenario.joint_names, control_period=scenario.control_period)


def _arc_columns(law: ControlLaw, joints: int) -> np.ndarray:
    """Return the ARC design as the kernel's (joints, 14) columns; zeros for another law."""
    if law.name != "arc":
        return np.zeros((joints, 14))
    d = law.strategy.arc.design
    return np.column_stack([d.m0, d.k_s1, d.robust_level, d.robust_width, d.gamma[:, 0],
                            d.gamma[:, 1], d.lower[:, 0], d.upper[:, 0], d.lower[:, 1],
                            d.upper[:, 1], d.theta0[:, 0], d.theta0[:, 1], d.smoothing_speed,
                            d.viscous])


def rms_figure(scenario: Scenario) -> str:
    """Return the key of `figures` that sums up a run's tracking: the end point's for an arm."""
    return "rms_position_error_m" if scenario.axes > 1 else "rms_error_rad"


def figures(prepared: Prepared) -> dict:
    """
    Return the kernel's figures in the shape of `closed_loop.metrics`.

    There is no observer settle time.
    """
    axes, point, tail = _closed_loop(*prepared.args)
    value = lambda v: None if math.isnan(v) else float(v)   # noqa: E731
    per_axis = {}
    for name, row, error in zip(prepared.joints, axes, tail):
        amplitude, frequency = limit_cycle(error, prepared.control_period)
        per_axis[name] = {**{f: value(v) for f, v in zip(AXIS_FIGURES, row)},
                          "limit_cycle_amplitude_rad": amplitude,
                          "limit_cycle_frequency_Hz": frequency}
    out = {"rms_position_error_m": float(point[0]), "max_position_error_m": float(point[1])}
    if len(prepared.joints) == 1:
        out.update(next(iter(per_axis.values())))
    else:
        out.update(rms_position_error_xyz_m=[float(v) for v in point[2:5]],
                   max_position_error_xyz_m=[float(v) for v in point[5:8]])
    out["axes"] = per_axis
    return out


def warm_up(scenario: Scenario, controller: str) -> None:
    """Compile the kernel (or load numba's cache) on ten steps, outside any timing."""
    figures(prepare(dataclasses.replace(scenario, duration=10 * scenario.control_period),
                    controller))


def run_many(scenarios: list[Scenario], controller: str, threads: int | None = None,
             progress: Callable[[int, int], None] | None = None,
             on_result: Callable[[int, dict], None] | None = None) -> list[dict]:
    """
    Return the figures of every scenario under one law, computed in parallel threads.

    The kernel releases the GIL; scenarios sharing a trajectory share its samples.
    `on_result(i, figures)` is called in this thread for each scenario in order, as soon as
    it and every one before it have finished.
    """
    if not scenarios:
        return []
    first = scenarios[0]
    shared = sampled_reference(first)
    same = lambda s: s.trajectory == first.trajectory and s.steps == first.steps and \
        s.control_period == first.control_period  # noqa: E731
    warm_up(first, controller)                             # compile once, outside the pool
    done = [0]
    results: list[dict | None] = [None] * len(scenarios)

    def one(i: int) -> None:
        s = scenarios[i]
        results[i] = figures(prepare(s, controller, shared if same(s) else None))

    with ThreadPoolExecutor(max_workers=threads or os.cpu_count() or 1) as pool:
        for _ in pool.map(one, range(len(scenarios))):
            if on_result is not None:
                on_result(done[0], results[done[0]])  # type: ignore[arg-type]
            done[0] += 1
            if progress is not None:
                progress(done[0], len(scenarios))
    return results  # type: ignore[return-value]
