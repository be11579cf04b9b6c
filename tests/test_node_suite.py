"""The node suite over real DDS, started by `hydro launch` (composed by default, or as separate processes).

(1) a lockstep run through topics equals `hydro sim` of the same scenario, bit for bit, however
    the nodes share processes (--compose);
(2) a realtime run at 1 kHz completes and reports its late-command count;
(3) Ctrl-C on the launcher leaves no process behind;
(4) a node killed mid-run makes the launcher exit non-zero, naming the node;
(5) several laws run the suite once each, each equal to `hydro sim` of that law;
(6) offshore (the sea, a heeled boat, the IMU heel) over DDS equals `hydro sim` bit for bit;
(7) a scenario's `tuning:` is applied by the controller and the observers as by `hydro sim`.
"""
from __future__ import annotations

import dataclasses
import json
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from hydro_testing import alive, descendants, spin_until, start_hydro

pytestmark = pytest.mark.dds      # every test here starts ROS 2 node processes


# every arrangement of the nodes in processes (--compose): the default, each node alone, all in
# one, and a mix; the numbers must not depend on it
ARRANGEMENTS = [(None, 1.0, 1), ("none", 0.5, 5), ("trajectory+controller+observers", 0.5, 2),
                ("plant+controller,trajectory+observers", 0.5, 2)]


@pytest.mark.parametrize("compose, duration, processes", ARRANGEMENTS)
def test_lockstep_run_over_dds_equals_the_offline_simulation(tmp_path, compose, duration, processes):
    from hydro_controller.closed_loop import run
    from hydro_plant.scenario import resolve

    log = tmp_path / "run.npz"
    proc = start_hydro("launch", "--scenario", "mismatch", "--duration", str(duration), "--log", str(log),
                       "--json", str(tmp_path / "run.json"), *(["--compose", compose] if compose else []))
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err
    dds = np.load(log)
    offline = run(resolve("mismatch"), "nec", duration=duration).log
    assert not np.isnan(dds["angle"]).any() and len(dds["angle"]) == round(duration * 1000)
    # bit for bit: the nodes compute with the same library calls on the same numbers
    for field in ("angle", "speed", "pressure_a", "pressure_b", "angle_ref", "disturbance_hat",
                  "disturbance_true", "valve_volts", "heel", "heel_measured"):
        assert np.array_equal(dds[field], offline[field]), field
    # `heel` carries the IMU's heel (0.1 deg noise about mismatch's level boat), `truth` the true
    assert np.all(dds["heel"] == 0.0)
    assert np.std(dds["heel_measured"]) == pytest.approx(np.radians(0.1), rel=0.15)
    report = json.loads((tmp_path / "run.json").read_text())
    assert set(report["controllers"]["nec"]) >= {"rms_error_rad", "max_pressure_Pa", "observer_settle_time_s"}
    assert all(code == 0 for code in report["node_exit_codes"].values())
    assert len(report["processes"]) == processes and len(report["node_exit_codes"]) == 5
    assert sorted(n for p in report["processes"] for n in p) == sorted(report["node_exit_codes"])


def test_a_scenario_with_tuning_runs_the_law_and_its_observers_as_hydro_sim_does(tmp_path):
    """`tuning:` (what hydro design chose per law): the controller and the observers apply it."""
    import yaml

    from hydro_controller.closed_loop import run
    from hydro_plant.scenario import SCENARIO_DIR, resolve

    doc = yaml.safe_load((SCENARIO_DIR / "robust.yaml").read_text())
    # an entry that moves the controller (outer loop, load-pressure integral) and the observer
    doc["tuning"]["nec"] = {"controller_bandwidth": 7.5, "pressure_integral_bandwidth": 2.0,
                            "disturbance_intensity": 1.0e10}
    scenario = tmp_path / "tuned.yaml"
    scenario.write_text(yaml.safe_dump(doc))
    log = tmp_path / "run.npz"
    proc = start_hydro("launch", "--scenario", str(scenario), "--duration", "1.0", "--log", str(log))
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err
    dds, sc = np.load(log), resolve(str(scenario))
    offline, untuned = (run(s, "nec", duration=1.0).log
                        for s in (sc, dataclasses.replace(sc, tuning={})))
    for field in ("angle", "disturbance_hat", "valve_volts"):
        assert np.array_equal(dds[field], offline[field]), field
        assert not np.array_equal(dds[field], untuned[field]), field       # the entry mattered


def test_offshore_over_dds_feeds_exact_linearization_the_imu_heel_bit_for_bit(tmp_path):
    """The sea in the node's plant, and a heeled boat: the heel quaternion's path matters."""
    from hydro_controller.closed_loop import run
    from hydro_plant.scenario import resolve

    log = tmp_path / "offshore.npz"
    proc = start_hydro("launch", "--scenario", "offshore", "--duration", "0.3", "--no-standby",
                       "--controller", "exact_linearization", "--log", str(log))
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err
    dds = np.load(log)
    offline = run(resolve("offshore"), "exact_linearization", duration=0.3).log
    for field in ("angle", "pressure_a", "valve_volts", "disturbance_true", "heel",
                  "heel_measured"):
        assert np.array_equal(dds[field], offline[field]), field
    assert np.degrees(dds["heel"]).min() > 10.0            # the sailing heel, about 14 deg
    assert 0.0 < np.std(dds["heel_measured"] - dds["heel"]) < np.radians(0.2)


@pytest.mark.realtime               # 1 kHz on the wall clock: make test runs it alone, last
def test_realtime_run_at_1khz_completes_and_reports_late_commands(tmp_path):
    temp = tmp_path / "tmp"
    temp.mkdir()
    proc = start_hydro("launch", "--scenario", "nominal", "--duration", "1.0", "--mode", "realtime", "--no-standby",
                       "--json", str(tmp_path / "rt.json"), env={**os.environ, "TMPDIR": str(temp)})
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err
    assert not list(temp.glob("hydro_launch_*"))        # a clean run leaves no node logs behind
    report = json.loads((tmp_path / "rt.json").read_text())
    assert report["mode"] == "realtime"
    assert isinstance(report["late_commands"], int) and report["late_commands"] >= 0
    assert "late commands:" in out
    # late commands or not, the keel stays within its cant limits (timing, not tracking, is load-dependent here)
    from hydro_plant.scenario import resolve

    limit = resolve("nominal").truth.drives[0].cant_limit
    nec = report["controllers"]["nec"]
    assert -limit - 0.01 < nec["min_angle_rad"] and nec["max_angle_rad"] < limit + 0.01


def test_several_laws_run_the_suite_once_each_with_the_offline_figures(tmp_path):
    from hydro_controller.closed_loop import run
    from hydro_plant.scenario import resolve

    # pd and exact_linearization read the heel; the other three keep a state of their own
    laws = ["pd", "exact_linearization", "exact_linearization_integral", "adrc", "arc"]
    proc = start_hydro("launch", "--scenario", "nominal", "--duration", "0.3", "--no-standby",
                       "--controller", *laws, "--json", str(tmp_path / "laws.json"),
                       "--node-logs", str(tmp_path / "logs"))
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    report = json.loads((tmp_path / "laws.json").read_text())
    assert list(report["controllers"]) == laws and list(report["runs"]) == laws
    assert report["scenario"] == "nominal" and report["mode"] == "lockstep"
    for law in laws:
        offline = run(resolve("nominal"), law, duration=0.3).metrics
        got = report["controllers"][law]["max_error_rad"]
        assert got > 0 and abs(got - offline["max_error_rad"]) <= 1e-9, law
        assert all(code == 0 for code in report["runs"][law]["node_exit_codes"].values()), law
        assert (tmp_path / "logs" / law / "nec_controller.log").exists()
    assert out.count("over DDS (lockstep)") == len(laws) and f"all {len(laws)} laws:" in out


def test_every_node_reports_on_diagnostics_and_ctrl_c_leaves_no_process_behind(ros_node):
    from diagnostic_msgs.msg import DiagnosticArray

    seen: dict[str, dict] = {}
    sub = ros_node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: seen.update(
        {s.name: {kv.key: kv.value for kv in s.values} for s in m.status}), 50)
    proc = start_hydro("launch", "--scenario", "nominal", "--duration", "60")
    try:
        spin_until(ros_node, lambda: {"plant", "nec_controller", "nec_observer"} <= set(ros_node.get_node_names()),
                   90.0, "the suite's nodes on the graph")
        expected = {"hydro_plant: plant", "hydro_observer: nec_observer", "hydro_observer: bilinear_observer",
                    "hydro_controller: nec_controller", "hydro_controller: trajectory_node"}
        spin_until(ros_node, lambda: expected <= set(seen), 30.0, f"diagnostics from {expected - set(seen)}")
        assert seen["hydro_observer: nec_observer"]["active"] == "True"
        assert seen["hydro_observer: bilinear_observer"]["state"] == "inactive"      # the shadow standby
        assert {"late_commands", "rejected_commands", "step_rate_hz"} <= set(seen["hydro_plant: plant"])
        ros_node.destroy_subscription(sub)
        children = descendants(proc.pid)
        assert len(children) >= 1          # by default every node in one process
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, err
        deadline = time.monotonic() + 10
        while any(alive(p) for p in children) and time.monotonic() < deadline:
            time.sleep(0.1)  # processes are reaped asynchronously by the kernel
        assert not [p for p in children if alive(p)]
    finally:
        if proc.poll() is None:
            proc.kill()


def test_a_node_killed_mid_run_makes_the_launcher_fail_naming_it(ros_node, tmp_path):
    from rosgraph_msgs.msg import Clock

    from hydro_ros import ros_interface as ri

    steps = []
    sub = ros_node.create_subscription(Clock, ri.CLOCK, lambda m: steps.append(m.clock.nanosec), ri.LOOP_QOS)
    proc = start_hydro("launch", "--scenario", "nominal", "--duration", "60", env={**os.environ, "TMPDIR": str(tmp_path)})
    try:
        spin_until(ros_node, lambda: len(steps) > 50, 120.0, "the loop running")
        controller = [p for p in descendants(proc.pid)
                      if "nec_controller" in Path(f"/proc/{p}/cmdline").read_bytes().decode(errors="replace")]
        assert len(controller) == 1
        os.kill(controller[0], signal.SIGKILL)
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 1, err[-4000:]   # -11: the launcher crashed; faulthandler's trace
        assert "node 'nec_controller'" in err and "exited with code -9" in err
        assert "Traceback" not in err
        # a failed run keeps its node logs and says where
        kept = list(tmp_path.glob("hydro_launch_*"))
        assert len(kept) == 1 and f"(node logs in {kept[0]})" in err
        assert (kept[0] / "nec_controller.log").exists()
    finally:
        ros_node.destroy_subscription(sub)
        if proc.poll() is None:
            proc.kill()
