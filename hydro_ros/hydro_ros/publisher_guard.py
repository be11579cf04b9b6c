"""
The stray-publisher guard, without ROS: which publishers on a node's input topics are foreign.

On an open ROS graph any process on the domain (a mistyped `ros2 topic pub`, a second
copy of the suite, a replayed bag) can publish on the topics a node consumes, and DDS
security is not available in the wheels' Fast DDS. So each node checks the publishers
the graph shows on its inputs. A topic's rule is the set of node names (fully qualified,
`/namespace/name`) allowed to publish on it, or None for "any node"; in both cases every
allowed name may publish at most once: a second publisher under the same name (a second
suite on the domain) makes every publisher of that name foreign, since a message does not
say which of them sent it. A publisher whose node the graph does not know yet (Fast DDS
announces a node's name a moment after its endpoints) is foreign too, at once where
`unknown_grace` is 0 (the plant's command topic: the valve stays at null until it is
known), else once it has stayed unknown that long (the other nodes: their own suite's
nodes in other processes are unknown for a few ms after discovery).

`ros_interface.GraphGuard` feeds this from `get_publishers_info_by_topic`.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass
from typing import Callable, Collection, Mapping

UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"          # rmw's node name before the node is known


def qualified(name: str, namespace: str = "/") -> str:
    """Return the fully qualified node name `/namespace/name` (`name` kept if absolute)."""
    if name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"


@dataclass(frozen=True)
class Publisher:
    """One publisher endpoint on the graph: its topic, its node and its endpoint GID (hex)."""

    topic: str
    node: str           # fully qualified node name, "/" + UNKNOWN_NODE when not known yet
    gid: str

    def __str__(self) -> str:
        return f"{self.node} on {self.topic} (endpoint gid {self.gid})"

    def as_dict(self) -> dict[str, str]:
        """Return the publisher as the launcher's JSON gives it: node, namespace, gid, topic."""
        namespace, _, name = self.node.rpartition("/")
        return {"node": name, "namespace": namespace or "/", "gid": self.gid,
                "topic": self.topic}


def is_unknown(p: Publisher) -> bool:
    """Return whether the graph does not know the publisher's node by name yet."""
    return p.node.endswith("/" + UNKNOWN_NODE)


def foreign(publishers: Collection[Publisher], allowed: Collection[str] | None) -> list[Publisher]:
    """
    Return the foreign ones among the publishers on one topic.

    `allowed`: fully qualified node names that may publish (None: any node); every
    publisher of a name not allowed is foreign, and so is every publisher of a name that
    publishes more than once (which one is ours cannot be told), and every publisher of an
    unknown node.
    """
    per_node: dict[str, int] = {}
    for p in publishers:
        per_node[p.node] = per_node.get(p.node, 0) + 1
    return sorted((p for p in publishers
                   if per_node[p.node] > 1 or is_unknown(p)
                   or (allowed is not None and p.node not in allowed)),
                  key=lambda p: (p.topic, p.node, p.gid))


class PublisherGuard:
    """
    The guard of one node over the topics it consumes.

    `rules`: resolved topic -> allowed fully qualified node names (None: any node, each
    once). `check(topic, publishers)` takes the graph's publishers on a topic; `foreign`
    holds the foreign publishers of now per topic, `seen` every foreign publisher met
    since the start (for the end-of-run report). `on_change(appeared, gone)` is called
    when the foreign set changes (to log it).
    """

    def __init__(self, rules: Mapping[str, Collection[str] | None],
                 on_change: Callable[[list[Publisher], list[Publisher]], None] | None = None,
                 unknown_grace: float = 0.0, clock: Callable[[], float] = time.monotonic
                 ) -> None:
        """`unknown_grace` [s]: how long a publisher of an unknown node is not yet foreign."""
        self.rules = dict(rules)
        self.on_change = on_change
        self.unknown_grace, self.clock = unknown_grace, clock
        self._unknown_since: dict[tuple[str, str], float] = {}
        self.foreign: dict[str, list[Publisher]] = {t: [] for t in self.rules}
        self.seen: dict[Publisher, None] = {}          # insertion-ordered set
        self.changes = 0

    @property
    def clear(self) -> bool:
        """Return whether no input topic has a foreign publisher now."""
        return not any(self.foreign.values())

    def pending_topics(self) -> set[str]:
        """Return the topics with a publisher of an unknown node not yet foreign (in its grace)."""
        return {topic for topic, _ in self._unknown_since}

    def now_foreign(self) -> list[Publisher]:
        return [p for topic in self.rules for p in self.foreign[topic]]

    def check(self, topic: str, publishers: Collection[Publisher]) -> bool:
        """Take the publishers on `topic` now; return whether it has a foreign one."""
        found = foreign(publishers, self.rules[topic])
        for p in publishers:
            if not is_unknown(p):        # known now: if it was met unknown, it was not foreign
                for q in [q for q in self.seen if q.gid == p.gid and q.topic == p.topic
                          and is_unknown(q) and p not in found]:
                    del self.seen[q]
        if self.unknown_grace > 0:
            now = self.clock()
            unknown = {(p.topic, p.gid) for p in publishers if is_unknown(p)}
            self._unknown_since = {key: self._unknown_since.get(key, now) for key in unknown
                                   } | {k: v for k, v in self._unknown_since.items()
                                        if k[0] != topic}
            found = [p for p in found if not is_unknown(p)
                     or now - self._unknown_since[(p.topic, p.gid)] >= self.unknown_grace]
        before = self.foreign[topic]
        if found != before:
            self.changes += 1
            self.foreign[topic] = found
            for p in found:
                self._remember(p)
            if self.on_change is not None:
                self.on_change([p for p in found if p not in before],
                               [p for p in before if p not in found])
        return bool(found)

    def _remember(self, p: Publisher) -> None:
        """Keep `p` among those met; once its node is known, in place of it unknown."""
        if is_unknown(p) and any(q.gid == p.gid and q.topic == p.topic for q in self.seen):
            return
        for q in [q for q in self.seen if q.gid == p.gid and q.topic == p.topic and is_unknown(q)]:
            del self.seen[q]
        self.seen.setdefault(p, None)

    def summary(self, publishers: Collection[Publisher]) -> str:
        """Return the publishers as one line (node, namespace, gid, topic), "" for none."""
        return "; ".join(map(str, publishers))

    def seen_json(self, topics: Collection[str] | None = None) -> str:
        """Return every foreign publisher met (on `topics`, default all) as a JSON list."""
        return json.dumps([p.as_dict() for p in self.seen if topics is None or p.topic in topics])


def parse_seen(text: str) -> list[dict[str, str]]:
    """Return the publishers of `PublisherGuard.seen_json` (an empty list for "" or bad JSON)."""
    try:
        value = json.loads(text) if text else []
    except ValueError:
        return []
    return value if isinstance(value, list) else []
