"""The offline closed loop compiled: many scenarios at once, for the robustness sweep.

`closed_loop.run` is the reference: readable, one Python call per control step, and what
the ROS nodes compute bit for bit. Here the same loop (truth plant, seeded sensors, the
NEC extended observer, the NEC law, exact linearisation or PD, the inner torque loop)
runs as one numba kernel per scenario, with every design (observer and controller gains,
valve coefficients) taken from the very objects `closed_loop.run` builds. The kernel
releases the GIL, so scenarios run in parallel threads, one per core.

Why not NumPy broadcasting across scenarios: a control step is a few hundred scalar
operations; as NumPy calls on arrays of scenarios each costs ~1 us of dispatch, more than
the whole step costs compiled. The batch is vectorised the other way round: one compiled
loop per scenario, all of them in flight together.

Only the figures are kept (sums and extremes, not the per-step log), so a sweep's memory
does not grow with its length. Agreement with `closed_loop.run` is tested to 1e-9
relative in the figures.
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

from hydro_observer.factory import make_observers
from hydro_plant import dynamics as dyn
from hydro_plant.plant import HydrostaticPlant
from hydro_plant.scenario import Scenario

from .laws import ControlLaw
from .trajectory import joint_references

LAWS = ("nec", "exact_linearization", "pd")
_LAW_CODE = {name: i for i, name in enumerate(LAWS)}
# the figures the kernel returns, in this order
FIGURES = ("rms_error_rad", "max_error_rad", "rms_position_error_m", "max_position_error_m",
           "rms_disturbance_error_Nm", "valve_saturation_fraction", "max_pressure_Pa", "min_angle_rad",
           "max_angle_rad")


@njit(cache=True)
def _quantise(value: float, step: float) -> float:
    return np.round(value / step) * step if step > 0.0 else value


@njit(cache=True, nogil=True)
def _closed_loop(x0, c, heel, impacts, substeps, dt, reference, noise, noise_std, resolution, law,
                 obs_phi, obs_gamma, obs_m, obs_c, obs_b, measure_speed, k_x, k_w1, k_w2,
                 tl, nominal_h, k_p, k_v, m0, bulb_arm):
    """One scenario's run; returns the FIGURES. `tl` = torque loop (displacement, k_h, k_q,
    k_qp, leak, pressure_bandwidth, torque_limit, volt_limit); `nominal_h` = (inertia,
    gravity_moment, coulomb+, coulomb-, static, stribeck_w, smooth_w, viscous, hydro_c)."""
    steps = reference.shape[0]
    x = x0.copy()
    z = np.zeros(3)
    dx = np.empty(6)
    last_torque = 0.0
    initialised = False
    sum_e2 = 0.0
    max_e = 0.0
    sum_p2 = 0.0
    max_p = 0.0
    sum_n2 = 0.0
    saturated_steps = 0
    max_pressure = -np.inf
    min_q = np.inf
    max_q = -np.inf
    ny = obs_c.shape[0]
    y = np.empty(ny)
    for k in range(steps):
        t = k * dt
        # --- sensors: Gaussian noise, then quantisation (hydro_plant.sensors.SensorModel)
        q_m = _quantise(x[0] + noise_std[0] * noise[k, 0], resolution[0])
        w_m = _quantise(x[1] + noise_std[1] * noise[k, 1], resolution[1])
        pa_m = _quantise(x[2] + noise_std[2] * noise[k, 2], resolution[2])
        pb_m = _quantise(x[3] + noise_std[3] * noise[k, 3], resolution[3])
        torque_m = tl[0] * (pa_m - pb_m)
        p_l = pa_m - pb_m
        q_d, w_d, a_d = reference[k, 0], reference[k, 1], reference[k, 2]
        # --- the NEC extended observer (hydro_observer.nec_observer, current-estimator form)
        if law == 0:
            if not initialised:
                z[0], z[1], z[2] = q_m, w_m, 0.0
                initialised = True
            else:
                v = 0.5 * (last_torque + torque_m)
                z = obs_phi @ z + obs_gamma @ (obs_b * v)
                y[0] = q_m
                if measure_speed:
                    y[1] = w_m
                z = z + obs_m @ (y - obs_c @ z)
            last_torque = torque_m
            tau = -(k_x[0] * z[0] + k_x[1] * z[1]) - k_w1 * z[2] - (k_w2[0] * q_d + k_w2[1] * w_d + k_w2[2] * a_d)
        elif law == 1:
            # eq. 9 with the nominal M and h (hydro_controller.baselines)
            hl = dyn.heel_angle(t, heel)
            sgn = math.tanh(w_m / nominal_h[6])
            coulomb = 0.5 * (nominal_h[2] + nominal_h[3]) + 0.5 * (nominal_h[2] - nominal_h[3]) * sgn
            r = w_m / nominal_h[5]
            friction = (coulomb + (nominal_h[4] - coulomb) * math.exp(-r * r)) * sgn + nominal_h[7] * w_m
            h = nominal_h[1] * math.sin(q_m - hl) + friction + nominal_h[8] * w_m * abs(w_m)
            tau = nominal_h[0] * (a_d + k_v * (w_d - w_m) + k_p * (q_d - q_m)) + h
        else:
            tau = m0 * k_p * (q_d - q_m) + m0 * k_v * (w_d - w_m)
        # --- inner torque loop (hydro_controller.torque_loop)
        tau_lim = min(max(tau, -tl[6]), tl[6])
        p_des = tau_lim / tl[0]
        q_des = tl[0] * w_m + tl[4] * p_l + tl[5] / tl[1] * (p_des - p_l)
        sign = 1.0 if q_des >= 0.0 else -1.0
        gain = max(tl[2] - tl[3] * sign * p_l, 0.1 * tl[2])
        volts = q_des / gain
        if abs(volts) > tl[7]:
            volts = sign * tl[7]
        # --- figures at this step (true state, as closed_loop.run logs it)
        e = q_d - x[0]
        sum_e2 += e * e
        max_e = max(max_e, abs(e))
        p_err = 2.0 * bulb_arm * abs(math.sin(0.5 * e))
        sum_p2 += p_err * p_err
        max_p = max(max_p, p_err)
        if law == 0:
            dyn.rhs(x, 0.0, t, c, heel, impacts, dx)
            n_true = c.disp * (x[2] - x[3]) - m0 * dx[1]
            sum_n2 += (z[2] - n_true) ** 2
        if abs(volts) >= tl[7]:
            saturated_steps += 1
        max_pressure = max(max_pressure, x[2], x[3])
        min_q = min(min_q, x[0])
        max_q = max(max_q, x[0])
        # --- the truth plant over one period
        x = dyn.advance(x, volts, t, dt, substeps, c, heel, impacts)
    out = np.empty(9)
    out[0] = math.sqrt(sum_e2 / steps)
    out[1] = max_e
    out[2] = math.sqrt(sum_p2 / steps)
    out[3] = max_p
    out[4] = math.sqrt(sum_n2 / steps) if law == 0 else np.nan
    out[5] = saturated_steps / steps
    out[6] = max_pressure
    out[7] = min_q
    out[8] = max_q
    return out


@dataclass
class Prepared:
    """Everything a kernel call needs, built from the Python objects closed_loop.run uses."""

    args: tuple


def prepare(scenario: Scenario, controller: str, reference: np.ndarray | None = None) -> Prepared:
    """The kernel's arguments for one scenario and law (reference: the sampled trajectory,
    shared by scenarios that differ only in their truth)."""
    if controller not in LAWS:
        raise ValueError(f"the compiled loop runs {', '.join(LAWS)}, not {controller!r}")
    check_one_joint(scenario)
    plant = HydrostaticPlant.for_scenario(scenario)
    steps = scenario.steps
    if reference is None:
        reference = sampled_reference(scenario)
    sensors = plant.sensors[0]
    noise, noise_std, resolution = sensors.draw_noise(steps), sensors.noise_std, sensors.resolution
    law = ControlLaw(controller, scenario)
    obs = make_observers("nec", scenario)[0]
    core = obs.core
    if controller == "nec":
        gains = law.gains[0]
        k_x, k_w1, k_w2 = gains.K_x[0], float(gains.K_w1[0, 0]), gains.K_w2[0]
    else:
        k_x, k_w1, k_w2 = np.zeros(2), 0.0, np.zeros(3)
    t = law.torque_loops[0]
    tl = np.array([t.displacement, t.k_h, t.k_q, t.k_qp, t.leak, t.pressure_bandwidth, t.torque_limit, t.volt_limit])
    p = scenario.nominal.drives[0]
    nominal_h = np.array([p.inertia, p.gravity_moment, p.coulomb_friction_positive, p.coulomb_friction_negative,
                          p.static_friction, p.stribeck_velocity, p.friction_smoothing_velocity, p.viscous_friction,
                          p.hydro_damping])
    w = law.omega_c
    return Prepared((plant.state.copy(), plant.constants[0], plant.heel, plant.impacts, plant.substeps,
                     scenario.control_period, np.ascontiguousarray(reference), noise, noise_std, resolution,
                     _LAW_CODE[controller], np.ascontiguousarray(core.Phi), np.ascontiguousarray(core.Gamma),
                     np.ascontiguousarray(core.M), np.ascontiguousarray(core.C),
                     obs.B[:, 0].copy(), bool(obs.config.measure_speed), np.ascontiguousarray(k_x), k_w1,
                     np.ascontiguousarray(k_w2), tl, nominal_h, w * w, 2 * w, p.inertia, p.bulb_arm))


def check_one_joint(scenario: Scenario) -> None:
    """The compiled loop is the one-joint keel's; refuse a system of several joints in one line."""
    if scenario.axes != 1:
        raise ValueError(f"the compiled loop runs one joint; {scenario.name!r} has {scenario.axes} "
                         f"({', '.join(scenario.joint_names)}): use the python engine")


def sampled_reference(scenario: Scenario) -> np.ndarray:
    """(steps, 3) of [q_d, q_dot_d, q_ddot_d] of the one joint at every control step."""
    ref = joint_references(scenario)[0]
    return np.array([ref.sample(k * scenario.control_period) for k in range(scenario.steps)])


def figures(prepared: Prepared) -> dict:
    out = _closed_loop(*prepared.args)
    return {name: (None if math.isnan(v) else float(v)) for name, v in zip(FIGURES, out)}


def warm_up(scenario: Scenario, controller: str) -> None:
    """Compile the kernel (or load numba's cache) on ten steps, outside any timing."""
    figures(prepare(dataclasses.replace(scenario, duration=10 * scenario.control_period), controller))


def run_many(scenarios: list[Scenario], controller: str, threads: int | None = None,
             progress: Callable[[int, int], None] | None = None) -> list[dict]:
    """The figures of every scenario under one law, computed in parallel threads (the kernel
    releases the GIL); scenarios sharing a trajectory share its samples."""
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
            done[0] += 1
            if progress is not None:
                progress(done[0], len(scenarios))
    return results  # type: ignore[return-value]
