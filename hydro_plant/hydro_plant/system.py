"""
A system of N hydrostatic joints: the mechanics (`mechanics`) and one drive set per joint.

A system is named like a parameter set. A drive parameter set (``params/keel_vo70.yaml``)
is the one-joint keel; an arm file (``arms/crane_knuckle_boom.yaml``) gives the crane
geometry and, per joint, a drive set with changes, each value with unit and source:

```yaml
geometry: {boom_mass: {value: 1200.0, unit: kg, source: ...}, ...}
joints:
  boom: {drive: keel_vo70, zero_deg: 30.0,
         changes: {displacement: {value: 0.012, unit: m^3/rad, source: ...}}}
```

In an arm, the drive sets' own mechanical entries (keel mass, centre of gravity, inertia,
gravity) do not act: the crane's mechanics replace them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml

from hydro_common.safe_yaml import load_yaml

from . import parameters
from .crane import GEOMETRY_RANGES, GEOMETRY_UNITS, JOINTS, CraneGeometry
from .mechanics import CraneMechanics, KeelMechanics
from .parameters import ParameterError, PlantParameters

# per-joint values: a list or an array (angles, speeds, torques, volts)
Values = Sequence[float] | np.ndarray

ARMS_DIR = Path(__file__).resolve().parent / "arms"


@dataclass(frozen=True)
class JointDrive:
    """One joint: its hydrostatic drive and the joint angle at the drive's hydraulic zero [rad]."""

    name: str
    drive: PlantParameters
    zero_angle: float

    @property
    def lower(self) -> float:
        """Joint angle of the lower end stop [rad]."""
        return self.zero_angle - self.drive.cant_limit

    @property
    def upper(self) -> float:
        """Joint angle of the upper end stop [rad]."""
        return self.zero_angle + self.drive.cant_limit


@dataclass(frozen=True)
class JointReading:
    """
    What observers and controllers read of one joint.

    The measured angle [rad], speed [rad/s] and motor torque D_m (p_A - p_B) [N*m], with the load
    pressure taken as torque / D_m [Pa], so that one JointState (effort = torque) carries
    everything per joint. `known_torque` is the nominal model's bias torque h_j(q, q_dot, phi)
    at the measured q, q_dot and heel [N*m], for an observer that takes it as a known input (0
    when the readings were made without a heel).
    """

    angle: float
    speed: float
    motor_torque: float
    load_pressure: float
    known_torque: float = 0.0

    @property
    def finite(self) -> bool:
        return all(map(math.isfinite, (self.angle, self.speed, self.motor_torque,
                                       self.load_pressure, self.known_torque)))


@dataclass(frozen=True)
class DriveSystem:
    """N joints: `mechanics` (what they move) and `joints` (their drives), in joint order."""

    name: str
    mechanics: KeelMechanics | CraneMechanics
    joints: tuple[JointDrive, ...]

    @property
    def axes(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def drives(self) -> list[PlantParameters]:
        return [j.drive for j in self.joints]

    @property
    def truth_factors(self) -> tuple[str, ...]:
        """
        Return the truth factors that apply (`scaled`).

        All for the keel; the crane's inertia and damping follow from its masses.
        """
        return self.mechanics.truth_factors

    def readings(self, angles: Values, speeds: Values, torques: Values,
                 heel: float | None = None) -> list[JointReading]:
        """
        Per-joint readings from measured angles, speeds and motor torques.

        With the measured `heel` [rad], each carries the nominal model's bias torque
        h_j(q, q_dot, heel) (gravity about the heeled vertical, damping, Coriolis) as known_torque.
        """
        known: Values = [0.0] * len(self.joints)
        if heel is not None:            # NaN in, NaN out: such a reading is not `finite`
            known = self.mechanics.bias_torques(np.asarray(angles, dtype=float),
                                                np.asarray(speeds, dtype=float), float(heel))
        return [JointReading(float(q), float(w), float(t), float(t) / j.drive.displacement,
                             float(k))
                for q, w, t, j, k in zip(angles, speeds, torques, self.joints, known)]

    def scaled(self, payload_factor: float = 1.0, inertia_factor: float = 1.0,
               friction_factor: float = 1.0,
               stribeck: bool = True, hydro_damping_factor: float = 1.0) -> "DriveSystem":
        """
        Return the truth system of a mismatch scenario.

        Payload, inertia, friction and damping are scaled.

        For the keel every factor applies (`parameters.scaled`); for the crane the payload mass
        and every joint's friction (its inertia and damping follow from its masses, so
        `inertia_factor` and `hydro_damping_factor` are refused there).
        """
        if isinstance(self.mechanics, KeelMechanics):
            drive = parameters.scaled(self.joints[0].drive, payload_factor=payload_factor,
                                      inertia_factor=inertia_factor,
                                      friction_factor=friction_factor,
                                      stribeck=stribeck, hydro_damping_factor=hydro_damping_factor)
            return replace(self, mechanics=self.mechanics.scaled(drive),
                           joints=(replace(self.joints[0], drive=drive),))
        for key, value in (("inertia_factor", inertia_factor),
                           ("hydro_damping_factor", hydro_damping_factor)):
            if key not in self.truth_factors and value != 1.0:
                raise ParameterError(f"truth.{key} does not apply to the crane {self.name!r} (its "
                                     "inertia and damping follow from its masses: use "
                                     "payload_factor)")
        joints = tuple(replace(j, drive=parameters.scaled(j.drive, friction_factor=friction_factor,
                                                          stribeck=stribeck)) for j in self.joints)
        return replace(self, mechanics=self.mechanics.with_payload(payload_factor), joints=joints)


def keel(drive: PlantParameters) -> DriveSystem:
    """Return the one-joint keel system of a drive parameter set."""
    return DriveSystem(name=drive.name, mechanics=KeelMechanics(drive),
                       joints=(JointDrive(name=KeelMechanics.joint_names[0], drive=drive,
                                          zero_angle=0.0),))


def available() -> list[str]:
    """Names of every shipped system: the drive sets (one joint) and the arms."""
    return sorted(parameters.available() + [p.stem for p in ARMS_DIR.glob("*.yaml")])


def _geometry_value(key: str, entry: Any) -> float:
    where = f"'geometry.{key}'"
    return parameters.check_number(where,
                                   parameters.entry_value(where, entry, GEOMETRY_UNITS[key]),
                                   GEOMETRY_UNITS[key], *GEOMETRY_RANGES[key])


def parse_arm(document: Any, name: str = "arm") -> DriveSystem:
    """Validate a parsed arm file (geometry and joints); messages name the key."""
    if not isinstance(document, dict) or not isinstance(document.get("geometry"), dict) \
            or not isinstance(document.get("joints"), dict):
        raise ParameterError("an arm parameter file needs the mappings 'geometry:' and 'joints:'")
    extra = sorted(set(document) - {"name", "description", "geometry", "joints"})
    if extra:
        raise ParameterError(f"unknown top-level key(s) {', '.join(map(repr, extra))} in arm "
                             "parameter file")
    geo = document["geometry"]
    unknown = sorted(set(geo) - set(GEOMETRY_UNITS))
    missing = [k for k in GEOMETRY_UNITS if k not in geo]
    if unknown or missing:
        raise ParameterError(f"geometry: unknown {unknown or 'none'}, missing "
                             f"{missing or 'none'}; needs {', '.join(GEOMETRY_UNITS)}")
    geometry = CraneGeometry(**{k: _geometry_value(k, geo[k]) for k in GEOMETRY_UNITS})
    if list(document["joints"]) != list(JOINTS):
        raise ParameterError(f"joints must be {', '.join(JOINTS)} in this order (the crane's "
                             f"topology), got {', '.join(map(str, document['joints']))}")
    joints = []
    for jname, spec in document["joints"].items():
        if (not isinstance(spec, dict) or set(spec) - {"drive", "zero_deg", "changes"}
                or "drive" not in spec):
            raise ParameterError(f"joints.{jname} must be a mapping with 'drive', and optional "
                                 "'zero_deg', 'changes'")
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
        if (isinstance(zero, bool) or not isinstance(zero, (int, float))
                or not -180.0 <= zero <= 180.0):
            raise ParameterError(f"joints.{jname}.zero_deg must be a number of degrees in [-180, "
                                 f"180], got {zero!r}")
        joints.append(JointDrive(name=jname, drive=drive, zero_angle=math.radians(zero)))
    return DriveSystem(name=str(document.get("name", name)), mechanics=CraneMechanics(geometry),
                       joints=tuple(joints))


def load(name_or_path: str | Path) -> DriveSystem:
    """
    Return a shipped system by name (``keel_vo70``, ``crane_knuckle_boom``) or a YAML file by path.

    A drive parameter set is the one-joint keel, a file with ``geometry:`` and ``joints:`` an arm.
    """
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        if (ARMS_DIR / f"{name_or_path}.yaml").is_file():
            path = ARMS_DIR / f"{name_or_path}.yaml"
        else:
            return keel(parameters.load(name_or_path))      # names the shipped sets when unknown
    try:
        document = load_yaml(path, "parameter file")
    except OSError as exc:
        raise ParameterError(f"cannot read parameter file {path}: {exc.strerror}; "
                             f"shipped: {', '.join(available())}") from None
    except yaml.YAMLError as exc:
        raise ParameterError(f"parameter file {path} is not valid YAML: {exc}") from None
    if isinstance(document, dict) and "joints" in document:
        try:
            return parse_arm(document, name=path.stem)
        except ParameterError as exc:
            raise ParameterError(f"{path}: {exc}") from None
    return keel(parameters.load(path))
