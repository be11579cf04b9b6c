"""
Single-joint messages the tests publish and read (a valve command, a reference).

Test helpers only: the suite's nodes build their messages with hydro_ros.ros_interface.
"""
from __future__ import annotations

from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from hydro_ros.ros_interface import JOINT, joint_state


def first(values) -> float:
    """
    Return the first entry of a message's array field, NaN when it is empty.

    A malformed message is rejected as not finite, never an exception in a callback.
    """
    return float(values[0]) if len(values) else float("nan")


def command(stamp: Time, volts: float, source: str = "") -> JointState:
    """
    Return the valve command.

    header.frame_id names the observer whose estimate it was computed from ("" when none was used:
    a law without observer, or the valve at null for safety).
    """
    msg = joint_state(stamp, float("nan"), float("nan"), volts, name="keel_valve")
    msg.header.frame_id = source
    return msg


def command_volts(msg: JointState) -> float:
    """Return the valve voltage of a command message, NaN if it has none."""
    return first(msg.effort)


def reference(stamp: Time, angle: float, speed: float, acceleration: float) -> JointTrajectory:
    msg = JointTrajectory()
    msg.header.stamp = stamp
    msg.joint_names = [JOINT]
    point = JointTrajectoryPoint()
    point.positions, point.velocities, point.accelerations = ([float(angle)], [float(speed)],
                                                              [float(acceleration)])
    msg.points = [point]
    return msg
