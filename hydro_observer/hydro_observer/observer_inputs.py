"""
An observer node's loop on the graph: measurement and command in, the step, the estimate out.

Lockstep: the estimate of t_k once the measurement of t_k (and the heel of t_k, with a known
bias) and the command of t_{k-1} are in; realtime: on each measurement with the newest
command, the observers coasting over the periods the node never saw. Inactive (shadowing) the
node also keeps the other observers' estimates of the last steps, for a handover.
"""
from __future__ import annotations

import math
import time

from hydro_ros import ros_interface as ri


class ObserverInputs:
    """Subscriptions, step synchronisation and the estimate publisher of an observer node."""

    def __init__(self, node, scenario, mode: str, known_bias: bool) -> None:
        self.node, self.mode, self.known_bias = node, mode, known_bias
        self.period, self.n = scenario.control_period, scenario.axes
        self.pub = None
        self.subs: list = []
        self.sync: ri.StampSync | None = None
        self.commands: dict[int, list[float]] = {}
        self.waiting: dict[int, tuple] = {}
        self.newest_command = [0.0] * self.n
        self.newest_heel = None
        self.updates = 0
        self.rejections = ri.BurstLog(node.get_logger(), "rejected measurements")
        self.command_rejections = ri.BurstLog(node.get_logger(), "rejected valve commands")
        self.last_step = -1
        self.last_message = None
        nothing = [float("nan")] * self.n
        self.estimate_msg = ri.joints_message(ri.stamp_of_step(0, self.period),
                                              scenario.joint_names, nothing, nothing, nothing,
                                              source=node.get_name())
        self.estimate_sub = None
        self.foreign_estimates: dict[int, object] = {}    # step -> the active one's estimate
        self.last_input_wall: float | None = None
        self._diag_updates, self._diag_wall = 0, time.monotonic()
        # the stray-publisher guard on the inputs: reported (the controller and plant act on it)
        self.guard = ri.GraphGuard.of_suite(
            node, [ri.JOINT_STATES, ri.VALVE_COMMAND] + ([ri.HEEL] if known_bias else []))

    @property
    def open_(self) -> bool:
        """Return whether the node is configured (its inputs subscribed)."""
        return self.sync is not None

    def open(self, publisher) -> None:
        """Configure: subscribe to the inputs, with `publisher` for the estimates."""
        self.pub = publisher
        node, qos = self.node, ri.subscription_qos(self.mode)
        lockstep_heel = self.known_bias and self.mode == "lockstep"
        self.sync = ri.StampSync([ri.JOINT_STATES] + ([ri.HEEL] if lockstep_heel else []),
                                 self._on_measurement, self._republish)
        self.subs = [ri.subscribe(node, ri.JointState, ri.JOINT_STATES,
                                  lambda m: self._on_input(ri.JOINT_STATES, m), qos),
                     ri.subscribe(node, ri.JointState, ri.VALVE_COMMAND, self._on_command, qos)]
        if self.known_bias:
            self.subs.append(ri.subscribe(node, ri.Imu, ri.HEEL, self._on_heel, qos))
        self.listen_to_other_estimates(True)

    def close(self):
        """Clean up: drop the subscriptions; return the estimate publisher to destroy."""
        for sub in self.subs:
            self.node.destroy_subscription(sub)
        self.subs = []
        self.listen_to_other_estimates(False)
        publisher, self.pub = self.pub, None
        return publisher

    def activated(self, handover: bool) -> str:
        """On activation: hand over if asked, republish the latest estimate; returns a log note."""
        self.listen_to_other_estimates(False)
        handed = ""
        foreign = self.foreign_estimates.get(self.last_step)
        if handover and foreign is not None and self.last_message is not None:
            self.node.observers.handover(list(zip(*ri.joints_values(foreign, self.n))))
            self.last_message = self._message(self.last_step)
            handed = f", state handed over at step {self.last_step}"
        if self.last_message is not None and self.pub is not None:
            self.pub.publish(self.last_message)         # the step in progress needs one
        return handed

    def listen_to_other_estimates(self, listen: bool) -> None:
        """Take the active observer's estimates while inactive only (for a handover)."""
        if listen and self.estimate_sub is None:
            self.estimate_sub = ri.subscribe(self.node, ri.JointState, ri.ESTIMATE,
                                             self._on_estimate, ri.LOOP_QOS)
        elif not listen and self.estimate_sub is not None:
            self.node.destroy_subscription(self.estimate_sub)
            self.estimate_sub = None

    # --- inputs
    def _on_input(self, topic: str, msg) -> None:
        assert self.sync is not None           # subscribed only once it is made
        self.sync.add(topic, ri.step_of_stamp(msg.header.stamp, self.period), msg)

    def _on_heel(self, msg) -> None:
        self.newest_heel = msg
        if self.mode == "lockstep":
            self._on_input(ri.HEEL, msg)

    def _on_estimate(self, msg) -> None:
        """Remember the other observers' estimates (for a state handover on activation)."""
        if msg.header.frame_id != self.node.get_name():
            step = ri.step_of_stamp(msg.header.stamp, self.period)
            self.foreign_estimates[step] = msg          # decoded at a handover only
            if len(self.foreign_estimates) > 20:        # keep the last ten or so steps
                for old in [s for s in self.foreign_estimates if s < step - 10]:
                    del self.foreign_estimates[old]

    def _on_command(self, msg) -> None:
        volts = ri.padded(msg.effort, self.n)
        step = ri.step_of_stamp(msg.header.stamp, self.period)
        if not all(map(math.isfinite, volts)):
            self.command_rejections.reject(f"{volts!r} V at step {step}")
            volts = self.newest_command             # the loop must not wait: the newest valid
        else:
            self.command_rejections.accept()
        self.newest_command = volts
        if self.mode != "lockstep":
            return                                  # realtime uses the newest; no history
        self.commands[step] = volts
        if step + 1 in self.waiting:
            self._update(step + 1, *self.waiting.pop(step + 1))

    def _on_measurement(self, step: int, msgs: dict) -> None:
        js = msgs[ri.JOINT_STATES]
        heel_msg = msgs.get(ri.HEEL, self.newest_heel) if self.known_bias else None
        heel = ri.heel_of(heel_msg) if heel_msg is not None else 0.0
        measured = (js.position, js.velocity, js.effort, heel)
        self.last_input_wall = time.monotonic()
        observers = self.node.observers
        finite = observers.finite(*measured)
        if not finite:
            self.rejections.reject(f"non-finite value at step {step}; coasting on the model")
            if not observers.initialised:
                return                              # nothing to coast from yet
        elif self.rejections.in_burst:
            self.rejections.accept()
        if (self.mode == "lockstep" and step > 0 and step - 1 not in self.commands
                and observers.initialised):
            self.waiting[step] = (*measured, finite)   # the command of t_{k-1} is on its way
            return
        self._update(step, *measured, finite)

    def _update(self, step: int, angles, speeds, torques, heel: float, finite: bool) -> None:
        observers = self.node.observers
        if self.mode == "lockstep":
            volts = self.commands.pop(step - 1, None) or [0.0] * self.n
            if self.commands:
                for old in [s for s in self.commands if s < step - 1]:
                    del self.commands[old]
        else:
            volts = self.newest_command
            # the newest measurement only: coast over the periods skipped (bounded)
            skipped = step - self.last_step - 1 if self.last_step >= 0 else 0
            for _ in range(min(max(skipped, 0), 1000)):
                observers.coast(volts)
        if finite:
            observers.step_finite(angles, speeds, torques, heel, volts)
        else:                                       # the observers coast over what is not
            observers.step(ri.padded(angles, self.n), ri.padded(speeds, self.n),
                           ri.padded(torques, self.n), heel, volts)
        self.updates += 1
        self.last_step = step
        self.last_message = self._message(step)
        if self.node.active and self.pub is not None:
            self.pub.publish(self.last_message)

    def _message(self, step: int):
        """Refill the one estimate message (built at start, reused) with those of `step`."""
        msg, e = self.estimate_msg, self.node.observers.estimates
        ri.set_stamp(msg.header.stamp, step, self.period)
        msg.position, msg.velocity, msg.effort = e.T.tolist()
        return msg

    def _republish(self, step: int) -> None:
        if (self.node.active and self.pub is not None and self.last_message is not None
                and step == self.last_step):
            self.pub.publish(self.last_message)

    def status(self, state: str, kind: str, design: str, now: float) -> tuple[int, str, dict]:
        """Return the node's /diagnostics (level, message, values)."""
        rate = (self.updates - self._diag_updates) / max(now - self._diag_wall, 1e-9)
        self._diag_updates, self._diag_wall = self.updates, now
        stale = self.last_input_wall is None or now - self.last_input_wall > 1.0
        configured = self.sync is not None
        level = ri.WARN if (stale and configured) or self.rejections.in_burst else ri.OK
        message = f"{state}{', inputs stale' if stale and configured else ''}"
        if not self.guard.clear:
            level, message = ri.ERROR, f"{message}; {self.guard.message()}"
        return level, message, {
            **self.guard.diagnostic_values(), "kind": kind, "state": state,
            "active": self.node.active, "updates": self.updates,
            "update_rate_hz": f"{rate:.1f}", "last_step": self.last_step,
            "rejected_measurements": self.rejections.total,
            "rejected_commands": self.command_rejections.total, "inputs_stale": stale,
            "design": design, "joints": ",".join(self.node.scenario.joint_names)}
