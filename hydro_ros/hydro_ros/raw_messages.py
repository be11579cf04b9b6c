"""
Decode the loop's serialized messages (CDR, little endian) without building rosidl objects.

A subscription that deserializes builds a rosidl message per delivery: the message, its
Header and Time (twice: once by the constructor, once for the field), each constructor
importing its field types. The loop's hot subscriptions take the serialized bytes instead
(rclpy `raw=True`) and decode them here into light objects with the same field names the
nodes read (`header.stamp.sec/.nanosec`, `header.frame_id`, `name`, `position`, ...), so
the node code is the same for both. Values are read as the IEEE doubles that were sent:
bit for bit what deserialization gives (tested against rclpy's deserialize_message).

CDR (XCDR1, as rmw_fastrtps writes for ROS 2): a 4-byte encapsulation header, then the
fields in order, each aligned to its size counted from the end of that header; a string
is a uint32 length (with its NUL) and the bytes; a sequence a uint32 count and its items.
"""
from __future__ import annotations

import struct

_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_CDR_LE = b"\x00\x01"    # the encapsulation of little-endian XCDR1 (0x00 0x00: big endian)


class Stamp:
    __slots__ = ("sec", "nanosec")

    def __init__(self, sec: int, nanosec: int) -> None:
        self.sec, self.nanosec = sec, nanosec


class Header:
    __slots__ = ("stamp", "frame_id")

    def __init__(self, stamp: Stamp, frame_id: str) -> None:
        self.stamp, self.frame_id = stamp, frame_id


class JointState:
    """sensor_msgs/JointState as the nodes read it."""

    __slots__ = ("header", "name", "position", "velocity", "effort")


class JointTrajectoryPoint:
    __slots__ = ("positions", "velocities", "accelerations", "effort")


class JointTrajectory:
    """trajectory_msgs/JointTrajectory as the nodes read it (time_from_start left out)."""

    __slots__ = ("header", "joint_names", "points")


class Clock:
    """rosgraph_msgs/Clock."""

    __slots__ = ("clock",)


class Quaternion:
    __slots__ = ("x", "y", "z", "w")


class Imu:
    """sensor_msgs/Imu as the nodes read it: the header and the orientation."""

    __slots__ = ("header", "orientation")


# Imu after its header: orientation (4), its covariance (9), angular velocity (3) and its
# covariance (9), linear acceleration (3) and its covariance (9): doubles, fixed sizes
_IMU_DOUBLES = struct.Struct("<37d")


class _Reader:
    """Reads CDR fields from `data`, aligned from the end of the encapsulation header."""

    __slots__ = ("data", "at")

    def __init__(self, data: bytes) -> None:
        if data[:2] != _CDR_LE:
            raise ValueError("not a little-endian XCDR1 message")
        self.data, self.at = data, 4

    def align(self, size: int) -> None:
        self.at += -(self.at - 4) % size

    def u32(self) -> int:
        self.align(4)
        (value,) = _U32.unpack_from(self.data, self.at)
        self.at += 4
        return value

    def header(self) -> Header:
        self.align(4)
        sec, nanosec = _STAMP.unpack_from(self.data, self.at)
        self.at += 8
        return Header(Stamp(sec, nanosec), self.string())

    def string(self) -> str:
        size = self.u32()
        text = self.data[self.at:self.at + size - 1].decode() if size else ""
        self.at += size
        return text

    def strings(self) -> list[str]:
        return [self.string() for _ in range(self.u32())]

    def doubles(self) -> tuple[float, ...]:
        count = self.u32()
        if not count:
            return ()
        self.align(8)
        values = struct.unpack_from(f"<{count}d", self.data, self.at)
        self.at += 8 * count
        return values


_DOUBLES = {n: struct.Struct(f"<{n}d") for n in range(1, 17)}


def joint_state(data: bytes) -> JointState:
    """
    Decode a serialized sensor_msgs/JointState.

    The loop's most frequent message (8 deliveries per step composed): one function with the
    reader inlined (the same steps as _Reader), as method calls cost more than the decoding.
    """
    if data[:2] != _CDR_LE:
        raise ValueError("not a little-endian XCDR1 message")
    unpack = _U32.unpack_from
    msg = JointState()
    sec, nanosec = _STAMP.unpack_from(data, 4)
    (size,) = unpack(data, 12)
    msg.header = Header(Stamp(sec, nanosec), data[16:15 + size].decode() if size else "")
    at = 16 + size
    at += -(at - 4) % 4
    (count,) = unpack(data, at)
    at += 4
    names = []
    for _ in range(count):
        at += -(at - 4) % 4
        (size,) = unpack(data, at)
        names.append(data[at + 4:at + 3 + size].decode() if size else "")
        at += 4 + size
    msg.name = names
    fields = []
    for _ in range(3):
        at += -(at - 4) % 4
        (count,) = unpack(data, at)
        at += 4
        if count:
            at += -(at - 4) % 8
            doubles = _DOUBLES.get(count) or struct.Struct(f"<{count}d")
            fields.append(doubles.unpack_from(data, at))
            at += 8 * count
        else:
            fields.append(())
    msg.position, msg.velocity, msg.effort = fields
    return msg


def joint_trajectory(data: bytes) -> JointTrajectory:
    """Decode a serialized trajectory_msgs/JointTrajectory (each point without its time)."""
    r, msg = _Reader(data), JointTrajectory()
    msg.header = r.header()
    msg.joint_names = r.strings()
    msg.points = []
    for _ in range(r.u32()):
        point = JointTrajectoryPoint()
        point.positions, point.velocities = r.doubles(), r.doubles()
        point.accelerations, point.effort = r.doubles(), r.doubles()
        r.align(4)
        r.at += 8                                  # time_from_start: int32 sec, uint32 nanosec
        msg.points.append(point)
    return msg


def imu(data: bytes) -> Imu:
    """Decode a serialized sensor_msgs/Imu (the orientation; the rest is read over)."""
    r, msg = _Reader(data), Imu()
    msg.header = r.header()
    r.align(8)
    q = Quaternion()
    q.x, q.y, q.z, q.w = _IMU_DOUBLES.unpack_from(r.data, r.at)[:4]
    msg.orientation = q
    return msg


def clock(data: bytes) -> Clock:
    """Decode a serialized rosgraph_msgs/Clock."""
    r, msg = _Reader(data), Clock()
    msg.clock = Stamp(*_STAMP.unpack_from(r.data, r.at))
    return msg


def stamp_step_of_cdr(data: bytes, period: float) -> int:
    """
    Return the step of a serialized message that starts with std_msgs/Header.

    CDR: 4-byte encapsulation, then stamp.sec int32 and stamp.nanosec uint32, little endian.
    """
    sec, nanosec = struct.unpack_from("<iI", data, 4)
    return int(round((sec * 1_000_000_000 + nanosec) / (period * 1e9)))
