"""
Try an observer on a recorded run.

Feed the recorded measurements and valve commands through it offline and compare its estimates with
the recorded truth (and with the estimate the run's own observer published), so a new design can be
judged on yesterday's run. A bag without truth (a real keel) compares the observer with the
measured angle and speed (its innovations) and with the run's own estimate, and says so. Prints RMS
errors of q_hat, omega_hat and n_hat, and the recorded run's valve figures per joint (saturation
fraction, chatter = RMS step-to-step change of the command, limit cycle of the tracking error:
`hydro_controller.valve_figures`).
"""
from __future__ import annotations

import argparse
import json

import numpy as np


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", metavar="BAG", help="a bag recorded by hydro launch --record")
    p.add_argument("--observer", default="nec", choices=("nec", "bilinear"),
                   help="observer to try (default nec)")
    p.add_argument("--scenario", metavar="NAME_OR_PATH",
                   help="design the observer for this scenario "
                   "(default: the one the bag was recorded with)")
    p.add_argument("--design", choices=("lqe", "bandwidth"), help="override the observer design")
    p.add_argument("--observer-bandwidth", type=float, metavar="RAD_S",
                   help="override the bandwidth [rad/s]")
    p.add_argument("--json", metavar="OUT", help="write the figures as JSON")
    p.add_argument("--force", action="store_true",
                   help="use the recorded scenario file even if it changed since the recording")


def rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x ** 2))) if x.size else float("nan")


def _figures(e: np.ndarray) -> dict:
    return {"rms_angle_error_rad": rms(e[:, 0]), "rms_speed_error_rad_s": rms(e[:, 1]),
            "rms_disturbance_error_Nm": rms(e[:, 2])}


VALVE_FIGURES = ("valve_saturation_fraction", "valve_chatter_V", "limit_cycle_amplitude_rad",
                 "limit_cycle_frequency_Hz")


def _valve_rows(valve: dict) -> list[str]:
    """Return the printed valve figures of the recorded run, one line per joint."""
    rows = [f"{'recorded valve':36s} {'sat [%]':>17s} {'chatter [V]':>19s} "
            f"{'limit cycle [mrad @ Hz]':>24s}"]
    for name, v in valve.items():
        cycle = ("none" if v["limit_cycle_amplitude_rad"] is None else
                 f"{1e3 * v['limit_cycle_amplitude_rad']:.3f} @ "
                 f"{v['limit_cycle_frequency_Hz']:.1f}")
        rows.append(f"{name:36s} {100 * v['valve_saturation_fraction']:17.2f} "
                    f"{v['valve_chatter_V']:19.3f} {cycle:>24s}")
    return rows


def run(args: argparse.Namespace) -> int:
    from hydro_controller.closed_loop import metrics
    from hydro_controller.pressure_limits import FIGURES as PRESSURE_LIMITS, warnings
    from hydro_observer.factory import make_observers, observe

    from hydro_bringup.bag.series import load_run, recording_notes
    from hydro_bringup.bag.errors import BagError
    from hydro_bringup.errors import UserError
    from hydro_bringup.outputs import check_outputs

    check_outputs({"--json": args.json})
    try:
        bag, scenario, log = load_run(args.bag, args.scenario, force=args.force,
                                      require_truth=False)
    except BagError as exc:
        raise UserError(str(exc)) from None
    overrides = {k: v for k, v in (("design", args.design),
                                   ("observer_bandwidth", args.observer_bandwidth)) if v}
    observers = make_observers(args.observer, scenario, **overrides)
    n = scenario.axes
    truth = bool(log.truth)
    new, recorded, between, compared = [], [], [], 0
    nan3 = ([np.nan] * n,) * 3
    notes, note_lines = recording_notes(bag, scenario, log)
    steps = log.steps
    for step, readings in log.measurements(scenario):
        # the loop's steps 0 .. steps-1, as hydro launch's figures (the last state has no step)
        if (truth and step not in log.truth) or step >= steps:
            continue
        volts = log.command.get(step - 1, [0.0] * n)
        estimates = [observe(o, r, v) for o, r, v in zip(observers, readings, volts)]
        if truth:
            position, velocity, effort = (np.array(v[:n]) for v in log.truth[step])
        else:      # against the measurements: q and omega's innovations; n has no reference
            position = np.array([r.angle for r in readings])
            velocity = np.array([r.speed for r in readings])
            effort = np.full(n, np.nan)
        rec = np.array(log.estimate.get(step, nan3)).T                     # (joints, 3)
        reference = np.stack([position, velocity, effort], axis=1)
        mine = np.array([[e.angle, e.speed, e.disturbance] for e in estimates])
        new.append(mine - reference)
        recorded.append(rec - reference)
        between.append(mine - rec)
        compared += 1
    if not compared:
        raise UserError(f"'{args.bag}' has no step with both measurements and truth")
    # (steps, joints, 3): against the truth, or without it against the measurements
    errors = {"new": np.array(new), "recorded": np.array(recorded)}
    if not truth:
        errors["new_minus_recorded"] = np.array(between)
    result = {"bag": str(args.bag), "scenario": scenario.name, **notes,
              "compared_steps": compared, "observer": args.observer, "truth": truth,
              **{key: _figures(e.reshape(-1, 3)) for key, e in errors.items()},
              "axes": {name: {key: _figures(e[:, j]) for key, e in errors.items()}
                       for j, name in enumerate(scenario.joint_names)}}
    recorded_figures = metrics(log.log(steps, scenario), scenario)["axes"]
    result["valve"] = {name: {k: a[k] for k in VALVE_FIGURES}
                       for name, a in recorded_figures.items()}
    result["pressure_limits"] = {name: {k: a[k] for k in PRESSURE_LIMITS}
                                 for name, a in recorded_figures.items()}
    print(f"{args.bag}: {steps} steps of scenario {scenario.name} ({n} "
          f"joint{'s' if n > 1 else ''})")
    for line in note_lines:
        print(line)
    labels = ((f"{args.observer} observer (offline)", "new"), ("recorded estimate", "recorded"))
    if not truth:
        print(f"no truth in '{args.bag}' (a real keel's recording): the {args.observer} observer "
              "and the run's estimate are compared with the measured q and omega (innovations), "
              "and with each other (n too)")
        labels = ((f"{args.observer} observer - measured", "new"),
                  ("recorded estimate - measured", "recorded"),
                  (f"{args.observer} observer - recorded", "new_minus_recorded"))
    print(f"{'estimate':36s} {'rms q err [mrad]':>17s} {'rms w err [mrad/s]':>19s} "
          f"{'rms n err [kN m]':>17s}")
    for name, figures in result["axes"].items():
        for label, key in labels:
            r = figures[key]
            print(f"{(name + ': ' + label if n > 1 else label):36s} "
                  f"{1e3 * r['rms_angle_error_rad']:17.4f} "
                  f"{1e3 * r['rms_speed_error_rad_s']:19.4f} "
                  f"{r['rms_disturbance_error_Nm'] / 1e3:17.3f}")
    print("\n".join(_valve_rows(result["valve"])))
    for line in warnings({"the recorded run": {"axes": result["pressure_limits"]}}):
        print(line)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    return 0
