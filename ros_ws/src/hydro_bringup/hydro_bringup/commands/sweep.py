"""
Robustness sweep: vary truth factors of a scenario and run every controller on each sample.

Monte-Carlo (uniform samples in each --vary range, seeded) or a full grid (--grid K points
per factor). Each sample runs the whole scenario through the compiled closed loop
(hydro_controller.batch, equal to `hydro sim`'s loop to ~1e-13 in the figures), all
cores in parallel, for the keel and the crane alike. Prints the median, 95th percentile and
worst RMS tracking error per controller (the crane, with several joints: the end point's
eq. 59 error [mm]; its truth factors are payload_factor, friction_factor), and the valve's:
the worst saturation fraction, the median and worst chatter (RMS step-to-step change of the
command) and how many samples end in a limit cycle (worst joint per sample); --json has every
sample, --plot the RMS error against each varied factor.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from hydro_bringup import arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    from hydro_controller.batch import LAWS

    from hydro_bringup.laws import add_controller_argument

    p.add_argument("--scenario", required=True, metavar="NAME_OR_PATH",
                   help="shipped scenario name or YAML file")
    p.add_argument("--vary", action="append", required=True, metavar="NAME=LOW:HIGH",
                   help="a truth factor and its range, e.g. payload_factor=0.6:1.6 (repeatable)")
    p.add_argument("--samples", type=int, default=256, metavar="N",
                   help="Monte-Carlo samples (default 256)")
    p.add_argument("--grid", type=int, metavar="K",
                   help="instead: a full grid of K values per factor")
    p.add_argument("--seed", type=int, default=1, metavar="N",
                   help="seed of the Monte-Carlo samples (default 1)")
    add_controller_argument(p, LAWS, ["all"], "controllers to compare")
    p.add_argument("--duration", type=arguments.duration, metavar="S",
                   help="simulated time per sample [s] (default: the scenario's)")
    p.add_argument("--threads", type=arguments.count, metavar="N",
                   help="parallel threads (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask cluster: tcp://HOST:PORT (a running scheduler) or "
                        "local[:N] (a LocalCluster of N worker processes, default one per core)")
    p.add_argument("--out", metavar="RESULTS.jsonl",
                   help="write each finished sample as a JSON line as it arrives")
    p.add_argument("--resume", action="store_true",
                   help="with --out: skip the samples the file already holds")
    p.add_argument("--json", metavar="OUT", help="write every sample's figures as JSON")
    p.add_argument("--plot", metavar="OUT.png",
                   help="plot RMS tracking error against each varied factor")


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from hydro_controller import sweep
    from hydro_controller.batch import LAWS
    from hydro_controller.laws import STRONG_BASELINES
    from hydro_plant.durations import check_duration
    from hydro_plant.scenario import SECTIONS, resolve

    from hydro_bringup.errors import UserError
    from hydro_bringup.laws import scenario_laws
    from hydro_bringup.outputs import check_outputs

    check_outputs({"--json": args.json, "--plot": args.plot})
    scenario = resolve(args.scenario)
    arm = scenario.axes > 1
    laws = tuple(scenario_laws(args.controller, scenario, LAWS))
    try:
        table = {k: v for k, v in SECTIONS["truth"].items() if k in scenario.nominal.truth_factors}
        ranges = [sweep.parse_range(v, table) for v in args.vary]
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if args.grid is not None and not 2 <= args.grid <= 100:
        raise UserError("--grid K needs 2 <= K <= 100")
    if args.samples < 1:
        raise UserError("--samples must be >= 1")
    if args.duration is not None:
        check_duration("--duration", args.duration, scenario.control_period)
    if args.duration:
        scenario = dataclasses.replace(scenario, duration=args.duration)
    count = args.grid or args.samples
    started = time.monotonic()
    tally = {"run": 0, "read back": 0}
    try:
        result = _execute(args, scenario, ranges, count, laws, tally)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    except KeyboardInterrupt:
        kept = (f"the {tally['run'] + tally['read back']} runs done are in {args.out}: go on "
                f"with the same command and --resume --out {args.out}" if args.out else
                "nothing kept (without --out); give --out RESULTS.jsonl to be able to --resume")
        print(f"\nhydro sweep: interrupted after {tally['run']} runs run; {kept}",
              file=sys.stderr)
        return 130
    wall = time.monotonic() - started
    n = len(result.factors)
    varied = ", ".join(f"{name} {lo:g}..{hi:g}" for name, lo, hi in ranges)
    # the rate counts the runs run here, not those read back from --out
    rate = f"{tally['run'] / wall:.1f} runs/s" if tally["run"] else "nothing to run"
    print(f"sweep of {scenario.name}: {n} samples ({result.method}) of {varied}; "
          f"{scenario.duration:g} s each; {len(laws)} controllers; {tally['run']} runs run"
          + (f", {tally['read back']} read back from {args.out}" if tally["read back"] else "")
          + f"; {wall:.1f} s wall ({rate})")
    summary = result.summary()
    what, unit = ("P_err", "[mm]") if arm else ("err", "[mrad]")       # both figures x 1e3
    print(f"{'controller':<30}{f'rms {what} median':>16}{'p95':>10}"
          f"{'worst':>10}{f'max {what} worst':>17}{'sat worst':>10}{'chatter med':>12}"
          f"{'worst':>8}{'limit cycles':>13}")
    print(f"{'':<30}{unit:>16}{unit:>10}{unit:>10}{unit:>17}{'[%]':>10}{'[V]':>12}{'[V]':>8}"
          f"{'[samples]':>13}")
    for c, s in summary.items():
        r = s[result.rms_figure]
        sat, chatter = s["valve_saturation_fraction"], s["valve_chatter_V"]
        print(f"{c:<30}{1e3 * r['median']:>16.3f}{1e3 * r['p95']:>10.3f}{1e3 * r['worst']:>10.3f}"
              f"{1e3 * s[result.peak_figure]['worst']:>17.3f}{100 * sat['worst']:>10.2f}"
              f"{chatter['median']:>12.3f}{chatter['worst']:>8.3f}"
              f"{s['limit_cycle_samples']:>13d}")
    from hydro_controller.pressure_limits import sweep_warnings

    for line in sweep_warnings(summary, n):
        print(line)
    ratios = {"exact_linearization": result.against_best("nec", ("exact_linearization",)),
              "best_strong_baseline": result.against_best("nec", STRONG_BASELINES)}
    for name, r in ratios.items():
        if r is not None:
            best = " (the best of them in each sample)" if len(r["against"]) > 1 else ""
            print(f"NEC / {' or '.join(r['against'])}{best}, RMS "
                  f"{'end-point ' if arm else ''}error: median {r['median']:.3f}, p95 "
                  f"{r['p95']:.3f}, worst {r['worst']:.3f}; NEC better in {r['better_in']} of "
                  f"{r['samples']} samples")
    if args.json:
        report = {"scenario": scenario.name, "duration_s": scenario.duration,
                  "method": result.method,
                  "seed": result.seed, "samples": n,
                  "varied": {name: [lo, hi] for name, lo, hi in ranges},
                  "wall_time_s": wall, "runs_run": tally["run"],
                  "runs_read_back": tally["read back"], "summary": summary,
                  "nec_ratio": {k: v for k, v in ratios.items() if v is not None},
                  "runs": [{**dict(zip(result.names, map(float, row))),
                            **{c: result.figures[c][i] for c in result.figures}}
                           for i, row in enumerate(result.factors)]}
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=2)
    if args.plot:
        from hydro_bringup.plots import plot_sweep

        plot_sweep(result, args.plot)
    return 0


def _execute(args: argparse.Namespace, scenario, ranges: list, count: int, laws: tuple,
             tally: dict):
    """
    Run the samples still to run, in threads or on Dask, and return the sweep's result.

    Counts in `tally` the runs read back from --out ("read back") and those run ("run").

    With --out, each result is appended to the file as it arrives and the result is read
    back from the file; ValueError (one line) for what the user must change.
    """
    import os

    from hydro_controller import sweep, sweep_results

    from hydro_bringup.errors import UserError

    from hydro_bringup.bag.series import scenario_digest

    grid = args.grid is not None
    if args.resume and not args.out:
        raise UserError("--resume needs --out RESULTS.jsonl")
    if args.out and not args.resume and os.path.exists(args.out) and os.path.getsize(args.out):
        raise UserError(f"--out {args.out} exists: give --resume to go on with it, or another "
                        f"file")
    if args.scheduler:
        from hydro_controller.distributed_sweep import parse_scheduler

        if args.threads is not None:
            raise UserError("--threads is for the in-process threads; with --scheduler the "
                            "cluster's workers set the parallelism (local:N for N of them)")
        parse_scheduler(args.scheduler)
    names, factors = sweep.plan(ranges, count, args.seed, grid)
    head = sweep_results.header(scenario.name, scenario.duration, ranges, count, args.seed, grid,
                                digest=scenario_digest(scenario))
    resume = bool(args.resume and args.out and os.path.exists(args.out))
    held = sweep_results.read(args.out, head) if resume else {}
    figures = {law: dict(held.get(law, {})) for law in laws}
    todo = {law: [i for i in range(len(factors)) if i not in figures[law]] for law in laws}
    tally["read back"] = sum(map(len, figures.values()))
    total = len(factors) * len(laws)
    from hydro_bringup.progress import Progress

    progress = Progress(f"sweep {scenario.name}")
    writer = sweep_results.Writer(args.out, head, append=resume) if args.out else None

    def arrived(law: str, index: int, fig: dict) -> None:
        figures[law][index] = fig
        tally["run"] += 1
        if writer is not None:
            writer.write(index, law, dict(zip(names, map(float, factors[index]))), fig)
        progress(sum(map(len, figures.values())), total)

    try:
        if args.scheduler and any(todo.values()):
            try:
                from hydro_controller import distributed_sweep
            except ImportError as exc:
                raise UserError(f"--scheduler needs dask and distributed ({exc})") from None
            try:
                distributed_sweep.run(args.scheduler, scenario, names, factors, todo, arrived)
            except OSError as exc:
                raise UserError(f"--scheduler {args.scheduler}: {exc}") from None
        elif any(todo.values()):
            sweep.run_local(scenario, names, factors, todo, arrived, threads=args.threads)
    finally:
        progress.close()
        if writer is not None:
            writer.close()
    if args.out:
        held = sweep_results.read(args.out, head)
        figures = {law: held.get(law, {}) for law in laws}
    return sweep.assemble(scenario, names, factors, figures, grid, args.seed)
