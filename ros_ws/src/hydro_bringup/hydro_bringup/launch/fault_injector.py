"""
ROS 2 node that injects faults into the valve command: `fault_injector`.

  in   valve_command           sensor_msgs/JointState  the controller's command (effort: one
                                                      voltage per joint [V])
  out  valve_command_injected  sensor_msgs/JointState  the same, with the scheduled faults; the
                               plant listens here in a fault-injection run
                               (``-r valve_command:=valve_command_injected``)
  out  /diagnostics

Parameters: `scenario` (for the control period), `faults` ("KIND:START:DURATION;...",
sim seconds; KIND nan | inf | overrange | dropout, see hydro_bringup.launch.faults). Commands
outside every fault pass unchanged, stamp and all. `hydro launch --inject` starts it.
"""
from __future__ import annotations

import sys

from sensor_msgs.msg import JointState
from rclpy.node import Node

from hydro_ros import ros_interface as ri
from hydro_plant.scenario import resolve

from .faults import COMMAND_FAULTS, command_fault, parse_schedule

INJECTED = "valve_command_injected"


class FaultInjector(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("fault_injector", **node_options)
        scenario_ref = ri.declare(self, "scenario", "nominal",
                                  "shipped scenario name or YAML path", read_only=True)
        text = ri.declare(self, "faults", "",
                          "'KIND:START:DURATION;...' [s], KIND nan|inf|overrange|dropout",
                          read_only=True)
        self.faults = [f for f in parse_schedule(text) if f.kind in COMMAND_FAULTS]
        self.period = resolve(scenario_ref).control_period
        self.pub = self.create_publisher(JointState, INJECTED, ri.LOOP_PUBLISHER_QOS)
        self.create_subscription(JointState, ri.VALVE_COMMAND, self._on_command, ri.LOOP_QOS)
        self.pub_diag = self.create_publisher(ri.DiagnosticArray, ri.DIAGNOSTICS, 10)
        self.forwarded = self.corrupted = self.dropped = self.guarded = 0
        # the stray-publisher guard: a foreign publisher on valve_command -> forward the null
        self.input_guard = ri.GraphGuard.of_suite(self, [ri.VALVE_COMMAND])
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f"injecting {', '.join(map(str, self.faults)) or 'nothing'}")

    def _on_command(self, msg: JointState) -> None:
        step = ri.step_of_stamp(msg.header.stamp, self.period)
        fault = command_fault(self.faults, step * self.period, self.period)
        if fault is not None and fault.kind == "dropout":
            self.dropped += 1
            return
        if fault is not None:
            msg.effort = [COMMAND_FAULTS[fault.kind]] * max(len(msg.effort), 1)     # every joint
            self.corrupted += 1
        elif not self.input_guard.clear:                 # whose command is this? the null
            msg.effort = [0.0] * max(len(msg.effort), 1)
            self.guarded += 1
        self.forwarded += 1
        self.pub.publish(msg)

    def _publish_diagnostics(self) -> None:
        guard = self.input_guard
        level, message = ri.WARN, "injecting faults"
        if not guard.clear:
            level, message = ri.ERROR, f"{message}; null forwarded: {guard.message()}"
        self.pub_diag.publish(ri.diagnostics(
            self, "hydro_bringup: fault_injector", level, message, {
                **guard.diagnostic_values(), "guarded": self.guarded,
                "faults": ";".join(map(str, self.faults)), "forwarded": self.forwarded,
                "corrupted": self.corrupted, "dropped": self.dropped}))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run hydro_bringup fault_injector``."""
    from hydro_ros.node_runner import run_node

    return run_node(FaultInjector, args)


if __name__ == "__main__":
    sys.exit(main())
