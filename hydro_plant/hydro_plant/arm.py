"""Several coupled hydrostatic axes: the paper's N-joint form ``M(q) q_ddot + h(q, q_dot) = tau``.

Each joint has its own valve-controlled hydrostatic rotary drive, the single-axis model of
`dynamics` (chambers, entrained air, orifice valve, relief and make-up valves, spool,
friction, end stops), with the joint's hydraulic angle ``theta - zero_angle``; the
mechanics couple them through the crane's mass matrix and bias torques (`crane`).

An arm parameter file (``arms/crane_knuckle_boom.yaml``) gives the crane geometry and,
per joint, a drive parameter set with changes, each value with unit and source:

```yaml
geometry: {boom_mass: {value: 1200.0, unit: kg, source: ...}, ...}
joints:
  boom: {drive: keel_vo70, zero_deg: 30.0, changes: {displacement: {value: 0.012, unit: m^3/rad, source: ...}}}
```

The drive sets' own mechanical entries (keel mass, centre of gravity, inertia, gravity)
do not act in an arm: the crane's mechanics replace them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml
from numba import njit
from scipy.optimize import fsolve

from . import dynamics as dyn
from . import parameters
from .crane import GEOMETRY_RANGES, GEOMETRY_UNITS, JOINTS, CraneGeometry, bias_torques, mass_matrix
from .parameters import ParameterError, PlantParameters
from .sensors import Measurement, SensorModel

ARMS_DIR = Path(__file__).resolve().parent / "arms"
NO_HEEL = np.array([0.0, 0.0, 8.0])
NO_IMPACTS = np.zeros((0, 4))


@dataclass(frozen=True)
class JointReading:
    """What an arm's observers and controllers read of one joint: the measured angle [rad],
    speed [rad/s] and motor torque D_m (p_A - p_B) [N*m], with the load pressure taken as
    torque / D_m [Pa], so that one JointState (effort = torque) carries everything per joint."""

    angle: float
    speed: float
    motor_torque: float
    load_pressure: float

    @property
    def finite(self) -> bool:
        return all(map(math.isfinite, (self.angle, self.speed, self.motor_torque, self.load_pressure)))


def joint_readings(angles: Sequence[float], speeds: Sequence[float], torques: Sequence[float],
                   arm: "ArmParameters") -> list[JointReading]:
    return [JointReading(float(q), float(w), float(t), float(t) / j.drive.displacement)
            for q, w, t, j in zip(angles, speeds, torques, arm.joints)]


@dataclass(frozen=True)
class JointDrive:
    name: str
    drive: PlantParameters          # the joint's hydrostatic drive
    zero_angle: float               # joint angle at the drive's hydraulic zero [rad]

    @property
    def lower(self) -> float:
        """Joint angle of the lower end stop [rad]."""
        return self.zero_angle - self.drive.cant_limit

    @property
    def upper(self) -> float:
        return self.zero_angle + self.drive.cant_limit


@dataclass(frozen=True)
class ArmParameters:
    name: str
    geometry: CraneGeometry
    joints: tuple[JointDrive, ...]

    @property
    def axes(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    def scaled(self, payload_factor: float = 1.0, friction_factor: float = 1.0, stribeck: bool = True
               ) -> "ArmParameters":
        """The truth arm of a mismatch scenario: payload mass and every joint's friction scaled."""
        joints = tuple(replace(j, drive=parameters.scaled(j.drive, friction_factor=friction_factor,
                                                          stribeck=stribeck)) for j in self.joints)
        return replace(self, geometry=self.geometry.with_payload(payload_factor), joints=joints)


def available() -> list[str]:
    """Names of the shipped arm parameter sets."""
    return sorted(p.stem for p in ARMS_DIR.glob("*.yaml"))


def _geometry_value(key: str, entry: Any) -> float:
    where = f"'geometry.{key}'"
    return parameters.check_number(where, parameters.entry_value(where, entry, GEOMETRY_UNITS[key]),
                                   GEOMETRY_UNITS[key], *GEOMETRY_RANGES[key])


def parse(document: Any, name: str = "arm") -> ArmParameters:
    """Validate a parsed arm parameter document; messages name the key."""
    if not isinstance(document, dict) or not isinstance(document.get("geometry"), dict) \
            or not isinstance(document.get("joints"), dict):
        raise ParameterError("an arm parameter file needs the mappings 'geometry:' and 'joints:'")
    extra = sorted(set(document) - {"name", "description", "geometry", "joints"})
    if extra:
        raise ParameterError(f"unknown top-level key(s) {', '.join(map(repr, extra))} in arm parameter file")
    geo = document["geometry"]
    unknown = sorted(set(geo) - set(GEOMETRY_UNITS))
    missing = [k for k in GEOMETRY_UNITS if k not in geo]
    if unknown or missing:
        raise ParameterError(f"geometry: unknown {unknown or 'none'}, missing {missing or 'none'}; "
                             f"needs {', '.join(GEOMETRY_UNITS)}")
    geometry = CraneGeometry(**{k: _geometry_value(k, geo[k]) for k in GEOMETRY_UNITS})
    if list(document["joints"]) != list(JOINTS):
        raise ParameterError(f"joints must be {', '.join(JOINTS)} in this order (the crane's topology), "
                             f"got {', '.join(map(str, document['joints']))}")
    joints = []
    for jname, spec in document["joints"].items():
        if not isinstance(spec, dict) or set(spec) - {"drive", "zero_deg", "changes"} or "drive" not in spec:
            raise ParameterError(f"joints.{jname} must be a mapping with 'drive', and optional 'zero_deg', 'changes'")
        base = parameters.load(spec["drive"])
        changes = {}
        for key, entry in (spec.get("changes") or {}).items():
            if key not in parameters.SCHEMA:
                raise ParameterError(f"joints.{jname}.changes: unknown drive parameter {key!r}")
            # the value's range is checked with the whole drive set, by with_changes
            changes[key] = parameters.entry_value(f"'joints.{jname}.changes.{key}'", entry,
                                                  parameters.SCHEMA[key].unit)
        try:
            drive = replace(base.with_changes(**changes), name=f"{name}.{jname}")
        except ParameterError as exc:
            raise ParameterError(f"joints.{jname}: {exc}") from None
        zero = spec.get("zero_deg", 0.0)
        if isinstance(zero, bool) or not isinstance(zero, (int, float)) or not -180.0 <= zero <= 180.0:
            raise ParameterError(f"joints.{jname}.zero_deg must be a number of degrees in [-180, 180], got {zero!r}")
        joints.append(JointDrive(name=jname, drive=drive, zero_angle=math.radians(zero)))
    return ArmParameters(name=str(document.get("name", name)), geometry=geometry, joints=tuple(joints))


def load(name_or_path: str | Path) -> ArmParameters:
    """Load a shipped arm set by name (``crane_knuckle_boom``) or a YAML file by path."""
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        path = ARMS_DIR / f"{name_or_path}.yaml"
    from .safe_yaml import load_yaml

    try:
        document = load_yaml(path, "arm parameter file")
    except OSError as exc:
        raise ParameterError(f"cannot read arm parameter file {path}: {exc.strerror}; "
                             f"shipped: {', '.join(available())}") from None
    except yaml.YAMLError as exc:
        raise ParameterError(f"arm parameter file {path} is not valid YAML: {exc}") from None
    try:
        return parse(document, name=path.stem)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None


# --- the compiled coupled kernel
def kernel_constants(arm: ArmParameters) -> tuple:
    """Per-joint drive constants in kernel form, with unit inertia and no gravity, so that
    the single-axis right-hand side returns the joint's net drive torque as its acceleration."""
    return tuple(dyn.constants(j.drive)._replace(inertia=1.0, gravity_moment=0.0) for j in arm.joints)


@njit(cache=True)
def coupled_rhs(x: np.ndarray, u: np.ndarray, t: float, cs, zeros: np.ndarray, g: np.ndarray,
                heel: np.ndarray, impacts: np.ndarray, dx: np.ndarray) -> None:
    """dx/dt of the coupled arm; x holds [theta, omega, p_A, p_B, s, s_dot] per joint."""
    n = zeros.shape[0]
    theta = np.empty(n)
    omega = np.empty(n)
    tau = np.empty(n)
    xj = np.empty(6)
    dxj = np.empty(6)
    for j in range(n):
        for i in range(6):
            xj[i] = x[6 * j + i]
        theta[j] = xj[0]
        omega[j] = xj[1]
        xj[0] -= zeros[j]
        dyn.rhs(xj, u[j], t, cs[j], heel, impacts, dxj)
        for i in range(6):
            dx[6 * j + i] = dxj[i]
        tau[j] = dxj[1]          # D_m p_L - friction - end stop [N*m]
    acc = np.linalg.solve(mass_matrix(theta, g), tau - bias_torques(theta, omega, g))
    for j in range(n):
        dx[6 * j + 1] = acc[j]


@njit(cache=True)
def coupled_advance(x: np.ndarray, u: np.ndarray, t0: float, dt: float, substeps: int, cs, zeros: np.ndarray,
                    g: np.ndarray, heel: np.ndarray, impacts: np.ndarray) -> np.ndarray:
    """Integrate the coupled arm over one control period with `substeps` classical RK4 steps."""
    h = dt / substeps
    size = x.shape[0]
    y = x.copy()
    k1 = np.empty(size)
    k2 = np.empty(size)
    k3 = np.empty(size)
    k4 = np.empty(size)
    tmp = np.empty(size)
    for i in range(substeps):
        t = t0 + i * h
        coupled_rhs(y, u, t, cs, zeros, g, heel, impacts, k1)
        tmp[:] = y + 0.5 * h * k1
        coupled_rhs(tmp, u, t + 0.5 * h, cs, zeros, g, heel, impacts, k2)
        tmp[:] = y + 0.5 * h * k2
        coupled_rhs(tmp, u, t + 0.5 * h, cs, zeros, g, heel, impacts, k3)
        tmp[:] = y + h * k3
        coupled_rhs(tmp, u, t + h, cs, zeros, g, heel, impacts, k4)
        y += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        for j in range(size // 6):
            dyn._limit_spool(y[6 * j: 6 * j + 6])
    return y


def min_diagonal_inertia(arm: ArmParameters, points: int = 9) -> np.ndarray:
    """Smallest diagonal of M over a grid of the joint ranges [kg*m^2] (for the stiffness bound)."""
    g = arm.geometry.packed()
    grids = [np.linspace(j.lower, j.upper, points) for j in arm.joints]
    diag = np.array([np.diag(mass_matrix(np.array(th), g)) for th in np.array(np.meshgrid(*grids)).reshape(3, -1).T])
    return diag.min(axis=0)


class CoupledDrive:
    """The truth arm stepped at a fixed control period (zero-order hold on each valve)."""

    def __init__(self, arm: ArmParameters, control_period: float = 1e-3,
                 initial_angles: Sequence[float] | None = None, sensor_noise: bool = True, seed: int = 0,
                 substeps: int | None = None) -> None:
        if not control_period > 0.0:
            raise ValueError(f"control_period must be > 0 s, got {control_period}")
        self.arm = arm
        self.axes = arm.axes
        self.control_period = float(control_period)
        self.cs = kernel_constants(arm)
        self.zeros = np.array([j.zero_angle for j in arm.joints])
        self.g = arm.geometry.packed()
        if substeps is None:
            inertia = min_diagonal_inertia(arm)
            substeps = max(dyn.substeps_for(dyn.constants(j.drive)._replace(inertia=float(m)), self.control_period)
                           for j, m in zip(arm.joints, inertia))
        self.substeps = substeps
        self.sensors = [SensorModel(j.drive, enabled=sensor_noise, seed=seed + 7919 * i)
                        for i, j in enumerate(arm.joints)]
        self.time = 0.0
        self.steps = 0
        start = self.zeros if initial_angles is None else np.asarray(initial_angles, dtype=float)
        self.state = self.hold_state(start)

    def hold_state(self, angles: np.ndarray) -> np.ndarray:
        """The state at rest at `angles` [rad] with every valve at null (pressures balanced)."""
        n = self.axes
        gravity = bias_torques(np.asarray(angles, dtype=float), np.zeros(n), self.g)
        guess = []
        for j, joint in enumerate(self.arm.joints):
            p = joint.drive
            mid = 0.5 * (p.supply_pressure + p.tank_pressure)
            guess += [0.0, mid + 0.5 * gravity[j] / p.displacement, mid - 0.5 * gravity[j] / p.displacement]
        scale = np.array([[1.0, p.supply_pressure, p.supply_pressure] for p in (j.drive for j in self.arm.joints)])
        dx = np.empty(6 * n)

        def full(z: np.ndarray) -> np.ndarray:
            x = np.zeros(6 * n)
            for j in range(n):
                x[6 * j: 6 * j + 4] = angles[j], z[3 * j], z[3 * j + 1], z[3 * j + 2]
            return x

        def residual(z: np.ndarray) -> np.ndarray:
            coupled_rhs(full(z), np.zeros(n), 0.0, self.cs, self.zeros, self.g, NO_HEEL, NO_IMPACTS, dx)
            r = dx.reshape(n, 6)[:, 1:4] / scale
            r[:, 0] *= 1e2
            return r.ravel()

        z, _, ok, _ = fsolve(residual, np.array(guess), full_output=True, xtol=1e-13)
        return full(z if ok == 1 else np.array(guess))

    def step(self, volts: Sequence[float]) -> None:
        """Apply one valve voltage per joint [V] for one control period."""
        u = np.asarray(volts, dtype=float)
        if u.shape != (self.axes,) or not np.all(np.isfinite(u)):
            raise ValueError(f"need {self.axes} finite valve commands, got {volts!r}")
        self.state = coupled_advance(self.state, u, self.time, self.control_period, self.substeps, self.cs,
                                     self.zeros, self.g, NO_HEEL, NO_IMPACTS)
        self.steps += 1
        self.time = self.steps * self.control_period

    def joint_state(self, j: int) -> np.ndarray:
        return self.state[6 * j: 6 * j + 6]

    @property
    def angles(self) -> np.ndarray:
        return self.state[0::6].copy()

    def motor_torques(self) -> np.ndarray:
        """D_m (p_A - p_B) per joint [N*m]."""
        return np.array([j.drive.displacement * (self.state[6 * i + 2] - self.state[6 * i + 3])
                         for i, j in enumerate(self.arm.joints)])

    def measure(self) -> list[Measurement]:
        """Every sensor of every joint, in joint order."""
        out = []
        for j, sensors in enumerate(self.sensors):
            s = self.joint_state(j)
            x = s.copy()
            x[dyn.Q] -= self.zeros[j]
            q_pa, q_at, q_pb, q_bt, *_ = dyn.flows(x, self.cs[j])
            out.append(sensors.read(s[0], s[1], s[2], s[3], q_pa - q_at, q_bt - q_pb, s[4]))
        return out

    def accelerations(self) -> np.ndarray:
        dx = np.empty(self.state.size)
        coupled_rhs(self.state, np.zeros(self.axes), self.time, self.cs, self.zeros, self.g, NO_HEEL, NO_IMPACTS, dx)
        return dx[1::6].copy()

    def disturbance_torques(self, nominal_inertias: np.ndarray) -> np.ndarray:
        """True lumped nonlinearity per axis n_j = tau_j - M0_j theta_ddot_j (eq. 23-24) [N*m]:
        gravity, friction, coupling and the inertia differences M - M0."""
        return self.motor_torques() - np.asarray(nominal_inertias) * self.accelerations()
