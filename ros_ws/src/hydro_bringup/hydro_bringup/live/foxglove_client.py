"""
A client of the Foxglove WebSocket protocol, as the Foxglove app speaks it to a live view.

Subprotocol foxglove.sdk.v1 (the SDK's; foxglove.websocket.v1 is the older name of the same
protocol): the server's JSON text messages (serverInfo, advertise, unadvertise,
parameterValues, status) and binary message data (opcode 1: uint32 subscription id, uint64
timestamp [ns], payload; little endian); the client's subscribe, unsubscribe, getParameters,
setParameters and subscribeParameterUpdates. A thread reads everything the server sends as it
comes (an unbounded queue: the client never holds the server back unless asked to with
`read=False`). Used by the tests and `make bench`; it decodes nothing itself.

As a command, it reads and sets a live view's parameters from a terminal:
  python -m hydro_bringup.live.foxglove_client [--url URL] [--get NAME ...] [--set NAME=VALUE ...]
(`--help` says more).
"""
from __future__ import annotations

import argparse
import itertools
import json
import struct
import sys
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


def main(argv: list[str] | None = None) -> int:
    """Read or set a live view's parameters (``python -m hydro_bringup.live.foxglove_client``)."""
    p = argparse.ArgumentParser(
        prog="python -m hydro_bringup.live.foxglove_client",
        description="Read and set the parameters a live view (hydro launch --foxglove) serves, "
                    "as the Foxglove app's parameter panel does; prints each as NAME = VALUE and "
                    "the server's error statuses (a refusal and its reason).")
    p.add_argument("--url", default="ws://127.0.0.1:8765",
                   help="the live view (default ws://127.0.0.1:8765)")
    p.add_argument("--get", nargs="*", metavar="NAME",
                   help="parameters to read, /node.parameter (default, without --set: every "
                        "parameter of every node)")
    p.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE",
                   help="parameters to set, the value read as YAML (a number, bool or string), "
                        "e.g. /nec_controller.controller_bandwidth=7.5")
    p.add_argument("--timeout", type=float, default=10.0, metavar="S",
                   help="wait this long [s] to connect and for each answer (default 10)")
    args = p.parse_args(argv)
    import yaml

    values = {}
    for item in args.set:
        name, sep, text = item.partition("=")
        if not sep:
            p.error(f"--set takes NAME=VALUE, got {item!r}")
        values[name] = yaml.safe_load(text)
    try:
        client = FoxgloveClient(args.url, timeout=args.timeout)
    except (OSError, TimeoutError) as exc:
        print(f"foxglove_client: cannot connect to {args.url}: {exc}", file=sys.stderr)
        return 2
    try:
        answers = {}
        if values:
            answers.update(client.set_parameters(values, timeout=args.timeout))
        if args.get is not None or not values:
            answers.update(client.get_parameters(args.get or [], timeout=args.timeout))
    except TimeoutError as exc:
        print(f"foxglove_client: {exc}", file=sys.stderr)
        return 1
    finally:
        client.close()
    for name in sorted(answers):
        print(f"{name} = {answers[name]}")
    errors = [s["message"] for s in client.statuses if s.get("level") == 2]
    for message in errors:
        print(f"error: {message}", file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
