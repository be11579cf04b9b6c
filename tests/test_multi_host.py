"""Across hosts: the plant in one network namespace, the other nodes in another, over a veth.

Two network namespaces joined by a veth pair on a private /30 of their own stand for the
keel's valve driver and the controller's computer: the launcher and every node but the
plant run in one (`ip netns exec`), the plant in the other (`hydro launch --netns
plant=NS`), DDS discovery over that subnet (SUBNET and static peers), the plant's Fast DDS
forced to UDPv4 by the launcher (its shared-memory transport would otherwise join the
namespaces through /dev/shm; the controller's side keeps it among its own processes, as
one host does).
Then the link is set down for 300 ms mid-tack, in lockstep and in realtime. Skipped, with
the reason, where network namespaces cannot be made (not root, no iproute2).
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.dds, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[1]
ADDRESS_A, ADDRESS_B, PREFIX = "10.231.0.1", "10.231.0.2", 30      # the plant's, the controller's
BREAK_S = 0.3
PERIOD = 1e-3                     # nominal's control period [s]


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


def netns_unavailable() -> str | None:
    """Return why network namespaces cannot be made here, None if they can."""
    if shutil.which("ip") is None:
        return "needs iproute2's ip for network namespaces"
    if os.geteuid() != 0:
        return "needs root to make network namespaces (ip netns add)"
    probe = f"hyprobe{os.getpid()}"
    made = ip("netns", "add", probe, check=False)
    if made.returncode != 0:
        return f"cannot make a network namespace: {made.stderr.strip()}"
    ip("netns", "del", probe, check=False)
    return None


@dataclass
class Hosts:
    plant_ns: str
    control_ns: str
    veth_plant: str
    veth_control: str

    @property
    def env(self) -> dict:
        return {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
                "ROS_STATIC_PEERS": f"{ADDRESS_A};{ADDRESS_B}",
                "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}

    def link(self, up: bool) -> None:
        ip("-n", self.plant_ns, "link", "set", self.veth_plant, "up" if up else "down")
        if up:
            self._multicast_routes(check=False)

    def _multicast_routes(self, check: bool = True) -> None:
        for ns, dev in ((self.plant_ns, self.veth_plant), (self.control_ns, self.veth_control)):
            ip("-n", ns, "route", "replace", "224.0.0.0/4", "dev", dev, check=check)

    def tx_bytes(self) -> int:
        """Return the bytes the plant's side has sent over the veth."""
        stats = json.loads(ip("-n", self.plant_ns, "-s", "-j", "link", "show", self.veth_plant).stdout)
        return int(stats[0]["stats64"]["tx"]["bytes"])

    def in_control_ns(self, *argv: str) -> list[str]:
        return ["ip", "netns", "exec", self.control_ns, *argv]


@pytest.fixture
def hosts():
    reason = netns_unavailable()
    if reason:
        pytest.skip(reason)
    pid = os.getpid()
    h = Hosts(f"hydro_keel_{pid}", f"hydro_ctl_{pid}", f"hk{pid}"[:15], f"hc{pid}"[:15])
    try:
        for ns in (h.plant_ns, h.control_ns):
            ip("netns", "add", ns)
            ip("-n", ns, "link", "set", "lo", "up")
        ip("link", "add", h.veth_plant, "type", "veth", "peer", "name", h.veth_control)
        for ns, dev, address in ((h.plant_ns, h.veth_plant, ADDRESS_A), (h.control_ns, h.veth_control, ADDRESS_B)):
            ip("link", "set", dev, "netns", ns)
            ip("-n", ns, "addr", "add", f"{address}/{PREFIX}", "dev", dev)
            ip("-n", ns, "link", "set", dev, "up")
        h._multicast_routes()
        yield h
    finally:
        for ns in (h.plant_ns, h.control_ns):        # deleting a namespace deletes its veth end
            ip("netns", "del", ns, check=False)
        ip("link", "del", h.veth_plant, check=False)


def launch(h: Hosts, *args: str) -> subprocess.Popen:
    """`hydro launch` in the controller's namespace with the plant in the keel's (alone)."""
    return subprocess.Popen(h.in_control_ns(sys.executable, "-m", "hydro_bringup.cli", "launch",
                                            "--netns", f"plant={h.plant_ns}",
                                            "--compose", "trajectory+observers+controller",
                                            "--discovery", "SUBNET", *args),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=h.env, cwd=REPO)


class Watch:
    """hydro_testing.watch in the controller's namespace: truth steps and diagnostics, as they come."""

    def __init__(self, h: Hosts) -> None:
        self.proc = subprocess.Popen(h.in_control_ns(sys.executable, "-m", "hydro_testing.watch"),
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                                     env=h.env, cwd=REPO)
        self.lines: list[dict] = []
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            try:
                self.lines.append(json.loads(line))
            except json.JSONDecodeError:   # Fast DDS logs its errors on stdout (a SHM port's lock)
                continue

    def wait_ready(self, timeout: float = 120.0) -> None:
        """Wait until the watcher subscribes (its start-up must not race the launch's)."""
        deadline = time.monotonic() + timeout
        while not any(line.get("ready") for line in list(self.lines)):
            if self.proc.poll() is not None or time.monotonic() >= deadline:
                self.close()                 # never left running
                raise AssertionError(f"the watcher ended or was not ready within {timeout:g} s")
            time.sleep(0.01)

    @property
    def step(self) -> int:
        return max((line["step"] for line in list(self.lines) if "step" in line), default=-1)

    def wait_step(self, step: int, launcher: subprocess.Popen, timeout: float = 240.0) -> None:
        deadline = time.monotonic() + timeout
        while self.step < step:
            assert launcher.poll() is None, launcher.communicate()
            assert time.monotonic() < deadline, f"the loop did not reach step {step} within {timeout:g} s"
            time.sleep(0.01)

    def steps(self) -> list[tuple[float, int]]:
        return [(line["wall"], line["step"]) for line in self.lines if "step" in line]

    def close(self) -> None:
        self.proc.send_signal(signal.SIGINT)
        self.proc.wait(timeout=30)


def break_link(h: Hosts) -> tuple[float, float]:
    """Set the veth down for BREAK_S s, then up; return the times [s] it went down and up.

    time.monotonic() (the watcher's clock) and time.time() (the bag's log time) of each.
    """
    h.link(False)
    down = time.monotonic(), time.time()
    time.sleep(BREAK_S)
    h.link(True)
    return down, (time.monotonic(), time.time())


def offline(scenario: str, duration: float) -> dict:
    from hydro_controller.closed_loop import run
    from hydro_plant.scenario import resolve

    return run(resolve(scenario), "nec", duration=duration).log


FIELDS = ("angle", "speed", "pressure_a", "pressure_b", "angle_ref", "disturbance_hat", "valve_volts")


def test_lockstep_across_two_hosts_equals_hydro_sim_bit_for_bit(hosts, tmp_path):
    sent = hosts.tx_bytes()
    proc = launch(hosts, "--scenario", "mismatch", "--duration", "1", "--log", str(tmp_path / "run.npz"),
                  "--json", str(tmp_path / "run.json"))
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert "DDS discovery SUBNET" in err
    log, sim = np.load(tmp_path / "run.npz"), offline("mismatch", 1.0)
    for field in FIELDS:
        assert np.array_equal(log[field], sim[field]), field
    # every step crossed the veth: 1000 steps of seven measurement messages at least 100 B each
    assert hosts.tx_bytes() - sent > 1000 * 7 * 100
    report = json.loads((tmp_path / "run.json").read_text())
    assert report["foreign_publishers"] == [] and all(c == 0 for c in report["node_exit_codes"].values())


def run_with_break(h: Hosts, watch, proc, step: int) -> tuple[float, float, str, str]:
    """Break the link once the loop reaches `step`, let the run finish; (down, up, out, err)."""
    try:
        watch.wait_step(step, proc)
        down, up = break_link(h)
        out, err = proc.communicate(timeout=300)
    finally:
        watch.close()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.communicate(timeout=60)
    return down, up, out, err


def test_a_300_ms_link_break_stalls_lockstep_and_it_resumes_equal_to_the_unbroken_run(hosts, tmp_path):
    watch = Watch(hosts)
    watch.wait_ready()
    # command_wait and the controller's failover time beyond the break and its repair (Fast DDS
    # repairs each stream on its own, one estimate came 0.5 s after the rest of its step): the
    # plant waits for each command and the controller for each estimate, as lockstep should
    proc = launch(hosts, "--scenario", "nominal", "--duration", "4", "--command-wait", "30",
                  "--param", "nec_controller:estimate_timeout_periods:=30000",
                  "--log", str(tmp_path / "run.npz"), "--json", str(tmp_path / "run.json"))
    down, up, out, err = run_with_break(hosts, watch, proc, 2000)   # mid-tack (0.5 ... 8.5 s)
    assert proc.returncode == 0, err
    # the loop stood still while the link was down: no new step seen for at least the break
    steps = watch.steps()
    gaps = [(w1 - w0, k0) for (w0, k0), (w1, _) in zip(steps, steps[1:]) if w1 > down[0]]
    assert max(gaps)[0] >= 0.9 * BREAK_S, max(gaps)
    stalled_at = max(gaps)[1]
    report = json.loads((tmp_path / "run.json").read_text())
    assert report["guarded_steps"] == 0 and report["steps_without_command"] == 0, report
    log, sim = np.load(tmp_path / "run.npz"), offline("nominal", 4.0)
    # the launcher waits at the end for the repair of what it lost on the wire (seen in 1 of 7
    # runs before it did: the loop had ended before this reader's repair came, NaN figures)
    unseen = np.flatnonzero(np.isnan(log["angle"][:, 0]))
    assert report["truth_steps_unseen"] == 0 and unseen.size == 0, unseen[:20]
    for field in FIELDS:                         # up to the break, always the unbroken run
        assert np.array_equal(log[field][:stalled_at], sim[field][:stalled_at]), field
    assert not report["observer_failovers"], report["last_failover"]
    for field in FIELDS:
        assert np.array_equal(log[field], sim[field]), field
    print(f"lockstep: the loop stood still {max(gaps)[0]:.3f} s at step {max(gaps)[1]} for a "
          f"{BREAK_S:g} s break")


def said_about_the_break(node_log: str, down: float) -> list[str]:
    """The safe-state lines of a node's log, their rclpy stamps as s after `down` (wall time)."""
    out = []
    for line in node_log.splitlines():
        if "safe state" in line:
            stamp = line.split("[")[2].split("]")[0] if line.count("[") >= 3 else ""
            try:
                out.append(f"{float(stamp) - down:+.3f} s: {line.split(']: ')[-1][:80]}")
            except ValueError:
                out.append(line[:120])
    return out


@pytest.mark.realtime               # 1 kHz on the wall clock: make test runs it alone, last
def test_a_300_ms_link_break_in_realtime_goes_safe_and_recovers_by_itself(hosts, tmp_path):
    from rosbags.typesys import Stores, get_typestore

    from hydro_bringup.bag.reader import open_bag

    from hydro_plant.scenario import resolve

    watch = Watch(hosts)
    watch.wait_ready()
    bag, logs = tmp_path / "bag", tmp_path / "logs"
    proc = launch(hosts, "--scenario", "nominal", "--duration", "6", "--mode", "realtime", "--no-standby",
                  "--record", str(bag), "--log", str(tmp_path / "run.npz"), "--json", str(tmp_path / "run.json"),
                  "--node-logs", str(logs))
    down, up, out, err = run_with_break(hosts, watch, proc, 2500)   # mid-tack
    # nothing crashed, and the run finished
    assert proc.returncode == 0, err
    report = json.loads((tmp_path / "run.json").read_text())
    assert all(code == 0 for code in report["node_exit_codes"].values()), report["node_exit_codes"]
    # the plant put the valve at null after its command_timeout (50 ms) for the rest of the break
    assert report["command_timeouts_after_startup"] >= 0.5 * (BREAK_S - 0.05) * 1000, report
    # the controller went to its safe state on stale measurements, and left it by itself
    controller_log = (logs / "nec_controller.log").read_text()
    assert "safe state, valve to null" in controller_log and "leaving the safe state" in controller_log
    # inside the cant and pressure limits: the valve closing on the moving keel raises the
    # pressure (measured up to 289 bar), which the relief valves hold below cracking + override
    sc = resolve("nominal")
    drive = sc.truth.drives[0]
    log = np.load(tmp_path / "run.npz")
    assert np.nanmax(np.abs(log["angle"])) <= drive.cant_limit
    peak = max(np.nanmax(log["pressure_a"]), np.nanmax(log["pressure_b"]))
    assert peak <= drive.relief_pressure + drive.relief_override, peak
    # the bag (recorded on the controller's side) shows the gap and the recovery, read by the
    # commands' stamps (the step each was computed for), not by when the recorder took them:
    # on two cores the 1 kHz loop is over-full (issue 17) and the recorder took the commands
    # of the break 2-3 s late, all at once. The break in steps: from the newest truth the
    # watcher had when the link went down, for as many steps as it was down
    typestore = get_typestore(Stores.ROS2_JAZZY)
    commands = []
    for m in open_bag(bag).messages({"/valve_command"}):
        msg = typestore.deserialize_cdr(m.data, "sensor_msgs/msg/JointState")
        step = round((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9) / PERIOD)
        commands.append((step, float(msg.effort[0]), msg.header.frame_id))
    commands.sort()
    k_down = max(k for wall, k in watch.steps() if wall <= down[0])
    k_up = k_down + round((up[0] - down[0]) / PERIOD)
    live = np.array([k for k, _, source in commands if source != ""])
    # the controller's live commands (computed from an estimate) stop for the break: the
    # longest span without one that overlaps it
    spans = [(k1 - k0, k0, k1) for k0, k1 in zip(live, live[1:]) if k1 > k_down and k0 < k_up]
    gap, before, after_gap = max(spans)
    timeline = [c for c in commands if k_down - 20 <= c[0] <= k_up + 20]
    assert gap >= 0.9 * BREAK_S / PERIOD, (gap, k_down, k_up, timeline[:20])
    # it went safe in that span: it sent its null there, and nothing but 0 V
    inside = [c for c in commands if before < c[0] < after_gap]
    assert inside and all(v == 0.0 for _, v, _ in inside), \
        (f"the break: steps {k_down}..{k_up}; commands inside the live gap {before}..{after_gap}: "
         f"{inside[:20]}; the controller said (s after the link went down): "
         f"{said_about_the_break(controller_log, down[1])}")
    # and then the live ones go on, the valve moving again
    after = [c for c in commands if c[0] > after_gap and c[2] != ""]
    assert after and any(v != 0.0 for _, v, _ in after)
    assert live[-1] - after_gap > 1.0 / PERIOD        # the measurements came back and went on
    assert report["truth_steps_unseen"] == 0, report["truth_steps_unseen"]
    print(f"realtime: live commands stopped {gap * PERIOD:.3f} s (steps {before}..{after_gap}) for "
          f"the {BREAK_S:g} s break (steps {k_down}..{k_up}), "
          f"{report['command_timeouts_after_startup']} plant steps at null after its timeout, "
          f"{len(inside)} safe null commands in that span, peak pressure "
          f"{peak / 1e5:.1f} bar")
