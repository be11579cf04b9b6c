"""
One observer of a kind per joint (decentralised, eq. 22-24), stepped on arrays.

What the observer nodes and the offline closed loop both run each control period: the
measured q, q_dot and motor torque of every joint (with the IMU's heel, for NEC's known bias
h(q, q_dot, heel)) and the valve command applied over the last period in, the estimates
(q_hat, omega_hat, n_hat) of every joint out. A step whose measurement is not finite is not
used: each observer coasts on its model for it.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from hydro_plant.scenario import Scenario
from hydro_plant.system import Values

from .estimate import Estimate
from .factory import make_observers, takes_known_bias


class JointObservers:
    """The observers `kind` (nec | bilinear) of a scenario's joints, and their latest estimates."""

    def __init__(self, kind: str, scenario: Scenario, **tuning) -> None:
        self.kind, self.scenario, self.tuning = kind, scenario, tuning
        self.known_bias = takes_known_bias(kind, scenario)
        self.observers = make_observers(kind, scenario, **tuning)
        # (N, 3): q_hat [rad], omega_hat [rad/s], n_hat [N*m] of the last step
        self.estimates = np.full((scenario.axes, 3), math.nan)
        nominal = scenario.nominal
        self._bias_torques = nominal.mechanics.bias_torques     # h(q, q_dot, heel) [N*m]
        self._no_bias = [0.0] * scenario.axes
        self._displacements = [j.drive.displacement for j in nominal.joints]   # [m^3/rad]

    @property
    def initialised(self) -> bool:
        """Return whether every observer has taken a first measurement (or a state)."""
        return all(o.initialised for o in self.observers)

    def finite(self, angles: Values, speeds: Values, torques: Values, heel: float) -> bool:
        """Return whether a step's measurements (and the heel, with a known bias) are finite."""
        n = len(self.observers)
        values = (*angles[:n], *speeds[:n], *torques[:n], heel if self.known_bias else 0.0)
        return len(values) == 3 * n + 1 and all(map(math.isfinite, values))

    def step(self, angles: Values, speeds: Values, torques: Values, heel: float,
             volts: Values) -> bool:
        """
        One control period with this step's measurements; False if they were not finite.

        `angles` [rad], `speeds` [rad/s], `torques` [N*m] per joint, the IMU's `heel` [rad]
        (used with a known bias only), `volts` [V] applied over the last period.
        """
        if not self.finite(angles, speeds, torques, heel):
            readings = self.scenario.nominal.readings(angles, speeds, torques,
                                                      heel if self.known_bias else None)
            for j, (o, r, v) in enumerate(zip(self.observers, readings, volts)):
                self._keep(j, o.update(r, float(v)))       # a reading not finite: it coasts
            return all(r.finite for r in readings)
        self.step_finite(angles, speeds, torques, heel, volts)
        return True

    def step_finite(self, angles: Values, speeds: Values, torques: Values, heel: float,
                    volts: Values) -> None:
        """`step` for measurements known to be `finite`: each observer's step on floats."""
        n = len(self.observers)
        known = (self._bias_torques(angles[:n], speeds[:n], float(heel)).tolist()
                 if self.known_bias else self._no_bias)
        rows = self.estimates
        for j, (o, v) in enumerate(zip(self.observers, volts)):
            torque = float(torques[j])
            o.update_into(float(angles[j]), float(speeds[j]), torque,
                          torque / self._displacements[j], float(known[j]), float(v), rows[j])

    def coast(self, volts: Sequence[float]) -> None:
        """One control period on the models alone (no measurement)."""
        for j, (o, v) in enumerate(zip(self.observers, volts)):
            self._keep(j, o.coast(float(v)))

    def as_estimates(self) -> list[Estimate]:
        """Return the latest estimates as `Estimate`s, in joint order."""
        return [Estimate(*row) for row in self.estimates.tolist()]

    def redesigned(self, **tuning) -> "JointObservers":
        """Return the same observers with new gains, continuing from their states."""
        fresh = JointObservers(self.kind, self.scenario, **{**self.tuning, **tuning})
        for old, new in zip(self.observers, fresh.observers):
            if old.initialised:
                new.set_state(old.get_state())
        fresh.estimates = self.estimates.copy()
        return fresh

    def handover(self, estimates: np.ndarray) -> None:
        """Take over from another observer: start from its (q_hat, omega_hat, n_hat) (N, 3)."""
        for j, (o, row) in enumerate(zip(self.observers, np.asarray(estimates, dtype=float))):
            o.handover(Estimate(*row.tolist()))
            self._keep(j, o.latest)

    @property
    def poles(self) -> list[list[float]]:
        """Return each joint's observer poles [1/s], rounded, for a log line."""
        return [o.poles.round(1).tolist() for o in self.observers]

    def _keep(self, j: int, e: Estimate) -> None:
        row = self.estimates[j]
        row[0], row[1], row[2] = e.angle, e.speed, e.disturbance
