"""ROS 2 node: the control law of every axis of an arm, one valve command per joint per step.

Topics (one entry per joint, in the arm's order):
  in   joint_states   sensor_msgs/JointState           q [rad], omega [rad/s], motor torque [N*m]
  in   reference      trajectory_msgs/JointTrajectory  q_d, q_dot_d, q_ddot_d per joint
  in   estimate       sensor_msgs/JointState           q_hat, omega_hat, n_hat per joint (law nec only)
  out  valve_command  sensor_msgs/JointState           <joint>_valve: effort = valve voltage [V];
                                                       header.frame_id = observer whose estimate it used

Laws (`law`): nec (decentralised, one eq. 51 law per axis from the arm observer's n_hat),
exact_linearization (centralised, the full nominal M(q) and h) and pd. One node for all
axes because exact linearisation is centralised: it needs every joint's state in one place.
Lockstep only: the command of t_k goes out once the inputs of t_k are all in; a step whose
inputs are not finite is answered with every valve at null.
"""
from __future__ import annotations

import math
import sys

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from hydro_observer.estimate import Estimate
from hydro_plant import ros_interface as ri
from hydro_plant.arm import joint_readings
from hydro_plant.scenario import resolve_arm

from .arm_loop import ARM_CONTROLLERS, ArmControlLaw


class ArmControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("arm_controller")
        scenario_ref = ri.declare(self, "scenario", "multi_axis", "several-axis scenario name or YAML path",
                                  read_only=True)
        law = ri.declare(self, "law", "nec", f"control law: {' | '.join(ARM_CONTROLLERS)}", read_only=True)
        if law not in ARM_CONTROLLERS:
            raise ValueError(f"parameter 'law' must be one of {', '.join(ARM_CONTROLLERS)}, got {law!r}")
        scenario = resolve_arm(scenario_ref, "nec_controller")
        self.scenario = scenario
        self.names = scenario.nominal.joint_names
        self.valve_names = [f"{n}_valve" for n in self.names]
        self.period = scenario.control_period
        self.law = ArmControlLaw(law, scenario)
        self.pub = self.create_publisher(JointState, ri.VALVE_COMMAND, ri.LOOP_QOS)
        self.pub_diag = self.create_publisher(ri.DiagnosticArray, ri.DIAGNOSTICS, 10)
        topics = [ri.JOINT_STATES, ri.REFERENCE] + ([ri.ESTIMATE] if self.law.needs_observer else [])
        self.sync = ri.StampSync(topics, self._on_inputs, self._republish)
        kinds = {ri.JOINT_STATES: JointState, ri.REFERENCE: JointTrajectory, ri.ESTIMATE: JointState}
        for topic in topics:
            self.create_subscription(kinds[topic], topic, lambda m, t=topic: self._on_input(t, m),
                                     ri.LOOP_QOS)
        self.last_message: JointState | None = None
        self.last_step = -1
        self.commands = 0
        self.rejections = ri.BurstLog(self.get_logger(), "steps with non-finite inputs (valves at null)")
        self.create_timer(1.0, self._publish_diagnostics)

    def _on_input(self, topic: str, msg) -> None:
        self.sync.add(topic, ri.step_of_stamp(msg.header.stamp, self.period), msg)

    def _on_inputs(self, step: int, msgs: dict) -> None:
        n = len(self.names)
        readings = joint_readings(*ri.joints_values(msgs[ri.JOINT_STATES], n), self.scenario.nominal)
        reference = np.array(ri.joints_reference_values(msgs[ri.REFERENCE], n))
        estimates, source = None, ""
        values = [*(v for r in readings for v in (r.angle, r.speed, r.motor_torque)), *reference.ravel()]
        if self.law.needs_observer:
            q, w, d = ri.joints_values(msgs[ri.ESTIMATE], n)
            estimates = [Estimate(angle=a, speed=b, disturbance=c) for a, b, c in zip(q, w, d)]
            values += [*q, *w, *d]
            source = msgs[ri.ESTIMATE].header.frame_id
        if all(map(math.isfinite, values)):
            self.rejections.accept()
            volts = [c.volts for c in self.law.commands(readings, estimates, reference)]
        else:
            self.rejections.reject(f"step {step}")
            volts, source = [0.0] * n, ""
        nan = [float("nan")] * n
        self.last_message = ri.joints_message(ri.stamp_of_step(step, self.period), self.valve_names, nan, nan, volts,
                                              source=source)
        self.last_step, self.commands = step, self.commands + 1
        self.pub.publish(self.last_message)

    def _republish(self, step: int) -> None:
        if self.last_message is not None and step == self.last_step:
            self.pub.publish(self.last_message)

    def _publish_diagnostics(self) -> None:
        self.pub_diag.publish(ri.diagnostics(self, f"hydro_controller: {self.get_name()}",
                                             ri.OK if not self.rejections.total else ri.WARN, self.law.name, {
            "law": self.law.name, "joints": ",".join(self.names), "commands": self.commands,
            "last_step": self.last_step, "rejected_inputs": self.rejections.total}))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run hydro_controller arm_controller``."""
    from hydro_plant.node_runner import run_node

    return run_node(ArmControllerNode, args)


if __name__ == "__main__":
    sys.exit(main())
