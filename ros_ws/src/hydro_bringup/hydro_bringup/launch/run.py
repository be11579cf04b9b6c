"""
Run the node suite on a scenario: start the nodes, watch the loop over DDS, summarise.

The monitor node here subscribes to the loop's topics and rebuilds the same per-step
log as the offline `hydro sim`, so `hydro launch` prints the same figures.
"""
from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hydro_controller.closed_loop import RunResult, metrics
from hydro_ros.publisher_guard import qualified
from hydro_ros.raw_messages import stamp_step_of_cdr
from hydro_ros.roster import NAMES, OBSERVER_NODES, compose_aliases  # noqa: F401
from hydro_plant.scenario import Scenario

from hydro_bringup.bag.series import DIGEST_KEY, DURATION_KEY, SWAPS_KEY, scenario_digest
from hydro_bringup.bag.metadata import recorded_counts
from hydro_bringup.changes import LIVE_CHANGES, attribute, parameter_changes
from .processes import (ContainerProcess, LaunchError, NodeProcess, compose, dds_profile_env,
                        stop_all)
from hydro_bringup.steplog import StepLog, loop_steps

MONITOR = "hydro_launch_monitor"          # the launcher's own node

# --compose: names for nodes of the suite (besides the node names themselves)
COMPOSE_ALIASES = compose_aliases()
COMPOSABLE = NAMES
# what shares a process by default: every node (the recorder always runs alone), on one
# executor: the best measured in lockstep and in realtime (docs/benchmarks.md, docs/nodes.md)
DEFAULT_COMPOSE = "all"
START_RESEND = 2.0         # s of wall time before the plant's ~/start is asked again


def parse_compose(text: str) -> list[list[str]]:
    """
    Return the process groups of `--compose GROUP[,GROUP]` (a GROUP: NODE+NODE+...).

    NODE: a node name of the suite or an alias (plant, trajectory, controller, nec, bilinear,
    observers, faults); `none`: every node in its own process; `all`: every node in one.
    Raises ValueError naming an unknown node or a node in two groups.
    """
    text = text.strip()
    if text == "none":
        return []
    if text == "all":
        return [list(COMPOSABLE)]
    groups, seen = [], set()
    for group in text.split(","):
        names = []
        for item in filter(None, (i.strip() for i in group.split("+"))):
            if item not in COMPOSE_ALIASES and item not in COMPOSABLE:
                raise ValueError(f"unknown node {item!r} in --compose {text!r}; known: "
                                 f"{', '.join(sorted(set(COMPOSE_ALIASES) | set(COMPOSABLE)))}"
                                 ", none, all (the recorder always runs alone)")
            for name in COMPOSE_ALIASES.get(item, [item]):
                if name in seen:
                    raise ValueError(f"node {name!r} is in two groups of --compose {text!r}")
                seen.add(name)
                names.append(name)
        if names:
            groups.append(names)
    return groups


@dataclass
class SuiteConfig:
    scenario: Scenario
    observer: str = "nec"                 # the active observer; the other runs as shadow standby
    controller: str = "nec"
    mode: str = "lockstep"
    duration: float | None = None         # s; None: the scenario's
    standby: bool = True                  # start the other observer inactive (shadow)
    log_dir: Path | None = None           # node logs (default: a temporary directory)
    startup_timeout: float = 60.0         # s to get every node on the graph
    stall_timeout: float = 30.0           # s without a new step before the run is declared stalled
    swaps: list = field(default_factory=list)    # [(sim time s, observer node), ...] planned swaps
    record: Path | None = None            # bag directory: record every topic of the run
    record_args: list = field(default_factory=list)   # extra recorder options (--max-bag-size ...)
    extra_nodes: list = field(default_factory=list)
    faults: list = field(default_factory=list)        # [launch.faults.Fault, ...] to inject
    # s: the plant's lockstep command_wait (None: its default)
    command_wait: float | None = None
    # node names per shared process (parse_compose); None: DEFAULT_COMPOSE
    compose: list | None = None
    # suite node's executable -> the node class (MODULE:CLASS) run in its place, each in its
    # group's container: how a benchmark runs its own nodes (its skeleton) in the suite's place
    node_classes: dict = field(default_factory=dict)
    # (host, port): serve the run to Foxglove (the live view, alone in its process like the
    # recorder); None: no live view
    foxglove: tuple | None = None
    # s to wait for suite nodes already on the domain to leave before refusing to start
    busy_wait: float = 25.0
    # s to look at the domain before the nodes join it; None: HYDRO_DISCOVERY_WAIT, else 4
    discovery_wait: float | None = None
    # node name -> network namespace (ip netns) its process runs in (a container: its first node)
    netns: dict = field(default_factory=dict)
    # node name -> {parameter: value} set at its start over the suite's own (hydro launch --param)
    node_params: dict = field(default_factory=dict)


class RawMonitor:
    """
    Collects the loop's messages raw, notes progress, keeps the newest diagnostics per node.

    No decoding on the hot path, so it keeps up with the loop; progress comes from the truth's
    stamps.
    """

    def __init__(self, node, period: float, kinds: dict) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        from hydro_ros import ros_interface as ri

        self.period = period
        self.kinds = dict(kinds)
        self.raw: list[tuple[str, bytes]] = []
        self.truth_steps: set[int] = set()
        self.newest: dict[str, int] = {}             # topic -> the newest step it brought
        self.progress_topic = ri.TRUTH
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.diagnostics_wall: dict[str, float] = {}     # status name -> when it last came [s]
        self.last_progress = time.monotonic()
        # KEEP_ALL, as the recorder: a reliable reader hands samples over in order, so behind
        # one lost on the wire (a link break) the later ones wait in its history until the
        # repair (up to a writer heartbeat, 3 s); a KEEP_LAST 1000 history overflows in that
        # time at 1 kHz and loses them for good
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        for topic, kind in self.kinds.items():
            node.create_subscription(kind, topic, lambda data, t=topic: self._on(t, data),
                                     qos, raw=True)
        node.create_subscription(DiagnosticArray, ri.DIAGNOSTICS, self._on_diagnostics, 50)

    def _on(self, topic: str, data: bytes) -> None:
        self.raw.append((topic, data))
        k = stamp_step_of_cdr(data, self.period)
        if k > self.newest.get(topic, -1):
            self.newest[topic] = k
            if topic == self.progress_topic:
                self.last_progress = time.monotonic()
        if topic == self.progress_topic:
            self.truth_steps.add(k)

    @property
    def seen_topics(self) -> set[str]:
        """Return the topics that brought at least one message."""
        return set(self.newest)

    @property
    def last_step(self) -> int:
        """Return the newest step whose truth came (-1 before the first): the progress."""
        return self.newest.get(self.progress_topic, -1)

    def behind(self, step: int, slack: int = 100) -> list[str]:
        """Return the topics seen whose newest step here is more than `slack` before `step`."""
        return sorted(t for t, k in self.newest.items() if k < step - slack)

    def unseen_truth(self, steps: int) -> int:
        """Return how many of the steps 0..steps-1 have no truth here (yet)."""
        return steps - len(self.truth_steps.intersection(range(steps)))

    def _on_diagnostics(self, msg) -> None:
        now = time.monotonic()
        for status in msg.status:
            self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}
            self.diagnostics_wall[status.name] = now

    def diagnostics_since(self, wall: float) -> bool:
        """Return whether every node heard from so far has reported again after `wall` [s]."""
        return all(t > wall for t in self.diagnostics_wall.values())

    @property
    def plant_diagnostics(self) -> dict[str, str]:
        return self.diagnostics.get("hydro_plant: plant", {})


def watch_changes(node, on_event, on_live_change) -> None:
    """Subscribe to /parameter_events and to the live view's record of its writes."""
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    node.create_subscription(ParameterEvent, "/parameter_events", on_event, QoSProfile(
        history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE))
    node.create_subscription(String, LIVE_CHANGES, on_live_change, QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))


class Monitor(RawMonitor):
    """The loop's messages, decoded into a StepLog at the end."""

    def __init__(self, node, period: float, joints: int) -> None:
        from sensor_msgs.msg import Imu, JointState
        from trajectory_msgs.msg import JointTrajectory

        from hydro_ros import ros_interface as ri

        super().__init__(node, period, {ri.TRUTH: JointState, ri.REFERENCE: JointTrajectory,
                                        ri.ESTIMATE: JointState,
                                        ri.VALVE_COMMAND: JointState, ri.HEEL: Imu})
        self._steps: StepLog | None = None
        self.joints = joints
        self.parameter_events: list[dict] = []       # {step, node, name, new}
        self.live_claims: list[dict] = []            # the live view's writes (changes.attribute)
        watch_changes(node, self._on_parameter_event, self._on_live_change)

    def _on_parameter_event(self, event) -> None:
        self.parameter_events += parameter_changes(event, self.last_step + 1)

    def _on_live_change(self, msg) -> None:
        import json

        self.live_claims.append(json.loads(msg.data))

    @property
    def controller_diagnostics(self) -> dict[str, str]:
        return self.diagnostics.get("hydro_controller: nec_controller", {})

    @property
    def steps(self) -> StepLog:
        """Everything received, decoded (once, after the run)."""
        if self._steps is None:
            from rclpy.serialization import deserialize_message

            log = StepLog(self.period, self.joints)
            for topic, data in self.raw:
                log.add(topic, deserialize_message(data, self.kinds[topic]))
            self._steps = log
        return self._steps

    def log(self, steps: int, scenario: Scenario) -> dict[str, np.ndarray]:
        return self.steps.log(steps, scenario)

    def missing_link(self, step: int, needs_estimate: bool) -> str:
        """Which node's output of `step` is missing (for a stall message)."""
        from hydro_ros import ros_interface as ri

        have = {t for t, data in self.raw[-2000:] if stamp_step_of_cdr(data, self.period) == step}
        if ri.REFERENCE not in have:
            return "trajectory_node (no reference)"
        if needs_estimate and ri.ESTIMATE not in have:
            return "the active observer (no estimate)"
        if ri.VALVE_COMMAND not in have:
            return "nec_controller (no valve_command)"
        return "plant (did not step after its command)"


RECORDED_TOPICS = ("/joint_states", "/pressure_a", "/pressure_b", "/valve_flow", "/heel", "/truth",
                   "/clock",
                   "/valve_command", "/estimate", "/reference")


def command_faults(cfg: SuiteConfig) -> list:
    """Return the faults of the run that the fault_injector node applies (all but kills)."""
    from .faults import COMMAND_FAULTS

    return [f for f in cfg.faults if f.kind in COMMAND_FAULTS]


def recorded_topics(cfg: SuiteConfig) -> tuple[str, ...]:
    """Return the topics the recorder must have received before the plant starts."""
    from .fault_injector import INJECTED

    return RECORDED_TOPICS + ((f"/{INJECTED}",) if command_faults(cfg) else ())


def node_processes(cfg: SuiteConfig, scenario_path: str, log_dir: Path) -> list[NodeProcess]:
    common = {"scenario": scenario_path, "mode": cfg.mode}
    plant = {**common, "duration": float(cfg.duration or cfg.scenario.duration), "hold": True}
    # the observers take the settings the scenario's tuning: gives the controller's law
    observer = {**common, **({"tuning_law": cfg.controller} if cfg.scenario.tuning else {})}
    if cfg.command_wait is not None:
        plant["command_wait"] = float(cfg.command_wait)
    plant_args = []
    nodes = []
    faults = command_faults(cfg)
    if faults:
        from .fault_injector import INJECTED

        nodes.append(NodeProcess("fault_injector", "hydro_bringup", "fault_injector", {
            "scenario": scenario_path, "faults": ";".join(map(str, faults))}, log_dir))
        plant_args = ["-r", f"valve_command:={INJECTED}"]
        plant["command_source"] = "fault_injector"
    if cfg.record:
        nodes.append(NodeProcess("recorder", "hydro_bringup", "recorder", {}, log_dir, cli_args=[
            "-a", "-o", str(cfg.record), "--embed-scenario", scenario_path,
            "--custom", f"hydro_scenario={scenario_path}",
            f"{DIGEST_KEY}={scenario_digest(cfg.scenario)}",
            f"hydro_mode={cfg.mode}", f"hydro_observer={cfg.observer}",
            f"hydro_controller={cfg.controller}",
            f"{DURATION_KEY}={float(cfg.duration or cfg.scenario.duration):g}",
            f"{SWAPS_KEY}={';'.join(f'{t:g}:{name}' for t, name in cfg.swaps)}",
            *cfg.record_args]))
    if cfg.foxglove:
        nodes.append(NodeProcess("live_view", "hydro_bringup", "live_view", {
            "address": cfg.foxglove[0], "port": int(cfg.foxglove[1])}, log_dir))
    nodes += [NodeProcess("plant", "hydro_plant", "plant_node", plant, log_dir,
                          extra_args=plant_args),
              NodeProcess("trajectory_node", "hydro_controller", "trajectory_node",
                          {"scenario": scenario_path}, log_dir),
              NodeProcess(OBSERVER_NODES[cfg.observer], "hydro_observer",
                          OBSERVER_NODES[cfg.observer], {**observer, "autostart": "active"},
                          log_dir)]
    if cfg.standby:
        other = "bilinear" if cfg.observer == "nec" else "nec"
        nodes.append(NodeProcess(OBSERVER_NODES[other], "hydro_observer", OBSERVER_NODES[other],
                                 {**observer, "autostart": "inactive"}, log_dir))
    controller = {**common, "law": cfg.controller, "active_observer": OBSERVER_NODES[cfg.observer]}
    if cfg.swaps:
        controller["swap_schedule"] = ";".join(f"{t:g}:{name}" for t, name in cfg.swaps)
    nodes.append(NodeProcess("nec_controller", "hydro_controller", "nec_controller", controller,
                             log_dir))
    by_name = {p.name: p for p in nodes}
    unknown = sorted(set(cfg.node_params) - set(by_name))
    if unknown:
        raise LaunchError(f"--param names {', '.join(unknown)}: not a node of this run "
                          f"({', '.join(by_name)})")
    for name, params in cfg.node_params.items():
        by_name[name].parameters.update(params)
    groups = parse_compose(DEFAULT_COMPOSE) if cfg.compose is None else cfg.compose
    if cfg.node_classes:
        return _with_node_classes(nodes, groups, cfg.node_classes)
    processes = compose(nodes, groups) + list(cfg.extra_nodes)
    unknown = sorted(set(cfg.netns) - {n for p in processes for n in p.node_names})
    if unknown:
        raise LaunchError(f"--netns names {', '.join(unknown)}: not a node of this run "
                          f"({', '.join(node_names(processes))})")
    for p in processes:
        spaces = {cfg.netns[n] for n in p.node_names if n in cfg.netns}
        if len(spaces) > 1:
            raise LaunchError(f"--netns puts the nodes of one process ({'+'.join(p.node_names)}) "
                              f"in {len(spaces)} namespaces; --compose them apart")
        p.netns = spaces.pop() if spaces else None
    return processes


def _with_node_classes(nodes: list[NodeProcess], groups: list,
                       classes: dict) -> list[NodeProcess]:
    """
    Return the nodes with `classes` in their place, in the same processes.

    A node class runs only in a container: each replaced node in its group's, or alone in one;
    the nodes not replaced (the recorder, the live view) run as they would.
    """
    unknown = sorted(set(classes) - {p.executable for p in nodes})
    if unknown:
        raise LaunchError(f"node classes for {', '.join(unknown)}: not a node of this run")
    for p in nodes:
        p.plugin = classes.get(p.executable)
    grouped = {n for g in groups for n in g}
    alone = [[p.name] for p in nodes if p.plugin and p.name not in grouped]
    return compose(nodes, list(groups) + alone, smallest=1)


def node_names(processes: list[NodeProcess]) -> list[str]:
    """Return every node the processes run (a container's members, not the container)."""
    return [n for p in processes
            for n in (p.node_names[1:] if isinstance(p, ContainerProcess) else p.node_names)]


@dataclass
class SuiteResult:
    run: RunResult
    wall_time_s: float
    plant_diagnostics: dict
    exit_codes: dict
    # the node logs; None: they were in a temporary directory, removed after a clean run
    log_dir: Path | None
    controller_diagnostics: dict = field(default_factory=dict)
    # from the plant's start to the last step
    loop_time_s: float = float("nan")
    observer_exits: dict = field(default_factory=dict)        # observers that died during the run
    # step -> observer the command used ("" none)
    command_sources: dict = field(default_factory=dict)
    # the nodes of each process, as --compose arranged them
    processes: list = field(default_factory=list)
    # CPU time [s] per step of each process ('+'-joined node names) over the loop (and its
    # 1.5 s settle), from /proc
    cpu_per_step_s: dict = field(default_factory=dict)
    # foreign nodes and publishers the launcher met on the domain during the run
    foreign: list = field(default_factory=list)
    # endpoint GID -> node of every publisher the launcher's watch met on the graph
    endpoint_names: dict = field(default_factory=dict)
    # steps whose truth the launcher never got (their figures are NaN)
    truth_steps_unseen: int = 0
    # what was changed while the run went (hydro_bringup.changes.Change, in step order)
    changes: list = field(default_factory=list)


def run_suite(cfg: SuiteConfig, progress=None) -> SuiteResult:
    """
    Start the suite, run it to the end of the scenario, stop it.

    Raises LaunchError naming a failed node, DomainBusy (nothing started) when suite nodes
    already run on the domain. The node logs go to `cfg.log_dir`; by default to a temporary
    directory, removed after a run whose every node exited 0 and kept (a LaunchError names
    it) otherwise.
    """
    from .domain_check import DomainBusy

    if not cfg.scenario.source:
        raise LaunchError("the scenario must come from a file (its path is passed to every node)")
    temporary = cfg.log_dir is None
    log_dir = Path(tempfile.mkdtemp(prefix="hydro_launch_")) if temporary else Path(cfg.log_dir)
    try:
        result = _run_suite(cfg, progress, log_dir)
    except DomainBusy:                    # nothing was started: no log to keep
        if temporary:
            shutil.rmtree(log_dir, ignore_errors=True)
        raise
    except LaunchError as exc:
        raise LaunchError(f"{exc}\n(node logs in {log_dir})") from None
    if temporary and all(code == 0 for code in result.exit_codes.values()):
        shutil.rmtree(log_dir, ignore_errors=True)
        result.log_dir = None
    return result


def _run_suite(cfg: SuiteConfig, progress, log_dir: Path) -> SuiteResult:
    """Run the suite with the node logs in `log_dir` (run_suite)."""
    from hydro_ros.node_runner import START_GATE

    from .domain_check import (DomainBusy, ForeignWatch, discovery_wait, loop_rules,
                               refuse_if_busy)
    from .fault_injector import INJECTED

    scenario = cfg.scenario
    look = discovery_wait() if cfg.discovery_wait is None else cfg.discovery_wait
    final_step = loop_steps(cfg.duration or scenario.duration, scenario.control_period)
    processes = node_processes(cfg, str(Path(scenario.source).resolve()), log_dir)
    kills = sorted((int(round(f.start / scenario.control_period)), f.node) for f in cfg.faults
                   if f.kind == "kill")
    unknown = sorted({name for _, name in kills} - set(node_names(processes)))
    if unknown:
        raise LaunchError(f"cannot kill {', '.join(unknown)}: not a node of this run "
                          f"({', '.join(node_names(processes))})")
    context, node, executor = open_monitor_node(MONITOR)
    monitor = Monitor(node, scenario.control_period, scenario.axes)
    initial = None
    observer_exits: dict[str, int] = {}
    started = time.monotonic()
    own = [qualified(n) for p in processes for n in p.node_names] + [qualified(MONITOR)]
    watch = ForeignWatch(node, own, loop_rules(INJECTED if command_faults(cfg) else None))
    # the processes load while the launcher looks at the domain, and join it after the look
    gate = log_dir / "start_gate"
    gate.unlink(missing_ok=True)
    try:
        env = {**os.environ, **dds_profile_env(os.environ, cfg.mode), START_GATE: str(gate)}
        for p in processes:
            p.start(env)
        try:
            refuse_if_busy(node, executor, qualified(MONITOR), wait=look, busy_wait=cfg.busy_wait,
                           say=lambda line: print(f"hydro launch: {line}", file=sys.stderr))
        except DomainBusy:
            stop_all(processes)
            stop_suite([], context, node, executor)
            raise
        gate.touch()
        _wait_for_graph(node, executor, processes, cfg.startup_timeout)
        gate.unlink()                           # every process is past it
        initial = ParameterSnapshot(context)     # the values before the run, for the record
        _start_when_ready(node, executor, processes, monitor,
                          Path(cfg.record) if cfg.record else None,
                          cfg.startup_timeout, recorded_topics(cfg))

        def each_spin() -> None:
            watch.poll()
            while kills and monitor.last_step >= kills[0][0]:
                _kill(node, processes, kills.pop(0)[1])
            _check_alive(processes, observer_exits)

        def stalled(k: int) -> str:
            return (f"the loop stalled at step {k} (t = {k * scenario.control_period:.3f} s): "
                    f"waiting for {monitor.missing_link(k, cfg.controller == 'nec')} for "
                    f"{cfg.stall_timeout:g} s")

        cpu_start = {p.name: p.cpu_seconds() for p in processes}
        own_start = time.process_time()
        loop_time = spin_to_end(executor, monitor, final_step, cfg.stall_timeout, each_spin,
                                stalled, progress)
        cpu = {"+".join(node_names([p])): (p.cpu_seconds() - cpu_start[p.name]) / final_step
               for p in processes}
        cpu["launcher (monitor)"] = (time.process_time() - own_start) / final_step
        wall = time.monotonic() - started
    finally:
        if initial is not None:
            initial.close()
        codes = stop_suite(processes, context, node, executor,
                           abandon=bool(died_abruptly(processes)))
    log = monitor.log(final_step, scenario)
    ours = {qualified(n) for n in node_names(processes)}
    changes = attribute(
        [e for e in monitor.parameter_events if e["node"] in ours], monitor.live_claims,
        [(k, name) for k, name in ((int(round(t / scenario.control_period)), name)
                                   for t, name in cfg.swaps) if k <= final_step],
        initial.values if initial is not None else {}, OBSERVER_NODES[cfg.observer])
    run = RunResult(scenario=scenario.name, controller=cfg.controller,
                    observer=cfg.observer if cfg.controller == "nec" else None,
                    joints=scenario.joint_names,
                    log=log, metrics=metrics(log, scenario))
    return SuiteResult(run=run, wall_time_s=wall, loop_time_s=loop_time,
                       plant_diagnostics=monitor.plant_diagnostics, exit_codes=codes,
                       log_dir=log_dir, controller_diagnostics=monitor.controller_diagnostics,
                       observer_exits=observer_exits,
                       command_sources=monitor.steps.command_sources,
                       processes=[node_names([p]) for p in processes],
                       cpu_per_step_s=cpu, foreign=watch.report(),
                       endpoint_names=dict(watch.names),
                       truth_steps_unseen=monitor.unseen_truth(final_step), changes=changes)


class ParameterSnapshot:
    """Every node's parameters, read in the background as the run starts (the old values)."""

    def __init__(self, context) -> None:
        import threading

        from hydro_bringup.live.foxglove_parameters import ParameterBridge
        from hydro_ros.parameter_values import native_value

        self.values: dict[tuple[str, str], object] = {}
        self.bridge = ParameterBridge(context, f"{MONITOR}_parameters", set())

        def read() -> None:
            for name, value in self.bridge.read([]).values:
                node, _, parameter = name.partition(".")
                self.values.setdefault((node, parameter), native_value(value))

        self.reader = threading.Thread(target=read, daemon=True)
        self.reader.start()

    def close(self) -> None:
        self.reader.join(timeout=self.bridge.timeout)
        self.bridge.close()


# s after the last step's truth: the last command lands; then until every node's diagnostics
# (1 Hz) came once more, at most SETTLE_MAX
SETTLE_MIN, SETTLE_MAX = 0.2, 1.5


def spin_to_end(executor, monitor: RawMonitor, final_step: int, stall_timeout: float, each_spin,
                stalled, progress=None, repair_timeout: float = 10.0) -> float:
    """
    Spin until the monitor saw the truth of `final_step`.

    Calls `each_spin()` (liveness checks, kills) each round; LaunchError(`stalled(step)`) after
    `stall_timeout` s without progress. Then until the last command and a diagnostics round
    from every node land (SETTLE_MIN to SETTLE_MAX s: a node that died reports no more), and
    on up to `repair_timeout` s while a step's truth is still missing or a
    topic's newest message is still far behind the last step (a sample lost on the wire
    comes back when its writer's next heartbeat is answered (Fast DDS: every 3 s; 0.1 s in
    a lockstep run's processes, config/fastdds_writers.xml), and a
    loop that no longer needs it can end first; the samples after it wait behind it); what
    is still missing then is counted (`unseen_truth`) and said, not left as silent NaN.
    Returns the loop's wall time [s] (start to last step).
    """
    monitor.last_progress = started = time.monotonic()
    while monitor.last_step < final_step:
        executor.spin_once(timeout_sec=0.05)
        each_spin()
        if time.monotonic() - monitor.last_progress > stall_timeout:
            raise LaunchError(stalled(monitor.last_step))
        if progress is not None:
            progress(monitor.last_step, final_step)
    end = time.monotonic()
    loop_time = end - started
    repaired_by = end + SETTLE_MAX + repair_timeout

    def settling(now: float) -> bool:
        if now < end + SETTLE_MIN:
            return True
        return now < end + SETTLE_MAX and not monitor.diagnostics_since(end)

    while settling(time.monotonic()) or (time.monotonic() < repaired_by and (
            monitor.unseen_truth(final_step) or monitor.behind(final_step))):
        executor.spin_once(timeout_sec=0.05)
    return loop_time


def open_monitor_node(name: str):
    """(context, node, executor) of a launcher-side node in its own rclpy context."""
    import rclpy

    from hydro_ros.node_runner import make_executor

    context = rclpy.Context()
    rclpy.init(args=[name], context=context,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node(name, context=context)
    executor = make_executor(context)
    executor.add_node(node)
    return context, node, executor


# launcher-side (context, node, executor) left standing because a peer died abruptly
ABANDONED: list = []


def died_abruptly(processes: list[NodeProcess]) -> list[str]:
    """Return the suite's processes that ended by a signal before the launcher stopped them."""
    return ["+".join(node_names([p])) for p in processes
            if p.exited() is not None and p.exited() < 0]


def stop_suite(processes: list[NodeProcess], context, node, executor,
               recorder_timeout: float = 30.0, abandon: bool = False) -> dict:
    """
    Stop the nodes, the recorder last, then the launcher-side node; return the exit codes.

    The recorder stops once the others are quiet, with time to drain its queues.
    `abandon` (a node was killed: SIGKILL, a crash): the launcher-side node is not destroyed
    but kept in ABANDONED for the process to leave at exit (`hydro` ends with os._exit then).
    Fast DDS's shared-memory transport can segfault the survivor that tears down its
    entities after a peer died mid-write (measured here: 2 launcher crashes in 17 runs of
    the killed-node test, in rclpy's destroy_node; cf. eProsima/Fast-DDS#6501,
    ros2/launch_ros#562); the OS frees it all at exit instead.
    """
    import rclpy

    codes = stop_all([p for p in processes if p.name != "recorder"])
    codes.update(stop_all([p for p in processes if p.name == "recorder"],
                          sigint_timeout=recorder_timeout))
    executor.shutdown()
    if abandon:
        ABANDONED.append((context, node, executor))
        return codes
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return codes


def _kill(node, processes: list[NodeProcess], victim: str) -> None:
    """
    Fault injection: SIGKILL the victim's process, no chance to clean up.

    A composed node is unloaded from its container instead (`~/unload/<node>`: destroyed at
    once, no lifecycle transition, no last message), so the nodes it shares a process with
    run on; it counts as exited with -9.
    """
    from std_srvs.srv import Trigger

    for p in processes:
        if isinstance(p, ContainerProcess) and victim in p.node_names[1:]:
            client = node.create_client(Trigger, f"/{p.name}/unload/{victim}")
            if not client.wait_for_service(timeout_sec=5.0):
                raise LaunchError(f"cannot kill {victim}: container {p.name} does not answer")
            client.call_async(Trigger.Request())
            p.unloaded[victim] = -9
        elif p.name == victim and p.popen is not None and p.popen.poll() is None:
            p.popen.kill()
            p.popen.wait(timeout=10)


def _check_alive(processes: list[NodeProcess], tolerated: dict | None = None) -> None:
    """
    Raise naming a node that exited.

    Observers are tolerated (recorded in `tolerated`): the controller fails over to a standby or
    holds the keel in its safe state.
    """
    for p in processes:
        members = p.members if isinstance(p, ContainerProcess) else [p]
        codes = p.exit_codes()
        exited = [m for m in members if codes[m.name] is not None]
        if not exited:
            continue
        if tolerated is not None and all(m.package == "hydro_observer" for m in exited):
            for m in exited:
                tolerated.setdefault(m.name, codes[m.name])
            continue
        tail = p.log_tail()
        where = (f"composed in {p.name} ({p.package} {p.executable})"
                 if isinstance(p, ContainerProcess) else f"{p.package} {p.executable}")
        raise LaunchError(f"{', '.join(f'node {m.name!r}' for m in exited)} ({where}) exited "
                          f"with code {codes[exited[0].name]} during the run"
                          + (f"; its last output:\n{tail}" if tail else ""))


def _start_when_ready(node, executor, processes: list[NodeProcess], monitor: Monitor,
                      bag_dir: Path | None,
                      timeout: float, topics: tuple[str, ...] = RECORDED_TOPICS) -> None:
    """
    Hold the plant until the monitor has *received* a message on every topic, then start it.

    The recorder too, when recording, on every topic it takes. While it holds, the plant's
    resends make every node republish step 0. A subscription seen on the graph is not enough:
    the publisher may not have matched it yet, and lockstep publishes every later step once.
    """
    from std_srvs.srv import Trigger

    deadline = time.monotonic() + timeout
    while True:
        _check_alive(processes)
        missing = [f"monitor: {t}" for t in monitor.kinds if t not in monitor.seen_topics]
        if bag_dir is not None:
            counts = recorded_counts(bag_dir)
            missing += [f"recorder: {t}" for t in topics if counts.get(t, 0) < 1]
        if not missing:
            break
        if time.monotonic() > deadline:
            raise LaunchError(f"nothing arrived on {', '.join(missing)} within {timeout:g} s")
        executor.spin_once(timeout_sec=0.1)
    client = node.create_client(Trigger, "/plant/start")
    while not client.service_is_ready():
        _check_alive(processes)
        if time.monotonic() > deadline:
            raise LaunchError("the plant's ~/start service did not come up")
        executor.spin_once(timeout_sec=0.1)
    # sent again each START_RESEND s unanswered: a server whose writer has not yet matched the
    # client's reader drops its response (rmw_fastrtps: "failed to send response (timeout)");
    # the plant answers a second request "already running"
    futures, sent = [client.call_async(Trigger.Request())], time.monotonic()
    while not any(f.done() for f in futures):
        _check_alive(processes)
        if time.monotonic() > deadline:
            raise LaunchError("the plant did not answer ~/start")
        if time.monotonic() - sent > START_RESEND:
            futures.append(client.call_async(Trigger.Request()))
            sent = time.monotonic()
        executor.spin_once(timeout_sec=0.1)


def _wait_for_graph(node, executor, processes: list[NodeProcess], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    wanted = {n for p in processes for n in p.node_names}
    while True:
        _check_alive(processes)
        missing = wanted - set(node.get_node_names())
        if not missing:
            return
        if time.monotonic() > deadline:
            raise LaunchError(f"node(s) {', '.join(sorted(missing))} did not come up within "
                              f"{timeout:g} s")
        executor.spin_once(timeout_sec=0.1)
