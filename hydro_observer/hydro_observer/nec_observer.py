"""
The NEC extended observer (paper eq. 38-43) and the trajectory observer (eq. 42).

Per axis ``M0 q_ddot = tau - n`` (eq. 24) with the lumped nonlinearity modelled as a
constant, ``n = H1 w1, w1_dot = W1 w1, W1 = 0, H1 = 1`` (eq. 32-34). The extended state
``z = [q, q_dot, n]`` obeys ``z_dot = A z + B tau`` (eq. 38), measured ``y = q`` (eq. 28)
or ``y = [q, q_dot]``. The input ``tau`` is the *measured* motor torque
``D_m (p_A - p_B)`` (the paper's observer data: speed, torque, valve flow), so n_hat
holds whatever the real drive does that M0 q_ddot does not, and a saturated or slow
torque loop cannot wind the estimate up.

Gains: "quadratic optimal" (eq. 41: a Kalman/LQE design from the sensor noise and a
random-walk intensity of n) or all poles at -observer_bandwidth.

Known bias (`known_bias`, the default; observer section of a scenario): what the nominal
model knows of n, its bias torque h(q, q_dot, phi) at the measured q, q_dot and heel
(`JointReading.known_torque`: gravity about the heeled vertical, fin damping, the crane's
Coriolis terms), is taken as a known input, ``M0 q_ddot = tau - h_k - n_r``, and the
observer estimates only the rest n_r (friction, mismatch, impacts, coupling); it reports
``n_hat = h_k + n_r_hat``, the same n of eq. 23-24 as without. The constant-disturbance
model (W1 = 0) then has to follow only what the model does not know, not the whole
gravity torque as it ramps with the cant, and it starts from the model's n, not 0.
`known_bias: false` is the paper's form (everything in n, n_hat from 0: Fig. 3).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydro_plant.compiled import bound

from .estimate import DiscreteObserver, Estimate
from .linear_design import lqe, observer_gain
from .observer_step import nec_observer_step
from .protocol import ObserverState, Reading, finite

DESIGNS = ("lqe", "bandwidth")
STATE_SCALE = np.array([1e-3, 1e-2, 1e4])     # rad, rad/s, N*m: conditions the Riccati equations


@dataclass(frozen=True)
class NECObserverConfig:
    """Design of the NEC observer; every number SI."""

    nominal_inertia: float                 # M0 [kg*m^2]
    control_period: float = 1e-3           # [s]
    design: str = "lqe"                    # lqe | bandwidth
    observer_bandwidth: float = 25.0       # [rad/s]: all poles at -omega_o (bandwidth design)
    measure_speed: bool = True             # y = [q, q_dot] instead of q alone
    angle_noise: float = 2e-5              # [rad] std per sample (LQE measurement weight)
    speed_noise: float = 5e-4              # [rad/s] std per sample
    torque_noise: float = 70.0             # [N*m] std per sample of the measured torque
    # [(N*m)^2/s] random-walk intensity of n (LQE): ~20 ms n_hat rise
    disturbance_intensity: float = 1e9
    known_bias: bool = True                # take the nominal model's h(q, q_dot, phi) as known

    def __post_init__(self) -> None:
        if self.design not in DESIGNS:
            raise ValueError(f"observer design must be one of {DESIGNS}, got {self.design!r}")
        for name in ("nominal_inertia", "control_period", "observer_bandwidth", "angle_noise",
                     "speed_noise",
                     "torque_noise", "disturbance_intensity"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0 and np.isfinite(value)):
                raise ValueError(f"observer parameter '{name}' must be a positive number, got "
                                 f"{value!r}")


def extended_model(nominal_inertia: float,
                   measure_speed: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (A, B, C) of eq. 38-39 for z = [q, q_dot, n] and input tau."""
    m0 = nominal_inertia
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0 / m0], [0.0, 0.0, 0.0]])
    B = np.array([[0.0], [1.0 / m0], [0.0]])
    C = (np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]) if measure_speed
         else np.array([[1.0, 0.0, 0.0]]))
    return A, B, C


class NECObserver:
    """
    Discrete NEC observer (an `Observer`).

    `update(reading, previous_volts)` returns the estimate for that step; it uses the reading's
    angle, speed and motor torque.
    """

    name = "nec"

    def __init__(self, config: NECObserverConfig) -> None:
        self.config = config
        self.A, self.B, self.C = extended_model(config.nominal_inertia, config.measure_speed)
        c, T = config, config.control_period
        if c.design == "bandwidth":
            self.L = observer_gain(self.A, self.C, [-c.observer_bandwidth] * 3)
            self.core = DiscreteObserver.from_poles(self.A, self.C, T, [-c.observer_bandwidth] * 3)
        else:
            q = np.diag([0.0, (c.torque_noise / c.nominal_inertia) ** 2 * T,
                         c.disturbance_intensity])
            std = np.array([c.angle_noise, c.speed_noise][: self.C.shape[0]])
            self.L = lqe(self.A, self.C, q, np.diag(std ** 2 * T), state_scale=STATE_SCALE)
            self.core = DiscreteObserver.from_kalman(self.A, self.C, T, q, std, STATE_SCALE)
        self.initialised = False
        self.b = np.ascontiguousarray(self.B[:, 0])
        # the last measured torque less the known bias, the last known bias torque h_k [N*m]
        self.held = np.zeros(2)
        self._row = np.empty(3)
        core = self.core                    # the step, typed once (compiled.bound)
        self._measure_speed = bool(self.config.measure_speed)
        self._step = bound(nec_observer_step, core.Phi, core.Gamma, core.M, core.C, self.b,
                           core.x, self.held, False, 0.0, 0.0, 0.0, 0.0, self._measure_speed)

    @property
    def poles(self) -> np.ndarray:
        """Return the poles of the implemented (discrete) error dynamics, continuous-time [1/s]."""
        return self.core.equivalent_poles

    def disturbance_rise_time(self) -> float:
        """
        Return the designed time for n_hat to reach 90 % of a step in n [s].

        It follows from the discrete error dynamics.
        """
        return self.core.rise_time_90(2)

    def reset(self, angle: float, speed: float, disturbance: float = 0.0) -> None:
        """
        Start from a measurement with n_hat = `disturbance` + nothing unknown.

        Without a known bias n_hat starts at 0: the observer must converge (paper Fig. 3).
        """
        self.core.set_state(np.array([angle, speed, disturbance - self.held[1]]))
        self.initialised = True

    def update(self, reading: Reading, previous_volts: float = 0.0) -> Estimate:
        """
        One control period with this step's reading (the valve input is not needed).

        A reading that is not finite is not used: the observer coasts on its model.
        """
        known = getattr(reading, "known_torque", 0.0) if self.config.known_bias else 0.0
        if not finite(reading) or not math.isfinite(known):
            return self.coast(previous_volts)
        return self.step(reading.angle, reading.speed, reading.motor_torque, known)

    def step(self, angle: float, speed: float, motor_torque: float,
             known_torque: float = 0.0) -> Estimate:
        """
        One control period with the measurements q [rad], omega [rad/s], tau [N*m] of this step.

        The torque over the last period (less the known bias h_k [N*m]) is taken as the mean of
        its two end samples.
        """
        self._step_into(float(angle), float(speed), float(motor_torque), float(known_torque),
                        self._row)
        return Estimate(*self._row.tolist())

    def update_into(self, angle: float, speed: float, motor_torque: float,
                    load_pressure: float, known_torque: float, previous_volts: float,
                    row: np.ndarray) -> None:
        """`update` on a finite reading's floats, (q_hat, omega_hat, n_hat) into `row` (3,)."""
        self._step_into(angle, speed, motor_torque,
                        known_torque if self.config.known_bias else 0.0, row)

    def _step_into(self, angle: float, speed: float, motor_torque: float, known_torque: float,
                   row: np.ndarray) -> None:
        core = self.core
        x = core.x.copy()
        self._step(core.Phi, core.Gamma, core.M, core.C, self.b, x, self.held,
                   bool(self.initialised), angle, speed, motor_torque, known_torque,
                   self._measure_speed)
        core.x = x
        self.initialised = True
        self._estimate_into(row)

    def _estimate_into(self, row: np.ndarray) -> None:
        """Write (q_hat, omega_hat, n_hat = n_r + h_k) into `row` (3,)."""
        x = self.core.x
        row[0], row[1], row[2] = x[0], x[1], x[2] + self.held[1]

    def coast(self, valve_volts: float = 0.0) -> Estimate:
        """
        One control period without a measurement (it was rejected).

        The model's prediction with the last measured torque held, no correction.
        """
        if self.initialised:
            self.core.predict(self.b * self.held[0])
        return self.estimate()

    def estimate(self) -> Estimate:
        self._estimate_into(self._row)
        return Estimate(*self._row.tolist())

    @property
    def latest(self) -> Estimate:
        return self.estimate()

    def get_state(self) -> ObserverState:
        """Return the estimator state [q, omega, n] and the last measured torque."""
        return ObserverState(kind=self.name, x=self.core.get_state(),
                             held=(float(self.held[0]), float(self.held[1])))

    def set_state(self, state: ObserverState) -> None:
        state.check(self.name)
        self.core.set_state(state.x)
        self.held = np.array([float(v) for v in state.held])
        self.initialised = True

    def handover(self, estimate: Estimate) -> None:
        """Take over from another observer: start from its (q_hat, omega_hat, n_hat)."""
        self.core.set_state(estimate.as_array() - np.array([0.0, 0.0, self.held[1]]))
        self.initialised = True


class TrajectoryObserver:
    """
    Estimates q_d, q_dot_d, q_ddot_d from r = q_d (eq. 35-37, 42): w2 = [q_d, q_dot_d, q_ddot_d].

    ``W2`` integrates (step + ramp + parabola, the paper's ``w`` taken as 1 in its units),
    ``H2 = [1 0 0]``; gains put all three poles at -bandwidth.
    """

    W2 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    H2 = np.array([[1.0, 0.0, 0.0]])

    def __init__(self, bandwidth: float = 40.0, control_period: float = 1e-3) -> None:
        if not bandwidth > 0:
            raise ValueError(f"trajectory observer bandwidth must be > 0 rad/s, got {bandwidth}")
        self.L = observer_gain(self.W2, self.H2, [-bandwidth] * 3)
        self.core = DiscreteObserver.from_poles(self.W2, self.H2, control_period, [-bandwidth] * 3)
        self.initialised = False

    def update(self, reference: float) -> np.ndarray:
        """
        One step with the reference sample r_k [rad].

        Returns [q_d, q_dot_d, q_ddot_d] estimates.
        """
        if not self.initialised:
            self.core.set_state(np.array([reference, 0.0, 0.0]))
            self.initialised = True
        else:
            self.core.predict(np.zeros(3))
            self.core.correct(np.array([reference]))
        return self.core.get_state()
