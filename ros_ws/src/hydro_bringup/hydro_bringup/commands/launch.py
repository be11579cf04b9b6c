"""Start the node suite (each node its own OS process), run a scenario over DDS, stop it.

The nodes are the executables `ros2 run` finds: plant_node, trajectory_node, the active
observer, the other observer as shadow standby (unless --no-standby) and nec_controller.
A several-axis scenario (multi_axis) starts arm_plant, arm_trajectory, arm_observer (for
nec) and arm_controller instead, in lockstep.
The launcher waits until every node is on the graph, runs to the end of the scenario,
stops everything (SIGINT, then SIGTERM and SIGKILL after timeouts; also on Ctrl-C) and
prints the same summary as `hydro sim` (--json in the same shape). It exits non-zero
naming the node if one dies or the loop stalls.
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

from .. import arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    from hydro_controller.closed_loop import CONTROLLERS
    from hydro_observer.factory import OBSERVERS

    p.add_argument("--scenario", required=True, metavar="NAME_OR_PATH", help="shipped scenario name or YAML file")
    p.add_argument("--duration", type=arguments.duration, metavar="S",
                   help="simulated time [s] (default: the scenario's)")
    p.add_argument("--observer", default="nec", choices=OBSERVERS, help="active observer (default nec)")
    p.add_argument("--controller", default="nec", choices=CONTROLLERS, help="control law (default nec)")
    p.add_argument("--mode", default="lockstep", choices=("lockstep", "realtime"),
                   help="lockstep: deterministic, equal to hydro sim; realtime: 1 kHz wall clock (default lockstep)")
    p.add_argument("--no-standby", action="store_true", help="do not start the other observer as shadow standby")
    p.add_argument("--swap", nargs="*", default=[], metavar="T:NODE",
                   help="swap the active observer to NODE at sim time T [s] (repeatable)")
    p.add_argument("--record", metavar="DIR", help="record every topic of the run to this bag directory")
    p.add_argument("--max-bag-size", type=int, default=0, metavar="BYTES", help="with --record: split size")
    p.add_argument("--json", metavar="OUT", help="write the figures as JSON (the shape of hydro sim --json)")
    p.add_argument("--plot", metavar="OUT.png", help="write the tracking-error and n/n_hat figure")
    p.add_argument("--log", metavar="OUT.npz", help="write the per-step log (truth, reference, estimate, command)")
    p.add_argument("--inject", nargs="*", default=[], metavar="FAULT",
                   help="inject faults (repeatable): nan|inf|overrange|dropout:START:DURATION corrupt or drop the "
                        "valve command on its way to the plant (through a fault_injector node); kill:START:NODE "
                        "sends NODE SIGKILL; times in sim seconds, e.g. nan:1.0:0.05 dropout:2.0:0.2 "
                        "kill:3.0:nec_observer")
    p.add_argument("--command-wait", type=float, metavar="S",
                   help="lockstep: the plant steps without a command after this wall time [s] (default 1.0; "
                        "0.02 when a dropout is injected)")
    p.add_argument("--node-logs", metavar="DIR", help="directory for each node's output (default: a temp dir)")


def _number(text) -> float | None:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if value == value else None


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _write_json(path: str, report: dict) -> None:
    with open(path, "w") as fh:
        json.dump(report, fh, indent=2)


def _write_outputs(args: argparse.Namespace, run, plot, title: str) -> None:
    """--plot, --log and the note where --record wrote the bag."""
    import numpy as np

    if args.plot:
        plot([run], args.plot, title=title)
    if args.log:
        np.savez(args.log, **run.log)
    if args.record:
        print(f"recorded to {args.record}")


def _launch_arm(scenario, args: argparse.Namespace) -> int:
    """Several axes: arm_plant, arm_trajectory, arm_observer and arm_controller, lockstep."""

    from hydro_controller.arm_loop import ARM_CONTROLLERS

    from ..arm_suite import ArmSuiteConfig, run_arm_suite
    from ..errors import UserError
    from ..launcher import LaunchError
    from ..plots import format_arm_table, plot_arm_runs

    refused = [flag for flag, used in (("--mode realtime", args.mode != "lockstep"), ("--swap", bool(args.swap)),
                                       ("--inject", bool(args.inject)), ("--command-wait", args.command_wait is not None),
                                       ("--max-bag-size", bool(args.max_bag_size))) if used]
    if refused:
        raise UserError(f"scenario {scenario.name} has {scenario.axes} axes: the arm suite runs in lockstep "
                        f"without {', '.join(refused)} (those are built for one axis)")
    if args.controller not in ARM_CONTROLLERS:
        raise UserError(f"scenario {scenario.name} has {scenario.axes} axes: --controller must be one of "
                        f"{', '.join(ARM_CONTROLLERS)}")
    cfg = ArmSuiteConfig(scenario=scenario, controller=args.controller, observer=args.observer,
                         duration=args.duration, log_dir=args.node_logs,
                         record=Path(args.record).resolve() if args.record else None)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        run, wall, diag, codes = run_arm_suite(cfg)
    except LaunchError as exc:
        print(f"hydro launch: error: {exc}", file=sys.stderr)
        return 1
    duration = args.duration or scenario.duration
    print(f"scenario {scenario.name}: {scenario.axes} axes ({', '.join(run.joints)}), {duration:g} s at "
          f"{scenario.control_period * 1e3:g} ms over DDS (lockstep), observer {args.observer}, {wall:.1f} s wall "
          f"({duration / wall:.2f}x real time); plant: {diag.get('steps_without_command', '?')} steps without a "
          f"command, {diag.get('rejected_commands', '?')} commands rejected")
    print(format_arm_table([run]))
    if args.json:
        report = {"scenario": scenario.name, "duration_s": duration, "control_period_s": scenario.control_period,
                  "observer": args.observer, "mode": "lockstep", "wall_time_s": wall, "joints": run.joints,
                  "node_exit_codes": codes, "controllers": {run.controller: run.metrics}}
        _write_json(args.json, report)
    _write_outputs(args, run, plot_arm_runs, f"{scenario.name} over DDS (lockstep)")
    bad = {name: code for name, code in codes.items() if code not in (0, None)}
    if bad:
        print(f"hydro launch: error: node(s) did not exit cleanly: {bad}", file=sys.stderr)
        return 1
    return 0


def run(args: argparse.Namespace) -> int:

    from hydro_plant.durations import check_duration
    from hydro_plant.scenario import resolve

    from ..errors import UserError
    from ..launcher import LaunchError
    from ..outputs import check_outputs
    from ..plots import format_table, plot_runs
    from ..suite import SuiteConfig, run_suite

    check_outputs({"--json": args.json, "--plot": args.plot, "--log": args.log,
                   "--node-logs": args.node_logs})
    scenario = resolve(args.scenario)
    if args.duration is not None:
        check_duration("--duration", args.duration, scenario.control_period)
    if args.record:
        from ..bag.writer import BagError, prepare_directory

        try:   # fail now, not after the suite started
            prepare_directory(Path(args.record))
            Path(args.record).rmdir()
        except BagError as exc:
            raise UserError(str(exc)) from None
    if hasattr(scenario, "axes"):
        return _launch_arm(scenario, args)
    swaps = []
    for item in args.swap:
        try:
            t, node = item.split(":", 1)
            swaps.append((float(t), node))
        except ValueError:
            raise UserError(f"--swap takes T:NODE (e.g. 3.0:bilinear_observer), got {item!r}") from None
    from ..faults import parse_fault

    try:
        faults = [parse_fault(item) for item in args.inject]
    except ValueError as exc:
        raise UserError(f"--inject: {exc}") from None
    command_wait = args.command_wait
    if command_wait is None and any(f.kind == "dropout" for f in faults):
        command_wait = 0.02
    if command_wait is not None and not 1e-3 <= command_wait <= 60.0:
        raise UserError("--command-wait must be in [0.001, 60] s")
    cfg = SuiteConfig(scenario=scenario, faults=faults, command_wait=command_wait, observer=args.observer, controller=args.controller, mode=args.mode, swaps=swaps,
                      duration=args.duration, standby=not args.no_standby, log_dir=args.node_logs,
                      record=Path(args.record).resolve() if args.record else None,
                      record_args=["--max-bag-size", str(args.max_bag_size)] if args.max_bag_size else [])
    signal.signal(signal.SIGTERM, _raise_interrupt)
    last_print = [0.0]

    def progress(step: int, final: int) -> None:
        now = time.monotonic()
        if now - last_print[0] >= 2.0 and sys.stderr.isatty():
            last_print[0] = now
            print(f"\r  t = {step * scenario.control_period:7.3f} / {final * scenario.control_period:g} s",
                  end="", file=sys.stderr, flush=True)

    try:
        result = run_suite(cfg, progress)
    except LaunchError as exc:
        print(f"hydro launch: error: {exc}", file=sys.stderr)
        return 1
    if sys.stderr.isatty():
        print(file=sys.stderr)
    run, diag = result.run, result.plant_diagnostics
    duration = args.duration or scenario.duration
    late = diag.get("late_commands", "n/a")
    print(f"scenario {scenario.name}: {duration:g} s at {scenario.control_period * 1e3:g} ms over DDS "
          f"({args.mode}), observer {args.observer}, {result.wall_time_s:.1f} s wall "
          f"({duration / result.wall_time_s:.2f}x real time); late commands: {late}; loop latency "
          f"(measurement out to command in) p50 {diag.get('command_latency_p50_ms', '?')} ms, "
          f"p99 {diag.get('command_latency_p99_ms', '?')} ms")
    print(format_table([run]))
    if faults:
        print(f"faults injected: {', '.join(map(str, faults))}; plant: {diag.get('rejected_commands', '?')} commands "
              f"rejected, {diag.get('steps_without_command', '?')} steps without a command, "
              f"{diag.get('command_timeouts', '?')} with the valve at null (timeout)")
    ctl = result.controller_diagnostics
    steps = len(run.log["time"])
    # a step without an estimate: the controller commanded it from none (or not at all). Read
    # from the commands, which name the estimate they used: an estimate the controller got may
    # still never reach the launcher, when its observer is SIGKILLed in mid-publish
    uncovered = [k for k in range(steps) if not result.command_sources.get(k)] if args.controller == "nec" else []
    if ctl.get("swaps", "0") != "0" or ctl.get("failovers", "0") != "0" or result.observer_exits:
        print(f"observer: {ctl.get('swaps', 0)} swap(s), last {ctl.get('last_swap') or '-'}; "
              f"{ctl.get('failovers', 0)} failover(s), last {ctl.get('last_failover') or '-'}; "
              f"active at the end: {ctl.get('active_observer', '?')}; steps without an estimate: {len(uncovered)}")
    for name, code in result.observer_exits.items():
        print(f"warning: observer '{name}' exited with code {code} during the run; the controller "
              f"{'failed over' if ctl.get('failovers', '0') != '0' else 'held the keel (safe state)'}")
    bad = {name: code for name, code in result.exit_codes.items()
           if code not in (0, None) and name not in result.observer_exits}
    if args.json:
        report = {"scenario": scenario.name, "duration_s": duration, "control_period_s": scenario.control_period,
                  "observer": args.observer, "mode": args.mode, "wall_time_s": result.wall_time_s,
                  "late_commands": int(late) if str(late).isdigit() else None,
                  "command_timeouts": int(diag["command_timeouts"]) if "command_timeouts" in diag else None,
                  "rejected_commands": int(diag["rejected_commands"]) if "rejected_commands" in diag else None,
                  "steps_without_command": int(diag["steps_without_command"])
                  if "steps_without_command" in diag else None,
                  "injected_faults": [str(f) for f in faults],
                  "command_latency_p50_ms": _number(diag.get("command_latency_p50_ms")),
                  "command_latency_p99_ms": _number(diag.get("command_latency_p99_ms")),
                  "node_exit_codes": result.exit_codes, "observer_exits": result.observer_exits,
                  "observer_swaps": int(ctl.get("swaps", 0)), "observer_failovers": int(ctl.get("failovers", 0)),
                  "last_swap": ctl.get("last_swap", ""), "last_failover": ctl.get("last_failover", ""),
                  "active_observer_at_end": ctl.get("active_observer"), "steps_without_estimate": len(uncovered),
                  "controllers": {run.controller: run.metrics}}
        _write_json(args.json, report)
    _write_outputs(args, run, plot_runs, f"{scenario.name} over DDS ({args.mode})")
    if bad:
        print(f"hydro launch: error: node(s) did not exit cleanly: {bad} (logs in {result.log_dir})", file=sys.stderr)
        return 1
    return 0
