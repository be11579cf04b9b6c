"""`hydro_bringup container` over DDS: composed nodes keep their own names, parameters and remappings,
one can be unloaded while the others run on, and a bad parameter is refused in one line."""
from __future__ import annotations

import signal
import subprocess
import sys

import pytest

from hydro_testing import spin_until

pytestmark = pytest.mark.dds      # every test here starts ROS 2 nodes


def container(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hydro_bringup.launch.container", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def parameter(node, target: str, name: str):
    from rcl_interfaces.srv import GetParameters

    client = node.create_client(GetParameters, f"/{target}/get_parameters")
    try:
        spin_until(node, client.service_is_ready, 30.0, f"{target}'s parameter service")
        future = client.call_async(GetParameters.Request(names=[name]))
        spin_until(node, future.done, 30.0, f"{target}'s answer")
        return future.result().values[0]
    finally:
        node.destroy_client(client)


def test_composed_nodes_have_their_own_names_parameters_and_remappings(ros_node, tmp_path):
    from std_srvs.srv import Trigger

    params = tmp_path / "observer.yaml"
    params.write_text("nec_fast:\n  ros__parameters:\n    autostart: inactive\n    design: bandwidth\n"
                      "    observer_bandwidth: 40.0\n")
    proc = container("--ros-args", "-r", "__node:=composed_test", "--",
                     "--node", "hydro_controller", "trajectory_node", "--ros-args", "-r", "__node:=traj_b",
                     "-r", "reference:=reference_b", "-p", "scenario:=impact", "--",
                     "--node", "hydro_observer", "nec_observer", "--ros-args", "-r", "__node:=nec_fast",
                     "--params-file", str(params))
    try:
        spin_until(ros_node, lambda: {"composed_test", "traj_b", "nec_fast"} <= set(ros_node.get_node_names()),
                   60.0, "the composed nodes on the graph")
        # each node's remapping is its own: traj_b publishes on reference_b, nec_fast on estimate
        spin_until(ros_node, lambda: {i.node_name for i in ros_node.get_publishers_info_by_topic("/reference_b")}
                   == {"traj_b"}, 30.0, "traj_b on /reference_b")
        assert "traj_b" not in {i.node_name for i in ros_node.get_publishers_info_by_topic("/reference")}
        # the params file applies to nec_fast (by its remapped name), -p to traj_b only
        assert parameter(ros_node, "nec_fast", "observer_bandwidth").double_value == 40.0
        assert parameter(ros_node, "nec_fast", "scenario").string_value == "nominal"
        assert parameter(ros_node, "traj_b", "scenario").string_value == "impact"
        # unloading one node leaves the other running
        client = ros_node.create_client(Trigger, "/composed_test/unload/traj_b")
        spin_until(ros_node, client.service_is_ready, 30.0, "the unload service")
        future = client.call_async(Trigger.Request())
        spin_until(ros_node, future.done, 30.0, "the unload answer")
        assert future.result().success
        spin_until(ros_node, lambda: "traj_b" not in ros_node.get_node_names(), 30.0, "traj_b gone")
        assert "nec_fast" in ros_node.get_node_names() and proc.poll() is None
        ros_node.destroy_client(client)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        assert "node 'traj_b' unloaded" in err and "Traceback" not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def test_a_bad_parameter_of_a_composed_node_is_refused_in_one_line():
    proc = container("--node", "hydro_controller", "trajectory_node", "--ros-args", "-p", "scenario:=nominal", "--",
                     "--node", "hydro_plant", "plant_node", "--ros-args", "-p", "comand_timeout:=0.1")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2
    lines = [line for line in err.splitlines() if "refusing" in line]
    assert lines == [line for line in err.splitlines() if line.strip() and "[INFO]" not in line]
    assert "hydro_plant plant_node: unknown parameter(s) comand_timeout" in lines[0]
