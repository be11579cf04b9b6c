"""
ROS 2 node of the reference trajectory: `trajectory_node`.

  in   /clock      rosgraph_msgs/Clock    the plant's sim time t_k
  out  reference   trajectory_msgs/JointTrajectory  one point with every joint: q_d [rad],
                   q_dot_d [rad/s], q_ddot_d [rad/s^2], header stamp t_k
  out  /diagnostics

The profiles are the scenario's `trajectory` (or `trajectory_yaml`, a mapping in the
scenario's form, e.g. ``"{kind: step, end_deg: 10}"`` for one joint, one such mapping
per joint name for several), each built within its joint's range (2 deg inside the end
stops), speed and acceleration limits; one reference is published per sim-time step in
both modes. At start it warns of a move that needs more torque than the drive's valve
authority gives (`capacity.shortfalls`: gravity, heel envelope, declared uncertainty).
"""
from __future__ import annotations

import dataclasses
import time

import yaml
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory

from hydro_plant.scenario import resolve, trajectory_specs
from hydro_ros import ros_interface as ri
from hydro_ros.suite_node import SuiteNode, main_of, run_as_script

from .capacity import shortfalls
from .trajectory import joint_references


class TrajectoryNode(SuiteNode, Node):
    """Answers /clock with the reference of its step (built once, refilled in place)."""

    def __init__(self, **node_options) -> None:
        super().__init__("trajectory_node", **node_options)
        scenario_ref = ri.declare(self, "scenario", "nominal",
                                  "shipped scenario name or YAML path", read_only=True)
        override = ri.declare(self, "trajectory_yaml", "",
                              "trajectory mapping replacing the scenario's",
                              read_only=True)
        self.scenario = resolve(scenario_ref)
        specs = self.scenario.trajectory
        if override:
            try:
                raw = yaml.safe_load(override)
            except yaml.YAMLError as exc:
                raise ValueError(f"parameter 'trajectory_yaml' is not valid YAML: {exc}") from None
            try:
                specs = trajectory_specs(raw, self.scenario.nominal)
            except ValueError as exc:
                raise ValueError(f"parameter 'trajectory_yaml': {exc} (e.g. {{kind: step, "
                                 f"end_deg: 10}})") from None
        self.references = joint_references(self.scenario, specs)
        self.names = self.scenario.joint_names
        self.kind = ",".join(specs[n]["kind"] for n in self.names)
        for name, ref in zip(self.names, self.references):
            for note in ref.adjusted:
                self.get_logger().warning(f"trajectory of {name} adjusted: {note}")
        for item in shortfalls(dataclasses.replace(self.scenario, trajectory=specs)):
            self.get_logger().warning(f"capacity: {item.message()}")
        self.period = self.scenario.control_period
        self.pub = self.create_publisher(JointTrajectory, ri.REFERENCE, ri.LOOP_PUBLISHER_QOS)
        self.msg = ri.joints_reference(ri.stamp_of_step(0, self.period), self.names,
                                       [(0.0, 0.0, 0.0)] * len(self.names))
        ri.subscribe(self, Clock, ri.CLOCK, self._on_clock, ri.LOOP_QOS)
        self.last_step = -1
        self.published = 0
        self.last_wall: float | None = None
        # the stray-publisher guard on /clock: reported (the controller and plant act on theirs)
        self.input_guard = ri.GraphGuard.of_suite(self, [ri.CLOCK])
        self.start_diagnostics("hydro_controller: trajectory_node")

    def _on_clock(self, msg: Clock) -> None:
        step = ri.step_of_stamp(msg.clock, self.period)    # resends are answered too: a lost
        self.last_step, self.last_wall = step, time.monotonic()   # reference would stall lockstep
        t = step * self.period
        msg, point = self.msg, self.msg.points[0]      # built once, refilled in place
        ri.set_stamp(msg.header.stamp, step, self.period)
        refs = [r.sample(t) for r in self.references]
        point.positions = [r[0] for r in refs]
        point.velocities = [r[1] for r in refs]
        point.accelerations = [r[2] for r in refs]
        self.pub.publish(msg)
        self.published += 1

    def diagnostic_status(self) -> tuple[int, str, dict]:
        stale = self.last_wall is None or time.monotonic() - self.last_wall > 1.0
        guard = self.input_guard
        level, message = ri.WARN if stale else ri.OK, self.kind + (", no /clock" if stale else "")
        if not guard.clear:
            level, message = ri.ERROR, f"{message}; {guard.message()}"
        return level, message, {
            **guard.diagnostic_values(),
            "kind": self.kind, "joints": ",".join(self.names), "published": self.published,
            "last_step": self.last_step, "clock_stale": stale,
            "adjusted": "; ".join(a for r in self.references for a in r.adjusted) or "no"}


main = main_of(TrajectoryNode)

if __name__ == "__main__":
    run_as_script(main)
