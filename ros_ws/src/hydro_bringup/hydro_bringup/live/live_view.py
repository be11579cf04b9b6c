"""
Serve the running suite to the Foxglove app, live: ``ros2 run hydro_bringup live_view``.

A WebSocket server of the official Foxglove SDK (foxglove-sdk, subprotocol foxglove.sdk.v1),
doing what foxglove_bridge does for a C++ ROS install: every topic on the graph (hidden ones
excepted) is advertised as a channel with its ros2msg schema, the full message definition a
rosbag2 bag carries for it (`hydro_bringup.bag.definitions`), and message encoding cdr. A
topic is subscribed in ROS only while a Foxglove client subscribes to it, raw (the serialized
CDR is forwarded as received, never decoded) and best effort, so the live view never slows a
publisher: a message it cannot take is lost for the live view, never waited for by the loop.

The server's send never blocks the ROS callback: the SDK queues each message for each client
(`message_backlog`, per client) and drops the oldest for a client that does not read fast
enough; each report of such a client (the SDK says it at most every 30 s) is counted and named
on /diagnostics (`slow_clients`, level WARN). The SDK does not say how many messages it dropped.

Parameters: Foxglove's parameter capability reads and writes every node's parameters, named
`/node.parameter`, through the nodes' standard parameter services (`hydro_bringup.
foxglove_parameters`); a write the node refuses comes back unchanged and its reason goes to the
client as an error status; an unknown node or undeclared parameter is refused at once, naming
what is there; each accepted write is published on /live_view/parameter_changes (JSON: node,
name, old, new value, wall time) for the run's record. Changes made elsewhere (`ros2 param
set`, a swap by the controller) reach subscribed clients from /parameter_events.

Parameters of this node: `port` (0: any free one), `address` (default 127.0.0.1),
`message_backlog`, `parameter_timeout`. SIGINT and SIGTERM stop the server and the node (exit 0);
a port in use ends it with one line and exit 2.
"""
from __future__ import annotations

import logging
import os
import sys
import threading
import time

from rclpy.node import Node

from hydro_bringup.changes import LIVE_CHANGES

HIDDEN_PREFIX = "_"
DIAGNOSTIC_NAME = "hydro_bringup: live_view"
SLOW_CLIENT_LOGGER = "foxglove.websocket.connected_client.send_lossy"
SLOW_CLIENT_WINDOW = 35.0       # s: a client reported slow this recently makes /diagnostics WARN


# messages queued per client by `hydro replay --foxglove`: a replay is not the loop, so a client
# that keeps up on average gets every message (about 20 MB at most for the suite's messages)
REPLAY_BACKLOG = 100_000
STOP_TIMEOUT = 2.0             # s: the most the server's stop may take
# the live view's record of the writes it made: std_msgs/String, one JSON object each
LIVE_VIEW = "live view"         # who asked, in the run's record
# s a topic may be off the graph before its channel is closed (its endpoints may be replaced)
VANISH_GRACE = 2.0


def stop_server(server, timeout: float = STOP_TIMEOUT) -> None:
    """
    Stop a Foxglove server, waiting at most `timeout` s.

    foxglove-sdk 0.30.3's stop waits for every client to take its close, which a client that
    stopped reading never does; the process then ends without waiting for it.
    """
    worker = threading.Thread(target=server.stop, daemon=True)
    worker.start()
    worker.join(timeout)


class SlowClients(logging.Handler):
    """Count the SDK's reports of a client whose outbox is full ("outbox for client A full")."""

    def __init__(self) -> None:
        super().__init__(level=logging.INFO)
        self.reports: dict[str, int] = {}
        self.last_report = float("-inf")
        # not `lock`: logging.Handler holds its own there, taken around emit()
        self.counts_lock = threading.Lock()

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        if "outbox for client" not in text:
            return
        address = text.split("outbox for client", 1)[1].replace("full", "").strip()
        with self.counts_lock:
            self.reports[address] = self.reports.get(address, 0) + 1
            self.last_report = time.monotonic()

    def total(self) -> int:
        with self.counts_lock:
            return sum(self.reports.values())


class Listener:
    """The Foxglove server's callbacks: subscriptions, parameters (run on the SDK's threads)."""

    def __init__(self, view: "LiveViewNode") -> None:
        self.view = view
        self.subscribers: dict[int, set[int]] = {}        # channel id -> client ids
        self.parameter_subscriptions: set[str] = set()
        self.lock = threading.Lock()

    def on_subscribe(self, client, channel) -> None:
        with self.lock:
            self.subscribers.setdefault(channel.id, set()).add(client.id)

    def on_unsubscribe(self, client, channel) -> None:
        with self.lock:
            self.subscribers.get(channel.id, set()).discard(client.id)

    def clients(self) -> set[int]:
        with self.lock:
            return {c for ids in self.subscribers.values() for c in ids}

    def on_get_parameters(self, client, param_names: list[str], request_id=None) -> list:
        from .foxglove_parameters import foxglove_parameter

        try:
            reading = self.view.parameters.read(list(param_names))
        except ValueError as exc:
            self.view.status(str(exc), error=True)
            return []
        if reading.silent:
            self.view.status(f"parameters of {', '.join(reading.silent)} left out of this "
                             f"read: no answer within {self.view.parameters.timeout:g} s (or "
                             "not on the graph)", error=True)
        return [foxglove_parameter(name, value) for name, value in reading.values]

    def on_set_parameters(self, client, parameters: list, request_id=None) -> list:
        from .foxglove_parameters import foxglove_parameter

        try:
            outcomes = self.view.parameters.set([(p.name, p.get_value()) for p in parameters])
        except ValueError as exc:
            self.view.status(str(exc), error=True)
            return []
        for outcome in outcomes:
            if outcome.successful:
                self.view.record_change(outcome)
            else:
                self.view.refused += 1
                self.view.status(f"{outcome.name}: refused: {outcome.reason}", error=True)
        # the values as the nodes hold them now: a refused one comes back unchanged (a name
        # refused before any node answered has no value to send back)
        answered = [o.name for o in outcomes if o.old is not None]
        return [foxglove_parameter(name, value)
                for name, value in self.view.parameters.get(answered)] if answered else []

    def on_parameters_subscribe(self, param_names: list[str]) -> None:
        with self.lock:
            self.parameter_subscriptions.update(param_names)

    def on_parameters_unsubscribe(self, param_names: list[str]) -> None:
        with self.lock:
            self.parameter_subscriptions.difference_update(param_names)


class LiveViewNode(Node):
    """The live view: one Foxglove channel per topic, the nodes' parameters, /diagnostics."""

    def __init__(self, **kwargs) -> None:
        import foxglove
        from foxglove.websocket import Capability

        from hydro_ros import ros_interface as ri

        from .foxglove_parameters import ParameterBridge

        super().__init__("live_view", **kwargs)
        port = ri.declare(self, "port", 8765, "TCP port of the WebSocket server (0: any free)",
                          0, 65535, read_only=True)
        self.address = ri.declare(self, "address", "127.0.0.1", "address to bind to "
                                  "(0.0.0.0: every interface)", read_only=True)
        backlog = ri.declare(self, "message_backlog", 1024, "messages queued per client before "
                             "the oldest is dropped", 16, 1_000_000, read_only=True)
        timeout = ri.declare(self, "parameter_timeout", 5.0, "s a parameter request waits for "
                             "the nodes", 0.1, 60.0, read_only=True)
        niceness = ri.declare(self, "nice", 10, "CPU priority below the loop's (os.nice "
                              "increment; 0: the same)", 0, 19, read_only=True)
        # the loop first: on a busy machine the live view gets the CPU the loop leaves, and what
        # it cannot take in time is lost for it (best effort), never waited for
        if niceness:
            os.nice(niceness)
        self.slow = SlowClients()
        sdk_log = logging.getLogger(SLOW_CLIENT_LOGGER)
        sdk_log.setLevel(logging.INFO)
        sdk_log.addHandler(self.slow)
        self.listener = Listener(self)
        self.context_fox = foxglove.Context()
        try:
            self.server = foxglove.start_server(
                name="hydro live view", host=self.address, port=port,
                capabilities=[Capability.Parameters], server_listener=self.listener,
                supported_encodings=["cdr"], context=self.context_fox,
                message_backlog_size=backlog)
        except Exception as exc:        # a port in use, an address not of this host
            raise ValueError(f"cannot serve on {self.address}:{port}: {exc}") from None
        self.port = self.server.port
        self.parameters = ParameterBridge(self.context, f"{self.get_name()}_parameters",
                                          {self.get_fully_qualified_name()}, timeout)
        self.channels: dict[str, object] = {}
        self.types: dict[str, str] = {}                  # topic -> its type, while advertised
        self.vanished: dict[str, float] = {}             # topic -> when it left the graph [s]
        self.subscriptions_raw: dict[str, object] = {}
        self.skipped: set[str] = set()
        self.forwarded = 0
        self.refused = 0
        self.pub_diag = self.create_publisher(ri.DiagnosticArray, ri.DIAGNOSTICS, 10)
        from rcl_interfaces.msg import ParameterEvent
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        self.create_subscription(ParameterEvent, "/parameter_events", self._on_parameter_event,
                                 100)
        # every write this view made, for the run's record (the launcher, the bag): who asked
        self.pub_changes = self.create_publisher(String, LIVE_CHANGES, QoSProfile(
            depth=1000, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.create_timer(0.2, self.discover)
        # each new node's parameters listed in the background: a typo is refused at once
        self.create_timer(0.2, self.parameters.warm)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f"Foxglove live view on ws://{self.address}:{self.port}")
        self.discover()

    @property
    def url(self) -> str:
        return f"ws://{self.address}:{self.port}"

    def status(self, message: str, error: bool = False) -> None:
        """Send a status message to every client (an error shows in the app's problems list)."""
        from foxglove import StatusLevel

        self.server.publish_status(message, StatusLevel.Error if error else StatusLevel.Info)

    def record_change(self, outcome) -> None:
        """Publish one accepted write on LIVE_CHANGES (JSON: node, name, old, new, wall_ns)."""
        import json

        from std_msgs.msg import String

        node, _, name = outcome.name.partition(".")
        self.pub_changes.publish(String(data=json.dumps({
            "node": node, "name": name, "old": _jsonable(outcome.old),
            "new": _jsonable(outcome.new), "by": LIVE_VIEW, "wall_ns": time.time_ns()})))

    def _selected(self, topic: str) -> bool:
        return not any(part.startswith(HIDDEN_PREFIX) for part in topic.split("/") if part)

    def discover(self, now: float | None = None) -> None:
        """
        Advertise new topics, forget vanished ones, subscribe to those a client watches.

        A topic is forgotten (its channel closed) only once it has been off the graph for
        `VANISH_GRACE`: one whose only endpoints are replaced (an observer's shadow subscription
        going while its publisher is not yet discovered) keeps its channel id, so a client
        subscribed to it goes on receiving.
        """
        from foxglove import Channel, Schema

        from hydro_bringup.bag.definitions import DefinitionNotFound, message_definition

        graph = dict(self.get_topic_names_and_types())
        for topic, types in graph.items():
            if topic in self.channels or topic in self.skipped or not self._selected(topic):
                continue
            if len(types) != 1:
                self.get_logger().warning(f"not serving {topic}: it has several types {types}")
                self.skipped.add(topic)
                continue
            try:
                encoding, text = message_definition(types[0])
            except DefinitionNotFound as exc:
                self.get_logger().warning(f"not serving {topic}: {exc}")
                self.skipped.add(topic)
                continue
            self.channels[topic] = Channel(
                topic, message_encoding="cdr", context=self.context_fox,
                schema=Schema(name=types[0], encoding=encoding, data=text.encode()))
            self.types[topic] = types[0]
        now = time.monotonic() if now is None else now
        for topic in list(self.channels):
            if topic in graph:
                self.vanished.pop(topic, None)
            elif now - self.vanished.setdefault(topic, now) >= VANISH_GRACE:
                self._unsubscribe(topic)
                self.channels.pop(topic).close()
                self.types.pop(topic, None)
                self.vanished.pop(topic)
        for topic, channel in self.channels.items():
            watched = channel.has_sinks()
            if watched and topic not in self.subscriptions_raw:
                self._subscribe(topic, self.types[topic], channel)
            elif not watched and topic in self.subscriptions_raw:
                self._unsubscribe(topic)

    def _subscribe(self, topic: str, type_name: str, channel) -> None:
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        from hydro_bringup.bag.definitions import message_class

        cls = message_class(type_name)
        if cls is None:
            self.get_logger().warning(f"not serving {topic}: no Python module for {type_name}")
            self.skipped.add(topic)
            return
        # best effort: matches every publisher and never holds one back
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE)
        log = channel.log

        def forward(data: bytes) -> None:
            log(data, log_time=time.time_ns())
            self.forwarded += 1

        self.subscriptions_raw[topic] = self.create_subscription(cls, topic, forward, qos,
                                                                 raw=True)

    def _unsubscribe(self, topic: str) -> None:
        sub = self.subscriptions_raw.pop(topic, None)
        if sub is not None:
            self.destroy_subscription(sub)

    def _on_parameter_event(self, event) -> None:
        from .foxglove_parameters import foxglove_parameter

        with self.listener.lock:
            watched = set(self.listener.parameter_subscriptions)
        if not watched:
            return
        changed = [foxglove_parameter(f"{event.node}.{p.name}", p.value)
                   for p in (*event.new_parameters, *event.changed_parameters)
                   if f"{event.node}.{p.name}" in watched]
        if changed:
            self.server.publish_parameter_values(changed)

    def diagnostics_values(self) -> dict:
        """Return what /diagnostics says about the live view."""
        return {"url": self.url, "channels": len(self.channels),
                "subscribed_topics": ",".join(sorted(self.subscriptions_raw)),
                "clients": len(self.listener.clients()), "forwarded": self.forwarded,
                "slow_client_reports": self.slow.total(),
                "slow_clients": ",".join(sorted(self.slow.reports)),
                "parameter_requests": self.parameters.requests,
                "parameters_refused": self.refused}

    def _publish_diagnostics(self) -> None:
        from hydro_ros import ros_interface as ri

        values = self.diagnostics_values()
        slow = time.monotonic() - self.slow.last_report < SLOW_CLIENT_WINDOW
        message = (f"client(s) {values['slow_clients']} too slow: the server drops their oldest "
                   "messages" if slow else
                   f"serving {values['channels']} topics to {values['clients']} client(s) on "
                   f"{self.url}")
        self.pub_diag.publish(ri.diagnostics(self, DIAGNOSTIC_NAME, ri.WARN if slow else ri.OK,
                                             message, values))

    def destroy_node(self) -> None:
        stop_server(self.server)
        self.parameters.close()
        logging.getLogger(SLOW_CLIENT_LOGGER).removeHandler(self.slow)
        super().destroy_node()


class BagServer:
    """
    Serve a bag's topics to Foxglove as the live view serves a running suite (`hydro replay`).

    Each topic whose schema the bag holds becomes a channel with that schema (ros2msg, as
    recorded) and encoding cdr; `log` forwards a message's bytes as they are replayed.
    """

    def __init__(self, bag, host: str, port: int, topics: set[str]) -> None:
        import foxglove
        from foxglove import Channel, Schema

        self.context = foxglove.Context()
        self.channels = {}
        self.skipped: dict[str, str] = {}
        for t in bag.topics.values():
            if t.name not in topics:
                continue
            encoding, text = bag.schemas.get(t.type, ("", ""))
            if encoding != "ros2msg" or not text:
                self.skipped[t.name] = f"the bag holds no ros2msg schema of {t.type}"
                continue
            self.channels[t.name] = Channel(
                t.name, message_encoding="cdr", context=self.context,
                schema=Schema(name=t.type, encoding=encoding, data=text.encode()))
        try:
            self.server = foxglove.start_server(name="hydro replay", host=host, port=port,
                                                supported_encodings=["cdr"],
                                                context=self.context,
                                                message_backlog_size=REPLAY_BACKLOG)
        except Exception as exc:
            raise ValueError(f"cannot serve on {host}:{port}: {exc}") from None
        self.url = f"ws://{host}:{self.server.port}"

    def subscribed(self) -> int:
        """Return how many channels a client subscribes to."""
        return sum(1 for c in self.channels.values() if c.has_sinks())

    def log(self, topic: str, data: bytes) -> None:
        channel = self.channels.get(topic)
        if channel is not None:
            channel.log(data, log_time=time.time_ns())

    def stop(self) -> None:
        stop_server(self.server)


def _jsonable(value):
    """Return a parameter's native value as JSON can hold it (bytes as a list)."""
    return list(value) if isinstance(value, (bytes, bytearray)) else value


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run hydro_bringup live_view``."""
    from hydro_ros.node_runner import run_node

    return run_node(LiveViewNode, args)


if __name__ == "__main__":
    sys.exit(main())
