"""
The launcher's look at its DDS domain: suite nodes already there, and foreign nodes mid-run.

Two `hydro launch` runs on one ROS_DOMAIN_ID cross-talk (each plant takes the other's
commands, each controller the other's measurements), and a node left on the domain
(a held plant_node, a `ros2 topic pub`, a replayed bag) does the same to one run. Before
anything of its own joins the domain, the launcher looks at it for `DISCOVERY_WAIT` s (its
nodes' processes load their modules meanwhile and wait for its start gate,
hydro_ros.node_runner.wait_for_start_gate) and refuses
to start when suite nodes or publishers on the loop's topics are there
(`DomainBusy`, one line naming them). During the run its monitor looks at the graph every
`WATCH_PERIOD` s: a second node of one of the run's names, or a publisher on a loop topic
that is not the run's own (hydro_ros.publisher_guard's rule), is foreign; the run then
ends with an error naming it (its figures are not the scenario's).
"""
from __future__ import annotations

import math
import os
import time

from hydro_ros import ros_interface as ri
from hydro_ros.publisher_guard import UNKNOWN_NODE, foreign, is_unknown, qualified
from hydro_ros.roster import NAMES
from hydro_ros.ros_interface import graph_publishers

from .processes import LaunchError

# node names a suite puts on the graph (besides hydro_container_<n>)
# (a recorder is not one: `hydro record` beside a run is fine)
SUITE_NODES = (*NAMES, "hydro_launch_monitor")
# s the launcher looks at its domain before its nodes join it (at least; longer while the
# graph it sees still changes, up to 3x). A new participant learns of an idle one when that
# one next announces itself (Fast DDS: every 3 s): a new node saw an idle node 0.04-2.87 s
# after it started here (10 trials, 2026-12-19), so a 3 s look missed a held plant once in a
# full test run (the run then met it mid-way and failed, as it should, but did not refuse)
DISCOVERY_WAIT = 4.0
# the variable that sets another look [s] (hydro launch --discovery-wait S says it once): the
# tests, each run on a domain of its own that no earlier run left a node on, look for 1 s
DISCOVERY_WAIT_VARIABLE = "HYDRO_DISCOVERY_WAIT"
# s it then waits for suite nodes it saw to leave before it refuses: a process killed a moment
# ago stays on the graph until its DDS lease (Fast DDS: 20 s) runs out
BUSY_WAIT = 25.0
WATCH_PERIOD = 0.2          # s of wall time between two looks at the graph during the run


class DomainBusy(LaunchError):
    """Suite nodes already run on the launcher's domain; nothing was started."""


def domain_id() -> int:
    """Return the ROS domain of this process (ROS_DOMAIN_ID, default 0)."""
    try:
        return int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    except ValueError:
        return 0


def discovery_wait() -> float:
    """Return the look at the domain [s]: HYDRO_DISCOVERY_WAIT if set, else DISCOVERY_WAIT."""
    given = os.environ.get(DISCOVERY_WAIT_VARIABLE, "").strip()
    if not given:
        return DISCOVERY_WAIT
    try:
        wait = float(given)
    except ValueError:
        wait = math.nan
    if not 0.0 <= wait <= 60.0:
        raise LaunchError(f"{DISCOVERY_WAIT_VARIABLE}={given!r}: must be a time in [0, 60] s")
    return wait


def is_suite_node(name: str) -> bool:
    return name in SUITE_NODES or name.startswith("hydro_container")


def loop_rules(injected: str | None = None) -> dict[str, set[str] | None]:
    """Return the loop's topics (resolved) -> who may publish there (PUBLISHER_OF)."""
    rules = {qualified(t): (None if who is None else {qualified(who)})
             for t, who in ri.PUBLISHER_OF.items()}
    if injected is not None:
        rules[qualified(injected)] = {qualified("fault_injector")}
    return rules


def node_names(node) -> list[str]:
    """Return every node on the graph, fully qualified, a name twice if two nodes have it."""
    return [qualified(n, ns) for n, ns in node.get_node_names_and_namespaces()]


def occupants(node, own_name: str) -> list[str]:
    """Return the suite nodes and the publishers on the loop's topics the graph shows, but us."""
    names = node_names(node)
    if own_name in names:
        names.remove(own_name)
    found = sorted({n for n in names if is_suite_node(n.rsplit("/", 1)[1])})
    publishers = sorted({p.node for t in loop_rules() for p in graph_publishers(node, t)}
                        - set(found))
    return found + [f"{p} (publishing on the loop's topics)" for p in publishers]


def refuse_if_busy(node, executor, own_name: str, wait: float = DISCOVERY_WAIT,
                   busy_wait: float = BUSY_WAIT, say=None) -> None:
    """
    Look at the domain for `wait` s; raise DomainBusy naming any suite node or loop publisher.

    Any found are given `busy_wait` s more to leave (a node killed a moment ago stays on the
    graph until its DDS lease runs out), said through `say(line)`. `own_name`: this
    launcher's monitor node (fully qualified), seen once as itself.
    """
    start = time.monotonic()
    seen, changed = node_names(node), start
    while time.monotonic() - start < wait or (time.monotonic() - changed < 0.5
                                              and time.monotonic() - start < 3 * wait):
        executor.spin_once(timeout_sec=0.05)
        now = node_names(node)
        if sorted(now) != sorted(seen):
            seen, changed = now, time.monotonic()
    found = occupants(node, own_name)
    if found and busy_wait > 0:
        if say is not None:
            say(f"ROS domain {domain_id()} has {', '.join(found)}: waiting up to {busy_wait:g} s "
                "for them to leave (a node killed a moment ago stays until its DDS lease ends)")
        deadline = time.monotonic() + busy_wait
        while found and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
            found = occupants(node, own_name)
    if found:
        raise DomainBusy(f"suite nodes already run on ROS domain {domain_id()}: "
                         f"{', '.join(found)}; stop them, or run on another domain "
                         "(--domain-id N or ROS_DOMAIN_ID)")


class ForeignWatch:
    """
    The run's graph during the loop: every foreign node and publisher met (`met`, in order).

    `own`: the run's node names (fully qualified, the monitor's included); `rules`: the loop's
    topics and who may publish there.
    """

    def __init__(self, node, own: list[str], rules: dict, period: float = WATCH_PERIOD) -> None:
        self.node, self.own, self.rules, self.period = node, set(own), rules, period
        self.met: dict[str, None] = {}
        self.names: dict[str, str] = {}      # endpoint GID -> its node, once the graph knew it
        self._next = 0.0

    def poll(self) -> None:
        """Look at the graph if `period` s passed since the last look."""
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.period
        names = node_names(self.node)
        for name in sorted(set(names)):
            short = name.rsplit("/", 1)[1]
            if (name in self.own or is_suite_node(short)) and names.count(name) > 1:
                self.met.setdefault(f"a second node {name} (another suite on the domain?)", None)
            elif name not in self.own and is_suite_node(short):
                self.met.setdefault(f"suite node {name} of another run", None)
        for topic, allowed in self.rules.items():
            publishers = graph_publishers(self.node, topic)
            self.names.update((p.gid, p.node) for p in publishers if not is_unknown(p))
            for p in foreign(publishers, allowed):
                if not is_unknown(p):
                    self.met.setdefault(str(p), None)

    def report(self) -> list[str]:
        """Return what was met, one line each, in the order met."""
        return list(self.met)


def named_by_gid(seen: list[dict[str, str]], names: dict[str, str]) -> list[dict[str, str]]:
    """
    Return publishers as `PublisherGuard.seen_json` gives them, named by `names` (GID -> node).

    A node's endpoints reach the graph a moment before its name: a guard that met one then
    reports it unknown; the launcher's watch, which looked at the graph until the run's end,
    knows it.
    """
    out = []
    for p in seen:
        node = names.get(p.get("gid", ""))
        if node is not None and p.get("node") == UNKNOWN_NODE:
            namespace, _, name = node.rpartition("/")
            p = {**p, "node": name, "namespace": namespace or "/"}
        out.append(p)
    return out
