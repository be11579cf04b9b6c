"""Scenario files for several coupled axes (a file with ``arm:`` instead of ``params:``).

```yaml
arm: crane_knuckle_boom        # arm parameter set name, or a path
duration: 10.0                 # s
control_period: 0.001          # s
trajectory:                    # one mapping per joint (degrees are joint angles)
  slew: {kind: quintic, start_deg: 0, end_deg: 45, start_time: 0.5, move_time: 8.0}
  boom: {kind: quintic, start_deg: 20, end_deg: 45, start_time: 0.5, move_time: 8.0}
  jib:  {kind: quintic, start_deg: -80, end_deg: -40, start_time: 0.5, move_time: 8.0}
truth: {payload_factor: 1.5, friction_factor: 3.0, stribeck: true}
noise: {enabled: true, seed: 1}
observer: {...}    # as in one-axis scenarios, applied to every axis
controller: {...}
```
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import arm as arm_model
from .arm import ArmParameters
from .crane import mass_matrix
from .scenario import ScenarioError, _common, _section

ARM_TRUTH = {"payload_factor": (float, 1.0, 0.1, 10.0), "friction_factor": (float, 1.0, 0.0, 20.0),
             "stribeck": (bool, True, 0, 1)}
TOP_LEVEL = {"arm", "duration", "control_period", "trajectory", "truth", "noise", "observer", "controller",
             "description"}


@dataclass
class ArmScenario:
    name: str
    nominal: ArmParameters             # what the controllers know
    truth: ArmParameters               # what the simulated arm is
    duration: float                    # s
    control_period: float              # s
    trajectory: dict                   # joint name -> trajectory mapping (joint angles in degrees)
    noise: bool
    seed: int
    observer: dict = field(default_factory=dict)
    controller: dict = field(default_factory=dict)
    description: str = ""
    source: str = ""
    truth_factors: dict = field(default_factory=dict)

    @property
    def axes(self) -> int:
        return self.nominal.axes

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.control_period))

    def _path_end(self, which: str) -> np.ndarray:
        ends = []
        for joint in self.nominal.joints:
            spec = self.trajectory[joint.name]
            if spec.get("kind") == "sine":
                deg = float(spec.get("offset_deg", 0.0)) + (float(spec.get("amplitude_deg", 0.0)) if which == "end" else 0.0)
            else:
                deg = float(spec.get(f"{which}_deg", spec.get("start_deg", 0.0)))
            ends.append(math.radians(deg))
        return np.array(ends)

    @property
    def start_angles(self) -> np.ndarray:
        """Joint angles where every joint's trajectory starts [rad] (the arm starts at rest there)."""
        return self._path_end("start")

    @property
    def nominal_inertias(self) -> np.ndarray:
        """M0_j of eq. 22-24: the mean diagonal of the nominal M(q) along the move, sampled
        uniformly on the straight joint-space path from the start to the end angles [kg*m^2]."""
        g = self.nominal.geometry.packed()
        start, end = self.start_angles, self._path_end("end")
        return np.mean([np.diag(mass_matrix(start + s * (end - start), g)) for s in np.linspace(0.0, 1.0, 201)],
                       axis=0)

    def with_truth(self, **factors) -> "ArmScenario":
        """The same scenario with some truth factors changed; the controllers' model stays."""
        unknown = sorted(set(factors) - set(ARM_TRUTH))
        if unknown:
            raise ScenarioError(f"unknown truth factor(s) {', '.join(unknown)}; known: {', '.join(ARM_TRUTH)}")
        merged = {**self.truth_factors, **factors}
        return dataclasses.replace(self, truth=self.nominal.scaled(**merged), truth_factors=merged)


def parse(doc: dict, name: str = "scenario", base_dir: Path | None = None) -> ArmScenario:
    """Validate a parsed arm scenario document."""
    ref, duration, control_period = _common(doc, TOP_LEVEL, "arm", "an arm parameter set", base_dir)
    nominal = arm_model.load(ref)
    traj = doc["trajectory"]
    if not isinstance(traj, dict) or sorted(traj) != sorted(nominal.joint_names) \
            or not all(isinstance(v, dict) and "kind" in v for v in traj.values()):
        raise ScenarioError(f"'trajectory' must map every joint ({', '.join(nominal.joint_names)}) "
                            f"to a trajectory mapping with a 'kind'")
    truth = _section(doc, "truth", ARM_TRUTH)
    noise = _section(doc, "noise")
    scenario = ArmScenario(name=name, nominal=nominal, truth=nominal.scaled(**truth), duration=duration,
                           control_period=control_period, trajectory={k: dict(v) for k, v in traj.items()},
                           noise=noise["enabled"], seed=noise["seed"], observer=_section(doc, "observer"),
                           controller=_section(doc, "controller"), description=str(doc.get("description", "")),
                           truth_factors=truth)
    for joint in nominal.joints:
        spec = scenario.trajectory[joint.name]
        for key in ("start_deg", "end_deg", "offset_deg"):
            if key in spec and isinstance(spec[key], (int, float)) and not isinstance(spec[key], bool):
                angle = math.radians(spec[key])
                if not joint.lower < angle < joint.upper:
                    raise ScenarioError(f"trajectory.{joint.name}.{key} = {spec[key]:g} deg is outside the joint's "
                                        f"range ({math.degrees(joint.lower):g} to {math.degrees(joint.upper):g} deg)")
    return scenario
