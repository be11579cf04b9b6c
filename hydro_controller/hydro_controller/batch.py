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
from typing import Any, Callable

import numpy as np
from numba import njit

from hydro_observer.factory import make_observers, takes_known_bias
from hydro_observer.observer_step import nec_observer_step
from hydro_plant import crane
from hydro_plant.mechanics import KEEL
from hydro_plant.plant import HydrostaticPlant, advance, measure_joints, system_rhs
from hydro_plant.scenario import Scenario

from .control_step import ADRC, LAWS, NEC, control_step, nominal_bias
from .laws import ControlLaw, check_law
from .pressure_limits import FIGURES as PRESSURE_LIMITS, LOAD_LIMIT_SHARE
from .trajectory import joint_references
from .valve_figures import limit_cycle, window_steps

# the figures the kernel returns per joint, in this order
AXIS_FIGURES = ("rms_error_rad", "max_error_rad", "rms_disturbance_error_Nm",
                "valve_saturation_fraction",
                "max_pressure_Pa", "min_angle_rad", "max_angle_rad", "valve_chatter_V",
                *PRESSURE_LIMITS)


@njit(cache=True)
def _end_point(kind: int, mech: np.ndarray, bulb_arm: float, q: np.ndarray) -> np.ndarray:
    """Eq. 59's point: the keel's bulb (x = l sin q, z = -l cos q) or the crane's jib tip [m]."""
    if kind == KEEL:
        out = np.zeros(3)
        out[0] = bulb_arm * math.sin(q[0])
        out[2] = -bulb_arm * math.cos(q[0])
        return out
    return crane.end_point(q, mech)


@njit(cache=True, nogil=True)
def _closed_loop(x0, kind, mech, cs, zeros, heel, impacts, sea, heel_measured, substeps, dt,
                 reference, noise, noise_std, resolution, design, state, obs_phi, obs_gamma,
                 obs_m, obs_c, obs_b, measure_speed, known_bias, m0, bulb_arm, tail_steps):
    """
    One scenario's run over N joints: the truth plant, NEC's observers and the law's step.

    The observers are `observer_step.nec_observer_step` per joint, the law and its torque
    loops `control_step.control_step` (`design`, `state`: a `ControlDesign` and its
    `ControlState`): the steps `closed_loop.run` and the nodes run. Returns (axes (N, 11) of
    AXIS_FIGURES, end point (8,): rms and max |error|, rms x y z, max |x| |y| |z| [m], tail
    (N, tail_steps): the tracking error of the last steps [rad], for the limit-cycle detector).
    `known_bias`: NEC's observers take the nominal h as known; `heel_measured` (steps,) the
    heel the IMU gives at each step [rad] (`HydrostaticPlant.measured_heel_series`), what the
    laws read.
    """
    steps, n = reference.shape[0], reference.shape[1]
    x = x0.copy()
    z = np.zeros((n, 3))
    held = np.zeros((n, 2))
    dx = np.empty(x.size)
    u0 = np.zeros(n)
    known = np.zeros(n)            # NEC with known_bias: the nominal h at the measurements [N*m]
    estimate = np.zeros((n, 3))    # the observers' (or ADRC's LESO's) q_hat, omega_hat, n_hat
    observer = design.law == NEC
    observed = observer or design.law == ADRC
    q_m, w_m, torque_m = np.empty(n), np.empty(n), np.empty(n)
    sensed = np.empty((n, 8))
    tau, volts, applied, saturated = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    q_true = np.empty(n)
    # sum e^2, max |e|, sum dn^2, saturated steps, max p, min q, max q, sum (u_k - u_k-1)^2,
    # steps (PRESSURE_LIMITS): |p_L| at the torque ceiling, a chamber at or above the
    # relief pressure, at or below the tank pressure
    sums = np.zeros((n, 11))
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
        # --- the plant's sensors (plant.measure_joints, with this step's pre-drawn noise)
        measure_joints(x, zeros, cs, noise_std, resolution, noise[k], sensed)
        q_m[:], w_m[:], torque_m[:] = sensed[:, 0], sensed[:, 1], sensed[:, 7]
        hl = heel_measured[k]           # the IMU's heel (the truth plant's own is in `heel`)
        # --- NEC's extended observers, one per joint
        if observer:
            if known_bias:
                known[:] = nominal_bias(kind, design.nominal_mech, design.nominal_cs, q_m, w_m,
                                        hl)
            for j in range(n):
                nec_observer_step(obs_phi[j], obs_gamma[j], obs_m[j], obs_c[j], obs_b[j], z[j],
                                  held[j], k > 0, q_m[j], w_m[j], torque_m[j], known[j],
                                  measure_speed)
                estimate[j, 0], estimate[j, 1] = z[j, 0], z[j, 1]
                estimate[j, 2] = z[j, 2] + held[j, 1]
        # --- the law and each joint's inner torque loop
        control_step(design, state, q_m, w_m, torque_m, hl, reference[k], estimate, tau, volts,
                     applied, saturated)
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
                sums[j, 2] += (estimate[j, 2] - n_true) ** 2
            if abs(volts[j]) >= design.loops[j, 7]:
                sums[j, 3] += 1.0
            sums[j, 4] = max(sums[j, 4], x[b + 2], x[b + 3])
            if abs(x[b + 2] - x[b + 3]) >= LOAD_LIMIT_SHARE * (cs[j].p_supply - cs[j].p_tank):
                sums[j, 8] += 1.0
            if max(x[b + 2], x[b + 3]) >= cs[j].p_relief:
                sums[j, 9] += 1.0
            if min(x[b + 2], x[b + 3]) <= cs[j].p_tank:
                sums[j, 10] += 1.0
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
    axes = np.empty((n, 11))
    for j in range(n):
        for f in range(8, 11):
            axes[j, f] = sums[j, f] / steps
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
    steps = scenario.steps
    if reference is None:
        reference = sampled_reference(scenario)
    noise = np.stack([s.draw_noise(steps) for s in plant.sensors], axis=1)
    noise_std = np.array([s.noise_std for s in plant.sensors])
    resolution = np.array([s.resolution for s in plant.sensors])
    law = ControlLaw(controller, scenario)
    observers = make_observers("nec", scenario)
    nec: list[Any] = list(observers)              # NEC observers: their core, b and config
    cores = [o.core for o in nec]
    bulb_arm = scenario.truth.drives[0].bulb_arm
    return Prepared(args=(plant.state.copy(), plant.kind, plant.mech, plant.constants, plant.zeros,
                          plant.heel, plant.impacts, plant.sea,
                          plant.measured_heel_series(steps), plant.substeps,
                          scenario.control_period,
                          np.ascontiguousarray(reference),
                          np.ascontiguousarray(noise), noise_std, resolution,
                          law.design, law.state,
                          np.array([c.Phi for c in cores]), np.array([c.Gamma for c in cores]),
                          np.array([c.M for c in cores]), np.array([c.C for c in cores]),
                          np.array([o.b for o in nec]),
                          bool(nec[0].config.measure_speed),
                          controller == "nec" and takes_known_bias("nec", scenario),
                          np.asarray(law.m0, dtype=float), bulb_arm,
                          window_steps(scenario.control_period, steps)),
                    joints=scenario.joint_names, control_period=scenario.control_period)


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
    out: dict[str, Any] = {"rms_position_error_m": float(point[0]),
                           "max_position_error_m": float(point[1])}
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
