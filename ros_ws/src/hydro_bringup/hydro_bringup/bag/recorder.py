"""
Record topics to a rosbag2 bag (MCAP), the way `ros2 bag record` does.

Subscriptions are raw (serialized CDR is written as received, never decoded). Topics are
discovered every `discovery_period` and picked up when they appear mid-run; each is
subscribed with a QoS adapted to its publishers' (reliable only if all offer it), and the
publishers' actual QoS and type hash go into the bag. Log time is the receive time,
publish time the source timestamp. SIGINT and SIGTERM close the bag properly; after a
SIGKILL, everything older than the last flush (every `flush_period`, default 0.25 s)
survives and `hydro bag recover` makes the bag whole.
"""
from __future__ import annotations

import argparse
import signal
import sys
import time

HIDDEN_PREFIX = "_"


def _type_hash(info) -> str:
    h = getattr(info, "topic_type_hash", None)
    if h is None:
        return ""
    text = str(h)
    if text.startswith("RIHS01_"):
        return text
    value = getattr(h, "value", None)
    version = getattr(h, "version", 1)
    if value:
        return f"RIHS{version:02d}_" + bytes(value).hex()
    return ""


class Recorder:
    """A recording rclpy node plus its BagWriter."""

    def __init__(self, node, writer, topics: list[str] | None, exclude: list[str] | None = None,
                 flush_period: float = 0.25, discovery_period: float = 0.2,
                 message_info: bool = True) -> None:
        """
        Record `topics` of `node` into `writer`.

        `message_info`: take the DDS receive and source timestamps from each message's info (log
        time and publish time, as rosbag2 records them); without it (the EventsExecutor cannot
        deliver it) both are the time the recorder takes the message, as in rosbag2 before Jazzy.
        """
        self.node, self.writer = node, writer
        self.wanted = None if not topics else {self._absolute(t) for t in topics}
        self.exclude = {self._absolute(t) for t in (exclude or [])}
        self.subscriptions: dict[str, object] = {}
        self.skipped: set[str] = set()
        self.counts: dict[str, int] = {}
        self.sequence: dict[str, int] = {}
        self.message_info = message_info
        node.create_timer(discovery_period, self.discover)
        node.create_timer(flush_period, self.flush)
        self.discover()

    def _absolute(self, topic: str) -> str:
        if topic.startswith("/"):
            return topic
        ns = self.node.get_namespace().rstrip("/")
        return f"{ns}/{topic}"

    def _selected(self, topic: str) -> bool:
        if topic in self.exclude:
            return False
        if self.wanted is not None:
            return topic in self.wanted
        return not any(part.startswith(HIDDEN_PREFIX) for part in topic.split("/") if part)

    def discover(self) -> None:
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        from .definitions import message_class, qos_profiles_yaml
        from .metadata import Topic

        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.subscriptions or topic in self.skipped or not self._selected(topic):
                continue
            publishers = self.node.get_publishers_info_by_topic(topic)
            if not publishers:
                continue                      # only subscribers so far: wait for an offer
            if len(types) != 1:
                self.node.get_logger().warning(f"not recording {topic}: it has several types "
                                               f"{types}")
                self.skipped.add(topic)
                continue
            type_name = types[0]
            cls = message_class(type_name)
            if cls is None:
                self.node.get_logger().warning(f"not recording {topic}: no Python module for "
                                               f"{type_name}")
                self.skipped.add(topic)
                continue
            offers = [p.qos_profile for p in publishers]
            reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offers)
            latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offers)
            # reliable publishers: KEEP_ALL, so a recorder that falls behind slows the writer
            # (backpressure) instead of losing messages
            qos = QoSProfile(history=HistoryPolicy.KEEP_ALL if reliable
                             else HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=ReliabilityPolicy.RELIABLE if reliable
                             else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                             else DurabilityPolicy.VOLATILE)
            try:
                self.writer.add_topic(Topic(name=topic, type=type_name,
                                            offered_qos_profiles=qos_profiles_yaml(offers),
                                            type_description_hash=_type_hash(publishers[0])))
            except LookupError as exc:
                self.node.get_logger().warning(f"not recording {topic}: {exc}")
                self.skipped.add(topic)
                continue
            self.counts[topic] = 0
            self.sequence[topic] = 0
            callback = ((lambda data, info, t=topic: self._on_message(t, data, info))
                        if self.message_info else
                        (lambda data, t=topic: self._on_message(t, data, None)))
            self.subscriptions[topic] = self.node.create_subscription(cls, topic, callback, qos,
                                                                      raw=True)
            self.node.get_logger().info(f"recording {topic} ({type_name})")

    def _on_message(self, topic: str, data: bytes, info) -> None:
        """Write one message; without `info` (see `message_info`) it is stamped on taking."""
        self.sequence[topic] += 1
        received = _info(info, "received_timestamp") or time.time_ns()
        source = _info(info, "source_timestamp") or received
        seq = _info(info, "publication_sequence_number") or self.sequence[topic]
        self.writer.write(topic, data, received, source, seq)
        self.counts[topic] += 1

    def flush(self) -> None:
        self.writer.flush()
        self.writer.write_metadata()


def drain(executor, recorder: "Recorder", quiet: float = 0.3, limit: float = 20.0) -> None:
    """After a stop request, keep taking what is queued until nothing arrives for `quiet` s."""
    end = time.monotonic() + limit
    last_total, last_change = -1, time.monotonic()
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)
        total = sum(recorder.counts.values())
        if total != last_total:
            last_total, last_change = total, time.monotonic()
        elif time.monotonic() - last_change > quiet:
            break


def _info(info, key: str) -> int:
    """
    Return a field of a message info (dict or object).

    0 when absent or when there is no info.
    """
    if isinstance(info, dict):
        return int(info.get(key) or 0)
    return int(getattr(info, key, 0) or 0)


def add_arguments(p: argparse.ArgumentParser) -> None:
    from hydro_bringup.arguments import duration_or_zero

    p.add_argument("topics", nargs="*", metavar="TOPIC",
                   help="topics to record (default with -a: all)")
    p.add_argument("-a", "--all", action="store_true",
                   help="record every topic (hidden ones excepted)")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="bag directory to create (must not exist)")
    p.add_argument("--exclude", nargs="*", default=[], metavar="TOPIC",
                   help="topics not to record")
    p.add_argument("--max-bag-size", type=int, default=0, metavar="BYTES",
                   help="split when a file reaches this size [bytes] (default 0: never; at "
                   "least 1024)")
    p.add_argument("--max-bag-duration", type=float, default=0.0, metavar="S",
                   help="split when a file spans this long [s] (default 0: never)")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd",
                   help="MCAP chunk compression (default zstd)")
    p.add_argument("--flush-period", type=float, default=0.25, metavar="S",
                   help="close the open chunk this often: the most a SIGKILL can lose (default "
                   "0.25 s)")
    p.add_argument("--duration", type=duration_or_zero, default=0.0, metavar="S",
                   help="stop after this long [s] (default 0: run until stopped)")
    p.add_argument("--custom", nargs="*", default=[], metavar="KEY=VALUE",
                   help="entries for the bag's custom_data (metadata.yaml)")
    p.add_argument("--embed-scenario", metavar="SCENARIO.yaml",
                   help="store this scenario file and every parameter file it names (their YAML "
                   "text) in the bag, so evaluate, identify and plot work on it anywhere")


def record(args: argparse.Namespace, ros_args: list[str] | None = None) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from hydro_ros.node_runner import make_executor

    from .errors import BagError
    from .writer import BagWriter
    from hydro_bringup.errors import UserError

    if not args.all and not args.topics:
        raise UserError("name the topics to record, or give -a for all")
    if args.max_bag_size and args.max_bag_size < 1024:
        raise UserError("--max-bag-size must be at least 1024 bytes (rosbag2's minimum)")
    if not args.flush_period > 0:
        raise UserError("--flush-period must be > 0 s")
    custom = {}
    for item in args.custom:
        if "=" not in item:
            raise UserError(f"--custom takes KEY=VALUE, got {item!r}")
        key, value = item.split("=", 1)
        custom[key] = value
    embedded = None
    if args.embed_scenario:
        import yaml

        from hydro_plant.parameters import ParameterError
        from hydro_plant.scenario_files import collect

        try:
            embedded = collect(args.embed_scenario)
        except (OSError, ParameterError, yaml.YAMLError) as exc:
            raise UserError(f"--embed-scenario {args.embed_scenario}: "
                            f"{getattr(exc, 'strerror', None) or exc}") from None
    try:
        writer = BagWriter(args.output, max_bag_size=args.max_bag_size,
                           max_bag_duration=args.max_bag_duration,
                           compression=args.compression, custom_data=custom, embedded=embedded)
    except BagError as exc:
        raise UserError(str(exc)) from None
    stop = {"requested": False}

    def on_signal(signum, frame):
        stop["requested"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    rclpy.init(args=["hydro_record", "--ros-args", *(ros_args or [])],
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("hydro_recorder")
    # The EventsExecutor takes a message for a fraction of the SingleThreadedExecutor's cost,
    # which is what lets the recorder keep up with the suite in realtime on two cores; in
    # rclpy 7.1.6 it fails ("SystemError: null argument") on raw subscriptions whose callback
    # takes the message info, so with it the recorder stamps messages itself.
    executor = make_executor()
    recorder = Recorder(node, writer, None if args.all else args.topics, args.exclude,
                        args.flush_period,
                        message_info=isinstance(executor, SingleThreadedExecutor))
    executor.add_node(node)
    deadline = time.monotonic() + args.duration if args.duration > 0 else None
    failure = None
    try:
        while (not stop["requested"] and rclpy.ok()
               and (deadline is None or time.monotonic() < deadline)):
            executor.spin_once(timeout_sec=0.1)
        drain(executor, recorder)
    except OSError as exc:        # disk full, file too large, device gone: stop loudly, now
        failure = exc
    finally:
        try:
            writer.close()
        except OSError as exc:
            failure = failure or exc
        counts = dict(recorder.counts)
        node.destroy_node()
        rclpy.try_shutdown()
    total = sum(counts.values())
    if failure is not None:
        print(f"recorder: error: writing the bag '{args.output}' failed: "
              f"{failure.strerror or failure}; recording stopped after {total} messages (what was "
              f"flushed before is readable; `hydro bag recover {args.output}` makes it whole)",
              file=sys.stderr)
        return 1
    print(f"recorded {total} messages on {len(counts)} topics to {args.output} "
          f"({len(writer.files)} file{'s' if len(writer.files) != 1 else ''})")
    for topic, n in sorted(counts.items()):
        print(f"  {topic}: {n}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """
    Run ``ros2 run hydro_bringup recorder``.

    Usage: ``recorder -o DIR [-a | TOPIC ...] [--ros-args ...]``.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index("--ros-args") + 1:] if "--ros-args" in argv else []
    argv = argv[:argv.index("--ros-args")] if "--ros-args" in argv else argv
    from hydro_bringup.arguments import OneLineParser

    parser = OneLineParser(prog="recorder", description=__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    from hydro_bringup.errors import UserError

    from hydro_ros.node_runner import wait_for_start_gate

    try:
        args = parser.parse_args(argv)
        import rclpy  # noqa: F401  (loaded while hydro launch looks at the domain)

        from . import writer  # noqa: F401
        if not wait_for_start_gate():
            return 0
        return record(args, ros_args)
    except UserError as exc:
        print(f"recorder: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
