"""
Near the drive's capacity: a move that needs more torque than the nominal drive can give.

Along each joint's reference, the nominal model's torque ``M(q_d) q_ddot_d + h(q_d,
q_dot_d, phi) + F(q_dot_d)`` (exact linearisation's feed-forward with no error, so gravity,
heel, friction, fin damping and coupling) is compared with what valve authority gives at
that speed (`TorqueLoop.torque_cap`), at the heel the scenario declares for that time (its
`heel:` section through the tack, and a `sea:` section's roll on it: `dynamics.heel_angle`,
what the plant integrates) and, with an `uncertainty:` section, at every corner of the
declared range too (the nominal model scaled: a bulb 1.4x heavier needs 1.4x the gravity
torque). With a `sea:` section the sea's load that the scenario declares ahead is added
(`sea_load`: the fin's and bulb's lift at the declared boat speed and leeway, the leeway
following the tack's heel as the plant has it, the hull's roll; not the waves, whose phase
no one knows ahead). A move whose need exceeds the cap somewhere cannot be tracked there by
any law on this drive; the trajectory node warns at start and `hydro sim` says so (and its
JSON lists it).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from hydro_plant import dynamics as dyn
from hydro_plant.plant import HydrostaticPlant
from hydro_plant.scenario import Scenario
from hydro_plant.sea import pack

from .laws import ControlLaw
from .trajectory import joint_references, references_at


@dataclass(frozen=True)
class Shortfall:
    """The worst point of a joint's move where the torque needed exceeds the drive's cap."""

    joint: str
    time: float            # s
    angle: float           # q_d [rad]
    speed: float           # q_dot_d [rad/s]
    heel: float            # rad
    needed: float          # |torque| [N*m]
    available: float       # the cap there [N*m]
    factors: dict          # the corner of the declared range ({}: the nominal model)

    def message(self) -> str:
        """Return the one-line warning."""
        return (f"{self.joint}: the move needs {self.needed / 1e3:.0f} kN m at t = "
                f"{self.time:.2f} s (q_d = {math.degrees(self.angle):.1f} deg, q_dot_d = "
                f"{self.speed:.3f} rad/s, heel {math.degrees(self.heel):.1f} deg) where the "
                f"drive gives {self.available / 1e3:.0f} kN m (valve authority){self.where()}: "
                f"it will fall short there")

    def where(self) -> str:
        """Return ' at the declared corner payload_factor 1.4, ...' or '' for the nominal."""
        return ("" if not self.factors else " at the declared corner " + ", ".join(
            f"{k} {v:g}" for k, v in self.factors.items()))

    def as_dict(self) -> dict:
        """Return the figures for JSON (SI units in the keys)."""
        return {"joint": self.joint, "time_s": self.time, "angle_rad": self.angle,
                "speed_rad_s": self.speed, "heel_rad": self.heel, "needed_Nm": self.needed,
                "available_Nm": self.available, "factors": dict(self.factors)}


def sea_load(scenario: Scenario, system, heel: np.ndarray, times, refs) -> np.ndarray:
    """
    Return the sea's declared torque on the keel along the reference [N*m] (0 without sea).

    `dynamics.sea_torque` (what the truth plant integrates) at (q_d, q_dot_d, t) of each
    time, with `system`'s keel hydrodynamics and inertia, the packed `heel` and the waves left
    out; the torque acts with the motor (the plant's load is less it), so the motor needs
    tau - this.
    """
    out = np.zeros((len(times), 1))
    sea = scenario.sea
    if sea is None:
        return out
    calm = pack({**sea, "waves": {**sea["waves"], "significant_height": 0.0}}, system.drives[0])
    inertia = system.drives[0].inertia
    for i, (t, r) in enumerate(zip(times, refs)):
        out[i, 0] = dyn.sea_torque(float(r[0, 0]), float(r[0, 1]), float(t), inertia, heel, calm)
    return out


def shortfalls(scenario: Scenario, samples: int = 801) -> list[Shortfall]:
    """Return, per joint whose move needs more than its drive's cap somewhere, the worst point."""
    refs = joint_references(scenario)
    heel_of = HydrostaticPlant.for_scenario(scenario).heel    # the heel the plant integrates
    samples_r = [(float(t), references_at(refs, float(t)))
                 for t in np.linspace(0.0, scenario.duration, samples)]
    worst: dict[int, tuple[float, Shortfall]] = {}
    for factors, system in [({}, scenario.nominal), *scenario.corners()]:
        law = ControlLaw("exact_linearization", dataclasses.replace(scenario, nominal=system))
        sea = sea_load(scenario, system, heel_of, [t for t, _ in samples_r],
                       [r for _, r in samples_r])
        for (t, r), sea_torque in zip(samples_r, sea):
            heel = dyn.heel_angle(t, heel_of)
            tau = law.torques(r[:, 0], r[:, 1], None, r, heel) - sea_torque
            for j, (loop, name) in enumerate(zip(law.torque_loops, scenario.joint_names)):
                cap = loop.torque_cap(float(tau[j]), float(r[j, 1]))
                ratio = abs(tau[j]) / cap if cap > 0 else math.inf
                if ratio > 1.0 and ratio > worst.get(j, (1.0, None))[0]:
                    worst[j] = (ratio, Shortfall(
                        joint=name, time=t, angle=float(r[j, 0]), speed=float(r[j, 1]),
                        heel=float(heel), needed=float(abs(tau[j])), available=cap,
                        factors=factors))
    return [worst[j][1] for j in sorted(worst)]
