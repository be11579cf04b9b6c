"""
The suite's per-step record, rebuilt from messages (live over DDS, or from a bag).

Messages are filed by the control step their header stamp carries; `log` returns the
columns of the offline `hydro sim` log (`closed_loop.run`), for any number of joints, so
every summary, plot and evaluation works on a DDS run or a recording exactly as on an
offline one. Bags of the one-axis suite before the N-joint core read the same way (their
truth names the chambers chamber_a/_b instead of <joint>_chamber_a/_b, at the same places).
The `heel` topic is the measured heel ("heel_measured"), the truth's last entry the true
one ("heel"); a bag from before the heel sensor has no true heel (NaN), and its `heel`
topic, then the true heel, reads as "heel_measured". A recording without truth (a real keel)
gives the measured angle, speed and motor torque in their places.
"""
from __future__ import annotations

import numpy as np

from hydro_controller.closed_loop import empty_log, finish_log
from hydro_ros import ros_interface as ri
from hydro_plant.scenario import Scenario

LOGGED_TOPICS = (ri.TRUTH, ri.REFERENCE, ri.ESTIMATE, ri.VALVE_COMMAND, ri.HEEL, ri.JOINT_STATES)


def loop_steps(duration: float, period: float) -> int:
    """
    Return the steps of a run of `duration` [s] at `period` [s]: the loop's steps, not messages.

    The one step count of the suite (hydro launch, evaluate, plot): a 6 s run at 1 ms is 6000
    steps, each from state k to k + 1; its states 0 ... 6000 are 6001 samples, and a topic
    carries more messages still (the plant resends step 0 until the run starts).
    """
    return int(round(duration / period))


class StepLog:
    """Every loop message of a run, filed by step; `joints` is the system's joint count."""

    def __init__(self, control_period: float, joints: int) -> None:
        self.period = control_period
        self.joints = joints
        self.truth: dict[int, tuple] = {}
        self.reference: dict[int, list] = {}
        self.estimate: dict[int, tuple] = {}
        self.command: dict[int, list[float]] = {}
        self.heel: dict[int, float] = {}
        self.measured: dict[int, tuple] = {}
        # step -> observer the controller's command used
        self.command_sources: dict[int, str] = {}

    def add(self, topic: str, msg) -> int:
        """
        File one message by its stamp.

        `topic` is the relative name (joint_states, truth, ...).
        """
        k = ri.step_of_stamp(msg.header.stamp, self.period)
        n = self.joints
        if topic == ri.TRUTH:
            self.truth[k] = (list(msg.position), list(msg.velocity), list(msg.effort))
        elif topic == ri.REFERENCE:
            self.reference[k] = ri.joints_reference_values(msg, n)
        elif topic == ri.ESTIMATE:
            self.estimate[k] = ri.joints_values(msg, n)
        elif topic == ri.VALVE_COMMAND:
            self.command[k] = ri.joints_values(msg, n)[2]
            # a resend of a safe one adds nothing
            if msg.header.frame_id or k not in self.command_sources:
                self.command_sources[k] = msg.header.frame_id
        elif topic == ri.HEEL:
            self.heel[k] = ri.heel_of(msg)
        elif topic == ri.JOINT_STATES:
            self.measured[k] = ri.joints_values(msg, n)
        return k

    @property
    def last_truth_step(self) -> int:
        return max(self.truth) if self.truth else -1

    @property
    def last_step(self) -> int:
        """Return the last step with truth, else (a recording without it) with measurements."""
        return self.last_truth_step if self.truth else max(self.measured, default=-1)

    @property
    def steps(self) -> int:
        """Return the loop steps the record covers (loop_steps): its last state's step."""
        return max(self.last_step, 0)

    def log(self, steps: int, scenario: Scenario) -> dict[str, np.ndarray]:
        """Return the offline log's columns for steps 0..steps-1 (NaN where nothing arrived)."""
        n = self.joints
        log = empty_log(steps, n)
        log["time"] = np.arange(steps) * self.period
        disp = np.array([d.displacement for d in scenario.truth.drives])
        limit = np.array([d.input_voltage_limit for d in scenario.nominal.drives])
        for k, (position, velocity, effort) in self.truth.items():
            if 0 <= k < steps:
                log["angle"][k], log["speed"][k], log["disturbance_true"][k] = (
                    position[:n], velocity[:n], effort[:n])
                chambers = np.array(position[n: 3 * n]).reshape(n, 2)
                log["pressure_a"][k], log["pressure_b"][k] = chambers[:, 0], chambers[:, 1]
                log["motor_torque"][k] = disp * (chambers[:, 0] - chambers[:, 1])
                if len(position) > 3 * n:
                    log["heel"][k] = position[3 * n]
        for k, (position, velocity, effort) in self.measured.items():
            if 0 <= k < steps and k not in self.truth:     # no truth (a real keel): as measured
                log["angle"][k], log["speed"][k], log["motor_torque"][k] = (
                    position[:n], velocity[:n], effort[:n])
        for k, ref in self.reference.items():
            if 0 <= k < steps:
                ref = np.array(ref)
                log["angle_ref"][k], log["speed_ref"][k], log["accel_ref"][k] = (
                    ref[:, 0], ref[:, 1], ref[:, 2])
        for k, (q, w, d) in self.estimate.items():
            if 0 <= k < steps:
                log["angle_hat"][k], log["speed_hat"][k], log["disturbance_hat"][k] = q, w, d
        for k, volts in self.command.items():
            if 0 <= k < steps:
                log["valve_volts"][k] = volts
                log["saturated"][k] = np.abs(np.array(volts)) >= limit
        for k, heel in self.heel.items():
            if 0 <= k < steps:
                log["heel_measured"][k] = heel
        return finish_log(log, scenario)

    def measurements(self, scenario: Scenario) -> list[tuple[int, list]]:
        """
        Return (step, per-joint readings) of every measured step, in order (observer input).

        With the step's recorded (IMU) heel, so an observer with a known bias sees what it saw
        live.
        """
        return [(k, scenario.nominal.readings(*self.measured[k], self.heel.get(k)))
                for k in sorted(self.measured)]
