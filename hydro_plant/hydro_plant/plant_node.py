"""
ROS 2 adapter of the truth plant, for any number of joints: valve commands in, measurements out.

Topics (one entry per joint, in the system's joint order; messages: `plant_messages`,
docs/nodes.md): out joint_states (q, omega, motor torque), pressure_a/_b and valve_flow per
joint, heel (the IMU's), truth, /clock, /diagnostics (1 Hz); in valve_command (effort[j] =
joint j's valve voltage [V], stamped t_k); srv ~/start (with hold:=true, stepping begins when
called).

Modes: ``lockstep`` advances one control period when the command stamped with the current
sim time arrives (the last measurement republished every `resend_period` s of wall time while
it waits); ``realtime`` steps on a wall timer with the newest command, counting late ones.
Stepping stops at `duration` (the scenario's by default); `lockstep.LockstepStepping` decides
when to step.

Fail-safe: a command that is NaN, inf or beyond its valve's input limit is rejected whole
(counted, logged once per burst), never integrated. A step without a valid command of its own
(lockstep: none within `command_wait` s of wall time from the first valid command on, or it
was rejected) runs on the newest valid command while that is younger than `command_timeout`
(lockstep: sim time; realtime: wall time), else with every valve at null: a command timeout,
on /diagnostics. Commands are accepted only while `command_source` (nec_controller) is the
only publisher on the command topic (hydro_ros.publisher_guard, checked on the graph every
0.1 s and on every command whose topic's publisher count changed); while another is there every
step runs with the valves at null and /diagnostics names it. Relief valves and end stops are
physics and always act. The loop latency (a step's measurement out to its command in, p50/p99
over the last 20000) is on /diagnostics.
"""

from __future__ import annotations

import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from hydro_ros import ros_interface as ri
from hydro_ros.lockstep import LockstepStepping, LoopLatency
from .plant import HydrostaticPlant, is_finite_command
from .plant_messages import PlantMessages
from .scenario import resolve
from hydro_ros.suite_node import SuiteNode, main_of, run_as_script


class PlantNode(SuiteNode, Node):
    def __init__(self, **node_options) -> None:
        super().__init__("plant", **node_options)
        scenario_ref = ri.declare(self, "scenario", "nominal",
                                  "shipped scenario name or scenario YAML path", read_only=True)
        self.mode = self.declare_mode()
        duration = ri.declare(self, "duration", 0.0, "simulated time to run [s]; 0: the "
                              "scenario's", 0.0, 1e6, read_only=True)
        command_timeout = ri.declare(self, "command_timeout", 0.05, "valve to null when the "
                                     "newest valid command is older [s] (lockstep: sim time, "
                                     "realtime: wall time)", 1e-3, 10.0)
        command_wait = ri.declare(self, "command_wait", 1.0, "lockstep: step without a command "
                                  "after this wall time [s]", 1e-3, 60.0)
        resend = ri.declare(self, "resend_period", 0.5, "lockstep: republish the waiting "
                            "measurement after this wall time [s]", 0.01, 10.0, read_only=True)
        holding = ri.declare(self, "hold", False, "do not step until ~/start is called (e.g. by "
                             "a recorder)", read_only=True)
        command_source = ri.declare(self, "command_source", ri.PUBLISHER_OF[ri.VALVE_COMMAND],
                                    "the node whose valve commands are accepted, while it is "
                                    "the only publisher on the command topic", read_only=True)
        if not command_source:
            raise ValueError("parameter 'command_source' must name a node, got ''")
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.scenario = resolve(scenario_ref)
        self.plant = HydrostaticPlant.for_scenario(self.scenario)
        self.period = self.plant.control_period
        final_step = int(round((duration or self.scenario.duration) / self.period))
        self.names = self.scenario.joint_names
        self.volt_limits = [d.input_voltage_limit for d in self.scenario.truth.drives]
        self.messages = PlantMessages(self, self.plant, self.scenario, ri.LOOP_PUBLISHER_QOS)
        ri.subscribe(self, JointState, ri.VALVE_COMMAND, self._on_command,
                     ri.subscription_qos(self.mode))
        self.create_service(Trigger, "~/start", self._on_start)
        self.rejections = ri.BurstLog(self.get_logger(), "rejected valve commands")
        self.stepping = LockstepStepping(
            self.plant, self._step, final_step=final_step, period=self.period,
            null_command=[0.0] * len(self.names), command_wait=command_wait,
            command_timeout=command_timeout, holding=holding, mode=self.mode,
            timeout_log=ri.BurstLog(self.get_logger(), "command timeouts (valves at null)"))
        # the stray-publisher guard: commands only while command_source is the only publisher
        self.command_topic = self.resolve_topic_name(ri.VALVE_COMMAND)
        self.command_guard = ri.GraphGuard(self, {ri.VALVE_COMMAND: command_source},
                                           on_change=lambda clear: self.stepping.guard(not clear))
        self.latency = LoopLatency()
        self._diag_steps, self._diag_wall = 0, time.monotonic()
        self.sensed = self.plant.sense().copy()    # sampled once per step, republished as is
        if self.mode == "realtime":
            self.create_timer(self.period, self.stepping.tick)
        else:
            self.create_timer(min(max(command_wait / 4, 0.002), 0.05), self.stepping.watch)
        self.create_timer(resend, self._publish)
        self.start_diagnostics("hydro_plant: plant")
        self.get_logger().info(
            f"scenario '{self.scenario.name}' ({self.scenario.truth.name}): {len(self.names)} "
            f"joint(s) ({', '.join(self.names)}) in {self.mode} mode, "
            f"{self.period * 1e3:g} ms period, {self.plant.substeps} RK4 sub-steps, "
            f"{final_step * self.period:g} s")
        self._publish()

    def _on_set_parameters(self, changes) -> SetParametersResult:
        for p in changes:                       # rclpy enforces the descriptors' ranges
            if p.name == "command_timeout":
                self.stepping.command_timeout = p.value
            elif p.name == "command_wait":
                self.stepping.command_wait = p.value
        return SetParametersResult(successful=True)

    def _on_start(self, request, response):
        response.success, response.message = True, self.stepping.start()
        return response

    def _on_command(self, msg) -> None:
        step = ri.step_of_stamp(msg.header.stamp, self.period)
        if not self.command_guard.topic_clear(self.command_topic):
            self.stepping.refuse(step)            # whose message is this? valve at null
            return
        volts = ri.padded(msg.effort, len(self.names))
        if not is_finite_command(volts, self.volt_limits):
            self.rejections.reject(f"{volts!r} V at step {step} (each must be finite and within "
                                   f"its valve's limit, +/-{self.volt_limits[0]:g} V)")
            self.stepping.reject(step)
            return
        self.rejections.accept()
        self.latency.command_in(step)
        self.stepping.accept(step, volts)

    def _step(self, volts) -> None:
        self.plant.step(volts)
        self.sensed = self.plant.sense().copy()
        self.latency.measurement_out(self.plant.steps)
        self._publish()

    def _publish(self) -> None:
        self.messages.publish(self.sensed)

    def diagnostic_status(self) -> tuple[int, str, dict]:
        now, st = time.monotonic(), self.stepping
        rate = (self.plant.steps - self._diag_steps) / max(now - self._diag_wall, 1e-9)
        self._diag_steps, self._diag_wall = self.plant.steps, now
        stale = st.command_wall is None or now - st.command_wall > max(st.command_timeout, 1.0)
        level = ri.OK if not (self.rejections.total or st.timeouts) else ri.WARN
        message = "finished" if st.finished else ("holding for ~/start" if st.holding else (
            "waiting for valve_command" if stale else self.mode))
        if st.timeout_log.in_burst and not st.finished:
            level = ri.ERROR
            message = f"COMMAND TIMEOUT: valve at null for {st.timeout_log.in_burst} steps"
        guard = self.command_guard.guard
        if not guard.clear:
            level = ri.ERROR
            message = (f"FOREIGN PUBLISHER on {self.command_topic}: valve at null while "
                       f"{guard.summary(guard.now_foreign())} is there")
        return level, message, {
            **self.latency.diagnostic_values(), "sim_time_s": f"{self.plant.time:.6f}",
            "steps": self.plant.steps, "step_rate_hz": f"{rate:.1f}", "late_commands": st.late,
            "command_timeouts": st.timeouts,
            "command_timeouts_after_startup": st.timeouts_after_startup,
            "rejected_commands": self.rejections.total, "steps_without_command": st.missing,
            "command_source": next(iter(guard.rules[self.command_topic] or ["any node"])),
            "command_publishers": self.command_guard.counts.get(self.command_topic, 0),
            "foreign_command_publishers": guard.summary(guard.now_foreign()) or "none",
            "foreign_command_publishers_seen": guard.seen_json(),
            "guarded_steps": st.guarded_steps, "command_stale": stale,
            "substeps": self.plant.substeps, "mode": self.mode, "joints": ",".join(self.names)}


main = main_of(PlantNode)

if __name__ == "__main__":
    run_as_script(main)
