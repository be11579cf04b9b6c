"""
Soak test of the node suite (`make soak`, part of `make bench`; not of `make test`).

Runs the whole suite in realtime mode, recording every topic, for a long time (10 min by
default) on the `soak` scenario at 1 kHz (--control-period), in the default arrangement of
the nodes (hydro launch's: all composed), and reports at the start (after a warm-up) and at the
end: each process's resident memory, the plant's late commands and command timeouts,
and the message rate of every loop topic as received by an independent subscriber and
as written by the recorder. A leak, a growing queue or a recorder falling behind shows
as a difference between the two columns. Written to docs/soak.md.
"""
from __future__ import annotations

import argparse
import datetime
import os
import shutil
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path


def rss_mib(pid: int) -> float:
    """Resident set size of a process [MiB] (Linux /proc)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


class CountingMonitor:
    """Counts the loop's messages (raw, no decoding) and keeps the newest diagnostics per node."""

    def __init__(self, node) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import Imu, JointState
        from trajectory_msgs.msg import JointTrajectory

        from hydro_ros import ros_interface as ri

        self.kinds = {ri.TRUTH: JointState, ri.REFERENCE: JointTrajectory, ri.ESTIMATE: JointState,
                      ri.VALVE_COMMAND: JointState, ri.HEEL: Imu, ri.JOINT_STATES: JointState}
        self.counts: Counter = Counter()
        self.seen_topics: set[str] = set()
        self.diagnostics: dict[str, dict] = {}
        for topic, kind in self.kinds.items():
            node.create_subscription(kind, topic, lambda data, t=topic: self._on(t), ri.LOOP_QOS,
                                     raw=True)
        node.create_subscription(DiagnosticArray, ri.DIAGNOSTICS, self._on_diagnostics, 50)

    def _on(self, topic: str) -> None:
        self.counts[topic] += 1
        self.seen_topics.add(topic)

    def _on_diagnostics(self, msg) -> None:
        for s in msg.status:
            self.diagnostics[s.name] = {kv.key: kv.value for kv in s.values} | {
                "_level": int.from_bytes(s.level, "little") if isinstance(s.level, bytes)
                else int(s.level),
                "_message": s.message}


def snapshot(processes, monitor: CountingMonitor, bag: Path) -> dict:
    from hydro_bringup.bag.metadata import recorded_counts

    plant = monitor.diagnostics.get("hydro_plant: plant", {})
    return {"wall": time.monotonic(), "rss": {p.name: rss_mib(p.popen.pid) for p in processes},
            "received": dict(monitor.counts), "recorded": recorded_counts(bag),
            "bag_bytes": sum(f.stat().st_size for f in bag.glob("*.mcap")),
            "steps": int(plant.get("steps", 0)), "sim_time": float(plant.get("sim_time_s", 0.0)),
            "late": int(plant.get("late_commands", 0)),
            "timeouts": int(plant.get("command_timeouts", 0)),
            "controller": dict(monitor.diagnostics.get("hydro_controller: nec_controller", {}))}


def report(first: dict, last: dict, window: float, args, machine: str) -> str:
    """
    Return the markdown report.

    Start and end side by side, rates over the window before each.
    """
    def rate(a: dict, b: dict, key: str, topic: str) -> float:
        return (b[key].get(topic, 0) - a[key].get(topic, 0)) / max(b["wall"] - a["wall"], 1e-9)

    s0, s1, e0, e1 = first["before"], first["at"], last["before"], last["at"]
    d_steps_start, d_steps_end = s1["steps"] - s0["steps"], e1["steps"] - e0["steps"]
    late = lambda a, b: (b["late"] - a["late"]) / max(b["steps"] - a["steps"], 1)  # noqa: E731
    lines = [f"# Soak: {args.minutes:g} min realtime, scenario `{args.scenario}` at "
             f"{1 / args.period:.0f} Hz", "",
             f"Measured {datetime.date.today().isoformat()} on {machine} (`make soak`; load "
             f"average {args.load_start:.2f} at the start, {os.getloadavg()[0]:.2f} at the end; "
             f"processes: {args.processes}). Start = "
             f"the {window:g} s window after a {args.warmup:g} s warm-up; end = the last "
             f"{window:g} s.", "",
             "| figure | start | end |", "| --- | --- | --- |",
             f"| sim time [s] | {s1['sim_time']:.1f} | {e1['sim_time']:.1f} |",
             f"| plant steps per wall second | {d_steps_start / window:.1f} | "
             f"{d_steps_end / window:.1f} |",
             f"| real-time factor (sim s per wall s) | {d_steps_start * args.period / window:.3f} "
             f"| {d_steps_end * args.period / window:.3f} |",
             f"| late commands (fraction of steps in the window) | {late(s0, s1):.3f} | "
             f"{late(e0, e1):.3f} |",
             f"| late commands, total | {s1['late']} | {e1['late']} |",
             f"| command timeouts (valve to null), total | {s1['timeouts']} | {e1['timeouts']} |",
             f"| bag size [MiB] | {s1['bag_bytes'] / 2**20:.1f} | {e1['bag_bytes'] / 2**20:.1f} |",
             f"| controller safe state / failovers | {s1['controller'].get('safe_state', '?')} / "
             f"{s1['controller'].get('failovers', '?')} | "
             f"{e1['controller'].get('safe_state', '?')} / "
             f"{e1['controller'].get('failovers', '?')} |"]
    for name in s1["rss"]:
        lines.append(f"| RSS of {name} [MiB] | {s1['rss'][name]:.1f} | {e1['rss'][name]:.1f} |")
    for topic in sorted(s1["received"]):
        lines.append(f"| /{topic} [msg/s] received / recorded | "
                     f"{rate(s0, s1, 'received', topic):.1f} / "
                     f"{rate(s0, s1, 'recorded', '/' + topic):.1f} | "
                     f"{rate(e0, e1, 'received', topic):.1f} / "
                     f"{rate(e0, e1, 'recorded', '/' + topic):.1f} |")
    total_rx, total_rec = sum(e1["received"].values()), sum(e1["recorded"].get("/" + t, 0)
                                                            for t in e1["received"])
    lines += ["",
              f"Messages received on these topics over the run: {total_rx}; in the bag at the "
              f"end: {total_rec} (the recorder flushes every 0.25 s, so the bag trails by at most "
              "that)."]
    return "\n".join(lines) + "\n"


def memory_report(memory: list[tuple[float, dict]]) -> str:
    """
    Return the resident memory of each process minute by minute, and its growth.

    The growth is over the second half of the run [MiB/min]: start-up and the recorder's
    catching up are behind it, so a leak shows as a steady slope and a high-water mark as
    none.
    """
    if len(memory) < 2:
        return ""
    names = list(memory[0][1])
    lines = ["", "Resident memory [MiB], sampled each minute:", "",
             "| minute | " + " | ".join(names) + " |", "| --- |" + " --- |" * len(names)]
    lines += [f"| {t:.1f} | " + " | ".join(f"{rss.get(n, float('nan')):.1f}" for n in names)
              + " |" for t, rss in memory]
    (t_half, half), (t_end, last) = memory[len(memory) // 2], memory[-1]
    growth = {n: (last[n] - half[n]) / max(t_end - t_half, 1e-9) for n in names}
    lines += ["", "Growth over the second half (minute "
              f"{t_half:.1f} to {t_end:.1f}): "
              + ", ".join(f"{n} {g:+.2f} MiB/min" for n, g in growth.items()) + "."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hydro_bringup.bench.soak",
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=10.0,
                        help="wall time to run [min] (default 10)")
    parser.add_argument("--scenario", default="soak",
                        help="scenario (default soak)")
    parser.add_argument("--control-period", type=float, default=1e-3, metavar="S",
                        help="control period [s] the scenario runs at (default 0.001: 1 kHz; 0: "
                             "the scenario's own, 2 ms for soak)")
    parser.add_argument("--warmup", type=float, default=20.0,
                        help="s before the start snapshot (default 20)")
    parser.add_argument("--window", type=float, default=10.0,
                        help="s over which rates are measured (default 10)")
    parser.add_argument("--output", default=str(Path.cwd() / "docs" / "soak.md"),
                        help="report (default docs/soak.md)")
    args = parser.parse_args(argv)
    if args.minutes * 60 < args.warmup + 3 * args.window:
        parser.error("--minutes is too short for the warm-up and two windows")

    from hydro_plant.scenario import resolve

    from .benchmarks import machine
    from hydro_bringup.launch.processes import LaunchError
    from hydro_bringup.launch.run import (SuiteConfig, _check_alive, _start_when_ready,
                                          _wait_for_graph, node_processes, open_monitor_node,
                                          stop_suite)

    scenario = resolve(args.scenario)
    tmp = Path(tempfile.mkdtemp(prefix="hydro_soak_"))
    if args.control_period and args.control_period != scenario.control_period:
        import yaml

        doc = yaml.safe_load(Path(scenario.source).read_text())
        doc["control_period"] = args.control_period
        path = tmp / f"{scenario.name}_{1 / args.control_period:.0f}hz.yaml"
        path.write_text(yaml.safe_dump(doc))
        scenario = resolve(path)
    args.period = scenario.control_period
    bag = tmp / "bag"
    cfg = SuiteConfig(scenario=scenario, mode="realtime", duration=scenario.duration, record=bag,
                      log_dir=tmp / "logs")
    processes = node_processes(cfg, str(Path(scenario.source).resolve()), tmp / "logs")
    args.load_start = os.getloadavg()[0]
    args.processes = " | ".join("+".join(p.node_names[1:] if p.executable == "container"
                                         else p.node_names) for p in processes)
    context, node, executor = open_monitor_node("hydro_soak_monitor")
    monitor = CountingMonitor(node)
    snaps: dict[str, dict] = {}
    memory: list[tuple[float, dict]] = []      # (minute, RSS [MiB] per process), each minute
    try:
        for p in processes:
            p.start()
        _wait_for_graph(node, executor, processes, 60.0)
        _start_when_ready(node, executor, processes, monitor, bag, 60.0)
        t0 = time.monotonic()
        end = t0 + args.minutes * 60.0
        marks = {"start_before": t0 + args.warmup, "start_at": t0 + args.warmup + args.window,
                 "end_before": end - args.window, "end_at": end}
        print(f"soak: {args.minutes:g} min realtime on '{scenario.name}' "
              f"({scenario.control_period * 1e3:g} ms); logs and bag in {tmp}", flush=True)
        last_print = t0
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
            _check_alive(processes)
            now = time.monotonic()
            for mark, at in marks.items():
                if mark not in snaps and now >= at:
                    snaps[mark] = snapshot(processes, monitor, bag)
            if now - last_print > 60.0:
                last_print = now
                s = snapshot(processes, monitor, bag)
                memory.append(((now - t0) / 60.0, s["rss"]))
                print(f"  {(now - t0) / 60:4.1f} min: sim {s['sim_time']:.1f} s, late "
                      f"{s['late']}, RSS {', '.join(f'{k} {v:.0f}' for k, v in s['rss'].items())} "
                      "MiB", flush=True)
        snaps.setdefault("end_at", snapshot(processes, monitor, bag))
    except LaunchError as exc:
        print(f"soak: error: {exc}", file=sys.stderr)
        return 1
    finally:
        codes = stop_suite(processes, context, node, executor, recorder_timeout=60.0)
    from hydro_bringup.bag.metadata import recorded_counts

    final = recorded_counts(bag)          # after the recorder closed the bag
    text = report({"before": snaps["start_before"], "at": snaps["start_at"]},
                  {"before": snaps["end_before"], "at": snaps["end_at"]}, args.window, args,
                  machine())
    received = snaps["end_at"]["received"]
    text += ("\nThe closed bag against what the soak's own subscriber received (it stopped "
             "counting at the end snapshot; the recorder kept recording until the suite "
             "stopped):\n\n| topic | received | in the bag |\n| --- | --- | --- |\n")
    text += "".join(f"| /{t} | {received[t]} | {final.get('/' + t, 0)} |\n"
                    for t in sorted(received))
    text += memory_report(memory)
    bad = {k: v for k, v in codes.items() if v != 0}
    if bad:
        text += f"\nNodes that did not exit cleanly: {bad}\n"
    print(text)
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"written to {out}")
    shutil.rmtree(tmp, ignore_errors=True)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
