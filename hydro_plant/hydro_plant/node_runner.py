"""Run an rclpy node the way every hydro executable does.

``--help`` prints the node's module docstring; SIGINT and SIGTERM shut down cleanly
(exit 0); a bad parameter file or value ends the process with one line naming it and
exit code 2, never a traceback.
"""
from __future__ import annotations

import signal
import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


def _raise_keyboard_interrupt(signum, frame):
    raise KeyboardInterrupt


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    user_args = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if "-h" in user_args or "--help" in user_args:
        module = sys.modules.get(getattr(factory, "__module__", ""), None)
        print((module.__doc__ if module is not None else None) or factory.__doc__ or "")
        print("Run with: ros2 run <package> <executable> --ros-args -p name:=value | --params-file FILE")
        return 0
    # SIGINT and SIGTERM raise KeyboardInterrupt in the spinning thread; shutdown follows in order.
    rclpy.init(args=argv, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _raise_keyboard_interrupt)
    signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    node = None
    try:
        node = factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # parameter and file errors: one clear line, no traceback
        from .parameters import ParameterError
        from rclpy.exceptions import ParameterException, InvalidParameterValueException

        if isinstance(exc, (ParameterError, ParameterException, InvalidParameterValueException, ValueError)):
            name = getattr(factory, "__name__", "node")
            print(f"{name}: refusing to start: {exc}", file=sys.stderr)
            rclpy.try_shutdown()
            return 2
        raise
    finally:
        if node is not None:
            try:
                node.destroy_node()
            except Exception:
                pass
        rclpy.try_shutdown()
    return 0
