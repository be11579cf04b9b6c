"""
A client of the Foxglove WebSocket protocol, as the Foxglove app speaks it to a live view.

Subprotocol foxglove.sdk.v1 (the SDK's; foxglove.websocket.v1 is the older name of the same
protocol): the server's JSON text messages (serverInfo, advertise, unadvertise,
parameterValues, status) and binary message data (opcode 1: uint32 subscription id, uint64
timestamp [ns], payload; little endian); the client's subscribe, unsubscribe, getParameters,
setParameters and subscribeParameterUpdates. A thread reads everything the server sends as it
comes (an unbounded queue: the client never holds the server back unless asked to with
`read=False`). Used by the tests and `make bench`; it decodes nothing itself.
"""
from __future__ import annotations

import itertools
import json
import struct
import threading
import time
from dataclasses import dataclass

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01


@dataclass
class Received:
    """One message of a subscribed channel."""

    topic: str
    timestamp_ns: int
    payload: bytes


class FoxgloveClient:
    """Connect to `url` (ws://host:port) and keep what the server says."""

    def __init__(self, url: str, timeout: float = 10.0) -> None:
        from websockets.sync.client import connect

        deadline = time.monotonic() + timeout
        while True:
            try:
                # entered as its context manager (websockets >= 17.1 wants it), left in close()
                self.ws = connect(url, subprotocols=[SUBPROTOCOL], max_size=None, max_queue=None,
                                  open_timeout=timeout).__enter__()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        self.condition = threading.Condition()
        self.server_info: dict | None = None
        self.channels: dict[int, dict] = {}          # channel id -> advertised channel
        self.subscriptions: dict[int, int] = {}     # subscription id -> channel id
        self.messages: list[Received] = []
        self.parameter_values: dict[str, list] = {}  # request id -> parameters
        self.parameter_updates: list[dict] = []     # parameterValues without a request id
        self.statuses: list[dict] = []
        self.closed = False
        self._ids = itertools.count(1)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        try:
            for frame in self.ws:
                if isinstance(frame, bytes):
                    self._on_binary(frame)
                else:
                    self._on_text(json.loads(frame))
        except Exception:
            pass
        with self.condition:
            self.closed = True
            self.condition.notify_all()

    def _on_binary(self, frame: bytes) -> None:
        if frame[0] != MESSAGE_DATA:
            return
        subscription, timestamp = struct.unpack_from("<IQ", frame, 1)
        with self.condition:
            channel = self.channels.get(self.subscriptions.get(subscription, -1), {})
            self.messages.append(Received(channel.get("topic", ""), timestamp, frame[13:]))
            self.condition.notify_all()

    def _on_text(self, msg: dict) -> None:
        with self.condition:
            op = msg.get("op")
            if op == "serverInfo":
                self.server_info = msg
            elif op == "advertise":
                self.channels.update({c["id"]: c for c in msg["channels"]})
            elif op == "unadvertise":
                for cid in msg["channelIds"]:
                    self.channels.pop(cid, None)
            elif op == "parameterValues":
                if msg.get("id"):
                    self.parameter_values[msg["id"]] = msg["parameters"]
                else:
                    self.parameter_updates.append(msg)
            elif op == "status":
                self.statuses.append(msg)
            self.condition.notify_all()

    def wait(self, predicate, timeout: float, what: str):
        """Return predicate()'s first truthy value; TimeoutError naming `what` after timeout s."""
        deadline = time.monotonic() + timeout
        with self.condition:
            while True:
                value = predicate()
                if value:
                    return value
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self.closed:
                    raise TimeoutError(f"no {what} within {timeout:g} s")
                self.condition.wait(remaining)

    def channel(self, topic: str, timeout: float = 10.0) -> dict:
        """Return the advertised channel of `topic`, waiting for its advertisement."""
        return self.wait(lambda: next((c for c in self.channels.values() if c["topic"] == topic),
                                      None), timeout, f"advertisement of {topic}")

    def subscribe(self, topics: list[str], timeout: float = 10.0) -> None:
        """Subscribe to each topic (once advertised)."""
        subscriptions = []
        for topic in topics:
            channel = self.channel(topic, timeout)
            sid = next(self._ids)
            with self.condition:
                self.subscriptions[sid] = channel["id"]
            subscriptions.append({"id": sid, "channelId": channel["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def received(self, topic: str) -> list[Received]:
        with self.condition:
            return [m for m in self.messages if m.topic == topic]

    def get_parameters(self, names: list[str], timeout: float = 10.0) -> dict[str, object]:
        """Return {name: value} of the parameters asked for ([]: every parameter)."""
        rid = f"r{next(self._ids)}"
        self.ws.send(json.dumps({"op": "getParameters", "parameterNames": names, "id": rid}))
        self.wait(lambda: rid in self.parameter_values, timeout, "answer to getParameters")
        return {p["name"]: p.get("value") for p in self.parameter_values[rid]}

    def set_parameters(self, values: dict[str, object], timeout: float = 10.0,
                       types: dict[str, str] | None = None) -> dict[str, object]:
        """Set {name: value} (types: {name: "float64"}); return the values the server sent back."""
        rid = f"r{next(self._ids)}"
        params = [{"name": n, "value": v, **({"type": types[n]} if types and n in types else {})}
                  for n, v in values.items()]
        self.ws.send(json.dumps({"op": "setParameters", "parameters": params, "id": rid}))
        self.wait(lambda: rid in self.parameter_values, timeout, "answer to setParameters")
        return {p["name"]: p.get("value") for p in self.parameter_values[rid]}

    def subscribe_parameter_updates(self, names: list[str]) -> None:
        self.ws.send(json.dumps({"op": "subscribeParameterUpdates", "parameterNames": names}))

    def close(self) -> None:
        self.ws.close()
        self._reader.join(timeout=5.0)
