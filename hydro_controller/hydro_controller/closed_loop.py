"""
Offline closed loop for N joints: truth plant, observers, control law and references.

One step k, at sim time t_k (the order the ROS lockstep reproduces, docs/DESIGN.md §6):
measure y_k; references r_k; each axis's observer updates with y_k and the valve command
of t_{k-1}; the control law gives the valve commands u_k; the plant integrates
[t_k, t_{k+1}] with u_k held. The keel is the one-joint case of the same loop as the crane.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from hydro_observer.joint_observers import JointObservers
from hydro_observer.nec_observer import TrajectoryObserver
from hydro_plant.plant import HydrostaticPlant, measurements
from hydro_plant.scenario import Scenario

from .laws import CONTROLLERS, ControlLaw  # noqa: F401  (re-exported: the laws' names)
from .pressure_limits import shares as pressure_limit_shares
from .trajectory import joint_references, references_at
from .valve_figures import limit_cycle, valve_chatter, window_steps

AXIS_FIELDS = ("angle", "speed", "pressure_a", "pressure_b", "angle_ref", "speed_ref", "accel_ref",
               "angle_hat",
               "speed_hat", "disturbance_hat", "disturbance_true", "torque_demand", "motor_torque",
               "valve_volts",
               "saturated")


@dataclass
class RunResult:
    """
    A run's per-step log and figures.

    ``log``: "time", "heel" (the true heel) and "heel_measured" (the IMU's, what the laws read)
    (steps,) [s, rad], every AXIS_FIELDS entry (steps, joints), "end_point" and
    "end_point_ref" (steps, 3) [m].
    """

    scenario: str
    controller: str
    observer: str | None
    joints: list[str]
    log: dict[str, np.ndarray]
    metrics: dict = field(default_factory=dict)

    def joint_log(self, j: int = 0) -> dict[str, np.ndarray]:
        """One joint's columns (steps,): "time", the heels and every AXIS_FIELDS entry."""
        return joint_columns(self.log, j)


def joint_columns(log: dict[str, np.ndarray], j: int = 0) -> dict[str, np.ndarray]:
    """Joint j's columns of a log (steps,): "time", the heels and every AXIS_FIELDS entry."""
    return {"time": log["time"], "heel": log["heel"], "heel_measured": log["heel_measured"],
            **{name: log[name][:, j] for name in AXIS_FIELDS}}


def empty_log(steps: int, joints: int) -> dict[str, np.ndarray]:
    """Return a log of `steps` steps, NaN where nothing is written (a DDS run may miss some)."""
    log: dict[str, np.ndarray] = {name: np.full((steps, joints), np.nan) for name in AXIS_FIELDS}
    log["time"] = np.full(steps, np.nan)
    log["heel"] = np.full(steps, np.nan)
    log["heel_measured"] = np.full(steps, np.nan)
    return log


def finish_log(log: dict[str, np.ndarray], scenario: Scenario) -> dict[str, np.ndarray]:
    """Add the end points of eq. 59 (true system) to a log."""
    mech = scenario.truth.mechanics
    log["end_point"] = mech.end_points(log["angle"])
    log["end_point_ref"] = mech.end_points(log["angle_ref"])
    return log


def run(scenario: Scenario, controller: str = "nec", observer: str = "nec",
        duration: float | None = None,
        on_step: Callable[[float, list, float, np.ndarray], None] | None = None) -> RunResult:
    """
    Simulate one controller on a scenario; returns the per-step log and the metrics.

    `on_step(t, measurements, measured_heel, volts)`, when given, sees each step's sensor
    readings (`sensors.Measurement` per joint), the IMU's heel [rad] and the valve commands [V]:
    what a recording of the run holds, for identification without truth.
    """
    scenario = scenario.for_law(controller)            # the bandwidths `hydro design` chose
    refs = joint_references(scenario)
    law = ControlLaw(controller, scenario)
    observers = JointObservers(observer, scenario) if law.needs_observer else None
    traj_obs = [TrajectoryObserver(control_period=scenario.control_period) for _ in refs] \
        if law.needs_observer and scenario.controller["reference"] == "observer" else None
    n = scenario.axes
    plant = HydrostaticPlant.for_scenario(scenario)
    m0 = scenario.nominal_inertias
    steps = int(round((duration or scenario.duration) / scenario.control_period))
    log = empty_log(steps, n)
    volts = np.zeros(n)
    for k in range(steps):
        t = plant.time
        sensed = plant.sense()
        q, w, torque = sensed[:, 0].copy(), sensed[:, 1].copy(), sensed[:, 7].copy()
        heel = plant.measured_heel()        # the IMU's: what every law and NEC's observer read
        reference = references_at(refs, t)
        if traj_obs is not None:
            reference = np.array([o.update(r[0]) for o, r in zip(traj_obs, reference)])
        estimates = None
        if observers is not None:           # the observer node's step, then the controller's
            observers.step(q, w, torque, heel, volts)
            estimates = observers.estimates
        volts = law.step(q, w, torque, heel, reference, estimates).copy()
        if law.name == "adrc" and law.internal_estimates is not None:
            estimates = np.array([[e.angle, e.speed, e.disturbance]
                                  for e in law.internal_estimates])
        if on_step is not None:
            on_step(t, measurements(sensed), heel, volts)
        x = plant.state.reshape(n, 6)
        log["time"][k] = t
        log["heel"][k] = plant.heel_angle()
        log["heel_measured"][k] = heel
        row = dict(angle=x[:, 0], speed=x[:, 1], pressure_a=x[:, 2], pressure_b=x[:, 3],
                   angle_ref=reference[:, 0],
                   speed_ref=reference[:, 1], accel_ref=reference[:, 2],
                   disturbance_true=plant.disturbance_torques(m0),
                   torque_demand=law.last_demands, motor_torque=plant.motor_torques(),
                   valve_volts=volts, saturated=law.last_saturated)
        if estimates is not None:
            row.update(angle_hat=estimates[:, 0], speed_hat=estimates[:, 1],
                       disturbance_hat=estimates[:, 2])
        for name, value in row.items():
            log[name][k] = value
        plant.step(volts)
    finish_log(log, scenario)
    result = RunResult(scenario=scenario.name, controller=controller,
                       observer=observer if observers is not None else None,
                       joints=scenario.joint_names, log=log)
    result.metrics = metrics(log, scenario)
    return result


def settle_time(t: np.ndarray, error: np.ndarray, band: float, hold: float = 0.5) -> float | None:
    """First time after which |error| <= band for at least `hold` seconds; None if never."""
    inside = np.abs(error) <= band          # a missing estimate (NaN) counts as outside
    dt = t[1] - t[0] if len(t) > 1 else 1.0
    need = max(1, int(round(hold / dt)))
    run_length = 0
    for k, ok in enumerate(inside):
        run_length = run_length + 1 if ok else 0
        if run_length >= need:
            return float(t[k - need + 1])
    return None


def _rms(v) -> float:
    """Over the steps that have the value (a realtime run over DDS may skip some)."""
    return float(np.sqrt(np.nanmean(np.asarray(v, dtype=float) ** 2)))


def axis_metrics(log: dict[str, np.ndarray], j: int, volt_limit: float,
                 control_period: float, supply_pressure: float, relief_pressure: float,
                 tank_pressure: float) -> dict:
    """
    Return the figures of joint j (valve figures and limit cycle: `valve_figures`).

    `supply_pressure`, `relief_pressure`, `tank_pressure` [Pa] (gauge): its truth drive's, for
    the shares of the steps at a pressure limit (`pressure_limits`).
    """
    e = log["angle_ref"][:, j] - log["angle"][:, j]
    amplitude, frequency = limit_cycle(e[-window_steps(control_period, e.size):], control_period)
    n_err = log["disturbance_hat"][:, j] - log["disturbance_true"][:, j]
    has_estimate = not np.all(np.isnan(log["disturbance_hat"][:, j]))
    band = 0.05 * float(np.nanmax(np.abs(log["disturbance_true"][:, j])))
    return {
        "rms_error_rad": _rms(e), "max_error_rad": float(np.nanmax(np.abs(e))),
        "rms_disturbance_error_Nm": _rms(n_err) if has_estimate else None,
        "observer_settle_time_s": settle_time(log["time"], n_err, band) if has_estimate else None,
        "valve_saturation_fraction": float(np.mean(np.abs(log["valve_volts"][:, j])
                                                   >= volt_limit)),
        "valve_chatter_V": valve_chatter(log["valve_volts"][:, j]),
        "limit_cycle_amplitude_rad": amplitude, "limit_cycle_frequency_Hz": frequency,
        "max_pressure_Pa": float(max(np.nanmax(log["pressure_a"][:, j]),
                                     np.nanmax(log["pressure_b"][:, j]))),
        **pressure_limit_shares(log["pressure_a"][:, j], log["pressure_b"][:, j],
                                supply_pressure, relief_pressure, tank_pressure),
        "min_angle_rad": float(np.nanmin(log["angle"][:, j])),
        "max_angle_rad": float(np.nanmax(log["angle"][:, j])),
    }


def metrics(log: dict[str, np.ndarray], scenario: Scenario) -> dict:
    """
    Return the figures of `hydro sim --json`.

    The end point's eq. 59 error (bulb or jib tip) at the top with per-joint figures under "axes";
    for one joint its figures also at the top.
    """
    d = log["end_point_ref"] - log["end_point"]
    p_err = np.linalg.norm(d, axis=1)                              # eq. 59
    truth = scenario.truth.drives
    axes = {j.name: axis_metrics(log, i, j.drive.input_voltage_limit, scenario.control_period,
                                 truth[i].supply_pressure, truth[i].relief_pressure,
                                 truth[i].tank_pressure)
            for i, j in enumerate(scenario.nominal.joints)}
    out: dict[str, Any] = {"rms_position_error_m": _rms(p_err),
                           "max_position_error_m": float(np.nanmax(p_err))}
    if scenario.axes == 1:
        out.update(next(iter(axes.values())))
    else:
        out.update(rms_position_error_xyz_m=[_rms(d[:, i]) for i in range(3)],
                   max_position_error_xyz_m=[float(np.nanmax(np.abs(d[:, i]))) for i in range(3)])
    out["axes"] = axes
    return out
