"""Node parameters: --params-file, validation at start (exit 2, one line) and at runtime (rejected, runs on)."""
from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from hydro_testing import spin_until


CONFIG = Path(__file__).resolve().parents[1] / "ros_ws/src/hydro_bringup/hydro_bringup/config/hydro.yaml"


def start(module_main: str, *ros_args: str, name: str):
    code = f"import sys; from {module_main.rsplit(':', 1)[0]} import {module_main.rsplit(':', 1)[1]} as m; sys.exit(m())"
    return subprocess.Popen([sys.executable, "-c", code, "--ros-args", "-r", f"__node:={name}", *ros_args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def call(node, service_type, name: str, request, timeout: float = 20.0):
    client = node.create_client(service_type, name)
    spin_until(node, client.service_is_ready, timeout, f"service {name}")
    future = client.call_async(request)
    spin_until(node, future.done, timeout, f"reply of {name}")
    node.destroy_client(client)
    return future.result()


def get(node, target: str, names: list[str]):
    from rcl_interfaces.srv import GetParameters

    res = call(node, GetParameters, f"/{target}/get_parameters", GetParameters.Request(names=names))
    from rclpy.parameter import parameter_value_to_python

    return [parameter_value_to_python(v) for v in res.values]


def set_(node, target: str, name: str, value):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    return call(node, SetParameters, f"/{target}/set_parameters", req).results[0]


def stop(proc):
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    return err


@pytest.mark.dds                   # a controller node process
def test_params_file_and_runtime_gain_changes_of_the_controller(ros_node, tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text(CONFIG.read_text().replace("law: nec ", "law: pd  ").replace(
        "controller_bandwidth: 6.0", "controller_bandwidth: 5.0").replace("nec_controller:", "ctl_params_test:"))
    proc = start("hydro_controller.controller_node:main", "--params-file", str(params), name="ctl_params_test")
    try:
        assert get(ros_node, "ctl_params_test", ["law", "controller_bandwidth", "scenario"]) == ["pd", 5.0, "nominal"]
        bad = set_(ros_node, "ctl_params_test", "controller_bandwidth", -1.0)
        assert not bad.successful and bad.reason
        good = set_(ros_node, "ctl_params_test", "controller_bandwidth", 8.0)
        assert good.successful
        assert get(ros_node, "ctl_params_test", ["controller_bandwidth"]) == [8.0]
        ro = set_(ros_node, "ctl_params_test", "law", "nec")
        assert not ro.successful                                        # read-only while running
    finally:
        err = stop(proc)
    assert "controller redesigned" in err


@pytest.mark.dds                   # an observer node process
def test_observer_gains_change_while_running_and_bad_designs_are_rejected(ros_node):
    proc = start("hydro_observer.observer_node:main_bilinear", name="obs_params_test")
    try:
        bad = set_(ros_node, "obs_params_test", "design", "magic")
        assert not bad.successful and "must be one of lqe, bandwidth" in bad.reason
        assert set_(ros_node, "obs_params_test", "observer_bandwidth", 40.0).successful
        assert set_(ros_node, "obs_params_test", "design", "bandwidth").successful
        assert get(ros_node, "obs_params_test", ["design", "observer_bandwidth"]) == ["bandwidth", 40.0]
    finally:
        err = stop(proc)
    assert "observer redesigned" in err


@pytest.mark.dds                   # controller node processes
@pytest.mark.parametrize("args, message", [
    (["-p", "law:=magic"], "parameter 'law' must be one of"),
    (["-p", "lawz:=pd"], "unknown parameter(s) lawz"),
    (["-p", "scenario:=no_such_scenario"], "no scenario named 'no_such_scenario'"),
    (["-p", "controller_bandwidth:=-3.0"], "controller_bandwidth"),
])
def test_a_bad_parameter_at_start_is_one_line_and_exit_2(args, message):
    proc = start("hydro_controller.controller_node:main", *args, name="ctl_bad_start")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert message in err and "Traceback" not in err


def _params_file(tmp_path: Path, text: str | None) -> Path:
    path = tmp_path / "params.yaml"
    if text is not None:
        path.write_text(text)
    return path


@pytest.mark.parametrize("text, message", [
    ("nec_controller:\n  ros__parameters:\n    law: [unclosed\n", "is not valid YAML (line 4"),
    ("just a string\n", "must map node names to"),
    ("nec_controller:\n  law: pd\n", "entry 'nec_controller' needs a 'ros__parameters' mapping"),
    (None, "cannot be read: No such file"),
])
def test_a_parameter_file_of_the_wrong_shape_is_refused_in_one_line(text, message, tmp_path):
    """What every node's start (node_runner.run_node) checks before rclpy reads the file."""
    from hydro_ros.node_runner import check_params_files, start_error

    path = _params_file(tmp_path, text)
    with pytest.raises(ValueError) as refused:
        check_params_files(["nec_controller", "--ros-args", "-r", "__node:=nec_controller",
                            "--params-file", str(path)])
    line = start_error(refused.value)
    assert message in line and str(path) in line and "\n" not in line, line
    # a file given before --ros-args is not a ROS argument: not looked at
    check_params_files(["nec_controller", "--params-file", str(path)])


@pytest.mark.dds                   # controller node processes: rclpy reads the file
@pytest.mark.parametrize("text, message", [
    ("/**:\n  ros__parameters:\n    controller_bandwidth: 5000.0\n", "controller_bandwidth"),
    ("/**:\n  ros__parameters:\n    no_such_parameter: 1\n", "unknown parameter(s) no_such_parameter"),
])
def test_a_bad_parameter_file_is_one_line_and_exit_2(text, message, tmp_path):
    """A well-formed file with a value or name the node refuses: end to end, one line, exit 2."""
    path = _params_file(tmp_path, text)
    proc = start("hydro_controller.controller_node:main", "--params-file", str(path), name="nec_controller")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    refusal = [line for line in err.splitlines() if "refusing to start" in line]
    assert len(refusal) == 1 and message in refusal[0] and "Traceback" not in err, err
