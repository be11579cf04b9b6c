"""The plant node over real DDS: lockstep stepping equals the offline plant, number for number."""
import signal
import subprocess
import sys

import pytest

from hydro_testing import messages, spin_until

pytest.importorskip("rclpy")

pytestmark = pytest.mark.dds      # both tests start the plant node and talk to it over DDS


def start_plant(ns: str, *params: str) -> subprocess.Popen:
    """
    plant_node on the impact scenario in namespace ns, with extra `name:=value` parameters.

    The test's probe node (conftest's ros_node) sends the commands: it is the plant's
    `command_source`, or the stray-publisher guard would hold the valve at null.
    """
    args = [sys.executable, "-m", "hydro_plant.plant_node", "--ros-args", "-r", f"__ns:={ns}",
            "-p", "scenario:=impact", "-p", "command_source:=/hydro_test_probe"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def watch_diagnostics(ros_node) -> tuple[list[dict], object]:
    """Subscribe to the plant's /diagnostics values (a list, newest last) and return both."""
    from diagnostic_msgs.msg import DiagnosticArray

    diag: list[dict] = []
    sub = ros_node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: diag.extend({kv.key: kv.value for kv in s.values} for s in m.status
                              if s.name == "hydro_plant: plant"), 10)
    return diag, sub


def wait_until_trusted(ros_node, diag: list[dict]) -> None:
    """
    Wait until the plant's guard has looked at its command topic and trusts the probe there.

    The plant refuses every command while a publisher on it is foreign or not yet named (its
    endpoint can reach the graph before its node's name does): commands sent before this would
    step with the valve at null.
    """
    spin_until(ros_node, lambda: diag and diag[-1].get("command_publishers") == "1"
               and diag[-1].get("foreign_command_publishers") == "none", 20.0,
               "the plant's guard trusting the probe's command publisher")


def destroy(ros_node, entities: list) -> None:
    """Take the test's subscriptions and publishers off the shared probe node."""
    for entity in entities:
        if hasattr(entity, "publish"):
            ros_node.destroy_publisher(entity)
        else:
            ros_node.destroy_subscription(entity)


def send_command(pub, step: int, volts: float) -> None:
    from hydro_ros import ros_interface as ri

    pub.publish(messages.command(ri.stamp_of_step(step, 1e-3), volts))


def test_lockstep_plant_node_steps_exactly_like_the_offline_plant(ros_node):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from hydro_plant.plant import HydrostaticPlant
    from hydro_plant.scenario import resolve

    ns = "/plant_node_test"
    proc = start_plant(ns)
    diag, diag_sub = watch_diagnostics(ros_node)
    entities = [diag_sub]
    try:
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        received = {}
        sub = ros_node.create_subscription(
            JointState, f"{ns}/joint_states",
            lambda m: received.setdefault(round(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                                                6), m), qos)
        pub = ros_node.create_publisher(JointState, f"{ns}/valve_command", qos)
        entities = [sub, pub, diag_sub]
        spin_until(ros_node, lambda: pub.get_subscription_count() > 0 and 0.0 in received, 60.0,
                   "the plant node's first measurement and command subscription")
        wait_until_trusted(ros_node, diag)
        offline = HydrostaticPlant.for_scenario(resolve("impact"))
        first = offline.measure()[0]
        assert received[0.0].position[0] == first.angle
        volts = [2.0, 2.0, -1.0, 0.5, 0.0]
        for k, v in enumerate(volts):
            send_command(pub, k, v)
            t_next = round((k + 1) * 1e-3, 6)
            spin_until(ros_node, lambda: t_next in received, 20.0,
                       f"measurement at t = {t_next} s")
            offline.step(v)
            m = offline.measure()[0]
            got = received[t_next]
            assert (got.position[0], got.velocity[0],
                    got.effort[0]) == (m.angle, m.speed, m.motor_torque)
    finally:
        destroy(ros_node, entities)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out


def test_bad_commands_are_rejected_and_a_missing_one_fails_safe_to_null(ros_node):
    """
    Never integrate NaN and out-of-range commands.

    A step without a valid command of its own holds the newest valid one while it is younger than
    command_timeout, then the valve goes to null. The applied voltages are checked against the
    offline plant.
    """
    from sensor_msgs.msg import JointState

    from hydro_plant.plant import HydrostaticPlant
    from hydro_plant.scenario import resolve
    from hydro_ros import ros_interface as ri

    ns = "/plant_fault_test"
    proc = start_plant(ns, "command_wait:=0.05", "command_timeout:=0.0025")
    diag, diag_sub = watch_diagnostics(ros_node)
    entities = [diag_sub]
    try:
        received: dict = {}
        entities.append(ros_node.create_subscription(
            JointState, f"{ns}/joint_states",
            lambda m: received.setdefault(ri.step_of_stamp(m.header.stamp, 1e-3), m),
            ri.LOOP_QOS))
        pub = ros_node.create_publisher(JointState, f"{ns}/valve_command", ri.LOOP_QOS)
        entities.append(pub)
        spin_until(ros_node, lambda: pub.get_subscription_count() > 0 and 0 in received, 60.0,
                   "the plant node's first measurement and command subscription")
        wait_until_trusted(ros_node, diag)

        send_command(pub, 0, 2.0)                          # valid
        spin_until(ros_node, lambda: 1 in received, 20.0, "step 1")
        # rejected: steps at once on the held 2 V (1 ms old)
        send_command(pub, 1, float("nan"))
        spin_until(ros_node, lambda: 2 in received, 20.0, "step 2 after a NaN command")
        # beyond +/-10 V: rejected, held 2 V (2 ms old)
        send_command(pub, 2, 50.0)
        spin_until(ros_node, lambda: 3 in received, 20.0, "step 3 after an out-of-range command")
        # rejected; 3 ms > command_timeout: valve to null
        send_command(pub, 3, float("inf"))
        spin_until(ros_node, lambda: 4 in received, 20.0, "step 4 after an inf command")
        # nothing for step 4: after command_wait the plant steps on its own, valve at null
        spin_until(ros_node, lambda: 5 in received, 20.0, "step 5 without any command")
        offline = HydrostaticPlant.for_scenario(resolve("impact"))
        offline.measure()                     # the node samples step 0 once too (seeded noise)
        for k, volts in enumerate([2.0, 2.0, 2.0, 0.0, 0.0]):
            offline.step(volts)
            m, got = offline.measure()[0], received[k + 1]
            assert (got.position[0], got.velocity[0],
                    got.effort[0]) == (m.angle, m.speed, m.motor_torque), k
        # and it goes on so (a dead controller leaves the valve at null) until told otherwise
        spin_until(ros_node, lambda: diag and int(diag[-1]["steps"]) >= 6, 10.0,
                   "diagnostics after step 6")
        d = {k: int(v) for k, v in diag[-1].items() if v.isdigit()}
        assert d["rejected_commands"] == 3
        assert (d["steps_without_command"] == d["steps"] - 1
                and d["command_timeouts"] == d["steps"] - 3)
    except AssertionError as exc:                # say what the plant said (it exited? stuck?)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
        raise AssertionError(f"{exc}\nplant (exit {proc.returncode}) said:\n{out}") from None
    finally:
        destroy(ros_node, entities)             # a failed test leaves nothing on the probe
        if proc.returncode is None:              # not collected above
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    assert out.count("rejected valve commands:") == 1          # one burst, logged once
