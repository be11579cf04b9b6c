"""
Every node's parameters for Foxglove's parameter capability, through the nodes' own services.

The live view answers Foxglove's getParameters and setParameters the way foxglove_bridge does:
a parameter is named `/node.parameter` (the node's fully qualified name, a dot, the ROS
parameter name); reads go through each node's standard `~/list_parameters` and
`~/get_parameters` services (rcl_interfaces), writes through `~/set_parameters`, so the node's
own descriptors (ranges, read-only) and its on-set callback decide, and a refusal comes back with
the node's reason, as it would over ROS.

The calls run on a node of their own whose executor spins in a thread of its own; each request
(from whatever thread asks: the Foxglove server's, one per client) sends its calls and waits for
its own answers only, so one slow or bad request never holds up another. What can be known at
once is answered at once: a node not on the graph, or a parameter the node does not declare
(each node's names are listed once, when it is first seen, and again on every full read), is
refused without a call, naming what is there.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

from hydro_ros.parameter_values import (BOOL, BOOL_ARRAY, BYTE_ARRAY, DOUBLE, DOUBLE_ARRAY,
                                        INTEGER, INTEGER_ARRAY, NOT_SET, STRING, STRING_ARRAY,
                                        native_value)


def split_name(name: str) -> tuple[str, str]:
    """
    Return (node, parameter) of a Foxglove parameter name `/ns/node.parameter`.

    A node name holds no dot, a parameter name may (`qos_overrides./clock.publisher.depth`), so
    the first dot splits. Raises ValueError naming a name that is not of that form.
    """
    node, dot, parameter = name.partition(".")
    if not dot or not node.startswith("/") or len(node) < 2 or not parameter:
        raise ValueError(f"parameter name {name!r} is not /node.parameter (e.g. "
                         "/nec_controller.controller_bandwidth)")
    return node, parameter


def ros_value(native, declared_type: int):
    """
    Return the rcl_interfaces/ParameterValue of `native` for a parameter of `declared_type`.

    JSON cannot tell 8 from 8.0, so a whole number for a double parameter becomes a double (as
    foxglove_bridge does); a value of any other type keeps its own, and the node refuses it with
    its reason. Raises ValueError for a value no ROS parameter can hold.
    """
    from rcl_interfaces.msg import ParameterValue

    msg = ParameterValue()
    if isinstance(native, bool):
        msg.type, msg.bool_value = BOOL, native
    elif isinstance(native, int) and declared_type == DOUBLE:
        msg.type, msg.double_value = DOUBLE, float(native)
    elif isinstance(native, int):
        msg.type, msg.integer_value = INTEGER, native
    elif isinstance(native, float):
        msg.type, msg.double_value = DOUBLE, native
    elif isinstance(native, str):
        msg.type, msg.string_value = STRING, native
    elif isinstance(native, (bytes, bytearray)):
        msg.type, msg.byte_array_value = BYTE_ARRAY, [bytes([b]) for b in native]
    elif isinstance(native, list) and all(isinstance(v, bool) for v in native) and native:
        msg.type, msg.bool_array_value = BOOL_ARRAY, native
    elif isinstance(native, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                          for v in native):
        if declared_type == INTEGER_ARRAY and all(isinstance(v, int) for v in native):
            msg.type, msg.integer_array_value = INTEGER_ARRAY, native
        else:
            msg.type, msg.double_array_value = DOUBLE_ARRAY, [float(v) for v in native]
    elif isinstance(native, list) and all(isinstance(v, str) for v in native):
        msg.type, msg.string_array_value = STRING_ARRAY, native
    else:
        raise ValueError(f"a ROS parameter cannot hold {native!r}")
    return msg


def foxglove_parameter(name: str, value):
    """Return the foxglove.Parameter of a ROS ParameterValue (a double stays a double)."""
    from foxglove import Parameter, ParameterType

    native = native_value(value)
    if value.type == DOUBLE:
        return Parameter(name, value=float(native), type=ParameterType.Float64)
    if value.type == DOUBLE_ARRAY:
        return Parameter(name, value=[float(v) for v in native],
                         type=ParameterType.Float64Array)
    if value.type == BYTE_ARRAY:
        return Parameter(name, value=native, type=ParameterType.ByteArray)
    return Parameter(name, value=native)


@dataclass
class SetOutcome:
    """What a node said to one parameter write."""

    name: str               # /node.parameter
    successful: bool
    reason: str             # the node's reason when refused ("" when accepted)
    old: object = None      # the value before (native; None when not read)
    new: object = None      # the value sent (native)


@dataclass
class Reading:
    """The answer to one read: the values, and the nodes that did not answer in time."""

    values: list = field(default_factory=list)      # [(/node.parameter, ParameterValue)]
    silent: list = field(default_factory=list)      # fully qualified names of nodes


class ParameterBridge:
    """
    Read and write the parameters of the nodes on the graph through their services.

    `exclude`: fully qualified names of nodes not to serve (the live view's own).
    `timeout` [s]: how long one request waits for the nodes' answers.
    """

    def __init__(self, context, name: str, exclude: set[str], timeout: float = 5.0) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        # its own name whatever the process's remappings (-r __node:= names the live view)
        self.node = rclpy.create_node(name, context=context, start_parameter_services=False,
                                      use_global_arguments=False)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.exclude = set(exclude) | {self.node.get_fully_qualified_name()}
        self.timeout = timeout
        self.lock = threading.Lock()            # the clients and the names; never held waiting
        self.clients: dict[tuple[str, str], object] = {}
        self.names: dict[str, set[str]] = {}    # node -> its declared parameters, as listed
        self.listing: set[str] = set()          # nodes whose list is under way
        self.requests = 0
        self.spinner = threading.Thread(target=self._spin, daemon=True)
        self.spinner.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:       # shut down under it: nothing left to answer
            pass

    def close(self) -> None:
        self.executor.shutdown()
        self.spinner.join(timeout=2.0)
        self.node.destroy_node()

    def _client(self, node: str, service: str):
        from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters

        kind = {"list_parameters": ListParameters, "get_parameters": GetParameters,
                "set_parameters": SetParameters}[service]
        key = (node, service)
        with self.lock:
            if key not in self.clients:
                self.clients[key] = self.node.create_client(kind, f"{node}/{service}")
            return self.clients[key]

    def nodes(self) -> list[str]:
        """Return the nodes offering parameter services, fully qualified, sorted."""
        services = {name for name, _ in self.node.get_service_names_and_types()}
        found = []
        for name, ns in self.node.get_node_names_and_namespaces():
            fqn = f"{ns.rstrip('/')}/{name}"
            if fqn not in self.exclude and f"{fqn}/list_parameters" in services:
                found.append(fqn)
        return sorted(set(found))

    def _ready(self, clients: list, deadline: float) -> bool:
        """Wait until every client's service is discovered (or the deadline); True if all are."""
        while not all(c.service_is_ready() for c in clients):
            if time.monotonic() >= deadline:
                return False
            # discovery has no event rclpy hands out: look again shortly
            time.sleep(0.005)
        return True

    def _call_all(self, calls: list[tuple[str, str, object]]) -> dict[str, object]:
        """Send each (node, service, request) at once; return node -> response (None: none)."""
        deadline = time.monotonic() + self.timeout
        clients = {node: self._client(node, service) for node, service, _ in calls}
        self._ready(list(clients.values()), deadline)
        done = threading.Condition()
        futures = {}
        for node, _, request in calls:
            if clients[node].service_is_ready():
                futures[node] = clients[node].call_async(request)
                futures[node].add_done_callback(lambda _f: _notify(done))
        with done:
            done.wait_for(lambda: all(f.done() for f in futures.values()),
                          max(0.0, deadline - time.monotonic()))
        out = {}
        for node, _, _ in calls:
            future = futures.get(node)
            out[node] = future.result() if future is not None and future.done() else None
            if future is not None and not future.done():
                future.cancel()
        return out

    def _list(self, nodes: list[str]) -> dict[str, list[str]]:
        """List the nodes' parameters (remembered for the refusals); node -> names."""
        from rcl_interfaces.srv import ListParameters

        listed = self._call_all([(n, "list_parameters", ListParameters.Request()) for n in nodes])
        names = {n: sorted(r.result.names) for n, r in listed.items() if r is not None}
        with self.lock:
            self.names.update({n: set(v) for n, v in names.items()})
        return names

    def warm(self) -> None:
        """List, in the background, the parameters of every node on the graph not yet listed."""
        with self.lock:
            new = [n for n in self.nodes() if n not in self.names and n not in self.listing]
            self.listing.update(new)
        for node in new:
            threading.Thread(target=self._warm, args=(node,), daemon=True).start()

    def _warm(self, node: str) -> None:
        try:
            self._list([node])
        finally:
            with self.lock:
                self.listing.discard(node)

    def read(self, names: list[str]) -> Reading:
        """
        Return the values of `names`, or of every node's every one, and who did not answer.

        A node that does not answer within the timeout is left out and named in `silent`; a
        name not of the form /node.parameter raises ValueError.
        """
        from rcl_interfaces.srv import GetParameters

        with self.lock:
            self.requests += 1
        reading = Reading()
        wanted: dict[str, list[str]] = {}
        if names:
            graph = set(self.nodes())
            for name in names:
                node, parameter = split_name(name)
                wanted.setdefault(node, []).append(parameter)
            # a node not on the graph cannot answer: said at once, never waited for
            reading.silent += [n for n in wanted if n not in graph]
            wanted = {n: p for n, p in wanted.items() if n in graph}
        else:
            nodes = self.nodes()
            wanted = self._list(nodes)
            reading.silent += [n for n in nodes if n not in wanted]
        got = self._call_all([(n, "get_parameters", GetParameters.Request(names=params))
                              for n, params in wanted.items()])
        for node, response in got.items():
            if response is None:
                reading.silent.append(node)
                continue
            reading.values += [(f"{node}.{p}", v) for p, v in zip(wanted[node], response.values)]
        reading.silent.sort()
        return reading

    def get(self, names: list[str]) -> list[tuple[str, object]]:
        """Return [(/node.parameter, ParameterValue)] of `names` (read()'s values)."""
        return self.read(names).values

    def refusal(self, node: str, parameter: str, graph: list[str]) -> str | None:
        """
        Return why /node.parameter is refused at once (None: ask the node).

        A node not on the graph, or a parameter not among the node's listed ones.
        """
        if node not in graph:
            return f"no node {node}; nodes: {', '.join(graph) or 'none'}"
        with self.lock:
            declared = self.names.get(node)
        if declared is not None and parameter not in declared:
            return (f"no parameter {parameter} on {node}; it has: "
                    f"{', '.join(sorted(declared))}")
        return None

    def set(self, values: list[tuple[str, object]]) -> list[SetOutcome]:
        """
        Write [(/node.parameter, native value)]; return what each node said to each.

        Refused at once: a node not on the graph, a parameter the node does not declare. The
        rest is converted for its parameter's declared type (read first), then sent in one
        SetParameters request per node, so the node's range checks and on-set callback decide.
        """
        from rcl_interfaces.msg import Parameter
        from rcl_interfaces.srv import SetParameters

        with self.lock:
            self.requests += 1
        graph = self.nodes()
        outcomes: list[SetOutcome] = []
        asked = []
        for name, native in values:
            node, parameter = split_name(name)
            reason = self.refusal(node, parameter, graph)
            if reason is not None:
                outcomes.append(SetOutcome(name, False, reason, new=native))
            else:
                asked.append((name, native))
        if not asked:
            return outcomes
        current = dict(self.read([name for name, _ in asked]).values)
        by_node: dict[str, list[tuple[str, object, object]]] = {}
        for name, native in asked:
            node, parameter = split_name(name)
            declared = current.get(name)
            if declared is None:
                outcomes.append(SetOutcome(name, False, f"node {node} did not answer within "
                                           f"{self.timeout:g} s", new=native))
                continue
            if declared.type == NOT_SET:
                names = self._list([node]).get(node, [])
                outcomes.append(SetOutcome(name, False, f"no parameter {parameter} on {node}; "
                                           f"it has: {', '.join(names)}", new=native))
                continue
            try:
                value = ros_value(native, declared.type)
            except ValueError as exc:
                outcomes.append(SetOutcome(name, False, str(exc), new=native))
                continue
            by_node.setdefault(node, []).append((parameter, value, native_value(declared)))
        answers = self._call_all([
            (node, "set_parameters", SetParameters.Request(
                parameters=[Parameter(name=p, value=v) for p, v, _ in items]))
            for node, items in by_node.items()])
        for node, items in by_node.items():
            response = answers.get(node)
            for index, (parameter, value, old) in enumerate(items):
                name = f"{node}.{parameter}"
                if response is None:
                    outcomes.append(SetOutcome(name, False, f"node {node} did not answer "
                                               f"within {self.timeout:g} s", old,
                                               native_value(value)))
                    continue
                result = response.results[index]
                outcomes.append(SetOutcome(name, bool(result.successful),
                                           "" if result.successful else result.reason, old,
                                           native_value(value)))
        return outcomes


def _notify(condition: threading.Condition) -> None:
    with condition:
        condition.notify_all()
