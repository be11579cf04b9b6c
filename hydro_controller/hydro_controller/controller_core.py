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
           "adrc_observer_bandwidth")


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
             reference: np.ndarray | None, estimate: np.ndarray | None,
             heel: float) -> Decision:
        """
        Return the command of one step.

        `angles` [rad], `speeds` [rad/s], `torques` [N*m] as measured, one per joint (a short
        field counts as not finite); `reference` (N, 3) of q_d, q_dot_d, q_ddot_d; `estimate`
        (N, 3) of q_hat, omega_hat, n_hat (the law's observer), `heel` [rad]. No reference, or
        no estimate for a law that needs one: no command (`volts` None, counted missing).
        """
        if reference is None or (self.law.needs_observer and estimate is None):
            self.counts.missing += 1
            return Decision(None)
        q, w, tq = (np.asarray(v, dtype=float) for v in (angles, speeds, torques))
        bad = self._not_finite(q, w, tq, reference, estimate, heel)
        if bad:
            self.counts.rejected += 1
            return self.null_command(rejected=bad)
        volts = self.law.step(q, w, tq, heel, reference, estimate)
        self.counts.saturated += int(self.law.last_saturated.any())
        self.counts.commands += 1
        return Decision(volts.copy())

    def null_command(self, rejected: str = "") -> Decision:
        """Return every valve at null (a safe-state or rejected step), counted."""
        self.counts.commands += 1
        self.counts.safe += 1
        return Decision(self.null.copy(), rejected=rejected)

    def _not_finite(self, q: np.ndarray, w: np.ndarray, tq: np.ndarray, reference: np.ndarray,
                    estimate: np.ndarray | None, heel: float) -> str:
        """Return what is wrong with a step's inputs ("" if nothing)."""
        n = self.joints
        parts = {"measurement": (q, w, tq), "reference": (reference,),
                 "estimate": () if estimate is None else (estimate,)}
        for name, arrays in parts.items():
            for a in arrays:
                if a.shape[0] != n or not np.isfinite(a).all():
                    return (f"{name} not finite or short: q {q.tolist()}, omega {w.tolist()}, "
                            f"torque {tq.tolist()}, reference {np.asarray(reference).tolist()}, "
                            f"estimate {None if estimate is None else estimate.tolist()}")
        if not math.isfinite(heel):
            return f"heel not finite: {heel!r}"
        return ""
