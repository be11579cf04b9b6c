"""Shared test set-up: an isolated DDS domain per test run, the rclpy node fixture, the dds-mark check.

Helpers that tests import (spin_until, the hydro command, process trees) are in hydro_testing/.
"""
from __future__ import annotations

import os

import pytest

# Every test run gets its own domain (unless one is given) and stays on this host.
os.environ["ROS_DOMAIN_ID"] = os.environ.get("HYDRO_TEST_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(__file__), ".venv", "numba_cache"))


def pytest_collection_modifyitems(config, items):
    """The ros_node fixture talks DDS: a test that takes it and is not marked dds would slip into make test-fast."""
    unmarked = [item.nodeid for item in items
                if "ros_node" in getattr(item, "fixturenames", ()) and item.get_closest_marker("dds") is None]
    if unmarked:
        raise pytest.UsageError("tests that take ros_node must be marked dds: " + ", ".join(unmarked))


@pytest.fixture(scope="session")
def ros_node():
    """One rclpy node for the test process, in the test run's domain."""
    import rclpy

    rclpy.init()
    node = rclpy.create_node("hydro_test_probe")
    yield node
    node.destroy_node()
    rclpy.shutdown()
