"""
Near the drive's capacity: a move that needs more torque than the nominal drive can give.

Along each joint's reference, the nominal model's torque ``M(q_d) q_ddot_d + h(q_d,
q_dot_d, phi) + F(q_dot_d)`` (exact linearisation's feed-forward with no error, so gravity,
heel, friction, fin damping and coupling) is compared with what valve authority gives at
that speed (`TorqueLoop.torque_cap`), over the whole heel envelope the scenario declares
(mean - amplitude and mean + amplitude: a wave may come at any phase) and, with an
`uncertainty:` section, at every corner of the declared range too (the nominal model
scaled: a bulb 1.4x heavier needs 1.4x the gravity torque). A move whose need
exceeds the cap somewhere cannot be tracked there by any law on this drive; the trajectory
node warns at start and `hydro sim` says so (and its JSON lists it).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from hydro_plant.scenario import Scenario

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


def shortfalls(scenario: Scenario, samples: int = 801) -> list[Shortfall]:
    """Return, per joint whose move needs more than its drive's cap somewhere, the worst point."""
    refs = joint_references(scenario)
    mean, amplitude = scenario.heel[0], scenario.heel[1]     # the sailing heel [rad]
    if scenario.sea is not None:
        amplitude += scenario.sea["roll"]["amplitude"]          # and the wave roll on it
    heels = sorted({mean - amplitude, mean + amplitude})
    samples_r = [(float(t), references_at(refs, float(t)))
                 for t in np.linspace(0.0, scenario.duration, samples)]
    worst: dict[int, tuple[float, Shortfall]] = {}
    for factors, system in [({}, scenario.nominal), *scenario.corners()]:
        law = ControlLaw("exact_linearization", dataclasses.replace(scenario, nominal=system))
        for t, r in samples_r:
            for heel in heels:
                tau = law.torques(r[:, 0], r[:, 1], None, r, heel)
                for j, (loop, name) in enumerate(zip(law.torque_loops, scenario.joint_names)):
                    cap = loop.torque_cap(float(tau[j]), float(r[j, 1]))
                    ratio = abs(tau[j]) / cap if cap > 0 else math.inf
                    if ratio > 1.0 and ratio > worst.get(j, (1.0, None))[0]:
                        worst[j] = (ratio, Shortfall(
                            joint=name, time=t, angle=float(r[j, 0]), speed=float(r[j, 1]),
                            heel=float(heel), needed=float(abs(tau[j])), available=cap,
                            factors=factors))
    return [worst[j][1] for j in sorted(worst)]
