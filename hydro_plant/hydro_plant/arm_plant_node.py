"""ROS 2 adapter of a several-axis arm (the crane): every joint in one message, lockstep.

Topics (one entry per joint, in the arm's order: slew, boom, jib for the crane):
  out  joint_states   sensor_msgs/JointState  position q [rad], velocity omega [rad/s],
                                              effort motor torque D_m (p_A - p_B) [N*m]
  out  truth          sensor_msgs/JointState  the joints: true q, omega, n_j [N*m] as effort;
                                              then <joint>_chamber_a/_b: gauge pressure [Pa] as position
  out  /clock         rosgraph_msgs/Clock     sim time
  out  /diagnostics   diagnostic_msgs/DiagnosticArray, 1 Hz wall
  in   valve_command  sensor_msgs/JointState  <joint>_valve: effort = valve voltage [V], stamped t_k
  srv  ~/start        std_srvs/Trigger        with hold:=true, stepping begins only when called

One plant node for all joints: the joints are one mechanical system (M(q) couples them),
so they are integrated together and every step is one stamp. Lockstep only: the plant
advances one control period when the command stamped with the current sim time arrives
(the measurement is republished every `resend_period` s while it waits). A command with
a value that is NaN, inf or beyond a valve's input limit is rejected whole; a step without
a valid command of its own (none within `command_wait` s of wall time) runs on the newest
valid one while it is younger than `command_timeout` of sim time, else with every valve at null.
"""
from __future__ import annotations

import math
import sys

from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from . import ros_interface as ri
from .arm import CoupledDrive
from .lockstep import LockstepStepping
from .scenario import resolve_arm


class ArmPlantNode(Node):
    """Lockstep only: the arm plant has no realtime mode."""

    def __init__(self) -> None:
        super().__init__("plant")
        scenario_ref = ri.declare(self, "scenario", "multi_axis", "several-axis scenario name or YAML path",
                                  read_only=True)
        duration = ri.declare(self, "duration", 0.0, "simulated time to run [s]; 0: the scenario's", 0.0, 1e6,
                              read_only=True)
        command_timeout = ri.declare(self, "command_timeout", 0.05,
                                     "valves to null when the newest valid command is older "
                                     "[s of sim time]", 1e-3, 10.0, read_only=True)
        command_wait = ri.declare(self, "command_wait", 1.0,
                                  "step without a command after this wall time [s]",
                                  1e-3, 60.0, read_only=True)
        resend = ri.declare(self, "resend_period", 0.5, "republish the waiting measurement after this wall time [s]",
                            0.01, 10.0, read_only=True)
        holding = ri.declare(self, "hold", False, "do not step until ~/start is called",
                             read_only=True)
        scenario = resolve_arm(scenario_ref, "plant_node")
        self.scenario = scenario
        self.names = scenario.nominal.joint_names
        self.valve_names = [f"{n}_valve" for n in self.names]
        self.chamber_names = [f"{n}_chamber_{c}" for n in self.names for c in "ab"]
        self.plant = CoupledDrive(scenario.truth, control_period=scenario.control_period,
                                  initial_angles=scenario.start_angles, sensor_noise=scenario.noise,
                                  seed=scenario.seed)
        self.m0 = scenario.nominal_inertias
        self.period = self.plant.control_period
        final_step = int(round((duration or scenario.duration) / self.period))
        self.volt_limits = [j.drive.input_voltage_limit for j in scenario.truth.joints]

        self.pub_joints = self.create_publisher(JointState, ri.JOINT_STATES, ri.LOOP_QOS)
        self.pub_truth = self.create_publisher(JointState, ri.TRUTH, ri.LOOP_QOS)
        self.pub_clock = self.create_publisher(Clock, ri.CLOCK, ri.LOOP_QOS)
        self.pub_diag = self.create_publisher(ri.DiagnosticArray, ri.DIAGNOSTICS, 10)
        self.create_subscription(JointState, ri.VALVE_COMMAND, self._on_command, ri.LOOP_QOS)
        self.create_service(Trigger, "~/start", self._on_start)
        self.rejections = ri.BurstLog(self.get_logger(), "rejected valve commands")
        self.stepping = LockstepStepping(
            self.plant, self._step, final_step=final_step, period=self.period,
            null_command=[0.0] * len(self.names), command_wait=command_wait,
            command_timeout=command_timeout, holding=holding,
            timeout_log=ri.BurstLog(self.get_logger(), "command timeouts (valves at null)"))
        self.measurement = self.plant.measure()
        self.create_timer(min(max(command_wait / 4, 0.002), 0.05), self.stepping.watch)
        self.create_timer(resend, self._publish)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f"arm scenario '{scenario.name}' ({scenario.truth.name}): {len(self.names)} joints "
                               f"({', '.join(self.names)}), lockstep, {self.period * 1e3:g} ms, "
                               f"{self.plant.substeps} RK4 sub-steps, "
                               f"{final_step * self.period:g} s")
        self._publish()

    def _on_command(self, msg: JointState) -> None:
        _, _, volts = ri.joints_values(msg, len(self.names))
        step = ri.step_of_stamp(msg.header.stamp, self.period)
        if not all(math.isfinite(v) and abs(v) <= lim for v, lim in zip(volts, self.volt_limits)):
            self.rejections.reject(f"{volts!r} V at step {step} (each must be finite and within its valve's limit)")
            self.stepping.reject(step)
            return
        self.rejections.accept()
        self.stepping.accept(step, volts)

    def _on_start(self, request, response):
        response.success, response.message = True, self.stepping.start()
        return response

    def _step(self, volts) -> None:
        self.plant.step(volts)
        self.measurement = self.plant.measure()
        self._publish()

    def _publish(self) -> None:
        p, ms = self.plant, self.measurement
        stamp = ri.stamp_of_step(p.steps, self.period)
        self.pub_clock.publish(Clock(clock=stamp))
        self.pub_joints.publish(ri.joints_message(stamp, self.names, [m.angle for m in ms], [m.speed for m in ms],
                                                  [m.motor_torque for m in ms]))
        x = p.state.reshape(p.axes, 6)
        nan = [float("nan")] * len(self.chamber_names)
        self.pub_truth.publish(ri.joints_message(
            stamp, self.names + self.chamber_names, list(x[:, 0]) + list(x[:, 2:4].ravel()),
            list(x[:, 1]) + nan, list(p.disturbance_torques(self.m0)) + nan))

    def _publish_diagnostics(self) -> None:
        st = self.stepping
        level = ri.OK if not (self.rejections.total or st.timeouts) else ri.WARN
        message = ("finished" if st.finished else
                   "holding for ~/start" if st.holding else "lockstep")
        self.pub_diag.publish(ri.diagnostics(self, "hydro_plant: plant", level, message, {
            "sim_time_s": f"{self.plant.time:.6f}", "steps": self.plant.steps, "joints": ",".join(self.names),
            "command_timeouts": st.timeouts, "rejected_commands": self.rejections.total,
            "steps_without_command": st.missing, "substeps": self.plant.substeps,
            "mode": "lockstep"}))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run hydro_plant arm_plant``."""
    from .node_runner import run_node

    return run_node(ArmPlantNode, args)


if __name__ == "__main__":
    sys.exit(main())
