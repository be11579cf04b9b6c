"""Run the several-axis node suite (arm_plant, arm_trajectory, arm_observer, arm_controller)
over DDS in lockstep, watch it, and rebuild the offline `hydro sim` log from its messages."""
from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydro_controller.arm_loop import AXIS_FIELDS, ArmRunResult, metrics
from hydro_plant import crane
from hydro_plant import ros_interface as ri
from hydro_plant.arm_scenario import ArmScenario

from .bag.series import DIGEST_KEY, scenario_digest
from .launcher import LaunchError, NodeProcess
from .suite import (RawMonitor, _check_alive, _start_when_ready, _wait_for_graph, open_monitor_node, spin_to_end,
                    stop_suite)

ARM_RECORDED_TOPICS = ("/joint_states", "/truth", "/clock", "/valve_command", "/estimate", "/reference")


@dataclass
class ArmSuiteConfig:
    scenario: ArmScenario
    controller: str = "nec"
    observer: str = "nec"
    duration: float | None = None         # s; None: the scenario's
    record: Path | None = None            # bag directory
    log_dir: Path | None = None
    startup_timeout: float = 60.0
    stall_timeout: float = 30.0


class ArmMonitor(RawMonitor):
    """The arm loop's messages, decoded into the offline log after the run."""

    def __init__(self, node, period: float, needs_estimate: bool) -> None:
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory

        kinds = {ri.TRUTH: JointState, ri.REFERENCE: JointTrajectory, ri.VALVE_COMMAND: JointState}
        super().__init__(node, period, {**kinds, **({ri.ESTIMATE: JointState} if needs_estimate else {})})

    def log(self, steps: int, scenario: ArmScenario) -> dict[str, np.ndarray]:
        """The columns of `arm_loop.run`'s log for steps 0..steps-1 (NaN where nothing arrived)."""
        from rclpy.serialization import deserialize_message

        return arm_log(((t, deserialize_message(d, self.kinds[t])) for t, d in self.raw), steps, scenario)


def arm_log(messages, steps: int, scenario: ArmScenario) -> dict[str, np.ndarray]:
    """The columns of `arm_loop.run`'s log for steps 0..steps-1 from (topic, message) pairs of
    truth, reference, estimate and valve_command (live over DDS or from a bag; NaN where none)."""
    period = scenario.control_period
    n = scenario.axes
    log = {name: np.full((steps, n), np.nan) for name in AXIS_FIELDS}
    log["time"] = np.arange(steps) * period
    disp = np.array([j.drive.displacement for j in scenario.truth.joints])
    limit = np.array([j.drive.input_voltage_limit for j in scenario.nominal.joints])
    for topic, msg in messages:
        k = ri.step_of_stamp(msg.header.stamp, period)
        if not 0 <= k < steps:
            continue
        if topic == ri.TRUTH:
            log["angle"][k], log["speed"][k], log["disturbance_true"][k] = (
                np.array(v[:n]) for v in (msg.position, msg.velocity, msg.effort))
            chambers = np.array(msg.position[n: 3 * n]).reshape(n, 2)
            log["pressure_a"][k], log["pressure_b"][k] = chambers[:, 0], chambers[:, 1]
            log["motor_torque"][k] = disp * (chambers[:, 0] - chambers[:, 1])
        elif topic == ri.REFERENCE:
            ref = np.array(ri.joints_reference_values(msg, n))
            log["angle_ref"][k], log["speed_ref"][k], log["accel_ref"][k] = ref[:, 0], ref[:, 1], ref[:, 2]
        elif topic == ri.ESTIMATE:
            log["angle_hat"][k], log["speed_hat"][k], log["disturbance_hat"][k] = ri.joints_values(msg, n)
        elif topic == ri.VALVE_COMMAND:
            volts = np.array(ri.joints_values(msg, n)[2])
            log["valve_volts"][k], log["saturated"][k] = volts, np.abs(volts) >= limit
    log["end_point"] = crane.end_points(log["angle"], scenario.truth.geometry)
    log["end_point_ref"] = crane.end_points(log["angle_ref"], scenario.truth.geometry)
    return log


def arm_node_processes(cfg: ArmSuiteConfig, scenario_path: str, log_dir: Path) -> list[NodeProcess]:
    duration = float(cfg.duration or cfg.scenario.duration)
    nodes = []
    if cfg.record:
        nodes.append(NodeProcess("recorder", "hydro_bringup", "recorder", {}, log_dir, cli_args=[
            "-a", "-o", str(cfg.record), "--custom", f"hydro_scenario={scenario_path}", "hydro_mode=lockstep",
            f"{DIGEST_KEY}={scenario_digest(cfg.scenario)}",
            f"hydro_observer={cfg.observer}", f"hydro_controller={cfg.controller}"]))
    nodes += [NodeProcess("plant", "hydro_plant", "arm_plant",
                          {"scenario": scenario_path, "duration": duration, "hold": True}, log_dir),
              NodeProcess("arm_trajectory", "hydro_controller", "arm_trajectory", {"scenario": scenario_path}, log_dir),
              NodeProcess("arm_controller", "hydro_controller", "arm_controller",
                          {"scenario": scenario_path, "law": cfg.controller}, log_dir)]
    if cfg.controller == "nec":
        nodes.append(NodeProcess("arm_observer", "hydro_observer", "arm_observer",
                                 {"scenario": scenario_path, "kind": cfg.observer}, log_dir))
    return nodes


def run_arm_suite(cfg: ArmSuiteConfig, progress=None) -> tuple[ArmRunResult, float, dict, dict]:
    """Start the arm suite, run it to the end, stop it: (run, wall time s, plant diagnostics,
    exit codes). Raises LaunchError naming a node that failed or the link that stalled."""
    scenario = cfg.scenario
    if not scenario.source:
        raise LaunchError("the scenario must come from a file (its path is passed to every node)")
    log_dir = Path(cfg.log_dir) if cfg.log_dir else Path(tempfile.mkdtemp(prefix="hydro_launch_"))
    final_step = int(round((cfg.duration or scenario.duration) / scenario.control_period))
    processes = arm_node_processes(cfg, str(Path(scenario.source).resolve()), log_dir)
    context, node, executor = open_monitor_node("hydro_launch_monitor")
    monitor = ArmMonitor(node, scenario.control_period, cfg.controller == "nec")
    started = time.monotonic()
    topics = ARM_RECORDED_TOPICS if cfg.controller == "nec" else tuple(t for t in ARM_RECORDED_TOPICS
                                                                      if t != "/estimate")
    try:
        for p in processes:
            p.start()
        _wait_for_graph(node, executor, processes, cfg.startup_timeout)
        _start_when_ready(node, executor, processes, monitor, Path(cfg.record) if cfg.record else None,
                          cfg.startup_timeout, topics)
        spin_to_end(executor, monitor, final_step, cfg.stall_timeout, lambda: _check_alive(processes),
                    lambda k: f"the arm loop stalled at step {k} for {cfg.stall_timeout:g} s", progress)
        wall = time.monotonic() - started
    finally:
        codes = stop_suite(processes, context, node, executor)
    log = monitor.log(final_step, scenario)
    run = ArmRunResult(scenario=scenario.name, controller=cfg.controller,
                       observer=cfg.observer if cfg.controller == "nec" else None,
                       joints=scenario.nominal.joint_names, log=log, metrics=metrics(log, scenario))
    return run, wall, monitor.plant_diagnostics, codes
