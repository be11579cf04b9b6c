"""The suite's per-step record, rebuilt from messages (live over DDS, or from a bag).

Messages are filed by the control step their header stamp carries; `log` returns the
columns of the offline `hydro sim` log, so every summary, plot and evaluation works on
a DDS run or a recording exactly as on an offline one.
"""
from __future__ import annotations

import numpy as np

from hydro_controller.closed_loop import LOG_FIELDS, log_row
from hydro_plant import ros_interface as ri
from hydro_plant.scenario import Scenario

LOGGED_TOPICS = (ri.TRUTH, ri.REFERENCE, ri.ESTIMATE, ri.VALVE_COMMAND, ri.HEEL, ri.JOINT_STATES, ri.PRESSURE_A,
                 ri.PRESSURE_B)


class StepLog:
    def __init__(self, control_period: float) -> None:
        self.period = control_period
        self.truth: dict[int, tuple] = {}
        self.reference: dict[int, tuple] = {}
        self.estimate: dict[int, tuple] = {}
        self.command: dict[int, float] = {}
        self.heel: dict[int, float] = {}
        self.measured: dict[int, dict] = {}
        self.command_sources: dict[int, str] = {}           # step -> observer the controller's command used

    def step(self, msg) -> int:
        return ri.step_of_stamp(msg.header.stamp, self.period)

    def add(self, topic: str, msg) -> int:
        """File one message by its stamp; `topic` is the relative name (joint_states, truth, ...)."""
        k = self.step(msg)
        if topic == ri.TRUTH:
            self.truth[k] = (msg.position[0], msg.velocity[0], msg.effort[0], msg.position[1], msg.position[2])
        elif topic == ri.REFERENCE:
            self.reference[k] = ri.reference_values(msg)
        elif topic == ri.ESTIMATE:
            self.estimate[k] = (msg.position[0], msg.velocity[0], msg.effort[0])
        elif topic == ri.VALVE_COMMAND:
            self.command[k] = ri.command_volts(msg)
            if msg.header.frame_id or k not in self.command_sources:     # a resend of a safe one adds nothing
                self.command_sources[k] = msg.header.frame_id
        elif topic == ri.HEEL:
            self.heel[k] = ri.heel_of(msg)
        elif topic in (ri.JOINT_STATES, ri.PRESSURE_A, ri.PRESSURE_B):
            self.measured.setdefault(k, {})[topic] = msg
        return k

    @property
    def last_truth_step(self) -> int:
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
            rows[k] = log_row(
                time=k * self.period, angle=q, speed=w, pressure_a=pa, pressure_b=pb, angle_ref=r[0],
                speed_ref=r[1], accel_ref=r[2], angle_hat=e[0], speed_hat=e[1], disturbance_hat=e[2],
                disturbance_true=n, torque_demand=nan, motor_torque=disp * (pa - pb), valve_volts=u,
                saturated=float(abs(u) >= limit), heel=self.heel.get(k, nan))
        return {name: rows[:, i] for i, name in enumerate(LOG_FIELDS)}

    def measurements(self) -> list[ri.MeasuredState]:
        """The measured states of every step that has all three measurement messages, in order."""
        out = []
        for k in sorted(self.measured):
            m = self.measured[k]
            if all(t in m for t in (ri.JOINT_STATES, ri.PRESSURE_A, ri.PRESSURE_B)):
                out.append(ri.measured_state(m[ri.JOINT_STATES], m[ri.PRESSURE_A], m[ri.PRESSURE_B], self.period))
        return out
