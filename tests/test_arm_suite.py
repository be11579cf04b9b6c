"""The several-axis node suite over real DDS (arm_plant, arm_trajectory, arm_observer,
arm_controller), started by `hydro launch`, recorded, and read back by a second reader."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from hydro_testing import hydro


@pytest.fixture(scope="module")
def arm_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("arm")
    res = hydro("launch", "--scenario", "multi_axis", "--duration", "1.0", "--log", str(out / "log.npz"),
                "--record", str(out / "bag"), "--json", str(out / "run.json"))
    assert res.returncode == 0, res.stderr
    return out, res


@pytest.mark.dds
def test_the_arm_suite_over_dds_equals_hydro_sim_number_for_number(arm_run):
    """Lockstep through topics: every joint's angle, every n_hat and every valve command of the
    DDS run equal the offline loop's exactly (1000 steps, three joints)."""
    from hydro_controller import arm_loop
    from hydro_plant.scenario import resolve

    out, _ = arm_run
    dds = np.load(out / "log.npz")
    offline = arm_loop.run(resolve("multi_axis"), "nec", duration=1.0).log
    assert dds["angle"].shape == (1000, 3)
    for field in ("angle", "speed", "pressure_a", "angle_ref", "disturbance_hat", "disturbance_true", "valve_volts"):
        assert not np.isnan(dds[field]).any(), field
        assert np.array_equal(dds[field], offline[field]), field
    assert np.ptp(dds["angle"][:, 1]) > 1e-4          # the boom moved (rad)


@pytest.mark.dds
def test_the_arm_bag_holds_every_joint_in_one_message(arm_run):
    """A second reader (rosbags) decodes the recorded bag: one JointState per step with all three
    joints, one reference point per step with all three, and the commands name their observer."""
    from rosbags.highlevel import AnyReader

    out, _ = arm_run
    with AnyReader([out / "bag"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/joint_states"] >= 1000 and counts["/valve_command"] >= 1000 and counts["/estimate"] >= 1000
        conns = {c.topic: c for c in reader.connections}
        for topic, check in (
                ("/joint_states", lambda m: list(m.name) == ["slew", "boom", "jib"] and len(m.effort) == 3),
                ("/reference", lambda m: list(m.joint_names) == ["slew", "boom", "jib"]
                 and len(m.points[0].accelerations) == 3),
                ("/valve_command", lambda m: list(m.name) == ["slew_valve", "boom_valve", "jib_valve"]
                 and m.header.frame_id == "arm_observer")):
            _, _, raw = next(reader.messages(connections=[conns[topic]]))
            assert check(reader.deserialize(raw, conns[topic].msgtype)), topic


@pytest.mark.dds
def test_an_arm_bag_plots_and_evaluate_refuses_it_in_one_line(arm_run):
    out, _ = arm_run
    res = hydro("plot", str(out / "bag"), "-o", str(out / "arm.png"))
    assert res.returncode == 0 and "1000 steps, 3 axes" in res.stdout, res.stderr
    assert (out / "arm.png").stat().st_size > 10_000
    res = hydro("evaluate", str(out / "bag"))
    assert res.returncode == 2 and "hydro evaluate takes one-axis scenarios only" in res.stderr
    assert "Traceback" not in res.stderr


def test_arm_launch_refuses_what_it_does_not_run():
    for extra, message in ((["--mode", "realtime"], "without --mode realtime"),
                           (["--controller", "bls_quadratic"], "--controller must be one of nec, exact_linearization, pd")):
        res = hydro("launch", "--scenario", "multi_axis", "--duration", "0.1", *extra, timeout=60)
        assert res.returncode == 2 and message in res.stderr and "Traceback" not in res.stderr, res.stderr


@pytest.mark.dds
def test_arm_nodes_take_the_params_file_and_refuse_bad_parameters(ros_node, tmp_path):
    """arm.yaml configures the arm nodes (here the controller's law); a bad value or a one-axis
    scenario ends a node at start with one line and exit 2."""
    import signal
    from pathlib import Path

    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    from hydro_testing import spin_until

    config = Path(__file__).resolve().parents[1] / "ros_ws/src/hydro_bringup/hydro_bringup/config/arm.yaml"
    params = tmp_path / "arm.yaml"
    params.write_text(config.read_text().replace("law: nec ", "law: pd  "))
    proc = subprocess.Popen([str(Path(sys.prefix) / "lib/hydro_controller/arm_controller"), "--ros-args",
                             "--params-file", str(params)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        client = ros_node.create_client(GetParameters, "/arm_controller/get_parameters")
        spin_until(ros_node, client.service_is_ready, 60.0, "the arm controller's parameter service")
        future = client.call_async(GetParameters.Request(names=["law", "scenario"]))
        spin_until(ros_node, future.done, 20.0, "its parameters")
        assert [parameter_value_to_python(v) for v in future.result().values] == ["pd", "multi_axis"]
        ros_node.destroy_client(client)
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    for exe, args, message in (
            ("hydro_observer/arm_observer", ["-p", "kind:=kalman"], "parameter 'kind' must be one of nec, bilinear"),
            ("hydro_plant/arm_plant", ["-p", "scenario:=nominal"], "has one axis: run it with the plant_node node")):
        res = subprocess.run([str(Path(sys.prefix) / "lib" / exe), "--ros-args", *args], capture_output=True,
                             text=True, timeout=60)
        assert res.returncode == 2 and message in res.stderr and "Traceback" not in res.stderr, res.stderr
