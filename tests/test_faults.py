"""Safe behaviour under bad input and faults, node by node and for the whole loop.

Node tests drive one node over DDS from this test process and check what it answers
against the same library calls offline. The fault-injection run puts a burst of NaN
commands, a 200 ms command drop-out and a SIGKILL of the active observer into one
lockstep run and checks the keel, the pressures and the bag.
"""
from __future__ import annotations

import json
import math
import signal
import subprocess
import sys

import numpy as np
import pytest

from hydro_testing import messages, spin_until

pytestmark = pytest.mark.dds      # every test here starts ROS 2 node processes

# the probe (conftest's ros_node) plays the plant and the trajectory node for a node under test
TRUSTED = "trusted_publishers:=/hydro_test_probe"


def start_node(module: str, ns: str, *params: str) -> subprocess.Popen:
    args = [sys.executable, "-m", module, "--ros-args", "-r", f"__ns:={ns}"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def stop_node(proc: subprocess.Popen) -> str:
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    return out


class Probe:
    """Publishers of the plant's measurements and the reference, subscribers of what a node answers."""

    def __init__(self, node, ns: str) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import Imu, JointState
        from trajectory_msgs.msg import JointTrajectory

        from hydro_ros import ros_interface as ri

        self.node, self.ri = node, ri
        q = ri.LOOP_QOS
        self.pubs = {t: node.create_publisher(k, f"{ns}/{t}", q) for t, k in (
            (ri.JOINT_STATES, JointState), (ri.REFERENCE, JointTrajectory), (ri.VALVE_COMMAND, JointState),
            (ri.HEEL, Imu))}
        self.got: dict[str, dict[int, object]] = {ri.ESTIMATE: {}, ri.VALVE_COMMAND: {}}
        self.diagnostics: list[dict] = []
        self.subs = [node.create_subscription(JointState, f"{ns}/{t}", lambda m, t=t: self._on(t, m), q)
                     for t in self.got]
        self.subs.append(node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10))

    def _on(self, topic, msg) -> None:
        self.got[topic].setdefault(self.ri.step_of_stamp(msg.header.stamp, 1e-3), msg)

    def _on_diag(self, msg) -> None:
        self.diagnostics += [{kv.key: kv.value for kv in s.values} | {"_message": s.message} for s in msg.status]

    def wait_matched(self, topics) -> None:
        spin_until(self.node, lambda: all(self.pubs[t].get_subscription_count() > 0 for t in topics), 60.0,
                   f"the node under test subscribing to {', '.join(topics)}")

    @staticmethod
    def as_received(scenario, m):
        """The reading the node under test takes from the joint_states (and the level heel) of a
        plant Measurement."""
        return scenario.nominal.readings([m.angle], [m.speed], [m.motor_torque], 0.0)[0]

    def measure(self, k: int, m) -> None:
        """joint_states of step k from a plant Measurement, and the heel of step k (level)."""
        ri = self.ri
        self.pubs[ri.HEEL].publish(ri.heel_imu(ri.stamp_of_step(k, 1e-3), 0.0))
        self.pubs[ri.JOINT_STATES].publish(ri.joint_state(ri.stamp_of_step(k, 1e-3), m.angle, m.speed,
                                                          m.motor_torque))

    def reference(self, k: int, r) -> None:
        self.pubs[self.ri.REFERENCE].publish(messages.reference(self.ri.stamp_of_step(k, 1e-3), *r))

    def command(self, k: int, volts: float) -> None:
        self.pubs[self.ri.VALVE_COMMAND].publish(messages.command(self.ri.stamp_of_step(k, 1e-3), volts))

    def close(self) -> None:
        for s in self.subs:
            self.node.destroy_subscription(s)
        for p in self.pubs.values():
            self.node.destroy_publisher(p)


def answered(node, send, predicate, what: str, timeout: float = 20.0) -> None:
    """send(), and again every 0.25 s (as the plant resends) until predicate(): the first
    messages after matching can be lost while the node's side of discovery completes."""
    import time

    last = [0.0]

    def check():
        if predicate():
            return True
        if time.monotonic() - last[0] > 0.25:
            last[0] = time.monotonic()
            send()
        return False

    spin_until(node, check, timeout, what)


def with_nan(m, field: str):
    from dataclasses import replace

    return replace(m, **{field: float("nan")})


def test_observer_coasts_over_a_nan_measurement_and_goes_on_publishing(ros_node):
    from hydro_observer.factory import make_observers, observe
    from hydro_plant.plant import HydrostaticPlant
    from hydro_plant.scenario import resolve
    from hydro_ros import ros_interface as ri

    sc = resolve("nominal")
    ns = "/fault_obs"
    proc = start_node("hydro_observer.observer_node", ns, "scenario:=nominal")
    probe = Probe(ros_node, ns)
    try:
        probe.wait_matched([ri.JOINT_STATES, ri.VALVE_COMMAND, ri.HEEL])
        plant, offline = HydrostaticPlant.for_scenario(sc), make_observers("nec", sc)[0]
        expected = {}
        for k in range(6):
            m = plant.measure()[0]
            if k in (2, 3):                                   # a burst of two broken samples
                m = with_nan(m, "angle" if k == 2 else "motor_torque")
            expected[k] = observe(offline, probe.as_received(sc, m), 1.0)
            answered(ros_node, lambda: probe.measure(k, m), lambda: k in probe.got[ri.ESTIMATE],
                     f"the estimate of step {k}")
            probe.command(k, 1.0)
            plant.step(1.0)
        for k, e in expected.items():
            got = probe.got[ri.ESTIMATE][k]
            assert all(map(math.isfinite, (got.position[0], got.velocity[0], got.effort[0]))), k
            assert (got.position[0], got.velocity[0], got.effort[0]) == (e.angle, e.speed, e.disturbance), k
        spin_until(ros_node, lambda: any(d.get("rejected_measurements") == "2" for d in probe.diagnostics), 10.0,
                   "diagnostics counting two rejected measurements")
    finally:
        probe.close()
        out = stop_node(proc)
    assert out.count("rejected measurements:") == 1 and "burst of 2 rejected measurements ended" in out


def test_controller_answers_non_finite_inputs_with_the_valve_at_null(ros_node):
    from hydro_controller.laws import ControlLaw
    from hydro_ros import ros_interface as ri
    from hydro_plant.plant import HydrostaticPlant
    from hydro_plant.scenario import resolve

    sc = resolve("nominal")
    ns = "/fault_ctl"
    proc = start_node("hydro_controller.controller_node", ns, "scenario:=nominal", "law:=pd", TRUSTED)
    probe = Probe(ros_node, ns)
    try:
        probe.wait_matched([ri.JOINT_STATES, ri.REFERENCE, ri.HEEL])
        plant, law = HydrostaticPlant.for_scenario(sc), ControlLaw("pd", sc)
        ref = (0.6, 0.0, 0.0)
        bad = {1: ("measurement", "speed"), 2: ("reference", None), 3: ("measurement", "angle")}
        expected = {}
        for k in range(5):
            m = plant.measure()[0]
            r = ref
            if k in bad and bad[k][0] == "measurement":
                m = with_nan(m, bad[k][1])
            if k in bad and bad[k][0] == "reference":
                r = (float("inf"), 0.0, 0.0)
            reading = probe.as_received(sc, m)
            expected[k] = 0.0 if k in bad else law.commands([reading], None, np.array([r]))[0].volts
            answered(ros_node, lambda: (probe.reference(k, r), probe.measure(k, m)),
                     lambda: k in probe.got[ri.VALVE_COMMAND], f"the command of step {k}")
            plant.step(messages.command_volts(probe.got[ri.VALVE_COMMAND][k]))
        got = {k: messages.command_volts(msg) for k, msg in probe.got[ri.VALVE_COMMAND].items()}
        assert got == expected
        assert expected[0] != 0.0 and expected[4] != 0.0             # the good steps really command
        spin_until(ros_node, lambda: any(d.get("rejected_inputs") == "3" for d in probe.diagnostics), 10.0,
                   "diagnostics counting three rejected steps")
    finally:
        probe.close()
        stop_node(proc)


@pytest.mark.realtime               # 1 kHz on the wall clock: make test runs it alone, last
def test_realtime_controller_goes_to_a_safe_state_when_measurements_go_stale(ros_node):
    from hydro_ros import ros_interface as ri
    from hydro_plant.plant import HydrostaticPlant
    from hydro_plant.scenario import resolve

    sc = resolve("nominal")
    ns = "/fault_stale"
    proc = start_node("hydro_controller.controller_node", ns, "scenario:=nominal", "law:=pd", "mode:=realtime", TRUSTED,
                      "measurement_timeout:=0.05")
    probe = Probe(ros_node, ns)
    try:
        probe.wait_matched([ri.JOINT_STATES, ri.REFERENCE])
        plant = HydrostaticPlant.for_scenario(sc)
        for k in range(5):
            m = plant.measure()[0]
            answered(ros_node, lambda: (probe.reference(k, (0.6, 0.0, 0.0)), probe.measure(k, m)),
                     lambda: k in probe.got[ri.VALVE_COMMAND], f"the command of step {k}")
            plant.step(0.0)
        assert messages.command_volts(probe.got[ri.VALVE_COMMAND][4]) != 0.0
        # the measurements stop: null commands for later steps, and the safe state on /diagnostics
        spin_until(ros_node, lambda: len([k for k in probe.got[ri.VALVE_COMMAND] if k > 4]) >= 3, 20.0,
                   "commands after the measurements stopped")
        later = {k: messages.command_volts(m) for k, m in probe.got[ri.VALVE_COMMAND].items() if k > 4}
        assert set(later.values()) == {0.0}
        spin_until(ros_node, lambda: any(d.get("measurements_stale") == "True" and d.get("safe_state") == "True"
                                         for d in probe.diagnostics), 10.0, "the safe state on /diagnostics")
        assert any("SAFE STATE: measurements stale" in d["_message"] for d in probe.diagnostics)
        # measurements come back: the controller leaves the safe state and commands again
        n = len(probe.diagnostics)
        probe.reference(5000, (0.6, 0.0, 0.0))
        probe.measure(5000, plant.measure()[0])
        spin_until(ros_node, lambda: 5000 in probe.got[ri.VALVE_COMMAND], 20.0, "a command after recovery")
        assert messages.command_volts(probe.got[ri.VALVE_COMMAND][5000]) != 0.0
        step = [5000]

        def fresh_measurements_and_recovered():         # keep them coming until diagnostics say so
            step[0] += 1
            probe.reference(step[0], (0.6, 0.0, 0.0))
            probe.measure(step[0], plant.measure()[0])
            return any(d.get("measurements_stale") == "False" for d in probe.diagnostics[n:])

        spin_until(ros_node, fresh_measurements_and_recovered, 10.0, "diagnostics after recovery")
    finally:
        probe.close()
        out = stop_node(proc)
    assert "safe state, valve to null" in out and "leaving the safe state" in out


NAN_AT, NAN_FOR, DROP_AT, DROP_FOR, KILL_AT, RUN_FOR = 1.0, 0.05, 1.5, 0.2, 2.0, 3.0


def test_fault_injection_run_keeps_the_keel_safe_and_the_bag_whole(tmp_path):
    """One lockstep run with a NaN burst, a 200 ms command drop-out and a SIGKILL of the active
    observer: the run completes, the keel stays within the cant limits and the pressures within
    the relief setting, the valve is at null through the drop-out, and the bag holds every step
    of every topic before, during and after (the injected command topic all but the dropped)."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    from hydro_plant.scenario import resolve

    bag = tmp_path / "bag"
    res = subprocess.run([sys.executable, "-m", "hydro_bringup.cli", "launch", "--scenario", "nominal",
                          "--duration", str(RUN_FOR), "--inject", f"nan:{NAN_AT}:{NAN_FOR}",
                          f"dropout:{DROP_AT}:{DROP_FOR}", f"kill:{KILL_AT}:nec_observer",
                          "--record", str(bag), "--json", str(tmp_path / "run.json")],
                         capture_output=True, text=True, timeout=400)
    assert res.returncode == 0, res.stderr
    report = json.loads((tmp_path / "run.json").read_text())
    truth = resolve("nominal").truth.drives[0]
    nan_steps = set(range(round(NAN_AT * 1e3), round((NAN_AT + NAN_FOR) * 1e3)))
    drop_steps = set(range(round(DROP_AT * 1e3), round((DROP_AT + DROP_FOR) * 1e3)))
    # every NaN rejected (resends of one count again); the drop-out: 50 ms on the last valid
    # command (command_timeout), then the valve at null for the remaining 150 ms
    assert report["rejected_commands"] >= len(nan_steps)
    assert report["command_timeouts"] >= len(drop_steps) - 50
    assert report["observer_failovers"] >= 1 and report["steps_without_estimate"] == 0
    assert report["observer_exits"] == {"nec_observer": -9}

    typestore = get_typestore(Stores.ROS2_JAZZY)
    steps: dict[str, set[int]] = {}
    injected, spool, pressure, angle, source = {}, {}, [], [], {}
    with Reader(bag) as reader:
        for conn, _, raw in reader.messages():
            msg = typestore.deserialize_cdr(raw, conn.msgtype)
            stamp = msg.clock if conn.topic == "/clock" else getattr(getattr(msg, "header", None), "stamp", None)
            if stamp is None or conn.topic == "/diagnostics":
                continue
            k = round((stamp.sec * 1e9 + stamp.nanosec) / 1e6)
            steps.setdefault(conn.topic, set()).add(k)
            if conn.topic == "/valve_command_injected":
                injected[k] = msg.effort[0]
            elif conn.topic == "/valve_flow":
                spool[k] = msg.vector.z
            elif conn.topic == "/valve_command":
                source[k] = msg.header.frame_id          # the observer whose estimate it used
            elif conn.topic == "/truth":
                angle.append(msg.position[0])
                pressure += [msg.position[1], msg.position[2]]
    final = round(RUN_FOR * 1e3)
    every = set(range(final + 1))
    for topic in ("/joint_states", "/pressure_a", "/pressure_b", "/valve_flow", "/heel", "/truth", "/clock",
                  "/reference", "/valve_command"):
        assert steps[topic] == every, (topic, sorted(every - steps[topic])[:10])
    # /estimate: every step, but for what the killed observer had published and the recorder not
    # yet taken when it died (its writer's unacknowledged tail is lost with it: measured up to
    # 250 steps when the recorder lagged on a loaded machine); every step of the standby is there
    lost = sorted(every - steps["/estimate"])
    killed = sorted(k for k, name in source.items() if name == "nec_observer")
    assert all(source[k] == "nec_observer" for k in lost), [(k, source[k]) for k in lost][:10]
    assert not lost or lost == list(range(lost[0], killed[-1] + 1)), (lost[:5], killed[-5:])
    assert {k for k, name in source.items() if name == "bilinear_observer"} <= steps["/estimate"]
    assert steps["/valve_command_injected"] == every - drop_steps
    assert {k for k, v in injected.items() if math.isnan(v)} == nan_steps
    # the keel and the hydraulics stayed inside their limits
    assert np.abs(angle).max() < truth.cant_limit
    assert max(pressure) <= truth.relief_pressure
    # through the drop-out's last 100 ms the spool is at null (30 Hz spool: settled within 50 ms)
    assert max(abs(spool[k]) for k in range(round((DROP_AT + 0.1) * 1e3), round((DROP_AT + DROP_FOR) * 1e3))) < 0.01
    assert max(abs(spool[k]) for k in range(round(DROP_AT * 1e3) - 100, round(DROP_AT * 1e3))) > 0.01
