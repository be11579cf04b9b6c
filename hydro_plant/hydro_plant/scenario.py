"""
Scenario files: what a run simulates, validated key by key, for any number of joints.

```yaml
params: keel_vo70          # a system: a drive set (the one-joint keel) or an arm
                           # (crane_knuckle_boom), or a path
design_params: keel_vo70   # the set every observer and law designs from (default: params);
                           # e.g. one `hydro identify` wrote; the plant runs on params
duration: 8.0              # s
control_period: 0.001      # s
trajectory: {kind: tack, start_deg: 30, end_deg: -30, start_time: 0.5, move_time: 8.0}
                           # one joint: its mapping; several: one mapping per joint name
truth:                     # how the simulated system differs from the nominal model
  payload_factor: 1.0      # bulb (keel) or payload (crane) mass x
  inertia_factor: 1.0      # keel only
  friction_factor: 1.0     # every friction level x
  stribeck: true
  hydro_damping_factor: 1.0   # keel only
heel: {mean_deg: 0.0, amplitude_deg: 0.0, period: 8.0, phase_deg: 0.0}
                           # the boat's sailing heel; the crane: the ship's roll
heel_sensor: {noise_deg: 0.1, bias_deg: 0.0}
                           # the IMU the laws read the heel from (noise off with noise.enabled)
sea:                       # the keel only (docs/sea.md); none: no lift, waves or roll
  boat_speed_kn: 20.0
  leeway_deg: 3.0          # toward leeward; the lift it makes acts to windward
  leeway_heel_deg: 2.0     # leeway follows the tack: leeway * tanh(sailing heel / this)
  waves: {significant_height_m: 3.0, peak_period_s: 8.0, direction_deg: 135.0,
          peak_enhancement: 3.3, components: 128, seed: 1}
  roll: {amplitude_deg: 4.0, period_s: 6.0}
impacts: [{time: 0.15, torque: 40000.0, duration: 0.05}]
                           # keel: torque N*m; crane: force N at the jib tip
noise: {enabled: true, seed: 1}
observer: {design: lqe, observer_bandwidth: 25.0, disturbance_intensity: 1.0e9,
           measure_speed: true,
           known_bias: true}       # NEC's observer takes the nominal h(q, q_dot, heel) as known
uncertainty:               # the range the design must hold (optional; hydro design, margins)
  payload_factor: [0.5, 1.6]
  inertia_factor: [0.6, 1.5]     # keel only
  friction_factor: [0.5, 3.0]
controller: {controller_bandwidth: 6.0, pressure_bandwidth: 130.0, torque_filter_bandwidth: 25.0,
             nominal_inertia_ratio: 1.5, reference: generator,
             pressure_integral_bandwidth: 0.0,   # rad/s; 0: a P load-pressure loop
             nec_integral_bandwidth: 6.0,        # rad/s; law nec's integral; 0: eq. 51
             torque_rate_feedforward: 0.0,       # share of the demand's rate fed forward
             adrc_observer_bandwidth: 100.0}     # rad/s; the LESO of law adrc
    # torque_filter_bandwidth rad/s: the inner loop's demand filter (torque_loop), 0: off;
    # nominal_inertia_ratio: with an uncertainty: section, M0 = this x J at its lightest corner
tuning:                    # per law, what `hydro design` chose (optional; overrides the above)
  nec: {controller_bandwidth: 12.0, disturbance_intensity: 1.0e9}
  adrc: {controller_bandwidth: 6.0, adrc_observer_bandwidth: 100.0}
```

With an `uncertainty:` section the design rule applies: M0_j (`Scenario.nominal_inertias`)
is `controller.nominal_inertia_ratio` (default 1.5) times the M0_j of the lightest corner of
the declared range, so M0 M^-1 <= 1.5 at every corner (NEC's linearised loop turns unstable
near J/M0 = 0.43, `hydro margins`); a smaller M0 would leave the heavy corners' hydraulic
mode undamped. `hydro design` searches the ratio and the inner loop's bandwidth, then per law
the outer loop's and the observer's, and prints the margins at every corner and the
`tuning:` it chose (`robust.yaml`: the sweep's range); `Scenario.for_law` applies a law's
entry wherever that law is built offline (`closed_loop`, `batch`, `margins`; the ROS nodes
do not yet). Every section but `params`, `duration` and `trajectory` is optional. Unknown
keys and bad values are refused with a message naming them. Each joint's trajectory mapping
is checked in full by `hydro_controller.trajectory.make_trajectory`.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import system
from .durations import check_duration
from .mechanics import KEEL
from .parameters import ParameterError
from hydro_common.safe_yaml import load_yaml
from .sea import KNOT
from .sensors import HEEL_NOISE_DEG
from .system import DriveSystem

DEFAULT_IMPACT_RISE = 0.005  # s
SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

SECTIONS: dict[str, dict[str, tuple[type, Any, float, float]]] = {
    # section: key -> (type, default, low, high)
    "truth": {"payload_factor": (float, 1.0, 0.1, 10.0), "inertia_factor": (float, 1.0, 0.1, 10.0),
              "friction_factor": (float, 1.0, 0.0, 20.0), "stribeck": (bool, True, 0, 1),
              "hydro_damping_factor": (float, 1.0, 0.0, 20.0)},
    "heel": {"mean_deg": (float, 0.0, -45.0, 45.0), "amplitude_deg": (float, 0.0, 0.0, 45.0),
             "period": (float, 8.0, 0.5, 600.0), "phase_deg": (float, 0.0, -360.0, 360.0)},
    "heel_sensor": {"noise_deg": (float, HEEL_NOISE_DEG, 0.0, 10.0),
                    "bias_deg": (float, 0.0, -10.0, 10.0)},
    "noise": {"enabled": (bool, True, 0, 1), "seed": (int, 1, 0, 2 ** 31 - 1)},
    "observer": {"design": (str, "lqe", 0, 0), "observer_bandwidth": (float, 25.0, 0.1, 1000.0),
                 "disturbance_intensity": (float, 1e9, 1.0, 1e16),
                 "measure_speed": (bool, True, 0, 1), "known_bias": (bool, True, 0, 1)},
    "controller": {"controller_bandwidth": (float, 6.0, 0.1, 200.0),
                   "pressure_bandwidth": (float, 130.0, 1.0, 2000.0),
                   "torque_filter_bandwidth": (float, 25.0, 0.0, 10000.0),
                   "nominal_inertia_ratio": (float, 1.5, 0.1, 10.0),
                   "pressure_integral_bandwidth": (float, 0.0, 0.0, 200.0),
                   "adrc_observer_bandwidth": (float, 100.0, 1.0, 2000.0),
                   "nec_integral_bandwidth": (float, 6.0, 0.0, 200.0),
                   "torque_rate_feedforward": (float, 0.0, 0.0, 1.0),
                   "reference": (str, "generator", 0, 0)},
}
# what a key means, with its unit: the descriptions of the node parameters declared from it
DESCRIPTIONS = {
    ("observer", "design"): "observer gains: lqe (Kalman) | bandwidth (all poles at -omega_o)",
    ("observer", "observer_bandwidth"): "bandwidth design: pole location [rad/s]",
    ("observer", "disturbance_intensity"): "lqe design: random-walk intensity of n "
                                           "[(N*m)^2/s]",
    ("controller", "controller_bandwidth"): "closed-loop poles of the position loop at "
                                            "-omega_c [rad/s]",
    ("controller", "pressure_bandwidth"): "inner load-pressure loop bandwidth [rad/s]",
    ("controller", "pressure_integral_bandwidth"): "integral corner of the load-pressure loop "
                                                   "[rad/s]; 0: none",
    ("controller", "adrc_observer_bandwidth"): "law adrc: the LESO's poles at -omega_o [rad/s]",
    ("controller", "nec_integral_bandwidth"): "law nec: the pole of its integral of q_d - q, "
                                              "poles (s + omega_c)^2 (s + omega_i) [rad/s]; 0: "
                                              "none, eq. 51 as the paper has it",
    ("controller", "torque_rate_feedforward"): "share of the demand's rate fed forward in the "
                                               "load-pressure loop (its lag); 0: none",
}


def parameter_schema(section: str, key: str) -> tuple[tuple[type, Any, float, float], str]:
    """Return a section key's schema entry (type, default, low, high) and its description."""
    return SECTIONS[section][key], DESCRIPTIONS[(section, key)]


CHOICES = {("observer", "design"): ("lqe", "bandwidth"),
           ("controller", "reference"): ("generator", "observer")}
IMPACT_KEYS = {"time": (0.0, 1e6), "torque": (-1e7, 1e7), "duration": (1e-4, 1e6),
               "rise": (0.0, 10.0)}
# the `sea:` section (docs/sea.md) and its `waves:` and `roll:` mappings
SEA = {"boat_speed_kn": (float, 0.0, 0.0, 40.0), "leeway_deg": (float, 0.0, 0.0, 15.0),
       "leeway_heel_deg": (float, 2.0, 0.1, 30.0)}
SEA_WAVES = {"significant_height_m": (float, 0.0, 0.0, 15.0),
             "peak_period_s": (float, 8.0, 2.0, 25.0), "direction_deg": (float, 135.0, 0.0, 180.0),
             "peak_enhancement": (float, 3.3, 1.0, 7.0), "components": (int, 128, 16, 1000),
             "seed": (int, 1, 0, 2 ** 31 - 1)}
SEA_ROLL = {"amplitude_deg": (float, 0.0, 0.0, 30.0), "period_s": (float, 6.0, 1.0, 60.0)}
UNCERTAIN = ("payload_factor", "inertia_factor", "friction_factor")   # what `uncertainty:` ranges
TOP_LEVEL = {"params", "design_params", "duration", "control_period", "trajectory",
             "initial_angle_deg", "impacts", "description", "sea", "uncertainty", "tuning",
             *SECTIONS}
# what a law's entry in `tuning:` may set, and the section it overrides for that law
TUNABLE = {"controller_bandwidth": "controller", "adrc_observer_bandwidth": "controller",
           "pressure_integral_bandwidth": "controller", "nec_integral_bandwidth": "controller",
           "torque_rate_feedforward": "controller",
           "observer_bandwidth": "observer", "disturbance_intensity": "observer"}


class ScenarioError(ParameterError):
    """A scenario file that cannot be run; the message names the key."""


@dataclass
class Scenario:
    """
    A validated scenario.

    The nominal system the controllers know, the truth system the plant is, and everything else a
    run needs. Trajectories map each joint name to its mapping.
    """

    name: str
    nominal: DriveSystem              # what the controllers know (`design_params`, else `params`)
    truth: DriveSystem                # what the simulated system is
    duration: float                   # s
    control_period: float             # s
    trajectory: dict                  # joint name -> trajectory mapping (joint angles in degrees)
    # sailing heel: mean rad, amplitude rad, period s, phase rad (the crane: the ship's roll)
    heel: tuple[float, float, float, float]
    # start s, torque N*m (crane: force N), duration s, rise s
    impacts: list[tuple[float, float, float, float]]
    noise: bool
    seed: int
    initial_angles: np.ndarray | None = None   # rad per joint; None: where the trajectories start
    observer: dict = field(default_factory=dict)
    controller: dict = field(default_factory=dict)
    description: str = ""
    source: str = ""
    # the `truth:` section the truth plant was made with
    truth_factors: dict = field(default_factory=dict)
    # the heel IMU: noise std rad, bias rad (the noise is off when `noise` is)
    heel_sensor: tuple[float, float] = (math.radians(HEEL_NOISE_DEG), 0.0)
    # the `sea:` section in SI (`_sea`), None without one
    sea: dict | None = None
    # the `uncertainty:` section: factor -> (low, high); empty: none declared
    uncertainty: dict = field(default_factory=dict)
    # the `tuning:` section: law -> {key of TUNABLE: value}, what `hydro design` chose per law
    tuning: dict = field(default_factory=dict)
    # the `params` system the truth is scaled from, when `design_params` names another set than
    # the controllers' `nominal`; None: the same (so a scenario without it digests as before)
    plant: DriveSystem | None = None

    @property
    def plant_nominal(self) -> DriveSystem:
        """Return the `params` system before the `truth:` factors (the plant's unscaled set)."""
        return self.nominal if self.plant is None else self.plant

    @property
    def axes(self) -> int:
        return self.nominal.axes

    @property
    def joint_names(self) -> list[str]:
        return self.nominal.joint_names

    def with_truth(self, **factors) -> "Scenario":
        """
        Return the same scenario with some truth factors changed (payload_factor=1.4, ...).

        The nominal model, and so every controller and observer design, stays the same.
        """
        unknown = sorted(set(factors) - set(SECTIONS["truth"]))
        if unknown:
            raise ScenarioError(f"unknown truth factor(s) {', '.join(unknown)}; known: "
                                f"{', '.join(SECTIONS['truth'])}")
        merged = {**self.truth_factors, **factors}
        return dataclasses.replace(self, truth=self.plant_nominal.scaled(**merged),
                                   truth_factors=merged)

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.control_period))

    def _path_end(self, which: str) -> np.ndarray:
        ends = []
        for joint in self.nominal.joints:
            spec = self.trajectory[joint.name]
            if spec.get("kind") == "sine":
                deg = _degrees(spec.get("offset_deg", 0.0)) + (
                    _degrees(spec.get("amplitude_deg", 0.0)) if which == "end" else 0.0)
            else:
                deg = _degrees(spec.get(f"{which}_deg", spec.get("start_deg", 0.0)))
            ends.append(math.radians(deg))
        return np.array(ends)

    @property
    def start_angles(self) -> np.ndarray:
        """Return the start angles [rad]: `initial_angle_deg`, else each trajectory's start."""
        return (self._path_end("start") if self.initial_angles is None
                else np.array(self.initial_angles))

    @property
    def nominal_inertias(self) -> np.ndarray:
        """
        M0_j of eq. 22-24 [kg*m^2].

        The keel's nominal J; for the crane the mean diagonal of the nominal M(q) along the
        straight joint-space path from the start to the end angles. With an `uncertainty:`
        section, the design rule: `controller.nominal_inertia_ratio` times the smallest of these
        over the corners of the declared range.
        """
        start, end = self.start_angles, self._path_end("end")
        if not self.uncertainty:
            return self.nominal.mechanics.nominal_inertias(start, end)
        ratio = self.controller.get("nominal_inertia_ratio", 1.0)
        return ratio * np.min([system.mechanics.nominal_inertias(start, end)
                               for _, system in self.corners()], axis=0)

    def for_law(self, law: str) -> "Scenario":
        """
        Return the scenario with `law`'s entry of `tuning:` put into its sections.

        The bandwidths `hydro design` chose for that law (issue 16); the same scenario when
        the law has no entry.
        """
        entry = self.tuning.get(law)
        if not entry:
            return self
        parts: dict[str, Any] = {
            name: {**getattr(self, name), **{k: v for k, v in entry.items() if TUNABLE[k] == name}}
            for name in ("controller", "observer")}
        return dataclasses.replace(self, **parts, tuning={})

    def corners(self) -> list[tuple[dict, DriveSystem]]:
        """
        Return every corner of the declared `uncertainty:` range: (factors, system).

        The nominal model scaled by each combination of the ranges' ends (the Stribeck
        peak and fin damping as the nominal's); none without the section.
        """
        names = list(self.uncertainty)
        out = []
        for ends in itertools.product(*(self.uncertainty[n] for n in names)):
            factors: dict[str, Any] = dict(zip(names, map(float, ends)))
            out.append((factors, self.nominal.scaled(**factors)))
        return out


def _degrees(value: Any) -> float:
    """
    Return a trajectory angle for the start-angle guess.

    The trajectory builder checks it in full.
    """
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else 0.0


def _number(where: str, value: Any, kind: type, low: float, high: float) -> Any:
    if kind is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"'{where}' must be true or false, got {value!r}")
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ScenarioError(f"'{where}' must be a string, got {value!r}")
        return value
    # a quoted number ("0.2") is a string, refused as any other (safe_yaml reads 1e9 as a number)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"'{where}' must be a number, got {value!r}")
    if kind is int and float(value) != int(value):
        raise ScenarioError(f"'{where}' must be a whole number, got {value!r}")
    if not low <= value <= high:
        raise ScenarioError(f"'{where}' = {value:g} is out of range [{low:g}, {high:g}]")
    return kind(value)


def _section(doc: dict, name: str, schema: dict | None = None) -> dict:
    """Check the section `name` against `schema` (default: SECTIONS[name]), filling in defaults."""
    raw = doc.get(name) or {}
    if not isinstance(raw, dict):
        raise ScenarioError(f"'{name}' must be a mapping")
    schema = SECTIONS[name] if schema is None else schema
    unknown = sorted(set(raw) - set(schema))
    if unknown:
        raise ScenarioError(f"unknown key(s) {', '.join(f'{name}.{k}' for k in unknown)}; "
                            f"allowed: {', '.join(schema)}")
    out = {}
    for key, (kind, default, low, high) in schema.items():
        out[key] = _number(f"{name}.{key}", raw.get(key, default), kind, low, high)
        choices = CHOICES.get((name, key))
        if choices and out[key] not in choices:
            raise ScenarioError(f"'{name}.{key}' must be one of {', '.join(choices)}, got "
                                f"{out[key]!r}")
    return out


def _system_ref(doc: dict, key: str, base_dir: Path | None) -> str:
    """Return the system reference of `key` (params, design_params), beside the file if one."""
    ref = doc[key]
    if not isinstance(ref, str):
        raise ScenarioError(f"'{key}' must be a parameter set or arm name or path, got {ref!r}")
    if base_dir is not None and (base_dir / ref).is_file():
        ref = str(base_dir / ref)
    return ref


def _design_system(doc: dict, base_dir: Path | None, plant: DriveSystem) -> DriveSystem | None:
    """
    Return the `design_params` system, None without the key.

    It must have the plant's joints and mechanics (a design for another machine is refused).
    """
    if doc.get("design_params") is None:
        return None
    design = system.load(_system_ref(doc, "design_params", base_dir))
    if (design.joint_names != plant.joint_names
            or design.mechanics.kind != plant.mechanics.kind):
        raise ScenarioError(f"'design_params' {doc['design_params']!r} is a system with joints "
                            f"{', '.join(design.joint_names)}; 'params' has "
                            f"{', '.join(plant.joint_names)}: design from a set of the same "
                            "machine")
    return design


def _header(doc: dict, base_dir: Path | None) -> tuple[str, float, float]:
    """
    Return the keys, the system reference, duration and control period.

    The system reference is resolved beside the file when it names one.
    """
    if "arm" in doc and "params" not in doc:
        raise ScenarioError("'arm:' is now 'params:' (one key names the system, a drive set or an "
                            "arm)")
    unknown = sorted(set(doc) - TOP_LEVEL)
    if unknown:
        raise ScenarioError(f"unknown key(s) {', '.join(map(repr, unknown))}; allowed: "
                            f"{', '.join(sorted(TOP_LEVEL))}")
    for key in ("params", "duration", "trajectory"):
        if key not in doc:
            raise ScenarioError(f"missing key '{key}'")
    ref = _system_ref(doc, "params", base_dir)
    control_period = _number("control_period", doc.get("control_period", 0.001), float, 1e-4, 0.05)
    duration = check_duration("'duration'", doc["duration"], control_period)
    return ref, duration, control_period


def trajectory_specs(raw: Any, nominal: DriveSystem) -> dict:
    """Return the joint name -> trajectory mapping; one joint may give its mapping directly."""
    names = nominal.joint_names
    if isinstance(raw, dict) and "kind" in raw and len(names) == 1:
        raw = {names[0]: raw}
    if not isinstance(raw, dict) or sorted(raw) != sorted(names) \
            or not all(isinstance(v, dict) and "kind" in v for v in raw.values()):
        what = "a mapping with a 'kind'" if len(names) == 1 else \
            f"one trajectory mapping with a 'kind' for every joint ({', '.join(names)})"
        raise ScenarioError(f"'trajectory' must be {what}")
    return {name: dict(raw[name]) for name in names}


def _impacts(raw: Any, unit_key: str) -> list[tuple[float, float, float, float]]:
    if not isinstance(raw, list):
        raise ScenarioError(f"'impacts' must be a list of {{time, {unit_key}, duration[, rise]}}")
    keys = {"time": IMPACT_KEYS["time"], unit_key: IMPACT_KEYS["torque"],
            "duration": IMPACT_KEYS["duration"],
            "rise": IMPACT_KEYS["rise"]}
    out = []
    for i, imp in enumerate(raw):
        if not isinstance(imp, dict):
            raise ScenarioError(f"impacts[{i}] must be a mapping")
        bad = sorted(set(imp) - set(keys))
        if bad:
            hint = (f" (this system's impacts are a {unit_key})" if {"torque", "force"} & set(bad)
                    else "")
            raise ScenarioError(f"unknown key(s) {', '.join(f'impacts[{i}].{k}' for k in bad)}; "
                                f"allowed: {', '.join(keys)}{hint}")
        for key in ("time", unit_key, "duration"):
            if key not in imp:
                raise ScenarioError(f"impacts[{i}] needs '{key}'")
        vals = {k: _number(f"impacts[{i}].{k}",
                           imp.get(k, DEFAULT_IMPACT_RISE if k == "rise" else None), float, *r)
                for k, r in keys.items()}
        if 2 * vals["rise"] > vals["duration"]:
            raise ScenarioError(f"impacts[{i}].rise must be at most half the duration")
        out.append((vals["time"], vals[unit_key], vals["duration"], vals["rise"]))
    return out


def _initial_angles(raw: Any, nominal: DriveSystem) -> np.ndarray | None:
    if raw is None:
        return None
    names = nominal.joint_names
    if len(names) == 1 and not isinstance(raw, dict):
        raw = {names[0]: raw}
    if not isinstance(raw, dict) or set(raw) - set(names):
        raise ScenarioError(
            f"'initial_angle_deg' must be a number of degrees"
            f"{'' if len(names) == 1 else ' per joint (' + ', '.join(names) + ')'}")
    bound = 60.0 if len(names) == 1 else 180.0    # deg: the keel's cant; any crane joint angle
    out = []
    for joint in nominal.joints:
        deg = raw.get(joint.name)
        out.append(joint.zero_angle if deg is None else math.radians(
            _number(f"initial_angle_deg{'' if len(names) == 1 else '.' + joint.name}", deg, float,
                    -bound, bound)))
    return np.array(out)


def _sea(doc: dict, nominal: DriveSystem) -> dict | None:
    """
    Check the `sea:` section; return it in SI (m/s, rad, m, s) or None without one.

    The keel only, and only with a parameter set that has the keel's hydrodynamics.
    """
    raw = doc.get("sea")
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise ScenarioError("'sea' must be a mapping")
    if nominal.mechanics.kind != KEEL:
        raise ScenarioError("'sea' applies to the keel only: the crane's ship motion is its "
                            "'heel' section (the roll), and it has no fin or bulb in the water")
    drive = nominal.drives[0]
    if not drive.has_hydrodynamics:
        raise ScenarioError(f"'sea' needs the keel's hydrodynamics (fin_area, ... in the "
                            f"parameter set); {drive.name!r} has none")
    unknown = sorted(set(raw) - set(SEA) - {"waves", "roll"})
    if unknown:
        raise ScenarioError(f"unknown key(s) {', '.join(f'sea.{k}' for k in unknown)}; "
                            f"allowed: {', '.join([*SEA, 'waves', 'roll'])}")
    top = _section({"sea": {k: v for k, v in raw.items() if k in SEA}}, "sea", SEA)
    waves = _section({"sea.waves": raw.get("waves")}, "sea.waves", SEA_WAVES)
    roll = _section({"sea.roll": raw.get("roll")}, "sea.roll", SEA_ROLL)
    return {"boat_speed": top["boat_speed_kn"] * KNOT, "leeway": math.radians(top["leeway_deg"]),
            "leeway_heel": math.radians(top["leeway_heel_deg"]),
            "waves": {"significant_height": waves["significant_height_m"],
                      "peak_period": waves["peak_period_s"],
                      "direction": math.radians(waves["direction_deg"]),
                      "peak_enhancement": waves["peak_enhancement"],
                      "components": waves["components"], "seed": waves["seed"]},
            "roll": {"amplitude": math.radians(roll["amplitude_deg"]),
                     "period": roll["period_s"]}}


def _uncertainty(raw: Any, nominal: DriveSystem) -> dict:
    """Return the `uncertainty:` ranges, factor -> (low, high), checked against the truth's."""
    if raw is None:
        return {}
    applies = [k for k in UNCERTAIN if k in nominal.truth_factors]
    if not isinstance(raw, dict):
        raise ScenarioError(f"'uncertainty' must be a mapping of {', '.join(applies)} to "
                            f"[low, high]")
    unknown = sorted(set(raw) - set(applies))
    if unknown:
        raise ScenarioError(f"unknown key(s) {', '.join(f'uncertainty.{k}' for k in unknown)}; "
                            f"allowed for this system: {', '.join(applies)}")
    out = {}
    for key in applies:
        if key not in raw:
            continue
        pair = raw[key]
        if not isinstance(pair, list) or len(pair) != 2:
            raise ScenarioError(f"'uncertainty.{key}' must be [low, high], got {pair!r}")
        _, _, low, high = SECTIONS["truth"][key]
        lo, hi = (_number(f"uncertainty.{key}", v, float, low, high) for v in pair)
        if lo > hi:
            raise ScenarioError(f"'uncertainty.{key}' = [{lo:g}, {hi:g}]: low must be <= high")
        out[key] = (lo, hi)
    return out


def _tuning(raw: Any) -> dict:
    """Return the `tuning:` section, law -> {key: value}, each value checked as its section's."""
    if raw is None:
        return {}
    if not isinstance(raw, dict) or not all(isinstance(v, dict) for v in raw.values()):
        raise ScenarioError("'tuning' must map law names to mappings of "
                            f"{', '.join(TUNABLE)}")
    out: dict[str, dict[str, float]] = {}
    for law, entry in raw.items():
        unknown = sorted(set(entry) - set(TUNABLE))
        if unknown:
            raise ScenarioError(f"unknown key(s) {', '.join(f'tuning.{law}.{k}' for k in unknown)}"
                                f"; allowed: {', '.join(TUNABLE)}")
        out[str(law)] = {}
        for key, value in entry.items():
            kind, _, low, high = SECTIONS[TUNABLE[key]][key]
            out[str(law)][key] = _number(f"tuning.{law}.{key}", value, kind, low, high)
    return out


def parse(doc: Any, name: str = "scenario", base_dir: Path | None = None) -> Scenario:
    """Validate a parsed scenario document."""
    if not isinstance(doc, dict):
        raise ScenarioError("a scenario file must be a YAML mapping")
    ref, duration, control_period = _header(doc, base_dir)
    plant = system.load(ref)
    design = _design_system(doc, base_dir, plant)
    nominal = plant if design is None else design
    trajectory = trajectory_specs(doc["trajectory"], nominal)
    truth = _section(doc, "truth")
    heel = _section(doc, "heel")
    heel_sensor = _section(doc, "heel_sensor")
    noise = _section(doc, "noise")
    sea = _sea(doc, plant)
    impacts = _impacts(doc.get("impacts") or [], nominal.mechanics.impact_unit)
    initial = _initial_angles(doc.get("initial_angle_deg"), nominal)
    scenario = Scenario(name=name, nominal=nominal, truth=plant.scaled(**truth),
                        duration=duration,
                        control_period=control_period, trajectory=trajectory,
                        heel=(math.radians(heel["mean_deg"]), math.radians(heel["amplitude_deg"]),
                              heel["period"], math.radians(heel["phase_deg"])),
                        impacts=impacts, noise=noise["enabled"], seed=noise["seed"],
                        initial_angles=initial,
                        observer=_section(doc, "observer"), controller=_section(doc, "controller"),
                        description=str(doc.get("description", "")), truth_factors=dict(truth),
                        heel_sensor=(math.radians(heel_sensor["noise_deg"]),
                                     math.radians(heel_sensor["bias_deg"])),
                        sea=sea,
                        uncertainty=_uncertainty(doc.get("uncertainty"), nominal),
                        tuning=_tuning(doc.get("tuning")),
                        plant=None if design is None else plant)
    if nominal.axes > 1:
        for joint in nominal.joints:
            spec = scenario.trajectory[joint.name]
            for key in ("start_deg", "end_deg", "offset_deg"):
                if (key in spec and isinstance(spec[key], (int, float))
                        and not isinstance(spec[key], bool)):
                    angle = math.radians(spec[key])
                    if not joint.lower < angle < joint.upper:
                        raise ScenarioError(
                            f"trajectory.{joint.name}.{key} = {spec[key]:g} deg is outside the "
                            f"joint's range ({math.degrees(joint.lower):g} to "
                            f"{math.degrees(joint.upper):g} deg)")
    return scenario


def load(path: str | Path) -> Scenario:
    """Load and validate a scenario file; errors name the file and the key."""
    path = Path(path)
    try:
        doc = load_yaml(path, "scenario file")
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario file {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"scenario file {path} is not valid YAML: {exc}") from None
    try:
        scenario = parse(doc, name=path.stem, base_dir=path.parent)
    except ParameterError as exc:
        raise ScenarioError(f"{path}: {exc}") from None
    scenario.source = str(path)
    return scenario


def available() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def resolve(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name (``mismatch``) or any scenario file by path."""
    path = Path(name_or_path)
    if not path.exists() and not path.suffix:
        path = SCENARIO_DIR / f"{name_or_path}.yaml"
        if not path.exists():
            raise ScenarioError(f"no scenario named {str(name_or_path)!r}; shipped: "
                                f"{', '.join(available())} (or give a path)")
    return load(path)
