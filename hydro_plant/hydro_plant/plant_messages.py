"""
The plant node's outgoing messages: built once, refilled from the plant at every step.

rclpy serializes a message when it is published, so refilling it afterwards changes nothing
sent; all of a step's messages share one stamp, set once per step. Topics and fields:
docs/nodes.md (`plant_node`).
"""
from __future__ import annotations

import numpy as np
from rosgraph_msgs.msg import Clock

from hydro_ros import ros_interface as ri
from .plant import HydrostaticPlant


class PlantMessages:
    """/clock, joint_states, pressure_a/_b and valve_flow per joint, heel and truth of a plant."""

    def __init__(self, node, plant: HydrostaticPlant, scenario, qos) -> None:
        self.plant = plant
        self.period = plant.control_period
        self.names = scenario.joint_names
        n = len(self.names)
        drives = scenario.truth.drives
        self.p_atm = [d.atmospheric_pressure for d in drives]
        self.nominal_inertias = np.array(scenario.nominal_inertias, dtype=float)
        chambers = [f"{j}_chamber_{c}" for j in self.names for c in "ab"]
        self.nan = [float("nan")] * (len(chambers) + 1)       # velocity, effort of the rest
        self.stamp = ri.stamp_of_step(0, self.period)
        self.clock = Clock(clock=self.stamp)
        zeros = [0.0] * n
        self.joints = ri.joints_message(self.stamp, self.names, zeros, zeros, zeros)
        truth_names = self.names + chambers + [ri.TRUTH_HEEL]
        truth_zeros = [0.0] * len(truth_names)
        self.truth = ri.joints_message(self.stamp, truth_names, truth_zeros, truth_zeros,
                                       truth_zeros)
        self.per_joint = [(ri.fluid_pressure(self.stamp, 0.0, d.pressure_noise ** 2, name),
                           ri.fluid_pressure(self.stamp, 0.0, d.pressure_noise ** 2, name),
                           ri.valve_flow(self.stamp, 0.0, 0.0, 0.0, name))
                          for name, d in zip(self.names, drives)]
        self.heel = ri.heel_imu(self.stamp, 0.0)
        for msg in (self.joints, self.truth, self.heel, *(m for t in self.per_joint for m in t)):
            msg.header.stamp = self.stamp
        kinds = ((ri.JOINT_STATES, ri.JointState), (ri.TRUTH, ri.JointState),
                 (ri.PRESSURE_A, ri.FluidPressure), (ri.PRESSURE_B, ri.FluidPressure),
                 (ri.VALVE_FLOW, ri.Vector3Stamped), (ri.HEEL, ri.Imu))
        self.pubs = {topic: node.create_publisher(kind, topic, qos) for topic, kind in kinds}
        self.pub_clock = node.create_publisher(Clock, ri.CLOCK, qos)
        self.pub_joints, self.pub_truth, self.pub_a, self.pub_b, self.pub_flow, self.pub_heel = (
            self.pubs[t] for t, _ in kinds)

    def publish(self, sensed) -> None:
        """Publish the plant's step: `sensed` its sensors' (N, 8) sample (`plant.sense`)."""
        p = self.plant
        ri.set_stamp(self.stamp, p.steps, self.period)
        # what the loop waits for first (clock drives the trajectory node), the rest after
        self.pub_clock.publish(self.clock)
        rows = sensed.tolist()
        js = self.joints
        js.position = [r[0] for r in rows]
        js.velocity = [r[1] for r in rows]
        js.effort = [r[7] for r in rows]
        self.pub_joints.publish(js)
        for (msg_a, msg_b, flow), row, atm in zip(self.per_joint, rows, self.p_atm):
            msg_a.fluid_pressure, msg_b.fluid_pressure = row[2] + atm, row[3] + atm
            v = flow.vector
            v.x, v.y, v.z = row[4], row[5], row[6]
            self.pub_a.publish(msg_a)
            self.pub_b.publish(msg_b)
            self.pub_flow.publish(flow)
        heel, (qx, qw) = p.measured_heel_imu()
        o = self.heel.orientation
        o.x, o.w = qx, qw
        self.pub_heel.publish(self.heel)
        x = p.state.tolist()
        truth = self.truth
        truth.position = (x[0::6] + [v for j in range(0, len(x), 6) for v in x[j + 2: j + 4]]
                          + [p.heel_angle()])
        truth.velocity = x[1::6] + self.nan
        truth.effort = p.disturbance_torques(self.nominal_inertias).tolist() + self.nan
        self.pub_truth.publish(truth)
