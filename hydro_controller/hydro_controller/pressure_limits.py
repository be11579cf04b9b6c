"""
A drive at its pressure limits: how often a run's chambers were there, said out loud.

Three limits of a valve-controlled motor (docs/DESIGN.md §1), each a share of a joint's steps,
of the true chamber pressures (gauge, as the plant integrates them):
- `load_pressure_at_limit_fraction`: the load pressure |p_A - p_B| at or above
  LOAD_LIMIT_SHARE of the supply-to-tank span p_S - p_T. The motor's torque is then at its
  ceiling: the valve's flow there is at most sqrt(1 - 0.9) = 32 % of its no-load flow, and
  what the law asks beyond it the oil cannot give;
- `pressure_at_relief_fraction`: a chamber at or above its relief valve's cracking pressure
  (a slam or an overrunning load driving the motor as a pump);
- `pressure_at_tank_floor_fraction`: a chamber at or below the tank pressure (the make-up
  check valve feeding it: nothing lower to draw on, cavitation next).
A step at a limit is the drive's error, not the law's. Every figure set (`closed_loop.metrics`,
the compiled `batch.figures`, sweeps, `hydro evaluate` of a bag) carries the three per joint;
the commands print one warning line per law and joint where one is not zero.
"""
from __future__ import annotations

import numpy as np

FIGURES = ("load_pressure_at_limit_fraction", "pressure_at_relief_fraction",
           "pressure_at_tank_floor_fraction")
LOAD_LIMIT_SHARE = 0.9      # of p_S - p_T: the load pressure counted as at the torque ceiling


def shares(pressure_a: np.ndarray, pressure_b: np.ndarray, supply_pressure: float,
           relief_pressure: float, tank_pressure: float) -> dict[str, float | None]:
    """
    Return the three shares of one joint's steps (gauge pressures [Pa], per step).

    Over the steps that have both pressures (a realtime run over DDS may miss some); None for
    a run without any.
    """
    pa, pb = np.asarray(pressure_a, dtype=float), np.asarray(pressure_b, dtype=float)
    known = np.isfinite(pa) & np.isfinite(pb)
    if not known.any():
        return {name: None for name in FIGURES}
    pa, pb = pa[known], pb[known]
    limit = LOAD_LIMIT_SHARE * (supply_pressure - tank_pressure)
    return {"load_pressure_at_limit_fraction": float(np.mean(np.abs(pa - pb) >= limit)),
            "pressure_at_relief_fraction":
            float(np.mean(np.maximum(pa, pb) >= relief_pressure)),
            "pressure_at_tank_floor_fraction":
            float(np.mean(np.minimum(pa, pb) <= tank_pressure))}


WHAT = {"load_pressure_at_limit_fraction": f"the load pressure at {100 * LOAD_LIMIT_SHARE:.0f} % "
        "of supply to tank or more (the torque ceiling)",
        "pressure_at_relief_fraction": "a chamber at its relief pressure",
        "pressure_at_tank_floor_fraction": "a chamber at the tank pressure (the make-up valve's "
        "floor)"}
_BLAME = "the error there is the hydraulics', not the law's"


def warnings(runs: dict[str, dict]) -> list[str]:
    """
    Return one line per law and joint whose drive reached a pressure limit (none: []).

    `runs`: law -> figures (`closed_loop.metrics`' shape, with "axes").
    """
    out = []
    for law, figures in runs.items():
        for joint, a in figures.get("axes", {}).items():
            said = [f"{WHAT[f]} in {100 * a[f]:.2f} % of the steps" for f in FIGURES if a.get(f)]
            if said:
                out.append(f"warning: {law}, {joint}: the drive at its limit: {'; '.join(said)}; "
                           f"{_BLAME}")
    return out


def sweep_warnings(summary: dict[str, dict], samples: int) -> list[str]:
    """
    Return one line per law whose drive reached a pressure limit in any sample (none: []).

    `summary`: `SweepResult.summary()` (law -> figures, each limit with its spread and
    "samples", the count where it is not zero).
    """
    out = []
    for law, s in summary.items():
        said = [f"{WHAT[f]} in {s[f]['samples']} of {samples} samples (up to "
                f"{100 * s[f]['worst']:.2f} % of their steps)" for f in FIGURES
                if s.get(f, {}).get("samples")]
        if said:
            out.append(f"warning: {law}: the drive at its limit: {'; '.join(said)}; {_BLAME}")
    return out
