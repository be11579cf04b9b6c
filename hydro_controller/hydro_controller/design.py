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
- per law (`tune`): the outer (position) loop's bandwidth omega_c, the law's observer and
  the load-pressure loop's integral. NEC's error over the range is the P load-pressure
  loop's torque lag (which its n-hat cannot see: it acts after the measured torque) over
  the outer loop's stiffness M0 omega_c^2; an integral in that loop, a larger omega_c or M0
  take it down, and the heavy corners' 1.6 Hz mode and the light corners' J/M0 bound all
  three (docs/results.md).

`design` searches `PRESSURE_BANDWIDTHS` x `INERTIA_RATIOS` at the middle operating point of
the move, every corner, and keeps the pair with the best worst-corner score (the smallest of
GM / 6 dB, PM / 30 deg, DM / 2 periods; >= 1: the margins hold); that pair is shared by
every law (M0 and the inner loop are the drive's). Then, per law and by one rule for all,
`tune` runs every candidate of `CONTROLLER_BANDWIDTHS` x `PRESSURE_INTEGRAL_BANDWIDTHS` x the
law's observer knob (`OBSERVER_KNOBS`) x its forms (`LAW_FORMS`: NEC with and without integral
action) at every corner on the compiled loop (`batch`), keeps
the candidates whose valve holds at every corner (saturated in < 2 % of the steps,
`valve_chatter_V` <= 0.1 V, no limit cycle) and whose margins hold at every corner (the
middle of the move first), and picks the smallest worst-corner
RMS tracking error; the pick is checked at every operating point along the move (the next
best if it falls short). It returns what it chose, each corner's worst margins, the worst
corner and, if the range cannot be held with these margins, which corner fails and by what.
`compare` sets the laws so designed side by side at every corner and at the nominal model
itself, where a law built on the model gains most (NEC 7.7x computed torque with an
integrator there on `robust`, 0.17-0.29x at the corners).
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Callable

import numpy as np

from hydro_plant.scenario import Scenario

from . import batch, margins

PRESSURE_BANDWIDTHS = (130.0, 115.0, 100.0)            # rad/s
INERTIA_RATIOS = (1.0, 1.5, 2.0, 2.5)                  # kappa
CONTROLLER_BANDWIDTHS = (6.0, 7.5, 9.0)               # rad/s: omega_c, the outer loop's poles
# rad/s: the load-pressure loop's integral (torque_loop; 0: the P loop), per law
PRESSURE_INTEGRAL_BANDWIDTHS = (0.0, 1.0, 2.0, 5.0)
# per law, the observer's knob and its candidates (`tuning:` keys); laws without an observer
# have none: NEC's LQE by the random-walk intensity of n [(N m)^2/s], ADRC's LESO by its
# bandwidth [rad/s]
OBSERVER_KNOBS = {"nec": ("disturbance_intensity", (1e8, 1e9, 1e10)),
                  "adrc": ("adrc_observer_bandwidth", (50.0, 100.0, 150.0))}
# per law, the forms it comes in (`tuning:` key and its values): NEC as the paper has it
# (eq. 51, 0) and with integral action on its position error, its pole at 1 or 6 rad/s
# (`nec`; 6: computed torque's (s + omega_c)^3 at omega_c 6); the rule picks
LAW_FORMS = {"nec": ("nec_integral_bandwidth", (0.0, 1.0, 6.0))}
# what the valve may do at any corner of the range (issue 16): saturated steps, step to step
# RMS [V] (the suite's 0.1 V on `nominal`)
VALVE_LIMITS = {"valve_saturation_fraction": 0.02, "valve_chatter_V": 0.1}


def corners_of(scenario: Scenario) -> list[dict]:
    """Return the corners to check: the declared range's, or the scenario's truth alone."""
    return [f for f, _ in scenario.corners()] or [{}]


score = margins.margin_score           # the smallest of GM / 6 dB, PM / 30 deg, DM / 2 periods

# how far the design is: (done, total, what is being done); `hydro design` shows it
Report = Callable[[int, int, str], None]


def _quiet(done: int, total: int, what: str) -> None:
    """Report nothing (the default)."""


def corner_margins(scenario: Scenario, law: str = "nec", middle_only: bool = False,
                   stop_below: float | None = None) -> list[dict]:
    """
    Return, per corner, the worst margins over the joints and operating points.

    `stop_below`: stop after the first corner whose score is below it (a candidate that
    already fails needs no more linearisations).
    """
    out = []
    for factors in corners_of(scenario):
        truth = scenario.with_truth(**factors) if factors else scenario
        times = margins.move_times(truth)
        result = margins.analyse(truth, law, [times[1]] if middle_only else times,
                                 boundaries=False)
        # the worst by score over every joint and point (a joint's "worst" is its smallest
        # gain margin, which may not be where the phase margin is smallest)
        worst = min((p for j in result["joints"].values() for p in j["points"]), key=score)
        out.append({"factors": factors, "worst": worst, "score": score(worst),
                    "short_of_required": margins.meets(margins.Margins(**{
                        **worst, "gain_margin_dB": (math.inf if worst["gain_margin_dB"] is None
                                                    else worst["gain_margin_dB"])}))})
        if stop_below is not None and out[-1]["score"] < stop_below:
            break
    return out


def with_design(scenario: Scenario, pressure_bandwidth: float, ratio: float) -> Scenario:
    """Return the scenario with the inner loop's bandwidth [rad/s] and the M0 ratio set."""
    return dataclasses.replace(scenario, controller={
        **scenario.controller, "pressure_bandwidth": float(pressure_bandwidth),
        "nominal_inertia_ratio": float(ratio)})


def with_tuning(scenario: Scenario, law: str, entry: dict) -> Scenario:
    """Return the scenario with `law`'s `tuning:` entry set to `entry` (the others kept)."""
    return dataclasses.replace(scenario, tuning={**scenario.tuning, law: dict(entry)})


def own_tuning(scenario: Scenario, law: str) -> dict:
    """Return the `tuning:` entry `law` runs with as the scenario stands (its own values)."""
    tuned = scenario.for_law(law)
    entry = {"controller_bandwidth": float(tuned.controller["controller_bandwidth"]),
             "pressure_integral_bandwidth": float(tuned.controller["pressure_integral_bandwidth"])}
    for key, _ in law_knobs(law):
        entry[key] = float({**tuned.controller, **tuned.observer}[key])
    return entry


def law_knobs(law: str) -> list[tuple[str, tuple]]:
    """Return `law`'s own knobs beside omega_c and the load-pressure integral: observer, forms."""
    return [k for k in (OBSERVER_KNOBS.get(law), LAW_FORMS.get(law)) if k]


def candidates(scenario: Scenario, law: str) -> list[dict]:
    """
    Return the `tuning:` entries the rule tries for `law`.

    omega_c x the load-pressure integral x its observer's knob x its forms; the scenario's own
    entry first (what is kept when no candidate holds).
    """
    knobs = law_knobs(law)
    grid = [{"controller_bandwidth": w, "pressure_integral_bandwidth": i,
             **dict(zip((key for key, _ in knobs), values))}
            for w in CONTROLLER_BANDWIDTHS for i in PRESSURE_INTEGRAL_BANDWIDTHS
            for values in itertools.product(*(options for _, options in knobs))]
    own = own_tuning(scenario, law)
    return [own] + [g for g in grid if g != own]


def valve_faults(fig: dict) -> list[str]:
    """Return what a run's valve figures break of `VALVE_LIMITS` and the limit cycle."""
    out = []
    for axis, a in fig["axes"].items():
        if a["valve_saturation_fraction"] >= VALVE_LIMITS["valve_saturation_fraction"]:
            out.append(f"{axis}: valve saturated in {100 * a['valve_saturation_fraction']:.1f} %")
        if a["valve_chatter_V"] > VALVE_LIMITS["valve_chatter_V"]:
            out.append(f"{axis}: valve chatter {a['valve_chatter_V']:.3f} V")
        if a.get("limit_cycle_amplitude_rad") is not None:
            out.append(f"{axis}: limit cycle at {a['limit_cycle_frequency_Hz']:.1f} Hz")
    return out


def simulate_corners(scenario: Scenario, law: str, entry: dict) -> dict:
    """Run one candidate at every corner on the compiled loop; its worst RMS and faults."""
    tuned = with_tuning(scenario, law, entry)
    runs = batch.run_many([tuned.with_truth(**f) if f else tuned for f in corners_of(scenario)],
                          law)
    figure = batch.rms_figure(scenario)
    rms = [float(r[figure]) for r in runs]
    return {"tuning": dict(entry), "worst_rms": max(rms) if all(map(np.isfinite, rms))
            else math.inf, "rms_figure": figure,
            "valve_faults": sorted({f for r in runs for f in valve_faults(r)})}


def tune(scenario: Scenario, law: str, entries: list[dict] | None = None,
         progress: Report = _quiet) -> dict:
    """
    Choose `law`'s omega_c and observer by the rule (module docstring); every candidate's figures.

    {"tuning", "tried", "holds", "corners"}: "tried" lists each candidate's worst-corner RMS,
    valve faults and (where checked) worst margin score; "holds" False when no candidate
    keeps the valve and the margins at every corner (then the first entry, the scenario's
    own, is kept). `entries`: the candidates (default `candidates`); `progress` is told of each
    candidate run and each one whose margins are checked.
    """
    entries = candidates(scenario, law) if entries is None else entries
    tried = []
    for i, entry in enumerate(entries):
        progress(i, len(entries), f"{law}: candidates run at every corner")
        tried.append(simulate_corners(scenario, law, entry))
    ranked = sorted((t for t in tried if not t["valve_faults"]), key=lambda t: t["worst_rms"])
    for i, t in enumerate(ranked):
        progress(i, len(ranked), f"{law}: margins of the candidates, best RMS first")
        tuned = with_tuning(scenario, law, t["tuning"])
        rows = corner_margins(tuned, law, middle_only=True, stop_below=1.0)
        t["worst_score"] = min(r["score"] for r in rows)
        if t["worst_score"] < 1.0:
            continue
        corners = corner_margins(tuned, law)
        t["worst_score_along_the_move"] = min(r["score"] for r in corners)
        if not any(r["short_of_required"] for r in corners):
            return {"tuning": t["tuning"], "tried": tried, "holds": True, "corners": corners}
    own = tried[0]["tuning"]          # none holds: the law keeps its tuning, the design says so
    return {"tuning": own, "tried": tried, "holds": False,
            "corners": corner_margins(with_tuning(scenario, law, own), law)}


def inner_design(scenario: Scenario, law: str = "nec",
                 progress: Report = _quiet) -> tuple[Scenario, list[dict]]:
    """
    Return the scenario with the chosen inner loop and M0 ratio, and every pair's score.

    At the scenario's own outer-loop and observer bandwidths (its `tuning:` left out), the
    worst corner's margin score at the middle of the move; the best pair wins.
    """
    base = dataclasses.replace(scenario, tuning={})
    own = (float(scenario.controller["pressure_bandwidth"]),
           float(scenario.controller["nominal_inertia_ratio"]))
    pairs = [own] + [(w, k) for w in PRESSURE_BANDWIDTHS
                     for k in (INERTIA_RATIOS if scenario.uncertainty else (own[1],))
                     if (w, k) != own]
    tried = []
    for i, (w, k) in enumerate(pairs):
        progress(i, len(pairs), "inner loop: margins of each omega_p and M0 ratio")
        rows = corner_margins(with_design(base, w, k), law, middle_only=True)
        tried.append({"pressure_bandwidth_rad_s": w, "nominal_inertia_ratio": k,
                      "worst_score": min(r["score"] for r in rows)})
    best = max(tried, key=lambda t: t["worst_score"])
    return with_design(scenario, best["pressure_bandwidth_rad_s"],
                       best["nominal_inertia_ratio"]), tried


def design(scenario: Scenario, law: str = "nec", outer: bool = True,
           inner: tuple[Scenario, list[dict]] | None = None,
           progress: Report = _quiet) -> dict:
    """
    Apply the rule and return what it chose and the margins at every corner.

    {"m0_kg_m2", "lightest_corner", "pressure_bandwidth_rad_s", "nominal_inertia_ratio",
    "tuning", "corners", "worst_corner", "holds", "tried", "tuning_tried", ...}; `outer`
    False: M0 and the inner loop only, the law's bandwidths as the scenario has them;
    `inner`: `inner_design`'s result to reuse (the baselines get NEC's drive design);
    `progress`: told how far (`Report`).
    """
    chosen, tried = inner if inner is not None else inner_design(scenario, law, progress)
    own = (float(scenario.controller["pressure_bandwidth"]),
           float(scenario.controller["nominal_inertia_ratio"]))
    best = {"pressure_bandwidth_rad_s": float(chosen.controller["pressure_bandwidth"]),
            "nominal_inertia_ratio": float(chosen.controller["nominal_inertia_ratio"])}
    if outer:
        outcome = tune(chosen, law, progress=progress)
        corners, tuning, tuning_tried = outcome["corners"], outcome["tuning"], outcome["tried"]
        chosen = with_tuning(chosen, law, tuning)
    else:
        corners, tuning, tuning_tried = corner_margins(chosen, law), None, []
    own_law = chosen.for_law(law)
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
            "controller_bandwidth_rad_s": float(own_law.controller["controller_bandwidth"]),
            "torque_filter_bandwidth_rad_s": float(scenario.controller["torque_filter_bandwidth"]),
            "observer": dict(own_law.observer),
            "adrc_observer_bandwidth_rad_s": float(own_law.controller["adrc_observer_bandwidth"]),
            "pressure_integral_bandwidth_rad_s": float(
                own_law.controller["pressure_integral_bandwidth"]),
            "nec_integral_bandwidth_rad_s": float(own_law.controller["nec_integral_bandwidth"]),
            "tuning": tuning, "tuning_tried": tuning_tried,
            "own_tuning": tuning_tried[0]["tuning"] if tuning_tried else None,
            "scenario_tuning": dict(scenario.tuning.get(law, {})),
            "corners": corners, "worst_corner": worst,
            "holds": not any(r["short_of_required"] for r in corners), "tried": tried}


def model_point(scenario: Scenario) -> dict | None:
    """Return the nominal model itself (every declared factor 1) if the declared range holds it."""
    if scenario.uncertainty and all(lo <= 1.0 <= hi for lo, hi in scenario.uncertainty.values()):
        return {name: 1.0 for name in scenario.uncertainty}
    return None


def compare(tuned: dict[str, Scenario], first: str, progress: Report = _quiet) -> dict:
    """
    Compare `first` with the best other law, each as designed, at every corner and the model.

    `tuned`: law -> the scenario with its chosen tuning. Where the model is nearly the truth a
    law built on it is nearly exact, so the corners alone would miss where `first` gains
    least. {"figure", "points": [{"factors", "model", "rms": {law: RMS}, "best_other",
    "ratio"}]}, RMS in the scenario's figure (rad, or m at the end point); `progress`: told
    of each law.
    """
    scenario = tuned[first]
    model = model_point(scenario)
    points = corners_of(scenario) + ([model] if model else [])
    figure = batch.rms_figure(scenario)
    rms = {}
    for i, (law, sc) in enumerate(tuned.items()):
        progress(i, len(tuned), "comparison: each law at every corner and the model")
        rms[law] = [float(r[figure]) for r in batch.run_many(
            [sc.with_truth(**f) if f else sc for f in points], law)]
    rows = []
    for i, factors in enumerate(points):
        others = {law: rms[law][i] for law in tuned if law != first}
        best = min(others, key=lambda name: others[name])
        rows.append({"factors": factors, "model": factors is model,
                     "rms": {law: rms[law][i] for law in tuned}, "best_other": best,
                     "ratio": rms[first][i] / others[best] if others[best] > 0 else math.inf})
    return {"figure": figure, "points": rows}
