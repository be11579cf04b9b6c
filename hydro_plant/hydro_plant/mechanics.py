"""
The mechanics of N hydrostatic joints, as a strategy: ``M(q) q_ddot + h(q, q_dot, t) = tau``.

The drive physics is one (`dynamics.drive_rhs`: chambers, valve, relief and make-up valves,
spool, friction, end stops, per joint); what the joints move is one of:

- `KeelMechanics`, one joint (the canting keel, paper eq. 55): ``M = J``,
  ``h = m g l sin(q - phi(t)) + c_h q_dot |q_dot| - T_ext(t) - T_sea`` with the boat's heel
  ``phi``, wave impacts ``T_ext`` and, with a scenario's ``sea:``, the sea's torque
  (`dynamics.sea_torque`, docs/sea.md) [N*m];
- `CraneMechanics`, three joints (a knuckle-boom deck crane, paper eq. 3 and 54): ``M(q)``
  and ``h(q, q_dot)`` of `crane`, the ship's roll ``phi(t)`` tilting gravity, and a load
  snatch as a vertical force at the jib tip [N] (``tau_ext = J_z(q)^T F``).

Both answer the same questions in Python (mass matrix, bias torques, end point of eq. 59,
the nominal inertias M0 of eq. 22-24) and in the compiled plant, where `KEEL`/`CRANE`
selects the branch of `joint_accelerations` (numba has no dynamic dispatch on objects).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import ClassVar, Sequence

import numpy as np
from numba import njit

from . import crane
from . import dynamics as dyn
from .compiled import bound
from .parameters import PlantParameters

KEEL, CRANE = 0, 1
KEEL_JOINT = "keel_cant"


@dataclass(frozen=True)
class KeelMechanics:
    """One joint: the keel about its cant axis. J, m g l and c_h come from the drive's set."""

    kind: ClassVar[int] = KEEL
    joint_names: ClassVar[tuple[str, ...]] = (KEEL_JOINT,)
    impact_unit: ClassVar[str] = "torque"     # impacts act as a torque about the cant axis [N*m]
    truth_factors: ClassVar[tuple[str, ...]] = ("payload_factor", "inertia_factor",
                                                "friction_factor", "stribeck",
                                                "hydro_damping_factor")

    drive: PlantParameters

    def packed(self) -> np.ndarray:
        """Kernel form: nothing beyond the drive constants (which carry J, m g l, c_h)."""
        return np.zeros(1)

    def mass_matrix(self, angles: np.ndarray) -> np.ndarray:
        """M = [[J]] [kg*m^2]."""
        return np.array([[self.drive.inertia]])

    def bias_torques(self, angles: np.ndarray | Sequence[float],
                     speeds: np.ndarray | Sequence[float], heel: float = 0.0) -> np.ndarray:
        """Return h without external torques [N*m]: gravity about the heeled vertical, damping."""
        return self._bias_torques(KEEL, self._packed, self._constants,
                                  np.array([float(angles[0])]), np.array([float(speeds[0])]),
                                  float(heel))

    @functools.cached_property
    def _constants(self) -> tuple:
        """Return the drive's constants as the compiled code takes them (`dynamics.constants`)."""
        return (dyn.constants(self.drive),)

    @functools.cached_property
    def _packed(self) -> np.ndarray:
        return self.packed()

    @functools.cached_property
    def _bias_torques(self):
        """Return `bias_torques` typed once for this keel (`compiled.bound`)."""
        one = np.zeros(1)
        return bound(bias_torques, KEEL, self._packed, self._constants, one, one, 0.0)

    def end_points(self, angles: np.ndarray) -> np.ndarray:
        """Bulb position (x, y, z) [m] (eq. 59): x = l sin q, z = -l cos q, per row of angles."""
        q = np.asarray(angles, dtype=float).reshape(-1)
        arm = self.drive.bulb_arm
        return np.stack([arm * np.sin(q), np.zeros_like(q), -arm * np.cos(q)], axis=1)

    def nominal_inertias(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """M0 = J of the nominal set."""
        return np.array([self.drive.inertia])

    def min_inertias(self, joints) -> np.ndarray:
        """Smallest inertia each joint sees [kg*m^2] (for the integration step bound)."""
        return np.array([self.drive.inertia])

    def axis_drive(self, drive: PlantParameters, m0: float) -> PlantParameters:
        """Return the drive as one axis's observer sees it: the keel's own set, inertia M0."""
        if float(m0) == drive.inertia:
            return drive
        from dataclasses import replace

        return replace(drive, inertia=float(m0))

    def scaled(self, drive: PlantParameters) -> "KeelMechanics":
        """Return the keel of a scaled drive set (its mass and inertia live in the drive set)."""
        return KeelMechanics(drive)


@dataclass(frozen=True)
class CraneMechanics:
    """Three joints (slew, boom, jib): the rigid-body crane of `crane`."""

    kind: ClassVar[int] = CRANE
    joint_names: ClassVar[tuple[str, ...]] = crane.JOINTS
    impact_unit: ClassVar[str] = "force"      # impacts act as a vertical force at the jib tip [N]
    # the crane's inertia and damping follow from its masses: no inertia or damping factor
    truth_factors: ClassVar[tuple[str, ...]] = ("payload_factor", "friction_factor", "stribeck")

    geometry: crane.CraneGeometry

    def packed(self) -> np.ndarray:
        return self.geometry.packed()

    def mass_matrix(self, angles: np.ndarray) -> np.ndarray:
        return crane.mass_matrix(np.asarray(angles, dtype=float), self.packed())

    def bias_torques(self, angles: np.ndarray | Sequence[float],
                     speeds: np.ndarray | Sequence[float], heel: float = 0.0) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques with the deck rolled by `heel` [N*m]."""
        return crane.bias_torques(np.asarray(angles, dtype=float), np.asarray(speeds, dtype=float),
                                  self.packed(), heel)

    def end_points(self, angles: np.ndarray) -> np.ndarray:
        return crane.end_points(np.asarray(angles, dtype=float).reshape(-1, 3), self.geometry)

    def nominal_inertias(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """
        M0_j of eq. 22-24.

        The mean diagonal of M(q) on the straight joint-space path from `start` to `end` [kg*m^2]
        (201 samples).
        """
        g = self.packed()
        return np.mean([np.diag(crane.mass_matrix(start + s * (end - start), g))
                        for s in np.linspace(0.0, 1.0, 201)], axis=0)

    def min_inertias(self, joints, points: int = 9) -> np.ndarray:
        """Smallest diagonal of M over a grid of the joint ranges [kg*m^2]."""
        g = self.packed()
        grids = [np.linspace(j.lower, j.upper, points) for j in joints]
        mesh = np.array(np.meshgrid(*grids)).reshape(len(joints), -1).T
        return np.array([np.diag(crane.mass_matrix(np.ascontiguousarray(th), g))
                         for th in mesh]).min(axis=0)

    def axis_drive(self, drive: PlantParameters, m0: float) -> PlantParameters:
        """
        One axis as its decentralised observer sees it.

        Inertia M0_j and no gravity of its own (gravity, friction and coupling are all in n_j, eq.
        22-24).
        """
        from dataclasses import replace

        return replace(drive, inertia=float(m0), keel_mass=1.0, cg_distance=0.01)

    def with_payload(self, factor: float) -> "CraneMechanics":
        return CraneMechanics(self.geometry.with_payload(factor))


@njit(cache=True)
def bias_torques(kind: int, mech: np.ndarray, cs, q: np.ndarray, w: np.ndarray,
                 heel: float) -> np.ndarray:
    """
    Return h(q, q_dot, heel) without friction and external torques [N*m], compiled.

    The keel: m g l sin(q - heel) + c_h q_dot |q_dot|; the crane: `crane.bias_torques`. `cs` the
    drives' constants (`dynamics.constants`), `mech` `Mechanics.packed()`.
    """
    if kind == KEEL:
        c = cs[0]
        out = np.empty(1)
        out[0] = c.gravity_moment * math.sin(q[0] - heel) + c.hydro_c * w[0] * abs(w[0])
        return out
    return crane.bias_torques(q, w, mech, heel)


@njit(cache=True)
def joint_accelerations(kind: int, mech: np.ndarray, theta: np.ndarray, omega: np.ndarray,
                        t: float,
                        torque: np.ndarray, friction: np.ndarray, stop: np.ndarray, cs,
                        heel: np.ndarray, impacts: np.ndarray, sea: np.ndarray,
                        acc: np.ndarray) -> None:
    """
    Return q_ddot of every joint from the drives' torques, written into acc [rad/s^2].

    The sea (`dynamics.sea_torque`) acts on the keel; a crane scenario has none (refused).
    """
    if kind == KEEL:
        acc[0] = dyn.keel_acceleration(theta[0], omega[0], t, torque[0], friction[0], stop[0],
                                       cs[0], heel, impacts, sea)
        return
    tau = torque - (friction - stop)
    roll = dyn.heel_angle(t, heel)
    force = dyn.external_torque(t, impacts)
    rhs = tau - crane.bias_torques(theta, omega, mech,
                                   roll) + force * crane.tip_height_gradient(theta, mech)
    sol = np.linalg.solve(crane.mass_matrix(theta, mech), rhs)
    for j in range(acc.shape[0]):
        acc[j] = sol[j]
