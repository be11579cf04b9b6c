"""Recording, inspecting, replaying and recovering rosbag2 bags (issue: MCAP, rosbag2, Foxglove).

Tolerances stated here: replay timing (median |interval error| < 3 ms, 95th percentile
< 8 ms, against 20 ms recorded spacing, between the player's publish timestamps) on a
2-core machine that runs the recorder, the player and the listener at once.
"""
from __future__ import annotations

import dataclasses
import json
import os
import signal
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from hydro_testing import hydro, spin_until
from hydro_testing.offline_bag import LOOP_TOPICS, write_run_bag

# rosbag2's own bags: ../shared/rosbag2_reference beside the repository (as in CI), or $HYDRO_SHARED
REFERENCE = Path(os.environ.get("HYDRO_SHARED", Path(__file__).resolve().parents[2] / "shared")) / "rosbag2_reference"


@pytest.fixture(autouse=True, scope="module")
def _reference_bags_present():
    assert REFERENCE.is_dir(), f"the reference bags are missing: expected {REFERENCE} (set HYDRO_SHARED)"



def start_recorder(out: Path, *args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hydro_bringup.cli", "record", "-o", str(out), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def recorded_count(bag: Path, topic: str) -> int:
    try:
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    except (OSError, TypeError, KeyError, yaml.YAMLError):
        return 0
    return sum(e["message_count"] for e in info["topics_with_message_count"] if e["topic_metadata"]["name"] == topic)


def publish_series(ros_node, recorder_bag: Path, topic: str, n: int, period: float):
    """Publish n JointState messages (position = index) every `period` s once the recorder receives."""
    from sensor_msgs.msg import JointState

    from hydro_ros import ros_interface as ri

    pub = ros_node.create_publisher(JointState, topic, ri.LOOP_QOS)
    spin_until(ros_node, lambda: pub.get_subscription_count() > 0, 30.0, f"the recorder subscribing to {topic}")
    start = time.monotonic()
    for i in range(n):
        while time.monotonic() < start + i * period:
            pass
        pub.publish(ri.joint_state(ri.stamp_of_step(i, 1e-3), float(i), 0.5 * i, -float(i)))
    return pub


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory):
    """
    The bag of `hydro launch --scenario impact --duration 0.5 --record`, written offline.

    `hydro sim`'s loop through the recorder's writer (hydro_testing.offline_bag); a recording
    over DDS holds the same (`test_a_recorded_suite_run_is_the_offline_bag_and_holds_every_step`).
    """
    out = tmp_path_factory.mktemp("run") / "bag"
    write_run_bag(out, "impact", 0.5)
    return out


@pytest.fixture(scope="module")
def recorded_bag(tmp_path_factory):
    """A lockstep run of the suite, recorded by hydro launch --record."""
    out = tmp_path_factory.mktemp("recorded") / "bag"
    res = hydro("launch", "--scenario", "impact", "--duration", "0.5", "--record", str(out),
                "--log", str(out.parent / "log.npz"))
    assert res.returncode == 0, res.stderr
    return out


def _by_step(bag: Path) -> dict[tuple[str, int], tuple]:
    """Every loop message's bytes and values (rosbags), by (topic, step); the first of resends."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    def plain(v):
        if dataclasses.is_dataclass(v):
            return tuple(plain(getattr(v, f.name)) for f in dataclasses.fields(v))
        if isinstance(v, np.ndarray):
            v = v.tolist()
        if isinstance(v, (list, tuple)):
            return tuple(plain(x) for x in v)
        return "nan" if isinstance(v, float) and v != v else v

    typestore = get_typestore(Stores.ROS2_JAZZY)
    out: dict[tuple[str, int], tuple] = {}
    with Reader(bag) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic not in LOOP_TOPICS:
                continue
            m = typestore.deserialize_cdr(raw, conn.msgtype)
            stamp = m.clock if conn.topic == "/clock" else m.header.stamp
            out.setdefault((conn.topic, round((stamp.sec * 1e9 + stamp.nanosec) / 1e6)),
                           (bytes(raw), plain(m)))
    return out


@pytest.mark.dds
def test_a_recorded_suite_run_is_the_offline_bag_and_holds_every_step(recorded_bag, run_bag):
    """
    What the bag tests read offline is what hydro launch --record writes over DDS.

    The same loop topics, types, definitions, QoS, type hashes, custom data and embedded files;
    every step 0..500 of every loop topic recorded (the plant holds until the recorder takes
    them; the valve's last command may come after the recorder's end), each the offline bag's
    message to the byte, and the truth equal to the launcher's own log.
    """
    from hydro_bringup.bag.reader import open_bag

    recorded, offline = open_bag(recorded_bag), open_bag(run_bag)
    assert set(offline.topics) == set(LOOP_TOPICS) and set(offline.topics) <= set(recorded.topics)
    # the rest is the graph's own: diagnostics, log, parameter and lifecycle events
    assert set(recorded.topics) - set(offline.topics) == {
        "/diagnostics", "/rosout", "/parameter_events", "/nec_observer/transition_event",
        "/bilinear_observer/transition_event"}
    for name, topic in offline.topics.items():
        other = recorded.topics[name]
        assert (topic.type, topic.serialization_format, topic.type_description_hash,
                topic.definition) == (other.type, other.serialization_format,
                                      other.type_description_hash, other.definition), name
        # one profile per publisher discovery saw: /estimate's standby observer, configured
        # (inactive) before or after the recorder subscribed, may be there or not
        offered = yaml.safe_load(other.offered_qos_profiles)
        assert yaml.safe_load(topic.offered_qos_profiles) == offered[:1], name
        assert all(profile == offered[0] for profile in offered), name
        # once per step offline; a lockstep recording also holds the resends of a step
        assert topic.message_count == 501 <= other.message_count, name
    assert recorded.custom_data == offline.custom_data and recorded.embedded == offline.embedded
    steps, offline_steps = _by_step(recorded_bag), _by_step(run_bag)
    assert len(offline_steps) == 501 * len(LOOP_TOPICS)
    missing = sorted(set(offline_steps) - set(steps))
    assert missing in ([], [("/valve_command", 500)]), missing
    # the same bytes (CDR as Fast DDS sends it), and rosbags decodes them to the same values
    differ = [key for key in steps if steps[key] != offline_steps[key]]
    assert not differ, f"{len(differ)} messages differ, the first {differ[:5]}"
    # and the run's own log (hydro launch --log): the recorded truth is its angle
    log = np.load(recorded_bag.parent / "log.npz")
    assert len(log["angle"]) >= 500
    assert all(steps[("/truth", k)][1][2][0] == log["angle"][k] for k in range(len(log["angle"])))


def test_recorded_run_has_rosbag2_structure(run_bag):
    from mcap.reader import make_reader

    meta = yaml.safe_load((run_bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    reference = yaml.safe_load((REFERENCE / "cdr_test" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap" and meta["ros_distro"] == "jazzy"
    assert set(reference) <= set(meta)                        # every key rosbag2 writes, and more
    assert meta["relative_file_paths"] == ["bag_0.mcap"]
    assert meta["custom_data"]["hydro_scenario"].endswith("impact.yaml")
    topics = {e["topic_metadata"]["name"]: e for e in meta["topics_with_message_count"]}
    js = topics["/joint_states"]["topic_metadata"]
    assert js["type"] == "sensor_msgs/msg/JointState" and js["serialization_format"] == "cdr"
    assert js["type_description_hash"].startswith("RIHS01_")
    qos = yaml.safe_load(js["offered_qos_profiles"])
    # discovery carries reliability and durability, not the history depth (rmw reports 0, as rosbag2 records)
    assert qos[0]["reliability"] == "reliable" and qos[0]["durability"] == "volatile"
    with open(run_bag / "bag_0.mcap", "rb") as fh:
        reader = make_reader(fh)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == meta["message_count"]
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        for c in summary.channels.values():
            assert set(c.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        joint = next(s for s in summary.schemas.values() if s.name == "sensor_msgs/msg/JointState")
        assert b"MSG: std_msgs/Header" in joint.data and b"MSG: builtin_interfaces/Time" in joint.data
        records = list(reader.iter_metadata())
        # rosbag2's record, and ours at the file's start: the scenario and parameter files (issue 21)
        assert [m.name for m in records] == ["hydro_files", "rosbag2"]
        assert "topics_with_message_count" in yaml.safe_load(records[1].metadata["serialized_metadata"])
        assert sorted(records[0].metadata) == ["params", "scenario"]


def test_recorded_run_decodes_identically_with_two_independent_readers(run_bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    via_rosbags = []
    with Reader(run_bag) as reader:
        for conn, t, raw in reader.messages():
            if conn.topic == "/joint_states":
                m = typestore.deserialize_cdr(raw, conn.msgtype)
                via_rosbags.append((m.header.stamp.sec, m.header.stamp.nanosec, m.position[0], m.velocity[0], m.effort[0]))
    via_mcap = []
    with open(run_bag / "bag_0.mcap", "rb") as fh:
        for _, channel, _, m in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/joint_states"]):
            via_mcap.append((m.header.stamp.sec, m.header.stamp.nanosec, m.position[0], m.velocity[0], m.effort[0]))
    assert len(via_rosbags) == 501
    assert via_rosbags == via_mcap                       # bit-identical values, same order


@pytest.mark.dds
def test_recorded_counts_equal_what_was_published(ros_node, tmp_path):
    bag = tmp_path / "counted"
    rec = start_recorder(bag, "/hydro_count_a", "/hydro_count_b")
    try:
        publish_series(ros_node, bag, "/hydro_count_a", 300, 0.002)
        publish_series(ros_node, bag, "/hydro_count_b", 150, 0.002)
        spin_until(ros_node, lambda: recorded_count(bag, "/hydro_count_a") == 300 and
                   recorded_count(bag, "/hydro_count_b") == 150, 30.0, "the recorder flushing all messages")
    finally:
        rec.send_signal(signal.SIGINT)
        out, err = rec.communicate(timeout=30)
    assert rec.returncode == 0, err
    info = hydro("bag", "info", str(bag)).stdout
    assert "Topic: /hydro_count_a | Type: sensor_msgs/msg/JointState | Count: 300 | Serialization Format: cdr" in info
    assert "Count: 150" in info


@pytest.mark.dds
@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_replay_reproduces_counts_and_timing(ros_node, tmp_path, rate):
    from sensor_msgs.msg import JointState

    from hydro_ros import ros_interface as ri

    bag = tmp_path / "timed"
    rec = start_recorder(bag, "/hydro_timed")
    try:
        pub = publish_series(ros_node, bag, "/hydro_timed", 60, 0.02)
        spin_until(ros_node, lambda: recorded_count(bag, "/hydro_timed") == 60, 30.0, "the recording")
        ros_node.destroy_publisher(pub)
    finally:
        rec.send_signal(signal.SIGINT)
        rec.communicate(timeout=30)
    # the player's publish time (the DDS source timestamp): what replay times, and what the
    # listener's own scheduling in this process cannot shift
    got: list[tuple[float, float]] = []
    sub = ros_node.create_subscription(JointState, "/hydro_timed_replayed",
                                       lambda m, info: got.append((info["source_timestamp"] * 1e-9, m.position[0])),
                                       ri.LOOP_QOS)
    player = subprocess.Popen([sys.executable, "-m", "hydro_bringup.cli", "replay", str(bag), "--rate", str(rate),
                               "--remap", "/hydro_timed:=/hydro_timed_replayed", "--wait-for-subscribers", "20"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        try:
            spin_until(ros_node, lambda: len(got) == 60, 60.0, "all replayed messages")
        except AssertionError:
            player.kill()
            out, err = player.communicate(timeout=30)
            raise AssertionError(f"got {len(got)} of 60; player said: {out} {err}") from None
        out, err = player.communicate(timeout=30)
    finally:
        ros_node.destroy_subscription(sub)
        if player.poll() is None:
            player.kill()
    assert player.returncode == 0, err
    assert [v for _, v in got] == [float(i) for i in range(60)]
    # replay promises the recorded timing: the bag's log-time intervals, divided by the rate
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        log_times = [t for conn, t, _ in reader.messages() if conn.topic == "/hydro_timed"]
    intervals = np.diff([t for t, _ in got])
    error = np.abs(intervals - np.diff(log_times) * 1e-9 / rate)
    assert np.median(error) < 3e-3 and np.percentile(error, 95) < 8e-3
    # the recording's log times are the recorder's take times (docs/bags.md), in the order it
    # took them: a recorder starved of CPU takes a backlog at once (in a full make test of
    # 2026-12-22 seven of the 60 came within 0.1 ms), so the publisher's 20 ms spacing is not a
    # promise of the bag; the order, and replay keeping what the bag holds, are
    assert np.all(np.diff(log_times) >= 0)


@pytest.mark.dds
@pytest.mark.parametrize("name, played, skipped", [("wbag", 6074, 0), ("cdr_test", 0, 2),
                                                   ("test_bag_for_seek", 0, 1),
                                                   ("cdr_test/cdr_test_0.mcap", 0, 2)])
def test_every_reference_bag_plays(name, played, skipped):
    res = hydro("replay", str(REFERENCE / name), "--rate", "1000")
    assert res.returncode == 0, res.stderr
    assert f"replayed {played} messages" in res.stdout
    assert res.stdout.count("skipped") == skipped and "Traceback" not in res.stderr


@pytest.mark.slow                  # three hydro processes: 7-8 s
def test_bag_info_reads_every_reference_bag():
    split = hydro("bag", "info", str(REFERENCE / "wbag")).stdout
    assert "wbag_4.mcap" in split and "Messages:          6074" in split
    assert "Topic: AAA | Type: std_msgs/msg/String | Count: 804 | Serialization Format: cdr" in split
    old = hydro("bag", "info", str(REFERENCE / "test_bag_for_seek")).stdout
    assert "Metadata version:  6" in old and "Type: test_msgs/BasicTypes | Count: 5" in old
    bare = hydro("bag", "info", str(REFERENCE / "cdr_test" / "cdr_test_0.mcap")).stdout
    assert "Count: 3" in bare and "Count: 4" in bare and "Duration:          0.151137181s" in bare


@pytest.mark.dds
def test_sigkill_of_the_recorder_loses_nothing_older_than_a_flush(ros_node, tmp_path):
    bag = tmp_path / "killed"
    rec = start_recorder(bag, "/hydro_crash", "--flush-period", "0.25")
    try:
        publish_series(ros_node, bag, "/hydro_crash", 400, 0.002)
        # the promise: what was received before the last flush survives; await that flush
        spin_until(ros_node, lambda: recorded_count(bag, "/hydro_crash") == 400, 30.0, "a flush of all 400")
        rec.send_signal(signal.SIGKILL)
        rec.communicate(timeout=30)
    finally:
        if rec.poll() is None:
            rec.kill()
    info = hydro("bag", "info", str(bag))
    assert info.returncode == 1 and "Traceback" not in info.stderr and "damaged" in info.stderr
    assert "Damaged:" in info.stdout and "400 messages readable" in info.stdout
    res = hydro("bag", "recover", str(bag))
    assert res.returncode == 0 and "recovered 400 messages" in res.stdout
    after = hydro("bag", "info", str(bag)).stdout
    assert "Damaged" not in after and "Count: 400" in after
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:                           # a second reader agrees
        assert sum(1 for _ in reader.messages()) == 400


@pytest.mark.dds
def test_split_bags_are_written_and_read_as_one(ros_node, tmp_path):
    bag = tmp_path / "split"
    rec = start_recorder(bag, "/hydro_split", "--max-bag-size", "4096", "--flush-period", "0.05")
    try:
        publish_series(ros_node, bag, "/hydro_split", 400, 0.002)
        spin_until(ros_node, lambda: recorded_count(bag, "/hydro_split") == 400, 30.0, "the recording")
    finally:
        rec.send_signal(signal.SIGINT)
        rec.communicate(timeout=30)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert len(meta["relative_file_paths"]) >= 2
    assert sum(f["message_count"] for f in meta["files"]) == 400
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        values = [raw for _, _, raw in reader.messages()]
    assert len(values) == 400


@pytest.mark.slow                  # three hydro processes
def test_evaluate_and_plot_a_recorded_run(run_bag, tmp_path):
    out = hydro("evaluate", str(run_bag), "--observer", "nec", "--json", str(tmp_path / "e.json"))
    assert out.returncode == 0, out.stderr
    report = json.loads((tmp_path / "e.json").read_text())
    # the same observer offline reproduces what the run's observer published
    assert report["new"]["rms_disturbance_error_Nm"] == pytest.approx(report["recorded"]["rms_disturbance_error_Nm"],
                                                                      rel=1e-9)
    # the recorded run's valve: 0.5 s of `impact` (noise on): a command that moves, within its
    # +/-10 V, no limit cycle (the detector needs at least four periods of a line >= 3 Hz)
    valve = report["valve"]["keel_cant"]
    assert 0.0 < valve["valve_chatter_V"] < 10.0 and 0.0 <= valve["valve_saturation_fraction"] <= 1
    assert "recorded valve" in out.stdout and "chatter [V]" in out.stdout
    other = hydro("evaluate", str(run_bag), "--observer", "bilinear")
    assert other.returncode == 0 and "bilinear observer (offline)" in other.stdout
    png = tmp_path / "run.png"
    plotted = hydro("plot", str(run_bag), "-o", str(png))
    assert plotted.returncode == 0 and png.read_bytes()[:4] == b"\x89PNG"
    # one step count: the loop's 500 steps of 0.5 s at 1 ms, in evaluate and plot alike
    assert report["steps"] == report["run_steps"] == 500 and report["recording_complete"]
    assert "500 steps of scenario impact" in out.stdout and "(500 steps)" in plotted.stdout
    assert report["changes"] == [] and report["changed_while_running"] is False


@pytest.mark.slow
def test_evaluate_and_plot_say_when_a_recording_ends_before_its_run(run_bag, tmp_path):
    # the bag of a run launched for 2 s whose recording holds its first 0.5 s
    bag = _writable_copy(run_bag, tmp_path / "bag")
    meta = bag / "metadata.yaml"
    meta.write_text(meta.read_text().replace("hydro_duration: '0.5'", "hydro_duration: '2'"))
    early = ("the recording ends early: at step 500 (t = 0.5 s) of the run's 2000 (2 s); the "
             "figures cover the recorded part only")
    out = hydro("evaluate", str(bag), "--json", str(tmp_path / "e.json"))
    assert out.returncode == 0, out.stderr
    assert early in out.stdout.splitlines()
    report = json.loads((tmp_path / "e.json").read_text())
    assert (report["steps"], report["run_steps"], report["recording_complete"]) == (500, 2000, False)
    plotted = hydro("plot", str(bag), "-o", str(tmp_path / "p.png"))
    assert plotted.returncode == 0 and early in plotted.stdout.splitlines()


@pytest.mark.parametrize("args, message", [
    (["record", "-a", "-o", "/proc/hydro_cannot_write"], "cannot record into"),
    (["bag", "info", "/no/such/bag"], "does not exist"),
    (["replay", str(Path(__file__))], "is not a bag"),
    (["evaluate", str(REFERENCE / "wbag")], "does not say which scenario"),
])
def test_bad_bag_inputs_are_clear_errors(args, message, tmp_path):
    res = hydro(*args)
    assert res.returncode == 2 and message in res.stderr and "Traceback" not in res.stderr


def _damage(kind: str, good: Path, where: Path) -> Path:
    """A copy of a recorded bag, damaged in one way (or something that is no bag at all)."""
    bag = where / kind
    if kind == "text_file":
        bag = where / "notes.txt"
        bag.write_text("not a bag\n")
        return bag
    if kind == "empty_directory":
        bag.mkdir()
        return bag
    shutil.copytree(good, bag)
    mcap = next(bag.glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    if kind == "truncated":                      # a recorder that died, a copy cut short
        mcap.write_bytes(data[: len(data) // 2])
    elif kind == "corrupt":                      # bytes flipped in the middle of the data
        mid = len(data) // 2
        data[mid: mid + 4096] = bytes(4096)
        mcap.write_bytes(data)
    elif kind == "not_mcap":                     # the right name, other content
        mcap.write_bytes(b"PK\x03\x04" + bytes(1000))
    elif kind == "bad_metadata":
        (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    return bag


@pytest.mark.parametrize("kind, message", [
    ("truncated", "damaged"), ("corrupt", "damaged"), ("not_mcap", "is not an MCAP file"),
    ("bad_metadata", "is not rosbag2 metadata"), ("text_file", "is not a bag"),
    ("empty_directory", "not a bag"),
])
def test_damaged_and_foreign_inputs_are_clear_errors_in_every_bag_command(kind, message, run_bag, tmp_path, capsys):
    """In-process (`hydro_bringup.cli.main`, the entry point the `hydro` executable runs): an
    exception escaping it would fail the test, as a traceback would."""
    from hydro_bringup.cli import main

    bag = str(_damage(kind, run_bag, tmp_path))
    for args in (["bag", "info", bag], ["replay", bag], ["evaluate", bag], ["plot", bag, "-o", str(tmp_path / "x.png")]):
        capsys.readouterr()
        code = main(args)
        err = capsys.readouterr().err
        assert code != 0, (args, err)
        assert message in err.strip().splitlines()[-1], (args, err)
    assert not (tmp_path / "x.png").exists()


def test_a_damaged_byte_anywhere_in_a_recorded_file_is_found(run_bag, tmp_path):
    """Chunk, data-section and summary CRCs together cover the whole file: 32 zeroed bytes at
    any of 64 places spread over it (chunks, the rosbag2 Metadata record, schemas in the
    summary, the footer) make the bag read as damaged, never as whole."""
    from hydro_bringup.bag.reader import open_bag

    bag = tmp_path / "bag"
    shutil.copytree(run_bag, bag)
    mcap = next(bag.glob("*.mcap"))
    good = mcap.read_bytes()
    assert not open_bag(bag).damaged
    missed = []
    for offset in np.linspace(8, len(good) - 8 - 32, 64).astype(int):
        damaged = bytearray(good)
        damaged[offset: offset + 32] = bytes(b ^ 0xFF for b in damaged[offset: offset + 32])
        mcap.write_bytes(damaged)
        if not open_bag(bag).damaged:
            missed.append(int(offset))
    assert not missed, f"damage at bytes {missed} of {len(good)} went unnoticed"


@pytest.mark.slow                  # six hydro processes: 9-15 s
@pytest.mark.parametrize("where, message", [
    ("missing_parent/bag", "its parent directory"),
    ("/proc/hydro_cannot_write", "cannot record into"),
    ("exists_not_empty", "already exists and is not an empty directory"),
])
def test_recording_where_it_cannot_fails_at_once(where, message, tmp_path):
    out = tmp_path / where
    if where == "exists_not_empty":
        out.mkdir()
        (out / "keep").write_text("x")
    for args in (["record", "-a", "-o", str(out)],
                 ["launch", "--scenario", "nominal", "--duration", "0.1", "--record", str(out)]):
        res = hydro(*args, timeout=60)
        assert res.returncode == 2 and message in res.stderr and "Traceback" not in res.stderr, (args, res.stderr)
    assert not (tmp_path / "missing_parent").exists()


@pytest.mark.dds
def test_a_disk_that_fills_while_recording_stops_the_recorder_loudly(ros_node, tmp_path):
    """A full disk, simulated with a file-size limit on the recorder process (EFBIG, as ENOSPC
    would be): the recorder exits non-zero at once, saying so; what it flushed stays readable."""
    import resource

    import rclpy

    def limit_file_size():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))

    bag = tmp_path / "full"
    rec = subprocess.Popen([sys.executable, "-m", "hydro_bringup.cli", "record", "/hydro_full", "-o", str(bag),
                            "--compression", "none"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           preexec_fn=limit_file_size)
    try:
        from std_msgs.msg import String

        pub = ros_node.create_publisher(String, "/hydro_full", 100)
        spin_until(ros_node, lambda: pub.get_subscription_count() > 0, 30.0, "the recorder subscribing")
        for i in range(2000):                   # 2 MB of payload into a 200 kB limit
            if rec.poll() is not None:
                break
            pub.publish(String(data=f"{i:06d}" + "x" * 994))
            rclpy.spin_once(ros_node, timeout_sec=0.001)
        out, err = rec.communicate(timeout=30)
        ros_node.destroy_publisher(pub)
    finally:
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 1 and "Traceback" not in err
    assert "writing the bag" in err and "File too large" in err and "recording stopped after" in err
    info = hydro("bag", "info", str(bag))
    assert "Traceback" not in info.stderr and info.returncode in (0, 1)


# --- issue 22: recover only repairs; files outside the bag; YAML bombs; the recorded scenario;
# replay

def _stat_all(directory: Path) -> dict:
    """Every file's bytes and modification time, and the directory listing."""
    return {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(directory.iterdir())}


def _writable_copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    for p in [dst, *dst.iterdir()]:
        p.chmod(0o755 if p.is_dir() else 0o644)          # the reference bags are read-only
    return dst


def _strip_embedded(info: dict) -> None:
    """Make a bag's metadata as before bags carried their scenario text (issue 21)."""
    from hydro_bringup.bag.metadata import EMBEDDED_PREFIX

    for key in [k for k in info["custom_data"] if k.startswith(EMBEDDED_PREFIX)]:
        info["custom_data"].pop(key)


def _rewrite_metadata(bag: Path, change) -> None:
    doc = yaml.safe_load((bag / "metadata.yaml").read_text())
    change(doc["rosbag2_bagfile_information"])
    (bag / "metadata.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))


@pytest.mark.parametrize("which", ["suite", "cdr_test"])
def test_recover_leaves_an_intact_bag_untouched(which, run_bag, tmp_path):
    """Today it said "nothing to recover" and rewrote metadata.yaml (cdr_test: version 7 -> 9,
    ros_distro added) without a backup."""
    source = run_bag if which == "suite" else REFERENCE / "cdr_test"
    bag = _writable_copy(source, tmp_path / "bag")
    before = _stat_all(bag)
    time.sleep(0.01)                                     # a rewrite would show in the mtime
    res = hydro("bag", "recover", str(bag))
    assert res.returncode == 0 and "nothing to recover" in res.stdout, res.stderr
    assert _stat_all(bag) == before


@pytest.mark.slow                  # three hydro processes
def test_a_second_recover_keeps_the_first_backup(run_bag, tmp_path):
    bag = _writable_copy(run_bag, tmp_path / "bag")
    mcap = bag / "bag_0.mcap"
    whole = mcap.read_bytes()
    first = whole[: len(whole) // 2]
    mcap.write_bytes(first)
    res = hydro("bag", "recover", str(bag))
    assert res.returncode == 0 and "kept as bag_0.mcap.damaged" in res.stdout, res.stderr
    repaired = mcap.read_bytes()
    second = repaired[: len(repaired) // 3]                    # the repaired file, damaged again
    mcap.write_bytes(second)
    res = hydro("bag", "recover", str(bag))
    assert res.returncode == 0 and "kept as bag_0.mcap.2.damaged" in res.stdout, res.stderr
    assert (bag / "bag_0.mcap.damaged").read_bytes() == first
    assert (bag / "bag_0.mcap.2.damaged").read_bytes() == second
    assert "Damaged" not in hydro("bag", "info", str(bag)).stdout
    # the rewritten file still carries the run's scenario and parameter files (issue 21)
    from hydro_bringup.bag.reader import open_bag

    assert open_bag(mcap).embedded == open_bag(run_bag).embedded != {}


def test_a_file_outside_the_bag_is_refused_by_every_bag_command(run_bag, tmp_path, capsys):
    """A metadata.yaml whose relative_file_paths leaves the bag: today `bag recover` rewrote the
    file outside it (here a damaged one, which recover would repair)."""
    from hydro_bringup.cli import main

    victim = tmp_path / "victim"
    victim.mkdir()
    data = (run_bag / "bag_0.mcap").read_bytes()
    (victim / "victim_0.mcap").write_bytes(data[: len(data) // 2])
    evil = _writable_copy(run_bag, tmp_path / "evil")
    (evil / "bag_0.mcap").unlink()
    outside = "../victim/victim_0.mcap"
    _rewrite_metadata(evil, lambda info: info.update(relative_file_paths=[outside]))
    before = _stat_all(victim)
    for args in (["bag", "info"], ["bag", "recover"], ["replay"], ["evaluate"], ["plot"]):
        capsys.readouterr()
        extra = ["-o", str(tmp_path / "x.png")] if args == ["plot"] else []
        code = main([*args, str(evil), *extra])
        err = capsys.readouterr().err
        assert code == 2, (args, err)
        assert f"lists the file '{outside}', which is not inside the bag directory" in err, args
    assert _stat_all(victim) == before
    _rewrite_metadata(evil, lambda info: info.update(relative_file_paths=["/etc/passwd"]))
    assert main(["bag", "info", str(evil)]) == 2


def test_a_yaml_bomb_in_bag_metadata_is_one_line(tmp_path):
    """Today `bag info` printed the expanded custom_data (hundreds of MB for this one)."""
    bag = _writable_copy(REFERENCE / "cdr_test", tmp_path / "bomb")
    text = (bag / "metadata.yaml").read_text()
    laughs = 'l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n' + "".join(
        f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]\n" for i in range(1, 8))
    assert text.rstrip().endswith("custom_data: ~")
    custom = "\n    " + laughs.replace("\n", "\n    ") + "payload: *l7\n"
    (bag / "metadata.yaml").write_text(text.rstrip()[: -len("~")] + custom)
    res = hydro("bag", "info", str(bag))
    assert res.returncode == 2 and "its aliases expand it beyond" in res.stderr, res.stderr
    assert len(res.stdout) == 0 and len(res.stderr.strip().splitlines()) == 1


@pytest.mark.slow                  # six hydro processes
def test_evaluate_and_plot_refuse_a_scenario_changed_since_the_recording(run_bag, tmp_path):
    """Today they rebuilt the scenario from the edited file and judged the run against it."""
    from hydro_bringup.bag.series import DIGEST_KEY, scenario_digest
    from hydro_plant.scenario import SCENARIO_DIR, resolve

    meta = yaml.safe_load((run_bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"][DIGEST_KEY] == scenario_digest(resolve("impact"))
    scenario = tmp_path / "impact.yaml"                # the bag, pointed at a copy we may edit
    scenario.write_text((SCENARIO_DIR / "impact.yaml").read_text() + "# comments do not count\n")
    bag = _writable_copy(run_bag, tmp_path / "bag")
    _rewrite_metadata(bag, lambda info: info["custom_data"].update(hydro_scenario=str(scenario)))
    # a bag recorded before bags carried their scenario (issue 21): no embedded text, the path
    _rewrite_metadata(bag, _strip_embedded)
    assert hydro("evaluate", str(bag)).returncode == 0
    scenario.write_text(scenario.read_text().replace("params: keel_vo70", "params: bench_rig"))
    png = tmp_path / "x.png"
    for args in (["evaluate", str(bag)], ["plot", str(bag), "-o", str(png)]):
        res = hydro(*args)
        assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
        assert f"scenario {scenario} has changed since '{bag}' was recorded" in res.stderr
        assert "--force" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not png.exists()
    forced = hydro("evaluate", str(bag), "--force")
    assert forced.returncode == 0 and "using it as it is now (--force)" in forced.stderr
    # a bag recorded before digests still reads, with a warning
    _rewrite_metadata(bag, lambda info: info["custom_data"].pop(DIGEST_KEY))
    old = hydro("evaluate", str(bag))
    assert old.returncode == 0 and "recorded without a scenario digest" in old.stderr


@pytest.mark.dds                   # hydro replay processes
@pytest.mark.parametrize("args, message", [
    (["--topics", "/nosuch"], "--topics /nosuch: no such topic in"),
    (["--start-offset", "-1"], "--start-offset -1 s is before the start of"),
    (["--start-offset", "5"], "--start-offset 5 s is beyond the end of"),
])
def test_replay_says_when_nothing_matches(args, message):
    """Today: "replayed 0 messages", exit 0."""
    res = hydro("replay", str(REFERENCE / "cdr_test"), *args)
    assert res.returncode == 2 and message in res.stderr and "nothing" in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and res.stdout == ""


@pytest.mark.dds
def test_replay_waits_for_subscribers_that_already_exist(ros_node, tmp_path):
    """A listener running before replay starts gets every message, the first included, without
    --wait-for-subscribers (today it missed the ones published before discovery matched it)."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from hydro_bringup.bag.definitions import qos_profiles_yaml
    from hydro_bringup.bag.metadata import Topic
    from hydro_bringup.bag.writer import BagWriter
    from hydro_ros import ros_interface as ri

    bag = tmp_path / "talker"
    writer = BagWriter(bag)
    start = time.time_ns()
    writer.add_topic(Topic(name="/hydro_talker", type="std_msgs/msg/String",
                           offered_qos_profiles=qos_profiles_yaml([ri.LOOP_QOS])))
    for i in range(10):
        t = start + i * 10_000_000                     # 10 ms apart, the first at the start
        writer.write("/hydro_talker", serialize_message(String(data=f"hello {i}")), t, t)
    writer.close()
    got = []
    sub = ros_node.create_subscription(String, "/hydro_talker", lambda m: got.append(m.data),
                                       ri.LOOP_QOS)
    try:
        res = hydro("replay", str(bag), timeout=60)
        assert res.returncode == 0 and "replayed 10 messages" in res.stdout, res.stderr
        spin_until(ros_node, lambda: len(got) == 10, 5.0, f"all 10 messages (got {len(got)})")
    finally:
        ros_node.destroy_subscription(sub)
    assert got == [f"hello {i}" for i in range(10)]


def _copy_without(src: Path, dst: Path, drop: str, scenario: bool = True) -> Path:
    """
    Write `src` again as a bag without the topic `drop` (a real keel's recording: no truth).

    Without `scenario`, as `hydro record` would have written it: no scenario, no custom data.
    """
    from hydro_bringup.bag.reader import open_bag
    from hydro_bringup.bag.metadata import EMBEDDED_PREFIX
    from hydro_bringup.bag.writer import BagWriter

    bag = open_bag(src)
    custom = {k: v for k, v in bag.custom_data.items() if not k.startswith(EMBEDDED_PREFIX)}
    writer = (BagWriter(dst, custom_data=custom, embedded=bag.embedded) if scenario
              else BagWriter(dst))
    for topic in bag.topics.values():
        if topic.name != drop:
            writer.add_topic(dataclasses.replace(topic, message_count=0, definition=None))
    for m in bag.messages(exclude={drop}):
        writer.write(m.topic, m.data, m.log_time, m.publish_time, m.sequence)
    writer.close()
    return dst


@pytest.mark.slow                  # four hydro processes
def test_a_recorded_bag_carries_its_scenario_and_reads_anywhere(run_bag, tmp_path):
    """Issue 21: before, evaluate rebuilt the scenario from the recording machine's path."""
    from hydro_bringup.bag.reader import open_bag
    from hydro_plant.scenario import SCENARIO_DIR

    embedded = open_bag(run_bag).embedded
    assert embedded["scenario"] == (SCENARIO_DIR / "impact.yaml").read_text()
    assert embedded["params"].startswith("name: keel_vo70")
    here = hydro("evaluate", str(run_bag), "--json", str(tmp_path / "here.json"))
    assert here.returncode == 0, here.stderr
    # on another machine: the recorded path names nothing there
    moved = _writable_copy(run_bag, tmp_path / "moved")
    _rewrite_metadata(moved, lambda info: info["custom_data"].update(
        hydro_scenario="/elsewhere/hydro/impact.yaml"))
    there = hydro("evaluate", str(moved), "--json", str(tmp_path / "there.json"))
    assert there.returncode == 0 and "warning" not in there.stderr, there.stderr
    assert json.loads((tmp_path / "there.json").read_text())["new"] == json.loads(
        (tmp_path / "here.json").read_text())["new"]
    # a bare .mcap file of the bag (no metadata.yaml): its own metadata record carries the files
    bare = tmp_path / "bare.mcap"
    shutil.copy(next(run_bag.glob("*.mcap")), bare)
    assert open_bag(bare).embedded == embedded
    png = tmp_path / "bare.png"
    assert hydro("plot", str(bare), "-o", str(png)).returncode == 0 and png.is_file()
    # identify reads it too, and refuses half a second of impact: too little to identify from
    short = hydro("identify", str(moved))
    assert short.returncode == 2 and "nothing identified" in short.stderr, short.stderr
    assert "Traceback" not in short.stderr and len(short.stderr.strip().splitlines()) == 1


@pytest.mark.slow                  # five hydro processes
def test_evaluate_and_plot_a_bag_without_truth(run_bag, tmp_path):
    """A real keel has no truth topic: compare with the measurements and the run's estimate."""
    bag = _copy_without(run_bag, tmp_path / "keel", "/truth")
    out = hydro("evaluate", str(bag), "--json", str(tmp_path / "e.json"))
    assert out.returncode == 0, out.stderr
    assert f"no truth in '{bag}'" in out.stdout
    report = json.loads((tmp_path / "e.json").read_text())
    assert report["truth"] is False and report["steps"] > 400
    # the same observer offline gives what the run published: nothing between them
    between = report["new_minus_recorded"]
    assert between["rms_disturbance_error_Nm"] < 1e-6 and between["rms_angle_error_rad"] < 1e-12
    # its innovations: within a few encoder noise levels (2e-5 rad) of the measured angle
    assert 0.0 < report["new"]["rms_angle_error_rad"] < 1e-4
    png = tmp_path / "keel.png"
    res = hydro("plot", str(bag), "-o", str(png))
    assert res.returncode == 0 and png.read_bytes()[:4] == b"\x89PNG", res.stderr
    # recorded by `hydro record` on a real keel: no scenario; identify needs the nominal geometry
    plain = _copy_without(run_bag, tmp_path / "plain", "/truth", scenario=False)
    res = hydro("identify", str(plain))
    assert res.returncode == 2 and "carries no scenario: give --nominal" in res.stderr, res.stderr
    res = hydro("identify", str(plain), "--nominal", "keel_vo70")
    # the control period from the stamps, the measurements read: half a second is too little
    assert res.returncode == 2 and "needs at least 2 s of motion" in res.stderr, res.stderr
