"""
Rigid-body mechanics of a knuckle-boom crane: slew, main boom and jib (paper eq. 3, 54).

Joint angles ``theta = [theta_1, theta_2, theta_3]`` [rad]: slew about the vertical axis,
main-boom elevation above the horizontal, jib angle relative to the main boom. The main
boom (a uniform rod of mass m2, length l2) is hinged on the slew axis; the jib (rod m3, l3)
at the boom tip; the payload is a point mass at the jib tip (hung close under the tip:
its swing is not modelled). The slew column adds a constant inertia about the vertical.

``M(theta) theta_ddot + h(theta, theta_dot) = tau`` (eq. 3) with, for this topology,

    M = diag-block(I_z(theta_2, theta_3), M_planar(theta_3))
    I_z = I_1 + (I_2 + M3 l2^2) c2^2 + 2 S3 l2 c2 c23 + I_3 c23^2
    M_planar = [[I_2 + M3 l2^2 + I_3 + 2 S3 l2 c3, I_3 + S3 l2 c3], [I_3 + S3 l2 c3, I_3]]

(``S2 = m2 l2/2``, ``I_2 = m2 l2^2/3`` about the boom foot; ``M3 = m3 + m_p``,
``S3 = m3 l3/2 + m_p l3``, ``I_3 = m3 l3^2/3 + m_p l3^2`` about the knuckle), and ``h`` the
Coriolis, centrifugal and gravity torques from the Lagrangian of that kinetic energy.
The end point (eq. 59) is the jib tip: ``r = l2 c2 + l3 c23``,
``(x, y, z) = (r cos theta_1, r sin theta_1, h0 + l2 s2 + l3 s23)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

JOINTS = ("slew", "boom", "jib")
GEOMETRY_UNITS = {"slew_inertia": "kg*m^2", "boom_mass": "kg", "boom_length": "m",
                  "jib_mass": "kg",
                  "jib_length": "m", "payload_mass": "kg", "pivot_height": "m", "gravity": "m/s^2"}
GEOMETRY_RANGES = {"slew_inertia": (0.0, 1e7), "boom_mass": (1.0, 1e5), "boom_length": (0.1, 50.0),
                   "jib_mass": (1.0, 1e5), "jib_length": (0.1, 50.0), "payload_mass": (0.0, 1e5),
                   "pivot_height": (0.0, 50.0), "gravity": (9.0, 10.0)}


@dataclass(frozen=True)
class CraneGeometry:
    """Masses [kg], lengths [m], slew inertia [kg*m^2] and gravity [m/s^2] of the crane."""

    slew_inertia: float
    boom_mass: float
    boom_length: float
    jib_mass: float
    jib_length: float
    payload_mass: float
    pivot_height: float
    gravity: float

    def with_payload(self, factor: float) -> "CraneGeometry":
        """Return the same crane with the payload mass times `factor` (a payload mismatch)."""
        return replace(self, payload_mass=self.payload_mass * factor)

    def packed(self) -> np.ndarray:
        """Return the form the compiled kernels take: [I1, S2, I2, M3, S3, I3, l2, l3, h0, g]."""
        m2, l2, m3, l3, mp = (self.boom_mass, self.boom_length, self.jib_mass, self.jib_length,
                              self.payload_mass)
        return np.array([self.slew_inertia, 0.5 * m2 * l2, m2 * l2 ** 2 / 3.0, m3 + mp,
                         0.5 * m3 * l3 + mp * l3,
                         m3 * l3 ** 2 / 3.0 + mp * l3 ** 2, l2, l3, self.pivot_height,
                         self.gravity])


@njit(cache=True)
def mass_matrix(theta: np.ndarray, g: np.ndarray) -> np.ndarray:
    """M(theta) of eq. 3 [kg*m^2], symmetric positive definite."""
    i1, _, i2, m3, s3, i3, l2 = g[0], g[1], g[2], g[3], g[4], g[5], g[6]
    c2, c3, c23 = math.cos(theta[1]), math.cos(theta[2]), math.cos(theta[1] + theta[2])
    m = np.zeros((3, 3))
    m[0, 0] = i1 + (i2 + m3 * l2 * l2) * c2 * c2 + 2.0 * s3 * l2 * c2 * c23 + i3 * c23 * c23
    m[1, 1] = i2 + m3 * l2 * l2 + i3 + 2.0 * s3 * l2 * c3
    m[1, 2] = i3 + s3 * l2 * c3
    m[2, 1] = m[1, 2]
    m[2, 2] = i3
    return m


@njit(cache=True)
def bias_torques(theta: np.ndarray, theta_dot: np.ndarray, g: np.ndarray,
                 roll: float = 0.0) -> np.ndarray:
    """
    h(theta, theta_dot) of eq. 3 [N*m]: Coriolis, centrifugal and gravity torques.

    `roll` [rad] tilts the deck about the slew's x axis (a ship's roll, quasi-static): gravity
    then has the deck component ``g sin(roll)`` along -y, so the potential energy is
    ``V = g (cos(roll) (A s2 + B s23) - sin(roll) s1 (A c2 + B c23))`` with
    ``A = S2 + M3 l2``, ``B = S3``, and h holds dV/dtheta.
    """
    _, s2, i2, m3, s3, i3, l2, _, _, grav = (g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7], g[8],
                                             g[9])
    t2, t23 = theta[1], theta[1] + theta[2]
    w1, w2, w3 = theta_dot[0], theta_dot[1], theta_dot[2]
    cr, sr = math.cos(roll), math.sin(roll)
    s1, c1 = math.sin(theta[0]), math.cos(theta[0])
    # partial derivatives of I_z
    d2 = -(i2 + m3 * l2 * l2) * math.sin(2.0 * t2) \
        - 2.0 * s3 * l2 * math.sin(2.0 * t2 + theta[2]) - i3 * math.sin(2.0 * t23)
    d3 = -2.0 * s3 * l2 * math.cos(t2) * math.sin(t23) - i3 * math.sin(2.0 * t23)
    k = s3 * l2 * math.sin(theta[2])
    reach = (s2 + m3 * l2) * math.cos(t2) + s3 * math.cos(t23)       # A c2 + B c23
    height = (s2 + m3 * l2) * math.sin(t2) + s3 * math.sin(t23)      # A s2 + B s23
    h = np.empty(3)
    h[0] = (d2 * w2 + d3 * w3) * w1 - grav * sr * c1 * reach
    h[1] = -k * (2.0 * w2 * w3 + w3 * w3) - 0.5 * d2 * w1 * w1 \
        + grav * (cr * reach + sr * s1 * height)
    h[2] = k * w2 * w2 - 0.5 * d3 * w1 * w1 + grav * s3 * (cr * math.cos(t23) + sr * s1
                                                           * math.sin(t23))
    return h


@njit(cache=True)
def tip_height_gradient(theta: np.ndarray, g: np.ndarray) -> np.ndarray:
    """
    dz_tip/dtheta [m/rad].

    A vertical force F at the jib tip acts as the joint torques F dz/dtheta.
    """
    l2, l3 = g[6], g[7]
    c23 = math.cos(theta[1] + theta[2])
    out = np.empty(3)
    out[0] = 0.0
    out[1] = l2 * math.cos(theta[1]) + l3 * c23
    out[2] = l3 * c23
    return out


@njit(cache=True)
def end_point(theta: np.ndarray, g: np.ndarray) -> np.ndarray:
    """(x, y, z) of the jib tip [m] (eq. 59), z from the ground under the slew axis."""
    l2, l3, h0 = g[6], g[7], g[8]
    r = l2 * math.cos(theta[1]) + l3 * math.cos(theta[1] + theta[2])
    return np.array([r * math.cos(theta[0]), r * math.sin(theta[0]),
                     h0 + l2 * math.sin(theta[1]) + l3 * math.sin(theta[1] + theta[2])])


def end_points(theta: np.ndarray, geometry: CraneGeometry) -> np.ndarray:
    """End points (steps, 3) [m] of joint angles (steps, 3)."""
    g = geometry.packed()
    return np.array([end_point(np.ascontiguousarray(row), g)
                     for row in np.asarray(theta, dtype=float)])


def kinetic_energy(theta: np.ndarray, theta_dot: np.ndarray, geometry: CraneGeometry) -> float:
    """0.5 theta_dot' M theta_dot [J]."""
    m = mass_matrix(np.asarray(theta, dtype=float), geometry.packed())
    return 0.5 * float(theta_dot @ m @ theta_dot)


def potential_energy(theta: np.ndarray, geometry: CraneGeometry, roll: float = 0.0) -> float:
    """
    Compute the gravitational potential energy of boom, jib and payload [J].

    It is taken above the boom foot, with the deck rolled by `roll` [rad] (see `bias_torques`).
    """
    g = geometry.packed()
    s2, m3, s3, l2 = g[1], g[3], g[4], g[6]
    height = (s2 + m3 * l2) * math.sin(theta[1]) + s3 * math.sin(theta[1] + theta[2])
    reach = (s2 + m3 * l2) * math.cos(theta[1]) + s3 * math.cos(theta[1] + theta[2])
    return geometry.gravity * (math.cos(roll) * height - math.sin(roll) * math.sin(theta[0])
                               * reach)
