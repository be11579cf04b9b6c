"""Stray publishers and a second suite on the domain: the valve holds, the launcher says so.

An `intruder` node publishing 10 V on valve_command during a realtime run, a plant left
on the domain before a launch and one started during a run, and two launches started
together on one domain.
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from hydro_testing import spin_until, start_hydro

pytestmark = pytest.mark.dds      # every test here starts ROS 2 node processes

INTRUDE_AT, INTRUDE_FOR, INTRUDER_RATE = 3.0, 2.0, 100.0     # s of sim time, s of wall time, Hz


@pytest.mark.realtime               # 1 kHz on the wall clock: make test runs it alone, last
def test_an_intruder_commanding_10_V_never_moves_the_spool_and_the_run_resumes(ros_node, tmp_path):
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from hydro_ros import ros_interface as ri
    from hydro_plant.scenario import resolve

    sc = resolve("nominal")
    spool: dict[int, float] = {}
    plant_status: list[tuple[float, bytes, str, dict]] = []       # (wall, level, message, values)
    subs = [ros_node.create_subscription(
                Vector3Stamped, "/valve_flow",
                lambda m: spool.__setitem__(ri.step_of_stamp(m.header.stamp, 1e-3), m.vector.z),
                ri.REALTIME_QOS),
            ros_node.create_subscription(
                ri.DiagnosticArray, "/diagnostics",
                lambda m: plant_status.extend(
                    (time.monotonic(), s.level, s.message, {kv.key: kv.value for kv in s.values})
                    for s in m.status if s.name == "hydro_plant: plant"), 50)]
    proc = start_hydro("launch", "--scenario", "nominal", "--mode", "realtime", "--duration", "10",
                       "--no-standby", "--json", str(tmp_path / "run.json"),
                       "--log", str(tmp_path / "run.npz"))
    intruder = rclpy.create_node("intruder")
    try:
        spin_until(ros_node, lambda: max(spool, default=-1) >= INTRUDE_AT * 1000, 240.0,
                   f"the realtime loop at {INTRUDE_AT:g} s")
        pub = intruder.create_publisher(JointState, "/valve_command", ri.LOOP_QOS)
        executor = SingleThreadedExecutor()
        executor.add_node(ros_node)
        executor.add_node(intruder)
        first = max(spool)
        start, sent = time.monotonic(), 0
        while time.monotonic() - start < INTRUDE_FOR:
            # (while, not if: a loaded test process catches up, so 100 Hz is what is sent)
            while sent < (time.monotonic() - start) * INTRUDER_RATE:
                # the current step's stamp: the plant cannot tell it from its controller's
                pub.publish(ri.joints_message(ri.stamp_of_step(max(spool), 1e-3), ["keel_cant_valve"],
                                              [float("nan")], [float("nan")], [10.0]))
                sent += 1
            executor.spin_once(timeout_sec=0.001)
        gids = [bytes(i.endpoint_gid).hex() for i in ros_node.get_publishers_info_by_topic("/valve_command")
                if i.node_name == "intruder"]
        last = max(spool)
        intruder.destroy_publisher(pub)
        left = time.monotonic()
        executor.remove_node(intruder)
        executor.remove_node(ros_node)
        spin_until(ros_node, lambda: proc.poll() is not None, 240.0, "the end of the run")
        out, err = proc.communicate(timeout=60)
    finally:
        intruder.destroy_node()
        for s in subs:
            ros_node.destroy_subscription(s)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.communicate(timeout=60)
    assert sent >= 0.9 * INTRUDE_FOR * INTRUDER_RATE and len(gids) == 1
    # the run finished, said it met the intruder and exited non-zero: its figures are not the scenario's
    assert proc.returncode == 1, err
    assert "the run met foreign node(s)" in err and "/intruder on /valve_command" in err
    report = json.loads((tmp_path / "run.json").read_text())
    assert report["foreign_command_publishers"] == [
        {"node": "intruder", "namespace": "/", "gid": gids[0], "topic": "/valve_command"}]
    # every plant step while the intruder was there ran at null: at least the steps seen meanwhile
    assert report["guarded_steps"] >= 0.9 * (last - first), (report["guarded_steps"], last - first)
    # the spool never follows the 10 V (that would be +1): it only falls from where it was to null
    window = [spool[k] for k in range(first, last + 1) if k in spool]
    assert len(window) > 0.5 * (last - first)
    # (measured: from -0.43 mid-tack to null in ~25 ms, overshooting by 0.02, as the valve's own
    # second-order response to a step to null does)
    assert max(window) < 0.05, max(window)
    # at null within 0.5 s of the intruder's first message (its discovery included), then held
    null = next(k for k in range(first, last + 1) if abs(spool.get(k, 1.0)) < 0.005)
    assert null - first < 500, null - first
    settled = [abs(spool[k]) for k in range(null + 30, last + 1) if k in spool]
    assert max(settled) < 0.03, max(settled)
    # the keel holds (valve at null; a 10 V valve would move it at full speed). Slammed to null
    # mid-tack it rings on the oil's stiffness: 2026-12-22, 1.3 deg peak to peak in the 0.5 s a
    # loaded realtime loop got through while the intruder was there, against 7.5-11.4 deg for
    # the open valve over that time; so a quarter of it, not the tenth that held with longer holds
    log = np.load(tmp_path / "run.npz")
    held = log["angle"][null + 50:last + 1]
    drift = np.nanmax(held) - np.nanmin(held)
    # against the way the open valve moves it: the fastest the keel went in this run (catching up
    # after the intruder, at full spool) over the same time
    full_open = np.nanmax(np.abs(log["speed"])) * (last - null - 50) * sc.control_period
    assert drift < 0.25 * full_open, (np.degrees(drift), np.degrees(full_open))
    # it resumes: the keel moves again after the intruder left and the run ends inside the limits
    drive = sc.truth.drives[0]
    assert np.nanmax(np.abs(log["angle"])) <= drive.cant_limit
    # catching up at full spool, late commands in realtime can brake the keel hard: the relief
    # valves crack (measured up to 285 bar) and hold each chamber below cracking + override
    peak = max(np.nanmax(log["pressure_a"]), np.nanmax(log["pressure_b"]))
    assert peak <= drive.relief_pressure + drive.relief_override, peak
    after = log["angle"][last + 1000:]
    assert np.nanmax(after) - np.nanmin(after) > np.radians(1.0)
    # /diagnostics named the intruder and its gid (ERROR) while it was there, and cleared after
    errors = [m for _, level, m, _ in plant_status if level == ri.ERROR and "FOREIGN PUBLISHER" in m]
    assert errors and "/intruder" in errors[0] and gids[0] in errors[0]
    cleared = [v for wall, _, _, v in plant_status if wall > left + 1.0]
    assert cleared and cleared[-1]["foreign_command_publishers"] == "none"


# a plant_node process with its modules imported, that joins the graph on a line on its stdin:
# a run can then meet it at once, not after the seconds an import of rclpy and numpy takes
PRELOADED_PLANT = ("import sys\nfrom hydro_plant import plant_node\nsys.stdin.readline()\n"
                   "sys.exit(plant_node.main(sys.argv))")


def preload_plant(*params: str) -> subprocess.Popen:
    """A held plant_node, imported but not on the graph yet (`start_plant` lets it join)."""
    args = [sys.executable, "-c", PRELOADED_PLANT, "--ros-args", "-p", "hold:=true"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def start_plant(ros_node, *params: str, proc: subprocess.Popen | None = None) -> subprocess.Popen:
    """Let a held plant_node join the graph; return once it publishes (step 0 on /clock)."""
    from rosgraph_msgs.msg import Clock

    proc = preload_plant(*params) if proc is None else proc
    proc.stdin.write("go\n")
    proc.stdin.flush()
    got = []
    sub = ros_node.create_subscription(Clock, "/clock", got.append, 10)
    try:
        spin_until(ros_node, lambda: got, 60.0, "the stray plant's /clock")
    finally:
        ros_node.destroy_subscription(sub)
    return proc


def stop(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=30)


def test_a_plant_left_on_the_domain_makes_launch_refuse_naming_it_and_another_domain_runs(ros_node, tmp_path):
    import os

    from hydro_controller.closed_loop import run
    from hydro_plant.scenario import resolve

    stray = start_plant(ros_node)
    try:
        refused = start_hydro("launch", "--scenario", "nominal", "--duration", "0.2", "--busy-wait", "1",
                              "--discovery-wait", "4")
        out, err = refused.communicate(timeout=120)
        assert refused.returncode == 2, err
        lines = [line for line in err.splitlines() if "error" in line]
        assert len(lines) == 1 and f"suite nodes already run on ROS domain {os.environ['ROS_DOMAIN_ID']}: /plant" \
            in lines[0] and "--domain-id N" in lines[0]
        # on another domain the same launch runs, and equals hydro sim bit for bit
        other = (int(os.environ["ROS_DOMAIN_ID"]) + 1) % 233
        proc = start_hydro("launch", "--scenario", "nominal", "--duration", "0.2", "--domain-id", str(other),
                           "--log", str(tmp_path / "other.npz"))
        out, err = proc.communicate(timeout=240)
        assert proc.returncode == 0, err
        assert f"ROS domain {other}, DDS discovery LOCALHOST" in err
        offline = run(resolve("nominal"), "nec", duration=0.2).log
        assert np.array_equal(np.load(tmp_path / "other.npz")["angle"], offline["angle"])
    finally:
        stop(stray)


def test_a_plant_started_during_a_run_makes_it_hold_and_fail_naming_it(ros_node, tmp_path):
    from hydro_controller.closed_loop import run
    from hydro_plant.scenario import resolve

    duration = 12.0                                                  # s of sim time

    # the stray is imported first and the run is long (lockstep, about 1 s of wall per s here):
    # it joins 1-3 s into the run and the launcher's watch (every 0.2 s) has seconds to see it
    stray = preload_plant()
    proc = start_hydro("launch", "--scenario", "nominal", "--duration", str(duration), "--no-standby",
                       "--log", str(tmp_path / "run.npz"), "--json", str(tmp_path / "run.json"))
    try:
        spin_until(ros_node, lambda: "nec_controller" in ros_node.get_node_names(), 120.0, "the suite")
        start_plant(ros_node, proc=stray)          # a second /plant: its measurements, 1 per 0.5 s
        out, err = proc.communicate(timeout=300)
    finally:
        stop(stray)
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 1, err
    assert "a second node /plant" in err
    report = json.loads((tmp_path / "run.json").read_text())
    assert any("/plant on /joint_states" in f or "a second node /plant" in f for f in report["foreign_publishers"])
    # the controller saw two plants on joint_states and held the valve at null: not the offline run
    log = np.load(tmp_path / "run.npz")
    offline = run(resolve("nominal"), "nec", duration=duration).log
    held = np.isclose(log["valve_volts"][:, 0], 0.0)
    assert held.sum() > 100 and not np.array_equal(log["angle"], offline["angle"])


def test_two_launches_started_together_on_one_domain_never_both_report_figures(tmp_path):
    from hydro_controller.closed_loop import run
    from hydro_plant.scenario import resolve

    procs = {name: start_hydro("launch", "--scenario", name, "--duration", "2", "--busy-wait", "3",
                               "--discovery-wait", "4",
                               "--log", str(tmp_path / f"{name}.npz"))
             for name in ("nominal", "impact")}
    results = {name: (p.communicate(timeout=300), p.returncode) for name, p in procs.items()}
    assert any(code != 0 for _, code in results.values()), results
    for name, ((out, err), code) in results.items():
        if code == 0:       # it ran alone after all (the other refused): then it is the scenario's run
            offline = run(resolve(name), "nec", duration=2.0).log
            assert np.array_equal(np.load(tmp_path / f"{name}.npz")["angle"], offline["angle"]), name
        else:
            lines = [line for line in err.splitlines() if "hydro launch: error" in line]
            assert lines and ("already run on ROS domain" in lines[0] or "met foreign node" in lines[0]), err
            assert "/hydro_launch_monitor" in lines[0] or "/plant" in lines[0] or "/nec_controller" in lines[0]
