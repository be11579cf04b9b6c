"""
The one interface of every observer, so that nodes and loops never ask which kind they run.

An observer takes one `Reading` per control period and the valve voltage applied over
the last period, and delivers an `Estimate` (q_hat, omega_hat, n_hat); each kind uses
the fields of the reading it needs (NEC: angle, speed, motor torque; bilinear: angle,
speed, load pressure). `get_state`/`set_state` carry everything it takes from one step
to the next, so a redesigned observer continues exactly where the old one stopped.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .estimate import Estimate


class Reading(Protocol):
    """One step's measurements: the plant's `sensors.Measurement`, a `system.JointReading`."""

    @property
    def angle(self) -> float: ...            # q [rad]

    @property
    def speed(self) -> float: ...            # omega [rad/s]

    @property
    def motor_torque(self) -> float: ...     # D_m (p_A - p_B) [N*m]

    @property
    def load_pressure(self) -> float: ...    # p_A - p_B [Pa]


def finite(reading: Reading) -> bool:
    """Every field of the reading is a finite number (else the observer coasts for the step)."""
    values = (reading.angle, reading.speed, reading.motor_torque, reading.load_pressure)
    return all(map(math.isfinite, values))


@dataclass(frozen=True)
class ObserverState:
    """
    What an observer of `kind` carries from one step to the next.

    Its estimator state `x` (in its model's units) and the measurements it holds for the next
    prediction (`held`).
    """

    kind: str
    x: np.ndarray
    held: tuple

    def check(self, kind: str) -> None:
        """Refuse a state of another kind of observer (ValueError)."""
        if self.kind != kind:
            raise ValueError(f"a {self.kind} observer's state cannot be given to a {kind} "
                             f"observer")


@runtime_checkable
class Observer(Protocol):
    name: str                 # the kind: "nec" | "bilinear"
    initialised: bool         # it has taken a first measurement (or a state)

    @property
    def poles(self) -> np.ndarray:
        """Poles of the implemented error dynamics, as continuous-time equivalents [1/s]."""

    @property
    def latest(self) -> Estimate:
        """Return the estimate of the last step."""

    def update(self, reading: Reading, previous_volts: float) -> Estimate:
        """
        Run one control period with this step's reading.

        The valve voltage [V] is the one applied over the last period; a reading that is not
        finite is not used (the observer coasts).
        """

    def update_into(self, angle: float, speed: float, motor_torque: float,
                    load_pressure: float, known_torque: float, previous_volts: float,
                    row: np.ndarray) -> None:
        """
        `update` with a finite reading's fields as floats, the estimate written into `row`.

        (q_hat, omega_hat, n_hat) into `row` (3,): the nodes' step, without a `Reading` or an
        `Estimate` built per period. Each kind reads the fields it needs; `known_torque` is
        h(q, q_dot, heel) [N*m] (0 without a heel).
        """

    def coast(self, previous_volts: float) -> Estimate:
        """One control period on the model alone (no measurement)."""

    def get_state(self) -> ObserverState: ...

    def set_state(self, state: ObserverState) -> None:
        """Continue exactly from `state` (ValueError if it is not finite or of another kind)."""

    def handover(self, estimate: Estimate) -> None:
        """Take over from another observer: start from its (q_hat, omega_hat, n_hat)."""
