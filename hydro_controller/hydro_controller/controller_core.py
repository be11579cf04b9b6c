"""
The controller's step as the node runs it, without ROS: inputs checked, the law or a null.

`ControllerCore.step` takes one step's decoded inputs (the measured q, q_dot and motor torque
per joint, the references, the selected observer's estimates, the IMU's heel) and returns the
valve command: the law's (`laws.ControlLaw.step`), or every valve at null when an input is
missing a field or is NaN or inf (a rejected step: counted, and said once per burst by the
node), so nothing unfinite reaches the valve. The controller node only decodes, calls this and
publishes; every fault case of a step is testable here, without DDS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from hydro_plant.scenario import Scenario

from .laws import ControlLaw

TUNABLE = ("controller_bandwidth", "pressure_bandwidth", "pressure_integral_bandwidth",
           "adrc_observer_bandwidth", "nec_integral_bandwidth", "torque_rate_feedforward")


@dataclass
class StepCounts:
    """What the controller did with its steps (the node's /diagnostics)."""

    commands: int = 0          # every command published, nulls included
    safe: int = 0              # commands with the valve at null (safe state, rejected input)
    saturated: int = 0         # commands a torque or valve limit cut
    missing: int = 0           # steps without a reference or an estimate: nothing to answer
    rejected: int = 0          # steps with an input not finite: answered with the valve at null
    guarded: int = 0           # steps answered at null while a foreign publisher was on an input


@dataclass
class Decision:
    """One step's answer: the valve command [V] per joint, or none; why it is at null."""

    volts: np.ndarray | None
    rejected: str = ""         # "" unless an input was not finite (then volts is all null)


@dataclass
class ControllerCore:
    """A law for a scenario's joints, with the checks a step's inputs need before it runs."""

    law_name: str
    scenario: Scenario
    tuning: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.law = ControlLaw(self.law_name, self.scenario, **self.tuning)
        self.joints = self.scenario.axes
        self.null = np.zeros(self.joints)
        self.counts = StepCounts()

    @property
    def needs_observer(self) -> bool:
        return self.law.needs_observer

    def redesign(self, **tuning) -> None:
        """Redesign the law with new tuning; what it has learnt carries over (ValueError: kept)."""
        law = ControlLaw(self.law_name, self.scenario, **{**self.tuning, **tuning})
        law.set_state(self.law.get_state())
        self.law, self.tuning = law, {**self.tuning, **tuning}

    def step(self, angles: Sequence[float], speeds: Sequence[float], torques: Sequence[float],
             reference: Sequence[Sequence[float]] | None,
             estimate: Sequence[Sequence[float]] | None, heel: float) -> Decision:
        """
        Return the command of one step.

        `angles` [rad], `speeds` [rad/s], `torques` [N*m] as measured, one per joint (a short
        field counts as not finite); `reference` one row (q_d, q_dot_d, q_ddot_d) per joint;
        `estimate` the fields (q_hat, omega_hat, n_hat), each one value per joint (the law's
        observer); `heel` [rad]. No reference, or no estimate for a law that needs one: no
        command (`volts` None, counted missing).
        """
        if reference is None or (self.law.needs_observer and estimate is None):
            self.counts.missing += 1
            return Decision(None)
        bad = self._not_finite(angles, speeds, torques, reference, estimate, heel)
        if bad:
            self.counts.rejected += 1
            return self.null_command(rejected=bad)
        volts = self.law.step(np.array(angles, dtype=float), np.array(speeds, dtype=float),
                              np.array(torques, dtype=float), heel,
                              np.array(reference, dtype=float),
                              None if estimate is None else np.array(estimate, dtype=float).T)
        saturated = self.law.last_saturated
        self.counts.saturated += int(any(saturated)) if self.joints > 1 else int(saturated[0])
        self.counts.commands += 1
        return Decision(volts.copy())

    def null_command(self, rejected: str = "") -> Decision:
        """Return every valve at null (a safe-state or rejected step), counted."""
        self.counts.commands += 1
        self.counts.safe += 1
        return Decision(self.null.copy(), rejected=rejected)

    def _not_finite(self, angles, speeds, torques, reference, estimate, heel: float) -> str:
        """Return what is wrong with a step's inputs ("" if nothing)."""
        n = self.joints
        fields = [angles, speeds, torques, reference, *(estimate or ())]
        values = [heel, *angles, *speeds, *torques, *(v for row in reference for v in row),
                  *(v for row in (estimate or ()) for v in row)]
        if (all(len(f) == n for f in fields) and all(len(r) == 3 for r in reference)
                and all(map(math.isfinite, values))):
            return ""
        return (f"an input not finite or short: q {list(angles)}, omega {list(speeds)}, "
                f"torque {list(torques)}, reference {[list(r) for r in reference]}, "
                f"estimate {None if estimate is None else [list(f) for f in estimate]}, "
                f"heel {heel!r}")
