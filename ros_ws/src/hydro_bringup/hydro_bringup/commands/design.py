"""
The design rule over the scenario's declared `uncertainty:` range, and its margins.

M0 is `controller.nominal_inertia_ratio` times the M0 of the range's lightest corner (the
scenario applies it when it loads); the rule searches that ratio (1, 1.5, 2, 2.5) and the
inner load-pressure loop's bandwidth (130, 115, 100 rad/s; the scenario's own pair first)
for the best margins at the valve input at the worst corner (middle of the move), then
checks the pair at every corner and every operating point along the move against gain >= 6
dB, phase >= 30 deg, delay >= 2 control periods (`hydro margins`: the linearised sampled
loop). Then, per law given (`--controller`, several: the baselines tuned by the same rule,
on the first law's M0 and inner loop), the outer loop's bandwidth omega_c (6, 7.5, 9
rad/s), the load-pressure loop's integral (0, 1, 2, 5 rad/s), the law's observer (NEC's
LQE intensity 1e8, 1e9, 1e10 (N m)^2/s; ADRC's LESO at 50, 100, 150 rad/s) and NEC's form
(eq. 51 as the paper has it, or with integral action on q_d - q, its pole at 1 or 6 rad/s):
every candidate
run at every corner on the compiled loop, kept if the valve holds there (saturated < 2 %,
chatter <= 0.1 V, no limit cycle) and the margins hold, the smallest worst-corner RMS error
chosen. Prints what it chose (and the `tuning:` entry that applies it), each corner's worst
margins, the worst corner, and, when the range cannot be held with these margins, which
corner fails and by what (exit status 1). With several laws it then compares the first with
the best of the others, each as chosen, at every corner and at the nominal model itself
(every factor 1, inside the range): where the model is nearly the truth a law built on it
is nearly exact, so that is where the first law gains least. A scenario without an
`uncertainty:` section is checked at its truth alone. Takes about a second per corner and
candidate for the margins, 0.2 s per corner and candidate for the runs (the crane's 10 s
move: 7 min for four laws).
"""
from __future__ import annotations

import argparse
import json
import math


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", required=True, metavar="NAME_OR_PATH",
                   help="shipped scenario name or YAML file (with an uncertainty: section)")
    p.add_argument("--controller", nargs="+", default=["nec"], metavar="LAW",
                   help="the law(s) designed for (default nec); the first sets M0 and the inner "
                        "loop, each gets its own outer-loop and observer bandwidths")
    p.add_argument("--json", metavar="OUT", help="write what it chose and every corner as JSON")


def _corner(factors: dict) -> str:
    return ", ".join(f"{k} {v:g}" for k, v in factors.items()) or "the scenario's truth"


def _margins(m: dict) -> str:
    pm = "-" if m["phase_margin_deg"] is None else f"{m['phase_margin_deg']:.1f} deg"
    dm = "-" if m["delay_margin_periods"] is None else f"{m['delay_margin_periods']:.2f} periods"
    gm = m["gain_margin_dB"]
    return (f"gain {'inf' if gm is None or not math.isfinite(gm) else f'{gm:.2f}'} dB, "
            f"phase {pm}, delay {dm} (at t = {m['time']:.2f} s)")


def _tuning(entry: dict) -> str:
    """Return a `tuning:` entry as the YAML that sets it."""
    return ", ".join(f"{k}: {str(v).lower() if isinstance(v, bool) else format(v, 'g')}"
                     for k, v in entry.items())


def _print_law(result: dict) -> None:
    law = result["law"]
    o = result["observer"]
    observer = (f"observer {o['design']} (disturbance_intensity {o['disturbance_intensity']:g} "
                f"(N m)^2/s)" if law == "nec" else
                f"LESO at {result['adrc_observer_bandwidth_rad_s']:g} rad/s" if law == "adrc"
                else "no observer")
    w_i = result["nec_integral_bandwidth_rad_s"]
    form = ("" if law != "nec" else f"; integral action on q_d - q, its pole at {w_i:g} rad/s"
            if w_i > 0 else "; eq. 51 as the paper has it (no integral)")
    print(f"  {law}: outer loop controller_bandwidth {result['controller_bandwidth_rad_s']:g} "
          f"rad/s; load-pressure integral {result['pressure_integral_bandwidth_rad_s']:g} "
          f"rad/s; {observer}{form}")
    if result["tuning_tried"]:
        unit = "mm" if result["tuning_tried"][0]["rms_figure"] == "rms_position_error_m" \
            else "mrad"
        rows = []
        for t in result["tuning_tried"]:
            verdict = ("valve: " + "; ".join(t["valve_faults"][:1]) if t["valve_faults"] else
                       "margins not checked" if "worst_score" not in t else
                       f"margin score {t['worst_score']:.2f}"
                       + (f", along the move {t['worst_score_along_the_move']:.2f}"
                          if "worst_score_along_the_move" in t else ""))
            rms = f"{1e3 * t['worst_rms']:.3f} {unit}"
            rows.append(f"{{{_tuning(t['tuning'])}}} {rms} ({verdict})")
        print(f"    tried (worst-corner RMS error; kept if the valve and the margins hold at "
              f"every corner): {'; '.join(rows)}")
        if not result["holds"]:
            print(f"    no candidate holds: {law} keeps its own tuning")
        elif result["tuning"] != result["own_tuning"]:
            print(f"    to use it: tuning: {{{law}: {{{_tuning(result['tuning'])}}}}} in the "
                  f"scenario (it has {{{_tuning(result['own_tuning'])}}})")
    print("    corners (worst over the move):")
    for row in result["corners"]:
        verdict = "ok" if not row["short_of_required"] else "; ".join(row["short_of_required"])
        print(f"      {_corner(row['factors']):58s} {_margins(row['worst'])}: {verdict}")
    worst = result["worst_corner"]
    print(f"    worst corner: {_corner(worst['factors'])}: {_margins(worst['worst'])}")
    if result["holds"]:
        print("    the declared range holds with gain >= 6 dB, phase >= 30 deg, delay >= 2 "
              "periods at every corner")
    else:
        failing = [r for r in result["corners"] if r["short_of_required"]]
        print(f"    the declared range cannot be held with these margins: {len(failing)} of "
              f"{len(result['corners'])} corners fall short; worst {_corner(worst['factors'])}: "
              f"{'; '.join(worst['short_of_required'])}")


def _print_comparison(comparison: dict, first: str) -> None:
    """Print `first` against the best other law at each corner and the model point."""
    unit = "mm" if comparison["figure"] == "rms_position_error_m" else "mrad"   # m, rad x 1e3
    points = comparison["points"]
    print(f"  {first} against the best other law designed here, each with its choice, RMS "
          f"error at every corner and at the nominal model itself:")
    for row in points:
        where = "the nominal model (every factor 1)" if row["model"] else _corner(row["factors"])
        print(f"    {where:58s} {first} {1e3 * row['rms'][first]:.3f} {unit}, "
              f"{row['best_other']} {1e3 * row['rms'][row['best_other']]:.3f} {unit}: "
              f"{row['ratio']:.2f}x")
    within = sum(row["ratio"] <= 0.5 for row in points)
    worst = max(points, key=lambda row: row["ratio"])
    where = "the nominal model" if worst["model"] else _corner(worst["factors"])
    why = (": where the model is nearly the truth a law built on it is nearly exact"
           if worst["model"] else "")
    print(f"    at most 0.5x at {within} of {len(points)} points; the least gain at {where} "
          f"({worst['ratio']:.2f}x){why}")


def run(args: argparse.Namespace) -> int:
    from hydro_controller.design import compare, design, inner_design, with_tuning
    from hydro_plant.scenario import resolve

    from hydro_bringup.laws import scenario_laws
    from hydro_bringup.outputs import check_outputs
    from hydro_bringup.progress import Progress

    check_outputs({"--json": args.json})
    scenario = resolve(args.scenario)
    laws = scenario_laws(args.controller, scenario)
    progress = Progress(f"design {scenario.name}", unit="")
    try:
        inner = inner_design(scenario, laws[0], progress)
        results = [design(scenario, law, inner=inner, progress=progress) for law in laws]
        comparison = None
        if len(laws) > 1:
            comparison = compare({r["law"]: with_tuning(inner[0], r["law"], r["tuning"])
                                  for r in results}, laws[0], progress)
    finally:
        progress.close()
    first = results[0]
    declared = (", ".join(f"{k} {lo:g}..{hi:g}" for k, (lo, hi) in scenario.uncertainty.items())
                or "none (checked at the scenario's truth)")
    print(f"design of {', '.join(laws)} for scenario {scenario.name}; declared uncertainty: "
          f"{declared}")
    m0 = ", ".join(f"{m:.4g}" for m in first["m0_kg_m2"])
    where = (f"the lightest corner ({_corner(first['lightest_corner'])})"
             if first["lightest_corner"] is not None else "the nominal model")
    print(f"  M0 = {m0} kg m^2 at {where}")
    tried = ", ".join(f"{t['pressure_bandwidth_rad_s']:g}/{t['nominal_inertia_ratio']:g}: "
                      f"{t['worst_score']:.2f}" for t in first["tried"])
    print(f"  inner loop ({laws[0]}'s margins): pressure_bandwidth "
          f"{first['pressure_bandwidth_rad_s']:g} rad/s, M0 ratio "
          f"{first['nominal_inertia_ratio']:g} (tried omega_p [rad/s] / ratio: worst corner's "
          f"score min(GM/6 dB, PM/30 deg, DM/2) at the scenario's own outer loop, {tried}); "
          f"torque_filter_bandwidth {first['torque_filter_bandwidth_rad_s']:g} rad/s")
    own = first["scenario_values"]
    if (own["pressure_bandwidth_rad_s"], own["nominal_inertia_ratio"]) != (
            first["pressure_bandwidth_rad_s"], first["nominal_inertia_ratio"]):
        print(f"  to use it: controller: {{pressure_bandwidth: "
              f"{first['pressure_bandwidth_rad_s']:g}, nominal_inertia_ratio: "
              f"{first['nominal_inertia_ratio']:g}}} in the scenario (it has "
              f"{own['pressure_bandwidth_rad_s']:g} and {own['nominal_inertia_ratio']:g})")
    for result in results:
        _print_law(result)
    if comparison is not None:
        _print_comparison(comparison, laws[0])
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"scenario": scenario.name, **first,
                       "others": {r["law"]: r for r in results[1:]},
                       "comparison": comparison}, fh, indent=2, default=str)
    return 0 if all(r["holds"] for r in results) else 1
