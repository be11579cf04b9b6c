"""
What shares a process: --compose groups, the launcher's containers and the container's arguments.

No ROS node starts here (the container over DDS is tested in tests/test_container.py).
"""
from pathlib import Path

import pytest

from hydro_bringup.launch.container import ContainerArgumentError, NODES, split_arguments
from hydro_bringup.launch.processes import ContainerProcess, NodeProcess, compose
from hydro_bringup.launch.run import parse_compose
from hydro_testing import hydro

SUITE = [("plant", "hydro_plant", "plant_node"), ("trajectory_node", "hydro_controller",
                                                  "trajectory_node"),
         ("nec_observer", "hydro_observer", "nec_observer"),
         ("bilinear_observer", "hydro_observer", "bilinear_observer"),
         ("nec_controller", "hydro_controller", "nec_controller")]


def suite(tmp_path: Path) -> list[NodeProcess]:
    return [NodeProcess(name, pkg, exe, {"scenario": "nominal"}, tmp_path,
                        extra_args=["-r", "valve_command:=injected"] if name == "plant" else [])
            for name, pkg, exe in SUITE]


def test_groups_name_nodes_or_aliases_and_refuse_unknown_or_doubled_names():
    assert parse_compose("trajectory+controller+observers") == [
        ["trajectory_node", "nec_controller", "nec_observer", "bilinear_observer"]]
    assert parse_compose("plant+nec,controller+trajectory_node") == [
        ["plant", "nec_observer"], ["nec_controller", "trajectory_node"]]
    assert parse_compose("none") == []
    assert parse_compose("all") == [["plant", "trajectory_node", "nec_observer",
                                     "bilinear_observer", "nec_controller", "fault_injector"]]
    with pytest.raises(ValueError, match="unknown node 'recorder'.*the recorder always runs"):
        parse_compose("plant+recorder")
    with pytest.raises(ValueError, match="node 'nec_observer' is in two groups"):
        parse_compose("nec+controller,observers")


def test_a_container_runs_each_node_with_the_arguments_it_would_have_alone(tmp_path):
    processes = compose(suite(tmp_path), parse_compose("plant+controller,observers"))
    assert [p.node_names for p in processes] == [
        ["hydro_container_1", "plant", "nec_controller"], ["trajectory_node"],
        ["hydro_container_2", "nec_observer", "bilinear_observer"]]
    first = processes[0]
    assert isinstance(first, ContainerProcess) and first.executable == "container"
    # the container's own arguments, then per node its package, executable and ROS arguments,
    # exactly the ones it gets when it runs alone
    own, nodes = split_arguments(first.argv()[1:])
    assert own == ["--ros-args", "-r", "__node:=hydro_container_1", "--"]
    alone = {m.name: m.ros_args() for m in first.members}
    assert nodes == [("hydro_plant", "plant_node", alone["plant"]),
                     ("hydro_controller", "nec_controller", alone["nec_controller"])]
    assert "valve_command:=injected" in alone["plant"]
    # a group with one node of the run left (no standby) runs it alone
    lone = compose([p for p in suite(tmp_path) if p.name != "bilinear_observer"],
                   parse_compose("observers"))
    assert all(not isinstance(p, ContainerProcess) for p in lone) and len(lone) == 4


def test_the_container_refuses_a_malformed_command_line_in_one_line():
    with pytest.raises(ContainerArgumentError, match="no node to run"):
        split_arguments(["--ros-args", "-r", "__node:=c"])
    with pytest.raises(ContainerArgumentError, match="no node 'hydro_plant nope' to compose"):
        split_arguments(["--node", "hydro_plant", "nope"])
    with pytest.raises(ContainerArgumentError, match="must be ROS arguments"):
        split_arguments(["--node", "hydro_plant", "plant_node", "-p", "x:=1"])
    assert ("hydro_plant", "plant_node") in NODES and len(NODES) >= 6


def test_hydro_launch_refuses_an_unknown_compose_group_in_one_line():
    out = hydro("launch", "--scenario", "nominal", "--compose", "plant+rudder")
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    assert "unknown node 'rudder' in --compose 'plant+rudder'" in out.stderr


def test_param_sets_a_node_parameter_in_the_arguments_it_starts_with_and_refuses_bad_items(
        tmp_path):
    from hydro_bringup.commands.launch import parse_node_parameters
    from hydro_bringup.errors import UserError
    from hydro_bringup.launch.processes import LaunchError
    from hydro_bringup.launch.run import SuiteConfig, node_processes
    from hydro_plant.scenario import resolve

    params = parse_node_parameters(["nec_controller:estimate_timeout_periods:=5000",
                                    "plant:command_timeout:=0.08",
                                    "nec_controller:law:=adrc"])
    assert params == {"nec_controller": {"estimate_timeout_periods": 5000, "law": "adrc"},
                      "plant": {"command_timeout": 0.08}}
    cfg = SuiteConfig(scenario=resolve("nominal"), compose=[], node_params=params)
    processes = {p.name: p for p in node_processes(cfg, "nominal", tmp_path)}
    controller = processes["nec_controller"].ros_args()
    # over the suite's own value (the law it was launched with), as given
    assert "estimate_timeout_periods:=5000" in controller and "law:=adrc" in controller
    assert "law:=nec" not in controller
    assert "command_timeout:=0.08" in processes["plant"].ros_args()
    for bad in ["nec_controller:estimate_timeout_periods=5000", "plant:=1", ":x:=1",
                "plant:x:=[1, 2]"]:
        with pytest.raises(UserError, match="--param"):
            parse_node_parameters([bad])
    with pytest.raises(LaunchError, match="--param names nec_controlr: not a node of this run"):
        node_processes(SuiteConfig(scenario=resolve("nominal"), compose=[],
                                   node_params={"nec_controlr": {"x": 1}}), "nominal", tmp_path)


def test_a_foreign_publisher_met_before_its_name_is_named_by_its_gid():
    from hydro_bringup.launch.domain_check import ForeignWatch, named_by_gid
    from hydro_ros.publisher_guard import UNKNOWN_NODE, Publisher

    class Graph:                              # the graph as the watch sees it: the name known
        def get_node_names_and_namespaces(self):
            return [("intruder", "/")]

        def get_publishers_info_by_topic(self, topic):
            class Info:
                node_name, node_namespace, endpoint_gid = "intruder", "/", bytes([1, 2])
            return [Info()] if topic == "/valve_command" else []

    watch = ForeignWatch(Graph(), ["/plant"], {"/valve_command": {"/nec_controller"}})
    watch.poll()
    # the plant's guard met it a moment earlier, before the graph knew its name
    seen = [Publisher("/valve_command", "/" + UNKNOWN_NODE, "0102").as_dict(),
            Publisher("/valve_command", "/other", "ffff").as_dict()]
    assert named_by_gid(seen, watch.names) == [
        {"node": "intruder", "namespace": "/", "gid": "0102", "topic": "/valve_command"},
        {"node": "other", "namespace": "/", "gid": "ffff", "topic": "/valve_command"}]
    assert watch.report() == ["/intruder on /valve_command (endpoint gid 0102)"]


def test_the_look_at_the_domain_is_four_seconds_unless_told_and_refuses_a_bad_value(
        monkeypatch):
    from hydro_bringup.launch.domain_check import (DISCOVERY_WAIT, DISCOVERY_WAIT_VARIABLE,
                                                   discovery_wait)
    from hydro_bringup.launch.processes import LaunchError

    monkeypatch.delenv(DISCOVERY_WAIT_VARIABLE, raising=False)
    assert discovery_wait() == DISCOVERY_WAIT == 4.0
    monkeypatch.setenv(DISCOVERY_WAIT_VARIABLE, "0.5")
    assert discovery_wait() == 0.5
    for bad in ("soon", "-1", "nan", "61"):
        monkeypatch.setenv(DISCOVERY_WAIT_VARIABLE, bad)
        with pytest.raises(LaunchError, match=f"HYDRO_DISCOVERY_WAIT='{bad}': must be a time"):
            discovery_wait()
    out = hydro("launch", "--scenario", "nominal", "--discovery-wait", "90")
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    assert "--discovery-wait must be in [0, 60] s, got 90" in out.stderr
