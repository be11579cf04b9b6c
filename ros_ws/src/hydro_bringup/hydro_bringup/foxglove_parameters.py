"""
Every node's parameters for Foxglove's parameter capability, through the nodes' own services.

The live view answers Foxglove's getParameters and setParameters the way foxglove_bridge does:
a parameter is named `/node.parameter` (the node's fully qualified name, a dot, the ROS
parameter name); reads go through each node's standard `~/list_parameters` and
`~/get_parameters` services (rcl_interfaces), writes through `~/set_parameters`, so the node's
own descriptors (ranges, read-only) and its on-set callback decide, and a refusal comes back with
the node's reason, as it would over ROS.

The calls run on a node of their own with a private executor, serialised by a lock, from
whatever thread asks (the Foxglove server's): nothing here runs on, or waits for, the
executor of the live view's topics.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass

# rcl_interfaces/msg/ParameterType
NOT_SET, BOOL, INTEGER, DOUBLE, STRING, BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, \
    STRING_ARRAY = range(10)
FIELDS = {BOOL: "bool_value", INTEGER: "integer_value", DOUBLE: "double_value",
          STRING: "string_value", BYTE_ARRAY: "byte_array_value", BOOL_ARRAY: "bool_array_value",
          INTEGER_ARRAY: "integer_array_value", DOUBLE_ARRAY: "double_array_value",
          STRING_ARRAY: "string_array_value"}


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


def native_value(value) -> object:
    """Return the Python value of an rcl_interfaces/ParameterValue (None when not set)."""
    field = FIELDS.get(value.type)
    if field is None:
        return None
    native = getattr(value, field)
    if value.type == BYTE_ARRAY:
        return bytes(b if isinstance(b, int) else ord(b) for b in native)
    if value.type in (BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY):
        return list(native)
    return native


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
        self.lock = threading.Lock()
        self.clients: dict[tuple[str, str], object] = {}
        self.requests = 0

    def close(self) -> None:
        with self.lock:
            self.executor.shutdown()
            self.node.destroy_node()

    def _client(self, node: str, service: str):
        from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters

        kind = {"list_parameters": ListParameters, "get_parameters": GetParameters,
                "set_parameters": SetParameters}[service]
        key = (node, service)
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

    def _call_all(self, calls: list[tuple[str, str, object]]) -> dict[str, object]:
        """Send each (node, service, request) at once; return node -> response (None: none)."""
        futures = {}
        for node, service, request in calls:
            client = self._client(node, service)
            futures[node] = client.call_async(request) if client.service_is_ready() else None
        deadline = time.monotonic() + self.timeout
        pending = [f for f in futures.values() if f is not None]
        while any(not f.done() for f in pending) and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
        out = {}
        for node, future in futures.items():
            out[node] = future.result() if future is not None and future.done() else None
            if future is not None and not future.done():
                future.cancel()
        return out

    def _await_services(self, nodes: list[str], service: str) -> None:
        """Give new clients up to `timeout` s to discover their services."""
        deadline = time.monotonic() + self.timeout
        clients = [self._client(n, service) for n in nodes]
        while not all(c.service_is_ready() for c in clients) and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def get(self, names: list[str]) -> list[tuple[str, object]]:
        """
        Return [(/node.parameter, ParameterValue)] of `names`, or of every node's every one.

        A node that does not answer within the timeout is left out; a name not of the form
        /node.parameter raises ValueError.
        """
        from rcl_interfaces.srv import GetParameters, ListParameters

        with self.lock:
            self.requests += 1
            wanted: dict[str, list[str]] = {}
            if names:
                for name in names:
                    node, parameter = split_name(name)
                    wanted.setdefault(node, []).append(parameter)
            else:
                nodes = self.nodes()
                self._await_services(nodes, "list_parameters")
                listed = self._call_all([(n, "list_parameters", ListParameters.Request())
                                         for n in nodes])
                wanted = {n: sorted(r.result.names) for n, r in listed.items() if r is not None}
            self._await_services(list(wanted), "get_parameters")
            got = self._call_all([(n, "get_parameters", GetParameters.Request(names=params))
                                  for n, params in wanted.items()])
            out = []
            for node, response in got.items():
                if response is None:
                    continue
                out += [(f"{node}.{p}", v) for p, v in zip(wanted[node], response.values)]
            return out

    def set(self, values: list[tuple[str, object]]) -> list[SetOutcome]:
        """
        Write [(/node.parameter, native value)]; return what each node said to each.

        Each value is converted for its parameter's declared type (read first), then sent in one
        SetParameters request per node, so the node's range checks and on-set callback decide.
        """
        from rcl_interfaces.msg import Parameter
        from rcl_interfaces.srv import SetParameters

        current = dict(self.get([name for name, _ in values]))
        with self.lock:
            self.requests += 1
            by_node: dict[str, list[tuple[str, object]]] = {}
            outcomes: list[SetOutcome] = []
            for name, native in values:
                node, parameter = split_name(name)
                declared = current.get(name)
                if declared is None:
                    outcomes.append(SetOutcome(name, False, f"node {node} did not answer"))
                    continue
                try:
                    value = ros_value(native, declared.type)
                except ValueError as exc:
                    outcomes.append(SetOutcome(name, False, str(exc)))
                    continue
                by_node.setdefault(node, []).append((parameter, value))
            self._await_services(list(by_node), "set_parameters")
            answers = self._call_all([
                (node, "set_parameters", SetParameters.Request(
                    parameters=[Parameter(name=p, value=v) for p, v in items]))
                for node, items in by_node.items()])
            for node, items in by_node.items():
                response = answers.get(node)
                for index, (parameter, _) in enumerate(items):
                    name = f"{node}.{parameter}"
                    if response is None:
                        outcomes.append(SetOutcome(name, False, f"node {node} did not answer "
                                                   f"within {self.timeout:g} s"))
                        continue
                    result = response.results[index]
                    outcomes.append(SetOutcome(name, bool(result.successful),
                                               "" if result.successful else result.reason))
            return outcomes
