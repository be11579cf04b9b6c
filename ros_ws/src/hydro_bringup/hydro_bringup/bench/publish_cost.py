"""
What one publish costs on this machine, and how steady its CPU is (`bench publish_cost`).

The 1 kHz realtime loop sends each of its messages to readers in other processes (the
recorder, the launcher's monitor, the live view) while those sleep between steps. A benchmark
that publishes back to back finds the readers awake and hides the cost of waking them; this one
publishes the loop's JointState from this process to a reliable KEEP_ALL reader in another
process (as the recorder and the monitor subscribe) back to back and paced at 1 kHz, with the
loop's publisher QoS, and with the writer history the loop used before (1000) against its
10 000. And a fixed piece of Python, run ten times half a second apart: on a shared or
virtualised host its CPU time is not constant, and a loop budget of 1 ms is only as good as the
slowest of them.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time

READER = """
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
rclpy.init(args=["reader"])
node = rclpy.create_node("publish_cost_reader")
qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)
node.create_subscription(JointState, "publish_cost", lambda data: None, qos, raw=True)
executor = EventsExecutor()
executor.add_node(node)
try:
    while rclpy.ok():                 # until the benchmark stops it
        executor.spin_once(timeout_sec=0.1)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


def _publish_us(pub, msg, count: int, period: float | None) -> float:
    """Return the mean wall time [us] of `count` publishes, back to back or every `period` s."""
    spent = 0.0
    start = time.perf_counter()
    for i in range(count):
        if period is not None:
            time.sleep(max(0.0, start + i * period - time.perf_counter()))
        msg.header.stamp.nanosec = i
        t = time.perf_counter()
        pub.publish(msg)
        spent += time.perf_counter() - t
    return 1e6 * spent / count


def cpu_steadiness(runs: int = 10, gap: float = 0.5) -> list[float]:
    """Return the CPU time [s] of one fixed piece of Python (3e6 multiply-adds), `runs` times."""
    times = []
    for _ in range(runs):
        t = time.process_time()
        s = 0
        for i in range(3_000_000):
            s += i * i
        times.append(time.process_time() - t)
        time.sleep(gap)
    return times


def publish_cost(count: int = 3000, history_count: int = 20000, runs: int = 10) -> list[dict]:
    """Measure one publish to a reader in another process, paced and back to back (`runs`: CPU)."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState

    from hydro_ros import ros_interface as ri

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    reader = subprocess.Popen([sys.executable, "-c", READER], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    rclpy.init(args=["publish_cost"])
    node = rclpy.create_node("publish_cost_writer")
    executor = EventsExecutor()
    executor.add_node(node)
    msg = ri.joint_state(ri.stamp_of_step(0, 1e-3), 0.1, 0.2, 0.3)
    shallow = ri.LOOP_PUBLISHER_QOS
    shallow = QoSProfile(history=shallow.history, depth=1000, reliability=shallow.reliability,
                         durability=shallow.durability)
    load = os.getloadavg()[0]
    try:
        figures = {}
        for label, qos in (("10000", ri.LOOP_PUBLISHER_QOS), ("1000", shallow)):
            pub = node.create_publisher(JointState, "publish_cost", qos)
            deadline = time.monotonic() + 30.0
            while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
            if pub.get_subscription_count() == 0:
                raise RuntimeError("the reader process never matched the publisher")
            time.sleep(0.5)
            figures[f"paced {label}"] = _publish_us(pub, msg, count, 1e-3)
            figures[f"burst {label}"] = _publish_us(pub, msg, history_count, None)
            node.destroy_publisher(pub)
        alone = node.create_publisher(JointState, "publish_cost_unread", ri.LOOP_PUBLISHER_QOS)
        figures["no reader"] = _publish_us(alone, msg, count, 1e-3)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown()
        reader.terminate()
        try:
            reader.wait(timeout=10)
        except subprocess.TimeoutExpired:
            reader.kill()
            reader.wait()
    steady = cpu_steadiness(runs)
    note = f"load {load:.2f} -> {os.getloadavg()[0]:.2f}"
    return [{"figure": "one publish of a JointState to a reliable KEEP_ALL reader in another "
                       f"process, paced at 1 kHz ({count}, the loop's publisher QoS)",
             "value": figures["paced 10000"], "unit": "us",
             "reference": figures["no reader"], "reference_name": "the same, no reader",
             "ratio": figures["paced 10000"] / figures["no reader"],
             "note": f"back to back: {figures['burst 10000']:.1f} us; {note}"},
            {"figure": f"one publish to that reader, {history_count} back to back, writer "
                       "history 10000 (the loop's publishers)",
             "value": figures["burst 10000"], "unit": "us",
             "reference": figures["burst 1000"], "reference_name": "the same, history 1000",
             "ratio": figures["burst 10000"] / figures["burst 1000"],
             "note": f"paced at 1 kHz: {figures['paced 10000']:.1f} us (10000) against "
                     f"{figures['paced 1000']:.1f} us (1000); {note}"},
            {"figure": "CPU time of a fixed piece of Python (3e6 multiply-adds), slowest of "
                       f"{runs} runs 0.5 s apart",
             "value": 1e3 * max(steady), "unit": "ms",
             "reference": 1e3 * min(steady), "reference_name": "the fastest of them",
             "ratio": max(steady) / min(steady),
             "note": "runs [ms]: " + ", ".join(f"{1e3 * t:.0f}" for t in steady)}]
