"""
Benchmarks of the hydro suite (`make bench`): each figure with its reference, measured in one run.

Absolute times on shared machines are noisy, so every line is a ratio against a
reference measured in the same process, right before or after. Results are printed
and written to docs/benchmarks.md with the machine's description and the date.
"""
from __future__ import annotations

import argparse
import datetime
import json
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
    from hydro_plant.plant import keel_plant

    params = parameters.load("keel_vo70")
    # valve reversals every 2 s
    volts = lambda t: 3.0 * np.sign(np.sin(2 * np.pi * t / 4.0))  # noqa: E731

    def ours() -> float:
        plant = keel_plant(params, sensor_noise=False)
        plant.step(0.0)                                   # compile outside the timing
        plant = keel_plant(params, sensor_noise=False)
        n = int(sim_seconds / plant.control_period)
        start = time.perf_counter()
        for _ in range(n):
            plant.step(volts(plant.time))
        return n / (time.perf_counter() - start)

    def reference() -> float:
        plant = keel_plant(params, sensor_noise=False)
        c, heel, imp, dt = plant.constants[0], plant.heel, plant.impacts, plant.control_period
        dx = np.empty(6)

        def f(t, x, u):
            dyn.rhs(x, u, t, c, heel, imp, plant.sea, dx)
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


def recorder_rate(messages: int = 4000,
                  rates: tuple[int, ...] = (1000, 2000, 4000, 8000, 16000, 32000, 64000)) -> dict:
    """
    Measure the highest paced message rate the recorder takes with zero loss.

    JointState, one topic per rate, publisher reliable keep-last 1000 like the suite's; against a
    bare rosbags write loop.
    """
    import os
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    import rclpy
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from hydro_ros import ros_interface as ri

    from hydro_bringup.bag.metadata import recorded_counts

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
    rec = subprocess.Popen([sys.executable, "-m", "hydro_bringup.cli", "record", "-o",
                            str(tmp / "rec"), *topics, "--flush-period", "0.05"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init(args=["bench"])
    node = rclpy.create_node("hydro_bench_publisher")

    def recorded(topic: str) -> int:
        return recorded_counts(tmp / "rec").get(topic, 0)

    best, results = 0.0, []
    try:
        for rate, topic in zip(rates, topics):
            pub = node.create_publisher(type(msg), topic, ri.LOOP_PUBLISHER_QOS)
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
    return {"figure": "recorder: highest paced rate with zero loss (JointState)", "value": best,
            "unit": "msg/s",
            "reference": reference, "reference_name": "bare rosbags MCAP write loop, same bytes",
            "ratio": best / reference, "note": "; ".join(results)}


RING_NODE = """
import sys, time, rclpy
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
from std_msgs.msg import Float64
role, n = sys.argv[1], int(sys.argv[2])
inp, out = {"plant": ("ring_c", "ring_a"), "observer": ("ring_a", "ring_b"),
            "controller": ("ring_b", "ring_c")}[role]
rclpy.init(args=["ring"])
node = rclpy.create_node("ring_" + role)
qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                 reliability=ReliabilityPolicy.RELIABLE)
pub = node.create_publisher(Float64, out, qos)
state = {"k": 0, "t0": None, "done": False}
def on(msg):
    if role != "plant":
        pub.publish(msg)                   # one hop: pass it on
    # one token goes round; a duplicate start token is ignored
    elif msg.data == state["k"]:
        state["k"] += 1
        if state["k"] == 1:
            state["t0"] = time.perf_counter()
        if state["k"] > n:
            print(n / (time.perf_counter() - state["t0"]), flush=True)
            state["done"] = True
        else:
            pub.publish(Float64(data=float(state["k"])))
node.create_subscription(Float64, inp, on, qos)
ex = EventsExecutor(); ex.add_node(node)
if role != "plant":
    try:
        while True:                        # until the benchmark stops it
            ex.spin_once(timeout_sec=0.5)
    except BaseException:
        sys.exit(0)
while pub.get_subscription_count() == 0 or node.count_publishers(inp) == 0:
    ex.spin_once(timeout_sec=0.05)
while state["k"] == 0:                     # until the ring is closed end to end
    pub.publish(Float64(data=0.0))
    deadline = time.monotonic() + 0.5
    while state["k"] == 0 and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
while not state["done"]:
    ex.spin_once(timeout_sec=0.5)
"""


def ring_loop(trips: int = 3000) -> dict:
    """Measure round trips per second of a bare rclpy ring: 3 processes passing a Float64."""
    import subprocess
    import sys

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    ring = [subprocess.Popen([sys.executable, "-c", RING_NODE, role, str(trips)],
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
            for role in ("observer", "controller", "plant")]
    load = os.getloadavg()[0]
    try:
        out, _ = ring[2].communicate(timeout=300)
        ring_per_s = float(out.strip().splitlines()[-1])
    finally:
        for p in ring:
            if p.poll() is None:
                p.terminate()
                p.wait(timeout=10)
    return {"figure": "bare rclpy ring of 3 processes passing a Float64 (EventsExecutor)",
            "value": ring_per_s, "unit": "round trips/s", "reference": 1000.0,
            "reference_name": "1 kHz", "ratio": ring_per_s / 1000.0,
            "note": f"{trips} round trips; load {load:.2f}"}


def _cpu_note(result) -> str:
    """Return CPU time per step of every process of a suite run [us], and their sum."""
    cpu = result.cpu_per_step_s
    return (", ".join(f"{name} {1e6 * s:.0f}" for name, s in cpu.items())
            + f"; sum {1e6 * sum(cpu.values()):.0f} us CPU/step")


def _arrangements() -> list[tuple[str, str]]:
    """Return (label, --compose) of the arrangements measured: alone, the plant alone, default."""
    from hydro_bringup.launch.run import DEFAULT_COMPOSE

    return [("5 processes", "none"),
            ("2 processes (the plant alone)", "trajectory+controller+observers"),
            (f"default, 1 process ({DEFAULT_COMPOSE})", DEFAULT_COMPOSE)]


def dds_loop(duration: float = 3.0,
             arrangements: list[tuple[str, str]] | None = None) -> list[dict]:
    """
    Measure the lockstep steps per second of the node suite against its skeleton.

    The suite (plant, both observers, controller, trajectory node; no recorder) as `hydro launch`
    runs it, in each arrangement (`arrangements`: (label, --compose); default
    `_arrangements()`); the skeleton (hydro_bringup.bench.skeleton): the same nodes, topics,
    types, QoS and fan-out per step doing no work, in the same processes, with the same monitor.
    """
    from hydro_plant.scenario import resolve

    from hydro_bringup.launch.run import SuiteConfig, parse_compose, run_suite

    from .skeleton import NODE_CLASSES

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rows = []
    steps = int(round(duration / 1e-3))
    for label, arrangement in arrangements or _arrangements():
        runs = {}
        for skeleton in (False, True):
            load = os.getloadavg()[0]
            result = run_suite(SuiteConfig(scenario=resolve("nominal"), duration=duration,
                                           compose=parse_compose(arrangement),
                                           node_classes=NODE_CLASSES if skeleton else {}))
            runs[skeleton] = (steps / result.loop_time_s, result, load)
        (suite_rate, suite, load), (skeleton_rate, skeleton, skeleton_load) = (runs[False],
                                                                               runs[True])
        rows.append({"figure": f"DDS loop, lockstep, nominal, {label}: steps per second",
                     "value": suite_rate, "unit": "steps/s", "reference": skeleton_rate,
                     "reference_name": "the suite's skeleton (same topics, types and fan-out, no "
                                       "work) in the same processes",
                     "ratio": suite_rate / skeleton_rate,
                     "note": f"{duration:g} s simulated in {suite.loop_time_s:.2f} s "
                             f"({duration / suite.loop_time_s:.2f}x real time); CPU per step "
                             f"[us]: {_cpu_note(suite)}; skeleton: {_cpu_note(skeleton)}; load "
                             f"{load:.2f} / {skeleton_load:.2f}"})
    return rows


def executors(duration: float = 3.0) -> dict:
    """Lockstep steps per second of the suite in one process: EventsExecutor against the single."""
    from hydro_plant.scenario import resolve

    from hydro_bringup.launch.run import SuiteConfig, parse_compose, run_suite

    rates, loads = {}, {}
    before = os.environ.get("HYDRO_EXECUTOR")
    try:
        for kind in ("events", "single"):
            os.environ["HYDRO_EXECUTOR"] = kind          # the containers inherit it
            loads[kind] = os.getloadavg()[0]
            result = run_suite(SuiteConfig(scenario=resolve("nominal"), duration=duration,
                                           compose=parse_compose("all")))
            rates[kind] = int(round(duration / 1e-3)) / result.loop_time_s
    finally:
        if before is None:
            os.environ.pop("HYDRO_EXECUTOR", None)
        else:
            os.environ["HYDRO_EXECUTOR"] = before
    return {"figure": "executor: lockstep steps per second, the suite in one process, "
            "EventsExecutor", "value": rates["events"], "unit": "steps/s",
            "reference": rates["single"], "reference_name": "SingleThreadedExecutor",
            "ratio": rates["events"] / rates["single"],
            "note": f"load {loads['events']:.2f} / {loads['single']:.2f}"}


WATCHER = """
import os, sys, time
from hydro_bringup.live.foxglove_client import FoxgloveClient
os.nice(int(sys.argv[2]))
wanted = set(sys.argv[3:])
client = FoxgloveClient(sys.argv[1], timeout=120)
subscribed = set()
while not client.closed:
    with client.condition:
        new = sorted({c["topic"] for c in client.channels.values()
                      if not wanted or c["topic"] in wanted} - subscribed)
        client.messages.clear()
    if new:
        client.subscribe(new)
        subscribed.update(new)
    time.sleep(0.1)
"""


# the benchmark's client runs below the loop's priority, as the live view does (its default
# `nice`); the Foxglove app of a user runs on the user's machine, not on the loop's cores
CLIENT_NICE = 10


def _watch_every_topic(url: str, niceness: int, topics: list[str]):
    """
    Start a Foxglove-protocol client process that subscribes to `topics` of `url` (all: []).

    Its own process, as the Foxglove app is (on the same cores here); it ends when the server
    closes.
    """
    import subprocess
    import sys

    return subprocess.Popen([sys.executable, "-c", WATCHER, url, str(niceness), *topics],
                            stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def _layout_topics() -> list[str]:
    """Return the topics the shipped Foxglove layout watches (its plots, script, diagnostics)."""
    import re

    layout = json.loads((Path(__file__).parents[1] / "config"
                         / "foxglove_layout.json").read_text())
    scripts = [s["sourceCode"] for s in layout["userNodes"].values()]
    outputs = {re.search(r'output = "([^"]+)"', code).group(1) for code in scripts}
    topics = {re.match(r"/[a-z_/]+", path["value"]).group(0).rstrip("/")
              for panel in layout["configById"].values() for path in panel.get("paths", [])}
    for code in scripts:
        inputs = re.search(r"inputs = \[([^\]]*)\]", code).group(1)
        topics |= set(re.findall(r'"(/[a-z_/]+)"', inputs))
    return sorted((topics - outputs) | {"/diagnostics"})


def foxglove_live(duration: float = 3.0, rounds: int = 2) -> list[dict]:
    """
    Lockstep steps per second of the suite with the live view: a client connected or not.

    The default arrangement on `nominal`, no recorder; in each round, alternated: the live view
    with a Foxglove-protocol client (hydro_bringup.live.foxglove_client, in this process, on the
    same cores) subscribed to every topic from before the loop starts, the live view with no
    client, and no live view at all. Rates are the rounds' means.
    """
    import socket
    import subprocess

    from hydro_plant.scenario import resolve

    from hydro_bringup.launch.run import SuiteConfig, run_suite

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    steps = int(round(duration / 1e-3))
    layout = _layout_topics()
    rates: dict[str, list[float]] = {"client": [], "layout client": [], "no client": [],
                                     "no live view": []}
    loads: dict[str, list[float]] = {k: [] for k in rates}
    for _ in range(rounds):
        for kind in rates:
            with socket.socket() as probe:
                probe.bind(("127.0.0.1", 0))
                port = probe.getsockname()[1]
            watcher = (_watch_every_topic(f"ws://127.0.0.1:{port}", CLIENT_NICE,
                                          layout if kind == "layout client" else [])
                       if kind.endswith("client") and kind != "no client" else None)
            loads[kind].append(os.getloadavg()[0])
            try:
                result = run_suite(SuiteConfig(
                    scenario=resolve("nominal"), duration=duration,
                    foxglove=None if kind == "no live view" else ("127.0.0.1", port)))
            finally:
                if watcher is not None:
                    try:
                        watcher.wait(timeout=30)
                    except subprocess.TimeoutExpired:
                        watcher.kill()
                        watcher.wait()
            rates[kind].append(steps / result.loop_time_s)
    mean = {k: float(np.mean(v)) for k, v in rates.items()}
    load = {k: f"{np.mean(v):.2f}" for k, v in loads.items()}
    each = "; ".join(f"{k}: " + ", ".join(f"{r:.0f}" for r in v) for k, v in rates.items())
    return [{"figure": "live view (hydro launch --foxglove): lockstep steps per second with a "
                       "Foxglove client subscribed to every topic, nominal, default arrangement",
             "value": mean["client"], "unit": "steps/s", "reference": mean["no client"],
             "reference_name": "the same with the live view and no client, in the same run",
             "ratio": mean["client"] / mean["no client"],
             "note": f"{rounds} rounds of {duration:g} s simulated, alternated, steps/s {each}; "
                     f"load {load['client']} / {load['no client']}"},
            {"figure": "live view: lockstep steps per second with a Foxglove client subscribed to "
                       f"the shipped layout's {len(layout)} topics",
             "value": mean["layout client"], "unit": "steps/s", "reference": mean["no client"],
             "reference_name": "the same with the live view and no client, in the same run",
             "ratio": mean["layout client"] / mean["no client"],
             "note": f"{', '.join(layout)}; load {load['layout client']} / "
                     f"{load['no client']}"},
            {"figure": "live view: lockstep steps per second with the live view and no client",
             "value": mean["no client"], "unit": "steps/s", "reference": mean["no live view"],
             "reference_name": "the suite without the live view, in the same run",
             "ratio": mean["no client"] / mean["no live view"],
             "note": f"{rounds} rounds, alternated; load {load['no client']} / "
                     f"{load['no live view']}"}]


def _solve_ivp_closed_loop_rate(scenario, seconds: float) -> float:
    """
    Measure the control steps per wall second of closed_loop.run's loop under solve_ivp.

    The plant is integrated by solve_ivp (RK45) once per control period instead of the compiled
    RK4.
    """
    from scipy.integrate import solve_ivp

    from hydro_controller.laws import ControlLaw
    from hydro_controller.trajectory import joint_references
    from hydro_observer.factory import make_observers, observe
    from hydro_plant import dynamics as dyn
    from hydro_plant.plant import HydrostaticPlant

    plant = HydrostaticPlant.for_scenario(scenario)
    law, obs = ControlLaw("nec", scenario), make_observers("nec", scenario)[0]
    traj = joint_references(scenario)[0]
    c, heel, imp, dt = plant.constants[0], plant.heel, plant.impacts, plant.control_period
    dx = np.empty(6)

    def f(t, x, u):
        dyn.rhs(x, u, t, c, heel, imp, plant.sea, dx)
        return dx.copy()

    n, volts = int(seconds / dt), 0.0
    start = time.perf_counter()
    for k in range(n):
        r = plant.measure()[0]
        # the IMU's heel, a float: not `heel`, the packed heel section f hands dyn.rhs
        measured_heel = plant.measured_heel()
        m = scenario.nominal.readings([r.angle], [r.speed], [r.motor_torque], measured_heel)
        est = observe(obs, m[0], volts)
        volts = law.commands(m, [est], np.array([traj.sample(k * dt)]), measured_heel)[0].volts
        plant.state = solve_ivp(f, (k * dt, (k + 1) * dt), plant.state, args=(volts,)).y[:, -1]
        plant.steps += 1
        plant.time = plant.steps * dt
    return n / (time.perf_counter() - start)


def offline_sim(duration: float | None = None, reference_seconds: float = 0.5) -> dict:
    """
    Time hydro sim of the mismatch scenario (NEC), `duration` s of it (default: all).

    Simulated seconds per wall second, Python reference loop and compiled loop, against the same
    loop with solve_ivp per period (`reference_seconds` of it).
    """
    import dataclasses

    from hydro_controller import batch
    from hydro_controller.closed_loop import run
    from hydro_plant.scenario import resolve

    sc = resolve("mismatch")
    if duration is not None:
        sc = dataclasses.replace(sc, duration=duration)
    run(sc, "nec", duration=0.1)                              # compile outside the timing
    start = time.perf_counter()
    run(sc, "nec")
    python_rate = sc.duration / (time.perf_counter() - start)
    batch.warm_up(sc, "nec")
    prepared = batch.prepare(sc, "nec")
    start = time.perf_counter()
    batch.figures(prepared)
    compiled_rate = sc.duration / (time.perf_counter() - start)
    reference = _solve_ivp_closed_loop_rate(sc, reference_seconds) * sc.control_period
    return {"figure": "offline closed loop, mismatch, NEC: simulated s per wall s (compiled loop, "
            "hydro sweep)",
            "value": compiled_rate, "unit": "sim s/s", "reference": reference,
            "reference_name": "the same loop with solve_ivp (RK45) once per control period",
            "ratio": compiled_rate / reference,
            "note": f"the Python loop of hydro sim: {python_rate:.1f} sim s/s = "
                    f"{python_rate / reference:.1f}x the reference; compiled {compiled_rate:.0f}x "
                    "real time"}


def sweep_rate(samples: int = 256, one_by_one: int = 4, duration: float | None = None) -> dict:
    """
    Time hydro sweep of mismatch over payload 0.6..1.6 and friction 0.5..3.

    NEC and exact linearisation, `duration` s of each scenario (default: all of it).

    Scenarios per second batched, against closed_loop.run one by one.
    """
    import dataclasses

    from hydro_controller import sweep
    from hydro_controller.closed_loop import run
    from hydro_plant.scenario import resolve

    sc = resolve("mismatch")
    if duration is not None:
        sc = dataclasses.replace(sc, duration=duration)
    ranges = [("payload_factor", 0.6, 1.6), ("friction_factor", 0.5, 3.0)]
    sweep.run(sc, ranges, count=2, seed=1)                   # compile outside the timing
    start = time.perf_counter()
    sweep.run(sc, ranges, count=samples, seed=1)
    batched = samples / (time.perf_counter() - start)
    factors = sweep.samples(ranges, one_by_one, seed=1)
    start = time.perf_counter()
    for row in factors:
        variant = sc.with_truth(payload_factor=float(row[0]), friction_factor=float(row[1]))
        for c in ("nec", "exact_linearization"):
            run(variant, c)
    single = one_by_one / (time.perf_counter() - start)
    return {"figure": f"robustness sweep: {samples} scenarios x 2 controllers, mismatch "
            f"{sc.duration:g} s each",
            "value": batched, "unit": "scenarios/s", "reference": single,
            "reference_name": f"closed_loop.run (hydro sim) one by one, {one_by_one} of the same "
            "scenarios",
            "ratio": batched / single, "note": f"{os.cpu_count()} threads"}


def dask_sweep(samples: int = 32, duration: float = 3.0) -> list[dict]:
    """
    Time the sweep on a Dask LocalCluster of 1 and of 2 worker processes.

    Mismatch, NEC, payload 0.6..1.6 and friction 0.5..3, `duration` s per sample: samples/s
    on 2 workers against 1 (the scaling), and the time per sample on 1 worker against one
    in-process thread (`batch.run_many`, what hydro sweep runs without --scheduler).
    """
    import dataclasses

    from dask.distributed import Client

    from hydro_controller import distributed_sweep, sweep
    from hydro_plant.scenario import resolve

    sc = dataclasses.replace(resolve("mismatch"), duration=duration)
    ranges = [("payload_factor", 0.6, 1.6), ("friction_factor", 0.5, 3.0)]
    names, factors = sweep.plan(ranges, samples, 1, False)
    todo = {"nec": list(range(samples))}
    keep = lambda law, i, fig: None  # noqa: E731
    sweep.run_local(sc, names, factors[:2], {"nec": [0, 1]}, keep, threads=1)  # compile
    start = time.perf_counter()
    sweep.run_local(sc, names, factors, todo, keep, threads=1)
    threads = samples / (time.perf_counter() - start)
    rates = {}
    for workers in (1, 2):
        with distributed_sweep.local_cluster(workers) as cluster, Client(cluster) as client:
            client.wait_for_workers(workers, timeout=120)
            # each worker loads the kernel (numba's cache) outside the timing
            distributed_sweep.run_on(client, sc, names, factors, {"nec": list(range(workers))},
                                     keep, chunk=1)
            start = time.perf_counter()
            distributed_sweep.run_on(client, sc, names, factors, todo, keep)
            rates[workers] = samples / (time.perf_counter() - start)
    overhead_ms = 1e3 * (1 / rates[1] - 1 / threads)
    return [{"figure": f"sweep on Dask: {samples} samples x NEC, mismatch {duration:g} s each, "
             "LocalCluster of 2 workers", "value": rates[2], "unit": "samples/s",
             "reference": rates[1], "reference_name": "the same on 1 worker",
             "ratio": rates[2] / rates[1], "note": f"{os.cpu_count()} cores"},
            {"figure": "sweep on Dask: time per sample on 1 worker", "value": 1 / rates[1],
             "unit": "s", "reference": 1 / threads,
             "reference_name": "in-process, 1 thread (hydro sweep --threads 1)",
             "ratio": threads / rates[1],
             "note": f"Dask's overhead {overhead_ms:.1f} ms per sample"}]


def _realtime_run(scenario, seconds: float, compose: str, recording: bool,
                  node_classes: dict | None = None):
    """Return (the suite's result, the load before) of one realtime run, its bag removed."""
    import shutil
    import tempfile

    from hydro_bringup.launch.run import SuiteConfig, parse_compose, run_suite

    bag = Path(tempfile.mkdtemp(prefix="hydro_bench_")) / "bag"
    load = os.getloadavg()[0]
    try:
        result = run_suite(SuiteConfig(scenario=scenario, mode="realtime", duration=seconds,
                                       compose=parse_compose(compose),
                                       record=bag if recording else None,
                                       node_classes=node_classes or {}))
    finally:
        shutil.rmtree(bag.parent, ignore_errors=True)
    return result, load


def _realtime_target_rows(what: str, diagnostics: dict, note: str) -> list[dict]:
    """Return the rows of late commands (against 1 %) and p99 latency (against 1 ms) of a run."""
    steps = int(diagnostics.get("steps", 0)) or 1
    late = 100 * int(diagnostics.get("late_commands", 0)) / steps
    p99 = float(diagnostics.get("command_latency_p99_ms", "nan"))
    return [{"figure": f"{what}: late commands", "value": late, "unit": "%",
             "reference": 1.0, "reference_name": "the target, 1 % of steps",
             "ratio": late, "note": note},
            {"figure": f"{what}: p99 loop latency (measurement out, command in)",
             "value": p99, "unit": "ms", "reference": 1.0,
             "reference_name": "the target, 1 ms", "ratio": p99, "note": note}]


def realtime(duration: float = 60.0, others: float = 20.0,
             arrangements: list[tuple[str, str]] | None = None) -> list[dict]:
    """
    Realtime at 1 kHz on nominal with recording, in each arrangement (default `_arrangements()`).

    `duration` s in the default arrangement, `others` s in the others. Late commands against
    the 1 % target, command timeouts after the first second, p99 loop latency against 1 ms,
    the RMS error against the lockstep run's (hydro sim: equal to it), and where the time goes:
    the CPU time per step of every process (the recorder's included) against what two cores
    give a 1 kHz loop (2 x 1 ms per step).
    """
    from hydro_controller.closed_loop import run
    from hydro_plant.scenario import resolve

    from hydro_bringup.launch.run import DEFAULT_COMPOSE

    scenario = resolve("nominal")
    rows = []
    for label, arrangement in arrangements or _arrangements():
        seconds = duration if arrangement == DEFAULT_COMPOSE else others
        lockstep_rms = run(scenario, "nec", duration=seconds).metrics["rms_error_rad"]
        result, load = _realtime_run(scenario, seconds, arrangement, recording=True)
        d = result.plant_diagnostics
        steps = int(d.get("steps", 0)) or 1
        rms = result.run.metrics["rms_error_rad"]
        cpu = sum(result.cpu_per_step_s.values())
        what = f"realtime 1 kHz, {seconds:g} s, nominal, recording, {label}"
        note = (f"{steps} steps in {result.loop_time_s:.1f} s "
                f"({steps * 1e-3 / result.loop_time_s:.2f}x real time); command timeouts "
                f"{d.get('command_timeouts')}, after the first second "
                f"{d.get('command_timeouts_after_startup')}; p50 "
                f"{d.get('command_latency_p50_ms')} ms; load {load:.2f} -> "
                f"{os.getloadavg()[0]:.2f}")
        rows += [*_realtime_target_rows(what, d, note),
                 {"figure": f"{what}: RMS tracking error", "value": 1e3 * rms, "unit": "mrad",
                  "reference": 1e3 * lockstep_rms, "reference_name": "the lockstep run's "
                  "(target: within 1.5x)", "ratio": rms / lockstep_rms, "note": note},
                 {"figure": f"{what}: CPU time per step, every process", "value": 1e6 * cpu,
                  "unit": "us", "reference": 2000.0,
                  "reference_name": "what 2 cores give a 1 kHz loop (2 x 1 ms)",
                  "ratio": cpu / 2e-3, "note": _cpu_note(result)}]
    return rows


def realtime_floor(duration: float = 20.0) -> list[dict]:
    """
    Measure the realtime floor: the suite's skeleton at 1 kHz beside the suite, bag or none.

    Both in the default arrangement (one process), on nominal, `duration` s each, run one after
    the other in this order: suite, skeleton, suite recording, skeleton recording. The skeleton
    (hydro_bringup.bench.skeleton) steps as the plant does on the plant's 1 kHz timer and sends
    the same messages to the same readers on the same executor, doing no work: what this host
    gives the loop at best. For each: late commands against the 1 % target, command timeouts
    after the first second, the loop latency's p50 and p99 against 1 ms, the CPU time per step
    of every process; and the suite's CPU per step against the floor's.
    """
    from hydro_plant.scenario import resolve

    from hydro_bringup.launch.run import DEFAULT_COMPOSE

    from .skeleton import NODE_CLASSES

    scenario = resolve("nominal")
    rows = []
    for recording in (False, True):
        cpu: dict[str, float] = {}
        for who, classes in (("suite", {}), ("floor", NODE_CLASSES)):
            result, load = _realtime_run(scenario, duration, DEFAULT_COMPOSE, recording,
                                         classes)
            d = result.plant_diagnostics
            steps = int(d.get("steps", 0)) or 1
            cpu[who] = sum(result.cpu_per_step_s.values())
            name = "the suite" if who == "suite" else "the floor (the suite's skeleton)"
            what = (f"realtime 1 kHz, {duration:g} s, nominal, default arrangement, "
                    f"{'recording' if recording else 'no recording'}, {name}")
            note = (f"{steps} steps in {result.loop_time_s:.1f} s; command timeouts after the "
                    f"first second {d.get('command_timeouts_after_startup')} (of "
                    f"{d.get('command_timeouts')}); latency p50 "
                    f"{d.get('command_latency_p50_ms')} ms, p99 "
                    f"{d.get('command_latency_p99_ms')} ms; CPU per step [us]: "
                    f"{_cpu_note(result)}; load {load:.2f} -> {os.getloadavg()[0]:.2f}")
            rows += _realtime_target_rows(what, d, note)
        rows.append({"figure": f"realtime 1 kHz, {duration:g} s, nominal, default arrangement, "
                               f"{'recording' if recording else 'no recording'}: CPU time per "
                               "step of every process, the suite",
                     "value": 1e6 * cpu["suite"], "unit": "us",
                     "reference": 1e6 * cpu["floor"],
                     "reference_name": "the floor's (the skeleton's), in the same run",
                     "ratio": cpu["suite"] / cpu["floor"],
                     "note": "notes of the rows above: each process's share"})
    return rows


def node_work(steps: int = 3000, rounds: int = 3) -> list[dict]:
    """Measure the nodes' own CPU per step on an in-process bus (no DDS), against the skeleton."""
    from .node_work import node_work as measure

    return measure(steps, rounds)


def publish_cost(count: int = 3000, history_count: int = 20000, runs: int = 10) -> list[dict]:
    """One publish to a reader in another process, paced and back to back; CPU steadiness."""
    from .publish_cost import publish_cost as measure

    return measure(count, history_count, runs)


BENCHMARKS: dict[str, Callable[[], dict | list[dict]]] = {
    "dds_loop": dds_loop, "executors": executors, "ring": ring_loop,
    "offline_sim": offline_sim, "sweep": sweep_rate, "recorder": recorder_rate,
    "realtime": realtime, "realtime_floor": realtime_floor, "plant": plant_speed,
    "dask_sweep": dask_sweep,
    "foxglove": foxglove_live, "publish_cost": publish_cost, "node_work": node_work}


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"{platform.system()} {platform.release()}")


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
    out = Path(args.output)
    # every benchmark's rows, kept beside the markdown: running some updates only theirs
    store = out.with_suffix(".json")
    results = json.loads(store.read_text()) if store.exists() else {}
    for name in args.names or list(BENCHMARKS):
        got = BENCHMARKS[name]()
        rows = got if isinstance(got, list) else [got]
        for r in rows:
            print(f"{r['figure']}: {r['value']:.4g} {r['unit']}; reference "
                  f"({r['reference_name']}): {r['reference']:.4g} {r['unit']}; ratio "
                  f"{r['ratio']:.3g}x  [{r['note']}]", flush=True)
        results[name] = {"measured": datetime.datetime.now(datetime.timezone.utc)
                         .strftime("%Y-%m-%d %H:%M UTC"), "machine": machine(), "rows": rows}
    out.parent.mkdir(parents=True, exist_ok=True)
    store.write_text(json.dumps(results, indent=1) + "\n")
    lines = ["# Benchmarks", "",
             "Each figure is a ratio against a reference measured in the same run (`make bench`, "
             "or `python -m hydro_bringup.bench NAME...` for some); when and where each was "
             "measured is in its first column.", "",
             "| benchmark | figure | value | reference | ratio |",
             "| --- | --- | --- | --- | --- |"]
    for name in [n for n in BENCHMARKS if n in results]:
        entry = results[name]
        for r in entry["rows"]:
            lines.append(f"| {name} ({entry['measured']}; {entry['machine']}) | {r['figure']} | "
                         f"{r['value']:.4g} {r['unit']} ({r['note']}) | "
                         f"{r['reference']:.4g} {r['unit']}: {r['reference_name']} | "
                         f"{r['ratio']:.3g}x |")
    out.write_text("\n".join(lines) + "\n")
    print(f"written to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
