"""ROS 2 node: decentralised observers for every axis of an arm (paper eq. 22-24, 38-43).

Topics (one entry per joint, in the arm's order):
  in   joint_states   sensor_msgs/JointState  q [rad], omega [rad/s], motor torque [N*m] (p_L = torque / D_m)
  in   valve_command  sensor_msgs/JointState  the valve voltages of t_{k-1} [V] (the bilinear observer's input)
  out  estimate       sensor_msgs/JointState  position q_hat [rad], velocity omega_hat [rad/s],
                                              effort n_hat [N*m]; header.frame_id = this node's name
  out  /diagnostics   diagnostic_msgs/DiagnosticArray, 1 Hz wall

One node observes all axes: each axis has its own observer (nec or bilinear, with M0_j the
mean diagonal inertia), but they take one measurement message and answer with one estimate
per step, so the controller waits for one message, not N. Lockstep only: the estimate of
t_k is computed once the command of t_{k-1} is in. A non-finite reading of a joint makes
that axis's observer coast on its model for the step.
"""
from __future__ import annotations

import math
import sys

from rclpy.node import Node
from sensor_msgs.msg import JointState

from hydro_plant import ros_interface as ri
from hydro_plant.arm import joint_readings
from hydro_plant.scenario import resolve_arm

from .factory import OBSERVERS, make_arm_observers


class ArmObserverNode(Node):
    def __init__(self) -> None:
        super().__init__("arm_observer")
        scenario_ref = ri.declare(self, "scenario", "multi_axis", "several-axis scenario name or YAML path",
                                  read_only=True)
        self.kind = ri.declare(self, "kind", "nec", "observer per axis: nec | bilinear", read_only=True)
        if self.kind not in OBSERVERS:
            raise ValueError(f"parameter 'kind' must be one of {', '.join(OBSERVERS)}, got {self.kind!r}")
        scenario = resolve_arm(scenario_ref, "nec_observer")
        self.scenario = scenario
        self.names = scenario.nominal.joint_names
        self.period = scenario.control_period
        self.observers = make_arm_observers(self.kind, scenario)
        self.pub = self.create_publisher(JointState, ri.ESTIMATE, ri.LOOP_QOS)
        self.pub_diag = self.create_publisher(ri.DiagnosticArray, ri.DIAGNOSTICS, 10)
        self.create_subscription(JointState, ri.JOINT_STATES, self._on_measurement, ri.LOOP_QOS)
        self.create_subscription(JointState, ri.VALVE_COMMAND, self._on_command, ri.LOOP_QOS)
        self.commands: dict[int, list[float]] = {}
        self.waiting: dict[int, list] = {}
        self.newest_command = [0.0] * len(self.names)
        self.last_step = -1
        self.last_message: JointState | None = None
        self.updates = 0
        self.rejections = ri.BurstLog(self.get_logger(), "non-finite joint readings")
        self.create_timer(1.0, self._publish_diagnostics)

    def _on_command(self, msg: JointState) -> None:
        _, _, volts = ri.joints_values(msg, len(self.names))
        volts = [v if math.isfinite(v) else n for v, n in zip(volts, self.newest_command)]
        self.newest_command = volts
        step = ri.step_of_stamp(msg.header.stamp, self.period)
        self.commands[step] = volts
        if step + 1 in self.waiting:
            self._update(step + 1, self.waiting.pop(step + 1))

    def _on_measurement(self, msg: JointState) -> None:
        step = ri.step_of_stamp(msg.header.stamp, self.period)
        if step == self.last_step and self.last_message is not None:
            self.pub.publish(self.last_message)        # the plant resends while it waits: answer again
            return
        if step < self.last_step:
            return
        readings = joint_readings(*ri.joints_values(msg, len(self.names)), self.scenario.nominal)
        if step > 0 and step - 1 not in self.commands and self.last_step >= 0:
            self.waiting[step] = readings               # the command of t_{k-1} is still on its way
            return
        self._update(step, readings)

    def _update(self, step: int, readings) -> None:
        volts = self.commands.pop(step - 1, [0.0] * len(self.names))
        for old in [s for s in self.commands if s < step - 1]:
            del self.commands[old]
        if not all(r.finite for r in readings):
            self.rejections.reject(f"step {step}; those axes coast on their model")
        else:
            self.rejections.accept()
        estimates = [o.update(r, v) for o, r, v in zip(self.observers, readings, volts)]
        self.last_step, self.updates = step, self.updates + 1
        self.last_message = ri.joints_message(ri.stamp_of_step(step, self.period), self.names,
                                              [e.angle for e in estimates], [e.speed for e in estimates],
                                              [e.disturbance for e in estimates], source=self.get_name())
        self.pub.publish(self.last_message)

    def _publish_diagnostics(self) -> None:
        self.pub_diag.publish(ri.diagnostics(self, f"hydro_observer: {self.get_name()}",
                                             ri.OK if not self.rejections.total else ri.WARN, self.kind, {
            "kind": self.kind, "joints": ",".join(self.names), "updates": self.updates,
            "last_step": self.last_step, "rejected_readings": self.rejections.total}))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run hydro_observer arm_observer``."""
    from hydro_plant.node_runner import run_node

    return run_node(ArmObserverNode, args)


if __name__ == "__main__":
    sys.exit(main())
