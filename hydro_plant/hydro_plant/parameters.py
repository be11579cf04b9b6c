"""
Physical parameter sets of the hydrostatic drive, loaded from YAML and validated.

A parameter file lists every key of `SCHEMA` exactly once as
``key: {value: ..., unit: ..., source: ...}``, and the keel's hydrodynamics (`HYDRODYNAMICS`,
what a scenario's ``sea:`` needs) all or none. Values are SI; the unit string must
equal the schema's so that a file written in bar or litres is refused instead of
silently misread. Loading refuses unknown keys, missing keys, wrong units and values
outside the physically meaningful range, naming the key and the range.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, Mapping

import yaml

from hydro_common.errors import ParameterError
from hydro_common.safe_yaml import load_yaml

PARAMS_DIR = Path(__file__).resolve().parent / "params"


@dataclass(frozen=True)
class Spec:
    unit: str
    low: float
    high: float
    doc: str


# key: (unit, lowest allowed, highest allowed, meaning). Bounds are inclusive.
SCHEMA: dict[str, Spec] = {
    # --- mechanics of keel and bulb
    "keel_mass": Spec("kg", 1.0, 1e5, "mass of fin and bulb"),
    "cg_distance": Spec("m", 0.01, 20.0, "pivot to centre of mass of fin and bulb"),
    "bulb_arm": Spec("m", 0.01, 20.0, "pivot to bulb centre, for the position error (eq. 59)"),
    "inertia": Spec("kg*m^2", 1e-3, 1e7,
                    "moment of inertia about the pivot, added water mass included"),
    "gravity": Spec("m/s^2", 9.0, 10.0, "gravitational acceleration"),
    "cant_limit": Spec("rad", 0.05, 1.5, "cant angle of the mechanical end stops (symmetric)"),
    "end_stop_stiffness": Spec("N*m/rad", 1e2, 1e11, "contact stiffness of the end stops"),
    "end_stop_damping": Spec("N*m*s/rad", 0.0, 1e10, "contact damping of the end stops"),
    "coulomb_friction_positive": Spec("N*m", 0.0, 1e6,
                                      "Coulomb friction level for positive speed (paper f2)"),
    "coulomb_friction_negative": Spec("N*m", 0.0, 1e6,
                                      "Coulomb friction level for negative speed (paper f3)"),
    "static_friction": Spec("N*m", 0.0, 1e6,
                            "breakaway (Stribeck peak) friction, >= Coulomb levels"),
    "stribeck_velocity": Spec("rad/s", 1e-6, 10.0,
                              "speed over which friction falls from static to Coulomb"),
    "viscous_friction": Spec("N*m*s/rad", 0.0, 1e8, "viscous friction coefficient"),
    "friction_smoothing_velocity": Spec("rad/s", 1e-7, 1.0,
                                        "tanh width that makes friction smooth at zero speed"),
    "hydro_damping": Spec("N*m*s^2/rad^2", 0.0, 1e9,
                          "quadratic hydrodynamic damping of fin and bulb"),
    # --- rotary motor and chambers
    "displacement": Spec("m^3/rad", 1e-8, 1.0, "rotary motor displacement D_m"),
    "chamber_volume_a": Spec("m^3", 1e-7, 10.0, "volume of chamber A with its line at zero angle"),
    "chamber_volume_b": Spec("m^3", 1e-7, 10.0, "volume of chamber B with its line at zero angle"),
    "oil_bulk_modulus": Spec("Pa", 1e8, 3e9,
                             "bulk modulus of air-free oil (hose compliance included)"),
    "air_fraction": Spec("1", 0.0, 0.2,
                         "volume fraction of entrained air at atmospheric pressure"),
    "polytropic_index": Spec("1", 1.0, 1.4, "polytropic index of the entrained air"),
    "atmospheric_pressure": Spec("Pa", 5e4, 1.2e5,
                                 "absolute pressure that gauge pressures refer to"),
    "oil_density": Spec("kg/m^3", 700.0, 1100.0, "oil density"),
    "internal_leakage": Spec("m^3/(s*Pa)", 0.0, 1e-9, "cross-port leakage coefficient C_i"),
    "external_leakage": Spec("m^3/(s*Pa)", 0.0, 1e-9,
                             "leakage coefficient to drain C_e, each chamber"),
    # --- supply, valve, relief
    "supply_pressure": Spec("Pa", 1e6, 5e7, "supply pressure p_S (gauge)"),
    "tank_pressure": Spec("Pa", 0.0, 2e6, "tank / return pressure p_T (gauge)"),
    "relief_pressure": Spec("Pa", 1e6, 6e7, "cracking pressure of each port relief valve"),
    "relief_override": Spec("Pa", 1e4, 1e7,
                            "pressure rise over cracking at the relief valve's full flow"),
    "relief_full_flow": Spec("m^3/s", 1e-7, 1.0,
                             "relief valve flow at cracking pressure plus override"),
    "makeup_conductance": Spec("m^3/(s*Pa)", 0.0, 1e-6,
                               "anti-cavitation check valve conductance from tank"),
    "valve_rated_flow": Spec("m^3/s", 1e-7, 1.0, "servo valve rated flow at full opening"),
    "valve_rated_pressure_drop": Spec("Pa", 1e5, 3e7,
                                      "total valve pressure drop at rated flow (both lands)"),
    "valve_underlap": Spec("1", 0.0, 0.2, "land underlap as a fraction of spool travel"),
    "valve_laminar_pressure": Spec("Pa", 1e2, 1e6,
                                   "pressure drop below which orifice flow turns laminar"),
    "spool_natural_frequency": Spec("rad/s", 10.0, 2000.0, "second-order spool bandwidth omega_v"),
    "spool_damping_ratio": Spec("1", 0.1, 2.0, "spool damping ratio zeta_v"),
    "spool_gain": Spec("1/V", 1e-3, 10.0, "spool position per input volt k_u"),
    "input_voltage_limit": Spec("V", 0.1, 100.0, "valve input voltage saturation"),
    # --- sensors: noise standard deviation and quantisation step
    "angle_noise": Spec("rad", 0.0, 0.1, "encoder noise (std)"),
    "angle_resolution": Spec("rad", 0.0, 0.1, "encoder quantisation step"),
    "speed_noise": Spec("rad/s", 0.0, 1.0, "speed sensor noise (std)"),
    "speed_resolution": Spec("rad/s", 0.0, 1.0, "speed sensor quantisation step"),
    "pressure_noise": Spec("Pa", 0.0, 1e6, "pressure transducer noise (std)"),
    "pressure_resolution": Spec("Pa", 0.0, 1e6, "pressure transducer quantisation step"),
    "flow_noise": Spec("m^3/s", 0.0, 1e-2, "flow meter noise (std)"),
    "flow_resolution": Spec("m^3/s", 0.0, 1e-2, "flow meter quantisation step"),
    "spool_noise": Spec("1", 0.0, 0.1, "spool position sensor noise (std)"),
    "spool_resolution": Spec("1", 0.0, 0.1, "spool position quantisation step"),
}
# The keel in the sea (docs/sea.md): all or none in a set; a scenario's `sea:` needs them.
HYDRODYNAMICS: dict[str, Spec] = {
    "water_density": Spec("kg/m^3", 990.0, 1050.0, "density of the water the keel is in"),
    "pivot_depth": Spec("m", 0.0, 10.0, "depth of the cant pivot below the still waterline"),
    "fin_area": Spec("m^2", 0.0, 100.0, "lateral (planform) area of the fin"),
    "fin_lift_slope": Spec("1/rad", 0.0, 6.3, "lift curve slope dC_L/d alpha of the fin"),
    "fin_centre_of_effort": Spec("m", 0.01, 20.0,
                                 "pivot to the fin's centre of effort, along its span"),
    "bulb_lift_area": Spec("m^2", 0.0, 50.0, "reference (planform) area of the bulb's lift"),
    "bulb_lift_slope": Spec("1/rad", 0.0, 6.3, "lift curve slope of the bulb on that area"),
    "bulb_volume": Spec("m^3", 0.0, 20.0, "displaced volume of the bulb"),
    "bulb_added_mass_coefficient": Spec("1", 0.0, 5.0,
                                        "lateral added mass of the bulb / its displaced mass"),
}


@dataclass(frozen=True)
class PlantParameters:
    """One validated parameter set; every field is SI (see `SCHEMA` for units)."""

    name: str
    keel_mass: float
    cg_distance: float
    bulb_arm: float
    inertia: float
    gravity: float
    cant_limit: float
    end_stop_stiffness: float
    end_stop_damping: float
    coulomb_friction_positive: float
    coulomb_friction_negative: float
    static_friction: float
    stribeck_velocity: float
    viscous_friction: float
    friction_smoothing_velocity: float
    hydro_damping: float
    displacement: float
    chamber_volume_a: float
    chamber_volume_b: float
    oil_bulk_modulus: float
    air_fraction: float
    polytropic_index: float
    atmospheric_pressure: float
    oil_density: float
    internal_leakage: float
    external_leakage: float
    supply_pressure: float
    tank_pressure: float
    relief_pressure: float
    relief_override: float
    relief_full_flow: float
    makeup_conductance: float
    valve_rated_flow: float
    valve_rated_pressure_drop: float
    valve_underlap: float
    valve_laminar_pressure: float
    spool_natural_frequency: float
    spool_damping_ratio: float
    spool_gain: float
    input_voltage_limit: float
    angle_noise: float
    angle_resolution: float
    speed_noise: float
    speed_resolution: float
    pressure_noise: float
    pressure_resolution: float
    flow_noise: float
    flow_resolution: float
    spool_noise: float
    spool_resolution: float
    # the keel in the sea (HYDRODYNAMICS): all None for a set without them
    water_density: float | None = None
    pivot_depth: float | None = None
    fin_area: float | None = None
    fin_lift_slope: float | None = None
    fin_centre_of_effort: float | None = None
    bulb_lift_area: float | None = None
    bulb_lift_slope: float | None = None
    bulb_volume: float | None = None
    bulb_added_mass_coefficient: float | None = None

    @property
    def has_hydrodynamics(self) -> bool:
        """Whether the set carries the keel's hydrodynamics (what `sea:` needs)."""
        return self.fin_area is not None

    @property
    def gravity_moment(self) -> float:
        """Return m g l [N*m]: the gravity torque of the keel at 90 degrees."""
        return self.keel_mass * self.gravity * self.cg_distance

    def volume_a(self, angle: float) -> float:
        """V_A(q) = V_A0 + D_m q [m^3] (eq. 57)."""
        return self.chamber_volume_a + self.displacement * angle

    def volume_b(self, angle: float) -> float:
        """V_B(q) = V_B0 - D_m q [m^3] (eq. 58)."""
        return self.chamber_volume_b - self.displacement * angle

    def with_changes(self, **changes: float) -> "PlantParameters":
        """Return a copy with some values replaced, validated like a loaded file."""
        merged = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "name"}
        merged.update(changes)
        return from_values(merged, name=self.name)


def check_number(where: str, value: Any, unit: str, low: float, high: float,
                 meaning: str = "") -> float:
    """`value` as a float in [low, high] `unit`; ParameterError starting with `where` otherwise."""
    # a quoted number ("7000.0") is a string, refused (safe_yaml reads 1.0e6 as a number)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{where} must be a number in {unit}, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or not low <= value <= high:
        raise ParameterError(f"{where} = {value:g} {unit} is out of range [{low:g}, {high:g}] "
                             f"{unit}"
                             + (f" ({meaning})" if meaning else ""))
    return value


def _check_value(key: str, value: Any) -> float:
    spec = SCHEMA.get(key) or HYDRODYNAMICS[key]
    return check_number(f"parameter '{key}'", value, spec.unit, spec.low, spec.high, spec.doc)


def entry_value(where: str, entry: Any, unit: str) -> Any:
    """
    Return the value of a ``{value, unit, source}`` entry of a parameter file.

    Its shape, its unit (which must be the SI `unit`) and its source are checked first; messages
    start with `where`.
    """
    if (not isinstance(entry, dict) or set(entry) - {"value", "unit", "source"}
            or "value" not in entry):
        raise ParameterError(f"{where} must be a mapping with 'value', 'unit' and 'source'")
    if entry.get("unit") != unit:
        raise ParameterError(f"{where} has unit {entry.get('unit')!r}; expected {unit!r} (SI)")
    if not str(entry.get("source", "")).strip():
        raise ParameterError(f"{where} has no 'source': say where the value comes from")
    return entry["value"]


def _check_consistency(v: Mapping[str, float]) -> None:
    def need(cond: bool, msg: str) -> None:
        if not cond:
            raise ParameterError(msg)

    need(v["static_friction"] >= max(v["coulomb_friction_positive"],
                                     v["coulomb_friction_negative"]),
         "parameter 'static_friction' must be >= both Coulomb friction levels")
    need(v["supply_pressure"] > v["tank_pressure"],
         "parameter 'supply_pressure' must exceed 'tank_pressure'")
    need(v["relief_pressure"] > v["supply_pressure"],
         "parameter 'relief_pressure' must exceed 'supply_pressure' (the relief must not open in "
         "normal use)")
    need(v["valve_rated_pressure_drop"] < v["supply_pressure"] - v["tank_pressure"],
         "parameter 'valve_rated_pressure_drop' must be below supply minus tank pressure")
    for side in ("a", "b"):
        v_min = v[f"chamber_volume_{side}"] - v["displacement"] * v["cant_limit"] * 1.05
        need(v_min > 0.0,
             f"parameter 'chamber_volume_{side}' is too small: chamber {side.upper()} would have "
             f"no volume left at the cant limit (V0 - D_m*cant_limit = {v_min:g} m^3)")


def from_values(values: Mapping[str, Any], name: str = "custom") -> PlantParameters:
    """Validate a plain mapping of SI values (no units) into `PlantParameters`."""
    unknown = sorted(set(values) - set(SCHEMA) - set(HYDRODYNAMICS))
    if unknown:
        raise ParameterError(f"unknown parameter(s) {', '.join(map(repr, unknown))}; "
                             f"known: {', '.join([*SCHEMA, *HYDRODYNAMICS])}")
    missing = [k for k in SCHEMA if k not in values]
    if missing:
        raise ParameterError(f"missing parameter(s) {', '.join(map(repr, missing))}")
    hydro = [k for k in HYDRODYNAMICS if values.get(k) is not None]
    if hydro and len(hydro) < len(HYDRODYNAMICS):
        absent = [k for k in HYDRODYNAMICS if k not in hydro]
        raise ParameterError(f"missing parameter(s) {', '.join(map(repr, absent))}: the keel's "
                             "hydrodynamics are all or none")
    checked = {k: _check_value(k, values[k]) for k in [*SCHEMA, *hydro]}
    _check_consistency(checked)
    return PlantParameters(name=name, **checked)


def parse(document: Any, name: str = "custom") -> PlantParameters:
    """Validate a parsed parameter YAML document (``parameters: {key: {value, unit, source}}``)."""
    if not isinstance(document, dict) or not isinstance(document.get("parameters"), dict):
        raise ParameterError("a parameter file needs a top-level mapping 'parameters:'")
    extra = sorted(set(document) - {"name", "description", "parameters"})
    if extra:
        raise ParameterError(f"unknown top-level key(s) {', '.join(map(repr, extra))} in "
                             "parameter file")
    values: dict[str, Any] = {}
    for key, entry in document["parameters"].items():
        spec = SCHEMA.get(key) or HYDRODYNAMICS.get(key)
        if spec is None:
            values[key] = None  # reported as unknown by from_values
            continue
        values[key] = entry_value(f"parameter '{key}'", entry, spec.unit)
    return from_values(values, name=str(document.get("name", name)))


def available() -> list[str]:
    """Names of the shipped parameter sets."""
    return sorted(p.stem for p in PARAMS_DIR.glob("*.yaml"))


def load(name_or_path: str | Path) -> PlantParameters:
    """Load a shipped parameter set by name (``keel_vo70``) or a YAML file by path."""
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        path = PARAMS_DIR / f"{name_or_path}.yaml"
        if not path.exists():
            raise ParameterError(f"no parameter set named {str(name_or_path)!r}; shipped: "
                                 f"{', '.join(available())}")

    try:
        document = load_yaml(path, "parameter file")
    except OSError as exc:
        raise ParameterError(f"cannot read parameter file {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ParameterError(f"parameter file {path} is not valid YAML: {exc}") from None
    try:
        return parse(document, name=path.stem)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None


def scaled(params: PlantParameters, *, payload_factor: float = 1.0, inertia_factor: float = 1.0,
           friction_factor: float = 1.0, stribeck: bool = True,
           hydro_damping_factor: float = 1.0) -> PlantParameters:
    """
    Return the truth plant of a mismatch scenario: nominal parameters with factors applied.

    ``payload_factor`` scales the keel mass (and so the gravity moment and the point-mass
    share of the inertia); ``inertia_factor`` scales the inertia on top; ``friction_factor``
    scales every friction level; ``stribeck=False`` removes the static peak.
    """
    p = params
    inertia = p.inertia * (1.0 + (payload_factor - 1.0) * p.keel_mass * p.cg_distance ** 2
                           / p.inertia)
    coulomb_pos = p.coulomb_friction_positive * friction_factor
    coulomb_neg = p.coulomb_friction_negative * friction_factor
    static = p.static_friction * friction_factor if stribeck else max(coulomb_pos, coulomb_neg)
    return replace(p, keel_mass=p.keel_mass * payload_factor, inertia=inertia * inertia_factor,
                   coulomb_friction_positive=coulomb_pos, coulomb_friction_negative=coulomb_neg,
                   static_friction=static, viscous_friction=p.viscous_friction * friction_factor,
                   hydro_damping=p.hydro_damping * hydro_damping_factor)
