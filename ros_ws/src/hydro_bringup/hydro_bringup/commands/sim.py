"""
Run the closed loop offline.

Truth plant, observer, controller and trajectory at the control period.

Prints one row per controller and optionally writes the figures as JSON
({"scenario", "duration_s", "controllers": {name: {...}}}) and the paper's Fig. 3-5 as
a PNG. A scenario is a shipped name (nominal, mismatch, impact, demo, soak, robust;
multi_axis, multi_axis_nominal and multi_axis_robust for the three-axis crane) or a YAML
path; docs/architecture.md has the keys.
With several axes the table and the JSON give the end point's eq. 59 error and, under
"axes", each joint's figures; the plot is the paper's Fig. 4-5 (x and y error). A move that
needs more torque than the drive's valve authority gives (against gravity and the heel
envelope, at every corner of a declared `uncertainty:` range: hydro_controller.capacity)
is said before the table ("capacity: ...") and listed in the JSON's "capacity_shortfalls".
"""
from __future__ import annotations

import argparse
import json

from hydro_bringup import arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    from hydro_controller.laws import CONTROLLERS
    from hydro_observer.factory import OBSERVERS

    from hydro_bringup.laws import add_controller_argument

    p.add_argument("--scenario", required=True, metavar="NAME_OR_PATH",
                   help="shipped scenario name or YAML file")
    add_controller_argument(p, CONTROLLERS, ["all"], "control laws to run")
    p.add_argument("--observer", default="nec", choices=OBSERVERS,
                   help="observer feeding NEC (default nec)")
    p.add_argument("--duration", type=arguments.duration, metavar="S",
                   help="simulated time [s] (default: the scenario's)")
    p.add_argument("--json", metavar="OUT", help="write the figures as JSON")
    p.add_argument("--plot", metavar="OUT.png", help="write the tracking-error and n/n_hat figure")
    p.add_argument("--engine", default="python", choices=("python", "compiled"),
                   help="python: the reference loop, what the ROS nodes compute bit for bit "
                        "(default); compiled: the same loop as one numba kernel (nec with the nec "
                        "observer, exact_linearization, pd; figures only, no plot, no observer "
                        "settle time), ~30x faster")


def _compiled_runs(scenario, names: list[str], args: argparse.Namespace) -> list:
    import dataclasses
    import time

    from hydro_controller import batch
    from hydro_controller.closed_loop import RunResult

    from hydro_bringup.errors import UserError

    if args.plot:
        raise UserError("--engine compiled keeps no per-step log: no --plot (use the python "
                        "engine)")
    if args.observer != "nec":
        raise UserError("--engine compiled runs NEC with the nec observer only")
    if args.duration:
        scenario = dataclasses.replace(scenario, duration=args.duration)
    runs = []
    for name in names:
        batch.warm_up(scenario, name)
        prepared = batch.prepare(scenario, name)
        start = time.perf_counter()
        metrics = {**batch.figures(prepared), "observer_settle_time_s": None}
        wall = time.perf_counter() - start
        print(f"{name}: {scenario.duration:g} s simulated in {wall:.3f} s wall "
              f"({scenario.duration / wall:.0f}x real time, compiled)")
        runs.append(RunResult(scenario=scenario.name, controller=name,
                              observer="nec" if name == "nec" else None,
                              joints=scenario.joint_names, log={}, metrics=metrics))
    return runs


def run(args: argparse.Namespace) -> int:
    from hydro_controller.closed_loop import run as run_loop
    from hydro_controller.laws import decentralisation_margin
    from hydro_controller.trajectory import joint_references
    from hydro_plant.scenario import resolve

    from hydro_plant.durations import check_duration

    from hydro_bringup.errors import UserError
    from hydro_bringup.laws import scenario_laws
    from hydro_bringup.outputs import check_outputs
    from hydro_bringup.plots import format_table, plot_runs
    from hydro_bringup.progress import Progress

    check_outputs({"--json": args.json, "--plot": args.plot})
    scenario = resolve(args.scenario)
    if args.duration is not None:
        check_duration("--duration", args.duration, scenario.control_period)
    try:
        joint_references(scenario)
    except ValueError as exc:
        raise UserError(f"scenario {scenario.name}: trajectory: {exc}") from None
    if args.engine == "compiled":
        from hydro_controller.batch import LAWS

        names = scenario_laws(args.controller, scenario, LAWS, "--engine compiled: ")
        runs = _compiled_runs(scenario, names, args)
    else:
        names = scenario_laws(args.controller, scenario)
        progress = Progress(f"sim {scenario.name}", unit="laws")
        runs = []
        try:
            for i, name in enumerate(names):
                progress(i, len(names), name)
                runs.append(run_loop(scenario, name, observer=args.observer,
                                     duration=args.duration))
        finally:
            progress.close()
    duration = args.duration or scenario.duration
    n = scenario.axes
    print(f"scenario {scenario.name}: {n} joint{'s' if n > 1 else ''} "
          f"({', '.join(scenario.joint_names)}), {duration:g} s at "
          f"{scenario.control_period * 1e3:g} ms, observer {args.observer}")
    report = {"scenario": scenario.name, "duration_s": duration,
              "control_period_s": scenario.control_period,
              "observer": args.observer, "joints": scenario.joint_names}
    from hydro_controller.capacity import shortfalls

    short = shortfalls(scenario)
    for item in short:
        print(f"capacity: {item.message()}")
    report["capacity_shortfalls"] = [item.as_dict() for item in short]
    if scenario.uncertainty:
        declared = ", ".join(f"{k} {lo:g}..{hi:g}" for k, (lo, hi) in scenario.uncertainty.items())
        print(f"uncertainty: {declared}; design rule: M0 at the lightest corner = "
              f"{', '.join(f'{m:.4g}' for m in scenario.nominal_inertias)} kg m^2 "
              f"(hydro design --scenario {args.scenario} for the margins)")
    if n > 1:
        m0 = scenario.nominal_inertias
        margin = decentralisation_margin(scenario)
        print(f"M0 (mean diagonal inertias) [kg m^2]: {', '.join(f'{m:.4g}' for m in m0)}; "
              f"max eig(M0 M(q)^-1) along the reference = {margin:.2f} (decentralised NEC: small "
              f"gain needs < 2, and in practice less)")
        report.update(nominal_inertias_kg_m2=[float(m) for m in m0],
                      decentralisation_margin=margin)
    print(format_table(runs))
    from hydro_controller.pressure_limits import warnings

    for line in warnings({r.controller: r.metrics for r in runs}):
        print(line)
    if args.json:
        report["controllers"] = {r.controller: r.metrics for r in runs}
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=2)
    if args.plot:
        plot_runs(runs, args.plot, title=f"{scenario.name}: {scenario.description.strip()[:90]}")
    return 0
