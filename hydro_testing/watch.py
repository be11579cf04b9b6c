"""
Watch a running loop from where the launcher runs (e.g. inside a network namespace).

`python -m hydro_testing.watch` prints one JSON line per 100 steps of the plant's truth
({"step": k, "wall": t}) and one per status of the controller's /diagnostics, with the wall
time (time.monotonic(), the same clock as the test's). It publishes nothing; SIGINT ends it.
"""
from __future__ import annotations

import json
import signal
import sys
import time


def main() -> int:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from hydro_ros import ros_interface as ri

    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("hydro_test_watch")
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    last = [-1]

    def say(**fields) -> None:
        print(json.dumps({"wall": time.monotonic(), **fields}), flush=True)

    def on_truth(msg) -> None:
        k = ri.step_of_stamp(msg.header.stamp, 1e-3)
        if k // 100 > last[0] // 100:
            say(step=k)
        last[0] = max(last[0], k)

    def on_diagnostics(msg) -> None:
        for s in msg.status:
            if s.name.startswith(("hydro_controller: nec_controller", "hydro_plant: plant")):
                say(status=s.name, message=s.message, values={kv.key: kv.value for kv in s.values})

    node.create_subscription(JointState, "/truth", on_truth, ri.REALTIME_QOS)
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 50)
    say(ready=True)
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
