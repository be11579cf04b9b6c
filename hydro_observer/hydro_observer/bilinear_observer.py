"""
Bilinear observer in output-injection form (paper §3.4, eq. 20-21; docs/DESIGN.md §3).

For ``x_dot = A x + (N_s x + b) u, y = C x`` with ``N x = N_y y`` (observer normal form
after Keller/Schwarz), the observer

    x_hat_dot = A x_hat + (N_y y sign(u) + b) u + L (y - C x_hat)

has the error dynamics ``eps_dot = (A - L C) eps``: linear and independent of u. The
model is refused if the bilinear term needs a state that C does not measure.
Extended with a constant lumped torque ``d`` on the mechanics (``J omega_dot = ... - d``),
it estimates the disturbance too; the estimate is reported as the NEC lumped
nonlinearity ``n = tau_m - M0 q_ddot`` so that both observers mean the same thing.
It runs as the discrete current-estimator form of this design (`estimate.DiscreteObserver`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydro_plant.bilinear import BilinearModel
from hydro_plant.compiled import bound

from .estimate import DiscreteObserver, Estimate
from .linear_design import lqe, observer_gain
from .observer_step import bilinear_disturbance, bilinear_input_rate, bilinear_observer_step
from .protocol import ObserverState, Reading, finite

DESIGNS = ("lqe", "bandwidth")
STATE_SCALE = np.array([1e-3, 1e-2, 1e6, 1e4])     # rad, rad/s, Pa, N*m: conditions the design


@dataclass(frozen=True)
class BilinearObserverConfig:
    """Design of the bilinear observer; every number SI."""

    inertia: float                         # J = M0 of the model [kg*m^2]
    displacement: float                    # D_m [m^3/rad], for n = D_m p_L - J omega_dot
    control_period: float = 1e-3
    design: str = "lqe"
    observer_bandwidth: float = 25.0       # [rad/s] bandwidth design: all poles at -omega_o
    measure_speed: bool = True
    estimate_disturbance: bool = True
    angle_noise: float = 2e-5              # [rad] std per sample
    speed_noise: float = 5e-4              # [rad/s]
    pressure_noise: float = 7e3            # [Pa] std of the measured p_L
    torque_noise: float = 70.0             # [N*m] process noise on the mechanics
    # [m^3/s] process noise on the load flow (valve model error)
    flow_model_error: float = 1e-4
    disturbance_intensity: float = 1e9     # [(N*m)^2/s] random walk of d

    def __post_init__(self) -> None:
        if self.design not in DESIGNS:
            raise ValueError(f"observer design must be one of {DESIGNS}, got {self.design!r}")


class BilinearObserver:
    """
    Discrete bilinear observer (an `Observer`).

    `update(reading, previous_volts)` returns the estimate for that step; it uses the reading's
    angle, speed and load pressure.
    """

    name = "bilinear"

    def __init__(self, model: BilinearModel, config: BilinearObserverConfig) -> None:
        self.model, self.config = model, config
        if model.order != 3:
            raise ValueError("the bilinear observer expects the model x = [q, omega, p_L]")
        rows = [0, 1, 2] if config.measure_speed else [0, 2]
        C = np.eye(3)[rows]
        checked = BilinearModel(A=model.A, N=model.N, b=model.b, C=C,
                                sign_switched=model.sign_switched)
        N_y = checked.output_injection()       # raises if N x is not a function of y
        n = 4 if config.estimate_disturbance else 3
        self.A = np.zeros((n, n))
        self.A[:3, :3] = model.A
        if config.estimate_disturbance:
            self.A[1, 3] = -1.0 / config.inertia
        self.b = np.zeros(n)
        self.b[:3] = model.b
        self.C = np.zeros((len(rows), n))
        self.C[:, :3] = C
        self.N_y = np.zeros((n, len(rows)))
        self.N_y[:3] = N_y
        self.speed_row = np.ascontiguousarray(model.A[1], dtype=float)
        self._design()
        self.initialised = False
        self._last_y: np.ndarray | None = None
        self._last_load_pressure = 0.0
        self._row = np.empty(3)
        # the compiled steps, typed once (compiled.bound), and their constant arguments so typed
        self._sign_switched = bool(model.sign_switched)
        self._model_constants = (float(config.displacement), float(config.inertia))
        self._with_disturbance = bool(config.estimate_disturbance)
        core, y = self.core, np.zeros(len(rows))
        self._step = bound(bilinear_observer_step, core.Phi, core.Gamma, core.M, core.C,
                           self.N_y, self.b, self._sign_switched, core.x, y, y, 0.0)
        self._disturbance = bound(bilinear_disturbance, core.x, self.speed_row,
                                  *self._model_constants, 0.0, self._with_disturbance)

    def _design(self) -> None:
        """Continuous gain L (the design of eq. 21) and its discrete current-estimator form."""
        c, n, T = self.config, self.A.shape[0], self.config.control_period
        if c.design == "bandwidth":
            poles = [-c.observer_bandwidth] * n
            self.L = observer_gain(self.A, self.C, poles)
            self.core = DiscreteObserver.from_poles(self.A, self.C, T, poles)
            return
        k_h = -self.A[2, 1] / c.displacement          # p_L stiffness from the model
        q = [0.0, (c.torque_noise / c.inertia) ** 2 * T, (k_h * c.flow_model_error) ** 2 * T]
        if c.estimate_disturbance:
            q.append(c.disturbance_intensity)
        std = np.array([c.angle_noise] + ([c.speed_noise] if c.measure_speed else [])
                       + [c.pressure_noise])
        scale = STATE_SCALE[:n]
        self.L = lqe(self.A, self.C, np.diag(q), np.diag(std ** 2 * T), state_scale=scale)
        self.core = DiscreteObserver.from_kalman(self.A, self.C, T, np.diag(q), std, scale)

    @property
    def poles(self) -> np.ndarray:
        """Return the poles of the implemented (discrete) error dynamics, continuous-time [1/s]."""
        return self.core.equivalent_poles

    def disturbance_rise_time(self) -> float:
        """Designed time for the disturbance estimate to reach 90 % of a step [s]."""
        return self.core.rise_time_90(3) if self.config.estimate_disturbance else float("nan")

    def input_rate(self, y: np.ndarray, u: float) -> np.ndarray:
        """(N_y y sign(u) + b) u: the model's input term, its bilinear part from measurements."""
        return bilinear_input_rate(self.N_y, self.b, self.model.sign_switched,
                                   np.ascontiguousarray(y, dtype=float), float(u))

    def continuous_derivative(self, x_hat: np.ndarray, y: np.ndarray, u: float) -> np.ndarray:
        """x_hat_dot of eq. 21 with the continuous design gain (for analysis)."""
        return self.A @ x_hat + self.input_rate(y, u) + self.L @ (y - self.C @ x_hat)

    def outputs(self, angle: float, speed: float, load_pressure: float) -> np.ndarray:
        return np.array([angle, speed, load_pressure]) if self.config.measure_speed else \
            np.array([angle, load_pressure])

    def reset(self, angle: float, speed: float, load_pressure: float) -> None:
        x = np.zeros(self.A.shape[0])
        x[:3] = (angle, speed, load_pressure)
        self.core.set_state(x)
        self.initialised = True

    def update(self, reading: Reading, previous_volts: float) -> Estimate:
        """
        One control period with this step's reading and the valve voltage applied over it.

        A reading that is not finite is not used: the observer coasts on its model.
        """
        if not finite(reading):
            return self.coast(previous_volts)
        return self.step(reading.angle, reading.speed, reading.load_pressure, previous_volts)

    def step(self, angle: float, speed: float, load_pressure: float,
             valve_volts: float) -> Estimate:
        """
        Run one control period with q [rad], omega [rad/s], p_L [Pa] of this step.

        The valve voltage [V] is the one applied over it.

        The bilinear term over the last period uses the mean of its two end measurements.
        """
        self._step_into(float(angle), float(speed), float(load_pressure), float(valve_volts),
                        self._row)
        return Estimate(*self._row.tolist())

    def update_into(self, angle: float, speed: float, motor_torque: float,
                    load_pressure: float, known_torque: float, previous_volts: float,
                    row: np.ndarray) -> None:
        """`update` on a finite reading's floats, (q_hat, omega_hat, n_hat) into `row` (3,)."""
        self._step_into(angle, speed, load_pressure, previous_volts, row)

    def _step_into(self, angle: float, speed: float, load_pressure: float, valve_volts: float,
                   row: np.ndarray) -> None:
        y = self.outputs(angle, speed, load_pressure)
        self._last_load_pressure = load_pressure
        if not self.initialised:
            self.reset(angle, speed, load_pressure)
            self._last_y = y
        else:
            if self._last_y is None:
                self._last_y = y.copy()
            core = self.core
            x = core.x.copy()
            self._step(core.Phi, core.Gamma, core.M, core.C, self.N_y, self.b,
                       self._sign_switched, x, self._last_y, y, valve_volts)
            core.x = x
        self._estimate_into(row)

    def _estimate_into(self, row: np.ndarray) -> None:
        """Write (q_hat, omega_hat, n_hat) into `row` (3,), n_hat as `estimate` defines it."""
        x = self.core.x
        row[0], row[1] = x[0], x[1]
        row[2] = self._disturbance(x, self.speed_row, *self._model_constants,
                                   float(self._last_load_pressure), self._with_disturbance)

    def coast(self, valve_volts: float) -> Estimate:
        """
        One control period without a measurement (it was rejected).

        The model's prediction with the last measurement in the bilinear term, no correction.
        """
        if self.initialised and self._last_y is not None:
            self.core.predict(self.input_rate(self._last_y, valve_volts))
        return self.estimate()

    def estimate(self) -> Estimate:
        """
        Return (q_hat, omega_hat, n_hat) with n_hat = D_m p_L - J omega_dot_hat.

        That is the NEC definition.
        """
        self._estimate_into(self._row)
        return Estimate(*self._row.tolist())

    @property
    def latest(self) -> Estimate:
        return self.estimate()

    def get_state(self) -> ObserverState:
        """Return the estimator state [q, omega, p_L, d] and the last measurement (y, p_L)."""
        y = None if self._last_y is None else self._last_y.copy()
        return ObserverState(kind=self.name, x=self.core.get_state(),
                             held=(y, self._last_load_pressure))

    def set_state(self, state: ObserverState) -> None:
        state.check(self.name)
        self.core.set_state(state.x)
        y, self._last_load_pressure = state.held
        self._last_y = None if y is None else np.array(y, dtype=float)
        self.initialised = True

    def handover(self, estimate: Estimate, load_pressure: float | None = None) -> None:
        """
        Take over from another observer.

        Its (q_hat, omega_hat, n_hat) and the measured p_L [Pa] (default: the last one this
        observer measured).
        """
        if load_pressure is None:
            load_pressure = self._last_load_pressure
        self.reset(estimate.angle, estimate.speed, load_pressure)
        self._last_load_pressure = load_pressure
        if self.config.estimate_disturbance:
            x = self.core.get_state()
            x[3] = estimate.disturbance - (self.config.displacement * load_pressure
                                           - self.config.inertia * (self.model.A[1] @ x[:3]))
            self.core.set_state(x)
