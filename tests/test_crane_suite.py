"""The crane on the same node suite as the keel (plant_node, trajectory_node, nec_observer and
bilinear_observer, nec_controller) over real DDS, started by `hydro launch`: lockstep equal
to `hydro sim`, recorded and read back by a second reader, evaluated from its bag, swapped,
failed over, fault-injected and run in realtime like the keel."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from hydro_testing import hydro, spin_until, swap_bound

SWAP_AT, NAN_AT, DROP_AT, KILL_AT, RUN_FOR = 0.5, 0.8, 1.0, 1.3, 2.0


@pytest.fixture(scope="module")
def crane_run(tmp_path_factory):
    """A lockstep crane run with the bilinear observers active (the nec ones shadowing), recorded."""
    out = tmp_path_factory.mktemp("crane")
    res = hydro("launch", "--scenario", "multi_axis", "--duration", "1.0", "--observer", "bilinear",
                "--log", str(out / "log.npz"), "--record", str(out / "bag"), "--json", str(out / "run.json"))
    assert res.returncode == 0, res.stderr
    return out, res


@pytest.mark.dds
def test_the_crane_over_dds_equals_hydro_sim_number_for_number(crane_run):
    """Lockstep through topics: every joint's angle, every n_hat and every valve command of the
    DDS run equal the offline loop's exactly (1000 steps, three joints)."""
    from hydro_controller import closed_loop
    from hydro_plant.scenario import resolve

    out, _ = crane_run
    dds = np.load(out / "log.npz")
    offline = closed_loop.run(resolve("multi_axis"), "nec", observer="bilinear", duration=1.0).log
    assert dds["angle"].shape == (1000, 3)
    for field in ("angle", "speed", "pressure_a", "angle_ref", "disturbance_hat", "disturbance_true", "valve_volts"):
        assert not np.isnan(dds[field]).any(), field
        assert np.array_equal(dds[field], offline[field]), field
    assert np.ptp(dds["angle"][:, 1]) > 1e-4          # the boom moved (rad)
    report = json.loads((out / "run.json").read_text())
    assert report["joints"] == ["slew", "boom", "jib"] and report["steps_without_estimate"] == 0


@pytest.mark.dds
@pytest.mark.parametrize("compose", ["none", "trajectory+controller+observers"])
def test_the_crane_equals_hydro_sim_however_its_nodes_share_processes(tmp_path, compose):
    """The default arrangement (all in one process) is the fixture's run; each node alone and the
    plant alone with the others composed give the same numbers too (0.3 s, three joints)."""
    from hydro_controller import closed_loop
    from hydro_plant.scenario import resolve

    res = hydro("launch", "--scenario", "multi_axis", "--duration", "0.3", "--compose", compose,
                "--log", str(tmp_path / "log.npz"), "--json", str(tmp_path / "run.json"))
    assert res.returncode == 0, res.stderr
    dds = np.load(tmp_path / "log.npz")
    offline = closed_loop.run(resolve("multi_axis"), "nec", duration=0.3).log
    for field in ("angle", "speed", "pressure_a", "angle_ref", "disturbance_hat", "valve_volts"):
        assert dds[field].shape == (300, 3) and np.array_equal(dds[field], offline[field]), field
    assert len(json.loads((tmp_path / "run.json").read_text())["processes"]) == (5 if compose == "none" else 2)


@pytest.mark.dds
def test_the_crane_bag_holds_every_joint_in_one_message(crane_run):
    """A second reader (rosbags) decodes the recorded bag: one JointState per step with all three
    joints, one reference point per step with all three, a chamber pressure per joint named by its
    frame, and the commands name their observer."""
    from rosbags.highlevel import AnyReader

    out, _ = crane_run
    with AnyReader([out / "bag"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/joint_states"] >= 1000 and counts["/valve_command"] >= 1000 and counts["/estimate"] >= 1000
        assert counts["/pressure_a"] >= 3000
        conns = {c.topic: c for c in reader.connections}
        for topic, check in (
                ("/joint_states", lambda m: list(m.name) == ["slew", "boom", "jib"] and len(m.effort) == 3),
                ("/reference", lambda m: list(m.joint_names) == ["slew", "boom", "jib"]
                 and len(m.points[0].accelerations) == 3),
                ("/valve_command", lambda m: list(m.name) == ["slew_valve", "boom_valve", "jib_valve"]
                 and m.header.frame_id == "bilinear_observer")):
            _, _, raw = next(reader.messages(connections=[conns[topic]]))
            assert check(reader.deserialize(raw, conns[topic].msgtype)), topic
        frames = set()
        for _, _, raw in reader.messages(connections=[conns["/pressure_a"]]):
            frames.add(reader.deserialize(raw, conns["/pressure_a"].msgtype).header.frame_id)
            if len(frames) == 3:
                break
        assert frames == {"slew", "boom", "jib"}


@pytest.mark.dds
def test_a_crane_bag_plots_and_evaluates(crane_run):
    """hydro evaluate feeds the recorded readings and commands through the observers offline: the
    same design as the run's active one reproduces its recorded estimates exactly."""
    out, _ = crane_run
    res = hydro("plot", str(out / "bag"), "-o", str(out / "crane.png"))
    assert res.returncode == 0 and "steps, 3 axes" in res.stdout, res.stderr
    assert (out / "crane.png").stat().st_size > 10_000
    res = hydro("evaluate", str(out / "bag"), "--observer", "bilinear", "--json", str(out / "eval.json"))
    assert res.returncode == 0, res.stderr
    report = json.loads((out / "eval.json").read_text())
    assert set(report["axes"]) == {"slew", "boom", "jib"} and report["steps"] >= 999
    for name, axis in report["axes"].items():
        assert axis["new"] == axis["recorded"], name
        assert 0 < axis["new"]["rms_disturbance_error_Nm"] < 0.05 * 2.5e7 * 0.012, name


def test_crane_launch_refuses_a_one_joint_law_in_one_line():
    res = hydro("launch", "--scenario", "multi_axis", "--duration", "0.1", "--controller", "bls_quadratic",
                timeout=60)
    assert res.returncode == 2 and ("has 3 joints: --controller must be one of nec, exact_linearization, "
                                  "exact_linearization_integral, adrc, arc, pd") in res.stderr, res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.dds
def test_swap_faults_and_failover_on_the_crane(crane_run, tmp_path):
    """One lockstep crane run: swap bilinear -> nec at 0.5 s, a NaN command burst at 0.8 s, a 100 ms
    command drop-out at 1.0 s, and a SIGKILL of the active (nec) observer at 1.3 s. The swap is
    bumpless (until the burst the tracking error differs from the unswapped run by at most 1.5x
    the observers' torque-equivalent difference), every NaN is rejected, the controller fails over
    to the bilinear standby with no step without an estimate, and every joint stays in its range."""
    from hydro_plant.scenario import resolve

    res = hydro("launch", "--scenario", "multi_axis", "--duration", str(RUN_FOR), "--observer", "bilinear",
                "--swap", f"{SWAP_AT}:nec_observer", "--inject", f"nan:{NAN_AT}:0.05", f"dropout:{DROP_AT}:0.1",
                f"kill:{KILL_AT}:nec_observer", "--log", str(tmp_path / "f.npz"), "--json", str(tmp_path / "f.json"),
                timeout=400)
    assert res.returncode == 0, res.stderr
    report = json.loads((tmp_path / "f.json").read_text())
    assert report["observer_swaps"] >= 1 and report["observer_failovers"] >= 1
    assert report["observer_exits"] == {"nec_observer": -9} and report["active_observer_at_end"] == "bilinear_observer"
    assert report["steps_without_estimate"] == 0
    assert report["rejected_commands"] >= 50 and report["command_timeouts"] >= 50
    swapped, plain = np.load(tmp_path / "f.npz"), np.load(crane_run[0] / "log.npz")
    window = slice(0, int(NAN_AT * 1000))
    diff = np.abs((swapped["angle_ref"] - swapped["angle"])[window] - (plain["angle_ref"] - plain["angle"])[window])
    bound = swap_bound("multi_axis", SWAP_AT, NAN_AT)
    assert diff.max() <= 1.5 * bound, (diff.max(), bound)
    scenario = resolve("multi_axis")
    for j, joint in enumerate(scenario.truth.joints):
        assert joint.lower < swapped["angle"][:, j].min() and swapped["angle"][:, j].max() < joint.upper
        assert np.nanmax(swapped["pressure_a"][:, j]) <= joint.drive.relief_pressure
    assert report["controllers"]["nec"]["max_position_error_m"] < 0.05


@pytest.mark.dds
@pytest.mark.realtime               # 1 kHz on the wall clock: make test runs it alone, last
def test_the_crane_runs_in_realtime(tmp_path):
    """Realtime at 1 kHz on the wall clock: the run completes and every joint stays in its range
    (timing, not tracking, is load-dependent here)."""
    from hydro_plant.scenario import resolve

    res = hydro("launch", "--scenario", "multi_axis", "--duration", "1.0", "--mode", "realtime", "--no-standby",
                "--json", str(tmp_path / "rt.json"))
    assert res.returncode == 0, res.stderr
    report = json.loads((tmp_path / "rt.json").read_text())
    assert report["mode"] == "realtime" and isinstance(report["late_commands"], int)
    axes = report["controllers"]["nec"]["axes"]
    for joint in resolve("multi_axis").truth.joints:
        a = axes[joint.name]
        assert joint.lower < a["min_angle_rad"] and a["max_angle_rad"] < joint.upper, joint.name


@pytest.mark.dds
def test_the_nodes_take_the_crane_params_file_and_refuse_bad_parameters(ros_node, tmp_path):
    """crane.yaml configures the same nodes for the crane (here the controller's law); a law that
    does not apply to three joints ends the controller at start with one line and exit 2."""
    import signal
    from pathlib import Path

    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    config = Path(__file__).resolve().parents[1] / "ros_ws/src/hydro_bringup/hydro_bringup/config/crane.yaml"
    params = tmp_path / "crane.yaml"
    params.write_text(config.read_text().replace("law: nec ", "law: pd  "))
    exe = str(Path(sys.prefix) / "lib/hydro_controller/nec_controller")
    proc = subprocess.Popen([exe, "--ros-args", "--params-file", str(params)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        client = ros_node.create_client(GetParameters, "/nec_controller/get_parameters")
        spin_until(ros_node, client.service_is_ready, 60.0, "the controller's parameter service")
        future = client.call_async(GetParameters.Request(names=["law", "scenario"]))
        spin_until(ros_node, future.done, 20.0, "its parameters")
        assert [parameter_value_to_python(v) for v in future.result().values] == ["pd", "multi_axis"]
        ros_node.destroy_client(client)
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    res = subprocess.run([exe, "--ros-args", "-p", "scenario:=multi_axis", "-p", "law:=bls_quadratic"],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "applies to one joint only" in res.stderr and "Traceback" not in res.stderr
