"""
Replay a bag: republish its serialized messages with their recorded timing and QoS.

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


DISCOVERY_WAIT = 3.0       # s: the most replay waits for subscribers that already exist
DISCOVERY_QUIET = 0.25     # s: ... once every one the graph shows is matched and no new one came


def check_selection(bag, topics: list[str] | None, exclude: list[str] | None,
                    start_offset: float) -> None:
    """
    ValueError, saying what was asked, when the selection leaves nothing to replay.

    No --topics in the bag, --exclude of every topic, a negative --start-offset or one beyond the
    end of the bag.
    """
    names = sorted(t.name for t in bag.topics.values())
    selected = [n for n in names if (not topics or n in topics) and n not in set(exclude or [])]
    if topics and not set(topics) & set(names):
        raise ValueError(f"--topics {' '.join(topics)}: no such topic in '{bag.path}' (it has "
                         f"{', '.join(names) or 'none'}); nothing to replay")
    if names and not selected:
        raise ValueError(f"--topics/--exclude leave no topic of '{bag.path}' to replay")
    span = (bag.end_ns - bag.start_ns) / 1e9 if bag.message_count else 0.0
    if not 0 <= start_offset <= span:
        where = "before the start" if start_offset < 0 else "beyond the end"
        raise ValueError(f"--start-offset {start_offset:g} s is {where} of '{bag.path}' (offsets "
                         f"run from 0 to {span:.3f} s); nothing to replay")


def _await_discovery(node, publishers: dict, limit: float, spin) -> None:
    """
    Give subscribers that already exist the time to be matched before the first message.

    A volatile publisher's first messages are lost for a subscriber it has not matched: wait
    until every publisher has matched as many subscribers as the graph shows on its topic, at
    least one was seen, and none came for DISCOVERY_QUIET s; at most `limit` s.
    """
    start = time.monotonic()
    last, changed = None, start
    while time.monotonic() - start < limit:
        graph = {name: node.count_subscribers(pub.topic_name) for name, pub in publishers.items()}
        matched = {name: pub.get_subscription_count() for name, pub in publishers.items()}
        now = time.monotonic()
        if (graph, matched) != last:
            last, changed = (graph, matched), now
        settled = all(matched[n] >= graph[n] for n in graph) and now - changed >= DISCOVERY_QUIET
        if settled and any(graph.values()):
            return
        spin(0.02) if spin else time.sleep(0.02)


def _await_foxglove(server, limit: float) -> None:
    """Wait up to `limit` s for a Foxglove client to subscribe, then DISCOVERY_QUIET s more."""
    deadline = time.monotonic() + limit
    last, changed = 0, time.monotonic()
    while time.monotonic() < deadline:
        count, now = server.subscribed(), time.monotonic()
        if count != last:
            last, changed = count, now
        if count and now - changed >= DISCOVERY_QUIET:
            return
        time.sleep(0.02)


def play(node, bag, rate: float = 1.0, loop: bool = False, topics: list[str] | None = None,
         exclude: list[str] | None = None, start_offset: float = 0.0,
         clock_hz: float | None = None,
         remap: dict[str, str] | None = None, wait_for_subscribers: float | None = None, spin=None,
         should_stop=lambda: False, log=print, foxglove=None) -> PlayReport:
    """
    Publish the bag's messages on `node`; returns what was published and skipped.

    `wait_for_subscribers` None: wait up to DISCOVERY_WAIT for the subscribers that already
    exist (`_await_discovery`); S > 0: up to S s for every topic to have a subscriber; 0: not
    at all. `foxglove` (a live_view.BagServer): each message goes to its Foxglove clients too,
    and `wait_for_subscribers` S > 0 waits up to S s for a Foxglove client's subscriptions
    instead (then 0.25 s without a new one).
    """
    from builtin_interfaces.msg import Time
    from rclpy.duration import Duration
    from rosgraph_msgs.msg import Clock

    from .definitions import message_class, qos_from_yaml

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
            log(f"warning: skipping {t.name}: no installed Python module for {t.type} (its schema "
                f"is in the bag, but an rclpy publisher needs the type)")
            continue
        publishers[t.name] = node.create_publisher(cls, remap.get(t.name, t.name),
                                                   qos_from_yaml(t.offered_qos_profiles))
        report.published[t.name] = 0
    clock_pub = node.create_publisher(Clock, "/clock", 10) if clock_hz else None
    if foxglove is not None and wait_for_subscribers:
        _await_foxglove(foxglove, wait_for_subscribers)
    elif wait_for_subscribers is None and publishers:
        _await_discovery(node, publishers, DISCOVERY_WAIT, spin)
    elif wait_for_subscribers and publishers:
        deadline = time.monotonic() + wait_for_subscribers
        while (time.monotonic() < deadline
               and not all(p.get_subscription_count() for p in publishers.values())):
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
                        clock_pub.publish(Clock(clock=Time(sec=ns // 1_000_000_000,
                                                           nanosec=ns % 1_000_000_000)))
                        next_clock = ns + int(1e9 / clock_hz)
                if now >= due:
                    break
                time.sleep(min(due - now,
                               0.002 if clock_pub is None else min(0.002, 1.0 / clock_hz)))
            publishers[m.topic].publish(m.data)
            if foxglove is not None:
                foxglove.log(m.topic, m.data)
            report.published[m.topic] += 1
        report.loops += 1
        if not loop or should_stop():
            break
    # reliable delivery: do not let the caller exit before subscribers acknowledged the last
    # messages
    for pub in publishers.values():
        try:
            pub.wait_for_all_acked(Duration(seconds=5.0))
        except Exception:  # pragma: no cover - best effort on rmw without acks
            pass
    report.wall_time_s = time.monotonic() - started
    return report
