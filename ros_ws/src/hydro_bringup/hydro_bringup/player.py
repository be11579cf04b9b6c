"""Replay a bag: republish its serialized messages with their recorded timing and QoS.

Types without an installed Python module (test_msgs in rosbag2's own test bags, say)
cannot be given to an rclpy publisher; each such topic is skipped with one warning,
never a crash. Timing follows the log (receive) times, scaled by `rate`.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field


@dataclass
class PlayReport:
    published: dict[str, int] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)    # topic -> reason
    loops: int = 0
    wall_time_s: float = 0.0


def parse_remaps(remaps: list[str]) -> dict[str, str]:
    out = {}
    for r in remaps:
        if ":=" not in r:
            raise ValueError(f"--remap takes FROM:=TO, got {r!r}")
        src, dst = r.split(":=", 1)
        out[src] = dst
    return out


def play(node, bag, rate: float = 1.0, loop: bool = False, topics: list[str] | None = None,
         exclude: list[str] | None = None, start_offset: float = 0.0, clock_hz: float | None = None,
         remap: dict[str, str] | None = None, wait_for_subscribers: float = 0.0, spin=None,
         should_stop=lambda: False, log=print) -> PlayReport:
    """Publish the bag's messages on `node`; returns what was published and skipped."""
    from builtin_interfaces.msg import Time
    from rclpy.duration import Duration
    from rosgraph_msgs.msg import Clock

    from .bag.definitions import message_class, qos_from_yaml

    if not rate > 0:
        raise ValueError("--rate must be > 0")
    remap = remap or {}
    selected = set(topics) if topics else None
    excluded = set(exclude or [])
    report = PlayReport()
    publishers = {}
    for t in bag.topics.values():
        if (selected and t.name not in selected) or t.name in excluded:
            continue
        cls = message_class(t.type)
        if cls is None:
            report.skipped[t.name] = f"no installed Python module for {t.type}"
            log(f"warning: skipping {t.name}: no installed Python module for {t.type} (its schema is in the bag, "
                f"but an rclpy publisher needs the type)")
            continue
        publishers[t.name] = node.create_publisher(cls, remap.get(t.name, t.name), qos_from_yaml(t.offered_qos_profiles))
        report.published[t.name] = 0
    clock_pub = node.create_publisher(Clock, "/clock", 10) if clock_hz else None
    if wait_for_subscribers > 0 and publishers:
        deadline = time.monotonic() + wait_for_subscribers
        while time.monotonic() < deadline and not all(p.get_subscription_count() for p in publishers.values()):
            if spin:
                spin(0.05)
            else:
                time.sleep(0.05)
    offset_ns = int(start_offset * 1e9)
    started = time.monotonic()
    while True:
        first = None
        wall0 = time.monotonic()
        next_clock = None
        for m in bag.messages(set(publishers) or {""}, None):
            if should_stop():
                break
            if first is None:
                first = bag.start_ns + offset_ns
            if m.log_time < first:
                continue
            due = wall0 + (m.log_time - first) / 1e9 / rate
            while True:
                now = time.monotonic()
                if clock_pub is not None:
                    bag_now = first + int((now - wall0) * rate * 1e9)
                    if next_clock is None or bag_now >= next_clock:
                        ns = min(bag_now, m.log_time)
                        clock_pub.publish(Clock(clock=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)))
                        next_clock = ns + int(1e9 / clock_hz)
                if now >= due:
                    break
                time.sleep(min(due - now, 0.002 if clock_pub is None else min(0.002, 1.0 / clock_hz)))
            publishers[m.topic].publish(m.data)
            report.published[m.topic] += 1
        report.loops += 1
        if not loop or should_stop():
            break
    # reliable delivery: do not let the caller exit before subscribers acknowledged the last messages
    for pub in publishers.values():
        try:
            pub.wait_for_all_acked(Duration(seconds=5.0))
        except Exception:  # pragma: no cover - best effort on rmw without acks
            pass
    report.wall_time_s = time.monotonic() - started
    return report
