"""
Start the node suite as OS processes (each node alone or composed), watch it, stop it cleanly.

Each node runs as the executable `ros2 run` would start (a group of composed nodes as
`hydro_bringup container` with each node's own arguments): found through the ament index
(a sourced colcon workspace or ROS install) or, failing that, in this Python
environment's ``<prefix>/lib/<pkg>/<exe>`` (where the venv's editable install puts it).
Children run in their own session (Ctrl-C reaches only the launcher, which stops them
in order: SIGINT, then SIGTERM and SIGKILL after timeouts) and get SIGTERM from the
kernel if the launcher itself dies, so no process is left behind.
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

PR_SET_PDEATHSIG = 1
# the suite's Fast DDS profile in lockstep: reliable writers' heartbeat every 0.1 s (the file
# says why)
DDS_PROFILE = Path(__file__).resolve().parent.parent / "config" / "fastdds_writers.xml"
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def dds_profile_env(environ: dict, mode: str) -> dict:
    """
    Return the variable giving a lockstep run's processes the suite's Fast DDS profile.

    {} if the user set a profile, and in realtime: there a sample repaired sooner after a link
    break is a stale measurement acted on (measured 2026-12-22: in a 300 ms break, the longest
    span without a live command 180 steps, where the controller must hold the valve at null).
    """
    if mode != "lockstep" or any(environ.get(v) for v in PROFILE_VARIABLES):
        return {}
    return {PROFILE_VARIABLES[0]: str(DDS_PROFILE)}


class LaunchError(RuntimeError):
    """The suite could not start or a node failed; the message names the node."""


def find_executable(package: str, executable: str) -> Path:
    """Resolve `package executable` like ros2 run, with this environment's prefix as fallback."""
    candidates: list[Path] = []
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix

        try:
            candidates.append(Path(get_package_prefix(package)) / "lib" / package / executable)
        except (PackageNotFoundError, OSError):     # not indexed, or no AMENT_PREFIX_PATH at all
            pass
    except ImportError:  # pragma: no cover - ament_index_python ships with rclpy
        pass
    candidates.append(Path(sys.prefix) / "lib" / package / executable)
    for path in candidates:
        if path.is_file() and os.access(path, os.X_OK):
            return path
    raise LaunchError(f"executable '{executable}' of package '{package}' not found (looked in "
                      f"{', '.join(str(c) for c in candidates)}); run `make venv` or build ros_ws "
                      "and source it")


def _die_with_parent() -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:  # pragma: no cover - not Linux
        pass


@dataclass
class NodeProcess:
    name: str                 # ROS node name, as it appears on the graph
    package: str
    executable: str
    parameters: dict
    log_dir: Path
    popen: subprocess.Popen | None = None
    log_path: Path | None = None
    extra_args: list[str] = field(default_factory=list)
    # before --ros-args (e.g. the recorder's)
    cli_args: list[str] = field(default_factory=list)
    # network namespace (ip netns) to run in; None: the launcher's
    netns: str | None = None
    # the node class (MODULE:CLASS) run in this node's place, in a container: a benchmark's own
    plugin: str | None = None

    def ros_args(self) -> list[str]:
        """Return the node's ROS arguments: its name, parameters and remappings."""
        args = ["--ros-args", "-r", f"__node:={self.name}"]
        for key, value in self.parameters.items():
            if isinstance(value, bool):
                value = str(value).lower()
            args += ["-p", f"{key}:={value}"]
        return args + self.extra_args

    def argv(self) -> list[str]:
        if self.plugin:
            raise LaunchError(f"{self.name}: a node class ({self.plugin}) runs only in a "
                              "container; compose it")
        return [str(find_executable(self.package, self.executable)), *self.cli_args,
                *self.ros_args()]

    @property
    def node_names(self) -> list[str]:
        """Return the ROS nodes this process runs."""
        return [self.name]

    def start(self, env: dict | None = None) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.log_path = self.log_dir / f"{self.name}.log"
        log = open(self.log_path, "w")
        argv = self.argv()
        if self.netns:                   # ip execs the node in place: the pid stays the node's
            # UDP only: Fast DDS's shared memory would join the namespaces through /dev/shm
            transports = (env or os.environ).get("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
            argv = ["ip", "netns", "exec", self.netns, "env",
                    f"FASTDDS_BUILTIN_TRANSPORTS={transports}", *argv]
        self.popen = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL,
                                      start_new_session=True, preexec_fn=_die_with_parent, env=env)
        log.close()

    def exited(self) -> int | None:
        return None if self.popen is None else self.popen.poll()

    def exit_codes(self) -> dict[str, int | None]:
        """Return each node's exit code (None: still running)."""
        return {self.name: self.exited()}

    def cpu_seconds(self) -> float:
        """Return the CPU time [s] (user + system) the process has used so far, NaN if gone."""
        try:
            fields = Path(f"/proc/{self.popen.pid}/stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, AttributeError, IndexError):
            return float("nan")
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def log_tail(self, lines: int = 8) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])
        except (OSError, AttributeError):
            return ""


def stop_all(processes: list[NodeProcess], sigint_timeout: float = 5.0,
             sigterm_timeout: float = 3.0) -> dict:
    """
    SIGINT every child, then SIGTERM, then SIGKILL whatever is still running.

    Returns exit codes.
    """
    running = [p for p in processes if p.popen is not None and p.popen.poll() is None]
    for sig, timeout in ((signal.SIGINT, sigint_timeout), (signal.SIGTERM, sigterm_timeout),
                         (signal.SIGKILL, 5.0)):
        for p in running:
            try:
                p.popen.send_signal(sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + timeout
        for p in running:
            try:
                p.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        running = [p for p in running if p.popen.poll() is None]
        if not running:
            break
    return {name: code for p in processes for name, code in p.exit_codes().items()}


@dataclass
class ContainerProcess(NodeProcess):
    """
    Several nodes composed in one process (`hydro_bringup container`), each as if alone.

    `members` keep their own names, parameters and remappings; each member's log is the
    container's (`<member>.log` links to `<container>.log`). A member unloaded through the
    container's `~/unload/<node>` service (a `kill:` fault) is in `unloaded` with code -9.
    """

    members: list[NodeProcess] = field(default_factory=list)
    unloaded: dict = field(default_factory=dict)

    def argv(self) -> list[str]:
        args = [str(find_executable(self.package, self.executable)), "--ros-args", "-r",
                f"__node:={self.name}", "--"]
        for m in self.members:
            node = [m.plugin] if m.plugin else [m.package, m.executable]
            args += ["--node", *node, *m.ros_args(), "--"]
        return args

    @property
    def node_names(self) -> list[str]:
        return [self.name] + [m.name for m in self.members]

    def start(self, env: dict | None = None) -> None:
        super().start(env)
        for m in self.members:
            link = self.log_dir / f"{m.name}.log"
            link.unlink(missing_ok=True)
            link.symlink_to(self.log_path.name)
            m.log_path = self.log_path

    def exit_codes(self) -> dict[str, int | None]:
        code = self.exited()
        return {m.name: self.unloaded.get(m.name, code) for m in self.members}


def compose(processes: list[NodeProcess], groups: list[list[str]],
            smallest: int = 2) -> list[NodeProcess]:
    """
    Return `processes` with each group of node names in one ContainerProcess.

    A group's nodes that are not in the run are left out; a group with fewer than `smallest`
    nodes left runs them in their own processes, as without composition. The container takes
    the place of its first node in the start order.
    """
    by_name = {p.name: p for p in processes}
    placed: dict[str, ContainerProcess] = {}
    for index, group in enumerate(groups):
        members = [by_name[n] for n in group if n in by_name and n not in placed]
        if len(members) < max(smallest, 1):
            continue
        container = ContainerProcess(f"hydro_container_{index + 1}", "hydro_bringup",
                                     "container", {}, members[0].log_dir, members=members)
        placed.update({m.name: container for m in members})
    out: list[NodeProcess] = []
    for p in processes:
        target = placed.get(p.name, p)
        if not any(target is o for o in out):
            out.append(target)
    return out
