"""The plant node over real DDS: lockstep stepping equals the offline plant, number for number."""
import signal
import subprocess
import sys

import pytest

from conftest import spin_until

pytest.importorskip("rclpy")


def test_lockstep_plant_node_steps_exactly_like_the_offline_plant(ros_node):
    from builtin_interfaces.msg import Time
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from hydro_plant.plant import HydrostaticDrive
    from hydro_plant.scenario import resolve

    ns = "/plant_node_test"
    proc = subprocess.Popen([sys.executable, "-m", "hydro_plant.plant_node", "--ros-args", "-r", f"__ns:={ns}",
                             "-p", "scenario:=impact"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        received = {}
        sub = ros_node.create_subscription(
            JointState, f"{ns}/joint_states",
            lambda m: received.setdefault(round(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, 6), m), qos)
        pub = ros_node.create_publisher(JointState, f"{ns}/valve_command", qos)
        spin_until(ros_node, lambda: pub.get_subscription_count() > 0 and 0.0 in received, 60.0,
                   "the plant node's first measurement and command subscription")
        offline = HydrostaticDrive.for_scenario(resolve("impact"))
        first = offline.measure()
        assert received[0.0].position[0] == first.angle
        volts = [2.0, 2.0, -1.0, 0.5, 0.0]
        for k, v in enumerate(volts):
            cmd = JointState(name=["keel_cant"], effort=[v])
            cmd.header.stamp = Time(sec=0, nanosec=k * 1_000_000)
            pub.publish(cmd)
            t_next = round((k + 1) * 1e-3, 6)
            spin_until(ros_node, lambda: t_next in received, 20.0, f"measurement at t = {t_next} s")
            offline.step(v)
            m = offline.measure()
            got = received[t_next]
            assert (got.position[0], got.velocity[0], got.effort[0]) == (m.angle, m.speed, m.motor_torque)
        ros_node.destroy_subscription(sub)
        ros_node.destroy_publisher(pub)
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
