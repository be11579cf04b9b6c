"""
The design rule over a declared uncertainty range (issue 16), and its check at every corner.

- M0 (`Scenario.nominal_inertias`): `controller.nominal_inertia_ratio` kappa times the M0 of
  the lightest corner of the `uncertainty:` range (the scenario applies it when it loads).
  Too much M0 and the light corners leave the stable region (NEC's linearised loop on
  `nominal` turns unstable at J/M0 = 0.43, where simulation starts to chatter); too little
  and the heavy corners' 1.6 Hz hydraulic mode is left undamped (the outer loop's damping
  scales with M0/J).
- the inner load-pressure loop's bandwidth: the loop at the valve input crosses over near
  omega_p, against the 30 Hz spool and the 1 ms sample and hold, so it sets the gain margin.

`design` searches `PRESSURE_BANDWIDTHS` x `INERTIA_RATIOS` at the middle operating point of
the move, every corner, and keeps the pair with the best worst-corner score (the smallest of
GM / 6 dB, PM / 30 deg, DM / 2 periods; >= 1: the margins hold); that pair is then checked
at every operating point along the move. The observer and the outer loop's bandwidth are
the scenario's: they cross over an order of magnitude below the inner loop. It returns what
it chose, each corner's worst margins, the worst corner and, if the range cannot be held
with these margins, which corner fails and by what.
"""
from __future__ import annotations

import dataclasses
import math

from hydro_plant.scenario import Scenario

from . import margins

PRESSURE_BANDWIDTHS = (130.0, 115.0, 100.0)            # rad/s
INERTIA_RATIOS = (1.0, 1.5, 2.0, 2.5)                  # kappa


def corners_of(scenario: Scenario) -> list[dict]:
    """Return the corners to check: the declared range's, or the scenario's truth alone."""
    return [f for f, _ in scenario.corners()] or [{}]


def score(m: dict) -> float:
    """Return the smallest of GM / 6 dB, PM / 30 deg, DM / 2 periods (0 if unstable)."""
    if not m["stable"] or m.get("valve_saturated"):
        return 0.0
    parts = [(m["gain_margin_dB"] if m["gain_margin_dB"] is not None else math.inf)
             / margins.REQUIRED["gain_margin_dB"]]
    if m["phase_margin_deg"] is not None:
        parts.append(m["phase_margin_deg"] / margins.REQUIRED["phase_margin_deg"])
    if m["delay_margin_periods"] is not None:
        parts.append(m["delay_margin_periods"] / margins.REQUIRED["delay_margin_periods"])
    return max(0.0, min(parts))


def corner_margins(scenario: Scenario, law: str = "nec", middle_only: bool = False) -> list[dict]:
    """Return, per corner, the worst margins over the joints and operating points."""
    out = []
    for factors in corners_of(scenario):
        truth = scenario.with_truth(**factors) if factors else scenario
        times = margins.move_times(truth)
        result = margins.analyse(truth, law, [times[1]] if middle_only else times,
                                 boundaries=False)
        worst = min((j["worst"] for j in result["joints"].values()), key=score)
        short = [s for j in result["joints"].values() for s in j["short_of_required"]]
        out.append({"factors": factors, "worst": worst, "score": score(worst),
                    "short_of_required": short})
    return out


def with_design(scenario: Scenario, pressure_bandwidth: float, ratio: float) -> Scenario:
    """Return the scenario with the inner loop's bandwidth [rad/s] and the M0 ratio set."""
    return dataclasses.replace(scenario, controller={
        **scenario.controller, "pressure_bandwidth": float(pressure_bandwidth),
        "nominal_inertia_ratio": float(ratio)})


def design(scenario: Scenario, law: str = "nec") -> dict:
    """
    Apply the rule and return what it chose and the margins at every corner.

    {"m0_kg_m2", "lightest_corner", "pressure_bandwidth_rad_s", "nominal_inertia_ratio",
    "corners", "worst_corner", "holds", "tried", ...}.
    """
    own = (float(scenario.controller["pressure_bandwidth"]),
           float(scenario.controller["nominal_inertia_ratio"]))
    pairs = [own] + [(w, k) for w in PRESSURE_BANDWIDTHS
                     for k in (INERTIA_RATIOS if scenario.uncertainty else (own[1],))
                     if (w, k) != own]
    tried = []
    for w, k in pairs:
        rows = corner_margins(with_design(scenario, w, k), law, middle_only=True)
        tried.append({"pressure_bandwidth_rad_s": w, "nominal_inertia_ratio": k,
                      "worst_score": min(r["score"] for r in rows)})
    best = max(tried, key=lambda t: t["worst_score"])
    chosen = with_design(scenario, best["pressure_bandwidth_rad_s"],
                         best["nominal_inertia_ratio"])
    corners = corner_margins(chosen, law)
    worst = min(corners, key=lambda r: r["score"])
    lightest = None
    if scenario.uncertainty:
        lightest = min(scenario.corners(), key=lambda c: float(dataclasses.replace(
            scenario, nominal=c[1], uncertainty={}).nominal_inertias.sum()))[0]
    return {"law": law, "m0_kg_m2": [float(m) for m in chosen.nominal_inertias],
            "lightest_corner": lightest,
            "pressure_bandwidth_rad_s": best["pressure_bandwidth_rad_s"],
            "nominal_inertia_ratio": best["nominal_inertia_ratio"],
            "scenario_values": {"pressure_bandwidth_rad_s": own[0],
                                "nominal_inertia_ratio": own[1]},
            "controller_bandwidth_rad_s": float(scenario.controller["controller_bandwidth"]),
            "torque_filter_bandwidth_rad_s": float(scenario.controller["torque_filter_bandwidth"]),
            "observer": dict(scenario.observer), "corners": corners, "worst_corner": worst,
            "holds": not any(r["short_of_required"] for r in corners), "tried": tried}
