"""
ROS 2 lifecycle nodes of the observers: `bilinear_observer` and `nec_observer`.

  in   joint_states   sensor_msgs/JointState  q, omega, motor torque per joint (p_L = torque / D_m)
  in   valve_command  sensor_msgs/JointState  the valve volts applied over the last period
  in   heel           sensor_msgs/Imu         NEC with `known_bias` (the default): the IMU's heel,
                      for the nominal h(q, q_dot, heel)
  out  estimate       sensor_msgs/JointState  position q_hat [rad], velocity omega_hat [rad/s],
                      effort n_hat [N*m] per joint; header.frame_id the observer's node name
  out  /diagnostics

The step is `joint_observers.JointObservers` (one observer per joint, eq. 22-24). Lifecycle:
*inactive* (configured) the node shadows, estimating every step without publishing, so it has
converged when activated; *active* it publishes, and on activation republishes its latest
estimate (the step in progress must not go without one) and, with `handover:=true`, starts
from the previously active observer's estimate. `autostart`: active | inactive |
unconfigured. Lockstep: the estimate of t_k once the measurement of t_k and the command of
t_{k-1} are in; realtime: on each measurement with the newest command, coasting over the
periods it skipped. A measurement that is not finite is rejected (the observers coast, the
estimate still goes out); a command that is not finite is replaced by the newest valid one.
Gains can change while running (design, observer_bandwidth, disturbance_intensity).
"""
from __future__ import annotations

import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import Node as LifecycleNode
from rclpy.lifecycle import State, TransitionCallbackReturn

from hydro_ros import ros_interface as ri
from hydro_plant.scenario import parameter_schema, resolve
from hydro_ros.suite_node import SuiteNode, choice, main_of, run_as_script

from .joint_observers import JointObservers
from .nec_observer import DESIGNS
from .observer_inputs import ObserverInputs

TUNABLE = ("design", "observer_bandwidth", "disturbance_intensity")


class ObserverNode(SuiteNode, LifecycleNode):
    kind = "nec"

    def __init__(self, **node_options) -> None:
        super().__init__(f"{self.kind}_observer", **node_options)
        scenario_ref = ri.declare(self, "scenario", "nominal",
                                  "shipped scenario name or YAML path", read_only=True)
        self.mode = self.declare_mode()
        self.autostart = choice("autostart", ri.declare(
            self, "autostart", "active", "active | inactive | unconfigured", read_only=True),
            ("active", "inactive", "unconfigured"))
        # the observer's settings `hydro design` chose for the controller's law ("": its own)
        tuning_law = ri.declare(self, "tuning_law", "", "law whose entry of the scenario's "
                                "tuning: to apply ('' none)", read_only=True)
        self.scenario = resolve(scenario_ref).for_law(tuning_law)
        o = self.scenario.observer
        tuning = {k: ri.declare_from_schema(self, k, o[k], *parameter_schema("observer", k))
                  for k in TUNABLE}
        ri.declare(self, "handover", False,
                   "on activation, start from the previously active observer's estimate")
        self.observers = self._build(tuning)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.active = False
        self.inputs = ObserverInputs(self, self.scenario, self.mode,
                                     self.observers.known_bias)
        self.start_diagnostics(f"hydro_observer: {self.get_name()}")
        if self.autostart != "unconfigured":
            self.trigger_configure()
            if self.autostart == "active":
                self.trigger_activate()

    def _build(self, tuning: dict) -> JointObservers:
        choice("design", tuning["design"], DESIGNS)
        return JointObservers(self.kind, self.scenario, **tuning)

    def _on_set_parameters(self, changes) -> SetParametersResult:
        tuning = {p.name: p.value for p in changes if p.name in TUNABLE}
        if not tuning:
            return SetParametersResult(successful=True)
        try:
            choice("design", {**self.observers.tuning, **tuning}["design"], DESIGNS)
            self.observers = self.observers.redesigned(**tuning)
        except (ValueError, TypeError, ArithmeticError, KeyError) as exc:
            return SetParametersResult(successful=False, reason=f"observer redesign failed: {exc}")
        self.get_logger().info(f"observer redesigned: {self.observers.tuning}; poles "
                               f"{self.observers.poles} 1/s")
        return SetParametersResult(successful=True)

    # --- lifecycle
    def on_configure(self, state: State) -> TransitionCallbackReturn:
        self.inputs.open(self.create_lifecycle_publisher(ri.JointState, ri.ESTIMATE,
                                                         ri.LOOP_PUBLISHER_QOS))
        self.get_logger().info(f"{self.kind} observer configured "
                               f"({self.get_parameter('design').value}); shadowing until "
                               "activated")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        result = super().on_activate(state)
        self.active = True
        handed = self.inputs.activated(self.get_parameter("handover").value)
        self.get_logger().info(f"{self.kind} observer active: publishing '{ri.ESTIMATE}'{handed}")
        return result

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        self.active = False
        self.inputs.listen_to_other_estimates(True)
        self.get_logger().info(f"{self.kind} observer inactive: shadowing")
        return super().on_deactivate(state)

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        publisher = self.inputs.close()
        if publisher is not None:
            self.destroy_lifecycle_publisher(publisher)
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        return self.on_cleanup(state)

    def diagnostic_status(self) -> tuple[int, str, dict]:
        state = "active" if self.active else ("inactive" if self.inputs.open_ else "unconfigured")
        return self.inputs.status(state, self.kind, self.get_parameter("design").value,
                                  time.monotonic())


class NECObserverNode(ObserverNode):
    kind = "nec"


class BilinearObserverNode(ObserverNode):
    kind = "bilinear"


main_nec = main_of(NECObserverNode)
main_bilinear = main_of(BilinearObserverNode)

if __name__ == "__main__":
    run_as_script(main_nec)
