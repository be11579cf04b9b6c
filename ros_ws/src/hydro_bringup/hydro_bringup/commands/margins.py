"""
Margins of the sampled closed loop, broken at the valve input (docs/DESIGN.md §9).

At operating points along the move (25, 50 and 75 % of the window where the reference is
moving, or --times), the noise-free closed loop is linearised: the truth plant over one
control period (spool, both chamber pressures, the 2 Hz hydraulic mode, the 1 ms sample
and hold: the compiled integrator itself) and the controller (the observer, the law, the
inner torque loop and its demand filter: the objects `hydro sim` runs). Per law and joint:
the gain margin (the factor at the valve input where an eigenvalue leaves the unit circle),
the phase margin at the gain crossover, the delay margin PM / omega_gc [ms and control
periods]; the noise-to-valve transfer (the RMS step-to-step change of the valve command the
sensors' white noise gives, per sensor, at the middle point); and the stability boundary
over each truth factor (inertia J/M0, payload, friction: where the closed loop turns
unstable as the factor scales the truth, both below and above the scenario's value).
Required by the design rule (`hydro design`): gain >= 6 dB, phase >= 30 deg, delay >= 2
control periods. --plot draws |L| and its phase at the middle point.
"""
from __future__ import annotations

import argparse
import json
import math

from hydro_bringup import arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    from hydro_controller.laws import CONTROLLERS

    from hydro_bringup.laws import add_controller_argument

    p.add_argument("--scenario", required=True, metavar="NAME_OR_PATH",
                   help="shipped scenario name or YAML file")
    add_controller_argument(p, CONTROLLERS, ["nec", "exact_linearization"], "control laws")
    p.add_argument("--times", type=arguments.duration, nargs="+", metavar="S",
                   help="operating times [s] (default: 25, 50, 75 %% of the move)")
    p.add_argument("--no-boundaries", action="store_true",
                   help="skip the stability boundaries over the truth factors (the slow part)")
    p.add_argument("--json", metavar="OUT", help="write every figure as JSON")
    p.add_argument("--plot", metavar="OUT.png", help="plot the loop gain L at the middle point")


def _fmt(value, spec: str, scale: float = 1.0) -> str:
    return "-" if value is None else (f"{value * scale:{spec}}" if math.isfinite(value)
                                      else "inf")


def print_margins(result: dict) -> None:
    """Print one law's margins per joint and operating point, and what falls short."""
    for joint, figures in result["joints"].items():
        for m in figures["points"]:
            print(f"{result['law']:20s} {joint:10s} {m['time']:7.2f} "
                  f"{_fmt(m['gain_margin_dB'], '8.2f')} {_fmt(m['phase_margin_deg'], '9.1f')} "
                  f"{_fmt(m['crossover_rad_s'], '10.1f')} {_fmt(m['delay_margin_s'], '8.2f', 1e3)}"
                  f" {_fmt(m['delay_margin_periods'], '9.2f')} {m['spectral_radius']:9.5f}")
        short = figures["short_of_required"]
        print(f"{'':20s} {joint:10s} worst at {figures['worst']['time']:.2f} s: "
              f"{'meets 6 dB, 30 deg, 2 periods' if not short else '; '.join(short)}")


def _header() -> None:
    print(f"{'law':20s} {'joint':10s} {'t':>7s} {'GM':>8s} {'PM':>9s} {'w_gc':>10s} "
          f"{'delay':>8s} {'delay':>9s} {'rho':>9s}")
    print(f"{'':20s} {'':10s} {'[s]':>7s} {'[dB]':>8s} {'[deg]':>9s} {'[rad/s]':>10s} "
          f"{'[ms]':>8s} {'[period]':>9s} {'[1]':>9s}")


def run(args: argparse.Namespace) -> int:
    from hydro_controller import margins
    from hydro_plant.scenario import resolve

    from hydro_bringup.errors import UserError
    from hydro_bringup.laws import scenario_laws
    from hydro_bringup.outputs import check_outputs

    check_outputs({"--json": args.json, "--plot": args.plot})
    scenario = resolve(args.scenario)
    laws = scenario_laws(args.controller, scenario)
    if args.times and max(args.times) >= scenario.duration:
        raise UserError(f"--times must be inside the scenario's {scenario.duration:g} s")
    print(f"scenario {scenario.name}: margins at the valve input, linearised closed loop "
          f"(T = {scenario.control_period * 1e3:g} ms); required: gain >= 6 dB, phase >= 30 deg,"
          f" delay >= 2 periods")
    results = []
    _header()
    for law in laws:
        result = margins.analyse(scenario, law, args.times, boundaries=not args.no_boundaries)
        results.append(result)
        print_margins(result)
    print("noise to valve (middle point, the sensors' white noise): RMS step-to-step change of "
          "the command [V]")
    for result in results:
        parts = ", ".join(f"{channel} {max(v):.4f}" for channel, v in
                          result["noise_to_valve_V"].items())
        print(f"  {result['law']:20s} {parts}")
    if not args.no_boundaries:
        print("stability boundary (middle point): truth factor where the loop turns unstable "
              "(none: stable over the span)")
        for result in results:
            parts = "; ".join(f"{factor} below {_fmt(b['below'], '.3f')}, above "
                              f"{_fmt(b['above'], '.3f')}"
                              for factor, b in result["boundaries"].items())
            print(f"  {result['law']:20s} {parts}")
        for result in results:
            ratio = result.get("inertia_boundary_J_over_M0")
            if ratio:
                print(f"  {result['law']:20s} J/M0 at the inertia boundary: below "
                      f"{_fmt(ratio['below'], '.3f')}, above {_fmt(ratio['above'], '.3f')} "
                      f"(M0 = {scenario.nominal_inertias[0]:.4g} kg m^2)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"scenario": scenario.name, "control_period_s": scenario.control_period,
                       "required": margins.REQUIRED, "laws": results}, fh, indent=2)
    if args.plot:
        from hydro_bringup.plots import plot_loop_gains

        plot_loop_gains(scenario, laws, args.plot)
    return 0
