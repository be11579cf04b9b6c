"""
The suite's own work per step, without DDS: its nodes in one process on an in-process bus.

The five loop nodes of a lockstep launch (the launcher's `node_processes`: the same classes and
parameters), or their skeletons (`skeleton.NODE_CLASSES`), are built in this process; every
publisher's `publish` serializes the message as rclpy would and queues the bytes, and a loop
hands each queued message to the subscriptions of its topic (raw bytes to a raw
subscription), in order. The loop then runs exactly as over DDS, one step after the other,
with no transport: what is left is each node's own work (decoding, the step, the message
filled) and the serialization, measured apart. `suite - skeleton` is what the nodes add to
the messaging (issue 28's "own CPU per step"), free of the 1.6-2.2x drift of DDS runs on
shared cores. `python -m hydro_bringup.bench node_work`.
"""
from __future__ import annotations

import collections
import importlib
import time
from pathlib import Path


class InProcessBus:
    """The nodes' publishers and subscriptions joined by a queue of serialized messages."""

    def __init__(self, nodes: list) -> None:
        from rclpy.serialization import deserialize_message, serialize_message

        self._serialize, self._deserialize = serialize_message, deserialize_message
        self.queue: collections.deque = collections.deque()
        self.subscriptions = collections.defaultdict(list)
        self.node_s: collections.Counter = collections.Counter()   # node name -> own work [s]
        self.serialize_s = 0.0
        self.delivered: collections.Counter = collections.Counter()   # topic -> messages
        for node in nodes:
            for sub in node.subscriptions:
                self.subscriptions[sub.topic_name].append((node.get_name(), sub))
            for pub in node.publishers:
                pub.publish = self._publisher(pub)

    def _publisher(self, pub):
        topic = pub.topic_name

        def publish(msg) -> None:
            if getattr(pub, "_enabled", True) is False:      # an inactive lifecycle publisher
                return
            start = time.perf_counter()
            data = msg if isinstance(msg, bytes) else self._serialize(msg)
            self.serialize_s += time.perf_counter() - start
            self.queue.append((topic, data))
        return publish

    def run(self, steps: int) -> int:
        """Deliver until `steps` more /clock messages went out (or nothing is queued)."""
        done = 0
        while self.queue and done < steps:
            topic, data = self.queue.popleft()
            done += topic == "/clock"
            self.delivered[topic] += 1
            for name, sub in self.subscriptions.get(topic, ()):
                start, serialized = time.perf_counter(), self.serialize_s
                sub.callback(data if sub.raw else self._deserialize(data, sub.msg_type))
                self.node_s[name] += (time.perf_counter() - start
                                      - (self.serialize_s - serialized))
        return done

    def reset(self) -> None:
        self.node_s.clear()
        self.delivered.clear()
        self.serialize_s = 0.0


def _build(skeleton: bool, scenario: str, duration: float) -> list:
    """Return the lockstep launch's loop nodes (or their skeletons), built in this process."""
    from rclpy.parameter import Parameter

    from hydro_plant.scenario import resolve
    from hydro_ros.roster import SUITE

    from hydro_bringup.launch.run import SuiteConfig, node_processes

    from .skeleton import NODE_CLASSES

    entries = {n.executable: n.entry for n in SUITE}
    cfg = SuiteConfig(scenario=resolve(scenario), duration=duration, compose=[])   # alone
    nodes = []
    for p in node_processes(cfg, scenario, Path("/nonexistent")):
        module, name = (NODE_CLASSES if skeleton else entries)[p.executable].split(":")
        cls = getattr(importlib.import_module(module), name)
        params = [Parameter(k, value=v) for k, v in p.parameters.items()]
        nodes.append(cls(parameter_overrides=params,
                         cli_args=["--ros-args", "-r", f"__node:={p.name}"]))
    return nodes


def measure(skeleton: bool, steps: int = 3000, warmup: int = 300,
            scenario: str = "nominal") -> dict:
    """
    Run the loop `warmup` then `steps` steps on the bus; return the CPU per step [s].

    {"cpu": the process's CPU per step, "serialize": rclpy's serialization's, "nodes":
    {node: its own work per step}, "steps": steps run}. rclpy must be initialised.
    """
    from hydro_plant.scenario import resolve

    period = resolve(scenario).control_period
    nodes = _build(skeleton, scenario, duration=(steps + warmup + 100) * period)
    try:
        bus = InProcessBus(nodes)
        plant = next(n for n in nodes if n.get_name() == "plant")
        plant.stepping.start()                 # what ~/start does (the launch holds the plant)
        plant._publish()                       # the measurement of step 0 (made before the bus)
        bus.run(warmup)
        bus.reset()
        cpu = time.process_time()
        done = bus.run(steps)
        cpu = time.process_time() - cpu
    finally:
        for node in nodes:
            node.destroy_node()
    if done < steps:
        raise RuntimeError(f"the loop on the bus stopped after {done} of {steps} steps")
    counts = set(bus.delivered.values())
    if len(counts) != 1:
        raise RuntimeError(f"not every topic had a message per step: {dict(bus.delivered)}")
    return {"cpu": cpu / steps, "serialize": bus.serialize_s / steps, "steps": steps,
            "nodes": {name: s / steps for name, s in bus.node_s.items()}}


def node_work(steps: int = 3000, rounds: int = 3) -> list[dict]:
    """
    Measure the suite against its skeleton on the bus, alternated `rounds` times; best of each.

    Rows: the whole process's CPU per step, the nodes' own work (suite - skeleton) and each
    node's share.
    """
    import rclpy

    own_context = not rclpy.ok()
    if own_context:
        rclpy.init()
    try:
        runs: dict[bool, list[dict]] = {False: [], True: []}
        for _ in range(rounds):
            for skeleton in (False, True):
                runs[skeleton].append(measure(skeleton, steps))
    finally:
        if own_context:
            rclpy.shutdown()
    suite = min(runs[False], key=lambda r: r["cpu"])
    floor = min(runs[True], key=lambda r: r["cpu"])
    note = (f"{steps} lockstep steps of nominal, best of {rounds} alternated; serialization "
            f"{1e6 * suite['serialize']:.0f} against {1e6 * floor['serialize']:.0f} us")
    rows = [{"figure": "in-process bus (no DDS), lockstep nominal: CPU per step, the suite",
             "value": 1e6 * suite["cpu"], "unit": "us", "reference": 1e6 * floor["cpu"],
             "reference_name": "its skeleton on the same bus",
             "ratio": suite["cpu"] / floor["cpu"], "note": note}]
    floor_nodes = floor["nodes"]             # a skeleton node runs under its suite node's name
    for name, own in sorted(suite["nodes"].items()):
        rows.append({"figure": f"in-process bus: {name}'s own work per step (serialization "
                               "apart)", "value": 1e6 * own, "unit": "us",
                     "reference": 1e6 * floor_nodes.get(name, float("nan")),
                     "reference_name": "its skeleton's",
                     "ratio": own / floor_nodes.get(name, float("nan")), "note": note})
    return rows
