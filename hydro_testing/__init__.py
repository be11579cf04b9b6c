"""
Helpers shared by the hydro tests.

Waiting on ROS events, running the hydro command, walking process trees. Importable from every
package's test/ and from tests/, also under colcon test: pytest.ini puts the repository root on
sys.path. Fixtures and the environment stay in conftest.py.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["spin_until", "hydro", "start_hydro", "descendants", "alive", "executable", "swap_bound"]


def spin_until(node, predicate, timeout: float, what: str):
    """Spin `node` until predicate() is truthy; fail naming `what` after `timeout` s."""
    import rclpy

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        rclpy.spin_once(node, timeout_sec=0.05)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


def hydro(*args: str, timeout: float = 300,
          env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """
    Run `hydro ARGS...` (this interpreter's hydro_bringup.cli) to its end, output as text.

    `env`: variables set for it on top of this process's environment.
    """
    return subprocess.run([sys.executable, "-m", "hydro_bringup.cli", *args],
                          capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **env} if env else None)


def start_hydro(*args: str, **kw) -> subprocess.Popen:
    """Start `hydro ARGS...` in the background, stdout and stderr piped as text."""
    return subprocess.Popen([sys.executable, "-m", "hydro_bringup.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def interrupt(proc: subprocess.Popen, timeout: float = 120) -> tuple[str, str]:
    """Send a started process SIGINT (Ctrl-C); return its (stdout, stderr), killed if it hangs."""
    import signal

    try:
        proc.send_signal(signal.SIGINT)
        return proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def descendants(pid: int) -> set[int]:
    """Return every live process whose parent chain leads to pid."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
                parents[int(entry.name)] = int(fields[1])
            except (OSError, IndexError, ValueError):
                pass
    found, frontier = set(), {pid}
    while frontier:
        children = {p for p, parent in parents.items() if parent in frontier} - found
        found |= children
        frontier = children
    return found


def alive(pid: int) -> bool:
    """Tell whether pid runs (a zombie, exited but not yet reaped, does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        return state != "Z"
    except OSError:
        return False


def executable(pid: int) -> str:
    """Return the program a process runs: its first argument, or a python interpreter's script."""
    try:
        args = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return ""
    first = args[0].decode(errors="replace")
    if "python" in Path(first).name and len(args) > 1:
        return args[1].decode(errors="replace")
    return first


def swap_bound(scenario_name: str, swap_on: float, swap_off: float) -> float:
    """sup over [swap_on, swap_off] and the joints of the torque-equivalent difference of the two
    observers, |dq| + 2/w_c |dw| + |dn| / (M0_j w_c^2) [rad], on the offline loop driven by the first."""
    import numpy as np

    from hydro_controller.laws import ControlLaw
    from hydro_controller.trajectory import joint_references, references_at
    from hydro_observer.factory import make_observers, observe
    from hydro_plant.plant import HydrostaticPlant
    from hydro_plant.scenario import resolve

    sc = resolve(scenario_name)
    plant, law = HydrostaticPlant.for_scenario(sc), ControlLaw("nec", sc)
    refs = joint_references(sc)
    a, b = make_observers("bilinear", sc), make_observers("nec", sc)
    wc, m0 = sc.controller["controller_bandwidth"], sc.nominal_inertias
    volts, worst = np.zeros(sc.axes), 0.0
    for k in range(int(round(swap_off / sc.control_period))):
        ms = plant.measure()
        readings = sc.nominal.readings([m.angle for m in ms], [m.speed for m in ms], [m.motor_torque for m in ms])
        ea = [observe(o, r, v) for o, r, v in zip(a, readings, volts)]
        eb = [observe(o, r, v) for o, r, v in zip(b, readings, volts)]
        if k * sc.control_period >= swap_on:
            for j in range(sc.axes):
                d = (abs(ea[j].angle - eb[j].angle) + 2 / wc * abs(ea[j].speed - eb[j].speed)
                     + abs(ea[j].disturbance - eb[j].disturbance) / (m0[j] * wc * wc))
                worst = max(worst, d)
        volts = np.array([c.volts for c in law.commands(readings, ea, references_at(refs, plant.time),
                                                       plant.measured_heel())])
        plant.step(volts)
    return worst
