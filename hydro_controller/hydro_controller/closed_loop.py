"""Offline closed loop: truth plant, observer, control law and trajectory at the control period.

One step k, at sim time t_k (the order the ROS lockstep reproduces, DESIGN.md §6):
measure y_k; reference r_k; observer update with y_k and the valve command of t_{k-1};
control law -> valve command u_k; the plant integrates [t_k, t_{k+1}] with u_k held.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hydro_observer.estimate import Estimate
from hydro_observer.factory import make_observer, observe
from hydro_observer.nec_observer import TrajectoryObserver
from hydro_plant import bilinear
from hydro_plant.plant import HydrostaticDrive
from hydro_plant.scenario import Scenario
from hydro_plant.sensors import Measurement

from .baselines import BLSQuadraticFeedback, exact_linearization_torque, pd_torque
from .nec import NECDesign, NECGains
from .torque_loop import TorqueCommand, TorqueLoop
from .trajectory import Reference, make_trajectory

CONTROLLERS = ("nec", "exact_linearization", "pd", "bls_quadratic")
LOG_FIELDS = ("time", "angle", "speed", "pressure_a", "pressure_b", "angle_ref", "speed_ref", "accel_ref",
              "angle_hat", "speed_hat", "disturbance_hat", "disturbance_true", "torque_demand", "motor_torque",
              "valve_volts", "saturated", "heel")


def log_row(**fields: float) -> tuple:
    """One row of the per-step log, in LOG_FIELDS order, from named values (every field required)."""
    return tuple(fields[name] for name in LOG_FIELDS)


class ControlLaw:
    """One of `CONTROLLERS`, from the nominal parameters: `command(measurement, estimate, reference, heel)`."""

    def __init__(self, name: str, scenario: Scenario, **overrides) -> None:
        """`overrides` replace entries of the scenario's controller section (controller_bandwidth, ...)."""
        if name not in CONTROLLERS:
            raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {name!r}")
        self.name = name
        p, c = scenario.nominal, {**scenario.controller, **overrides}
        self.omega_c = c["controller_bandwidth"]
        self.torque_loop = TorqueLoop(p, pressure_bandwidth=c["pressure_bandwidth"])
        self.params = p
        self.needs_observer = name == "nec"
        if name == "nec":
            self.gains = NECGains(NECDesign(nominal_inertia=p.inertia, controller_bandwidth=self.omega_c))
        if name == "bls_quadratic":
            self.bls = BLSQuadraticFeedback(bilinear.analytic(p), p)

    def command(self, m: Measurement, est: Estimate | None, ref: Reference, heel: float = 0.0) -> TorqueCommand:
        r = (ref.angle, ref.speed, ref.acceleration)
        w = self.omega_c
        if self.name == "bls_quadratic":
            volts = self.bls.volts(m.angle, m.speed, m.load_pressure, ref.angle)
            return TorqueCommand(volts=volts, torque_demand=float("nan"),
                                 saturated=abs(volts) >= self.params.input_voltage_limit)
        if self.name == "nec":
            tau = self.gains.torque(est.angle, est.speed, est.disturbance, r)
        elif self.name == "exact_linearization":
            tau = exact_linearization_torque(self.params, w * w, 2 * w, m.angle, m.speed, r, heel)
        else:
            m0 = self.params.inertia
            tau = pd_torque(m0 * w * w, 2 * m0 * w, m.angle, m.speed, r)
        return self.torque_loop.command(tau, m.speed, m.load_pressure)


@dataclass
class RunResult:
    scenario: str
    controller: str
    observer: str | None
    log: dict[str, np.ndarray]
    metrics: dict = field(default_factory=dict)


def run(scenario: Scenario, controller: str = "nec", observer: str = "nec", duration: float | None = None) -> RunResult:
    """Simulate one controller on a scenario; returns the per-step log and the metrics."""
    trajectory = make_trajectory(scenario.trajectory)
    plant = HydrostaticDrive.for_scenario(scenario)
    law = ControlLaw(controller, scenario)
    obs = make_observer(observer, scenario) if law.needs_observer else None
    traj_obs = TrajectoryObserver(control_period=scenario.control_period) \
        if law.needs_observer and scenario.controller["reference"] == "observer" else None
    m0 = scenario.nominal.inertia
    steps = int(round((duration or scenario.duration) / scenario.control_period))
    log = np.full((steps, len(LOG_FIELDS)), np.nan)
    volts = 0.0
    for k in range(steps):
        t = plant.time
        m = plant.measure()
        ref = trajectory.sample(t)
        if traj_obs is not None:
            ref = Reference(*traj_obs.update(ref.angle))
        est = observe(obs, m, volts) if obs is not None else None
        heel = plant.heel_angle()
        cmd = law.command(m, est, ref, heel)
        volts = cmd.volts
        x = plant.state
        log[k] = log_row(
            time=t, angle=x[0], speed=x[1], pressure_a=x[2], pressure_b=x[3], angle_ref=ref.angle,
            speed_ref=ref.speed, accel_ref=ref.acceleration, angle_hat=est.angle if est else np.nan,
            speed_hat=est.speed if est else np.nan, disturbance_hat=est.disturbance if est else np.nan,
            disturbance_true=plant.disturbance_torque(m0), torque_demand=cmd.torque_demand,
            motor_torque=scenario.truth.displacement * (x[2] - x[3]), valve_volts=volts,
            saturated=float(cmd.saturated), heel=heel)
        plant.step(volts)
    columns = {name: log[:, i] for i, name in enumerate(LOG_FIELDS)}
    result = RunResult(scenario=scenario.name, controller=controller, observer=observer if obs else None, log=columns)
    result.metrics = metrics(columns, scenario)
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


def metrics(log: dict[str, np.ndarray], scenario: Scenario) -> dict:
    """The figures of `hydro sim --json` (null where a figure does not apply)."""
    e = log["angle_ref"] - log["angle"]
    arm = scenario.nominal.bulb_arm
    # eq. 59 for the bulb: X = l sin q, Z = -l cos q, so P_err = 2 l |sin((q_d - q) / 2)|
    p_err = 2.0 * arm * np.abs(np.sin(0.5 * e))
    has_estimate = not np.all(np.isnan(log["disturbance_hat"]))
    n_err = log["disturbance_hat"] - log["disturbance_true"]
    band = 0.05 * float(np.nanmax(np.abs(log["disturbance_true"])))

    def rms(v):
        """Over the steps that have the value (a realtime run over DDS may skip some)."""
        return float(np.sqrt(np.nanmean(v ** 2)))

    return {
        "rms_error_rad": rms(e), "max_error_rad": float(np.nanmax(np.abs(e))),
        "rms_position_error_m": rms(p_err), "max_position_error_m": float(np.nanmax(p_err)),
        "rms_disturbance_error_Nm": rms(n_err) if has_estimate else None,
        "observer_settle_time_s": settle_time(log["time"], n_err, band) if has_estimate else None,
        "valve_saturation_fraction": float(np.mean(np.abs(log["valve_volts"]) >= scenario.nominal.input_voltage_limit)),
        "max_pressure_Pa": float(max(np.nanmax(log["pressure_a"]), np.nanmax(log["pressure_b"]))),
        "min_angle_rad": float(np.nanmin(log["angle"])), "max_angle_rad": float(np.nanmax(log["angle"])),
    }
