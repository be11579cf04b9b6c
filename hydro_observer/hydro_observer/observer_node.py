"""
ROS 2 lifecycle nodes of the observers: `bilinear_observer` and `nec_observer`.

Both take the plant's measurements (joint_states: q, omega and the motor torque per
joint, so p_L = torque / D_m; for NEC with `known_bias`, the scenario's default, also the
heel, for the nominal model's h(q, q_dot, heel)) and the valve commands, and publish
(q_hat, omega_hat,
n_hat) of every joint on the one shared topic `estimate` (sensor_msgs/JointState with
the joints' names: position q_hat [rad], velocity omega_hat [rad/s], effort n_hat
[N*m]). Each joint has its own observer (decentralised, eq. 22-24: the keel's is the one
joint; a crane joint's has M0_j, the mean diagonal inertia along the move); they answer
one measurement message with one estimate message per step. Lifecycle: *inactive*
(configured) the observer runs in shadow, estimating from every measurement without
publishing, so it has converged when it is activated;
*active* it publishes. ``autostart`` takes it to active, inactive (standby) or leaves
it unconfigured at start.

Each estimate names its observer in header.frame_id. On activation the node republishes
its latest estimate (so the step in progress is not left without one) and, with
``handover:=true``, starts from the previously active observer's estimate.

Lockstep: the estimate for t_k is computed once the measurements of t_k and the
command of t_{k-1} are in. Realtime: on each measurement, with the newest command; its
subscriptions keep only the newest sample, and over steps it never saw the observer
coasts on its model, so its discrete model still advances one period per step.
A measurement that is NaN or inf is rejected (counted, logged once per burst): for that
step the observer coasts on its model and still publishes, so the loop goes on; a
command that is not finite is rejected and the newest valid one used.
Observer gains can be changed while running (design, observer_bandwidth,
disturbance_intensity); the estimate carries over.
"""
from __future__ import annotations

import math
import sys
import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import Node as LifecycleNode
from rclpy.lifecycle import State, TransitionCallbackReturn
from sensor_msgs.msg import Imu, JointState

from hydro_plant import ros_interface as ri
from hydro_plant.scenario import resolve

from .estimate import Estimate
from .factory import make_observers, observe, takes_known_bias
from .protocol import Observer

TUNABLE = ("design", "observer_bandwidth", "disturbance_intensity")


class ObserverNode(LifecycleNode):
    kind = "nec"

    def __init__(self, **node_options) -> None:
        super().__init__(f"{self.kind}_observer", **node_options)
        scenario_ref = ri.declare(self, "scenario", "nominal",
                                  "shipped scenario name or YAML path", read_only=True)
        self.mode = ri.declare(self, "mode", "lockstep", "lockstep | realtime", read_only=True)
        self.autostart = ri.declare(self, "autostart", "active",
                                    "active | inactive | unconfigured", read_only=True)
        for name, value, choices in (("mode", self.mode, ("lockstep", "realtime")),
                                     ("autostart", self.autostart,
                                      ("active", "inactive", "unconfigured"))):
            if value not in choices:
                raise ValueError(f"parameter '{name}' must be one of {', '.join(choices)}, got "
                                 f"{value!r}")
        # the observer's settings `hydro design` chose for the law the controller runs (the
        # scenario's tuning:, as hydro sim applies it); "" or a law without an entry: its own
        tuning_law = ri.declare(self, "tuning_law", "",
                                "law whose entry of the scenario's tuning: to apply ('' none)",
                                read_only=True)
        self.scenario = resolve(scenario_ref).for_law(tuning_law)      # "": no entry, itself
        self.names = self.scenario.joint_names
        # NEC with a known bias reads the heel (the IMU's), for the nominal h(q, q_dot, heel)
        self.known_bias = takes_known_bias(self.kind, self.scenario)
        self.newest_heel: Imu | None = None
        o = self.scenario.observer
        ri.declare(self, "design", o["design"],
                   "observer gains: lqe (Kalman) | bandwidth (all poles at -omega_o)")
        ri.declare(self, "observer_bandwidth", float(o["observer_bandwidth"]),
                   "bandwidth design: pole location [rad/s]", 0.1, 1000.0)
        ri.declare(self, "disturbance_intensity", float(o["disturbance_intensity"]),
                   "lqe design: random-walk intensity of n [(N*m)^2/s]", 1.0, 1e16)
        ri.declare(self, "handover", False,
                   "on activation, start from the previously active observer's estimate")
        self.observers = self._build(self._tuning())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.period = self.scenario.control_period
        self.active = False
        self.pub = None
        self.subs: list = []
        self.sync = None
        self.commands: dict[int, list[float]] = {}
        self.waiting: dict[int, tuple[int, list]] = {}
        self.newest_command = [0.0] * len(self.names)
        self.updates = 0
        self.rejections = ri.BurstLog(self.get_logger(), "rejected measurements")
        self.command_rejections = ri.BurstLog(self.get_logger(), "rejected valve commands")
        self.last_step = -1
        self.last_message: JointState | None = None
        nothing = [float("nan")] * len(self.names)
        self.estimate_msg = ri.joints_message(ri.stamp_of_step(0, self.period), self.names,
                                              nothing, nothing, nothing, source=self.get_name())
        self.estimate_sub = None
        self.foreign_estimates: dict[int, tuple] = {}
        self.last_input_wall: float | None = None
        self._diag_updates, self._diag_wall = 0, time.monotonic()
        self.pub_diag = self.create_publisher(ri.DiagnosticArray, ri.DIAGNOSTICS, 10)
        # the stray-publisher guard on the inputs: reported (the controller and plant act on it)
        self.input_guard = ri.GraphGuard.of_suite(
            self, [ri.JOINT_STATES, ri.VALVE_COMMAND] + ([ri.HEEL] if self.known_bias else []))
        self.create_timer(1.0, self._publish_diagnostics)
        if self.autostart != "unconfigured":
            self.trigger_configure()
            if self.autostart == "active":
                self.trigger_activate()

    # --- design
    def _tuning(self) -> dict:
        return {name: self.get_parameter(name).value for name in TUNABLE}

    def _build(self, tuning: dict) -> list[Observer]:
        if tuning["design"] not in ("lqe", "bandwidth"):
            raise ValueError("parameter 'design' must be lqe or bandwidth, got "
                             f"{tuning['design']!r}")
        return make_observers(self.kind, self.scenario, **tuning)

    def _on_set_parameters(self, changes) -> SetParametersResult:
        tuning = self._tuning()
        for p in changes:
            if p.name in TUNABLE:
                tuning[p.name] = p.value
        if not any(p.name in TUNABLE for p in changes):
            return SetParametersResult(successful=True)
        try:
            new = self._build(tuning)
        except (ValueError, TypeError, ArithmeticError, KeyError) as exc:
            return SetParametersResult(successful=False, reason=f"observer redesign failed: {exc}")
        for old, fresh in zip(self.observers, new):
            if old.initialised:
                fresh.set_state(old.get_state())
        self.observers = new
        self.get_logger().info(f"observer redesigned: {tuning}; poles "
                               f"{[o.poles.round(1).tolist() for o in self.observers]} 1/s")
        return SetParametersResult(successful=True)

    # --- lifecycle
    def on_configure(self, state: State) -> TransitionCallbackReturn:
        self.pub = self.create_lifecycle_publisher(JointState, ri.ESTIMATE,
                                                   ri.LOOP_PUBLISHER_QOS)
        # lockstep waits for the heel of t_k too; realtime takes the newest
        synced = [ri.JOINT_STATES] + ([ri.HEEL] if self.known_bias and self.mode == "lockstep"
                                      else [])
        self.sync = ri.StampSync(synced, self._on_measurement, self._republish)
        qos = ri.subscription_qos(self.mode)
        self.subs = [
            ri.subscribe(self, JointState, ri.JOINT_STATES,
                         lambda m: self._on_input(ri.JOINT_STATES, m), qos),
            ri.subscribe(self, JointState, ri.VALVE_COMMAND, self._on_command, qos),
        ]
        if self.known_bias:
            self.subs.append(ri.subscribe(self, Imu, ri.HEEL, self._on_heel, qos))
        self._listen_to_other_estimates(True)
        self.get_logger().info(f"{self.kind} observer configured "
                               f"({self.get_parameter('design').value}); "
                               "shadowing until activated")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        result = super().on_activate(state)
        self.active = True
        self._listen_to_other_estimates(False)
        handed = ""
        foreign = self.foreign_estimates.get(self.last_step)
        if (self.get_parameter("handover").value and foreign is not None
                and self.last_message is not None):
            estimates = [Estimate(*values) for values in zip(*foreign)]
            for observer, est in zip(self.observers, estimates):
                observer.handover(est)
            self.last_message = self._estimate_message(self.last_step, estimates)
            handed = f", state handed over at step {self.last_step}"
        self.get_logger().info(f"{self.kind} observer active: publishing '{ri.ESTIMATE}'{handed}")
        if self.last_message is not None and self.pub is not None:
            # the step in progress must not go without an estimate
            self.pub.publish(self.last_message)
        return result

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        self.active = False
        self._listen_to_other_estimates(True)
        self.get_logger().info(f"{self.kind} observer inactive: shadowing")
        return super().on_deactivate(state)

    def _listen_to_other_estimates(self, listen: bool) -> None:
        """
        Take the active observer's estimates while inactive only (for a handover on activation).

        Active, the node would only receive its own: one message per step for nothing.
        """
        if listen and self.estimate_sub is None:
            self.estimate_sub = ri.subscribe(self, JointState, ri.ESTIMATE, self._on_estimate,
                                             ri.LOOP_QOS)
        elif not listen and self.estimate_sub is not None:
            self.destroy_subscription(self.estimate_sub)
            self.estimate_sub = None

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        for sub in self.subs:
            self.destroy_subscription(sub)
        self.subs = []
        self._listen_to_other_estimates(False)
        if self.pub is not None:
            self.destroy_lifecycle_publisher(self.pub)
            self.pub = None
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        return self.on_cleanup(state)

    # --- inputs
    def _on_input(self, topic: str, msg) -> None:
        self.sync.add(topic, ri.step_of_stamp(msg.header.stamp, self.period), msg)

    def _on_heel(self, msg: Imu) -> None:
        self.newest_heel = msg
        if self.mode == "lockstep":
            self._on_input(ri.HEEL, msg)

    def _on_estimate(self, msg: JointState) -> None:
        """Remember the other observers' estimates (for a state handover on activation)."""
        if msg.header.frame_id != self.get_name():
            step = ri.step_of_stamp(msg.header.stamp, self.period)
            self.foreign_estimates[step] = ri.joints_values(msg, len(self.names))
            for old in [s for s in self.foreign_estimates if s < step - 10]:
                del self.foreign_estimates[old]

    def _on_command(self, msg: JointState) -> None:
        _, _, volts = ri.joints_values(msg, len(self.names))
        step = ri.step_of_stamp(msg.header.stamp, self.period)
        if not all(map(math.isfinite, volts)):
            self.command_rejections.reject(f"{volts!r} V at step {step}")
            # the loop must not wait for it: use the newest valid
            volts = self.newest_command
        else:
            self.command_rejections.accept()
        self.newest_command = volts
        if self.mode != "lockstep":
            # realtime uses the newest; keep no history (it would grow)
            return
        self.commands[step] = volts
        if step + 1 in self.waiting:
            self._update(self.waiting.pop(step + 1))

    def _on_measurement(self, step: int, msgs: dict) -> None:
        heel = None
        if self.known_bias:
            heel_msg = msgs.get(ri.HEEL, self.newest_heel)
            heel = ri.heel_of(heel_msg) if heel_msg is not None else 0.0
        readings = self.scenario.nominal.readings(
            *ri.joints_values(msgs[ri.JOINT_STATES], len(self.names)), heel)
        self.last_input_wall = time.monotonic()
        initialised = all(o.initialised for o in self.observers)
        if not all(r.finite for r in readings):
            self.rejections.reject(f"non-finite value at step {step}; coasting on the model")
            if not initialised:
                return                              # nothing to coast from yet
        else:
            self.rejections.accept()
        if self.mode == "lockstep" and step > 0 and step - 1 not in self.commands and initialised:
            self.waiting[step] = (step, readings)   # the command of t_{k-1} is still on its way
            return
        self._update((step, readings))

    def _estimate_message(self, step: int, estimates) -> JointState:
        """Refill the one estimate message (built at start, reused) with those of `step`."""
        msg = self.estimate_msg
        ri.set_stamp(msg.header.stamp, step, self.period)
        msg.position = [e.angle for e in estimates]
        msg.velocity = [e.speed for e in estimates]
        msg.effort = [e.disturbance for e in estimates]
        return msg

    def _update(self, item: tuple[int, list]) -> None:
        step, readings = item
        if self.mode == "lockstep":
            volts = self.commands.pop(step - 1, [0.0] * len(self.names))
            for old in [s for s in self.commands if s < step - 1]:
                del self.commands[old]
        else:
            volts = self.newest_command
            # realtime takes the newest measurement only: coast over the periods it skipped, so
            # the discrete model still advances one period per step
            skipped = step - self.last_step - 1 if self.last_step >= 0 else 0
            # bounded: a long gap costs no more
            for _ in range(min(max(skipped, 0), 1000)):
                for observer, v in zip(self.observers, volts):
                    observer.coast(v)
        estimates = [observe(o, r, v) for o, r, v in zip(self.observers, readings, volts)]
        self.updates += 1
        self.last_step = step
        self.last_message = self._estimate_message(step, estimates)
        if self.active and self.pub is not None:
            self.pub.publish(self.last_message)

    def _republish(self, step: int) -> None:
        if (self.active and self.pub is not None and self.last_message is not None
                and step == self.last_step):
            self.pub.publish(self.last_message)

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        rate = (self.updates - self._diag_updates) / max(now - self._diag_wall, 1e-9)
        self._diag_updates, self._diag_wall = self.updates, now
        stale = self.last_input_wall is None or now - self.last_input_wall > 1.0
        state = ("active" if self.active
                 else ("inactive" if self.sync is not None else "unconfigured"))
        guard = self.input_guard
        level = ri.WARN if (stale and self.sync) or self.rejections.in_burst else ri.OK
        message = f"{state}{', inputs stale' if stale and self.sync else ''}"
        if not guard.clear:
            level, message = ri.ERROR, f"{message}; {guard.message()}"
        self.pub_diag.publish(ri.diagnostics(
            self, f"hydro_observer: {self.get_name()}", level, message, {
                **guard.diagnostic_values(),
                "kind": self.kind, "state": state, "active": self.active, "updates": self.updates,
                "update_rate_hz": f"{rate:.1f}", "last_step": self.last_step,
                "rejected_measurements": self.rejections.total,
                "rejected_commands": self.command_rejections.total,
                "inputs_stale": stale, "design": self.get_parameter("design").value,
                "joints": ",".join(self.names)}))


class NECObserverNode(ObserverNode):
    kind = "nec"


class BilinearObserverNode(ObserverNode):
    kind = "bilinear"


def main_nec(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run hydro_observer nec_observer``."""
    from hydro_plant.node_runner import run_node

    return run_node(NECObserverNode, args)


def main_bilinear(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run hydro_observer bilinear_observer``."""
    from hydro_plant.node_runner import run_node

    return run_node(BilinearObserverNode, args)


if __name__ == "__main__":
    sys.exit(main_nec())
