"""
Identify the nominal model from recorded runs: what a design needs, from measurements alone.

From each bag's measured angle, speed, both chamber pressures, spool, valve command and heel
(never its `truth`): the gravity moment m g l, the inertia, the Coulomb (per direction), Stribeck
and viscous friction, the valve's land coefficient (its flow gain k_q and pressure coefficient
k_qp follow at the working load pressure), both leakages and the bulk modulus, each with a 95 %
confidence interval and the excitation that informed it (`hydro_plant.identification`; the
crane's masses per joint, `hydro_plant.identification.arm`). A parameter a run did not excite
keeps the nominal value, with a warning; runs that excite too little (a hold) are refused.
`--out` writes the identified set in the parameter-file schema (value, unit, source "identified
from BAG, +/-CI"; `hydro_plant.identification.identified_params`), for `--params` or a scenario's
`design_params:`. Geometry (displacement, volumes, supply pressure, underlap, the distance of the
centre of gravity) is the nominal set's: the one the bag was designed from, or `--nominal`.
"""
from __future__ import annotations

import argparse
import json
import math


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("bags", nargs="+", metavar="BAG",
                   help="one or more recorded closed-loop runs (e.g. a tack each way)")
    p.add_argument("--out", metavar="PARAMS.yaml", help="write the identified parameter set")
    p.add_argument("--json", metavar="OUT", help="write the estimates as JSON")
    p.add_argument("--nominal", metavar="NAME_OR_PATH",
                   help="the nominal set for the geometry (default: the design set the bag "
                   "carries)")
    p.add_argument("--scenario", metavar="NAME_OR_PATH",
                   help="read the bag as recorded with this scenario (default: the bag's own)")
    p.add_argument("--force", action="store_true",
                   help="use the recorded scenario file even if it changed since the recording")


ROWS = (("gravity_moment", 1e-3, "kN*m"), ("inertia", 1.0, "kg*m^2"),
        ("coulomb_friction_positive", 1.0, "N*m"), ("coulomb_friction_negative", 1.0, "N*m"),
        ("static_friction", 1.0, "N*m"), ("stribeck_velocity", 1.0, "rad/s"),
        ("viscous_friction", 1.0, "N*m*s/rad"), ("valve_flow_coefficient", 1e6,
                                                 "1e-6 m^3/(s*sqrt(Pa))"),
        ("valve_flow_gain", 1e3, "L/(s*V)"), ("valve_pressure_coefficient", 1e3 * 1e5,
                                              "L/(s*V*bar)"),
        ("internal_leakage", 1e3 * 1e5 * 60, "L/(min*bar)"),
        ("external_leakage", 1e3 * 1e5 * 60, "L/(min*bar)"),
        ("oil_bulk_modulus", 1e-9, "GPa"), ("effective_bulk_modulus", 1e-9, "GPa"))


def _valve_figures(ident, drive) -> dict:
    """Add the bilinear valve coefficients k_q, k_qp of the identified land coefficient."""
    from hydro_plant.bilinear import valve_coefficients
    from hydro_plant.identification.joint import Estimate

    e = ident.estimates["valve_flow_coefficient"]
    relative = e.ci95 / e.value if e.excited else math.nan
    identified = drive.with_changes(valve_rated_flow=ident.values["valve_rated_flow"])
    working = (drive.supply_pressure - drive.tank_pressure) / 3
    k_q, k_qp = valve_coefficients(identified, working)
    for key, value, unit in (("valve_flow_gain", k_q, "m^3/(s*V)"),
                             ("valve_pressure_coefficient", k_qp, "m^3/(s*V*Pa)")):
        ident.estimates[key] = Estimate(value, value * relative, unit, e.excitation, e.excited,
                                        "from the land coefficient at (p_S - p_T)/3 (bilinear)")
    return dict(zip(("valve_flow_gain", "valve_pressure_coefficient"),
                    valve_coefficients(drive, working)))


def _nominal_values(drive, ident) -> dict:
    """Return the nominal set's value of every printed quantity."""
    from hydro_plant.identification.joint import effective_bulk_modulus, land_coefficient

    return {"gravity_moment": drive.gravity_moment,
            "valve_flow_coefficient": land_coefficient(drive),
            "effective_bulk_modulus": effective_bulk_modulus(
                drive, ident.fit["mean_chamber_pressure_Pa"])}


def _print_joint(ident, drive, rows) -> None:
    """Print one joint's estimates: value, interval, unit, nominal value, excitation."""
    nominal_values = {**_valve_figures(ident, drive), **_nominal_values(drive, ident)}
    print(f"  {'quantity':28s} {'value':>12s} {'95 % CI':>10s}  {'unit':22s} {'nominal':>12s}  "
          "excitation")
    for key, scale, unit in rows:
        e = ident.estimates[key]
        nom = float(nominal_values.get(key, getattr(drive, key, math.nan)))
        ci = "nominal" if not e.excited else f"{scale * e.ci95:10.4g}"
        print(f"  {key:28s} {scale * e.value:12.5g} {ci:>10s}  {unit:22s} {scale * nom:12.5g}  "
              f"{e.excitation}")


def _read_bags(args: argparse.Namespace) -> tuple[list, object, str | None]:
    """Return (recordings per bag, the nominal system, its file's text) of the bags."""
    from hydro_plant import system

    from hydro_bringup.bag.reader import open_bag, require_intact
    from hydro_bringup.bag.series import joint_recordings, scenario_of
    from hydro_bringup.bag.errors import BagError
    from hydro_bringup.errors import UserError

    runs: list[list] = []
    nominal, nominal_text = None, None
    for path in args.bags:
        try:
            bag = require_intact(open_bag(path))
            scenario = (scenario_of(bag, args.scenario, force=args.force)
                        if args.scenario or bag.embedded or bag.custom_data.get("hydro_scenario")
                        else None)
            if args.nominal:
                design = system.load(args.nominal)
            elif scenario is not None:
                design = scenario.nominal
                nominal_text = nominal_text or bag.embedded.get(
                    "design_params", bag.embedded.get("params"))
            else:
                raise UserError(f"'{path}' carries no scenario: give --nominal (the set whose "
                                "geometry the machine has)")
            if nominal is not None and design.joint_names != nominal.joint_names:
                raise UserError(f"'{path}' is a run of {', '.join(design.joint_names)}; "
                                f"'{args.bags[0]}' of {', '.join(nominal.joint_names)}")
            nominal = nominal or design
            runs.append(joint_recordings(bag, design.joint_names,
                                         [d.atmospheric_pressure for d in design.drives],
                                         scenario.control_period if scenario else None))
        except BagError as exc:
            raise UserError(str(exc)) from None
    if args.nominal:
        from pathlib import Path

        from hydro_plant.scenario_files import system_file

        nominal_text = system_file(args.nominal, Path.cwd()).read_text()
    return runs, nominal, nominal_text


def run(args: argparse.Namespace) -> int:
    import yaml

    from hydro_plant.identification.arm import arm_document, check_arm_document, identify_arm
    from hydro_plant.identification.joint import ExcitationError, identify_joint
    from hydro_plant.identification.identified_params import (check_document, parameter_document,
                                                              parameter_yaml)
    from hydro_common.safe_yaml import loads

    from hydro_bringup.errors import UserError
    from hydro_bringup.outputs import check_outputs

    check_outputs({"--out": args.out, "--json": args.json})
    runs, nominal, nominal_text = _read_bags(args)
    origin = ", ".join(args.bags)
    nominal_doc = loads(nominal_text, "the nominal set") if nominal_text else None
    try:
        if nominal.axes == 1:
            ident = identify_joint([r[0] for r in runs], nominal.drives[0],
                                   nominal.joint_names[0])
        else:
            ident = identify_arm(runs, nominal)
    except ExcitationError as exc:
        raise UserError(f"nothing identified: {exc}") from None
    if nominal.axes == 1:
        drive = nominal.drives[0]
        print(f"identified {ident.joint} from {origin} ({ident.samples} samples used; nominal "
              f"{drive.name}):")
        _print_joint(ident, drive, ROWS)
        document = parameter_document(drive, ident, origin, nominal_doc,
                                      name=f"identified_{drive.name}")
        check_document(document)
        text = parameter_yaml(document)
        report = {"joints": {ident.joint: ident.as_dict()}}
    else:
        print(f"identified {nominal.name} from {origin} ({ident.joints[0].samples} samples used; "
              f"the arm's lengths and each drive's geometry nominal):")
        print(f"  {'mass':28s} {'value':>12s} {'95 % CI':>10s}  {'unit':22s} {'nominal':>12s}  "
              "excitation")
        for key, e in ident.geometry.items():
            ci = "nominal" if not e.excited else f"{e.ci95:10.4g}"
            print(f"  {key:28s} {e.value:12.5g} {ci:>10s}  {e.unit:22s} "
                  f"{getattr(nominal.mechanics.geometry, key):12.5g}  {e.excitation}")
        for jident, joint in zip(ident.joints, nominal.joints):
            print(f"{joint.name}:")
            _print_joint(jident, joint.drive, ROWS[2:])
        if nominal_doc is None or "joints" not in nominal_doc:
            raise UserError("the arm's own file is needed to write the identified arm: give "
                            "--nominal ARM.yaml")
        document = arm_document(nominal, ident, origin, nominal_doc,
                                name=f"identified_{nominal.name}")
        check_arm_document(document)
        text = yaml.safe_dump(document, sort_keys=False, allow_unicode=True, width=1000)
        report = ident.as_dict()
    for w in ident.warnings:
        print(f"warning: {w}")
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text)
        print(f"wrote {args.out} (load it with --params or a scenario's design_params:)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"bags": list(args.bags), "nominal": nominal.name, **report}, fh, indent=2)
    return 0
