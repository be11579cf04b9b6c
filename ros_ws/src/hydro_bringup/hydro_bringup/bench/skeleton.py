"""
The suite's skeleton: the same nodes, topics, types, QoS and fan-out per step, doing no work.

The fair floor of the DDS loop (`make bench`): a skeleton plant publishes, for every step,
what the plant publishes (/clock, joint_states, pressure_a, pressure_b and valve_flow per
joint, heel, truth, with the scenario's joint names and array sizes) when the command of
its step comes in; the skeleton trajectory node answers /clock with a reference; the
skeleton observers take joint_states and valve_command (the inactive one also estimate)
and the active one answers with an estimate; the skeleton controller waits for
joint_states, reference and estimate of a step (the suite's StampSync) and answers with
valve_command; with the suite's heel inputs (NEC's observer with known_bias, a law in
HEEL_LAWS). Each message is built once and restamped, no numerics, and the subscriptions
decode the serialized bytes as the suite's do (ros_interface.subscribe). The launcher runs
them exactly as the suite (`SuiteConfig(node_classes=NODE_CLASSES)`: same processes, same
--compose, the same monitor and start handshake), each through `hydro_bringup container`.

In both modes (`mode`): the skeleton plant steps as the plant does, through the plant's own
stepping (hydro_ros.lockstep.LockstepStepping: lockstep on the command of its step, realtime on
a timer of the control period), and reports what the plant reports on /diagnostics (steps,
late commands, command timeouts after the first second, the loop latency's p50 and p99); in
realtime the subscriptions keep the newest sample only and the observers and the controller
answer each measurement with the newest of their other inputs, as the suite's do. The realtime
floor (`make bench`, `realtime_floor`) is this skeleton at 1 kHz.
"""
from __future__ import annotations

from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure, Imu, JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from hydro_ros import ros_interface as ri
from hydro_ros.lockstep import LockstepStepping, LoopLatency
from hydro_plant.scenario import resolve

# the suite's nodes (executables) -> their skeletons (node classes the container loads):
# `SuiteConfig(node_classes=NODE_CLASSES)` runs the skeleton in the suite's place
NODE_CLASSES = {executable: f"{__name__}:{name}" for executable, name in (
    ("plant_node", "SkeletonPlant"), ("trajectory_node", "SkeletonTrajectory"),
    ("nec_observer", "SkeletonNECObserver"), ("bilinear_observer", "SkeletonBilinearObserver"),
    ("nec_controller", "SkeletonController"))}


class _Skeleton(Node):
    """A node that takes the parameters its suite node takes (declared from the overrides)."""

    def __init__(self, name: str, **node_options) -> None:
        super().__init__(name, allow_undeclared_parameters=True,
                         automatically_declare_parameters_from_overrides=True, **node_options)
        self.scenario = resolve(self.get_parameter_or("scenario").value or "nominal")
        self.period = self.scenario.control_period
        self.mode = self.get_parameter_or("mode").value or "lockstep"
        self.qos = ri.subscription_qos(self.mode)
        self.names = self.scenario.joint_names
        self.pub_diag = self.create_publisher(ri.DiagnosticArray, ri.DIAGNOSTICS, 10)
        self.create_timer(1.0, self._publish_diagnostics)
        self.diagnostics_name = f"hydro_skeleton: {self.get_name()}"

    def joints(self, names: list[str], source: str = "") -> JointState:
        zeros = [0.0] * len(names)
        return ri.joints_message(ri.stamp_of_step(0, self.period), names, zeros, zeros, zeros,
                                 source=source)

    def values(self) -> dict:
        return {}

    def _publish_diagnostics(self) -> None:
        self.pub_diag.publish(ri.diagnostics(self, self.diagnostics_name, ri.OK, "skeleton",
                                             self.values()))


class SkeletonPlant(_Skeleton):
    """Publishes the plant's messages of a step, stepping as the plant does (both modes)."""

    def __init__(self, **node_options) -> None:
        super().__init__("plant", **node_options)
        self.diagnostics_name = "hydro_plant: plant"
        duration = self.get_parameter_or("duration").value or self.scenario.duration
        self.steps = 0
        self.stamp = ri.stamp_of_step(0, self.period)
        self.msg_clock = Clock(clock=self.stamp)
        self.msg_joints = self.joints(self.names)
        self.msg_truth = self.joints(self.names + [f"{n}_chamber_{c}" for n in self.names
                                                   for c in "ab"])
        self.per_joint = [(FluidPressure(), FluidPressure(), Vector3Stamped())
                          for _ in self.names]
        self.msg_heel = ri.heel_imu(self.stamp, 0.0)
        for name, msgs in zip(self.names, self.per_joint):
            for msg in msgs:
                msg.header.frame_id = name
        for msg in (self.msg_joints, self.msg_truth, self.msg_heel,
                    *(m for msgs in self.per_joint for m in msgs)):
            msg.header.stamp = self.stamp
        q = ri.LOOP_PUBLISHER_QOS
        self.pub_clock = self.create_publisher(Clock, ri.CLOCK, q)
        self.pub_joints = self.create_publisher(JointState, ri.JOINT_STATES, q)
        self.pub_a = self.create_publisher(FluidPressure, ri.PRESSURE_A, q)
        self.pub_b = self.create_publisher(FluidPressure, ri.PRESSURE_B, q)
        self.pub_flow = self.create_publisher(Vector3Stamped, ri.VALVE_FLOW, q)
        self.pub_heel = self.create_publisher(Imu, ri.HEEL, q)
        self.pub_truth = self.create_publisher(JointState, ri.TRUTH, q)
        ri.subscribe(self, JointState, ri.VALVE_COMMAND, self._on_command, self.qos)
        self.create_service(Trigger, "~/start", self._on_start)
        command_wait = self.get_parameter_or("command_wait").value or 1.0
        self.stepping = LockstepStepping(
            self, self._advance, final_step=int(round(duration / self.period)),
            period=self.period, null_command=0.0, command_wait=command_wait,
            command_timeout=self.get_parameter_or("command_timeout").value or 0.05,
            holding=bool(self.get_parameter_or("hold").value), mode=self.mode,
            timeout_log=ri.BurstLog(self.get_logger(), "command timeouts (valves at null)"))
        self.latency = LoopLatency()
        if self.mode == "realtime":
            self.create_timer(self.period, self.stepping.tick)
        else:
            self.create_timer(min(max(command_wait / 4, 0.002), 0.05), self.stepping.watch)
        self.create_timer(self.get_parameter_or("resend_period").value or 0.5, self._publish)
        self._publish()

    def _on_start(self, request, response):
        response.success, response.message = True, self.stepping.start()
        return response

    def _on_command(self, msg: JointState) -> None:
        step = ri.step_of_stamp(msg.header.stamp, self.period)
        self.latency.command_in(step)
        self.stepping.accept(step, 0.0)

    def _advance(self, command: float) -> None:
        self.steps += 1
        self.latency.measurement_out(self.steps)
        self._publish()

    def _publish(self) -> None:
        ri.set_stamp(self.stamp, self.steps, self.period)
        self.pub_clock.publish(self.msg_clock)
        self.pub_joints.publish(self.msg_joints)
        for msg_a, msg_b, flow in self.per_joint:
            self.pub_a.publish(msg_a)
            self.pub_b.publish(msg_b)
            self.pub_flow.publish(flow)
        self.pub_heel.publish(self.msg_heel)
        self.pub_truth.publish(self.msg_truth)

    def values(self) -> dict:
        st = self.stepping
        return {"steps": self.steps, "late_commands": st.late, "command_timeouts": st.timeouts,
                "command_timeouts_after_startup": st.timeouts_after_startup,
                "rejected_commands": 0, "steps_without_command": st.missing,
                **self.latency.diagnostic_values()}


class SkeletonTrajectory(_Skeleton):
    """Answers /clock with the reference of its step."""

    def __init__(self, **node_options) -> None:
        super().__init__("trajectory_node", **node_options)
        self.msg = ri.joints_reference(ri.stamp_of_step(0, self.period), self.names,
                                       [(0.0, 0.0, 0.0)] * len(self.names))
        self.pub = self.create_publisher(JointTrajectory, ri.REFERENCE, ri.LOOP_PUBLISHER_QOS)
        ri.subscribe(self, Clock, ri.CLOCK, self._on_clock, self.qos)

    def _on_clock(self, msg: Clock) -> None:
        ri.set_stamp(self.msg.header.stamp, ri.step_of_stamp(msg.clock, self.period), self.period)
        self.pub.publish(self.msg)


class SkeletonObserver(_Skeleton):
    """
    The active one answers measurement k and command k-1 with estimate k.

    NEC's observer with known_bias waits for the heel of step k too, as the suite's does
    (lockstep); realtime answers each measurement at once, as the suite's does.
    """

    kind = "nec"

    def __init__(self, **node_options) -> None:
        from hydro_observer.factory import takes_known_bias

        super().__init__(f"skeleton_{self.kind}_observer", **node_options)
        self.active = (self.get_parameter_or("autostart").value or "active") == "active"
        self.msg = self.joints(self.names, source=self.get_name())
        self.pub = self.create_publisher(JointState, ri.ESTIMATE, ri.LOOP_PUBLISHER_QOS)
        lockstep = self.mode == "lockstep"
        topics = [ri.JOINT_STATES]
        ri.subscribe(self, JointState, ri.JOINT_STATES,
                     lambda m: self.sync.add(ri.JOINT_STATES, self.step_of(m), m), self.qos)
        if takes_known_bias(self.kind, self.scenario):
            topics += [ri.HEEL] if lockstep else []
            ri.subscribe(self, Imu, ri.HEEL, lambda m: self.sync.add(ri.HEEL, self.step_of(m), m)
                         if lockstep else None, self.qos)
        self.sync = ri.StampSync(topics, self._on_measurement, self._on_resend)
        ri.subscribe(self, JointState, ri.VALVE_COMMAND, self._on_command, self.qos)
        if not self.active:
            ri.subscribe(self, JointState, ri.ESTIMATE, lambda m: None, self.qos)
        self.measured = self.commanded = self.answered = -1

    def step_of(self, msg) -> int:
        return ri.step_of_stamp(msg.header.stamp, self.period)

    def _on_resend(self, step: int) -> None:
        if self.active and step == self.answered:
            self.pub.publish(self.msg)               # a resend: answer it again

    def _on_measurement(self, step: int, msgs: dict) -> None:
        self.measured = step
        self._answer()

    def _on_command(self, msg) -> None:
        self.commanded = self.step_of(msg)
        self._answer()

    def _answer(self) -> None:
        """Estimate k once measurement k and command k-1 are in (realtime: measurement k)."""
        step = self.measured
        commanded = self.commanded >= step - 1 or step == 0 or self.mode != "lockstep"
        if self.active and step > self.answered and commanded:
            self.answered = step
            ri.set_stamp(self.msg.header.stamp, step, self.period)
            self.pub.publish(self.msg)


class SkeletonNECObserver(SkeletonObserver):
    kind = "nec"


class SkeletonBilinearObserver(SkeletonObserver):
    kind = "bilinear"


class SkeletonController(_Skeleton):
    """
    Answers joint_states, reference, estimate (and heel, for a law that reads it) of step k.

    Realtime: answers each joint_states at once (the others as they are), as the suite's does.
    """

    def __init__(self, **node_options) -> None:
        from hydro_controller.laws import HEEL_LAWS

        super().__init__("nec_controller", **node_options)
        self.diagnostics_name = "hydro_controller: nec_controller"
        self.msg = self.joints([f"{n}_valve" for n in self.names],
                               source=self.get_parameter_or("active_observer").value or "")
        self.pub = self.create_publisher(JointState, ri.VALVE_COMMAND, ri.LOOP_PUBLISHER_QOS)
        topics = [(ri.JOINT_STATES, JointState), (ri.REFERENCE, JointTrajectory),
                  (ri.ESTIMATE, JointState)]
        if (self.get_parameter_or("law").value or "nec") in HEEL_LAWS:
            topics.append((ri.HEEL, Imu))
        synced = [t for t, _ in topics] if self.mode == "lockstep" else [ri.JOINT_STATES]
        self.sync = ri.StampSync(synced, self._on_inputs, self._on_inputs)
        for topic, kind in topics:
            ri.subscribe(self, kind, topic, lambda m, t=topic: self.sync.add(
                t, ri.step_of_stamp(m.header.stamp, self.period), m) if t in synced else None,
                self.qos)

    def _on_inputs(self, step: int, msgs: dict | None = None) -> None:
        ri.set_stamp(self.msg.header.stamp, step, self.period)
        self.pub.publish(self.msg)
