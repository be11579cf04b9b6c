"""
The plant node's outgoing messages: built once, refilled from the plant at every step.

rclpy serializes a message when it is published, so refilling it afterwards changes nothing
sent; all of a step's messages share one stamp, set once per step. Topics and fields:
docs/nodes.md (`plant_node`).
"""
from __future__ import annotations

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
        self.nominal_inertias = scenario.nominal_inertias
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

    def publish(self, sensed) -> None:
        """Publish the plant's step: `sensed` its sensors' (N, 8) sample (`plant.sense`)."""
        p = self.plant
        ri.set_stamp(self.stamp, p.steps, self.period)
        # what the loop waits for first (clock drives the trajectory node), the rest after
        self.pub_clock.publish(self.clock)
        js = self.joints
        js.position, js.velocity = sensed[:, 0].tolist(), sensed[:, 1].tolist()
        js.effort = sensed[:, 7].tolist()
        self.pubs[ri.JOINT_STATES].publish(js)
        pub_a, pub_b = self.pubs[ri.PRESSURE_A], self.pubs[ri.PRESSURE_B]
        pub_flow = self.pubs[ri.VALVE_FLOW]
        for (msg_a, msg_b, flow), row, atm in zip(self.per_joint, sensed.tolist(), self.p_atm):
            msg_a.fluid_pressure, msg_b.fluid_pressure = row[2] + atm, row[3] + atm
            flow.vector.x, flow.vector.y, flow.vector.z = row[4], row[5], row[6]
            pub_a.publish(msg_a)
            pub_b.publish(msg_b)
            pub_flow.publish(flow)
        ri.set_heel(self.heel, *p.measured_heel_imu())
        self.pubs[ri.HEEL].publish(self.heel)
        x = p.state.reshape(p.axes, 6)
        truth = self.truth
        truth.position = x[:, 0].tolist() + x[:, 2:4].ravel().tolist() + [p.heel_angle()]
        truth.velocity = x[:, 1].tolist() + self.nan
        truth.effort = p.disturbance_torques(self.nominal_inertias).tolist() + self.nan
        self.pubs[ri.TRUTH].publish(truth)
