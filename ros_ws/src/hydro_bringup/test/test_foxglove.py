"""
The live view's pieces that need no DDS: parameter names and values, the layout, the options.

The live view itself, with a real Foxglove-protocol client against a running suite, is
tests/test_live_view.py (marked dds).
"""
from __future__ import annotations

import json
import os
import re
import socket
from pathlib import Path

import pytest

from hydro_testing import hydro

LAYOUT = Path(__file__).resolve().parents[1] / "hydro_bringup" / "config" / "foxglove_layout.json"
SHARED = Path(os.environ.get("HYDRO_SHARED", Path(__file__).resolve().parents[5] / "shared"))


@pytest.mark.parametrize("name, split", [
    ("/nec_controller.controller_bandwidth", ("/nec_controller", "controller_bandwidth")),
    ("/boat1/plant.command_timeout", ("/boat1/plant", "command_timeout")),
    ("/plant.qos_overrides./clock.publisher.depth",
     ("/plant", "qos_overrides./clock.publisher.depth")),
])
def test_a_foxglove_parameter_name_is_the_node_then_the_parameter(name, split):
    from hydro_bringup.live.foxglove_parameters import split_name

    assert split_name(name) == split


@pytest.mark.parametrize("name", ["controller_bandwidth", "/nec_controller", "nec.x", "/.x",
                                  "/nec_controller."])
def test_a_name_without_node_and_parameter_is_refused_naming_it(name):
    from hydro_bringup.live.foxglove_parameters import split_name

    with pytest.raises(ValueError, match=re.escape(repr(name))):
        split_name(name)


def test_values_take_the_declared_type_where_json_cannot_tell():
    from hydro_bringup.live.foxglove_parameters import ros_value
    from hydro_ros.parameter_values import (BOOL, DOUBLE, DOUBLE_ARRAY, INTEGER, INTEGER_ARRAY,
                                            STRING, native_value)

    # 8 from JSON for a double parameter is 8.0; for an integer one it stays 8
    assert (ros_value(8, DOUBLE).type, ros_value(8, DOUBLE).double_value) == (DOUBLE, 8.0)
    assert (ros_value(8, INTEGER).type, ros_value(8, INTEGER).integer_value) == (INTEGER, 8)
    # a value of another kind keeps its own type: the node refuses it with its reason
    assert ros_value("fast", DOUBLE).type == STRING
    assert ros_value(True, DOUBLE).type == BOOL
    assert ros_value([1, 2], INTEGER_ARRAY).type == INTEGER_ARRAY
    assert ros_value([1, 2.5], INTEGER_ARRAY).type == DOUBLE_ARRAY
    for native in (8.5, "nec_observer", True, [1.0, 2.0], ["a", "b"], b"\x00\xff"):
        value = ros_value(native, DOUBLE)
        assert native_value(value) == native
    with pytest.raises(ValueError, match="cannot hold"):
        ros_value({"a": 1}, DOUBLE)


def test_a_double_goes_to_foxglove_as_a_double():
    from foxglove import ParameterType

    from hydro_bringup.live.foxglove_parameters import DOUBLE, foxglove_parameter, ros_value

    p = foxglove_parameter("/nec_controller.controller_bandwidth", ros_value(6, DOUBLE))
    assert p.get_value() == 6.0 and isinstance(p.get_value(), float)
    assert p.type == ParameterType.Float64


def _panels(layout: dict) -> dict[str, dict]:
    return layout["configById"]


def _layout_ids(tree) -> list[str]:
    if isinstance(tree, str):
        return [tree]
    return _layout_ids(tree["first"]) + _layout_ids(tree["second"])


# a message path: /topic, optional {field==value} filter, then .field[index]...
PATH = re.compile(r"^(?P<topic>/[a-z_/]+)(?:\{(?P<filter>[^}]*)\})?(?P<fields>(?:\.[a-z_]+"
                  r"(?:\[\d+\])?)+)$")


def _field_type(type_name: str, fields: str) -> str:
    """Walk .a.b[0].c through the message's declared fields; the leaf's ROS type."""
    from hydro_bringup.bag.definitions import message_class

    current = type_name
    for part in fields.strip(".").split("."):
        name, _, index = part.partition("[")
        cls = message_class(current)
        assert cls is not None, current
        declared = cls.get_fields_and_field_types()
        assert name in declared, f"{current} has no field {name!r}"
        current = declared[name]
        if index:
            assert current.startswith("sequence<"), f"{name} of {type_name} is not an array"
            current = current[len("sequence<"):-1]
        if "/" in current and "/msg/" not in current:
            current = current.replace("/", "/msg/")
    return current


def test_every_plot_of_the_layout_reads_a_field_the_suite_publishes():
    from hydro_bringup.launch.run import RECORDED_TOPICS

    types = {"/joint_states": "sensor_msgs/msg/JointState", "/truth": "sensor_msgs/msg/JointState",
             "/estimate": "sensor_msgs/msg/JointState",
             "/valve_command": "sensor_msgs/msg/JointState",
             "/reference": "trajectory_msgs/msg/JointTrajectory",
             "/pressure_a": "sensor_msgs/msg/FluidPressure",
             "/pressure_b": "sensor_msgs/msg/FluidPressure",
             "/valve_flow": "geometry_msgs/msg/Vector3Stamped",
             "/heel": "sensor_msgs/msg/Imu"}
    assert set(types) <= set(RECORDED_TOPICS)
    layout = json.loads(LAYOUT.read_text())
    panels = _panels(layout)
    # every panel is placed, every placed panel configured
    assert sorted(_layout_ids(layout["layout"])) == sorted(panels)
    scripts = {s["name"]: s["sourceCode"] for s in layout.get("userNodes", {}).values()}
    script_outputs = {re.search(r'output = "([^"]+)"', code).group(1) for code in scripts.values()}
    plotted = []
    for panel_id, config in panels.items():
        if not panel_id.startswith("Plot!"):
            continue
        for series in config["paths"]:
            match = PATH.match(series["value"])
            assert match, series["value"]
            topic = match["topic"]
            if topic in script_outputs:
                plotted.append(topic)
                continue
            assert topic in types, f"{series['value']}: {topic} is not a topic of the suite"
            leaf = _field_type(types[topic], match["fields"])
            assert leaf in ("double", "float"), f"{series['value']} is a {leaf}, not a number"
            if match["filter"]:
                key, value = match["filter"].split("==")
                assert _field_type(types[topic], "." + key) == "string"
                assert value.strip('"') == "keel_cant"
            plotted.append(series["value"])
    text = " ".join(plotted)
    # what the issue asks to see: q and q_d, the error, n and n_hat, both pressures, the valve
    for wanted in ("/joint_states.position[0]", "/reference.points[0].positions[0]",
                   "/truth.effort[0]", "/estimate.effort[0]", "/pressure_a", "/pressure_b",
                   "/valve_command.effort[0]", "/valve_flow", "vector.z"):
        assert wanted in text, wanted
    assert script_outputs & set(plotted), "the tracking error (a user script) is not plotted"
    kinds = {panel_id.split("!")[0] for panel_id in panels}
    assert {"Plot", "DiagnosticSummary", "DiagnosticStatusPanel", "Parameters"} <= kinds


def test_the_tracking_error_script_reads_the_suite_topics():
    layout = json.loads(LAYOUT.read_text())
    (script,) = [s["sourceCode"] for s in layout["userNodes"].values()]
    inputs = re.search(r"inputs = \[([^\]]*)\]", script).group(1)
    assert sorted(re.findall(r'"([^"]+)"', inputs)) == ["/joint_states", "/reference"]
    # matched by the step's stamp, the reference minus the measured angle
    assert "header.stamp" in script and "positions" in script and "position" in script


@pytest.mark.parametrize("args, message", [
    (["--foxglove-host", "0.0.0.0"], "--foxglove-host needs --foxglove [PORT]"),
    (["--foxglove", "70000"], "must be a TCP port 0..65535, got '70000'"),
    (["--foxglove", "8765", "--foxglove-host", "192.0.2.1"], "cannot serve there"),
])
def test_bad_foxglove_options_are_one_line(args, message):
    got = hydro("launch", "--scenario", "nominal", *args)
    assert got.returncode == 2 and message in got.stderr, got.stderr
    assert len(got.stderr.strip().splitlines()) == 1


def test_a_port_in_use_is_refused_before_anything_starts():
    bag = SHARED / "rosbag2_reference" / "cdr_test"
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        for command in (["launch", "--scenario", "nominal"], ["replay", str(bag)]):
            got = hydro(*command, "--foxglove", str(port))
            assert got.returncode == 2, got.stderr
            assert (f"--foxglove {port} --foxglove-host 127.0.0.1: cannot serve there"
                    in got.stderr), got.stderr
            assert len(got.stderr.strip().splitlines()) == 1


def test_a_topic_off_the_graph_for_a_moment_keeps_its_channel():
    # 2026-12-20, make test: the live view closed /estimate's channel when the topic left one
    # graph poll (an observer's shadow subscription going before its publisher was discovered);
    # the client's subscription went with it and no estimate reached it
    import foxglove

    from hydro_bringup.live import live_view

    graph = {"/estimate": ["sensor_msgs/msg/JointState"]}
    view = live_view.LiveViewNode.__new__(live_view.LiveViewNode)
    view.context_fox = foxglove.Context()
    view.channels, view.types, view.vanished = {}, {}, {}
    view.subscriptions_raw, view.skipped = {}, set()
    view.get_topic_names_and_types = lambda: list(graph.items())
    view.get_logger = lambda: None
    view.discover(now=0.0)
    channel = view.channels["/estimate"]
    graph.clear()                                       # off the graph for one poll and more
    view.discover(now=0.2)
    view.discover(now=0.2 + live_view.VANISH_GRACE - 0.01)
    assert view.channels["/estimate"] is channel
    graph["/estimate"] = ["sensor_msgs/msg/JointState"]  # back: the same channel, the same id
    view.discover(now=3.0)
    assert view.channels["/estimate"] is channel and not view.vanished
    graph.clear()                                       # gone for good: closed after the grace
    view.discover(now=4.0)
    view.discover(now=4.0 + live_view.VANISH_GRACE)
    assert "/estimate" not in view.channels and "/estimate" not in view.types
