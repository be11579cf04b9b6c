"""Swapping the observer of a running loop: bumpless, at a step boundary, with failover.

The bound for a swap: replacing observer A's estimate by B's changes the NEC torque by
du = -K1 dq - K2 dw + dn (K1 = M0 wc^2, K2 = 2 M0 wc), and the closed loop from a torque
to the tracking error is a critically damped double pole whose impulse response is
non-negative, so its peak-to-peak gain is its DC gain 1/(M0 wc^2):
    |e_swap - e_noswap| <= sup over the swapped interval of |dq| + (2/wc)|dw| + |dn|/(M0 wc^2),
with dq, dw, dn the difference of the two observers' estimates on the same measurements
(computed here offline, independently of the nodes). A margin of 1.5 covers the two runs'
trajectories drifting apart after the first swap.
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from hydro_testing import descendants, executable, spin_until, start_hydro, swap_bound

pytestmark = pytest.mark.dds      # every test here starts ROS 2 node processes

SWAP_ON, SWAP_OFF, DURATION = 1.5, 3.0, 4.0
OBSERVERS_ALONE = "plant+trajectory+controller"     # --compose: each observer its own process


def finish(proc, timeout=300):
    out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, err
    return out, err


def test_swapping_bilinear_to_nec_and_back_mid_tack_is_bumpless(tmp_path):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    common = ["launch", "--scenario", "nominal", "--observer", "bilinear", "--duration", str(DURATION)]
    swapped = start_hydro(*common, "--swap", f"{SWAP_ON}:nec_observer", f"{SWAP_OFF}:bilinear_observer",
                          "--log", str(tmp_path / "swap.npz"), "--json", str(tmp_path / "swap.json"),
                          "--record", str(tmp_path / "bag"))
    finish(swapped)
    plain = start_hydro(*common, "--log", str(tmp_path / "plain.npz"))
    finish(plain)
    report = json.loads((tmp_path / "swap.json").read_text())
    assert report["observer_swaps"] == 2 and report["observer_failovers"] == 0
    assert report["steps_without_estimate"] == 0                  # no control period without an estimate
    a, b = np.load(tmp_path / "swap.npz"), np.load(tmp_path / "plain.npz")
    assert not np.isnan(a["valve_volts"]).any()
    diff = np.abs((a["angle_ref"] - a["angle"]) - (b["angle_ref"] - b["angle"]))
    bound = swap_bound("nominal", SWAP_ON, SWAP_OFF)
    assert diff.max() <= 1.5 * bound, (diff.max(), bound)        # measured 0.10 mrad against ~0.2-0.3 mrad
    # which observer was active when is in the bag: header.frame_id of the estimates
    typestore = get_typestore(Stores.ROS2_JAZZY)
    sources: dict[int, set[str]] = {}
    with Reader(tmp_path / "bag") as reader:
        for conn, _, raw in reader.messages():
            if conn.topic == "/estimate":
                m = typestore.deserialize_cdr(raw, conn.msgtype)
                k = round((m.header.stamp.sec * 1e9 + m.header.stamp.nanosec) / 1e6)
                sources.setdefault(k, set()).add(m.header.frame_id)
    k_on, k_off = int(SWAP_ON * 1000), int(SWAP_OFF * 1000)
    assert sources[k_on - 100] == {"bilinear_observer"}
    assert "nec_observer" in sources[k_on + 5] and sources[k_on + 100] == {"nec_observer"}
    assert sources[k_off + 100] == {"bilinear_observer"}


def test_sigkill_of_the_active_observer_fails_over_and_the_run_finishes(ros_node, tmp_path):
    from rosgraph_msgs.msg import Clock

    from hydro_ros import ros_interface as ri

    clock = []
    sub = ros_node.create_subscription(Clock, ri.CLOCK, lambda m: clock.append(ri.step_of_stamp(m.clock, 1e-3)),
                                       ri.LOOP_QOS)
    # the observers in their own processes (a process crash takes every node of its process: a
    # composed observer is killed by unloading it, tests/test_faults.py)
    proc = start_hydro("launch", "--scenario", "impact", "--duration", "2.5", "--json", str(tmp_path / "f.json"),
                       "--log", str(tmp_path / "f.npz"), "--compose", OBSERVERS_ALONE)
    try:
        spin_until(ros_node, lambda: clock and clock[-1] > 600, 120.0, "the loop past 0.6 s")
        victims = [p for p in descendants(proc.pid) if executable(p).endswith("/nec_observer")]
        assert len(victims) == 1
        os.kill(victims[0], signal.SIGKILL)
        out, err = finish(proc)
    finally:
        ros_node.destroy_subscription(sub)
        if proc.poll() is None:
            proc.kill()
    report = json.loads((tmp_path / "f.json").read_text())
    # one failover is the rule; a second (and back) can follow a stall of the loaded machine
    assert report["observer_failovers"] >= 1 and report["active_observer_at_end"] == "bilinear_observer"
    assert report["observer_exits"] == {"nec_observer": -9}
    assert report["steps_without_estimate"] == 0          # failover within K periods: here, within the step
    assert "warning: observer 'nec_observer' exited" in out
    log = np.load(tmp_path / "f.npz")
    assert not np.isnan(log["valve_volts"]).any() and len(log["angle"]) == 2500
    assert report["controllers"]["nec"]["max_error_rad"] < 5e-3


def test_without_a_standby_the_controller_holds_the_keel_and_says_so(ros_node, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    from hydro_ros import ros_interface as ri

    clock, diag = [], {}
    subs = [ros_node.create_subscription(Clock, ri.CLOCK, lambda m: clock.append(ri.step_of_stamp(m.clock, 1e-3)),
                                         ri.LOOP_QOS),
            ros_node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diag.update(
                {s.name: (s.level, s.message) for s in m.status}), 50)]
    proc = start_hydro("launch", "--scenario", "nominal", "--duration", "2.0", "--no-standby",
                       "--log", str(tmp_path / "s.npz"), "--compose", OBSERVERS_ALONE)
    try:
        spin_until(ros_node, lambda: clock and clock[-1] > 300, 120.0, "the loop past 0.3 s")
        victim = [p for p in descendants(proc.pid) if executable(p).endswith("/nec_observer")]
        os.kill(victim[0], signal.SIGKILL)
        spin_until(ros_node, lambda: "SAFE STATE" in diag.get("hydro_controller: nec_controller", (0, ""))[1],
                   60.0, "the controller reporting its safe state")
        assert ord(diag["hydro_controller: nec_controller"][0]) == 2      # DiagnosticStatus.ERROR
        finish(proc)
    finally:
        for s in subs:
            ros_node.destroy_subscription(s)
        if proc.poll() is None:
            proc.kill()
    log = np.load(tmp_path / "s.npz")
    volts = log["valve_volts"]
    assert not np.isnan(volts).any()
    assert np.all(volts[-500:] == 0.0)                      # valve at null: hold
    q = log["angle"]
    assert abs(q[-1] - q[-500]) < 1e-3                      # the keel holds (leakage drift only)


# Flaky since 2026-12-15 (1 of 3 runs then ended on nec_observer after the swap). Fixed
# 2026-12-20: the lockstep failover counts 0.5 s from the observer's silence as well as from the
# step's wait (a late shadow swapped in answers its backlog first), and a lag of more than 1000
# steps on one topic no longer kills it (KeyError in StampSync). Still 2 of 40 runs then failed
# over at the swap step, 0.6 s after the late observer's activation: it republishes its last
# estimate (an older step) on activation, which armed the 0.5 s failover at once, and a loaded
# 2-core machine stalled it for longer. Since 2026-12-22 a lockstep swap waits for its target to
# catch up (silent up to supervision.CATCH_UP_WALL = 2 s until it has answered the swap step;
# hydro_controller/test/test_supervision.py), and one that does not is failed over with how far behind it was.
def test_an_observer_started_while_the_loop_runs_joins_and_is_swapped_in(ros_node, tmp_path):
    from rosgraph_msgs.msg import Clock

    from hydro_ros import ros_interface as ri

    clock = []
    sub = ros_node.create_subscription(Clock, ri.CLOCK, lambda m: clock.append(ri.step_of_stamp(m.clock, 1e-3)),
                                       ri.LOOP_QOS)
    proc = start_hydro("launch", "--scenario", "nominal", "--duration", "13.0", "--no-standby",
                       "--json", str(tmp_path / "j.json"))
    late = None
    late_log = open(tmp_path / "nec_fast.log", "w")
    try:
        spin_until(ros_node, lambda: clock and clock[-1] > 200, 120.0, "the loop running")
        late = subprocess.Popen([sys.executable, "-c", "import sys; from hydro_observer.observer_node import "
                                 "main_nec; sys.exit(main_nec())", "--ros-args", "-r", "__node:=nec_fast",
                                 "-p", "autostart:=inactive", "-p", "design:=bandwidth",
                                 "-p", "observer_bandwidth:=40.0"], stdout=late_log, stderr=subprocess.STDOUT)
        spin_until(ros_node, lambda: "nec_fast" in ros_node.get_node_names(), 60.0, "the late observer")
        # 6 s of sim time (about 12 s of wall time) ahead of the loop: the swap command's own
        # start (imports, discovery) takes seconds on a loaded machine, while the loop runs on
        at = float(math.ceil(clock[-1] / 1000.0) + 6)
        assert at <= 12.0, f"the loop ran ahead to {clock[-1]} steps while the late observer started"
        swap = subprocess.run([sys.executable, "-m", "hydro_bringup.cli", "swap-observer", "nec_fast", "--at", str(at)],
                              capture_output=True, text=True, timeout=60)
        assert swap.returncode == 0, swap.stderr
        assert f"active observer -> nec_fast at t = {at:g} s" in swap.stdout
        bad = subprocess.run([sys.executable, "-m", "hydro_bringup.cli", "swap-observer", "no_such_observer"],
                             capture_output=True, text=True, timeout=60)
        assert bad.returncode == 2 and "no observer node 'no_such_observer'" in bad.stderr
        finish(proc)
    finally:
        ros_node.destroy_subscription(sub)
        for p in (proc, late):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
                p.communicate(timeout=30)
        late_log.close()
    report = json.loads((tmp_path / "j.json").read_text())
    assert report["observer_swaps"] == 1 and "nec_observer -> nec_fast" in report["last_swap"]
    assert f"step {int(round(at * 1000))} " in report["last_swap"]      # at the step boundary asked for
    # (when not: the failover that undid the swap, and what the late observer said)
    assert report["steps_without_estimate"] == 0 and report["active_observer_at_end"] == "nec_fast", (
        report.get("observer_failovers"), report.get("last_failover"),
        (tmp_path / "nec_fast.log").read_text()[-2000:])
