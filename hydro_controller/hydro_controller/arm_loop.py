"""Offline closed loop for several coupled axes (paper eq. 3, 22-24, 54, 59).

Per step, as in the one-axis loop: measure every joint; references; observers; control
law; every valve held over the period. The laws:

- ``nec``: decentralised. Each axis has its own NEC observer and eq. 51 law with ``M0_j``
  the mean diagonal of the nominal ``M(q)`` along the reference (eq. 22-24); gravity,
  friction and the coupling through ``M(q)`` and ``h`` are left to the observers' ``n_j``.
- ``exact_linearization``: centralised computed torque (eq. 6-9) with the full nominal
  ``M(q)`` and ``h(q, q_dot)`` (nominal payload, nominal friction), measured q and q_dot.
- ``pd``: independent-joint PD, ``M0_j (omega_c^2 e + 2 omega_c e_dot)``, nothing else.

Each torque demand becomes a valve command through its own joint's torque loop.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hydro_observer.factory import make_arm_observers, observe
from hydro_plant import crane
from hydro_plant.arm import CoupledDrive, joint_readings
from hydro_plant.arm_scenario import ArmScenario

from .baselines import nominal_friction
from .closed_loop import settle_time
from .nec import NECDesign, NECGains
from .torque_loop import TorqueLoop
from .trajectory import Limits, Trajectory, make_trajectory

ARM_CONTROLLERS = ("nec", "exact_linearization", "pd")
AXIS_FIELDS = ("angle", "speed", "pressure_a", "pressure_b", "angle_ref", "speed_ref", "accel_ref", "angle_hat",
               "speed_hat", "disturbance_hat", "disturbance_true", "torque_demand", "motor_torque", "valve_volts",
               "saturated")
REFERENCE_MARGIN = math.radians(2.0)     # references stay this far inside each joint's end stops
JOINT_LIMITS = (0.30, 0.30)              # rad/s, rad/s^2 for every joint's reference


class JointReference:
    """A joint's reference in joint angles: the trajectory is built in the drive's hydraulic
    coordinate (theta - zero) against the drive's stops, then shifted back."""

    def __init__(self, spec: dict, zero: float, stop: float) -> None:
        shifted = dict(spec)
        for key in ("start_deg", "end_deg", "offset_deg"):
            if key in shifted:
                shifted[key] = float(shifted[key]) - math.degrees(zero)
        self.zero = zero
        self.trajectory: Trajectory = make_trajectory(shifted, Limits(stop - REFERENCE_MARGIN, *JOINT_LIMITS))

    def sample(self, t: float) -> tuple[float, float, float]:
        r = self.trajectory.sample(t)
        return r.angle + self.zero, r.speed, r.acceleration


def joint_references(scenario: ArmScenario) -> list[JointReference]:
    return [JointReference(scenario.trajectory[j.name], j.zero_angle, j.drive.cant_limit)
            for j in scenario.nominal.joints]


def decentralisation_margin(scenario: ArmScenario, samples: int = 101) -> float:
    """Largest real eigenvalue of M0 M(q)^-1 along the reference, for the nominal and the true arm
    (M0: `ArmScenario.nominal_inertias`).

    With n_hat = F (tau - M0 q_ddot) and M q_ddot = tau - h, the loop the observers close
    through the coupling has the gain F (I - M0 M^-1); small gain needs every eigenvalue of
    M0 M^-1 in (0, 2). Decentralised NEC with diagonal M0 is safe while this stays below 2.
    """
    refs = joint_references(scenario)
    m0 = np.diag(scenario.nominal_inertias)
    worst = 0.0
    for t in np.linspace(0.0, scenario.duration, samples):
        theta = np.array([r.sample(t)[0] for r in refs])
        for arm in (scenario.nominal, scenario.truth):
            m = crane.mass_matrix(theta, arm.geometry.packed())
            worst = max(worst, float(np.max(np.linalg.eigvals(m0 @ np.linalg.inv(m)).real)))
    return worst


class ArmControlLaw:
    """One of `ARM_CONTROLLERS` from the nominal arm (M0: `ArmScenario.nominal_inertias`):
    `commands(readings, estimates, references)`."""

    def __init__(self, name: str, scenario: ArmScenario) -> None:
        if name not in ARM_CONTROLLERS:
            raise ValueError(f"controller for several axes must be one of {', '.join(ARM_CONTROLLERS)}, got {name!r}")
        self.name = name
        self.m0 = scenario.nominal_inertias
        self.omega_c = scenario.controller["controller_bandwidth"]
        self.drives = [j.drive for j in scenario.nominal.joints]
        self.g = scenario.nominal.geometry.packed()
        self.torque_loops = [TorqueLoop(d, pressure_bandwidth=scenario.controller["pressure_bandwidth"])
                             for d in self.drives]
        self.needs_observer = name == "nec"
        if name == "nec":
            self.gains = [NECGains(NECDesign(nominal_inertia=float(m), controller_bandwidth=self.omega_c))
                          for m in self.m0]

    def torques(self, angles: np.ndarray, speeds: np.ndarray, estimates, references: np.ndarray) -> np.ndarray:
        """Torque demand per joint [N*m]; references (axes, 3) of [q_d, q_dot_d, q_ddot_d]."""
        w = self.omega_c
        e, e_dot = references[:, 0] - angles, references[:, 1] - speeds
        if self.name == "nec":
            return np.array([gains.torque(est.angle, est.speed, est.disturbance, tuple(ref))
                             for gains, est, ref in zip(self.gains, estimates, references)])
        if self.name == "exact_linearization":
            accel = references[:, 2] + 2.0 * w * e_dot + w * w * e
            friction = np.array([nominal_friction(d, s) for d, s in zip(self.drives, speeds)])
            return crane.mass_matrix(angles, self.g) @ accel + crane.bias_torques(angles, speeds, self.g) + friction
        return self.m0 * (w * w * e + 2.0 * w * e_dot)

    def commands(self, readings, estimates, references: np.ndarray) -> list:
        """One step of the law: a `TorqueCommand` (valve volts, torque demand) per joint."""
        angles = np.array([m.angle for m in readings])
        speeds = np.array([m.speed for m in readings])
        tau = self.torques(angles, speeds, estimates, references)
        return [loop.command(t, m.speed, m.load_pressure) for loop, t, m in zip(self.torque_loops, tau, readings)]


@dataclass
class ArmRunResult:
    scenario: str
    controller: str
    observer: str | None
    joints: list[str]
    log: dict[str, np.ndarray]          # "time" (steps,), AXIS_FIELDS (steps, axes), "end_point*" (steps, 3)
    metrics: dict = field(default_factory=dict)


def run(scenario: ArmScenario, controller: str = "nec", observer: str = "nec",
        duration: float | None = None) -> ArmRunResult:
    """Simulate one controller on an arm scenario; returns the per-step log and the metrics."""
    refs = joint_references(scenario)
    law = ArmControlLaw(controller, scenario)
    observers = make_arm_observers(observer, scenario) if law.needs_observer else None
    n = scenario.axes
    plant = CoupledDrive(scenario.truth, control_period=scenario.control_period,
                         initial_angles=scenario.start_angles, sensor_noise=scenario.noise,
                         seed=scenario.seed)
    steps = int(round((duration or scenario.duration) / scenario.control_period))
    log = {name: np.full((steps, n), np.nan) for name in AXIS_FIELDS}
    log["time"] = np.zeros(steps)
    volts = np.zeros(n)
    for k in range(steps):
        t = plant.time
        measured = plant.measure()
        ms = joint_readings([m.angle for m in measured], [m.speed for m in measured],
                            [m.motor_torque for m in measured], scenario.nominal)
        reference = np.array([r.sample(t) for r in refs])
        estimates = [observe(o, m, v) for o, m, v in zip(observers, ms, volts)] if observers else None
        commands = law.commands(ms, estimates, reference)
        volts = np.array([c.volts for c in commands])
        x = plant.state.reshape(n, 6)
        log["time"][k] = t
        row = dict(angle=x[:, 0], speed=x[:, 1], pressure_a=x[:, 2], pressure_b=x[:, 3], angle_ref=reference[:, 0],
                   speed_ref=reference[:, 1], accel_ref=reference[:, 2],
                   disturbance_true=plant.disturbance_torques(law.m0), torque_demand=[c.torque_demand for c in commands],
                   motor_torque=plant.motor_torques(), valve_volts=volts, saturated=[c.saturated for c in commands])
        if estimates:
            row.update(angle_hat=[e.angle for e in estimates], speed_hat=[e.speed for e in estimates],
                       disturbance_hat=[e.disturbance for e in estimates])
        for name, value in row.items():
            log[name][k] = value
        plant.step(volts)
    log["end_point"] = crane.end_points(log["angle"], scenario.truth.geometry)
    log["end_point_ref"] = crane.end_points(log["angle_ref"], scenario.truth.geometry)
    result = ArmRunResult(scenario=scenario.name, controller=controller, observer=observer if observers else None,
                          joints=scenario.nominal.joint_names, log=log)
    result.metrics = metrics(log, scenario)
    return result


def metrics(log: dict[str, np.ndarray], scenario: ArmScenario) -> dict:
    """Figures of `hydro sim --json` for several axes: the end point's eq. 59 error at the top,
    per-axis figures under "axes"."""
    def rms(v):
        return float(np.sqrt(np.nanmean(np.asarray(v) ** 2)))

    d = log["end_point_ref"] - log["end_point"]
    p_err = np.linalg.norm(d, axis=1)                              # eq. 59
    axes = {}
    for j, joint in enumerate(scenario.nominal.joints):
        e = log["angle_ref"][:, j] - log["angle"][:, j]
        n_err = log["disturbance_hat"][:, j] - log["disturbance_true"][:, j]
        has_estimate = not np.all(np.isnan(log["disturbance_hat"][:, j]))
        band = 0.05 * float(np.nanmax(np.abs(log["disturbance_true"][:, j])))
        axes[joint.name] = {
            "rms_error_rad": rms(e), "max_error_rad": float(np.nanmax(np.abs(e))),
            "rms_disturbance_error_Nm": rms(n_err) if has_estimate else None,
            "observer_settle_time_s": settle_time(log["time"], n_err, band) if has_estimate else None,
            "valve_saturation_fraction": float(np.mean(np.abs(log["valve_volts"][:, j])
                                                       >= joint.drive.input_voltage_limit)),
            "max_pressure_Pa": float(max(np.nanmax(log["pressure_a"][:, j]), np.nanmax(log["pressure_b"][:, j]))),
            "min_angle_rad": float(np.nanmin(log["angle"][:, j])), "max_angle_rad": float(np.nanmax(log["angle"][:, j])),
        }
    return {
        "rms_position_error_m": rms(p_err), "max_position_error_m": float(np.nanmax(p_err)),
        "rms_position_error_xyz_m": [rms(d[:, i]) for i in range(3)],
        "max_position_error_xyz_m": [float(np.nanmax(np.abs(d[:, i]))) for i in range(3)],
        "axes": axes,
    }
