"""
The design rule over the scenario's declared `uncertainty:` range, and its margins.

M0 is `controller.nominal_inertia_ratio` times the M0 of the range's lightest corner (the
scenario applies it when it loads); the rule searches that ratio (1, 1.5, 2, 2.5) and the
inner load-pressure loop's bandwidth (130, 115, 100 rad/s; the scenario's own pair first)
for the best margins at the valve input at the worst corner (middle of the move), then
checks the pair at every corner and every operating point along the move against gain >= 6
dB, phase >= 30 deg, delay >= 2 control periods (`hydro margins`: the linearised sampled
loop). The observer and the outer loop's bandwidth are the scenario's. Prints what it
chose, each corner's worst margins, the worst corner, and, when the range cannot be held
with these margins, which corner fails and by what (exit status 1). A scenario without an
`uncertainty:` section is checked at its truth alone. Takes about a second per corner and
candidate.
"""
from __future__ import annotations

import argparse
import json
import math


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", required=True, metavar="NAME_OR_PATH",
                   help="shipped scenario name or YAML file (with an uncertainty: section)")
    p.add_argument("--controller", default="nec", metavar="LAW",
                   help="the law designed for (default nec)")
    p.add_argument("--json", metavar="OUT", help="write what it chose and every corner as JSON")


def _corner(factors: dict) -> str:
    return ", ".join(f"{k} {v:g}" for k, v in factors.items()) or "the scenario's truth"


def _margins(m: dict) -> str:
    pm = "-" if m["phase_margin_deg"] is None else f"{m['phase_margin_deg']:.1f} deg"
    dm = "-" if m["delay_margin_periods"] is None else f"{m['delay_margin_periods']:.2f} periods"
    gm = m["gain_margin_dB"]
    return (f"gain {'inf' if gm is None or not math.isfinite(gm) else f'{gm:.2f}'} dB, "
            f"phase {pm}, delay {dm} (at t = {m['time']:.2f} s)")


def run(args: argparse.Namespace) -> int:
    from hydro_controller.design import design
    from hydro_plant.scenario import resolve

    from ..laws import scenario_laws
    from ..outputs import check_outputs

    check_outputs({"--json": args.json})
    scenario = resolve(args.scenario)
    (law,) = scenario_laws([args.controller], scenario)
    result = design(scenario, law)
    declared = (", ".join(f"{k} {lo:g}..{hi:g}" for k, (lo, hi) in scenario.uncertainty.items())
                or "none (checked at the scenario's truth)")
    print(f"design of {law} for scenario {scenario.name}; declared uncertainty: {declared}")
    m0 = ", ".join(f"{m:.4g}" for m in result["m0_kg_m2"])
    where = (f"the lightest corner ({_corner(result['lightest_corner'])})"
             if result["lightest_corner"] is not None else "the nominal model")
    print(f"  M0 = {m0} kg m^2 at {where}")
    o = result["observer"]
    print(f"  outer loop: controller_bandwidth {result['controller_bandwidth_rad_s']:g} rad/s; "
          f"observer {o['design']} (observer_bandwidth {o['observer_bandwidth']:g} rad/s, "
          f"disturbance_intensity {o['disturbance_intensity']:g} (N m)^2/s): the scenario's")
    tried = ", ".join(f"{t['pressure_bandwidth_rad_s']:g}/{t['nominal_inertia_ratio']:g}: "
                      f"{t['worst_score']:.2f}" for t in result["tried"])
    print(f"  inner loop: pressure_bandwidth {result['pressure_bandwidth_rad_s']:g} rad/s, "
          f"M0 ratio {result['nominal_inertia_ratio']:g} (tried omega_p [rad/s] / ratio: worst "
          f"corner's score min(GM/6 dB, PM/30 deg, DM/2), {tried}); torque_filter_bandwidth "
          f"{result['torque_filter_bandwidth_rad_s']:g} rad/s")
    print("  corners (worst over the move):")
    for row in result["corners"]:
        verdict = "ok" if not row["short_of_required"] else "; ".join(row["short_of_required"])
        print(f"    {_corner(row['factors']):60s} {_margins(row['worst'])}: {verdict}")
    worst = result["worst_corner"]
    print(f"  worst corner: {_corner(worst['factors'])}: {_margins(worst['worst'])}")
    own = result["scenario_values"]
    if (own["pressure_bandwidth_rad_s"], own["nominal_inertia_ratio"]) != (
            result["pressure_bandwidth_rad_s"], result["nominal_inertia_ratio"]):
        print(f"  to use it: controller: {{pressure_bandwidth: "
              f"{result['pressure_bandwidth_rad_s']:g}, nominal_inertia_ratio: "
              f"{result['nominal_inertia_ratio']:g}}} in the scenario (it has "
              f"{own['pressure_bandwidth_rad_s']:g} and {own['nominal_inertia_ratio']:g})")
    if result["holds"]:
        print("  the declared range holds with gain >= 6 dB, phase >= 30 deg, delay >= 2 periods "
              "at every corner")
    else:
        failing = [r for r in result["corners"] if r["short_of_required"]]
        print(f"  the declared range cannot be held with these margins: {len(failing)} of "
              f"{len(result['corners'])} corners fall short; worst {_corner(worst['factors'])}: "
              f"{'; '.join(worst['short_of_required'])}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"scenario": scenario.name, **result}, fh, indent=2, default=str)
    return 0 if result["holds"] else 1
