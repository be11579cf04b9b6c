"""
The suite's ROS interface in one place: topics, types, QoS, stamps, conversions, helpers.

Every node of the suite uses these, so a topic's meaning and units are defined once.
All topic names are relative (a namespace or remap moves them) except /clock and
/diagnostics. Every message of control step k carries the sim time t_k = k T in its
header stamp; nodes act on the stamp, never on arrival order (docs/DESIGN.md §6).
"""
from __future__ import annotations

import struct

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure, Imu, JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

# the nodes' lockstep bookkeeping, ROS-free (hydro_ros.lockstep), here for the nodes' use
from hydro_common.heel_frame import heel_of_orientation, heel_orientation

from . import raw_messages
from .lockstep import BurstLog, StampSync  # noqa: F401
from .publisher_guard import Publisher, PublisherGuard, qualified
from .roster import (CLOCK, ESTIMATE, HEEL, JOINT_STATES, PRESSURE_A, PRESSURE_B,  # noqa: F401
                     PUBLISHER_OF, REFERENCE, TRUTH, VALVE_COMMAND, VALVE_FLOW)

_RAW_DECODERS = {JointState: raw_messages.joint_state, Imu: raw_messages.imu,
                 JointTrajectory: raw_messages.joint_trajectory, Clock: raw_messages.clock}

JOINT = "keel_cant"

# topic -> (type, meaning); the interface table of docs/nodes.md is this list (the names, and who
# publishes each, `roster`)
# JointState: q [rad], omega [rad/s], motor torque [N*m] (every joint of an arm): JOINT_STATES
# FluidPressure: chamber A, B absolute [Pa]: PRESSURE_A, PRESSURE_B
# Vector3Stamped: x Q_A, y Q_B [m^3/s], z spool [1]: VALVE_FLOW
# Imu: orientation = the MEASURED boat roll (heel) quaternion (sensors.HeelSensor): HEEL
# JointState: true q, omega, n [N*m]; chamber gauge pressures [Pa]; then the true heel [rad]: TRUTH
# JointState: effort[j] = joint j's valve voltage [V]; frame_id = observer used: VALVE_COMMAND
# JointState: q_hat, omega_hat, n_hat [N*m]; frame_id = observer node: ESTIMATE
# JointTrajectory: one point, q_d, q_dot_d, q_ddot_d: REFERENCE
TRUTH_HEEL = "heel"                # the truth's last name: position = the true heel [rad]
DIAGNOSTICS = "/diagnostics"
GUARD_PERIOD = 0.1                 # s of wall time between two looks at the graph
# s a publisher of a node the graph does not know by name yet is not yet foreign (every guard
# but the plant's on its commands, which is strict): the suite's own nodes in other processes
UNKNOWN_GRACE = 1.0
FULL_LOOK_EVERY = 5                # polls: who publishes, even when no count changed

# Reliable, deep queues: lockstep never drops a step (a subscriber keeps 1 s at 1 kHz).
LOOP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
# The loop's publishers keep 10 s at 1 kHz: a reliable KEEP_LAST writer overwrites what a
# lagging subscriber has not taken, and with 1000 the 1 kHz soak's bag lost 1.7 % of every
# topic at load 2-4 (the recorder's KEEP_ALL subscription fell more than 1 s behind). Only
# the writers: a 10 s queue in a subscription (an inactive observer's) is a 10 s backlog to
# work through when it is swapped in. It costs no memory until used.
LOOP_PUBLISHER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
# Realtime subscriptions keep only the newest sample: a node that fell behind acts on the
# present, not on a backlog (which would only grow the loop latency).
REALTIME_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)


def subscribe(node, kind, topic: str, callback, qos):
    """
    Subscribe to one of the loop's topics, decoding its serialized bytes (raw_messages).

    JointState, Imu, JointTrajectory and Clock arrive as light objects with the fields the nodes
    read, never as rosidl messages (no constructors per delivery); other types as usual. A
    message that does not decode (not little-endian XCDR1) is dropped.
    """
    decode = _RAW_DECODERS.get(kind)
    if decode is None:
        return node.create_subscription(kind, topic, callback, qos)

    def on_bytes(data: bytes) -> None:
        try:
            msg = decode(data)
        except (ValueError, struct.error, UnicodeDecodeError):
            return
        callback(msg)
    return node.create_subscription(kind, topic, on_bytes, qos, raw=True)


def subscription_qos(mode: str) -> QoSProfile:
    """Return the QoS of the loop's subscriptions in a mode (publishers: LOOP_PUBLISHER_QOS)."""
    return REALTIME_QOS if mode == "realtime" else LOOP_QOS


def stamp_of_step(step: int, control_period: float) -> Time:
    ns = step * int(round(control_period * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def set_stamp(stamp: Time, step: int, control_period: float) -> Time:
    """
    Set a reused stamp to t_k = k T in place; returns it.

    The hot path reuses its messages (and one stamp shared by them): a message built anew costs
    rosidl's constructors (Header, Time) on every publish.
    """
    ns = step * int(round(control_period * 1e9))
    stamp.sec, stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    return stamp


def step_of_stamp(stamp: Time, control_period: float) -> int:
    """Return the control step k whose sim time t_k = k T the stamp carries."""
    ns = stamp.sec * 1_000_000_000 + stamp.nanosec
    return int(round(ns / (control_period * 1e9)))


def joint_state(stamp: Time, position: float, velocity: float, effort: float,
                name: str = JOINT) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = [name]
    msg.position, msg.velocity, msg.effort = [float(position)], [float(velocity)], [float(effort)]
    return msg


def fluid_pressure(stamp: Time, absolute_pa: float, variance: float,
                   joint: str = JOINT) -> FluidPressure:
    """Return a chamber pressure of `joint` (header.frame_id), absolute [Pa]."""
    msg = FluidPressure()
    msg.header.stamp = stamp
    msg.header.frame_id = joint
    msg.fluid_pressure, msg.variance = float(absolute_pa), float(variance)
    return msg


def valve_flow(stamp: Time, flow_a: float, flow_b: float, spool: float,
               joint: str = JOINT) -> Vector3Stamped:
    """Port flows [m^3/s] and spool [1] of `joint`'s valve (header.frame_id)."""
    msg = Vector3Stamped()
    msg.header.stamp = stamp
    msg.header.frame_id = joint
    msg.vector.x, msg.vector.y, msg.vector.z = float(flow_a), float(flow_b), float(spool)
    return msg


def heel_imu(stamp: Time, heel: float, orientation: tuple[float, float] | None = None) -> Imu:
    """
    Return the boat's roll as an IMU orientation (rotation about x).

    `orientation` (x, w), when given, is sent as it is (the plant's measured quaternion, so
    that `heel_of` gives the plant's measured heel to the last bit); else that of `heel`
    [rad]. Other fields unknown (-1 covariance).
    """
    msg = Imu()
    msg.header.stamp = stamp
    set_heel(msg, heel, orientation)
    msg.angular_velocity_covariance[0] = -1.0
    msg.linear_acceleration_covariance[0] = -1.0
    return msg


def set_heel(msg: Imu, heel: float, orientation: tuple[float, float] | None = None) -> None:
    """Set an IMU message's orientation in place: `orientation` (x, w), else `heel`'s [rad]."""
    msg.orientation.x, msg.orientation.w = orientation or heel_orientation(heel)


def heel_of(msg: Imu) -> float:
    """Return the roll about x of an IMU message [rad]."""
    return heel_of_orientation(msg.orientation.x, msg.orientation.w)


def joints_message(stamp: Time, names: list[str], position, velocity, effort,
                   source: str = "") -> JointState:
    """Return a JointState with one entry per joint (arrays in the order of `names`)."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = source
    msg.name = list(names)
    msg.position, msg.velocity, msg.effort = ([float(v) for v in values]
                                              for values in (position, velocity, effort))
    return msg


def padded(values, count: int) -> list[float]:
    """Return the first `count` values, NaN where the field is short."""
    if len(values) == count:
        return list(values)
    values = list(values)[:count]
    return values + [float("nan")] * (count - len(values))


def joints_values(msg: JointState, count: int) -> tuple[list[float], list[float], list[float]]:
    """
    Return (position, velocity, effort) of the first `count` entries, NaN where a field is short.

    A malformed message is then rejected as not finite, never an exception in a callback.
    """
    return padded(msg.position, count), padded(msg.velocity, count), padded(msg.effort, count)


def joints_reference(stamp: Time, names: list[str], refs) -> JointTrajectory:
    """One trajectory point for every joint; `refs` rows are (q_d, q_dot_d, q_ddot_d)."""
    msg = JointTrajectory()
    msg.header.stamp = stamp
    msg.joint_names = list(names)
    point = JointTrajectoryPoint()
    point.positions = [float(r[0]) for r in refs]
    point.velocities = [float(r[1]) for r in refs]
    point.accelerations = [float(r[2]) for r in refs]
    msg.points = [point]
    return msg


def joints_reference_values(msg: JointTrajectory, count: int) -> list[tuple[float, float, float]]:
    """(q_d, q_dot_d, q_ddot_d) per joint of the first point (NaN where missing)."""
    nan = float("nan")
    if not msg.points:
        return [(nan, nan, nan)] * count
    p = msg.points[0]
    if min(len(p.positions), len(p.velocities), len(p.accelerations)) >= count:
        return list(zip(map(float, p.positions[:count]), map(float, p.velocities[:count]),
                        map(float, p.accelerations[:count])))
    get = lambda values, i: float(values[i]) if i < len(values) else nan   # noqa: E731
    return [(get(p.positions, i), get(p.velocities, i), get(p.accelerations, i))
            for i in range(count)]


def declare(node, name: str, default, description: str, low: float | None = None,
            high: float | None = None,
            read_only: bool = False):
    """Declare a parameter with a descriptor (and range); returns its value."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if low is not None and isinstance(default, float):
        desc.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                        to_value=float(high))]
    elif low is not None and isinstance(default, int) and not isinstance(default, bool):
        desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
    return node.declare_parameter(name, default, desc).value


def declare_from_schema(node, key: str, value, schema: tuple, description: str):
    """
    Declare a tunable parameter `key` with its schema's range and text.

    `value` is the default (the scenario's); `schema` is its entry (type, default, low, high)
    in the scenario's schema and `description` what it means with its unit
    (`hydro_plant.scenario.parameter_schema`): written once, for the scenario files and the
    nodes alike.
    """
    kind, _, low, high = schema
    ranged = kind is float or kind is int
    return declare(node, key, kind(value), description,
                   low if ranged else None, high if ranged else None)


def graph_publishers(node, resolved: str) -> list[Publisher]:
    """Return the graph's publishers on a resolved topic (node, namespace, endpoint GID)."""
    return [Publisher(resolved, qualified(i.node_name, i.node_namespace),
                      bytes(i.endpoint_gid).hex())
            for i in node.get_publishers_info_by_topic(resolved)]


class GraphGuard:
    """
    A node's stray-publisher guard on the ROS graph (hydro_ros.publisher_guard).

    `inputs`: topic as the node names it (expanded and remapped here) -> the node names
    allowed to publish on it (relative names resolve in the node's namespace), None for any
    node (each name once); default: the suite's publisher (PUBLISHER_OF). A timer looks at
    every input's publisher count every `period` s and who they are when it changed (and
    every FULL_LOOK_EVERY-th time; `get_publishers_info_by_topic`, ~25 us);
    `topic_clear(topic)` is the cheap per-message check: it looks again at once when the
    topic's publisher count changed since the last look (`publisher_count`, ~4 us).
    Appearing and leaving foreign publishers are logged (error, warning), and
    `on_change(clear)` is called (clear: no input has a foreign publisher now).
    `unknown_grace` [s]: see hydro_ros.publisher_guard (0: strict, the plant's).
    """

    def __init__(self, node, inputs, period: float = GUARD_PERIOD, on_change=None,
                 unknown_grace: float = 0.0) -> None:
        self.node, self.on_change = node, on_change
        namespace = node.get_namespace()
        self.resolved = {topic: node.resolve_topic_name(topic) for topic in inputs}
        rules = {}
        for topic, allowed in inputs.items():
            if isinstance(allowed, str):
                allowed = [allowed]
            rules[self.resolved[topic]] = (None if allowed is None
                                           else {qualified(n, namespace) for n in allowed})
        self.guard = PublisherGuard(rules, self._log, unknown_grace=unknown_grace)
        self.counts = {t: -1 for t in rules}
        self.polls = -1
        self.poll()
        node.create_timer(period, self.poll)

    @classmethod
    def of_suite(cls, node, topics, on_change=None) -> "GraphGuard":
        """
        Return the guard of `topics` with the suite's publishers (PUBLISHER_OF).

        Declares the node's parameter `trusted_publishers`: node names (comma-separated)
        allowed on every one of the topics in place of the suite's (e.g. a test's probe
        playing the plant); empty, the default: the suite's.
        """
        trusted = declare(node, "trusted_publishers", "",
                          "node names (comma-separated) allowed to publish on every input in "
                          "place of the suite's; empty: the suite's", read_only=True)
        names = [n.strip() for n in trusted.split(",") if n.strip()]
        return cls(node, {t: names or PUBLISHER_OF[t] for t in topics}, on_change=on_change,
                   unknown_grace=UNKNOWN_GRACE)

    def refresh(self, resolved: str) -> bool:
        """Look at one topic's publishers now; return whether it has a foreign one."""
        self.counts[resolved] = self.publisher_count(resolved)
        return self.guard.check(resolved, graph_publishers(self.node, resolved))

    def publisher_count(self, resolved: str) -> int:
        """
        Return how many publishers a resolved topic has on the graph now.

        rcl's count straight from the node's handle: `Node.count_publishers` expands and
        validates the name first (~10 us of the ~14 per call here), which a resolved name
        does not need.
        """
        handle = self.node.handle
        with handle:
            return handle.get_count_publishers(resolved)

    def poll(self) -> None:
        """
        Look at the inputs' publishers (the timer's callback).

        Each topic's count every time; who they are when the count changed, while one is
        foreign or unknown, and every FULL_LOOK_EVERY-th time (a node leaving as another comes).
        """
        self.polls += 1
        full = self.polls % FULL_LOOK_EVERY == 0
        for resolved in self.counts:
            if (full or self.guard.foreign[resolved] or resolved in self.guard.pending_topics()
                    or self.publisher_count(resolved) != self.counts[resolved]):
                self.refresh(resolved)

    def topic_clear(self, resolved: str) -> bool:
        """Return whether a topic has no foreign publisher, looking again if its count changed."""
        if self.publisher_count(resolved) != self.counts[resolved]:
            self.refresh(resolved)
        return not self.guard.foreign[resolved]

    @property
    def clear(self) -> bool:
        return self.guard.clear

    def message(self) -> str:
        """Return the /diagnostics message while a foreign publisher is there."""
        return "FOREIGN PUBLISHER: " + self.guard.summary(self.guard.now_foreign())

    def diagnostic_values(self) -> dict[str, str]:
        """Return the /diagnostics values: the foreign publishers now and all those met."""
        return {"foreign_publishers": self.guard.summary(self.guard.now_foreign()) or "none",
                "foreign_publishers_seen": self.guard.seen_json()}

    def _log(self, appeared: list[Publisher], gone: list[Publisher]) -> None:
        logger = self.node.get_logger()
        if appeared:
            logger.error(f"foreign publisher(s) on my inputs: {self.guard.summary(appeared)}")
        if gone:
            logger.warning(f"foreign publisher(s) gone: {self.guard.summary(gone)}"
                           + ("" if not self.guard.clear else "; inputs clear again"))
        if self.on_change is not None:
            self.on_change(self.guard.clear)


def diagnostics(node, name: str, level: int, message: str, values: dict) -> DiagnosticArray:
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id=JOINT)
    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    arr = DiagnosticArray(status=[status])
    arr.header.stamp = node.get_clock().now().to_msg()
    return arr


OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)
