"""The Fast DDS profile hydro launch gives the processes it starts (config/fastdds_writers.xml)."""
from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from hydro_bringup.launch.processes import DDS_PROFILE, dds_profile_env

NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


def test_the_suite_profile_is_given_in_lockstep_unless_the_user_set_one():
    assert dds_profile_env({}, "lockstep") == {"FASTRTPS_DEFAULT_PROFILES_FILE": str(DDS_PROFILE)}
    assert dds_profile_env({"FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml"}, "lockstep") == {}
    assert dds_profile_env({"FASTDDS_DEFAULT_PROFILES_FILE": "/mine.xml"}, "lockstep") == {}
    # realtime keeps Fast DDS's 3 s: a stale sample repaired sooner after a link break would be
    # acted on (tests/test_multi_host.py's realtime break failed with 0.1 s)
    assert dds_profile_env({}, "realtime") == {}


def test_the_profile_is_the_default_writer_with_a_heartbeat_of_a_tenth_of_a_second():
    root = ET.parse(DDS_PROFILE).getroot()
    (writer,) = root.iter(f"{NS}data_writer")
    assert writer.get("is_default_profile") == "true"
    period = writer.find(f"{NS}times/{NS}heartbeatPeriod")
    seconds = int(period.find(f"{NS}sec").text) + int(period.find(f"{NS}nanosec").text) * 1e-9
    assert seconds == pytest.approx(0.1)
    # nothing but the writers' timing: no participant, transport or QoS profile
    assert [child.tag for child in root.find(f"{NS}profiles")] == [f"{NS}data_writer"]


CHECK = """
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("profile_check")
node.create_publisher(String, "profile_check", 10)
node.destroy_node()
rclpy.shutdown()
print("made a publisher")
"""


@pytest.mark.dds                   # a context and a publisher on the test's domain
@pytest.mark.parametrize("profile, loads", [(DDS_PROFILE, True), ("broken", False)])
def test_fast_dds_loads_the_profile_without_an_error(profile, loads, tmp_path):
    if profile == "broken":                           # the check can fail: a file it cannot parse
        profile = tmp_path / "broken.xml"
        profile.write_text("<dds><profiles><data_writer")

    out = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True,
                         timeout=60, env={**os.environ, "FASTRTPS_DEFAULT_PROFILES_FILE":
                                          str(profile)})
    assert out.returncode == 0 and "made a publisher" in out.stdout, out.stderr
    assert ("XMLPARSER" not in out.stdout + out.stderr) == loads, out.stderr
