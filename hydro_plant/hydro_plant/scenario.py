"""Scenario files: what a run simulates, validated key by key.

```yaml
params: keel_vo70          # parameter set name, or a path
duration: 8.0              # s
control_period: 0.001      # s
trajectory: {kind: tack, start_deg: 30, end_deg: -30, start_time: 0.5, move_time: 8.0}
truth:                     # how the simulated keel differs from the nominal model
  payload_factor: 1.0      # bulb mass x
  inertia_factor: 1.0
  friction_factor: 1.0     # every friction level x
  stribeck: true
  hydro_damping_factor: 1.0
heel: {mean_deg: 0.0, amplitude_deg: 0.0, period: 8.0}
impacts: [{time: 0.15, torque: 40000.0, duration: 0.05}]   # N*m, s; optional rise (s)
noise: {enabled: true, seed: 1}
observer: {design: lqe, observer_bandwidth: 25.0, disturbance_intensity: 1.0e9, measure_speed: true}
controller: {controller_bandwidth: 6.0, pressure_bandwidth: 150.0, reference: generator}
```

Every section but `params`, `duration` and `trajectory` is optional. Unknown keys and
bad values are refused with a message naming them. The trajectory mapping is checked
in full by `hydro_controller.trajectory.make_trajectory`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from . import parameters
from .durations import check_duration
from .parameters import ParameterError, PlantParameters
from .safe_yaml import load_yaml

DEFAULT_IMPACT_RISE = 0.005  # s
SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

SECTIONS: dict[str, dict[str, tuple[type, Any, float, float]]] = {
    # section: key -> (type, default, low, high)
    "truth": {"payload_factor": (float, 1.0, 0.1, 10.0), "inertia_factor": (float, 1.0, 0.1, 10.0),
              "friction_factor": (float, 1.0, 0.0, 20.0), "stribeck": (bool, True, 0, 1),
              "hydro_damping_factor": (float, 1.0, 0.0, 20.0)},
    "heel": {"mean_deg": (float, 0.0, -45.0, 45.0), "amplitude_deg": (float, 0.0, 0.0, 45.0),
             "period": (float, 8.0, 0.5, 600.0)},
    "noise": {"enabled": (bool, True, 0, 1), "seed": (int, 1, 0, 2 ** 31 - 1)},
    "observer": {"design": (str, "lqe", 0, 0), "observer_bandwidth": (float, 25.0, 0.1, 1000.0),
                 "disturbance_intensity": (float, 1e9, 1.0, 1e16), "measure_speed": (bool, True, 0, 1)},
    "controller": {"controller_bandwidth": (float, 6.0, 0.1, 200.0), "pressure_bandwidth": (float, 150.0, 1.0, 2000.0),
                   "reference": (str, "generator", 0, 0)},
}
CHOICES = {("observer", "design"): ("lqe", "bandwidth"), ("controller", "reference"): ("generator", "observer")}
IMPACT_KEYS = {"time": (0.0, 1e6), "torque": (-1e7, 1e7), "duration": (1e-4, 1e6), "rise": (0.0, 10.0)}
TOP_LEVEL = {"params", "duration", "control_period", "trajectory", "initial_angle_deg", "impacts", "description",
             *SECTIONS}


class ScenarioError(ParameterError):
    """A scenario file that cannot be run; the message names the key."""


@dataclass
class Scenario:
    name: str
    nominal: PlantParameters          # what the controllers know
    truth: PlantParameters            # what the simulated keel is
    duration: float                   # s
    control_period: float             # s
    trajectory: dict                  # the trajectory mapping (angles in degrees)
    heel: tuple[float, float, float]  # mean rad, amplitude rad, period s
    impacts: list[tuple[float, float, float, float]]   # start s, torque N*m, duration s, rise s
    noise: bool
    seed: int
    initial_angle: float | None       # rad; None: the trajectory's start
    observer: dict = field(default_factory=dict)
    controller: dict = field(default_factory=dict)
    description: str = ""
    source: str = ""
    truth_factors: dict = field(default_factory=dict)   # the `truth:` section the truth plant was made with

    def with_truth(self, **factors) -> "Scenario":
        """The same scenario with some truth factors changed (payload_factor=1.4, ...); the
        nominal model, and so every controller and observer design, stays the same."""
        import dataclasses

        unknown = sorted(set(factors) - set(SECTIONS["truth"]))
        if unknown:
            raise ScenarioError(f"unknown truth factor(s) {', '.join(unknown)}; known: {', '.join(SECTIONS['truth'])}")
        merged = {**self.truth_factors, **factors}
        return dataclasses.replace(self, truth=parameters.scaled(self.nominal, **merged), truth_factors=merged)

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.control_period))

    @property
    def start_angle(self) -> float:
        """Initial cant angle [rad]: `initial_angle_deg`, else where the trajectory starts."""
        if self.initial_angle is not None:
            return self.initial_angle
        start = self.trajectory.get("offset_deg" if self.trajectory.get("kind") == "sine" else "start_deg", 0.0)
        return math.radians(float(start)) if isinstance(start, (int, float)) else 0.0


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
    """The section `name` checked against `schema` (default: SECTIONS[name]), defaults filled in."""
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
            raise ScenarioError(f"'{name}.{key}' must be one of {', '.join(choices)}, got {out[key]!r}")
    return out


def _common(doc: dict, top_level: set, ref_key: str, what: str, base_dir: Path | None) -> tuple[str, float, float]:
    """What every scenario kind checks first: its keys, the reference to its parameter set
    (`ref_key`, resolved beside the file when it names one), duration and control period."""
    unknown = sorted(set(doc) - top_level)
    if unknown:
        raise ScenarioError(f"unknown key(s) {', '.join(map(repr, unknown))}; allowed: {', '.join(sorted(top_level))}")
    for key in (ref_key, "duration", "trajectory"):
        if key not in doc:
            raise ScenarioError(f"missing key '{key}'")
    ref = doc[ref_key]
    if not isinstance(ref, str):
        raise ScenarioError(f"'{ref_key}' must be {what} name or path, got {ref!r}")
    if base_dir is not None and (base_dir / ref).is_file():
        ref = str(base_dir / ref)
    control_period = _number("control_period", doc.get("control_period", 0.001), float, 1e-4, 0.05)
    duration = check_duration("'duration'", doc["duration"], control_period)
    return ref, duration, control_period


def parse(doc: Any, name: str = "scenario", base_dir: Path | None = None) -> Scenario:
    """Validate a parsed scenario document."""
    if not isinstance(doc, dict):
        raise ScenarioError("a scenario file must be a YAML mapping")
    params_ref, duration, control_period = _common(doc, TOP_LEVEL, "params", "a parameter set", base_dir)
    nominal = parameters.load(params_ref)
    if not isinstance(doc["trajectory"], dict) or "kind" not in doc["trajectory"]:
        raise ScenarioError("'trajectory' must be a mapping with a 'kind'")
    truth = _section(doc, "truth")
    heel = _section(doc, "heel")
    noise = _section(doc, "noise")
    impacts = []
    raw_impacts = doc.get("impacts") or []
    if not isinstance(raw_impacts, list):
        raise ScenarioError("'impacts' must be a list of {time, torque, duration[, rise]}")
    for i, imp in enumerate(raw_impacts):
        if not isinstance(imp, dict):
            raise ScenarioError(f"impacts[{i}] must be a mapping")
        bad = sorted(set(imp) - set(IMPACT_KEYS))
        if bad:
            raise ScenarioError(f"unknown key(s) {', '.join(f'impacts[{i}].{k}' for k in bad)}; "
                                f"allowed: {', '.join(IMPACT_KEYS)}")
        for key in ("time", "torque", "duration"):
            if key not in imp:
                raise ScenarioError(f"impacts[{i}] needs '{key}'")
        vals = {k: _number(f"impacts[{i}].{k}", imp.get(k, DEFAULT_IMPACT_RISE if k == "rise" else None), float, *r)
                for k, r in IMPACT_KEYS.items()}
        if 2 * vals["rise"] > vals["duration"]:
            raise ScenarioError(f"impacts[{i}].rise must be at most half the duration")
        impacts.append((vals["time"], vals["torque"], vals["duration"], vals["rise"]))
    initial = doc.get("initial_angle_deg")
    initial_angle = None if initial is None else math.radians(_number("initial_angle_deg", initial, float, -60, 60))
    true_params = parameters.scaled(nominal, **truth)
    description = doc.get("description", "")
    return Scenario(name=name, nominal=nominal, truth=true_params, duration=duration, control_period=control_period,
                    trajectory=dict(doc["trajectory"]),
                    heel=(math.radians(heel["mean_deg"]), math.radians(heel["amplitude_deg"]), heel["period"]),
                    impacts=impacts, noise=noise["enabled"], seed=noise["seed"], initial_angle=initial_angle,
                    observer=_section(doc, "observer"), controller=_section(doc, "controller"),
                    description=str(description), truth_factors=dict(truth))


def load(path: str | Path) -> Scenario:
    """Load and validate a scenario file; errors name the file and the key. A file with
    ``arm:`` instead of ``params:`` is a several-axis scenario (`arm_scenario.ArmScenario`)."""
    path = Path(path)
    try:
        doc = load_yaml(path, "scenario file")
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario file {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"scenario file {path} is not valid YAML: {exc}") from None
    try:
        if isinstance(doc, dict) and "arm" in doc:      # several coupled axes
            from .arm_scenario import parse as parse_arm

            scenario = parse_arm(doc, name=path.stem, base_dir=path.parent)
        else:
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
            raise ScenarioError(f"no scenario named {str(name_or_path)!r}; shipped: {', '.join(available())} "
                                f"(or give a path)")
    return load(path)


def resolve_one_axis(name_or_path: str | Path, user: str) -> Scenario:
    """`resolve`, refusing a several-axis scenario: `user` (a node, a command) runs one axis."""
    scenario = resolve(name_or_path)
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"scenario {scenario.name!r} has {scenario.axes} axes ({', '.join(scenario.nominal.joint_names)}); "
                            f"{user} takes one-axis scenarios only")
    return scenario


def resolve_arm(name_or_path: str | Path, one_axis_node: str):
    """`resolve`, refusing a one-axis scenario (an arm node needs `arm:`); `one_axis_node` is
    the node that runs it instead."""
    from .arm_scenario import ArmScenario

    scenario = resolve(name_or_path)
    if not isinstance(scenario, ArmScenario):
        raise ScenarioError(f"scenario {scenario.name!r} has one axis: run it with the {one_axis_node} node")
    return scenario
