"""ROS 2 node of the control laws: `nec_controller` (parameter `law`: nec,
exact_linearization, pd, bls_quadratic).

  in   joint_states, pressure_a, pressure_b   the plant's measurements of t_k
  in   reference     trajectory_msgs/JointTrajectory   q_d, q_dot_d, q_ddot_d of t_k
  in   estimate      sensor_msgs/JointState   (q_hat, omega_hat, n_hat) of t_k (law nec)
  in   heel          sensor_msgs/Imu          the boat's heel (law exact_linearization)
  out  valve_command sensor_msgs/JointState   effort[0] = valve voltage [V], stamped t_k
  out  /diagnostics

Lockstep: the command for t_k is computed once every input of t_k is in. Realtime: on
each measurement, with the newest reference and estimate. Gains can be changed while
running (controller_bandwidth, pressure_bandwidth).
"""
from __future__ import annotations

import sys
import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure, Imu, JointState
from trajectory_msgs.msg import JointTrajectory

from hydro_observer.estimate import Estimate
from hydro_plant import ros_interface as ri
from hydro_plant.scenario import resolve

from .closed_loop import CONTROLLERS, ControlLaw
from .trajectory import Reference

TUNABLE = ("controller_bandwidth", "pressure_bandwidth")


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("nec_controller")
        scenario_ref = ri.declare(self, "scenario", "nominal", "shipped scenario name or YAML path", read_only=True)
        self.law_name = ri.declare(self, "law", "nec", "nec | exact_linearization | pd | bls_quadratic",
                                   read_only=True)
        self.mode = ri.declare(self, "mode", "lockstep", "lockstep | realtime", read_only=True)
        if self.law_name not in CONTROLLERS:
            raise ValueError(f"parameter 'law' must be one of {', '.join(CONTROLLERS)}, got {self.law_name!r}")
        if self.mode not in ("lockstep", "realtime"):
            raise ValueError(f"parameter 'mode' must be lockstep or realtime, got {self.mode!r}")
        self.scenario = resolve(scenario_ref)
        c = self.scenario.controller
        ri.declare(self, "controller_bandwidth", float(c["controller_bandwidth"]),
                   "closed-loop poles of the position loop at -omega_c [rad/s]", 0.1, 200.0)
        ri.declare(self, "pressure_bandwidth", float(c["pressure_bandwidth"]),
                   "inner load-pressure loop bandwidth [rad/s]", 1.0, 2000.0)
        self.law = ControlLaw(self.law_name, self.scenario, **self._tuning())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.period = self.scenario.control_period
        self.p_atm = self.scenario.nominal.atmospheric_pressure

        inputs = [(ri.JOINT_STATES, JointState), (ri.PRESSURE_A, FluidPressure), (ri.PRESSURE_B, FluidPressure),
                  (ri.REFERENCE, JointTrajectory)]
        if self.law.needs_observer:
            inputs.append((ri.ESTIMATE, JointState))
        if self.law_name == "exact_linearization":
            inputs.append((ri.HEEL, Imu))
        # lockstep waits for every input of t_k; realtime runs on each measurement with the newest rest
        synced = [t for t, _ in inputs] if self.mode == "lockstep" else [ri.JOINT_STATES, ri.PRESSURE_A, ri.PRESSURE_B]
        self.sync = ri.StampSync(synced, self.period, self._on_inputs, self._republish)
        self.last_command: JointState | None = None
        self.last_inputs: tuple[int, dict] | None = None
        self.latest: dict[str, object] = {}
        qos = ri.LOOP_QOS
        for topic, kind in inputs:
            self.create_subscription(kind, topic, lambda m, t=topic: self._on_message(t, m), qos)
        self.pub = self.create_publisher(JointState, ri.VALVE_COMMAND, qos)
        self.pub_diag = self.create_publisher(ri.DiagnosticArray, ri.DIAGNOSTICS, 10)
        self.commands = self.saturated = self.missing = 0
        self.last_input_wall: float | None = None
        self._diag_commands, self._diag_wall = 0, time.monotonic()
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f"law {self.law_name} in {self.mode} mode, scenario '{self.scenario.name}'")

    def _tuning(self) -> dict:
        return {name: self.get_parameter(name).value for name in TUNABLE}

    def _on_set_parameters(self, changes) -> SetParametersResult:
        tuning = self._tuning()
        touched = False
        for p in changes:
            if p.name in TUNABLE:
                tuning[p.name], touched = p.value, True
        if not touched:
            return SetParametersResult(successful=True)
        try:
            self.law = ControlLaw(self.law_name, self.scenario, **tuning)
        except (ValueError, TypeError, ArithmeticError) as exc:
            return SetParametersResult(successful=False, reason=f"controller redesign failed: {exc}")
        self.get_logger().info(f"controller redesigned: {tuning}")
        return SetParametersResult(successful=True)

    def _on_message(self, topic: str, msg) -> None:
        self.latest[topic] = msg
        if topic in self.sync.topics:
            self.sync.add(topic, msg)

    def _on_inputs(self, step: int, msgs: dict) -> None:
        self.last_input_wall = time.monotonic()
        self.last_inputs = (step, msgs)
        get = msgs.get if self.mode == "lockstep" else (lambda t: msgs.get(t, self.latest.get(t)))
        m = ri.measured_state(msgs[ri.JOINT_STATES], msgs[ri.PRESSURE_A], msgs[ri.PRESSURE_B], self.period)
        ref_msg, est_msg, heel_msg = get(ri.REFERENCE), get(ri.ESTIMATE), get(ri.HEEL)
        if ref_msg is None or (self.law.needs_observer and est_msg is None):
            self.missing += 1
            return
        ref = Reference(*ri.reference_values(ref_msg))
        est = Estimate(est_msg.position[0], est_msg.velocity[0], est_msg.effort[0]) if est_msg is not None else None
        heel = ri.heel_of(heel_msg) if heel_msg is not None else 0.0
        cmd = self.law.command(m, est, ref, heel)
        self.commands += 1
        self.saturated += int(cmd.saturated)
        self.last_command = ri.command(ri.stamp_of_step(step, self.period), cmd.volts)
        self.pub.publish(self.last_command)

    def _republish(self, step: int) -> None:
        """A resend of step's measurement: send its command again, or (realtime, when an input
        was missing the first time) compute it now with the newest inputs."""
        if self.last_command is not None and ri.step_of_stamp(self.last_command.header.stamp, self.period) == step:
            self.pub.publish(self.last_command)
        elif self.mode == "realtime" and self.last_inputs is not None and self.last_inputs[0] == step:
            self._on_inputs(*self.last_inputs)

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        rate = (self.commands - self._diag_commands) / max(now - self._diag_wall, 1e-9)
        self._diag_commands, self._diag_wall = self.commands, now
        stale = self.last_input_wall is None or now - self.last_input_wall > 1.0
        self.pub_diag.publish(ri.diagnostics(self, "hydro_controller: nec_controller", ri.WARN if stale else ri.OK,
                                             f"{self.law_name}{', inputs stale' if stale else ''}", {
            "law": self.law_name, "commands": self.commands, "command_rate_hz": f"{rate:.1f}",
            "saturated_commands": self.saturated, "missing_inputs": self.missing, "inputs_stale": stale,
            "pending_steps": len(self.sync.pending)}))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run hydro_controller nec_controller``."""
    from hydro_plant.node_runner import run_node

    return run_node(ControllerNode, args)


if __name__ == "__main__":
    sys.exit(main())
