"""Run the node suite on a scenario: start the nodes, watch the loop over DDS, summarise.

The monitor node here subscribes to the loop's topics and rebuilds the same per-step
log as the offline `hydro sim`, so `hydro launch` prints the same figures.
"""
from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hydro_controller.closed_loop import LOG_FIELDS, RunResult, metrics
from hydro_plant.scenario import Scenario

from .launcher import LaunchError, NodeProcess, stop_all

OBSERVER_NODES = {"nec": "nec_observer", "bilinear": "bilinear_observer"}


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
    extra_nodes: list = field(default_factory=list)


class Monitor:
    """Collects truth, reference, estimate, command and heel by step; reads the plant's diagnostics."""

    def __init__(self, node, period: float) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import Imu, JointState
        from trajectory_msgs.msg import JointTrajectory

        from hydro_plant import ros_interface as ri

        self.ri, self.period = ri, period
        self.truth: dict[int, tuple] = {}
        self.reference: dict[int, tuple] = {}
        self.estimate: dict[int, tuple] = {}
        self.command: dict[int, float] = {}
        self.heel: dict[int, float] = {}
        self.plant_diagnostics: dict[str, str] = {}
        self.last_progress = time.monotonic()
        q = ri.LOOP_QOS
        step = lambda m: ri.step_of_stamp(m.header.stamp, period)  # noqa: E731
        node.create_subscription(JointState, ri.TRUTH, lambda m: self._on_truth(step(m), m), q)
        node.create_subscription(JointTrajectory, ri.REFERENCE,
                                 lambda m: self.reference.__setitem__(step(m), ri.reference_values(m)), q)
        node.create_subscription(JointState, ri.ESTIMATE, lambda m: self.estimate.__setitem__(
            step(m), (m.position[0], m.velocity[0], m.effort[0])), q)
        node.create_subscription(JointState, ri.VALVE_COMMAND,
                                 lambda m: self.command.__setitem__(step(m), ri.command_volts(m)), q)
        node.create_subscription(Imu, ri.HEEL, lambda m: self.heel.__setitem__(step(m), ri.heel_of(m)), q)
        node.create_subscription(DiagnosticArray, ri.DIAGNOSTICS, self._on_diagnostics, 50)

    def _on_truth(self, step: int, m) -> None:
        if step not in self.truth:
            self.last_progress = time.monotonic()
        self.truth[step] = (m.position[0], m.velocity[0], m.effort[0], m.position[1], m.position[2])

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name == "hydro_plant: plant":
                self.plant_diagnostics = {kv.key: kv.value for kv in status.values}

    @property
    def last_step(self) -> int:
        return max(self.truth) if self.truth else -1

    def log(self, steps: int, scenario: Scenario) -> dict[str, np.ndarray]:
        """The offline log's columns for steps 0..steps-1 (NaN where nothing arrived)."""
        nan = float("nan")
        rows = np.full((steps, len(LOG_FIELDS)), nan)
        disp, limit = scenario.truth.displacement, scenario.nominal.input_voltage_limit
        for k in range(steps):
            q, w, n, pa, pb = self.truth.get(k, (nan,) * 5)
            r = self.reference.get(k, (nan, nan, nan))
            e = self.estimate.get(k, (nan, nan, nan))
            u = self.command.get(k, nan)
            rows[k] = (k * self.period, q, w, pa, pb, r[0], r[1], r[2], e[0], e[1], e[2], n, nan, disp * (pa - pb),
                       u, float(abs(u) >= limit), self.heel.get(k, nan))
        return {name: rows[:, i] for i, name in enumerate(LOG_FIELDS)}

    def missing_link(self, step: int, needs_estimate: bool) -> str:
        """Which node's output of `step` is missing (for a stall message)."""
        if step not in self.reference:
            return "trajectory_node (no reference)"
        if needs_estimate and step not in self.estimate:
            return "the active observer (no estimate)"
        if step not in self.command:
            return "nec_controller (no valve_command)"
        return "plant (did not step after its command)"


def node_processes(cfg: SuiteConfig, scenario_path: str, log_dir: Path) -> list[NodeProcess]:
    common = {"scenario": scenario_path, "mode": cfg.mode}
    nodes = [NodeProcess("plant", "hydro_plant", "plant_node",
                         {**common, "duration": float(cfg.duration or cfg.scenario.duration)}, log_dir),
             NodeProcess("trajectory_node", "hydro_controller", "trajectory_node", {"scenario": scenario_path},
                         log_dir),
             NodeProcess(OBSERVER_NODES[cfg.observer], "hydro_observer", OBSERVER_NODES[cfg.observer],
                         {**common, "autostart": "active"}, log_dir)]
    if cfg.standby:
        other = "bilinear" if cfg.observer == "nec" else "nec"
        nodes.append(NodeProcess(OBSERVER_NODES[other], "hydro_observer", OBSERVER_NODES[other],
                                 {**common, "autostart": "inactive"}, log_dir))
    nodes.append(NodeProcess("nec_controller", "hydro_controller", "nec_controller",
                             {**common, "law": cfg.controller}, log_dir))
    return nodes + list(cfg.extra_nodes)


@dataclass
class SuiteResult:
    run: RunResult
    wall_time_s: float
    plant_diagnostics: dict
    exit_codes: dict
    log_dir: Path


def run_suite(cfg: SuiteConfig, progress=None) -> SuiteResult:
    """Start the suite, run it to the end of the scenario, stop it; raises LaunchError naming a failed node."""
    import rclpy

    scenario = cfg.scenario
    if not scenario.source:
        raise LaunchError("the scenario must come from a file (its path is passed to every node)")
    log_dir = Path(cfg.log_dir) if cfg.log_dir else Path(tempfile.mkdtemp(prefix="hydro_launch_"))
    final_step = int(round((cfg.duration or scenario.duration) / scenario.control_period))
    processes = node_processes(cfg, str(Path(scenario.source).resolve()), log_dir)
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("hydro_launch_monitor", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    monitor = Monitor(node, scenario.control_period)
    started = time.monotonic()
    try:
        for p in processes:
            p.start()
        _wait_for_graph(node, executor, processes, cfg.startup_timeout)
        monitor.last_progress = time.monotonic()
        while monitor.last_step < final_step:
            executor.spin_once(timeout_sec=0.05)
            _check_alive(processes)
            if time.monotonic() - monitor.last_progress > cfg.stall_timeout:
                k = monitor.last_step
                raise LaunchError(f"the loop stalled at step {k} (t = {k * scenario.control_period:.3f} s): "
                                  f"waiting for {monitor.missing_link(k, cfg.controller == 'nec')} for "
                                  f"{cfg.stall_timeout:g} s")
            if progress is not None:
                progress(monitor.last_step, final_step)
        # let the last command and estimate land, and one more diagnostics round from the plant
        settle = time.monotonic() + 1.5
        while time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.05)
        wall = time.monotonic() - started
    finally:
        codes = stop_all(processes)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    log = monitor.log(final_step, scenario)
    run = RunResult(scenario=scenario.name, controller=cfg.controller,
                    observer=cfg.observer if cfg.controller == "nec" else None, log=log, metrics=metrics(log, scenario))
    return SuiteResult(run=run, wall_time_s=wall, plant_diagnostics=monitor.plant_diagnostics, exit_codes=codes,
                       log_dir=log_dir)


def _check_alive(processes: list[NodeProcess]) -> None:
    for p in processes:
        code = p.exited()
        if code is not None:
            tail = p.log_tail()
            raise LaunchError(f"node '{p.name}' ({p.package} {p.executable}) exited with code {code} during the run"
                              + (f"; its last output:\n{tail}" if tail else ""))


def _wait_for_graph(node, executor, processes: list[NodeProcess], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    wanted = {p.name for p in processes}
    while True:
        _check_alive(processes)
        missing = wanted - set(node.get_node_names())
        if not missing:
            return
        if time.monotonic() > deadline:
            raise LaunchError(f"node(s) {', '.join(sorted(missing))} did not come up within {timeout:g} s")
        executor.spin_once(timeout_sec=0.1)
