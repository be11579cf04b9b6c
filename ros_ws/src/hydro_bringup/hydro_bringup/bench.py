"""Benchmarks of the hydro suite (`make bench`): each figure with its reference, measured in one run.

Absolute times on shared machines are noisy, so every line is a ratio against a
reference measured in the same process, right before or after. Results are printed
and written to docs/benchmarks.md with the machine's description and the date.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import time
from pathlib import Path
from typing import Callable

import numpy as np

def plant_speed(sim_seconds: float = 20.0, reference_seconds: float = 0.5) -> dict:
    """Plant steps per wall second at 1 kHz control against solve_ivp once per control period."""
    from scipy.integrate import solve_ivp

    from hydro_plant import dynamics as dyn
    from hydro_plant import parameters
    from hydro_plant.plant import HydrostaticDrive

    params = parameters.load("keel_vo70")
    volts = lambda t: 3.0 * np.sign(np.sin(2 * np.pi * t / 4.0))  # noqa: E731  valve reversals every 2 s

    def ours() -> float:
        plant = HydrostaticDrive(params, sensor_noise=False)
        plant.step(0.0)                                   # compile outside the timing
        plant = HydrostaticDrive(params, sensor_noise=False)
        n = int(sim_seconds / plant.control_period)
        start = time.perf_counter()
        for _ in range(n):
            plant.step(volts(plant.time))
        return n / (time.perf_counter() - start)

    def reference() -> float:
        plant = HydrostaticDrive(params, sensor_noise=False)
        c, heel, imp, dt = plant.constants, plant.heel, plant.impacts, plant.control_period
        dx = np.empty(6)

        def f(t, x, u):
            dyn.rhs(x, u, t, c, heel, imp, dx)
            return dx.copy()

        x, n = plant.state.copy(), int(reference_seconds / dt)
        start = time.perf_counter()
        for k in range(n):
            x = solve_ivp(f, (k * dt, (k + 1) * dt), x, args=(volts(k * dt),)).y[:, -1]
        return n / (time.perf_counter() - start)

    steps_per_s = ours()
    ref_per_s = reference()
    return {"figure": "plant: control steps per wall second at 1 kHz (keel_vo70)",
            "value": steps_per_s, "unit": "steps/s", "reference": ref_per_s,
            "reference_name": "solve_ivp (RK45) once per control period, same RHS",
            "ratio": steps_per_s / ref_per_s,
            "note": f"{steps_per_s / 1000.0:.0f} simulated seconds per wall second"}


BENCHMARKS: dict[str, Callable[[], dict]] = {"plant": plant_speed}


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()} {platform.release()}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hydro_bringup.bench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", metavar="NAME",
                        help=f"benchmarks to run (default all: {', '.join(BENCHMARKS)})")
    parser.add_argument("--output", default=str(Path.cwd() / "docs" / "benchmarks.md"),
                        help="markdown file to write (default docs/benchmarks.md)")
    args = parser.parse_args(argv)
    unknown = [n for n in args.names if n not in BENCHMARKS]
    if unknown:
        parser.error(f"unknown benchmark(s) {', '.join(unknown)}; known: {', '.join(BENCHMARKS)}")
    rows = []
    for name in args.names or list(BENCHMARKS):
        r = BENCHMARKS[name]()
        rows.append(r)
        print(f"{r['figure']}: {r['value']:.4g} {r['unit']}; reference ({r['reference_name']}): "
              f"{r['reference']:.4g} {r['unit']}; ratio {r['ratio']:.1f}x  [{r['note']}]", flush=True)
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    lines = ["# Benchmarks", "", f"Measured {datetime.date.today().isoformat()} on {machine()}.",
             "Each figure is a ratio against a reference measured in the same run (`make bench`).", "",
             "| figure | value | reference | ratio |", "| --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['figure']} | {r['value']:.4g} {r['unit']} ({r['note']}) | "
                     f"{r['reference']:.4g} {r['unit']}: {r['reference_name']} | {r['ratio']:.1f}x |")
    out.write_text("\n".join(lines) + "\n")
    print(f"written to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
