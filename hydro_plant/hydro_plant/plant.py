"""The simulated hydrostatic keel drive: state, fixed-period stepping and measurement."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy.optimize import fsolve

from . import dynamics as dyn
from .parameters import PlantParameters
from .sensors import Measurement, SensorModel

DEFAULT_CONTROL_PERIOD = 1e-3  # s


class HydrostaticDrive:
    """Truth plant stepped at a fixed control period with internal RK4 sub-steps.

    Parameters are the *true* ones (a scenario may scale them away from the nominal
    set the controller knows). ``heel`` is (mean rad, amplitude rad, period s);
    ``impacts`` a sequence of (start s, torque N*m, duration s, rise s).
    """

    def __init__(self, params: PlantParameters, control_period: float = DEFAULT_CONTROL_PERIOD,
                 initial_angle: float = 0.0,
                 heel: tuple[float, float, float] = (0.0, 0.0, 8.0),
                 impacts: Sequence[tuple[float, float, float, float]] = (),
                 sensor_noise: bool = True, seed: int = 0, substeps: int | None = None) -> None:
        if not control_period > 0.0:
            raise ValueError(f"control_period must be > 0 s, got {control_period}")
        self.params = params
        self.control_period = float(control_period)
        self.constants = dyn.constants(params)
        self.heel, self.impacts = dyn.environment(*heel, impacts=list(impacts))
        self.substeps = substeps or dyn.substeps_for(self.constants, self.control_period)
        self.sensors = SensorModel(params, enabled=sensor_noise, seed=seed)
        self.time = 0.0
        self.steps = 0
        self.state = self.hold_state(initial_angle)

    @classmethod
    def for_scenario(cls, scenario) -> "HydrostaticDrive":
        """The truth plant of a `hydro_plant.scenario.Scenario` (offline and ROS runs build the same)."""
        return cls(scenario.truth, control_period=scenario.control_period, initial_angle=scenario.start_angle,
                   heel=scenario.heel, impacts=scenario.impacts, sensor_noise=scenario.noise, seed=scenario.seed)

    # --- construction helpers
    def hold_state(self, angle: float) -> np.ndarray:
        """The quasi-static state holding `angle` with the valve at null (pressures balanced)."""
        c = self.constants
        p_mid = 0.5 * (c.p_supply + c.p_tank)
        gravity = c.gravity_moment * math.sin(angle - dyn.heel_angle(0.0, self.heel))
        guess = np.array([0.0, p_mid + 0.5 * gravity / c.disp, p_mid - 0.5 * gravity / c.disp])
        dx = np.empty(6)

        def residual(z: np.ndarray) -> np.ndarray:
            x = np.array([angle, z[0], z[1], z[2], 0.0, 0.0])
            dyn.rhs(x, 0.0, 0.0, c, self.heel, self.impacts, dx)
            return np.array([dx[dyn.W] * c.inertia / c.gravity_moment,
                             dx[dyn.PA] / c.p_supply, dx[dyn.PB] / c.p_supply])

        z, _, ok, _ = fsolve(residual, guess, full_output=True, xtol=1e-13)
        if ok != 1:
            z = guess
        return np.array([angle, z[0], z[1], z[2], 0.0, 0.0])

    # --- stepping
    def step(self, volts: float) -> None:
        """Apply valve voltage `volts` [V] (zero-order hold) for one control period."""
        if not math.isfinite(volts):
            raise ValueError(f"valve command must be finite, got {volts}")
        self.state = dyn.advance(self.state, float(volts), self.time, self.control_period,
                                 self.substeps, self.constants, self.heel, self.impacts)
        self.steps += 1
        self.time = self.steps * self.control_period

    def port_flows(self) -> tuple[float, float]:
        """(Q_A into port A, Q_B out of port B) through the valve [m^3/s]."""
        q_pa, q_at, q_pb, q_bt, *_ = dyn.flows(self.state, self.constants)
        return q_pa - q_at, q_bt - q_pb

    def measure(self) -> Measurement:
        """Read every sensor at the current state."""
        x = self.state
        qa, qb = self.port_flows()
        return self.sensors.read(x[dyn.Q], x[dyn.W], x[dyn.PA], x[dyn.PB], qa, qb, x[dyn.S])

    # --- true signals, for evaluation
    def named_state(self) -> dict[str, float]:
        return {k: float(v) for k, v in zip(dyn.STATE_FIELDS, self.state)}

    def heel_angle(self) -> float:
        return dyn.heel_angle(self.time, self.heel)

    def disturbance_torque(self, nominal_inertia: float | None = None) -> float:
        """True lumped nonlinearity n = tau_m - M0 * q_ddot (eq. 23-24) at the current state [N*m].

        With M0 the nominal inertia, n holds gravity, friction, damping, impacts, end
        stops and the inertia mismatch (M - M0) q_ddot.
        """
        c = self.constants
        dx = np.empty(6)
        dyn.rhs(self.state, 0.0, self.time, c, self.heel, self.impacts, dx)
        torque = c.disp * (self.state[dyn.PA] - self.state[dyn.PB])
        m0 = c.inertia if nominal_inertia is None else nominal_inertia
        return torque - m0 * dx[dyn.W]
