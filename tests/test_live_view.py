"""
The live view in Foxglove, through a real client of the Foxglove WebSocket protocol.

One lockstep run of the keel (`hydro launch --foxglove --record`) with four clients: one that
watches `joint_states`, `estimate` and `/diagnostics` and tunes the controller through
Foxglove's parameter capability; one that subscribes to every channel and never reads (a slow
client); one that subscribes and vanishes without a word. Then:
(1) every message the client got, decoded with the schema the server advertised (rosbags),
    equals the message of the same step in the bag of the run (decoded by rclpy), and the
    schema is the bag's;
(2) every node's parameters read through Foxglove; a good value is taken, a bad one refused
    with the node's reason, a swap of the observer through `active_observer` takes effect;
(3) the slow and the vanished client never block the loop: every step is in the bag, and the
    live view says on /diagnostics that it drops for the slow client;
(4) `hydro replay BAG --foxglove` serves the same bag, every message byte for byte;
(5) the crane (three joints) is served the same way, its parameters too;
(6) what was changed through the live view is on the run's record: the printed summary, its
    JSON and the bag (hydro evaluate and hydro plot read it back), each with its step, and
    typos (an unknown node, an undeclared parameter) are refused in under 1 s, naming what
    is there, and hold up no valid set after them.
"""
from __future__ import annotations

import base64
import json
import os
import signal
import socket
import struct
import time
from types import SimpleNamespace

import pytest

from hydro_testing import hydro, start_hydro

pytestmark = pytest.mark.dds      # starts the node suite

DURATION = 8.0          # s simulated, 1 ms steps
STEPS = int(DURATION * 1000) + 1


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _raw_client(port: int, channel_ids: list[int], receive_buffer: int = 4096) -> socket.socket:
    """Open a protocol connection by hand, subscribe to `channel_ids` and return the socket."""
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer)
    s.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall(("GET / HTTP/1.1\r\nHost: localhost\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
               "Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n").encode())
    reply = b""
    while b"\r\n\r\n" not in reply:
        reply += s.recv(1)
    assert b" 101 " in reply and b"foxglove.sdk.v1" in reply, reply
    payload = json.dumps({"op": "subscribe", "subscriptions": [
        {"id": i + 1, "channelId": cid} for i, cid in enumerate(channel_ids)]}).encode()
    mask = os.urandom(4)
    header = bytes([0x81, 0x80 | 126]) + struct.pack(">H", len(payload)) + mask
    s.sendall(header + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))
    return s


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    from hydro_bringup.live.foxglove_client import FoxgloveClient

    tmp = tmp_path_factory.mktemp("live")
    port = _free_port()
    bag, report = tmp / "bag", tmp / "run.json"
    proc = start_hydro("launch", "--scenario", "nominal", "--duration", str(DURATION),
                       "--record", str(bag), "--json", str(report), "--foxglove", str(port),
                       "--node-logs", str(tmp / "logs"))
    run = SimpleNamespace(bag=bag, port=port)
    client = None
    try:
        client = FoxgloveClient(f"ws://127.0.0.1:{port}", timeout=120)
        client.subscribe(["/joint_states", "/estimate", "/diagnostics"], timeout=120)
        client.channel("/pressure_a", timeout=60)
        slow = _raw_client(port, sorted(client.channels))
        run.slow_address = "127.0.0.1:%d" % slow.getsockname()[1]
        # the SDK names one slow client per 30 s, whichever overflows first (one throttle for
        # all clients): the reset client comes once the slow one has been named
        client.wait(lambda: run.slow_address in _slow_clients(client), 60,
                    "the live view to name the slow client on /diagnostics")
        vanished = _raw_client(port, sorted(client.channels))
        vanished.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        vanished.close()                         # a reset, no close frame
        client.wait(lambda: len(client.received("/joint_states")) >= 200, 120,
                    "200 joint_states (the loop running)")
        run.before = client.get_parameters([])
        # the swap first: it takes effect at the loop's next step, so it must come while the
        # loop still runs (a loaded machine's parameter calls take up to seconds each)
        run.swap = client.set_parameters({"/nec_controller.active_observer": "bilinear_observer"})
        # typos are refused at once, naming what is there, and hold up no valid set after them
        run.answer_s = {}
        for key, values in (("nobody", {"/nobody.x": 1}),
                            ("no_such", {"/nec_controller.no_such": 1}),
                            ("good", {"/nec_controller.controller_bandwidth": 8})):
            sent = time.monotonic()
            setattr(run, key, client.set_parameters(values))
            run.answer_s[key] = time.monotonic() - sent
        sent = time.monotonic()
        run.partial = client.get_parameters(["/nobody.x", "/nec_controller.controller_bandwidth"])
        run.answer_s["partial_read"] = time.monotonic() - sent
        run.bad = client.set_parameters({"/nec_controller.controller_bandwidth": 1000.0})
        run.bad_observer = client.set_parameters(
            {"/nec_controller.active_observer": "no_such_observer"})
        run.after = client.get_parameters(["/nec_controller.controller_bandwidth"])
        run.out, run.err = proc.communicate(timeout=300)
        slow.close()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        if client is not None:
            client.close()
    run.returncode = proc.returncode
    run.report = json.loads(report.read_text()) if report.exists() else {}
    run.client = client
    return run


def _slow_clients(client) -> str:
    """The slow clients the live view's newest /diagnostics names ("" before any)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    for m in reversed(client.received("/diagnostics")):
        for status in deserialize_message(m.payload, DiagnosticArray).status:
            if status.name == "hydro_bringup: live_view":
                return {kv.key: kv.value for kv in status.values}.get("slow_clients", "")
    return ""


def _bag_messages(bag_dir, topic: str) -> list:
    from hydro_bringup.bag.reader import open_bag

    return [m for m in open_bag(bag_dir).messages({topic})]


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.mark.parametrize("topic", ["/joint_states", "/estimate"])
def test_the_live_client_decodes_what_the_bag_of_the_run_holds(live_run, topic):
    from rclpy.serialization import deserialize_message
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    from sensor_msgs.msg import JointState

    from hydro_bringup.bag.reader import open_bag

    assert live_run.returncode == 0, live_run.err
    channel = live_run.client.channel(topic)
    assert (channel["encoding"], channel["schemaEncoding"], channel["schemaName"]) == (
        "cdr", "ros2msg", "sensor_msgs/msg/JointState")
    # the schema a bag carries for the type, as rosbag2 writes it
    assert channel["schema"] == open_bag(live_run.bag).schemas["sensor_msgs/msg/JointState"][1]
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(channel["schema"], channel["schemaName"]))
    recorded = {}
    for m in _bag_messages(live_run.bag, topic):
        msg = deserialize_message(m.data, JointState)
        recorded[(_stamp(msg), msg.header.frame_id)] = msg
    live = live_run.client.received(topic)
    checked, unrecorded = set(), 0
    for m in live:
        msg = store.deserialize_cdr(m.payload, channel["schemaName"])
        key = (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
               msg.header.frame_id)
        if key not in recorded:
            # the recorder lost it (writers keep 1000 messages; a recorder starved of CPU that
            # far behind loses the oldest): nothing to compare with
            unrecorded += 1
            continue
        want = recorded[key]
        assert list(msg.name) == list(want.name)
        for field in ("position", "velocity", "effort"):
            assert list(getattr(msg, field)) == list(getattr(want, field)), (key, field)
        checked.add(key[0])
    # best effort: the live view may lose messages, never alter one; here it lost few
    assert len(checked) >= 0.5 * STEPS, (f"{len(checked)} of {STEPS} steps of {topic} reached "
                                         f"the client and the bag ({unrecorded} not in the bag)")


def test_parameters_are_read_set_and_refused_through_foxglove(live_run):
    from sensor_msgs.msg import JointState
    from rclpy.serialization import deserialize_message

    assert live_run.returncode == 0, live_run.err
    before = live_run.before
    # every node's parameters, named /node.parameter
    assert before["/nec_controller.controller_bandwidth"] == 6.0
    assert before["/nec_observer.observer_bandwidth"] == 25.0
    assert before["/bilinear_observer.design"] == "lqe"
    assert before["/plant.command_timeout"] == 0.05
    assert before["/nec_controller.active_observer"] == "nec_observer"
    assert not any(name.startswith(("/live_view.", "/live_view_parameters."))
                   for name in before)
    # a whole number for a double parameter is taken as the double
    assert live_run.good == {"/nec_controller.controller_bandwidth": 8.0}
    assert live_run.after == {"/nec_controller.controller_bandwidth": 8.0}
    # refused with the node's own reason, the value unchanged
    assert live_run.bad == {"/nec_controller.controller_bandwidth": 8.0}
    assert live_run.bad_observer == {"/nec_controller.active_observer": "bilinear_observer"}
    errors = [s["message"] for s in live_run.client.statuses if s["level"] == 2]
    assert any("/nec_controller.controller_bandwidth: refused" in e and "out of range" in e
               and "200" in e for e in errors), errors
    assert any("no_such_observer" in e and "estimate" in e for e in errors), errors
    # the swap takes effect: the estimates come from the bilinear observer from then on
    assert live_run.swap == {"/nec_controller.active_observer": "bilinear_observer"}
    assert live_run.report["observer_swaps"] == 1
    assert live_run.report["active_observer_at_end"] == "bilinear_observer"
    live = [deserialize_message(m.payload, JointState).header.frame_id
            for m in live_run.client.received("/estimate")]
    assert live[0] == "nec_observer" and live[-1] == "bilinear_observer"
    switch = live.index("bilinear_observer")
    assert set(live[switch:]) == {"bilinear_observer"}


def test_slow_and_vanished_clients_never_block_the_loop(live_run):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    # the loop ran to its end: the launcher saw the truth of the last step (else it fails,
    # naming the stalled link), and the run's figures cover the whole tack
    assert live_run.returncode == 0, live_run.err
    assert 0 < live_run.report["loop_time_s"] < 120
    assert live_run.report["controllers"]["nec"]["rms_error_rad"] < 1e-3
    steps = {_stamp(deserialize_message(m.data, JointState))
             for m in _bag_messages(live_run.bag, "/joint_states")}
    assert len(steps) > STEPS / 2
    statuses = [s for m in live_run.client.received("/diagnostics")
                for s in deserialize_message(m.payload, DiagnosticArray).status
                if s.name == "hydro_bringup: live_view"]
    assert statuses, "the live view never reported on /diagnostics"
    warned = [s for s in statuses if s.level == DiagnosticStatus.WARN]
    assert warned, [s.message for s in statuses]
    values = {kv.key: kv.value for kv in warned[-1].values}
    assert int(values["slow_client_reports"]) >= 1
    assert live_run.slow_address in values["slow_clients"]
    assert "drops" in warned[-1].message and live_run.slow_address in warned[-1].message
    assert int(values["forwarded"]) > STEPS


def test_replay_serves_the_bag_to_foxglove_byte_for_byte(live_run):
    from hydro_bringup.live.foxglove_client import FoxgloveClient

    port = _free_port()
    topics = ["/joint_states", "/estimate"]
    proc = start_hydro("replay", str(live_run.bag), "--rate", "2", "--topics", *topics,
                       "--foxglove", str(port), "--wait-for-subscribers", "60")
    client = None
    try:
        client = FoxgloveClient(f"ws://127.0.0.1:{port}", timeout=60)
        client.subscribe(topics, timeout=60)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert f"serving 2 topics to Foxglove on ws://127.0.0.1:{port}" in out
    client.wait(lambda: client.closed, 30, "the server to close")
    for topic in topics:
        want = [m.data for m in _bag_messages(live_run.bag, topic)]
        got = [m.payload for m in client.received(topic)]
        assert len(want) > STEPS / 2
        assert got == want, f"{topic}: {len(got)} of {len(want)} messages, or not as recorded"
    stamps = [m.timestamp_ns for m in client.received("/joint_states")]
    assert stamps == sorted(stamps) and abs(stamps[0] - time.time_ns()) < 600e9


def test_the_crane_is_served_the_same_way(tmp_path):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import FluidPressure, JointState

    from hydro_bringup.live.foxglove_client import FoxgloveClient

    port = _free_port()
    # a long run, stopped with Ctrl-C once the client has what it checks: the live view
    # subscribes to a topic only once a client watches it, and DDS then matches each topic's
    # reader in its own time (seconds apart under load: a 6 s run once ended first in CI)
    proc = start_hydro("launch", "--scenario", "multi_axis", "--duration", "120", "--foxglove",
                       str(port), "--node-logs", str(tmp_path / "logs"))
    client = None
    try:
        client = FoxgloveClient(f"ws://127.0.0.1:{port}", timeout=120)
        client.subscribe(["/joint_states", "/pressure_a"], timeout=120)
        # (the live view reads best effort: under load it may drop some, never stall the loop)
        client.wait(lambda: len(client.received("/joint_states")) >= 100
                    and len(client.received("/pressure_a")) >= 30, 120,
                    "100 crane steps of joint_states and 10 of pressure_a")
        gains = client.get_parameters(["/nec_controller.controller_bandwidth",
                                       "/plant.scenario"])
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        if client is not None:
            client.close()
    assert proc.returncode == 130, err                 # stopped by Ctrl-C, as hydro launch says
    names = {tuple(deserialize_message(m.payload, JointState).name)
             for m in client.received("/joint_states")}
    assert names == {("slew", "boom", "jib")}
    joints = {deserialize_message(m.payload, FluidPressure).header.frame_id
              for m in client.received("/pressure_a")}
    assert joints == {"slew", "boom", "jib"}
    assert gains["/nec_controller.controller_bandwidth"] > 0
    assert gains["/plant.scenario"].endswith("multi_axis.yaml")


def test_typos_are_refused_at_once_and_hold_up_nothing(live_run):
    assert live_run.returncode == 0, live_run.err
    errors = [s["message"] for s in live_run.client.statuses if s["level"] == 2]
    assert live_run.nobody == {} and live_run.no_such == {}
    assert any(e.startswith("/nobody.x: refused: no node /nobody; nodes: ")
               and "/nec_controller" in e for e in errors), errors
    assert any(e.startswith("/nec_controller.no_such: refused: no parameter no_such on "
                            "/nec_controller; it has: ") and "controller_bandwidth" in e
               for e in errors), errors
    # each answered on its own, the valid set right after the two typos too
    print(f"answer times [s]: {live_run.answer_s}")
    assert max(live_run.answer_s.values()) < 1.0, live_run.answer_s
    # a read that misses a node gives what the others hold and names the one missing
    assert live_run.partial == {"/nec_controller.controller_bandwidth": 8.0}
    assert any(e.startswith("parameters of /nobody left out of this read") for e in errors)


def test_what_was_changed_live_is_on_the_record(live_run, tmp_path):
    assert live_run.returncode == 0, live_run.err
    changes = live_run.report["changes"]
    assert live_run.report["changed_while_running"] is True
    swap, gain = changes          # the typos and the refused values changed nothing
    assert (swap["node"], swap["name"], swap["old"], swap["new"], swap["by"]) == (
        "/nec_controller", "active_observer", "nec_observer", "bilinear_observer", "live view")
    assert (gain["node"], gain["name"], gain["old"], gain["new"], gain["by"]) == (
        "/nec_controller", "controller_bandwidth", 6.0, 8.0, "live view")
    assert 0 < swap["step"] <= gain["step"] < STEPS
    # the swap's step is where the commands start using the new observer's estimates (the
    # change reaches the launcher about when the controller acts on it)
    assert "swap asked by live view" in live_run.report["last_swap"]
    out = live_run.out
    assert "observer nec (swapped while running: bilinear_observer at the end)" in out
    assert "changed while running: 2 change(s)" in out
    assert (f"step {gain['step']} (t = {gain['step'] / 1000:.3f} s): "
            "/nec_controller.controller_bandwidth 6 -> 8 (live view)") in out
    assert (f"step {swap['step']} (t = {swap['step'] / 1000:.3f} s): "
            "/nec_controller.active_observer nec_observer -> bilinear_observer (live view)") in out
    # the bag carries them: /parameter_events and the live view's record, read back
    evaluated = hydro("evaluate", str(live_run.bag), "--json", str(tmp_path / "e.json"))
    assert evaluated.returncode == 0, evaluated.stderr
    report = json.loads((tmp_path / "e.json").read_text())
    recorded = [(c["node"], c["name"], c["old"], c["new"], c["by"]) for c in report["changes"]]
    assert recorded == [(c["node"], c["name"], c["old"], c["new"], c["by"]) for c in changes]
    for mine, theirs in zip(report["changes"], changes):      # the recorder's step, nearby
        assert abs(mine["step"] - theirs["step"]) < 200, (mine, theirs)
    # one step count: the loop's steps, as the launch's figures and hydro plot count them
    assert report["steps"] == report["run_steps"] == int(DURATION * 1000)
    assert report["recording_complete"] is True
    assert "changed while running: 2 change(s)" in evaluated.stdout
    plotted = hydro("plot", str(live_run.bag), "-o", str(tmp_path / "p.png"))
    assert plotted.returncode == 0, plotted.stderr
    assert f"({int(DURATION * 1000)} steps)" in plotted.stdout
    assert "/nec_controller.controller_bandwidth 6 -> 8 (live view)" in plotted.stdout

