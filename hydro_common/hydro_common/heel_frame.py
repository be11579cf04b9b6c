"""
The heel as an IMU gives it: a roll about the boat's x axis, as an orientation quaternion.

Shared by the plant's heel sensor (which rounds its reading through this quaternion) and the
nodes that put it in or take it out of a sensor_msgs/Imu: one convention, written once.
"""
from __future__ import annotations

import math


def heel_orientation(heel: float) -> tuple[float, float]:
    """Return the IMU orientation quaternion (x, w) of a roll `heel` about x [rad]."""
    return math.sin(0.5 * heel), math.cos(0.5 * heel)


def heel_of_orientation(x: float, w: float) -> float:
    """Return the roll about x [rad] of an IMU orientation quaternion (x, w)."""
    return 2.0 * math.atan2(x, w)
