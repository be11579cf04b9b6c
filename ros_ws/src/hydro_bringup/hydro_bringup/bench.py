"""Benchmarks of the hydro suite (`make bench`): each figure with its reference, measured in one run.

Absolute times on shared machines are noisy, so every line is a ratio against a
reference measured in the same process, right before or after. Results are printed
and written to docs/benchmarks.md with the machine's description and the date.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import time
from pathlib import Path
from typing import Callable

import numpy as np

def plant_speed(sim_seconds: float = 20.0, reference_seconds: float = 0.5) -> dict:
    """Plant steps per wall second at 1 kHz control against solve_ivp once per control period."""
    from scipy.integrate import solve_ivp

    from hydro_plant import dynamics as dyn
    from hydro_plant import parameters
    from hydro_plant.plant import HydrostaticDrive

    params = parameters.load("keel_vo70")
    volts = lambda t: 3.0 * np.sign(np.sin(2 * np.pi * t / 4.0))  # noqa: E731  valve reversals every 2 s

    def ours() -> float:
        plant = HydrostaticDrive(params, sensor_noise=False)
        plant.step(0.0)                                   # compile outside the timing
        plant = HydrostaticDrive(params, sensor_noise=False)
        n = int(sim_seconds / plant.control_period)
        start = time.perf_counter()
        for _ in range(n):
            plant.step(volts(plant.time))
        return n / (time.perf_counter() - start)

    def reference() -> float:
        plant = HydrostaticDrive(params, sensor_noise=False)
        c, heel, imp, dt = plant.constants, plant.heel, plant.impacts, plant.control_period
        dx = np.empty(6)

        def f(t, x, u):
            dyn.rhs(x, u, t, c, heel, imp, dx)
            return dx.copy()

        x, n = plant.state.copy(), int(reference_seconds / dt)
        start = time.perf_counter()
        for k in range(n):
            x = solve_ivp(f, (k * dt, (k + 1) * dt), x, args=(volts(k * dt),)).y[:, -1]
        return n / (time.perf_counter() - start)

    steps_per_s = ours()
    ref_per_s = reference()
    return {"figure": "plant: control steps per wall second at 1 kHz (keel_vo70)",
            "value": steps_per_s, "unit": "steps/s", "reference": ref_per_s,
            "reference_name": "solve_ivp (RK45) once per control period, same RHS",
            "ratio": steps_per_s / ref_per_s,
            "note": f"{steps_per_s / 1000.0:.0f} simulated seconds per wall second"}


def recorder_rate(messages: int = 4000, rates: tuple[int, ...] = (1000, 2000, 4000, 8000, 16000, 32000, 64000)) -> dict:
    """The highest paced message rate the recorder takes with zero loss (JointState, one topic per
    rate, publisher reliable keep-last 1000 like the suite's), against a bare rosbags write loop."""
    import os
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    import rclpy
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from hydro_plant import ros_interface as ri

    from .bag.writer import recorded_counts

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    tmp = Path(tempfile.mkdtemp(prefix="hydro_bench_"))
    msg = ri.joint_state(ri.stamp_of_step(1, 1e-3), 0.1, 0.2, 0.3)
    data = serialize_message(msg)
    typestore = get_typestore(Stores.ROS2_JAZZY)
    start = time.perf_counter()
    with Writer(tmp / "ref", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/bench", "sensor_msgs/msg/JointState", typestore=typestore)
        for i in range(messages * 5):
            w.write(conn, i, data)
    reference = messages * 5 / (time.perf_counter() - start)

    topics = [f"/bench_{r}" for r in rates]
    rec = subprocess.Popen([sys.executable, "-m", "hydro_bringup.cli", "record", "-o", str(tmp / "rec"), *topics,
                            "--flush-period", "0.05"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init(args=["bench"])
    node = rclpy.create_node("hydro_bench_publisher")

    def recorded(topic: str) -> int:
        return recorded_counts(tmp / "rec").get(topic, 0)

    best, results = 0.0, []
    try:
        for rate, topic in zip(rates, topics):
            pub = node.create_publisher(type(msg), topic, ri.LOOP_QOS)
            deadline = time.monotonic() + 30
            while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            t0 = time.perf_counter()
            for i in range(messages):
                while time.perf_counter() < t0 + i / rate:
                    pass
                pub.publish(msg)
            achieved = messages / (time.perf_counter() - t0)
            settle = time.monotonic() + 5.0
            while recorded(topic) < messages and time.monotonic() < settle:
                time.sleep(0.01)
            got = recorded(topic)
            results.append(f"{rate}/s: {got}/{messages}")
            if got == messages:
                best = max(best, achieved)
            else:
                break
    finally:
        rec.send_signal(2)
        rec.wait(timeout=60)
        node.destroy_node()
        rclpy.shutdown()
    return {"figure": "recorder: highest paced rate with zero loss (JointState)", "value": best, "unit": "msg/s",
            "reference": reference, "reference_name": "bare rosbags MCAP write loop, same bytes",
            "ratio": best / reference, "note": "; ".join(results)}


BENCHMARKS: dict[str, Callable[[], dict]] = {"plant": plant_speed, "recorder": recorder_rate}


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()} {platform.release()}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hydro_bringup.bench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", metavar="NAME",
                        help=f"benchmarks to run (default all: {', '.join(BENCHMARKS)})")
    parser.add_argument("--output", default=str(Path.cwd() / "docs" / "benchmarks.md"),
                        help="markdown file to write (default docs/benchmarks.md)")
    args = parser.parse_args(argv)
    unknown = [n for n in args.names if n not in BENCHMARKS]
    if unknown:
        parser.error(f"unknown benchmark(s) {', '.join(unknown)}; known: {', '.join(BENCHMARKS)}")
    rows = []
    for name in args.names or list(BENCHMARKS):
        r = BENCHMARKS[name]()
        rows.append(r)
        print(f"{r['figure']}: {r['value']:.4g} {r['unit']}; reference ({r['reference_name']}): "
              f"{r['reference']:.4g} {r['unit']}; ratio {r['ratio']:.3g}x  [{r['note']}]", flush=True)
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    lines = ["# Benchmarks", "", f"Measured {datetime.date.today().isoformat()} on {machine()}.",
             "Each figure is a ratio against a reference measured in the same run (`make bench`).", "",
             "| figure | value | reference | ratio |", "| --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['figure']} | {r['value']:.4g} {r['unit']} ({r['note']}) | "
                     f"{r['reference']:.4g} {r['unit']}: {r['reference_name']} | {r['ratio']:.3g}x |")
    out.write_text("\n".join(lines) + "\n")
    print(f"written to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
