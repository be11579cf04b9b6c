"""
ROS 2 node of the control laws, `nec_controller`, and the supervisor of the observers.

Topics (one entry per joint, in the system's joint order; docs/nodes.md):
  in   joint_states   sensor_msgs/JointState  the plant's q, omega, motor torque of t_k
  in   reference      trajectory_msgs/JointTrajectory  q_d, q_dot_d, q_ddot_d of t_k
  in   estimate       sensor_msgs/JointState  q_hat, omega_hat, n_hat of t_k; only the selected
                      observer's (header.frame_id) are used
  in   heel           sensor_msgs/Imu         the IMU's heel (the laws of `laws.HEEL_LAWS`)
  out  valve_command  sensor_msgs/JointState  <joint>_valve: effort = valve voltage [V], stamped
                      t_k, header.frame_id the observer whose estimate it used ("" for none)
  out  /diagnostics   active_observer, failovers, safe_state, counts

The step is `controller_core.ControllerCore` (inputs checked, the law, or the valve at null);
when and to which observer to switch is `supervision.ObserverSupervisor`, carried out on the
graph by `observer_switch.ObserverSwitch`. Lockstep waits for every input of t_k; realtime runs
on each measurement with the newest of the rest. The valve goes to null (safe state) with no
observer, while a foreign publisher is on an input (ros_interface.GraphGuard), and in realtime
when no measurement came for `measurement_timeout` s. Swap: set `active_observer` (with
`swap_at` >= 0 at that sim time [s]) or plan `swap_schedule` ("t:node;t:node").
"""
from __future__ import annotations

import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import JointTrajectory

from hydro_ros import ros_interface as ri
from hydro_plant.scenario import parameter_schema, resolve
from hydro_ros.suite_node import SuiteNode, choice, main_of, run_as_script

from .controller_core import TUNABLE, ControllerCore
from .controller_inputs import ControllerInputs
from .laws import CONTROLLERS, HEEL_LAWS, check_law
from .observer_switch import ObserverSwitch
from .supervision import ObserverSupervisor


class ControllerNode(SuiteNode, Node):
    def __init__(self, **node_options) -> None:
        super().__init__("nec_controller", **node_options)
        scenario_ref = ri.declare(self, "scenario", "nominal",
                                  "shipped scenario name or YAML path", read_only=True)
        law = choice("law", ri.declare(self, "law", "nec", " | ".join(CONTROLLERS),
                                       read_only=True), CONTROLLERS)
        self.mode = self.declare_mode()
        # with the bandwidths `hydro design` chose for this law (the scenario's tuning:)
        self.scenario = resolve(scenario_ref).for_law(law)
        try:
            check_law(law, self.scenario)
        except ValueError as exc:
            raise ValueError(f"parameter 'law': {exc}") from None
        c = self.scenario.controller
        tuning = {k: ri.declare_from_schema(self, k, c[k], *parameter_schema("controller", k))
                  for k in TUNABLE}
        active = ri.declare(self, "active_observer", "nec_observer",
                            "node whose estimates are used; set it to swap observers")
        ri.declare(self, "swap_at", -1.0,
                   "sim time [s] of a swap set through active_observer; <0: next step", -1.0, 1e6)
        schedule = ri.declare(self, "swap_schedule", "", "planned swaps 't:node;t:node' [s]",
                              read_only=True)
        timeout_periods = ri.declare(self, "estimate_timeout_periods", 50, "failover when the "
                                     "estimate is this many control periods late", 1, 100000)
        self.measurement_timeout = ri.declare(
            self, "measurement_timeout", 0.1, "realtime: safe state (valve to null) when no "
            "measurement arrived for this wall time [s]", 1e-3, 60.0)
        self.core = ControllerCore(law, self.scenario, tuning)
        self.period = self.scenario.control_period
        self.supervisor = ObserverSupervisor(active, self.period, self.mode, timeout_periods,
                                             time.monotonic(), ri.ESTIMATE, schedule)
        self.switch = ObserverSwitch(self, self.supervisor)
        topics = [(ri.JOINT_STATES, JointState), (ri.REFERENCE, JointTrajectory)]
        topics += [(ri.ESTIMATE, JointState)] if self.core.needs_observer else []
        topics += [(ri.HEEL, Imu)] if law in HEEL_LAWS else []
        self.inputs = ControllerInputs(self, topics, self.mode, self.scenario, self.core,
                                       self.supervisor, self.switch)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.start_diagnostics("hydro_controller: nec_controller")
        self.get_logger().info(f"law {law} in {self.mode} mode, scenario "
                               f"'{self.scenario.name}', observer '{active}'")

    def _on_set_parameters(self, changes) -> SetParametersResult:
        tuning = {p.name: p.value for p in changes if p.name in TUNABLE}
        values = {p.name: p.value for p in changes}
        if "measurement_timeout" in values:
            self.measurement_timeout = values["measurement_timeout"]
        if "active_observer" in values:
            target = values["active_observer"]
            swap_at = values.get("swap_at", self.get_parameter("swap_at").value)
            try:
                step = self.supervisor.plan(target, swap_at, self.inputs.observers_on_graph(),
                                            self.inputs.last_step)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            if step is not None:
                self.get_logger().info(f"swap to '{target}' planned at step {step} "
                                       f"(t = {step * self.period:.3f} s)")
        if tuning:
            try:
                self.core.redesign(**tuning)
            except (ValueError, TypeError, ArithmeticError) as exc:
                return SetParametersResult(successful=False,
                                           reason=f"controller redesign failed: {exc}")
            self.get_logger().info(f"controller redesigned: {self.core.tuning}")
        return SetParametersResult(successful=True)

    def diagnostic_status(self) -> tuple[int, str, dict]:
        """Supervise (1 Hz: know every observer, leave the safe state for one), then report."""
        observers = self.inputs.observers_on_graph() if self.core.needs_observer else set()
        self.switch.know(observers)
        recovery = self.supervisor.recover(observers, self.inputs.last_step + 1,
                                           time.monotonic())
        if recovery is not None:
            self.inputs.execute(recovery)
        return self.inputs.status(self.core.law_name)


main = main_of(ControllerNode)

if __name__ == "__main__":
    run_as_script(main)
