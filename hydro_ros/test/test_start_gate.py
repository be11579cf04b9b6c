"""A process started by hydro launch waits for the start gate before it touches ROS."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

WAITER = """
from hydro_ros.node_runner import install_stop_handlers, wait_for_start_gate
install_stop_handlers()          # as wait_for_start_gate does: the test may signal from here on
print("loaded", flush=True)
print("passed" if wait_for_start_gate() else "refused", flush=True)
"""


def _start(env: dict) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", WAITER], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, **env})


def test_without_the_variable_a_node_starts_at_once():
    env = dict(os.environ)
    env.pop("HYDRO_START_GATE", None)
    out = subprocess.run([sys.executable, "-c", WAITER], capture_output=True, text=True,
                         env=env, timeout=60).stdout
    assert out.split() == ["loaded", "passed"]


def test_the_process_waits_for_the_gate_file_and_goes_on_when_it_appears(tmp_path):
    gate = tmp_path / "start_gate"
    proc = _start({"HYDRO_START_GATE": str(gate)})
    try:
        assert proc.stdout.readline().strip() == "loaded"
        time.sleep(0.5)       # the gate is not there: it must still be waiting
        assert proc.poll() is None
        gate.touch()
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert out.split() == ["passed"] and proc.returncode == 0


def test_sigint_or_sigterm_before_the_gate_ends_it_quietly(tmp_path):
    for sig in (signal.SIGINT, signal.SIGTERM):
        proc = _start({"HYDRO_START_GATE": str(tmp_path / "never")})
        try:
            assert proc.stdout.readline().strip() == "loaded"
            proc.send_signal(sig)
            out, _ = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert out.split() == ["refused"] and proc.returncode == 0, sig
