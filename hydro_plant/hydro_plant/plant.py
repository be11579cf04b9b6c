"""
The simulated plant: N hydrostatic joints stepped at a fixed control period, and measured.

State ``x = [q, omega, p_A, p_B, s, s_dot]`` per joint (joint angle rad, rad/s, Pa gauge,
Pa gauge, spool travel -1..1, 1/s), joints in the system's order; input one valve voltage
per joint [V], held over the period. Each joint's drive sees its hydraulic angle
``q - zero_angle``; the mechanics (`mechanics`) couple the joints. Integration: classical
RK4 compiled with numba, sub-stepped so that ``|lambda_max| h <= 0.35``.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from numba import njit
from scipy.optimize import fsolve

from . import dynamics as dyn
from .mechanics import KEEL, joint_accelerations
from .sea import pack
from .compiled import bound
from .sensors import HEEL_NOISE_STD, HeelSensor, Measurement, SensorModel, sensed
from .system import DriveSystem

DEFAULT_CONTROL_PERIOD = 1e-3  # s
SENSOR_SEED_STRIDE = 7919      # joint j's sensors are seeded with seed + 7919 j
HEEL_SEED_OFFSET = 1000 * SENSOR_SEED_STRIDE   # the heel sensor: seed + this (no joint's seed)


@njit(cache=True)
def system_rhs(x: np.ndarray, u: np.ndarray, t: float, kind: int, mech: np.ndarray, cs,
               zeros: np.ndarray, heel: np.ndarray, impacts: np.ndarray, sea: np.ndarray,
               dx: np.ndarray) -> None:
    """dx/dt of the whole plant: each joint's drive (`dynamics.drive_rhs`), then the mechanics."""
    n = zeros.shape[0]
    theta = np.empty(n)
    omega = np.empty(n)
    torque = np.empty(n)
    friction = np.empty(n)
    stop = np.empty(n)
    acc = np.empty(n)
    xj = np.empty(6)
    dxj = np.empty(6)
    for j in range(n):
        for i in range(6):
            xj[i] = x[6 * j + i]
        theta[j] = xj[0]
        omega[j] = xj[1]
        xj[0] -= zeros[j]
        torque[j], friction[j], stop[j] = dyn.drive_rhs(xj, u[j], cs[j], dxj)
        for i in range(6):
            dx[6 * j + i] = dxj[i]
    joint_accelerations(kind, mech, theta, omega, t, torque, friction, stop, cs, heel, impacts,
                        sea, acc)
    for j in range(n):
        dx[6 * j + 1] = acc[j]


@njit(cache=True)
def advance(x: np.ndarray, u: np.ndarray, t0: float, dt: float, substeps: int, kind: int,
            mech: np.ndarray, cs,
            zeros: np.ndarray, heel: np.ndarray, impacts: np.ndarray,
            sea: np.ndarray) -> np.ndarray:
    """Integrate the plant over one control period with `substeps` classical RK4 steps."""
    h = dt / substeps
    size = x.shape[0]
    y = x.copy()
    k1 = np.empty(size)
    k2 = np.empty(size)
    k3 = np.empty(size)
    k4 = np.empty(size)
    tmp = np.empty(size)
    for i in range(substeps):
        t = t0 + i * h
        system_rhs(y, u, t, kind, mech, cs, zeros, heel, impacts, sea, k1)
        for j in range(size):
            tmp[j] = y[j] + 0.5 * h * k1[j]
        system_rhs(tmp, u, t + 0.5 * h, kind, mech, cs, zeros, heel, impacts, sea, k2)
        for j in range(size):
            tmp[j] = y[j] + 0.5 * h * k2[j]
        system_rhs(tmp, u, t + 0.5 * h, kind, mech, cs, zeros, heel, impacts, sea, k3)
        for j in range(size):
            tmp[j] = y[j] + h * k3[j]
        system_rhs(tmp, u, t + h, kind, mech, cs, zeros, heel, impacts, sea, k4)
        for j in range(size):
            y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        for j in range(size // 6):
            dyn.limit_spool(y[6 * j: 6 * j + 6])
    return y


@njit(cache=True)
def measure_joints(x: np.ndarray, zeros: np.ndarray, cs, noise_std: np.ndarray,
                   resolution: np.ndarray, draws: np.ndarray, out: np.ndarray) -> None:
    """
    Every joint's sensors at state x into `out` (N, 8), columns `sensors.SENSED`.

    q [rad], omega [rad/s], p_A, p_B [Pa gauge], Q_A into port A, Q_B out of port B [m^3/s],
    spool [1], each `sensors.sensed` with the joint's noise std, resolution and standard-normal
    draws (N, 7); then the motor torque D_m (p_A - p_B) of the measured pressures [N*m].
    """
    true = np.empty(7)
    xj = np.empty(6)
    for j in range(zeros.shape[0]):
        for i in range(6):
            xj[i] = x[6 * j + i]
        xj[dyn.Q] -= zeros[j]
        q_pa, q_at, q_pb, q_bt = dyn.flows(xj, cs[j])[:4]
        true[0], true[1], true[2], true[3] = x[6 * j], x[6 * j + 1], x[6 * j + 2], x[6 * j + 3]
        true[4], true[5], true[6] = q_pa - q_at, q_bt - q_pb, x[6 * j + 4]
        for i in range(7):
            out[j, i] = sensed(true[i], noise_std[j, i], resolution[j, i], draws[j, i])
        out[j, 7] = cs[j].disp * (out[j, 2] - out[j, 3])


@njit(cache=True)
def lumped_nonlinearity(x: np.ndarray, t: float, kind: int, mech: np.ndarray, cs,
                        zeros: np.ndarray, heel: np.ndarray, impacts: np.ndarray,
                        sea: np.ndarray, nominal_inertias: np.ndarray, dx: np.ndarray,
                        out: np.ndarray) -> None:
    """
    Write the true n_j = D_m (p_A - p_B) - M0_j q_ddot_j of every joint at x into `out` [N*m].

    Eq. 23-24: gravity, friction, damping, impacts, end stops, coupling and the inertia
    mismatch, with the accelerations of the valves at null (`system_rhs`; the torque does not
    depend on the valve). `dx` is scratch of x's size.
    """
    n = zeros.shape[0]
    system_rhs(x, np.zeros(n), t, kind, mech, cs, zeros, heel, impacts, sea, dx)
    for j in range(n):
        out[j] = cs[j].disp * (x[6 * j + 2] - x[6 * j + 3]) - nominal_inertias[j] * dx[6 * j + 1]


class HydrostaticPlant:
    """
    The truth plant of a system (the keel, the crane) with its environment and sensors.

    Parameters are the *true* ones (a scenario may scale them away from the nominal system
    the controllers know). ``heel`` is (mean rad, amplitude rad, period s[, phase rad]): the
    boat's sailing heel for the keel, the ship's roll for the crane; ``roll`` (amplitude rad,
    period s) the wave roll that adds to it; ``impacts`` a sequence of (start s, value,
    duration s, rise s) with value a torque [N*m] for the keel, a vertical force at the
    jib tip [N] for the crane; ``sea`` the packed sea of `hydro_plant.sea.pack` (None: no
    sea); ``heel_sensor`` (noise std rad, bias rad) of the IMU that measures the heel.
    """

    def __init__(self, system: DriveSystem, control_period: float = DEFAULT_CONTROL_PERIOD,
                 initial_angles: Sequence[float] | None = None,
                 heel: Sequence[float] = (0.0, 0.0, 8.0),
                 impacts: Sequence[tuple[float, float, float, float]] = (),
                 sensor_noise: bool = True, seed: int = 0, substeps: int | None = None,
                 roll: tuple[float, float] = (0.0, 8.0), sea: np.ndarray | None = None,
                 heel_sensor: tuple[float, float] = (HEEL_NOISE_STD, 0.0)) -> None:
        if not control_period > 0.0:
            raise ValueError(f"control_period must be > 0 s, got {control_period}")
        self.system = system
        self.axes = system.axes
        self.control_period = float(control_period)
        self.constants = tuple(dyn.constants(d) for d in system.drives)
        self.kind = system.mechanics.kind
        self.mech = np.ascontiguousarray(system.mechanics.packed(), dtype=float)
        self.zeros = np.array([j.zero_angle for j in system.joints])
        mean, amplitude, period, *phase = heel
        self.heel, self.impacts = dyn.environment(mean, amplitude, period, impacts=list(impacts),
                                                  heel_phase=phase[0] if phase else 0.0,
                                                  roll_amplitude=roll[0], roll_period=roll[1])
        self.sea = dyn.no_sea() if sea is None else np.ascontiguousarray(sea, dtype=float)
        if substeps is None:
            inertias = system.mechanics.min_inertias(system.joints)
            substeps = max(dyn.substeps_for(c._replace(inertia=float(m)), self.control_period)
                           for c, m in zip(self.constants, inertias))
        self.substeps = substeps
        self.sensors = [SensorModel(d, enabled=sensor_noise, seed=seed + SENSOR_SEED_STRIDE * i)
                        for i, d in enumerate(system.drives)]
        self.heel_sensor = HeelSensor(*heel_sensor, enabled=sensor_noise,
                                      seed=seed + HEEL_SEED_OFFSET)
        self.time = 0.0
        self.steps = 0
        self._noise_std = np.array([s.noise_std for s in self.sensors])
        self._resolution = np.array([s.resolution for s in self.sensors])
        self._sensed = np.empty((self.axes, 8))
        self._dx = np.empty(6 * self.axes)
        self._u0 = np.zeros(self.axes)
        # the compiled steps, typed once (`compiled.bound`)
        env = (self.kind, self.mech, self.constants, self.zeros, self.heel, self.impacts, self.sea)
        self._advance = bound(advance, self._dx, self._u0, 0.0, self.control_period,
                              self.substeps, *env)
        self._system_rhs = bound(system_rhs, self._dx, self._u0, 0.0, *env, self._dx)
        self._measure = bound(measure_joints, self._dx, self.zeros, self.constants,
                              self._noise_std, self._resolution, self._sensed, self._sensed)
        self._lumped = bound(lumped_nonlinearity, self._dx, 0.0, *env, self._u0, self._dx,
                             self._u0)
        self._n_true = np.empty(self.axes)
        start = self.zeros if initial_angles is None else np.asarray(initial_angles, dtype=float)
        self.state = self.hold_state(start)

    @classmethod
    def for_scenario(cls, scenario) -> "HydrostaticPlant":
        """
        Build the truth plant of a `hydro_plant.scenario.Scenario`.

        Offline and ROS runs build the same.
        """
        sea = scenario.sea
        return cls(scenario.truth, control_period=scenario.control_period,
                   initial_angles=scenario.start_angles,
                   heel=scenario.heel, impacts=scenario.impacts, sensor_noise=scenario.noise,
                   seed=scenario.seed,
                   roll=(sea["roll"]["amplitude"], sea["roll"]["period"]) if sea else (0.0, 8.0),
                   sea=pack(sea, scenario.truth.drives[0]) if sea else None,
                   heel_sensor=scenario.heel_sensor)

    def rhs(self, x: np.ndarray, volts: np.ndarray, t: float) -> np.ndarray:
        """dx/dt at state x, valve voltages `volts` and time t."""
        dx = np.empty(x.size)
        self._system_rhs(np.ascontiguousarray(x, dtype=float),
                         np.ascontiguousarray(volts, dtype=float), float(t), self.kind, self.mech,
                         self.constants, self.zeros, self.heel, self.impacts, self.sea, dx)
        return dx

    def hold_state(self, angles: np.ndarray) -> np.ndarray:
        """
        Return the state at rest at `angles` [rad] with every valve at null.

        The pressures are balanced.
        """
        n = self.axes
        angles = np.asarray(angles, dtype=float)
        gravity = self.system.mechanics.bias_torques(angles, np.zeros(n),
                                                     dyn.heel_angle(0.0, self.heel))
        guess: list[float] = []
        scale_rows: list[list[float]] = []
        for j, c in enumerate(self.constants):
            mid = 0.5 * (c.p_supply + c.p_tank)
            guess += [0.0, mid + 0.5 * gravity[j] / c.disp, mid - 0.5 * gravity[j] / c.disp]
            scale_rows.append([c.disp * c.p_supply, c.p_supply, c.p_supply])
        scale = np.array(scale_rows)
        inertia = self.system.mechanics.min_inertias(self.system.joints)

        def full(z: np.ndarray) -> np.ndarray:
            x = np.zeros(6 * n)
            for j in range(n):
                x[6 * j: 6 * j + 4] = angles[j], z[3 * j], z[3 * j + 1], z[3 * j + 2]
            return x

        def residual(z: np.ndarray) -> np.ndarray:
            r = self.rhs(full(z), np.zeros(n), 0.0).reshape(n, 6)[:, 1:4].copy()
            r[:, 0] *= inertia
            return (r / scale).ravel()

        z, _, ok, _ = fsolve(residual, np.array(guess), full_output=True, xtol=1e-13)
        return full(z if ok == 1 else np.array(guess))

    # --- stepping
    def step(self, volts: Sequence[float] | np.ndarray | float) -> None:
        """Apply one valve voltage per joint [V] (zero-order hold) for one control period."""
        u = np.array(volts, dtype=float, ndmin=1)
        if u.shape != (self.axes,) or not all(map(math.isfinite, u.tolist())):
            raise ValueError(f"need {self.axes} finite valve command(s), got {volts!r}")
        self.state = self._advance(self.state, u, float(self.time),
                                   self.control_period, self.substeps, self.kind, self.mech,
                                   self.constants, self.zeros, self.heel, self.impacts, self.sea)
        self.steps += 1
        self.time = self.steps * self.control_period

    # --- measurement
    def joint_state(self, j: int) -> np.ndarray:
        """[q, omega, p_A, p_B, s, s_dot] of joint j (a view)."""
        return self.state[6 * j: 6 * j + 6]

    @property
    def angles(self) -> np.ndarray:
        return self.state[0::6].copy()

    def port_flows(self, j: int = 0) -> tuple[float, float]:
        """(Q_A into port A, Q_B out of port B) of joint j through its valve [m^3/s]."""
        x = self.joint_state(j).copy()
        x[dyn.Q] -= self.zeros[j]
        q_pa, q_at, q_pb, q_bt, *_ = dyn.flows(x, self.constants[j])
        return q_pa - q_at, q_bt - q_pb

    def sense(self) -> np.ndarray:
        """
        Sample every sensor of every joint once: (N, 8), columns `sensors.SENSED`.

        Takes each joint's next noise draws (`measure_joints`); the array is reused by the next
        call.
        """
        draws = np.array([s.draw() for s in self.sensors]) if self.axes > 1 else (
            self.sensors[0].draw().reshape(1, -1))
        self._measure(self.state, self.zeros, self.constants, self._noise_std, self._resolution,
                      draws, self._sensed)
        return self._sensed

    def measure(self) -> list[Measurement]:
        """Every sensor of every joint, in joint order (`sense` as `Measurement`s)."""
        return measurements(self.sense())

    def measured_heel(self) -> float:
        """
        Return the heel (the crane: the roll) as the IMU gives it at this step [rad].

        The same number however often a step asks (`sensors.HeelSensor`); what the plant node
        publishes on `heel` and a node decodes from it, to the last bit.
        """
        return self.heel_sensor.reading(self.heel_angle(), self.heel_sensor.noise_at(self.steps))

    def measured_heel_imu(self) -> tuple[float, tuple[float, float]]:
        """Return `measured_heel` [rad] and its IMU quaternion (x, w), the sensor read once."""
        return self.heel_sensor.imu(self.heel_angle(), self.heel_sensor.noise_at(self.steps))

    def measured_heel_series(self, steps: int) -> np.ndarray:
        """
        Return the measured heel of steps 0..steps-1 of a fresh plant [rad] (the kernel's).

        Takes the heel sensor's draws of those steps, as stepping and reading would.
        """
        draws = self.heel_sensor.draw_noise(steps)
        return np.array([self.heel_sensor.reading(dyn.heel_angle(k * self.control_period,
                                                                 self.heel), float(draws[k]))
                         for k in range(steps)])

    # --- true signals, for evaluation
    def heel_angle(self) -> float:
        """Return the boat's heel (the keel) or the ship's roll (the crane) now [rad]."""
        return dyn.heel_angle(self.time, self.heel)

    def sea_torque(self) -> float:
        """Return the sea's torque on the keel now [N*m] (`dynamics.sea_torque`; 0 without sea)."""
        if self.kind != KEEL or self.sea.shape[0] == 0:
            return 0.0
        x = self.state
        return dyn.sea_torque(x[0], x[1], self.time, self.constants[0].inertia, self.heel,
                              self.sea)

    def motor_torques(self) -> np.ndarray:
        """D_m (p_A - p_B) per joint [N*m]."""
        x = self.state.reshape(self.axes, 6)
        return np.array([c.disp * (x[j, dyn.PA] - x[j, dyn.PB]) for j,
                         c in enumerate(self.constants)])

    def accelerations(self) -> np.ndarray:
        """Return true joint accelerations now [rad/s^2]."""
        return self.rhs(self.state, np.zeros(self.axes), self.time)[1::6].copy()

    def disturbance_torques(self, nominal_inertias: Sequence[float] | np.ndarray) -> np.ndarray:
        """
        Return true lumped nonlinearity per joint n_j = tau_j - M0_j q_ddot_j (eq. 23-24) [N*m].

        gravity, friction, damping, impacts, end stops, coupling and the inertia mismatch
        (`lumped_nonlinearity`); the array is reused by the next call.
        """
        m0 = np.ascontiguousarray(nominal_inertias, dtype=float)
        if m0.shape != (self.axes,):
            raise ValueError(f"need {self.axes} nominal inertia(s), got {nominal_inertias!r}")
        self._lumped(self.state, float(self.time), self.kind, self.mech, self.constants,
                     self.zeros, self.heel, self.impacts, self.sea, m0, self._dx, self._n_true)
        return self._n_true


def measurements(sensed: np.ndarray) -> list[Measurement]:
    """Return a `HydrostaticPlant.sense` sample (N, 8) as one `Measurement` per joint."""
    return [Measurement(angle=q, speed=w, pressure_a=pa, pressure_b=pb, motor_torque=tq,
                        flow_a=qa, flow_b=qb, spool=sp)
            for q, w, pa, pb, qa, qb, sp, tq in sensed.tolist()]


def is_finite_command(volts: Sequence[float], limits: Sequence[float]) -> bool:
    """Every valve voltage finite and within its valve's input limit."""
    return all(math.isfinite(v) and abs(v) <= lim for v, lim in zip(volts, limits))


def keel_plant(params, initial_angle: float = 0.0, **kwargs) -> HydrostaticPlant:
    """
    Return the one-joint keel plant of a drive parameter set.

    It starts at rest at `initial_angle` [rad].

    `kwargs` as `HydrostaticPlant` (control_period, heel, impacts, sensor_noise, seed, substeps).
    """
    from .system import keel

    return HydrostaticPlant(keel(params), initial_angles=[initial_angle], **kwargs)
