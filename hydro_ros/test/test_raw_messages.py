"""The loop's raw decoding gives, bit for bit, what rclpy's deserialization gives."""
import math
import struct

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from hydro_ros import raw_messages
from hydro_ros import ros_interface as ri

SPECIAL = [0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, 1.7976931348623157e308]


def bits(values) -> list[bytes]:
    return [struct.pack("<d", v) for v in values]


def xyzw(q) -> list[bytes]:
    return bits([q.x, q.y, q.z, q.w])


def random_values(rng, count: int) -> list[float]:
    return [float(v) for v in rng.normal(0, 10.0 ** rng.integers(-9, 9), count)]


@pytest.mark.parametrize("seed", range(40))
def test_joint_states_decode_to_the_same_stamp_names_and_doubles(seed):
    rng = np.random.default_rng(seed)
    count = int(rng.integers(0, 4))
    # names and frame ids of every length mod 4 and 8, so every alignment case comes up
    names = ["j" * int(rng.integers(0, 9)) for _ in range(count)]
    lengths = [int(rng.integers(0, count + 2)) for _ in range(3)]
    fields = [random_values(rng, n) for n in lengths]
    if seed % 5 == 0:
        fields[int(rng.integers(0, 3))] = SPECIAL
    msg = ri.joints_message(ri.stamp_of_step(int(rng.integers(0, 2**40)), 1e-3), names, *fields,
                            source="o" * int(rng.integers(0, 13)))
    data = serialize_message(msg)
    want, got = deserialize_message(data, JointState), raw_messages.joint_state(data)
    stamp = want.header.stamp
    assert (got.header.stamp.sec, got.header.stamp.nanosec) == (stamp.sec, stamp.nanosec)
    assert got.header.frame_id == want.header.frame_id and got.name == list(want.name)
    for field in ("position", "velocity", "effort"):
        assert bits(getattr(got, field)) == bits(getattr(want, field)), field
    assert ri.step_of_stamp(got.header.stamp, 1e-3) == ri.step_of_stamp(want.header.stamp, 1e-3)


@pytest.mark.parametrize("points", [0, 1, 2])
def test_a_reference_decodes_to_the_same_points(points):
    rng = np.random.default_rng(points)
    msg = ri.joints_reference(ri.stamp_of_step(12345, 1e-3), ["slew", "boom", "jib"],
                              rng.normal(size=(3, 3)).tolist())
    msg.points = [msg.points[0]] * points
    if points:          # one more point, with an effort and a time_from_start, to skip over
        msg.points.append(JointTrajectoryPoint(effort=[1.5]))
        msg.points[-1].time_from_start.sec = 7
    data = serialize_message(msg)
    want, got = deserialize_message(data, JointTrajectory), raw_messages.joint_trajectory(data)
    assert got.joint_names == list(want.joint_names) and len(got.points) == len(want.points)
    for p, q in zip(got.points, want.points):
        for field in ("positions", "velocities", "accelerations", "effort"):
            assert bits(getattr(p, field)) == bits(getattr(q, field))
    assert ([bits(r) for r in ri.joints_reference_values(got, 3)]
            == [bits(r) for r in ri.joints_reference_values(want, 3)])


@pytest.mark.parametrize("heel_deg, frame", [(14.0, ""), (-3.0, "imu"), (0.0, "imu_link_x")])
def test_an_imu_decodes_to_the_same_orientation_and_heel(heel_deg, frame):
    from sensor_msgs.msg import Imu

    msg = ri.heel_imu(ri.stamp_of_step(777, 1e-3), math.radians(heel_deg))
    msg.header.frame_id = frame
    msg.orientation.y, msg.orientation.z = 1e-3, -2e-3          # every component read in place
    msg.angular_velocity.x = 0.5
    data = serialize_message(msg)
    want, got = deserialize_message(data, Imu), raw_messages.imu(data)
    assert got.header.frame_id == frame and ri.step_of_stamp(got.header.stamp, 1e-3) == 777
    assert xyzw(got.orientation) == xyzw(want.orientation)
    assert bits([ri.heel_of(got)]) == bits([ri.heel_of(want)])


def test_a_clock_decodes_and_a_big_endian_message_is_refused():
    data = serialize_message(Clock(clock=ri.stamp_of_step(2**33 + 7, 1e-3)))
    got = raw_messages.clock(data)
    assert ri.step_of_stamp(got.clock, 1e-3) == 2**33 + 7
    with pytest.raises(ValueError, match="little-endian"):
        raw_messages.joint_state(b"\x00\x00" + data[2:])
