"""
The controller node's loop on the graph: a step's inputs gathered, the step, the command out.

Lockstep: a step runs once every input of t_k is in (`lockstep.StampSync`); realtime: on each
measurement, with the newest of the rest. Each step is answered with `ControllerCore.step`,
or with the valve at null while the node is in a safe state (no observer; a foreign publisher
on an input: `ros_interface.GraphGuard`; realtime, no measurement for `measurement_timeout`
s). Two 10 ms watches: the active observer's estimate late (failover,
`supervision.ObserverSupervisor`) and, in realtime, measurements stale.
"""
from __future__ import annotations

import time

import numpy as np

from hydro_ros import ros_interface as ri

from .supervision import Switch


class ControllerInputs:
    """Subscriptions, step synchronisation, the command publisher and the watches of a node."""

    def __init__(self, node, topics, mode: str, scenario, core, supervisor, switch) -> None:
        self.node, self.mode, self.core = node, mode, core
        self.supervisor, self.switch = supervisor, switch
        self.period = scenario.control_period
        self.n = scenario.axes
        valves = [f"{name}_valve" for name in scenario.joint_names]
        nan = [float("nan")] * self.n
        self.command_msg = ri.joints_message(ri.stamp_of_step(0, self.period), valves, nan, nan,
                                             [0.0] * self.n)
        synced = [t for t, _ in topics] if mode == "lockstep" else [ri.JOINT_STATES]
        self.sync = ri.StampSync(synced, self._on_inputs, self._republish)
        self.latest: dict = {}
        qos = ri.subscription_qos(mode)
        for topic, kind in topics:
            ri.subscribe(node, kind, topic, lambda m, t=topic: self._on_message(t, m), qos)
        self.guard = ri.GraphGuard.of_suite(node, [t for t, _ in topics])
        self.pub = node.create_publisher(ri.JointState, ri.VALVE_COMMAND, ri.LOOP_PUBLISHER_QOS)
        self.rejections = ri.BurstLog(node.get_logger(), "rejected control inputs (valve to null)")
        self.last_command = None
        self.last_inputs: tuple[int, dict] | None = None
        self.last_step = self.last_measurement_step = -1
        self.last_measurement_wall: float | None = None
        self.last_input_wall: float | None = None
        self.stale = False                       # realtime: measurements stale, safe state
        self._diag_commands, self._diag_wall = 0, time.monotonic()
        if core.needs_observer:
            node.create_timer(0.01, self._watch_estimate)
        if mode == "realtime":
            node.create_timer(0.01, self._watch_measurements)

    def observers_on_graph(self) -> set[str]:
        """Return the nodes publishing estimates (the observers a swap or failover can take)."""
        ns = self.node.get_namespace().rstrip("/")
        topic = ri.ESTIMATE if ri.ESTIMATE.startswith("/") else f"{ns}/{ri.ESTIMATE}"
        return {i.node_name for i in self.node.get_publishers_info_by_topic(topic)}

    def execute(self, switch: Switch) -> None:
        """Carry out a switch, and use the new observer's estimate of this step if it is in."""
        self.switch.execute(switch)
        msg = self.latest.get(("estimate", switch.activate))
        if msg is not None and self.mode == "lockstep":
            self.sync.add(ri.ESTIMATE, ri.step_of_stamp(msg.header.stamp, self.period), msg)

    # --- inputs
    def _on_message(self, topic: str, msg) -> None:
        step = ri.step_of_stamp(msg.header.stamp, self.period)
        sv = self.supervisor
        if sv.swap_due(step):
            for switch in sv.scheduled(step, time.monotonic(), self.observers_on_graph()):
                self.execute(switch)
        if topic == ri.JOINT_STATES and step > self.last_measurement_step:   # new, not a resend
            self.last_measurement_wall, self.last_measurement_step = time.monotonic(), step
            if self.stale:
                self.stale = False
                self.node.get_logger().warning(f"measurements are back at step {step}: leaving "
                                               "the safe state")
        if topic == ri.ESTIMATE:
            source = msg.header.frame_id
            self.latest[("estimate", source)] = msg
            if not sv.delivered(source, step, time.monotonic()):
                return                                   # a shadow or a just-deactivated observer
        self.latest[topic] = msg
        if topic not in self.sync.topics:
            return
        if sv.safe_state and self.mode == "lockstep" and topic != ri.ESTIMATE:
            # in the safe state a step needs everything but the estimate: hold, valve at null
            if self.sync.store(topic, step, msg) and self.sync.complete_without(step, ri.ESTIMATE):
                self._publish(step, self.core.null_command().volts)
            return
        self.sync.add(topic, step, msg)

    def _on_inputs(self, step: int, msgs: dict) -> None:
        self.last_input_wall = time.monotonic()
        self.last_inputs = (step, msgs)
        self.supervisor.step_complete()
        if self.core.needs_observer and self.supervisor.safe_state:
            self._publish(step, self.core.null_command().volts)
            return
        if not self.guard.clear:                         # whose inputs are these? hold
            self.core.counts.guarded += 1
            self._publish(step, self.core.null_command().volts)
            return
        get = msgs.get if self.mode == "lockstep" else (lambda t: msgs.get(t, self.latest.get(t)))
        topics = (ri.JOINT_STATES, ri.REFERENCE, ri.ESTIMATE, ri.HEEL)
        js, ref, est, heel = (get(t) for t in topics)
        assert js is not None               # a step is complete only with its joint_states
        decision = self.core.step(
            js.position, js.velocity, js.effort,
            None if ref is None else ri.joints_reference_values(ref, self.n),
            None if est is None else ri.joints_values(est, self.n),
            ri.heel_of(heel) if heel is not None else 0.0)
        if decision.volts is None:
            return
        if decision.rejected:
            self.rejections.reject(f"step {step}: {decision.rejected}")
            self._publish(step, decision.volts)
            return
        self.rejections.accept()
        self._publish(step, decision.volts, est.header.frame_id if est is not None else "")

    def _publish(self, step: int, volts: np.ndarray, source: str = "") -> None:
        """`source`: the observer whose estimate the command was computed from ("" for none)."""
        self.last_step = max(self.last_step, step)
        msg = self.command_msg                   # built once, refilled (no constructors per step)
        ri.set_stamp(msg.header.stamp, step, self.period)
        msg.header.frame_id = source
        msg.effort = volts.tolist()
        self.last_command = msg
        self.pub.publish(msg)

    def _republish(self, step: int) -> None:
        """Answer a resend of step's measurement: its command again, or (realtime) compute it."""
        last = self.last_command
        if last is not None and ri.step_of_stamp(last.header.stamp, self.period) == step:
            self.pub.publish(last)
        elif (self.mode == "realtime" and self.last_inputs is not None
                and self.last_inputs[0] == step):
            self._on_inputs(*self.last_inputs)

    # --- the watches
    def _watch_estimate(self) -> None:
        """Failover when the active observer's estimate is late while everything else is in."""
        now, sv = time.monotonic(), self.supervisor
        if self.mode == "lockstep":
            step = sv.failover_step(now, waiting=self.sync.waiting_for(ri.ESTIMATE))
        else:
            m = self.latest.get(ri.JOINT_STATES)
            measured = ri.step_of_stamp(m.header.stamp, self.period) if m is not None else None
            step = sv.failover_step(now, measured_step=measured)
        if step is None:
            return
        decision = sv.fail_over(step, now, self.observers_on_graph())
        if isinstance(decision, Switch):
            self.execute(decision)
            return
        if decision.entered:
            self.node.get_logger().error(f"no observer publishes '{ri.ESTIMATE}': safe state, "
                                         f"valve to null (hold) from step {step}")
        if self.mode == "lockstep" and self.sync.complete_without(step, ri.ESTIMATE):
            self._publish(step, self.core.null_command().volts)

    def _watch_measurements(self) -> None:
        """Realtime: no measurement for `measurement_timeout` s: safe state, valve to null."""
        if self.last_measurement_wall is None:
            return                                   # the loop has not started
        age = time.monotonic() - self.last_measurement_wall
        timeout = self.node.measurement_timeout
        if age <= timeout:
            return
        if not self.stale:
            self.stale = True
            self.node.get_logger().error(f"no measurement for {age:.3f} s (measurement_timeout "
                                         f"{timeout:g} s): safe state, valve to null")
        step = self.last_measurement_step + int(age / self.period)
        self._publish(max(step, self.last_step + 1), self.core.null_command().volts)

    def status(self, law: str) -> tuple[int, str, dict]:
        """Return the node's /diagnostics (level, message, values)."""
        now, counts, sv, guard = time.monotonic(), self.core.counts, self.supervisor, self.guard
        rate = (counts.commands - self._diag_commands) / max(now - self._diag_wall, 1e-9)
        self._diag_commands, self._diag_wall = counts.commands, now
        stale = self.last_input_wall is None or now - self.last_input_wall > 1.0
        level = ri.ERROR if sv.safe_state or self.stale or not guard.clear else (
            ri.WARN if stale or sv.failovers or self.rejections.in_burst else ri.OK)
        message = (f"SAFE STATE: valve at null; {guard.message()}" if not guard.clear else
                   "SAFE STATE: no observer, valve at null" if sv.safe_state else
                   "SAFE STATE: measurements stale, valve at null" if self.stale else
                   f"{law}, observer {sv.active}" + (", inputs stale" if stale else ""))
        return level, message, {
            "law": law, "active_observer": sv.active,
            "safe_state": sv.safe_state or self.stale or not guard.clear,
            "measurements_stale": self.stale, "guarded_commands": counts.guarded,
            **guard.diagnostic_values(), "rejected_inputs": counts.rejected,
            "failovers": len(sv.failovers),
            "last_failover": sv.failovers[-1] if sv.failovers else "",
            "swaps": len(sv.swaps), "last_swap": sv.swaps[-1] if sv.swaps else "",
            "commands": counts.commands, "command_rate_hz": f"{rate:.1f}",
            "safe_commands": counts.safe, "saturated_commands": counts.saturated,
            "missing_inputs": counts.missing, "inputs_stale": stale,
            "pending_steps": self.sync.pending_steps}
