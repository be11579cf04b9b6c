"""
What every node of the suite shares: its mode, its /diagnostics and its entry point.

A node of the suite is an adapter: parameters in, messages decoded, one ROS-free step called,
messages out. `SuiteNode` is the part that is the same for all of them (mixed into an rclpy
Node or LifecycleNode): the `mode` parameter (lockstep | realtime), a 1 Hz /diagnostics status
built from the node's `diagnostic_status()`, and the stray-publisher guard on its inputs;
`main_of` makes a node class an executable (`node_runner.run_node`).
"""
from __future__ import annotations

import sys
from typing import Callable

from . import ros_interface as ri
from .node_runner import run_node

MODES = ("lockstep", "realtime")


def choice(name: str, value: str, choices) -> str:
    """Return a parameter's value if it is one of `choices`, else refuse it in one line."""
    if value not in choices:
        raise ValueError(f"parameter '{name}' must be one of {', '.join(choices)}, got "
                         f"{value!r}")
    return value


class SuiteNode:
    """The mode, the diagnostics and the input guard of a suite node (a mixin over Node)."""

    diagnostics_name = ""

    def declare_mode(self) -> str:
        """Declare and check the read-only `mode` parameter; return it."""
        return choice("mode", ri.declare(self, "mode", "lockstep", "lockstep | realtime",
                                         read_only=True), MODES)

    def start_diagnostics(self, name: str, period: float = 1.0) -> None:
        """Publish `diagnostic_status()` on /diagnostics every `period` s of wall time."""
        self.diagnostics_name = name
        self.pub_diag = self.create_publisher(ri.DiagnosticArray, ri.DIAGNOSTICS, 10)
        self.create_timer(period, self._publish_diagnostics)

    def diagnostic_status(self) -> tuple[int, str, dict]:
        """Return (level, message, values) of this node's status; a node overrides it."""
        return ri.OK, "", {}

    def _publish_diagnostics(self) -> None:
        level, message, values = self.diagnostic_status()
        self.pub_diag.publish(ri.diagnostics(self, self.diagnostics_name, level, message, values))


def main_of(node_class) -> Callable[[list[str] | None], int]:
    """Return the entry point (`ros2 run`) of a node class."""
    def main(args: list[str] | None = None) -> int:
        return run_node(node_class, args)
    main.__doc__ = f"Entry point of the node {node_class.__name__}."
    return main


def run_as_script(main: Callable[[list[str] | None], int]) -> None:
    """Exit with a node's entry point's status (``python -m ...``)."""
    sys.exit(main(None))
