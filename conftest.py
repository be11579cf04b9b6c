"""
Shared test set-up: a DDS domain per test run, the rclpy node, the dds mark, the linters' cwd.

Helpers that tests import (spin_until, the hydro command, process trees) are in hydro_testing/.
"""
from __future__ import annotations

import itertools
import os
import sys
import zlib

import pytest


def _test_domain() -> int:
    """
    Return this test process's ROS domain: the run's own (HYDRO_TEST_DOMAIN_ID, else one drawn
    from the run), two apart per pytest-xdist worker, so that workers running DDS tests side by
    side never meet (a test may use its domain + 1 as "another domain").
    """
    given = os.environ.get("HYDRO_TEST_DOMAIN_ID")
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID", str(os.getpid()))
    base = int(given) if given else 100 + int(zlib.crc32(run.encode()) % 50) * 2
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    return (base + 2 * int(worker.removeprefix("gw") or 0)) % 233


# Every test run gets its own domain (unless one is given) and stays on this host.
os.environ["ROS_DOMAIN_ID"] = str(_test_domain())
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# Each launch looks at its domain 1 s, not 4, before its nodes join: no earlier run left a node
# on this one (every test stops what it starts); the tests of that look pass --discovery-wait 4
os.environ.setdefault("HYDRO_DISCOVERY_WAIT", "1")
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(__file__), ".venv", "numba_cache"))


def pytest_collect_file(file_path, parent):
    """
    Import each package's test_flake8.py and test_pep257.py afresh in one run over all packages.

    They share their names, as in every ROS 2 package (colcon test runs each package on its
    own); without a package around them, pytest would take the second for the first and stop.
    """
    if file_path.suffix == ".py" and file_path.stem in ("test_flake8", "test_pep257"):
        sys.modules.pop(file_path.stem, None)


def pytest_collection_modifyitems(config, items):
    """
    Refuse a test that takes ros_node (DDS) unmarked dds, or marked realtime but not dds: it
    would slip into make test-fast. Then order the run for make test's workers: the DDS tests
    and the slow ones first, taken in turn, the rest last (a long test left for the end holds
    the run up); the tests that share a module-scoped fixture (one suite launch, one recorded bag) on one
    worker (an xdist_group of their module, for --dist loadgroup), so it is made once.
    """
    unmarked = [item.nodeid for item in items if "ros_node" in getattr(item, "fixturenames", ())
                and item.get_closest_marker("dds") is None]
    unmarked += [item.nodeid for item in items if item.get_closest_marker("realtime") is not None
                 and item.get_closest_marker("dds") is None]
    if unmarked:
        raise pytest.UsageError("tests that take ros_node or are marked realtime must be marked "
                                "dds: " + ", ".join(unmarked))
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        shared = info is not None and any(
            d.scope == "module" for defs in info.name2fixturedefs.values() for d in defs
            if d.baseid and item.nodeid.startswith(d.baseid) and "::" not in d.baseid)
        if shared:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
    dds = [item for item in items if item.get_closest_marker("dds") is not None]
    slow = [item for item in items if item.get_closest_marker("slow") is not None
            and item.get_closest_marker("dds") is None]
    rest = [item for item in items if item.get_closest_marker("slow") is None
            and item.get_closest_marker("dds") is None]
    # a DDS test, then a slow one: a launch (which waits on discovery as much as it computes)
    # beside a simulation keeps both cores busy
    paired = [item for pair in itertools.zip_longest(dds, slow) for item in pair if item is not None]
    items[:] = paired + rest


@pytest.fixture(scope="session")
def ros_node():
    """One rclpy node for the test process, in the test run's domain."""
    import rclpy

    rclpy.init()
    node = rclpy.create_node("hydro_test_probe")
    yield node
    node.destroy_node()
    rclpy.shutdown()


@pytest.fixture(autouse=True)
def _linters_run_in_their_package(request, monkeypatch):
    """Run the ament linter tests, which check ".", in their package's directory, as colcon test does."""
    if request.node.get_closest_marker("linter") is not None:
        monkeypatch.chdir(request.path.parent.parent)
