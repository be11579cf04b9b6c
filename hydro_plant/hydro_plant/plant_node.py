"""
ROS 2 adapter of the truth plant, for any number of joints: measurements out, valve commands in.

Topics (one entry per joint in the system's joint order: keel_cant for the keel; slew,
boom, jib for the crane; see hydro_plant.ros_interface and docs/nodes.md):
  out  joint_states   sensor_msgs/JointState     q [rad], omega [rad/s],
                                                 motor torque D_m (p_A - p_B) [N*m]
  out  pressure_a/_b  sensor_msgs/FluidPressure  chamber pressures, absolute [Pa];
                                                 one message per joint, header.frame_id = the joint
  out  valve_flow     geometry_msgs/Vector3Stamped  x = Q_A, y = Q_B [m^3/s], z = spool [1];
                                                 per joint
  out  heel           sensor_msgs/Imu            the boat's heel (keel) or the ship's roll (crane)
                                                 as its IMU measures it (noise, bias)
  out  truth          sensor_msgs/JointState     the joints: true q, omega, n_j [N*m] as effort;
                                                 then <joint>_chamber_a/_b: true gauge pressure
                                                 [Pa] as position; then heel: the true heel
                                                 [rad] as position
  out  /clock         rosgraph_msgs/Clock        sim time
  out  /diagnostics   diagnostic_msgs/DiagnosticArray, 1 Hz wall
  in   valve_command  sensor_msgs/JointState     effort[j] = joint j's valve voltage [V],
                                                 stamped t_k
  srv  ~/start        std_srvs/Trigger           with hold:=true, stepping begins only when called

Modes: ``lockstep`` advances one control period when the command stamped with the
current sim time arrives (deterministic; the last measurement is republished every
`resend_period` s of wall time while it waits); ``realtime`` steps on a wall timer with
the newest command (from the first command on, so the loop is connected) and counts
late ones (older than the latest measurement). Stepping stops at `duration` (the
scenario's by default); the node then keeps publishing its final state on the resend
timer until it is stopped.

Fail-safe: a command with a value that is NaN, inf or beyond its valve's input limit
(+/-10 V for the keel) is rejected whole (counted, logged once per burst), never
integrated. A step without a valid command of its own (lockstep: none arrived within
`command_wait` s of wall time, armed from the first valid command on, or the one that
arrived was rejected) runs on the newest valid command while that is younger than
`command_timeout` (lockstep: sim time; realtime: wall time), else with every valve at
null; each such null step is a command timeout, reported on /diagnostics.

Stray publishers: commands are accepted only while the node `command_source` (default
nec_controller) is the only publisher on the command topic
(hydro_plant.publisher_guard; checked on the graph every 0.1 s and on every command whose
topic's publisher count changed); while any other publisher is there (another node, a
second nec_controller, a node not yet known by name) every step runs with the valves at
null, /diagnostics says ERROR naming its node, namespace and endpoint GID, and the plant
resumes with the next command after it is gone. Relief valves
and end stops are physics of the plant and always act. The plant also measures its loop
latency: the wall time from a step's measurement going out to that step's command coming
in (p50/p99 over the last 20000 commands, on /diagnostics).
"""
from __future__ import annotations

import collections
import sys
import time

from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure, Imu, JointState
from std_srvs.srv import Trigger

from . import ros_interface as ri
from .lockstep import LockstepStepping
from .plant import HydrostaticPlant, is_finite_command
from .scenario import resolve


class PlantNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("plant", **node_options)
        scenario_ref = ri.declare(self, "scenario", "nominal",
                                  "shipped scenario name or scenario YAML path",
                                  read_only=True)
        self.mode = ri.declare(self, "mode", "lockstep", "lockstep | realtime", read_only=True)
        duration = ri.declare(self, "duration", 0.0,
                              "simulated time to run [s]; 0: the scenario's", 0.0, 1e6,
                              read_only=True)
        command_timeout = ri.declare(self, "command_timeout", 0.05,
                                     "valve to null when the newest valid command is older [s] "
                                     "(lockstep: sim time, realtime: wall time)", 1e-3, 10.0)
        command_wait = ri.declare(self, "command_wait", 1.0,
                                  "lockstep: step without a command after this wall time [s]",
                                  1e-3, 60.0)
        resend = ri.declare(self, "resend_period", 0.5,
                            "lockstep: republish the waiting measurement after this wall time [s]",
                            0.01, 10.0,
                            read_only=True)
        holding = ri.declare(self, "hold", False,
                             "do not step until ~/start is called (e.g. by a recorder)",
                             read_only=True)
        command_source = ri.declare(self, "command_source", ri.PUBLISHER_OF[ri.VALVE_COMMAND],
                                    "the node whose valve commands are accepted, while it is "
                                    "the only publisher on the command topic", read_only=True)
        if self.mode not in ("lockstep", "realtime"):
            raise ValueError(f"parameter 'mode' must be lockstep or realtime, got {self.mode!r}")
        if not command_source:
            raise ValueError("parameter 'command_source' must name a node, got ''")
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.scenario = resolve(scenario_ref)
        self.plant = HydrostaticPlant.for_scenario(self.scenario)
        self.period = self.plant.control_period
        final_step = int(round((duration or self.scenario.duration) / self.period))
        drives = self.scenario.truth.drives
        self.p_atm = [d.atmospheric_pressure for d in drives]
        self.pressure_variance = [d.pressure_noise ** 2 for d in drives]
        self.nominal_inertias = self.scenario.nominal_inertias
        self.names = self.scenario.joint_names
        self.chamber_names = [f"{n}_chamber_{c}" for n in self.names for c in "ab"]
        self.truth_names = self.names + self.chamber_names + [ri.TRUTH_HEEL]
        # velocity, effort of the chambers and the heel
        self.no_chamber_values = [float("nan")] * (len(self.chamber_names) + 1)

        qos = ri.LOOP_PUBLISHER_QOS
        self.pubs = {topic: self.create_publisher(kind, topic, qos) for topic, kind in (
            (ri.JOINT_STATES, JointState), (ri.TRUTH, JointState), (ri.PRESSURE_A, FluidPressure),
            (ri.PRESSURE_B, FluidPressure), (ri.VALVE_FLOW, Vector3Stamped), (ri.HEEL, Imu))}
        self.pub_clock = self.create_publisher(Clock, ri.CLOCK, qos)
        self.pub_diag = self.create_publisher(ri.DiagnosticArray, ri.DIAGNOSTICS, 10)
        ri.subscribe(self, JointState, ri.VALVE_COMMAND, self._on_command,
                     ri.subscription_qos(self.mode))
        self.create_service(Trigger, "~/start", self._on_start)

        self.volt_limits = [d.input_voltage_limit for d in drives]
        self.rejections = ri.BurstLog(self.get_logger(), "rejected valve commands")
        self.stepping = LockstepStepping(
            self.plant, self._step, final_step=final_step, period=self.period,
            null_command=[0.0] * len(self.names),
            command_wait=command_wait, command_timeout=command_timeout, holding=holding,
            mode=self.mode,
            timeout_log=ri.BurstLog(self.get_logger(), "command timeouts (valves at null)"))
        # the stray-publisher guard: commands only while command_source is the only publisher
        self.command_topic = self.resolve_topic_name(ri.VALVE_COMMAND)
        self.command_guard = ri.GraphGuard(
            self, {ri.VALVE_COMMAND: command_source},
            on_change=lambda clear: self.stepping.guard(not clear))
        # loop latency: wall time from a step's measurement going out to its command coming in
        self.step_walls: dict[int, float] = {}
        self.latencies: collections.deque = collections.deque(maxlen=20000)
        self._diag_steps, self._diag_wall = 0, time.monotonic()
        self.measurement = self.plant.measure()       # sampled once per step, republished as is
        self._build_messages()
        if self.mode == "realtime":
            self.create_timer(self.period, self.stepping.tick)
        else:
            self.create_timer(min(max(command_wait / 4, 0.002), 0.05), self.stepping.watch)
        self.create_timer(resend, self._publish)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f"scenario '{self.scenario.name}' ({self.scenario.truth.name}): {len(self.names)} "
            f"joint(s) ({', '.join(self.names)}) in {self.mode} mode, "
            f"{self.period * 1e3:g} ms period, {self.plant.substeps} RK4 sub-steps, "
            f"{final_step * self.period:g} s")
        self._publish()

    def _on_set_parameters(self, changes) -> SetParametersResult:
        for p in changes:
            if p.name == "command_timeout":
                self.stepping.command_timeout = p.value    # rclpy enforces the descriptor's range
            elif p.name == "command_wait":
                self.stepping.command_wait = p.value
        return SetParametersResult(successful=True)

    def _on_start(self, request, response):
        response.success, response.message = True, self.stepping.start()
        return response

    # --- input
    def _on_command(self, msg: JointState) -> None:
        step = ri.step_of_stamp(msg.header.stamp, self.period)
        if not self.command_guard.topic_clear(self.command_topic):
            self.stepping.refuse(step)            # whose message is this? valve at null
            return
        _, _, volts = ri.joints_values(msg, len(self.names))
        if not is_finite_command(volts, self.volt_limits):
            self.rejections.reject(f"{volts!r} V at step {step} (each must be finite and within "
                                   f"its valve's limit, +/-{self.volt_limits[0]:g} V)")
            self.stepping.reject(step)
            return
        self.rejections.accept()
        sent = self.step_walls.pop(step, None)
        if sent is not None:
            self.latencies.append(time.monotonic() - sent)
        self.stepping.accept(step, volts)

    def _step(self, volts) -> None:
        self.plant.step(volts)
        self.measurement = self.plant.measure()
        self.step_walls[self.plant.steps] = time.monotonic()
        if len(self.step_walls) > 5000:              # a command that never came: forget the oldest
            del self.step_walls[next(iter(self.step_walls))]      # (steps are inserted in order)
        self._publish()

    # --- output
    def _build_messages(self) -> None:
        """
        Build every outgoing message once; each step refills them in place.

        They share one stamp, set once per step (ri.set_stamp); rclpy serializes a message when
        it is published, so refilling it afterwards changes nothing sent.
        """
        self.stamp = ri.stamp_of_step(0, self.period)
        self.msg_clock = Clock(clock=self.stamp)
        self.msg_joints = ri.joints_message(self.stamp, self.names, *[[0.0] * len(self.names)] * 3)
        self.msg_truth = ri.joints_message(self.stamp, self.truth_names,
                                           *[[0.0] * len(self.truth_names)] * 3)
        self.msg_pressures = [(ri.fluid_pressure(self.stamp, 0.0, var, name),
                               ri.fluid_pressure(self.stamp, 0.0, var, name),
                               ri.valve_flow(self.stamp, 0.0, 0.0, 0.0, name))
                              for name, var in zip(self.names, self.pressure_variance)]
        self.msg_heel = ri.heel_imu(self.stamp, 0.0)
        for msg in (self.msg_joints, self.msg_truth, self.msg_heel,
                    *(m for per_joint in self.msg_pressures for m in per_joint)):
            msg.header.stamp = self.stamp

    def _publish(self) -> None:
        ms, p = self.measurement, self.plant
        ri.set_stamp(self.stamp, p.steps, self.period)
        # what the loop waits for first (clock drives the trajectory node), the rest after
        self.pub_clock.publish(self.msg_clock)
        js = self.msg_joints
        js.position = [m.angle for m in ms]
        js.velocity = [m.speed for m in ms]
        js.effort = [m.motor_torque for m in ms]
        self.pubs[ri.JOINT_STATES].publish(js)
        pub_a, pub_b = self.pubs[ri.PRESSURE_A], self.pubs[ri.PRESSURE_B]
        pub_flow = self.pubs[ri.VALVE_FLOW]
        for (msg_a, msg_b, flow), m, atm in zip(self.msg_pressures, ms, self.p_atm):
            msg_a.fluid_pressure, msg_b.fluid_pressure = m.pressure_a + atm, m.pressure_b + atm
            flow.vector.x, flow.vector.y, flow.vector.z = m.flow_a, m.flow_b, m.spool
            pub_a.publish(msg_a)
            pub_b.publish(msg_b)
            pub_flow.publish(flow)
        ri.set_heel(self.msg_heel, p.measured_heel(), p.measured_heel_orientation())
        self.pubs[ri.HEEL].publish(self.msg_heel)
        x = p.state.reshape(p.axes, 6)
        nan = self.no_chamber_values
        truth = self.msg_truth
        truth.position = list(x[:, 0]) + list(x[:, 2:4].ravel()) + [p.heel_angle()]
        truth.velocity = list(x[:, 1]) + nan
        truth.effort = list(p.disturbance_torques(self.nominal_inertias)) + nan
        self.pubs[ri.TRUTH].publish(truth)

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        rate = (self.plant.steps - self._diag_steps) / max(now - self._diag_wall, 1e-9)
        self._diag_steps, self._diag_wall = self.plant.steps, now
        st = self.stepping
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
        lat = sorted(self.latencies)
        p50 = f"{1e3 * lat[len(lat) // 2]:.3f}" if lat else "nan"
        p99 = f"{1e3 * lat[min(len(lat) - 1, int(0.99 * len(lat)))]:.3f}" if lat else "nan"
        self.pub_diag.publish(ri.diagnostics(self, "hydro_plant: plant", level, message, {
            "command_latency_p50_ms": p50, "command_latency_p99_ms": p99,
            "latency_samples": len(lat),
            "sim_time_s": f"{self.plant.time:.6f}", "steps": self.plant.steps,
            "step_rate_hz": f"{rate:.1f}",
            "late_commands": st.late, "command_timeouts": st.timeouts,
            "command_timeouts_after_startup": st.timeouts_after_startup,
            "rejected_commands": self.rejections.total,
            "steps_without_command": st.missing,
            "command_source": next(iter(guard.rules[self.command_topic])),
            "foreign_command_publishers": guard.summary(guard.now_foreign()) or "none",
            "foreign_command_publishers_seen": guard.seen_json(),
            "guarded_steps": st.guarded_steps,
            "command_stale": stale, "substeps": self.plant.substeps, "mode": self.mode,
            "joints": ",".join(self.names)}))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run hydro_plant plant_node``."""
    from .node_runner import run_node

    return run_node(PlantNode, args)


if __name__ == "__main__":
    sys.exit(main())
