"""
ROS 2 node of the control laws.

`nec_controller` (parameter `law`: one of `laws.CONTROLLERS`), and the supervisor of the
observers.

Every message carries one entry per joint, in the system's joint order (keel_cant for the
keel; slew, boom, jib for the crane):
  in   joint_states  sensor_msgs/JointState   the plant's q, omega, motor torque of t_k
                     (p_L = torque / D_m)
  in   reference     trajectory_msgs/JointTrajectory   q_d, q_dot_d, q_ddot_d of t_k
  in   estimate      sensor_msgs/JointState   (q_hat, omega_hat, n_hat) of t_k; only the
                     estimates of the selected observer (header.frame_id) are used
  in   heel          sensor_msgs/Imu          the boat's heel / the ship's roll as the IMU
                     gives it (the laws that use it: `laws.HEEL_LAWS`)
  out  valve_command sensor_msgs/JointState   <joint>_valve: effort = valve voltage [V],
                     stamped t_k;
                     header.frame_id the observer whose estimate it used ("" for none: safe state,
                     rejected input)
  out  /diagnostics  includes active_observer, failovers, safe_state

Observer swap: set parameter `active_observer` (``hydro swap-observer TARGET``) and, with
`swap_at` >= 0, the sim time [s] at which to switch; otherwise it switches at the next
step. `swap_schedule` ("t:node;t:node") plans swaps in advance. The switch happens at a
step boundary: the target is activated (it has been shadowing, and republishes its
latest estimate on activation), the previous one deactivated.
Failover: if the selected observer's estimate of a step is missing
`estimate_timeout_periods` control periods (wall time in lockstep, at least 0.5 s, and
the observer silent for as long: one answering a backlog of older steps is only late;
realtime: sim time, and the observer silent for as long in wall time, at least 0.5 s,
so a merely late observer on a loaded machine is not failed) after everything else of
that step, a standby (another node offering `estimate`) is activated; with none, the valve
goes to null (hold) and /diagnostics says so until an observer is available again.

Bad input: a step whose measurement, reference or estimate holds NaN or inf (or a
missing field) is rejected (counted, logged once per burst) and answered with the valve
at null, so the lockstep loop goes on and nothing unfinite reaches the valve.
Stray publishers: while a publisher other than the suite's (the plant on joint_states and
heel, trajectory_node on reference, any observer once by name on estimate; a second node
of the same name is foreign too) is on an input topic, every step is answered with the
valve at null (safe state, /diagnostics ERROR naming it: node, namespace, endpoint GID),
until it is gone (ros_interface.GraphGuard, 0.1 s).
Stale measurements (realtime): when no measurement has arrived for
`measurement_timeout` s of wall time, the controller enters a safe state, commands the
valve to null every 10 ms and says so on /diagnostics, until measurements return. (In
lockstep the plant paces time; a silent plant is the launcher's stall report.)
Saturation: each torque demand is limited to 0.9 D_m (p_S - p_T) and each valve to
+/-10 V; the observers take the *measured* torque, and the laws with a state of their own
(the integrator of exact_linearization_integral, ARC's theta_hat) stop integrating in the
direction of a saturated command, so nothing winds up while saturated. A redesign (a
tunable parameter set) keeps that state.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import JointTrajectory

from hydro_observer.estimate import Estimate
from hydro_plant import ros_interface as ri
from hydro_plant.scenario import resolve

from .laws import CONTROLLERS, HEEL_LAWS, ControlLaw, check_law
from .supervision import ObserverSupervisor, Switch

TUNABLE = ("controller_bandwidth", "pressure_bandwidth", "pressure_integral_bandwidth",
           "adrc_observer_bandwidth")


class ControllerNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("nec_controller", **node_options)
        scenario_ref = ri.declare(self, "scenario", "nominal",
                                  "shipped scenario name or YAML path", read_only=True)
        self.law_name = ri.declare(self, "law", "nec",
                                   " | ".join(CONTROLLERS), read_only=True)
        self.mode = ri.declare(self, "mode", "lockstep", "lockstep | realtime", read_only=True)
        if self.law_name not in CONTROLLERS:
            raise ValueError(f"parameter 'law' must be one of {', '.join(CONTROLLERS)}, got "
                             f"{self.law_name!r}")
        if self.mode not in ("lockstep", "realtime"):
            raise ValueError(f"parameter 'mode' must be lockstep or realtime, got {self.mode!r}")
        # with the bandwidths `hydro design` chose for this law (the scenario's tuning:), as
        # hydro sim runs it
        self.scenario = resolve(scenario_ref).for_law(self.law_name)
        try:
            check_law(self.law_name, self.scenario)
        except ValueError as exc:
            raise ValueError(f"parameter 'law': {exc}") from None
        self.names = self.scenario.joint_names
        self.valve_names = [f"{n}_valve" for n in self.names]
        self.null_command = [0.0] * len(self.names)
        self.no_values = [float("nan")] * len(self.names)     # a command's position, velocity
        self.command_msg = ri.joints_message(ri.stamp_of_step(0, self.scenario.control_period),
                                             self.valve_names, self.no_values, self.no_values,
                                             self.null_command)
        c = self.scenario.controller
        ri.declare(self, "controller_bandwidth", float(c["controller_bandwidth"]),
                   "closed-loop poles of the position loop at -omega_c [rad/s]", 0.1, 200.0)
        ri.declare(self, "pressure_bandwidth", float(c["pressure_bandwidth"]),
                   "inner load-pressure loop bandwidth [rad/s]", 1.0, 2000.0)
        ri.declare(self, "pressure_integral_bandwidth", float(c["pressure_integral_bandwidth"]),
                   "integral corner of the load-pressure loop [rad/s]; 0: none", 0.0, 200.0)
        ri.declare(self, "adrc_observer_bandwidth", float(c["adrc_observer_bandwidth"]),
                   "law adrc: the LESO's poles at -omega_o [rad/s]", 1.0, 2000.0)
        active = ri.declare(self, "active_observer", "nec_observer",
                            "node whose estimates are used; set it to swap observers")
        ri.declare(self, "swap_at", -1.0,
                   "sim time [s] of a swap set through active_observer; <0: next step",
                   -1.0, 1e6)
        schedule = ri.declare(self, "swap_schedule", "", "planned swaps 't:node;t:node' [s]",
                              read_only=True)
        timeout_periods = ri.declare(self, "estimate_timeout_periods", 50,
                                     "failover when the estimate is this many control periods "
                                     "late", 1, 100000)
        self.measurement_timeout = ri.declare(self, "measurement_timeout", 0.1,
                                              "realtime: safe state (valve to null) when no "
                                              "measurement arrived for this wall time [s]", 1e-3,
                                              60.0)
        self.law = ControlLaw(self.law_name, self.scenario, **self._tuning())
        self.period = self.scenario.control_period
        self.supervisor = ObserverSupervisor(active, self.period, self.mode, timeout_periods,
                                             time.monotonic(), ri.ESTIMATE, schedule)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        inputs = [(ri.JOINT_STATES, JointState), (ri.REFERENCE, JointTrajectory)]
        if self.law.needs_observer:
            inputs.append((ri.ESTIMATE, JointState))
        if self.law_name in HEEL_LAWS:
            inputs.append((ri.HEEL, Imu))
        # lockstep waits for every input of t_k; realtime runs on each measurement with the newest
        # rest
        synced = [t for t, _ in inputs] if self.mode == "lockstep" else [ri.JOINT_STATES]
        self.sync = ri.StampSync(synced, self._on_inputs, self._republish)
        self.last_command: JointState | None = None
        self.last_inputs: tuple[int, dict] | None = None
        self.latest: dict[str, object] = {}
        qos = ri.subscription_qos(self.mode)
        for topic, kind in inputs:
            ri.subscribe(self, kind, topic, lambda m, t=topic: self._on_message(t, m), qos)
        # the stray-publisher guard: a foreign publisher on an input -> safe state, valve at null
        self.input_guard = ri.GraphGuard.of_suite(self, [t for t, _ in inputs])
        self.guarded_commands = 0
        self.pub = self.create_publisher(JointState, ri.VALVE_COMMAND, ri.LOOP_PUBLISHER_QOS)
        self.pub_diag = self.create_publisher(ri.DiagnosticArray, ri.DIAGNOSTICS, 10)
        self.lifecycle_clients: dict[str, object] = {}
        self.commands = self.saturated = self.missing = self.safe_commands = 0
        self.rejections = ri.BurstLog(self.get_logger(), "rejected control inputs (valve to null)")
        self.stale = False                       # realtime: measurements stale, safe state
        self.last_measurement_wall: float | None = None
        self.last_measurement_step = -1
        self.last_input_wall: float | None = None
        self.last_step = -1
        self._diag_commands, self._diag_wall = 0, time.monotonic()
        self.create_timer(1.0, self._publish_diagnostics)
        if self.law.needs_observer:
            self.create_timer(0.01, self._watch_estimate)
        if self.mode == "realtime":
            self.create_timer(0.01, self._watch_measurements)
        self.get_logger().info(f"law {self.law_name} in {self.mode} mode, scenario "
                               f"'{self.scenario.name}', observer '{active}'")

    # --- parameters
    def _tuning(self) -> dict:
        return {name: self.get_parameter(name).value for name in TUNABLE}

    def _on_set_parameters(self, changes) -> SetParametersResult:
        tuning, touched = self._tuning(), False
        swap_target, swap_at = None, self.get_parameter("swap_at").value
        for p in changes:
            if p.name in TUNABLE:
                tuning[p.name], touched = p.value, True
            elif p.name == "active_observer":
                swap_target = p.value
            elif p.name == "swap_at":
                swap_at = p.value
            elif p.name == "measurement_timeout":
                self.measurement_timeout = p.value
        step = None
        if swap_target is not None:
            try:
                step = self.supervisor.plan(swap_target, swap_at, self._observers_on_graph(),
                                            self.last_step)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if step is not None:
            self.get_logger().info(f"swap to '{swap_target}' planned at step {step} "
                                   f"(t = {step * self.period:.3f} s)")
        if touched:
            try:
                law = ControlLaw(self.law_name, self.scenario, **tuning)
                law.set_state(self.law.get_state())
                self.law = law
            except (ValueError, TypeError, ArithmeticError) as exc:
                return SetParametersResult(successful=False,
                                           reason=f"controller redesign failed: {exc}")
            self.get_logger().info(f"controller redesigned: {tuning}")
        return SetParametersResult(successful=True)

    # --- observer supervision
    def _observers_on_graph(self) -> set[str]:
        return {i.node_name
                for i in self.get_publishers_info_by_topic(self._resolved(ri.ESTIMATE))}

    def _resolved(self, topic: str) -> str:
        ns = self.get_namespace().rstrip("/")
        return topic if topic.startswith("/") else f"{ns}/{topic}"

    def _lifecycle_client(self, node_name: str):
        """Return the client of an observer's lifecycle change_state service (created once)."""
        client = self.lifecycle_clients.get(node_name)
        if client is None:
            ns = self.get_namespace().rstrip("/")
            client = self.create_client(ChangeState, f"{ns}/{node_name}/change_state")
            self.lifecycle_clients[node_name] = client
        return client

    def _change_state(self, node_name: str, transition: int) -> None:
        client = self._lifecycle_client(node_name)
        if client.service_is_ready() or client.wait_for_service(timeout_sec=0.2):
            future = client.call_async(ChangeState.Request(transition=Transition(id=transition)))
            if transition == Transition.TRANSITION_ACTIVATE:
                future.add_done_callback(lambda f, name=node_name: self._on_activated(name, f))
        else:
            self.get_logger().warning(f"lifecycle service of '{node_name}' is not available")

    def _on_activated(self, node_name: str, future) -> None:
        """Start the new observer's grace before a failover when it answers its activation."""
        try:
            if future.result().success:
                self.supervisor.activated(node_name, time.monotonic())
                self.get_logger().info(f"observer '{node_name}' confirmed its activation")
        except Exception as exc:   # a failed call: no answer to take
            self.get_logger().warning(f"activation of '{node_name}' not confirmed: {exc}")

    def _execute(self, switch: Switch) -> None:
        """Activate the new observer, deactivate the old one, and use a waiting estimate."""
        self._change_state(switch.activate, Transition.TRANSITION_ACTIVATE)
        if switch.deactivate is not None:
            self._change_state(switch.deactivate, Transition.TRANSITION_DEACTIVATE)
        self.get_logger().warning(f"observer {switch.event}")
        # an estimate of this step from the new observer may already be waiting in `latest`
        msg = self.latest.get(("estimate", switch.activate))
        if msg is not None and self.mode == "lockstep":
            self.sync.add(ri.ESTIMATE, ri.step_of_stamp(msg.header.stamp, self.period), msg)

    def _watch_estimate(self) -> None:
        """Failover when the active observer's estimate is late while everything else is in."""
        now = time.monotonic()
        if self.mode == "lockstep":
            step = self.supervisor.failover_step(now, waiting=self.sync.waiting_for(ri.ESTIMATE))
        else:
            m = self.latest.get(ri.JOINT_STATES)
            measured = ri.step_of_stamp(m.header.stamp, self.period) if m is not None else None
            step = self.supervisor.failover_step(now, measured_step=measured)
        if step is None:
            return
        decision = self.supervisor.fail_over(step, now, self._observers_on_graph())
        if isinstance(decision, Switch):
            self._execute(decision)
            return
        if decision.entered:
            self.get_logger().error(f"no observer publishes '{ri.ESTIMATE}': safe state, valve to "
                                    f"null (hold) from step {step}")
        if self.mode == "lockstep" and self.sync.complete_without(step, ri.ESTIMATE):
            self._publish_command(step, self.null_command, safe=True)

    def _watch_measurements(self) -> None:
        """Realtime: no measurement for `measurement_timeout` s: safe state, valve to null."""
        if self.last_measurement_wall is None:
            return                                   # the loop has not started
        age = time.monotonic() - self.last_measurement_wall
        if age <= self.measurement_timeout:
            return
        if not self.stale:
            self.stale = True
            self.get_logger().error(f"no measurement for {age:.3f} s (measurement_timeout "
                                    f"{self.measurement_timeout:g} s): safe state, valve to null")
        step = self.last_measurement_step + int(age / self.period)
        self._publish_command(max(step, self.last_step + 1), self.null_command, safe=True)

    # --- inputs
    def _on_message(self, topic: str, msg) -> None:
        step = ri.step_of_stamp(msg.header.stamp, self.period)
        if self.supervisor.swap_due(step):
            now, observers = time.monotonic(), self._observers_on_graph()
            for switch in self.supervisor.scheduled(step, now, observers):
                self._execute(switch)
        # a new one, not a resend
        if topic == ri.JOINT_STATES and step > self.last_measurement_step:
            self.last_measurement_wall = time.monotonic()
            self.last_measurement_step = step
            if self.stale:
                self.stale = False
                self.get_logger().warning(f"measurements are back at step {step}: leaving the "
                                          "safe state")
        if topic == ri.ESTIMATE:
            source = msg.header.frame_id
            self.latest[("estimate", source)] = msg
            if not self.supervisor.delivered(source, step, time.monotonic()):
                return                                   # a shadow or a just-deactivated observer
        self.latest[topic] = msg
        if topic not in self.sync.topics:
            return
        if self.supervisor.safe_state and self.mode == "lockstep" and topic != ri.ESTIMATE:
            # in the safe state a step needs everything but the estimate: hold, valve at null
            if self.sync.store(topic, step, msg) and self.sync.complete_without(step, ri.ESTIMATE):
                self._publish_command(step, self.null_command, safe=True)
            return
        self.sync.add(topic, step, msg)

    def _on_inputs(self, step: int, msgs: dict) -> None:
        self.last_input_wall = time.monotonic()
        self.last_inputs = (step, msgs)
        self.supervisor.step_complete()
        get = msgs.get if self.mode == "lockstep" else (lambda t: msgs.get(t, self.latest.get(t)))
        n = len(self.names)
        readings = self.scenario.nominal.readings(*ri.joints_values(msgs[ri.JOINT_STATES], n))
        ref_msg, est_msg, heel_msg = get(ri.REFERENCE), get(ri.ESTIMATE), get(ri.HEEL)
        if self.law.needs_observer and self.supervisor.safe_state:
            self._publish_command(step, self.null_command, safe=True)
            return
        if not self.input_guard.clear:                   # whose inputs are these? hold
            self.guarded_commands += 1
            self._publish_command(step, self.null_command, safe=True)
            return
        if ref_msg is None or (self.law.needs_observer and est_msg is None):
            self.missing += 1
            return
        references = np.array(ri.joints_reference_values(ref_msg, n))
        estimates = None
        if est_msg is not None:
            estimates = [Estimate(q, w, d) for q, w, d in zip(*ri.joints_values(est_msg, n))]
        heel = ri.heel_of(heel_msg) if heel_msg is not None else 0.0
        values = [*(v for r in readings
                    for v in (r.angle, r.speed, r.motor_torque, r.load_pressure)),
                  *references.ravel(), heel,
                  *(v for e in (estimates or ()) for v in (e.angle, e.speed, e.disturbance))]
        if not all(map(math.isfinite, values)):
            self.rejections.reject(f"step {step}: measurement {[r.finite for r in readings]}, "
                                   f"reference {references.tolist()}, estimate {estimates}")
            self._publish_command(step, self.null_command, safe=True)
            return
        self.rejections.accept()
        commands = self.law.commands(readings, estimates, references, heel)
        self.saturated += int(any(c.saturated for c in commands))
        self._publish_command(step, [c.volts for c in commands],
                              source=est_msg.header.frame_id if est_msg is not None else "")

    def _publish_command(self, step: int, volts, safe: bool = False, source: str = "") -> None:
        """`source`: the observer whose estimate the command was computed from ("" for none)."""
        self.commands += 1
        self.safe_commands += int(safe)
        self.last_step = max(self.last_step, step)
        msg = self.command_msg                   # built once, refilled (no constructors per step)
        ri.set_stamp(msg.header.stamp, step, self.period)
        msg.header.frame_id = source
        msg.effort = volts
        self.last_command = msg
        self.pub.publish(msg)

    def _republish(self, step: int) -> None:
        """
        Answer a resend of step's measurement.

        Send its command again, or (realtime, when an input was missing the first time) compute it
        now with the newest inputs.
        """
        if (self.last_command is not None
                and ri.step_of_stamp(self.last_command.header.stamp, self.period) == step):
            self.pub.publish(self.last_command)
        elif (self.mode == "realtime" and self.last_inputs is not None
                and self.last_inputs[0] == step):
            self._on_inputs(*self.last_inputs)

    def _supervise(self) -> None:
        """
        1 Hz.

        Know every observer's lifecycle service in advance; leave the safe state for any observer
        that appears.
        """
        observers = self._observers_on_graph() if self.law.needs_observer else set()
        for name in observers:
            self._lifecycle_client(name)
        switch = self.supervisor.recover(observers, self.last_step + 1, time.monotonic())
        if switch is not None:
            self._execute(switch)

    def _publish_diagnostics(self) -> None:
        self._supervise()
        now = time.monotonic()
        rate = (self.commands - self._diag_commands) / max(now - self._diag_wall, 1e-9)
        self._diag_commands, self._diag_wall = self.commands, now
        stale = self.last_input_wall is None or now - self.last_input_wall > 1.0
        sv = self.supervisor
        guard = self.input_guard
        level = ri.ERROR if sv.safe_state or self.stale or not guard.clear else (
            ri.WARN if stale or sv.failovers or self.rejections.in_burst else ri.OK)
        message = (f"SAFE STATE: valve at null; {guard.message()}" if not guard.clear else
                   "SAFE STATE: no observer, valve at null" if sv.safe_state else
                   "SAFE STATE: measurements stale, valve at null" if self.stale else
                   f"{self.law_name}, observer {sv.active}" + (", inputs stale" if stale else ""))
        self.pub_diag.publish(ri.diagnostics(
            self, "hydro_controller: nec_controller", level, message, {
                "law": self.law_name, "active_observer": sv.active,
                "safe_state": sv.safe_state or self.stale or not guard.clear,
                "measurements_stale": self.stale, "guarded_commands": self.guarded_commands,
                **guard.diagnostic_values(),
                "rejected_inputs": self.rejections.total,
                "failovers": len(sv.failovers),
                "last_failover": sv.failovers[-1] if sv.failovers else "",
                "swaps": len(sv.swaps), "last_swap": sv.swaps[-1] if sv.swaps else "",
                "commands": self.commands, "command_rate_hz": f"{rate:.1f}",
                "safe_commands": self.safe_commands,
                "saturated_commands": self.saturated, "missing_inputs": self.missing,
                "inputs_stale": stale,
                "pending_steps": self.sync.pending_steps}))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run hydro_controller nec_controller``."""
    from hydro_plant.node_runner import run_node

    return run_node(ControllerNode, args)


if __name__ == "__main__":
    sys.exit(main())
