"""ROS 2 adapter of the truth plant: measurements out, valve command in.

Topics (relative names, so a namespace or remap moves them):
  out  joint_states      sensor_msgs/JointState     q [rad], omega [rad/s], motor torque [N*m]
  out  pressure_a        sensor_msgs/FluidPressure  chamber A, absolute [Pa] (gauge + atmospheric)
  out  pressure_b        sensor_msgs/FluidPressure  chamber B, absolute [Pa]
  out  valve_flow        geometry_msgs/Vector3Stamped  x = Q_A, y = Q_B [m^3/s], z = spool travel [1]
  out  /clock            rosgraph_msgs/Clock        sim time (lockstep mode)
  out  /diagnostics      diagnostic_msgs/DiagnosticArray, 1 Hz wall
  in   valve_command     sensor_msgs/JointState     effort[0] = valve voltage [V]

Modes: ``lockstep`` advances one control period when the command stamped with the
current sim time arrives (deterministic; republishes the last measurement every
`resend_period` s of wall time while it waits); ``realtime`` steps on a wall timer
with the newest command and counts late ones.
"""
from __future__ import annotations

import math
import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure, JointState

from . import parameters as plant_parameters
from .plant import HydrostaticDrive

JOINT = "keel_cant"


def _stamp(sim_time: float):
    from builtin_interfaces.msg import Time

    ns = int(round(sim_time * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class PlantNode(Node):
    def __init__(self) -> None:
        super().__init__("plant")
        self.declare_parameter("params", "keel_vo70", ParameterDescriptor(
            description="shipped parameter set name or path to a parameter YAML", read_only=True))
        self.declare_parameter("control_period", 0.001, ParameterDescriptor(
            description="control period [s]", read_only=True,
            floating_point_range=[FloatingPointRange(from_value=1e-4, to_value=0.05)]))
        self.declare_parameter("mode", "lockstep", ParameterDescriptor(
            description="lockstep | realtime", read_only=True))
        self.declare_parameter("initial_angle", 0.0, ParameterDescriptor(
            description="initial cant angle [rad]", read_only=True,
            floating_point_range=[FloatingPointRange(from_value=-1.5, to_value=1.5)]))
        self.declare_parameter("sensor_noise", True, ParameterDescriptor(
            description="add seeded sensor noise and quantisation", read_only=True))
        self.declare_parameter("seed", 1, ParameterDescriptor(description="sensor noise seed", read_only=True))
        self.declare_parameter("command_timeout", 0.05, ParameterDescriptor(
            description="realtime: valve to null when the newest command is older than this [s]",
            floating_point_range=[FloatingPointRange(from_value=0.001, to_value=10.0)]))
        self.declare_parameter("resend_period", 0.5, ParameterDescriptor(
            description="lockstep: republish the waiting measurement after this much wall time [s]",
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=10.0)]))
        self.add_on_set_parameters_callback(self._on_set_parameters)

        mode = self.get_parameter("mode").value
        if mode not in ("lockstep", "realtime"):
            raise plant_parameters.ParameterError(f"parameter 'mode' must be lockstep or realtime, got {mode!r}")
        self.mode = mode
        params = plant_parameters.load(self.get_parameter("params").value)
        self.plant = HydrostaticDrive(
            params, control_period=self.get_parameter("control_period").value,
            initial_angle=self.get_parameter("initial_angle").value,
            sensor_noise=self.get_parameter("sensor_noise").value, seed=self.get_parameter("seed").value)
        self.p_atm = params.atmospheric_pressure

        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_joint = self.create_publisher(JointState, "joint_states", qos)
        self.pub_pa = self.create_publisher(FluidPressure, "pressure_a", qos)
        self.pub_pb = self.create_publisher(FluidPressure, "pressure_b", qos)
        self.pub_flow = self.create_publisher(Vector3Stamped, "valve_flow", qos)
        self.pub_clock = self.create_publisher(Clock, "/clock", qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(JointState, "valve_command", self._on_command, qos)

        self.command = 0.0
        self.command_wall = None
        self.rejected = 0
        self.late = 0
        self._last_diag_steps = 0
        self.measurement = self.plant.measure()       # sampled once per step, republished as is
        if self.mode == "realtime":
            self.create_timer(self.plant.control_period, self._realtime_tick)
        else:
            self.create_timer(self.get_parameter("resend_period").value, self._publish_measurement)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f"plant '{params.name}' in {self.mode} mode, control period {self.plant.control_period * 1e3:g} ms, "
            f"{self.plant.substeps} RK4 sub-steps")
        self._publish_measurement()

    def _on_set_parameters(self, changes) -> SetParametersResult:
        for p in changes:
            if p.name in ("command_timeout", "resend_period") and not (isinstance(p.value, float) and p.value > 0):
                return SetParametersResult(successful=False, reason=f"{p.name} must be a positive number of seconds")
        return SetParametersResult(successful=True)

    # --- input
    def _on_command(self, msg: JointState) -> None:
        volts = msg.effort[0] if len(msg.effort) else float("nan")
        if not math.isfinite(volts):
            self.rejected += 1
            return
        self.command = volts
        self.command_wall = self.get_clock().now()
        if self.mode == "lockstep":
            if abs(_seconds(msg.header.stamp) - self.plant.time) < 0.25 * self.plant.control_period:
                self._step(volts)

    def _step(self, volts: float) -> None:
        self.plant.step(volts)
        self.measurement = self.plant.measure()
        self._publish_measurement()

    def _realtime_tick(self) -> None:
        volts = self.command
        if self.command_wall is None or \
                (self.get_clock().now() - self.command_wall).nanoseconds * 1e-9 > self.get_parameter(
                    "command_timeout").value:
            volts = 0.0
            if self.command_wall is not None:
                self.late += 1
        self._step(volts)

    # --- output
    def _publish_measurement(self) -> None:
        m = self.measurement
        stamp = _stamp(self.plant.time)
        js = JointState()
        js.header.stamp = stamp
        js.name = [JOINT]
        js.position, js.velocity, js.effort = [m.angle], [m.speed], [m.motor_torque]
        self.pub_joint.publish(js)
        for pub, value in ((self.pub_pa, m.pressure_a), (self.pub_pb, m.pressure_b)):
            fp = FluidPressure()
            fp.header.stamp = stamp
            fp.fluid_pressure = value + self.p_atm
            fp.variance = self.plant.params.pressure_noise ** 2
            pub.publish(fp)
        flow = Vector3Stamped()
        flow.header.stamp = stamp
        flow.vector.x, flow.vector.y, flow.vector.z = m.flow_a, m.flow_b, m.spool
        self.pub_flow.publish(flow)
        if self.mode == "lockstep":
            self.pub_clock.publish(Clock(clock=stamp))

    def _publish_diagnostics(self) -> None:
        steps = self.plant.steps
        rate = steps - self._last_diag_steps
        self._last_diag_steps = steps
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name="hydro_plant: plant", hardware_id=JOINT,
                                  message=f"{self.mode}, t = {self.plant.time:.3f} s")
        status.values = [KeyValue(key=k, value=str(v)) for k, v in (
            ("sim_time_s", f"{self.plant.time:.6f}"), ("steps", steps), ("step_rate_hz", rate),
            ("late_commands", self.late), ("rejected_commands", self.rejected),
            ("substeps", self.plant.substeps))]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run hydro_plant plant_node``."""
    from hydro_plant.node_runner import run_node

    return run_node(PlantNode, args)


if __name__ == "__main__":
    sys.exit(main())
