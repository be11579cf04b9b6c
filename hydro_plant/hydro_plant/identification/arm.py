"""
Identify a crane (several joints of one rigid body) from recorded runs (no truth needed).

The crane's eq. 3 is linear in the arm's masses for its fixed lengths, so the three joints'
torque balances, stacked, give the slew column's inertia and the boom, jib and payload masses,
with each joint's friction (the Stribeck speed searched joint by joint); the chambers per joint
as the keel's (`identification`, whose filtering, regression and estimates this reuses). Written
as an arm file (`arm_document`): the nominal arm's, with the identified masses and each joint's
`changes:`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..crane import CraneGeometry
from .joint import (MIN_DURATION, STRIBECK_GRID, Estimate, ExcitationError,
                    JointIdentification, JointRecording, Regression, _chambers,
                    _estimates, _excitation_texts, _fit_fixing, _kept, _nominal_values,
                    _not_excited_warnings, _profile_half, _refuse_unexcited,
                    _schema_values, _smooth, _Smoothed, _stribeck, _usable, _window,
                    segments)
from .identified_params import SOURCES, source_text
from ..parameters import SCHEMA, ParameterError
from ..system import DriveSystem

ARM_MASSES = ("slew_inertia", "boom_mass", "jib_mass", "payload_mass")
ARM_UNITS = ("kg*m^2", "kg", "kg", "kg")
ARM_ESSENTIAL = ("payload_mass",)     # without it a design cannot start (the slew column: small)
FRICTION = ("coulomb_friction_positive", "coulomb_friction_negative", "static_friction",
            "viscous_friction")
FRICTION_UNITS = ("N*m", "N*m", "N*m", "N*m*s/rad")


@dataclass
class ArmIdentification:
    """The crane's identified masses (`geometry`: estimates) and each joint's drive."""

    geometry: dict[str, Estimate]
    joints: list[JointIdentification]
    warnings: list[str] = field(default_factory=list)
    fit: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"geometry": {k: e.as_dict() for k, e in self.geometry.items()},
                "warnings": list(self.warnings), "fit": dict(self.fit),
                "joints": {j.joint: j.as_dict() for j in self.joints}}


def _arm_columns(angles: np.ndarray, speeds: np.ndarray, accels: np.ndarray, roll: np.ndarray,
                 geometry: CraneGeometry) -> np.ndarray:
    """
    Return M(q) q_ddot + h(q, q_dot) per unit of each of `ARM_MASSES` (samples, joints, masses).

    The crane's eq. 3 is linear in its masses for fixed lengths: each column is the arm with that
    mass alone at 1 (kg, or kg*m^2 for the slew) and the others 0.
    """
    from dataclasses import replace

    from ..crane import bias_torques, mass_matrix

    zero = replace(geometry, slew_inertia=0.0, boom_mass=0.0, jib_mass=0.0, payload_mass=0.0)
    packs = [replace(zero, **{name: 1.0}).packed() for name in ARM_MASSES]
    out = np.empty((len(angles), angles.shape[1], len(ARM_MASSES)))
    for i in range(len(angles)):
        q, w, a = angles[i], speeds[i], accels[i]
        for m, g in enumerate(packs):
            out[i, :, m] = mass_matrix(q, g) @ a + bias_torques(q, w, g, float(roll[i]))
    return out


def _arm_fit(d: list[_Smoothed], system: DriveSystem, columns: np.ndarray, stribeck: list[int],
             nominal: dict[str, float], fixed: set[str], max_lag: int) -> tuple:
    """
    Return the regression of the crane's free masses and friction levels, joints stacked.

    `stribeck`: each joint's index into STRIBECK_GRID.
    """
    n = len(d)
    samples = len(d[0].angle)
    cols: dict[str, np.ndarray] = {}
    for m, name in enumerate(ARM_MASSES):
        cols[name] = columns[:, :, m].T.reshape(-1)                 # joint-major rows
    for j, joint in enumerate(system.joints):
        friction = d[j].friction[stribeck[j]]
        for f, name in enumerate(FRICTION):
            col = np.zeros((n, samples))
            col[j] = friction[:, f]
            cols[f"{joint.name}.{name}"] = col.reshape(-1)
    torque = np.concatenate([jd.drive.displacement * (dj.pressure_a - dj.pressure_b)
                             for jd, dj in zip(system.joints, d)])
    free = [k for k in cols if k not in fixed]
    y = torque - sum(nominal[k] * cols[k] for k in fixed)
    return Regression.fit(np.column_stack([cols[k] for k in free]), y, max_lag), free


def _joint_segments(runs: Sequence[Sequence[JointRecording]]) -> list[list[JointRecording]]:
    """Return every run cut at its gaps, each piece one recording per joint (shared steps)."""
    out = []
    for run in runs:
        per_joint = [segments([rec]) for rec in run]
        out += [list(piece) for piece in zip(*per_joint)]
    return out


def identify_arm(runs: Sequence[Sequence[JointRecording]], system: DriveSystem,
                 smoothing_window: float = 0.101, decimate: int = 5) -> ArmIdentification:
    """
    Identify a crane (`system`, a DriveSystem of several joints) from recorded runs.

    Each run is one JointRecording per joint (joint angles). The rigid body of eq. 3 with the
    arm's lengths fixed: its masses (slew inertia, boom, jib, payload) and each joint's friction,
    the three joints' torque balances stacked; the chambers per joint as the keel's. Refuses
    (ExcitationError) runs that leave the slew inertia or the payload undetermined.
    """
    geometry = system.mechanics.geometry    # type: ignore[union-attr]  # a crane's mechanics
    parts: list[list[dict]] = [[] for _ in system.joints]
    dt, window = None, 7
    for run in _joint_segments(runs):                 # cut at gaps, the joints alike
        smoothed = []
        for rec, joint in zip(run, system.joints):
            dt = float(np.median(np.diff(rec.time)))
            window = _window(dt, smoothing_window)
            if len(rec.time) <= 2 * window:
                break
            drive_rec = JointRecording(rec.time, rec.angle - joint.zero_angle, rec.speed,
                                       rec.pressure_a, rec.pressure_b, rec.spool,
                                       rec.valve_volts, rec.heel)
            smoothed.append(_smooth(drive_rec, joint.drive, dt, window, decimate))
        if len(smoothed) != len(system.joints) or len({len(s.angle) for s in smoothed}) != 1:
            continue
        keep = np.logical_and.reduce([_usable(s, j.drive)
                                      for s, j in zip(smoothed, system.joints)])
        for j, s in enumerate(smoothed):
            parts[j].append(_kept(s, keep))
    used = sum(len(p["angle"]) for p in parts[0]) * (dt or 0.0) * decimate
    if dt is None or used < MIN_DURATION:
        raise ExcitationError(f"{system.name}: {used:.2f} s of the runs are usable (every joint "
                              "off its end stops, within the pressure range); identification "
                              f"needs at least {MIN_DURATION:g} s of motion")
    d = [_Smoothed(**{k: np.concatenate([p[k] for p in joint_parts],
                                        axis=1 if k == "friction" else 0)
                      for k in joint_parts[0]}) for joint_parts in parts]
    max_lag = max(4, 4 * window // decimate)
    zeros = np.array([j.zero_angle for j in system.joints])
    angles = np.column_stack([dj.angle for dj in d]) + zeros
    speeds = np.column_stack([dj.speed for dj in d])
    accels = np.column_stack([dj.accel for dj in d])
    columns = _arm_columns(angles, speeds, accels, d[0].heel, geometry)
    nominal = {k: getattr(geometry, k) for k in ARM_MASSES}
    tip_height = (geometry.boom_length * np.sin(angles[:, 1])
                  + geometry.jib_length * np.sin(angles[:, 1] + angles[:, 2]))
    texts = {"slew_inertia": f"rms slew acceleration {np.sqrt(np.mean(accels[:, 0] ** 2)):.3g} "
                             "rad/s^2",
             "boom_mass": f"boom {np.degrees(angles[:, 1].min()):.0f} to "
                          f"{np.degrees(angles[:, 1].max()):.0f} deg",
             "jib_mass": f"jib {np.degrees(angles[:, 2].min()):.0f} to "
                         f"{np.degrees(angles[:, 2].max()):.0f} deg",
             "payload_mass": f"tip height over {np.ptp(tip_height):.2f} m"}
    joint_texts = [_excitation_texts(dj, j.drive) for dj, j in zip(d, system.joints)]
    for jt, joint in zip(joint_texts, system.joints):
        for k in FRICTION:
            nominal[f"{joint.name}.{k}"] = getattr(joint.drive, k)
    # the Stribeck speed per joint: one pass of profile search, joint by joint
    stribeck = [int(np.argmin(np.abs(STRIBECK_GRID - j.drive.stribeck_velocity)))
                for j in system.joints]
    halves = [math.inf] * len(system.joints)
    for j in range(len(system.joints)):
        profile = []
        for g in range(len(STRIBECK_GRID)):
            trial = list(stribeck)
            trial[j] = g
            profile.append(_arm_fit(d, system, columns, trial, nominal, set(), max_lag)[0])
        best = int(np.argmin([r.ssr for r in profile]))
        stribeck[j] = best
        halves[j] = _profile_half([r.ssr for r in profile], profile[best],
                                  len(system.joints) * len(d[0].angle))
    reg, free = _fit_fixing(lambda fixed: _arm_fit(d, system, columns, stribeck, nominal, fixed,
                                                   max_lag), ARM_ESSENTIAL)
    _refuse_unexcited(reg, free, ARM_ESSENTIAL, texts, system.name, "crane")
    masses = _estimates(reg, free, ARM_MASSES, ARM_UNITS, nominal, texts)
    warnings = _not_excited_warnings(system.name, masses)
    joints = []
    for j, (joint, dj, jt) in enumerate(zip(system.joints, d, joint_texts)):
        drive = joint.drive
        jnominal = _nominal_values(drive)
        est = _estimates(reg, free, FRICTION, FRICTION_UNITS, jnominal, jt,
                         prefix=f"{joint.name}.")
        est["stribeck_velocity"] = _stribeck(float(STRIBECK_GRID[stribeck[j]]), halves[j],
                                             f"{joint.name}.static_friction" in free, drive,
                                             jt["stribeck_velocity"])
        chambers, hyd_fit = _chambers(dj, drive, jnominal, max_lag, jt)
        est.update(chambers)
        jwarnings = _not_excited_warnings(joint.name, est)
        values = _schema_values(est, drive, jwarnings, joint.name)
        joints.append(JointIdentification(joint=joint.name, estimates=est, values=values,
                                          warnings=jwarnings, samples=len(dj.angle),
                                          fit={**hyd_fit, "derivative_window_s": window * dt}))
        warnings += jwarnings
    return ArmIdentification(geometry=masses, joints=joints, warnings=warnings,
                             fit={"mechanics_residual_rms_Nm": reg.residual_rms,
                                  "mechanics_condition_number": reg.condition})


def arm_document(system: DriveSystem, ident: ArmIdentification, origin: str,
                 nominal_document: Mapping, name: str = "identified") -> dict:
    """
    Return the identified crane as an arm file document (`system.parse_arm`).

    The nominal arm file's geometry with the identified masses (source "identified from ORIGIN,
    +/-CI"), each joint's drive and zero as the nominal's, and its `changes:` with the identified
    drive keys added.
    """
    from copy import deepcopy

    from ..crane import GEOMETRY_UNITS

    doc = deepcopy(dict(nominal_document))
    geometry = doc["geometry"]
    for key, e in ident.geometry.items():
        if e.excited:
            geometry[key] = {"value": float(e.value), "unit": GEOMETRY_UNITS[key],
                             "source": f"identified from {origin}, {e.value:.5g} +/- "
                                       f"{e.ci95:.2g} {e.unit} (95 %); excitation: "
                                       f"{e.excitation}"}
    for jident, joint in zip(ident.joints, system.joints):
        spec = doc["joints"][joint.name]
        changes = dict(spec.get("changes") or {})
        for key in SOURCES:
            if key in jident.values:
                source = source_text(key, jident, origin)
                if source is not None:
                    changes[key] = {"value": float(jident.values[key]),
                                    "unit": SCHEMA[key].unit, "source": source}
        spec["changes"] = changes
    doc["name"] = name
    doc["description"] = (f"identified from {origin} (hydro identify) on the nominal arm "
                          f"{system.name}")
    return doc


def check_arm_document(document: dict) -> DriveSystem:
    """Validate an identified arm document as `--params` loads it (ParameterError otherwise)."""
    from ..system import parse_arm

    try:
        return parse_arm(document, name=str(document.get("name", "identified")))
    except ParameterError as exc:
        raise ParameterError(f"the identified arm does not validate: {exc}") from None
