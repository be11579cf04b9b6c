"""
Start the node suite, run a scenario over DDS, stop it.

The nodes are the executables `ros2 run` finds: plant_node, trajectory_node, the active
observer, the other observer as shadow standby (unless --no-standby) and nec_controller,
the same for the keel and the crane (the scenario says how many joints). --compose says
which of them share one process (hydro_bringup container, one executor): by default all
of them (the recorder always runs alone).
The launcher waits until every node is on the graph, runs to the end of the scenario,
stops everything (SIGINT, then SIGTERM and SIGKILL after timeouts; also on Ctrl-C) and
prints the same summary as `hydro sim` (--json in the same shape). It exits non-zero
naming the node if one dies or the loop stalls. With several laws (--controller nec pd,
or all) it runs the suite once per law in turn, each with fresh nodes, and reports each;
--json then has every law under "controllers" and each run's own figures under "runs".
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
from dataclasses import dataclass
from pathlib import Path

from hydro_bringup import arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    from hydro_controller.laws import CONTROLLERS
    from hydro_observer.factory import OBSERVERS

    from hydro_bringup.laws import add_controller_argument

    p.add_argument("--scenario", required=True, metavar="NAME_OR_PATH",
                   help="shipped scenario name or YAML file")
    p.add_argument("--duration", type=arguments.duration, metavar="S",
                   help="simulated time [s] (default: the scenario's)")
    p.add_argument("--observer", default="nec", choices=OBSERVERS,
                   help="active observer (default nec)")
    add_controller_argument(p, CONTROLLERS, ["nec"], "control laws, one suite run each")
    p.add_argument("--mode", default="lockstep", choices=("lockstep", "realtime"),
                   help="lockstep: deterministic, equal to hydro sim; realtime: 1 kHz wall clock "
                   "(default lockstep)")
    p.add_argument("--no-standby", action="store_true",
                   help="do not start the other observer as shadow standby")
    p.add_argument("--swap", nargs="*", default=[], metavar="T:NODE",
                   help="swap the active observer to NODE (nec, bilinear or a node name, as for "
                        "hydro swap-observer) at sim time T [s] (repeatable)")
    p.add_argument("--record", metavar="DIR",
                   help="record every topic of the run to this bag directory; one law only")
    p.add_argument("--max-bag-size", type=int, default=0, metavar="BYTES",
                   help="with --record: split a file of the bag when it reaches this size "
                        "[bytes] (default 0: never; at least 1024)")
    p.add_argument("--json", metavar="OUT",
                   help="write the figures as JSON (the shape of hydro sim --json)")
    p.add_argument("--plot", metavar="OUT.png", help="write the tracking-error and n/n_hat figure")
    p.add_argument("--log", metavar="OUT.npz",
                   help="write the per-step log (truth, reference, estimate, command); "
                        "one law only")
    p.add_argument("--inject", nargs="*", default=[], metavar="FAULT",
                   help="inject faults (repeatable): nan|inf|overrange|dropout:START:DURATION "
                        "corrupt or drop the valve command on its way to the plant (through a "
                        "fault_injector node); kill:START:NODE sends NODE SIGKILL; times in sim "
                        "seconds, e.g. nan:1.0:0.05 dropout:2.0:0.2 kill:3.0:nec_observer")
    p.add_argument("--command-wait", type=float, metavar="S",
                   help="lockstep: the plant steps without a command after this wall time [s] "
                        "(default 1.0; 0.02 when a dropout is injected)")
    p.add_argument("--compose", metavar="GROUP[,GROUP]",
                   help="which nodes share a process, each group on one executor (hydro_bringup "
                        "container): NODE+NODE+..., NODE a node name or plant, trajectory, "
                        "controller, nec, bilinear, observers, faults; 'none': every node its own "
                        "process, 'all': one process; nodes in no group run alone (default all: "
                        "the best measured, docs/nodes.md)")
    arguments.add_foxglove_arguments(p, "the running suite (every topic and every node's "
                                     "parameters)")
    p.add_argument("--domain-id", type=arguments.domain_id, metavar="N",
                   help="the ROS domain to run on (default ROS_DOMAIN_ID, else 0); the launch "
                        "refuses to start when suite nodes already run there")
    p.add_argument("--busy-wait", type=float, default=25.0, metavar="S",
                   help="when suite nodes are on the domain at start, wait this long [s] for them "
                        "to leave before refusing (default 25: a process killed a moment ago "
                        "stays on the graph until its 20 s DDS lease ends)")
    p.add_argument("--discovery-wait", type=float, metavar="S",
                   help="look at the domain this long [s] before the nodes join it (default "
                        "HYDRO_DISCOVERY_WAIT if set, else 4: an idle participant is seen only "
                        "when it next announces itself, every 3 s in Fast DDS)")
    p.add_argument("--discovery", choices=DISCOVERY_RANGES, metavar="RANGE",
                   help="how far DDS discovery reaches: LOCALHOST (this host only), SUBNET, OFF "
                        "or SYSTEM_DEFAULT (default ROS_AUTOMATIC_DISCOVERY_RANGE if set, else "
                        "LOCALHOST: any process on the domain can command the valve, so the "
                        "graph stays on this host unless told otherwise)")
    p.add_argument("--netns", nargs="*", default=[], metavar="NODE=NETNS",
                   help="run NODE's process in the network namespace NETNS (ip netns exec; "
                        "root), e.g. plant=keel to put the valve driver on another 'host'; "
                        "a composed NODE takes its whole container, which talks UDPv4 only "
                        "(FASTDDS_BUILTIN_TRANSPORTS, unless set: shared memory would join the "
                        "namespaces); give --discovery SUBNET and ROS_STATIC_PEERS so the "
                        "namespaces find each other")
    p.add_argument("--param", action="append", default=[], metavar="NODE:NAME:=VALUE",
                   help="set a node's parameter at its start (repeatable), as ros2 run's -p "
                        "NAME:=VALUE does, the value read as YAML; e.g. "
                        "nec_controller:estimate_timeout_periods:=5000 (the node validates it "
                        "and refuses to start on a bad one)")
    p.add_argument("--node-logs", metavar="DIR",
                   help="directory for each node's output, kept (default: a temporary directory, "
                        "removed after a run whose nodes all exited 0, kept and named after a "
                        "failure; with several laws a subdirectory per law)")


DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "OFF", "SYSTEM_DEFAULT")


def parse_node_parameters(items: list[str]) -> dict[str, dict]:
    """Return {node: {name: value}} of --param NODE:NAME:=VALUE items (the value as YAML)."""
    import yaml

    from hydro_bringup.errors import UserError

    params: dict[str, dict] = {}
    for item in items:
        target, sep, text = item.partition(":=")
        node, _, name = target.partition(":")
        if not sep or not node or not name:
            raise UserError(f"--param takes NODE:NAME:=VALUE (e.g. "
                            f"nec_controller:controller_bandwidth:=8.0), got {item!r}")
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            value = text
        if not isinstance(value, (bool, int, float, str)):
            raise UserError(f"--param {item}: the value must be a number, a bool or a string")
        params.setdefault(node, {})[name] = value
    return params


def set_domain(args: argparse.Namespace) -> None:
    """
    Set this process's (and so every node's) ROS domain and discovery range from the options.

    Says on stderr how far discovery reaches and how to open it.
    """
    import os

    if args.domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    reach = args.discovery or os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") or "LOCALHOST"
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = reach
    hint = ("this host only; --discovery SUBNET (or ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET) opens "
            "it to the network" if reach == "LOCALHOST" else "open beyond this host: any "
            "process on the domain there sees the loop")
    print(f"hydro launch: ROS domain {os.environ.get('ROS_DOMAIN_ID', '0')}, DDS discovery "
          f"{reach} ({hint})", file=sys.stderr)


def _number(text) -> float | None:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if value == value else None


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@dataclass
class Outcome:
    """One suite run: its figures, its --json report and the error it ended with (None: clean)."""

    run: object                 # hydro_controller.closed_loop.RunResult
    report: dict
    error: str | None = None


COMMON = ("scenario", "duration_s", "control_period_s", "observer", "mode", "joints")


def _combined(outcomes: list[Outcome]) -> dict:
    """
    Return the --json of several runs.

    What they share, every law's figures, and each run's own.
    """
    first = outcomes[0].report
    common = {k: first[k] for k in COMMON if k in first}
    own = [{k: v for k, v in o.report.items() if k not in common and k != "controllers"}
           for o in outcomes]
    return {**common, "controllers": {o.run.controller: o.run.metrics for o in outcomes},
            "runs": {o.run.controller: figures for o, figures in zip(outcomes, own)}}


def _report(args: argparse.Namespace, outcomes: list[Outcome], table, plot, title: str) -> int:
    """--json, --plot, --log and the note where --record wrote the bag; the exit code."""
    import numpy as np

    runs = [o.run for o in outcomes]
    if len(outcomes) > 1:
        print(f"all {len(runs)} laws:")
        print(table(runs))
    if args.json:
        with open(args.json, "w") as fh:
            report = outcomes[0].report if len(outcomes) == 1 else _combined(outcomes)
            json.dump(report, fh, indent=2)
    if args.plot:
        plot(runs, args.plot, title=title)
    if args.log:
        np.savez(args.log, **runs[0].log)
    if args.record:
        print(f"recorded to {args.record}")
    errors = [o.error for o in outcomes if o.error]
    for error in errors:
        print(f"hydro launch: error: {error}", file=sys.stderr)
    return 1 if errors else 0


def run(args: argparse.Namespace) -> int:
    from hydro_plant.durations import check_duration
    from hydro_plant.scenario import resolve

    from hydro_bringup.errors import UserError
    from hydro_bringup.laws import scenario_laws
    from hydro_bringup.outputs import check_outputs
    from hydro_bringup.plots import format_table, plot_runs

    check_outputs({"--json": args.json, "--plot": args.plot, "--log": args.log,
                   "--node-logs": args.node_logs})
    netns = {}
    for item in args.netns:
        node, sep, space = item.partition("=")
        if not sep or not node or not space:
            raise UserError(f"--netns takes NODE=NETNS (e.g. plant=keel), got {item!r}")
        netns[node] = space
    args.netns_of = netns
    args.params_of = parse_node_parameters(args.param)
    from hydro_bringup.launch.run import COMPOSABLE

    unknown = sorted(set(args.params_of) - set(COMPOSABLE) - {"recorder", "live_view"})
    if unknown:
        raise UserError(f"--param names {', '.join(unknown)}: not a node of the suite "
                        f"({', '.join((*COMPOSABLE, 'recorder', 'live_view'))})")
    if not 0.0 <= args.busy_wait <= 600.0:
        raise UserError(f"--busy-wait must be in [0, 600] s, got {args.busy_wait:g}")
    if args.discovery_wait is not None and not 0.0 <= args.discovery_wait <= 60.0:
        raise UserError(f"--discovery-wait must be in [0, 60] s, got {args.discovery_wait:g}")
    scenario = resolve(args.scenario)
    if args.duration is not None:
        check_duration("--duration", args.duration, scenario.control_period)
    laws = scenario_laws(args.controller, scenario)
    if len(laws) > 1 and (args.log or args.record):
        raise UserError(f"--log and --record keep one run: give one law, not {' '.join(laws)} "
                        f"(several laws run the suite once each)")
    if args.record:
        from hydro_bringup.bag.errors import BagError
        from hydro_bringup.bag.writer import prepare_directory

        try:   # fail now, not after the suite started
            prepare_directory(Path(args.record))
            Path(args.record).rmdir()
        except BagError as exc:
            raise UserError(str(exc)) from None
    try:
        args.foxglove_endpoint = arguments.foxglove_endpoint(args)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    launch = _launcher(scenario, args)
    set_domain(args)            # after every check: a bad command line stays one line
    signal.signal(signal.SIGTERM, _raise_interrupt)
    outcomes = []
    for law in laws:
        log_dir = args.node_logs
        if log_dir and len(laws) > 1:
            log_dir = Path(log_dir) / law
        outcome = launch(scenario, args, law, log_dir)
        if outcome is None:
            return 1
        outcomes.append(outcome)
    return _report(args, outcomes, format_table, plot_runs,
                   f"{scenario.name} over DDS ({args.mode})")


def _launcher(scenario, args: argparse.Namespace):
    """Check the options; returns the function that runs the suite for one law."""
    from hydro_bringup.errors import UserError
    from hydro_bringup.launch.faults import parse_fault
    from .swap_observer import observer_node

    swaps = []
    for item in args.swap:
        try:
            t, node = item.split(":", 1)
            swaps.append((float(t), observer_node(node)))
        except ValueError:
            raise UserError(
                f"--swap takes T:NODE (e.g. 3.0:bilinear_observer), got {item!r}") from None
    try:
        faults = [parse_fault(item) for item in args.inject]
    except ValueError as exc:
        raise UserError(f"--inject: {exc}") from None
    from hydro_bringup.launch.run import parse_compose

    try:
        groups = parse_compose(args.compose) if args.compose is not None else None
    except ValueError as exc:
        raise UserError(str(exc)) from None
    command_wait = args.command_wait
    if command_wait is None and any(f.kind == "dropout" for f in faults):
        command_wait = 0.02
    if command_wait is not None and not 1e-3 <= command_wait <= 60.0:
        raise UserError("--command-wait must be in [0.001, 60] s")

    def launch(scenario, args: argparse.Namespace, law: str, log_dir) -> Outcome | None:
        return _launch(scenario, args, law, log_dir, swaps, faults, command_wait, groups)

    return launch


def _launch(scenario, args: argparse.Namespace, law: str, log_dir, swaps: list,
            faults: list, command_wait: float | None, groups: list | None) -> Outcome | None:
    """Return the suite for law `law`; None if it failed (said on stderr)."""
    from hydro_controller.pressure_limits import warnings as pressure_warnings
    from hydro_ros.publisher_guard import parse_seen

    from hydro_bringup.launch.domain_check import DomainBusy, domain_id, named_by_gid
    from hydro_bringup.errors import UserError
    from hydro_bringup.launch.processes import LaunchError
    from hydro_bringup.plots import format_table
    from hydro_bringup.progress import Progress
    from hydro_bringup.launch.run import OBSERVER_NODES, SuiteConfig, run_suite

    cfg = SuiteConfig(scenario=scenario, faults=faults, command_wait=command_wait, compose=groups,
                      netns=args.netns_of, busy_wait=args.busy_wait,
                      discovery_wait=args.discovery_wait, node_params=args.params_of,
                      observer=args.observer, controller=law, mode=args.mode, swaps=swaps,
                      duration=args.duration, standby=not args.no_standby, log_dir=log_dir,
                      record=Path(args.record).resolve() if args.record else None,
                      record_args=["--max-bag-size", str(args.max_bag_size)] if args.max_bag_size
                      else [], foxglove=args.foxglove_endpoint)
    progress = Progress(f"launch {scenario.name} ({law}, {args.mode})", unit="steps")

    if cfg.foxglove:
        print(f"live view: ws://{cfg.foxglove[0]}:{cfg.foxglove[1]} (Foxglove: open connection, "
              "Foxglove WebSocket; the layout: hydro_bringup/config/foxglove_layout.json)",
              flush=True)
    try:
        result = run_suite(cfg, progress)
    except DomainBusy as exc:
        raise UserError(str(exc)) from None
    except LaunchError as exc:
        progress.close()
        print(f"hydro launch: error: {exc}", file=sys.stderr)
        return None
    finally:
        progress.close()
    from hydro_bringup.changes import SCHEDULED, headline, lines, relabel_swap

    run, diag = result.run, result.plant_diagnostics
    duration = args.duration or scenario.duration
    late = diag.get("late_commands", "n/a")
    ctl = result.controller_diagnostics
    changes = result.changes
    observer = args.observer
    if changes and ctl.get("active_observer") not in (None, OBSERVER_NODES[args.observer]):
        observer += f" (swapped while running: {ctl.get('active_observer')} at the end)"
    print(f"scenario {scenario.name}: {scenario.axes} joint(s) "
          f"({', '.join(scenario.joint_names)}), {duration:g} s at "
          f"{scenario.control_period * 1e3:g} ms over DDS ({args.mode}), observer "
          f"{observer}, {result.wall_time_s:.1f} s wall "
          f"({duration / result.wall_time_s:.2f}x real time; the loop from the start "
          f"{result.loop_time_s:.1f} s, {duration / result.loop_time_s:.2f}x); processes "
          f"{' | '.join('+'.join(p) for p in result.processes)}; late commands: {late}; "
          "loop latency "
          f"(measurement out to command in) p50 {diag.get('command_latency_p50_ms', '?')} ms, p99 "
          f"{diag.get('command_latency_p99_ms', '?')} ms")
    print(format_table([run]))
    for line in pressure_warnings({run.controller: run.metrics}):
        print(line)
    asked = [c for c in changes if c.by != SCHEDULED]
    if asked:               # next to the figures: they are of the run as changed
        print(headline(asked))
    if changes:
        print("\n".join(lines(changes, scenario.control_period)))
    if faults:
        print(f"faults injected: {', '.join(map(str, faults))}; plant: "
              f"{diag.get('rejected_commands', '?')} commands rejected, "
              f"{diag.get('steps_without_command', '?')} steps without a command, "
              f"{diag.get('command_timeouts', '?')} with the valve at null (timeout)")
    last_swap = relabel_swap(ctl.get("last_swap") or "", changes)
    steps = len(run.log["time"])
    # a step without an estimate: the controller commanded it from none (or not at all). Read
    # from the commands, which name the estimate they used: an estimate the controller got may
    # still never reach the launcher, when its observer is SIGKILLed in mid-publish
    uncovered = [k for k in range(steps) if not result.command_sources.get(k)] \
        if law == "nec" else []
    if ctl.get("swaps", "0") != "0" or ctl.get("failovers", "0") != "0" or result.observer_exits:
        print(f"observer: {ctl.get('swaps', 0)} swap(s), last {last_swap or '-'}; "
              f"{ctl.get('failovers', 0)} failover(s), last {ctl.get('last_failover') or '-'}; "
              f"active at the end: {ctl.get('active_observer', '?')}; steps without an estimate: "
              f"{len(uncovered)}")
    for name, code in result.observer_exits.items():
        print(f"warning: observer '{name}' exited with code {code} during the run; the controller "
              + ('failed over' if ctl.get('failovers', '0') != '0'
                 else 'held the keel (safe state)'))
    if result.truth_steps_unseen:
        print(f"warning: the launcher never got the truth of {result.truth_steps_unseen} step(s), "
              "even after waiting for their repair: their figures are NaN and the metrics "
              "leave them out", file=sys.stderr)
    bad = {name: code for name, code in result.exit_codes.items()
           if code not in (0, None) and name not in result.observer_exits}

    def count(key: str) -> int | None:
        return int(diag[key]) if key in diag else None

    def named(seen: list) -> list:                  # unknown names resolved by endpoint GID
        return named_by_gid(seen, result.endpoint_names)

    report = {"scenario": scenario.name, "duration_s": duration,
              "control_period_s": scenario.control_period, "observer": args.observer,
              "mode": args.mode, "wall_time_s": result.wall_time_s,
              "joints": scenario.joint_names, "loop_time_s": result.loop_time_s,
              "late_commands": int(late) if str(late).isdigit() else None,
              "command_timeouts": count("command_timeouts"),
              # after the first second of sim time (hydro_ros.lockstep.STARTUP_S)
              "command_timeouts_after_startup": count("command_timeouts_after_startup"),
              "processes": result.processes,
              "cpu_ms_per_step": {k: 1e3 * v for k, v in result.cpu_per_step_s.items()},
              "rejected_commands": count("rejected_commands"),
              "steps_without_command": count("steps_without_command"),
              "injected_faults": [str(f) for f in faults],
              "command_latency_p50_ms": _number(diag.get("command_latency_p50_ms")),
              "command_latency_p99_ms": _number(diag.get("command_latency_p99_ms")),
              "node_exit_codes": result.exit_codes, "observer_exits": result.observer_exits,
              "observer_swaps": int(ctl.get("swaps", 0)),
              "observer_failovers": int(ctl.get("failovers", 0)),
              "last_swap": last_swap, "last_failover": ctl.get("last_failover", ""),
              "active_observer_at_end": ctl.get("active_observer"),
              "steps_without_estimate": len(uncovered),
              "foxglove": (f"ws://{cfg.foxglove[0]}:{cfg.foxglove[1]}" if cfg.foxglove
                           else None),
              # every publisher the plant met on its command topic besides command_source
              "foreign_command_publishers": named(parse_seen(
                  diag.get("foreign_command_publishers_seen", ""))),
              "guarded_steps": count("guarded_steps"),
              # steps the launcher never got the truth of, even after waiting for their
              # repair (their figures are NaN)
              "truth_steps_unseen": result.truth_steps_unseen,
              # what was changed while the run went (step, node, name, old, new, by)
              "changed_while_running": bool(asked),
              "changes": [c.as_dict() for c in changes],
              "controllers": {run.controller: run.metrics}}
    report["foreign_publishers"] = result.foreign
    errors = []
    if bad:
        errors.append(f"node(s) did not exit cleanly: {bad} (logs in {result.log_dir})")
    met = "; ".join(result.foreign or [
        f"{p.get('namespace', '/').rstrip('/')}/{p.get('node')} on {p.get('topic')} (endpoint gid "
        f"{p.get('gid')})" for p in report["foreign_command_publishers"]])
    if met:
        errors.append(f"the run met foreign node(s) on ROS domain {domain_id()}: {met}; the "
                      "nodes held the valve at null while they were there, so the figures are "
                      "not the scenario's")
    return Outcome(run, report, "; ".join(errors) or None)
