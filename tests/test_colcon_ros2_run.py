"""Build ros_ws with colcon and start every node executable exactly as `ros2 run` finds it.

ros2 run resolves ``<pkg> <exe>`` as ament_index_python.get_package_prefix(pkg), then
exactly one executable file named <exe> under ``<prefix>/lib/<pkg>/``. This test does the
same in the environment that ``. install/setup.sh`` gives, starts each one with
``--ros-args``, waits until its node is on the graph, and stops it with SIGINT (exit 0).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from hydro_testing import spin_until

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent

# (package, executable, node name it brings up); grows as the nodes land
EXECUTABLES = [
    ("hydro_plant", "plant_node", "plant"),
    ("hydro_observer", "bilinear_observer", "bilinear_observer"),
    ("hydro_observer", "nec_observer", "nec_observer"),
    ("hydro_controller", "nec_controller", "nec_controller"),
    ("hydro_controller", "trajectory_node", "trajectory_node"),
    ("hydro_bringup", "fault_injector", "fault_injector"),
]


@pytest.fixture(scope="module")
def workspace_env(tmp_path_factory):
    """colcon build of ros_ws into a temporary base; the environment its setup.sh gives."""
    base = tmp_path_factory.mktemp("colcon")
    build = subprocess.run(
        [str(VENV_BIN / "colcon"), "--log-base", str(base / "log"), "build", "--base-paths", str(REPO / "ros_ws" / "src"),
         "--build-base", str(base / "build"), "--install-base", str(base / "install"),
         "--event-handlers", "console_direct-"],
        cwd=base, capture_output=True, text=True, timeout=300,
        env={**os.environ, "PATH": f"{VENV_BIN}:{os.environ['PATH']}"})
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    dumped = subprocess.run(["sh", "-c", f". {base}/install/setup.sh >/dev/null && env -0"],
                            capture_output=True, timeout=60, check=True,
                            env={**os.environ, "PATH": f"{VENV_BIN}:{os.environ['PATH']}"})
    env = dict(item.split("=", 1) for item in dumped.stdout.decode().split("\0") if "=" in item)
    return base / "install", env


def resolve_like_ros2_run(env: dict, package: str, executable: str) -> Path:
    prefix = subprocess.run(
        [sys.executable, "-c", f"from ament_index_python.packages import get_package_prefix as g; print(g({package!r}))"],
        env=env, capture_output=True, text=True, check=True, timeout=30).stdout.strip()
    lib = Path(prefix) / "lib" / package
    found = [p for p in lib.rglob(executable) if p.is_file() and os.access(p, os.X_OK)]
    assert len(found) == 1, f"ros2 run needs exactly one executable {executable!r} under {lib}, found {found}"
    return found[0]


@pytest.mark.slow                  # a colcon build of ros_ws, ~12 s
def test_every_package_is_in_the_ament_index(workspace_env):
    install, env = workspace_env
    for package in ("hydro_common", "hydro_ros", "hydro_plant", "hydro_observer", "hydro_controller",
                    "hydro_bringup"):
        marker = install / package / "share" / "ament_index" / "resource_index" / "packages" / package
        assert marker.is_file(), marker
        assert (install / package / "share" / package / "package.xml").is_file()


@pytest.mark.dds
def test_ros2_run_starts_every_node_and_sigint_stops_it(workspace_env, ros_node):
    """Every executable, resolved as `ros2 run` does, started at once (one by one this took a
    minute of the test run): each node comes up on the graph, and SIGINT ends each with exit 0."""
    install, env = workspace_env
    procs = {}
    try:
        for package, executable, _ in EXECUTABLES:
            path = resolve_like_ros2_run(env, package, executable)
            assert str(path).startswith(str(install)), path
            name = f"{executable}_colcon_check"               # unique: two executables bring up 'plant'
            assert name not in procs
            procs[name] = (path, subprocess.Popen(
                [str(path), "--ros-args", "-r", f"__node:={name}"], env=env,
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
        spin_until(ros_node, lambda: set(procs) <= set(ros_node.get_node_names()), 120.0,
                   f"nodes {sorted(set(procs) - set(ros_node.get_node_names()))}")
        for _, proc in procs.values():
            proc.send_signal(signal.SIGINT)
        # a node obeys SIGINT once it is built, and a colcon install's nodes compile their numba
        # kernels afresh (the cache knows the modules by path): five at once on a loaded machine
        # took over 30 s (2026-12-22)
        for path, proc in procs.values():
            out, _ = proc.communicate(timeout=180)
            assert proc.returncode == 0, (path, out)
            assert "Traceback" not in out, (path, out)
    finally:
        for _, proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def test_bringup_installs_the_hydro_command(workspace_env):
    _, env = workspace_env
    path = resolve_like_ros2_run(env, "hydro_bringup", "hydro")
    out = subprocess.run([str(path), "--help"], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "bilinearize" in out.stdout
