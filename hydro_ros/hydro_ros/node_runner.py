"""
Run an rclpy node the way every hydro executable does.

``--help`` prints the node's module docstring; SIGINT and SIGTERM shut down cleanly
(exit 0); a bad parameter file or value ends the process with one line naming it and
exit code 2, never a traceback.
"""
from __future__ import annotations

import gc
import os
import signal
import sys
import time
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from hydro_common.errors import ParameterError
from hydro_common.safe_yaml import load_yaml


_STOP = {"requested": False}


def _request_stop(signum, frame) -> None:
    _STOP["requested"] = True


def make_executor(context=None):
    """
    Make rclpy's EventsExecutor where it exists, else the SingleThreadedExecutor.

    The EventsExecutor (Jazzy, experimental) has less overhead per callback, which is what bounds
    the lockstep loop; the SingleThreadedExecutor is made otherwise or when
    HYDRO_EXECUTOR=single.
    """
    if os.environ.get("HYDRO_EXECUTOR", "events") == "events":
        try:
            from rclpy.experimental import EventsExecutor

            return EventsExecutor(context=context)
        except ImportError:  # pragma: no cover - older rclpy
            pass
    return SingleThreadedExecutor(context=context)


def refuse_unknown_parameters(node: Node) -> None:
    """
    Refuse overrides (-p, --params-file) of undeclared parameters.

    rclpy ignores them: a typo would go unnoticed.
    """
    declared = set(node._parameters) | {"use_sim_time", "start_type_description_service"}
    unknown = sorted(set(getattr(node, "_parameter_overrides", {})) - declared)
    if unknown:
        raise ValueError(f"unknown parameter(s) {', '.join(unknown)}; this node takes: "
                         + ", ".join(sorted(declared - {"use_sim_time",
                                                        "start_type_description_service"})))


def check_params_files(argv: list[str]) -> None:
    """
    Every --params-file must be a ROS 2 parameter file.

    A mapping of node names (or /**) to {ros__parameters: {...}}. rcl alone turns a YAML error into
    a traceback and silently accepts a file that is valid YAML of another shape.
    """
    import yaml

    ros_args = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    paths = [ros_args[i + 1] for i, a in enumerate(ros_args[:-1]) if a == "--params-file"]
    for path in paths:
        try:
            doc = load_yaml(path, "parameter file")
        except OSError as exc:
            raise ValueError(f"parameter file {path!r} cannot be read: {exc.strerror}") from None
        except yaml.YAMLError as exc:
            where = getattr(exc, "problem_mark", None)
            raise ValueError(f"parameter file {path!r} is not valid YAML"
                             + (f" (line {where.line + 1}, column {where.column + 1})" if where
                                else "")) from None
        if not isinstance(doc, dict) or not doc:
            raise ValueError(f"parameter file {path!r} must map node names to {{ros__parameters: "
                             f"{{...}}}}")
        for node_name, entry in doc.items():
            if not isinstance(entry, dict) or not isinstance(entry.get("ros__parameters"), dict):
                raise ValueError(f"parameter file {path!r}: entry {node_name!r} needs a "
                                 "'ros__parameters' mapping")


def help_requested(argv: list[str]) -> bool:
    """Return whether -h/--help comes before any --ros-args in `argv` (program name first)."""
    user_args = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    return "-h" in user_args or "--help" in user_args


def start_error(exc: Exception) -> str | None:
    """
    Return the one line for an error at start (bad argument, parameter or file), else None.

    None: not an error of the user's input, to be raised as it is.
    """
    from rclpy.exceptions import InvalidParameterValueException, ParameterException

    if type(exc).__name__ == "UnknownROSArgsError":
        return f"unknown ROS argument(s) {str(exc).split(', at /')[0].strip('[]')}"
    # RCLError is a RuntimeError: bad --ros-args
    if isinstance(exc, (ParameterError, ParameterException, InvalidParameterValueException,
                        ValueError, RuntimeError)):
        return str(exc).split(", at /")[0]
    return None


def install_stop_handlers() -> None:
    """SIGINT and SIGTERM only set a flag: the spin loop stops between callbacks."""
    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)


# hydro launch starts a node's process while it looks at the domain, with this variable naming a
# file it creates after the look: the process loads its modules meanwhile and joins the domain
# only then (so a refused launch put nothing on the domain)
START_GATE = "HYDRO_START_GATE"


def wait_for_start_gate(poll: float = 0.01) -> bool:
    """
    Wait for the file HYDRO_START_GATE names, if it is set (no ROS is touched before).

    Returns True at once when it is not set (a node started alone, by ros2 run), False if
    SIGINT or SIGTERM came first (the launch was refused: the process ends, exit 0).
    """
    path = os.environ.get(START_GATE)
    if not path:
        return True
    install_stop_handlers()
    while not os.path.exists(path):
        if _STOP["requested"]:
            return False
        time.sleep(poll)
    return True


def spin_until_stopped(executor, each_round: Callable[[], None] | None = None) -> None:
    """
    Spin `executor` until SIGINT/SIGTERM or shutdown, calling `each_round()` between callbacks.

    spin_once in a Python loop: the EventsExecutor's spin() does not run timers here, and the
    loop lets the signal handlers run between callbacks (seen within 0.1 s). What start-up
    made (modules, numba's and rclpy's objects) is frozen out of the garbage collector first:
    the loop's collections then look only at what the loop itself allocates.
    """
    gc.collect()
    gc.freeze()
    try:
        while rclpy.ok() and not _STOP["requested"]:
            executor.spin_once(timeout_sec=0.1)
            if each_round is not None:
                each_round()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


DELIVER_TIMEOUT = 2.0     # s a stopping node waits for its subscribers to take what it published


def deliver_published(nodes, timeout: float = DELIVER_TIMEOUT) -> bool:
    """
    Wait until every reliable subscriber has acknowledged what the nodes' publishers sent.

    A publisher's unacknowledged messages die with it: a subscriber that lags (a recorder on a
    loaded machine) would lose the run's last steps when the nodes stop. False on timeout.
    """
    from rclpy.duration import Duration
    from rclpy.qos import ReliabilityPolicy

    deadline = time.monotonic() + timeout
    for node in nodes:
        for pub in list(node.publishers):
            if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
                continue
            left = deadline - time.monotonic()
            if left <= 0 or not pub.wait_for_all_acked(Duration(seconds=left)):
                return False
    return True


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    if help_requested(argv):
        module = sys.modules.get(getattr(factory, "__module__", ""), None)
        print((module.__doc__ if module is not None else None) or factory.__doc__ or "")
        print("Run with: ros2 run <package> <executable> --ros-args -p name:=value | "
              "--params-file FILE")
        return 0
    name = os.path.basename(argv[0]) if argv else getattr(factory, "__name__", "node")
    try:
        check_params_files(argv)
        if not wait_for_start_gate():
            return 0
        rclpy.init(args=argv, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    except (ValueError, RuntimeError) as exc:
        print(f"{name}: refusing to start: {start_error(exc)}", file=sys.stderr)
        return 2
    install_stop_handlers()
    node = None
    try:
        node = factory()
        refuse_unknown_parameters(node)
        executor = make_executor()
        executor.add_node(node)
        spin_until_stopped(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # parameter and file errors: one clear line, no traceback
        text = start_error(exc) if not isinstance(exc, RuntimeError) else None
        if text is None:
            raise
        print(f"{name}: refusing to start: {text}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    finally:
        if node is not None:
            try:
                deliver_published([node])
                node.destroy_node()
            except Exception:
                pass
        rclpy.try_shutdown()
    return 0
