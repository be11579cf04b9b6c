"""
Write an identified keel in the parameter-file schema (`hydro identify --out`).

Every key of the nominal set with its unit; the identified ones with the source
"identified from ORIGIN, VALUE +/- CI UNIT (95 %); excitation: ...", the others the nominal
file's value and source. m g l is written as the keel mass at the nominal cg_distance, the land
coefficient as `valve_rated_flow` at the nominal rated drop (`identification._schema_values`).
The crane's arm file is `arm_identification.arm_document`.
"""
from __future__ import annotations

from typing import Mapping

from .joint import JointIdentification
from ..parameters import SCHEMA, ParameterError, PlantParameters

# schema key -> the estimate that sets it (its interval is quoted in the source)
SOURCES = {"inertia": "inertia", "keel_mass": "gravity_moment",
           "coulomb_friction_positive": "coulomb_friction_positive",
           "coulomb_friction_negative": "coulomb_friction_negative",
           "static_friction": "static_friction", "stribeck_velocity": "stribeck_velocity",
           "viscous_friction": "viscous_friction",
           "valve_rated_flow": "valve_flow_coefficient",
           "oil_bulk_modulus": "oil_bulk_modulus",
           "internal_leakage": "internal_leakage", "external_leakage": "external_leakage"}


def source_text(key: str, ident: JointIdentification, origin: str) -> str | None:
    """Return the `source` of an identified key ("identified from BAG, +/-CI"), None if nominal."""
    e = ident.estimates[SOURCES[key]] if key in SOURCES else None
    if e is None or not e.excited:
        return None
    text = f"identified from {origin}, {e.value:.5g} +/- {e.ci95:.2g} {e.unit} (95 %)"
    if key == "keel_mass":
        text += " as m g l; the mass at the nominal cg_distance"
    elif key == "valve_rated_flow":
        text += " land coefficient, at the nominal rated pressure drop"
    elif key == "oil_bulk_modulus":
        beta = ident.estimates["effective_bulk_modulus"]
        text += (f" with the nominal entrained air (effective {beta.value:.4g} Pa at "
                 f"{ident.fit['mean_chamber_pressure_Pa'] / 1e5:.0f} bar)")
    return f"{text}; excitation: {e.excitation}"


def parameter_document(drive: PlantParameters, ident: JointIdentification, origin: str,
                       nominal_document: Mapping | None = None, name: str = "identified") -> dict:
    """
    Return the identified parameter set as a parameter file document (`parameters.parse`).

    Every key of the nominal `drive` with its unit; identified keys with their value and the
    source "identified from ORIGIN, +/-CI"; the others the nominal value with the nominal file's
    source (`nominal_document`, when given).
    """
    from ..parameters import HYDRODYNAMICS

    sources = ((nominal_document or {}).get("parameters") or {})
    entries = {}
    for key, spec in [*SCHEMA.items(), *HYDRODYNAMICS.items()]:
        value = getattr(drive, key)
        if value is None:
            continue
        source = source_text(key, ident, origin)
        if source is not None:
            value = ident.values[key]
        else:
            nominal_source = (sources.get(key) or {}).get("source") if isinstance(
                sources.get(key), dict) else None
            source = f"nominal {drive.name}" + (f": {nominal_source}" if nominal_source else "")
        entries[key] = {"value": float(value), "unit": spec.unit, "source": source}
    return {"name": name,
            "description": f"identified from {origin} (hydro identify) on the nominal set "
                           f"{drive.name}", "parameters": entries}


def check_document(document: dict) -> PlantParameters:
    """Validate an identified document as `--params` loads it (ParameterError otherwise)."""
    from ..parameters import parse

    try:
        return parse(document, name=str(document.get("name", "identified")))
    except ParameterError as exc:
        raise ParameterError(f"the identified set does not validate: {exc}") from None


def _yaml_number(value: float) -> str:
    """Return a float as YAML that every loader reads as a number (1.0e-13, not 1e-13)."""
    text = f"{value:.10g}"
    mantissa, _, exponent = text.partition("e")
    if "." not in mantissa and mantissa not in ("inf", "-inf", "nan"):
        mantissa += ".0"
    return mantissa + (f"e{exponent}" if exponent else "")


def parameter_yaml(document: Mapping) -> str:
    """Return a parameter document as the shipped files lay it out: one key per line."""
    import json

    def text(value: str) -> str:
        return json.dumps(value, ensure_ascii=False)

    lines = [f"name: {document['name']}", f"description: {text(document['description'])}",
             "parameters:"]
    for key, entry in document["parameters"].items():
        lines.append(f"  {key}: {{value: {_yaml_number(entry['value'])}, unit: "
                     f"{text(entry['unit'])}, source: {text(entry['source'])}}}")
    return "\n".join(lines) + "\n"
