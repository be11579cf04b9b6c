"""Try an observer on a recorded run: feed the recorded measurements and valve commands
through it offline and compare its estimates with the recorded truth (and with the
estimate the run's own observer published), so a new design can be judged on
yesterday's run. Prints RMS errors of q_hat, omega_hat and n_hat.
"""
from __future__ import annotations

import argparse
import json

import numpy as np


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", metavar="BAG", help="a bag recorded by hydro launch --record")
    p.add_argument("--observer", default="nec", choices=("nec", "bilinear"), help="observer to try (default nec)")
    p.add_argument("--scenario", metavar="NAME_OR_PATH", help="design the observer for this scenario "
                   "(default: the one the bag was recorded with)")
    p.add_argument("--design", choices=("lqe", "bandwidth"), help="override the observer design")
    p.add_argument("--observer-bandwidth", type=float, metavar="RAD_S", help="override the bandwidth [rad/s]")
    p.add_argument("--json", metavar="OUT", help="write the figures as JSON")
    p.add_argument("--force", action="store_true",
                   help="use the recorded scenario file even if it changed since the recording")


def rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x ** 2))) if x.size else float("nan")


def run(args: argparse.Namespace) -> int:
    from hydro_observer.factory import make_observer, observe

    from ..bag.series import load_run
    from ..bag.writer import BagError
    from ..errors import UserError
    from ..outputs import check_outputs

    check_outputs({"--json": args.json})
    try:
        bag, scenario, log = load_run(args.bag, args.scenario, force=args.force)
    except BagError as exc:
        raise UserError(str(exc)) from None
    overrides = {k: v for k, v in (("design", args.design), ("observer_bandwidth", args.observer_bandwidth)) if v}
    observer = make_observer(args.observer, scenario, **overrides)
    rows = []
    for m in log.measurements():
        if m.step not in log.truth:
            continue
        volts = log.command.get(m.step - 1, 0.0)
        est = observe(observer, m, volts)
        q, w, n, _, _ = log.truth[m.step]
        rec = log.estimate.get(m.step, (np.nan, np.nan, np.nan))
        rows.append((m.step, est.angle - q, est.speed - w, est.disturbance - n, rec[0] - q, rec[1] - w, rec[2] - n))
    if not rows:
        raise UserError(f"'{args.bag}' has no step with both measurements and truth")
    e = np.array(rows)
    result = {"bag": str(args.bag), "scenario": scenario.name, "steps": len(rows), "observer": args.observer,
              "new": {"rms_angle_error_rad": rms(e[:, 1]), "rms_speed_error_rad_s": rms(e[:, 2]),
                      "rms_disturbance_error_Nm": rms(e[:, 3])},
              "recorded": {"rms_angle_error_rad": rms(e[:, 4]), "rms_speed_error_rad_s": rms(e[:, 5]),
                           "rms_disturbance_error_Nm": rms(e[:, 6])}}
    print(f"{args.bag}: {len(rows)} steps of scenario {scenario.name}")
    print(f"{'estimate':28s} {'rms q err [mrad]':>17s} {'rms w err [mrad/s]':>19s} {'rms n err [kN m]':>17s}")
    for label, key in ((f"{args.observer} observer (offline)", "new"), ("recorded estimate", "recorded")):
        r = result[key]
        print(f"{label:28s} {1e3 * r['rms_angle_error_rad']:17.4f} {1e3 * r['rms_speed_error_rad_s']:19.4f} "
              f"{r['rms_disturbance_error_Nm'] / 1e3:17.3f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    return 0
