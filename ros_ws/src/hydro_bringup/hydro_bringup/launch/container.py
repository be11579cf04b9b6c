"""
Run several of the suite's nodes in one process, on one executor (composition, the ROS 2 way).

  ros2 run hydro_bringup container [--executor events|single] [--ros-args ... --]
      --node PACKAGE EXECUTABLE [--ros-args -r __node:=NAME -p name:=value
                                 --params-file FILE -r from:=to ...] [--node ...]
      --node MODULE:CLASS [--ros-args ...]

Each `--node` loads one node, of the executables `ros2 run` knows (hydro_plant plant_node,
hydro_observer nec_observer / bilinear_observer, hydro_controller nec_controller /
trajectory_node, hydro_bringup fault_injector), with its own node name, parameters and
remappings, exactly as if it were started alone with the same arguments (or any rclpy node
class by its import path, `--node MODULE:CLASS`, as a ROS 2 component container loads a
plugin by its class name: how a benchmark runs its own nodes): its ROS arguments
are that node's own (rclpy `cli_args`, no global arguments), checked the same way (an
unknown parameter or a bad parameter file ends the container with one line naming it and
exit 2). The container's own ROS arguments (before the first --node) name the container
node (default `hydro_container`). Every node's callbacks run on one executor: rclpy's
EventsExecutor (HYDRO_EXECUTOR=single or `--executor single`: the SingleThreadedExecutor),
so a message from one composed node to another never leaves the process's executor loop.

The container node offers `~/unload/<node>` (std_srvs/Trigger) for every node it runs:
the node is removed from the executor and destroyed at once, with no lifecycle transition
and no last message, as if its process had been killed (what `hydro launch --inject
kill:T:NODE` does to a composed node). The other nodes run on: a controller fails over
from an unloaded observer to a standby as from a dead process. SIGINT and SIGTERM stop
every node cleanly (exit 0). With HYDRO_PROFILE=PREFIX set, the container writes cProfile
statistics of its spin to PREFIX.<container>.prof when it stops.
"""
from __future__ import annotations

import importlib
import os
import sys

from hydro_ros.roster import entry_points

# package, executable -> module:class of the node (the executables' entry points run these):
# the suite's nodes (hydro_ros.roster)
NODES = entry_points()


class ContainerArgumentError(ValueError):
    """The container's command line is malformed; the message says where."""


def split_arguments(argv: list[str]) -> tuple[list[str], list[tuple[str, str, list[str]]]]:
    """
    Return (the container's own arguments, [(package, executable, node arguments), ...]).

    `argv` without the program name; every node's arguments run to the next --node; a
    trailing `--` (the end of its ROS arguments) is dropped.
    """
    if "--node" not in argv:
        raise ContainerArgumentError("no node to run: give --node PACKAGE EXECUTABLE [--ros-args "
                                     "...] at least once")
    first = argv.index("--node")
    own, rest = argv[:first], argv[first:]
    nodes = []
    while rest:
        following = rest.index("--node", 1) if "--node" in rest[1:] else len(rest)
        segment, rest = rest[1:following], rest[following:]
        if not segment or segment[0].startswith("-") or (
                ":" not in segment[0] and (len(segment) < 2 or segment[1].startswith("-"))):
            raise ContainerArgumentError("--node takes PACKAGE EXECUTABLE (e.g. --node "
                                         "hydro_controller nec_controller) or MODULE:CLASS")
        if ":" in segment[0]:                            # a node class by its import path
            package, executable, node_args = "", segment[0], segment[1:]
        else:
            package, executable, node_args = segment[0], segment[1], segment[2:]
        if package and (package, executable) not in NODES:
            raise ContainerArgumentError(
                f"no node '{package} {executable}' to compose; known: "
                + ", ".join(f"{p} {e}" for p, e in NODES))
        if node_args and node_args[0] != "--ros-args":
            raise ContainerArgumentError(f"{package} {executable}: its arguments must be ROS "
                                         f"arguments (--ros-args ...), got {node_args[0]!r}")
        while node_args and node_args[-1] == "--":
            node_args = node_args[:-1]
        nodes.append((package, executable, node_args))
    return own, nodes


def node_class(package: str, executable: str):
    """
    Return the node class that `ros2 run package executable` runs.

    With `package` empty, `executable` is the class's import path (MODULE:CLASS).
    """
    module, name = (NODES[(package, executable)] if package else executable).split(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ContainerArgumentError(f"no node class {executable!r}: {exc}") from None


def _executor_choice(own: list[str]) -> tuple[str | None, list[str]]:
    """Take `--executor KIND` out of the container's own arguments."""
    if "--executor" not in own:
        return None, own
    i = own.index("--executor")
    if i + 1 >= len(own) or own[i + 1] not in ("events", "single"):
        raise ContainerArgumentError("--executor takes events or single")
    return own[i + 1], own[:i] + own[i + 2:]


def _ignore(*args) -> None:
    """Take an event of an unloaded node, and do nothing."""


def _unanswered(request, response):
    """Answer a service call to an unloaded node with the empty response."""
    return response


class Container:
    """The nodes of one process, their executor and the container node's unload services."""

    def __init__(self, nodes: list[tuple[str, str, list[str]]]) -> None:
        import rclpy
        from std_srvs.srv import Trigger

        from hydro_ros.node_runner import make_executor, refuse_unknown_parameters, start_error

        self.executor = make_executor()
        self.node = rclpy.create_node("hydro_container")
        self.members: dict[str, object] = {}
        self.unloading: list[str] = []
        for package, executable, node_args in nodes:
            try:
                member = node_class(package, executable)(cli_args=node_args or None,
                                                         use_global_arguments=False)
                self._add(member)
                refuse_unknown_parameters(member)
            except Exception as exc:
                text = start_error(exc)
                if text is None:
                    raise
                raise ValueError(f"{' '.join(filter(None, (package, executable)))}: {text}") \
                    from None
        for name in self.members:
            self.node.create_service(Trigger, f"~/unload/{name}",
                                     lambda req, res, n=name: self._on_unload(n, res))
        self.executor.add_node(self.node)
        for member in self.members.values():
            self.executor.add_node(member)
        self.node.get_logger().info(f"composed {len(self.members)} node(s) on one "
                                    f"{type(self.executor).__name__}: "
                                    + ", ".join(self.members))

    def _add(self, member) -> None:
        name = member.get_name()
        if name in self.members:
            member.destroy_node()
            raise ValueError(f"two nodes named {name!r}: give each its own -r __node:=NAME")
        self.members[name] = member

    def _on_unload(self, name: str, response):
        """Unload `name` after this callback (never remove a node in the middle of a spin)."""
        if name in self.members and name not in self.unloading:
            self.unloading.append(name)
        response.success = name in self.members
        response.message = f"unloading {name}" if response.success else f"{name} is not loaded"
        return response

    def unload_pending(self) -> None:
        """Remove and destroy the nodes asked for, abruptly (no lifecycle transition)."""
        while self.unloading:
            name = self.unloading.pop(0)
            member = self.members.pop(name, None)
            if member is None:
                continue
            # events of its entities may already be queued in the executor: from now on they
            # find callbacks that do nothing, so nothing of the node runs after its kill
            for entity in (*member.subscriptions, *member.timers):
                entity.callback = _ignore
            for service in member.services:
                service.callback = _unanswered
            self.executor.remove_node(member)
            member.destroy_node()
            self.node.get_logger().warning(f"node '{name}' unloaded (killed): the others run on")

    def destroy(self) -> None:
        """Stop cleanly: deliver what the nodes published, then destroy them."""
        from hydro_ros.node_runner import deliver_published

        try:
            deliver_published(list(self.members.values()))
        except Exception:
            pass
        for member in list(self.members.values()) + [self.node]:
            try:
                member.destroy_node()
            except Exception:
                pass


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run hydro_bringup container``."""
    import rclpy

    from hydro_ros import node_runner

    argv = list(sys.argv if args is None else args)
    name = os.path.basename(argv[0]) if argv else "container"
    if "-h" in argv[1:2] or "--help" in argv[1:2]:
        print(__doc__)
        return 0
    try:
        own, nodes = split_arguments(argv[1:])
        executor_kind, own = _executor_choice(own)
        for _, _, node_args in nodes:
            node_runner.check_params_files(node_args)
        if executor_kind is not None:
            os.environ["HYDRO_EXECUTOR"] = executor_kind
        for package, executable, _ in nodes:      # loaded while hydro launch looks at the domain
            if (package, executable) in NODES:
                node_class(package, executable)
        if not node_runner.wait_for_start_gate():
            return 0
        rclpy.init(args=[argv[0], *own],
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    except (ValueError, RuntimeError) as exc:
        print(f"{name}: refusing to start: {node_runner.start_error(exc)}", file=sys.stderr)
        return 2
    node_runner.install_stop_handlers()
    container = None
    try:
        container = Container(nodes)
        profile = os.environ.get("HYDRO_PROFILE")
        if profile:                    # where the time goes: cProfile statistics at the end
            import cProfile

            profiler = cProfile.Profile()
            profiler.enable()
        node_runner.spin_until_stopped(container.executor, each_round=container.unload_pending)
        if profile:
            profiler.disable()
            profiler.dump_stats(f"{profile}.{container.node.get_name()}.prof")
    except Exception as exc:       # parameter and file errors: one clear line, no traceback
        text = node_runner.start_error(exc) if not isinstance(exc, RuntimeError) else None
        if text is None:
            raise
        print(f"{name}: refusing to start: {text}", file=sys.stderr)
        return 2
    finally:
        if container is not None:
            container.destroy()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
