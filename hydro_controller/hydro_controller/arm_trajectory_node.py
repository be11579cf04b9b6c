"""ROS 2 node: the reference of every joint of an arm, one trajectory point per step.

Topics:
  in   /clock       rosgraph_msgs/Clock             sim time t_k (resends are answered too)
  out  reference    trajectory_msgs/JointTrajectory joint_names = the arm's joints; one point with
                                                    q_d [rad], q_dot_d [rad/s], q_ddot_d [rad/s^2] per joint
Each joint's trajectory is the scenario's mapping for it (joint angles in degrees), built
against that joint's end stops.
"""
from __future__ import annotations

import sys

from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory

from hydro_plant import ros_interface as ri
from hydro_plant.scenario import resolve_arm

from .arm_loop import joint_references


class ArmTrajectoryNode(Node):
    def __init__(self) -> None:
        super().__init__("arm_trajectory")
        scenario_ref = ri.declare(self, "scenario", "multi_axis", "several-axis scenario name or YAML path",
                                  read_only=True)
        scenario = resolve_arm(scenario_ref, "trajectory_node")
        self.names = scenario.nominal.joint_names
        self.period = scenario.control_period
        self.references = joint_references(scenario)
        self.pub = self.create_publisher(JointTrajectory, ri.REFERENCE, ri.LOOP_QOS)
        self.create_subscription(Clock, ri.CLOCK, self._on_clock, ri.LOOP_QOS)

    def _on_clock(self, msg: Clock) -> None:
        step = ri.step_of_stamp(msg.clock, self.period)
        t = step * self.period
        self.pub.publish(ri.joints_reference(ri.stamp_of_step(step, self.period), self.names,
                                             [r.sample(t) for r in self.references]))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run hydro_controller arm_trajectory``."""
    from hydro_plant.node_runner import run_node

    return run_node(ArmTrajectoryNode, args)


if __name__ == "__main__":
    sys.exit(main())
