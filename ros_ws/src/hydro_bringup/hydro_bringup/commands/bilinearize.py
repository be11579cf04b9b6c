"""
Print the bilinear model x_dot = A x + (sign(u) N x + b) u of a parameter set and its fit.

Both ways of docs/DESIGN.md §2 are shown: the analytic model from the physical parameters and
a least-squares identification from an open-loop run of the truth plant (valve doublets,
sensor noise on). Each is validated on valve step responses that were not used for
fitting (steps of +/-0.5..2 V from holds at -15, 0 and 15 deg); the figures are the
NRMSE ||x_model - x_true|| / ||x_true - mean|| of q, omega and p_L.
"""
from __future__ import annotations

import argparse
import json

from hydro_bringup import arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--params", default="keel_vo70",
                   help="parameter set name or YAML path (default keel_vo70)")
    p.add_argument("--working-load-pressure", type=float, default=None, metavar="PA",
                   help="load pressure the orifice law is linearised at [Pa] (default (p_S - "
                   "p_T)/3)")
    p.add_argument("--identification-duration", type=arguments.duration, default=20.0, metavar="S",
                   help="length of the identification run [s] (default 20)")
    p.add_argument("--seed", type=int, default=1,
                   help="seed of the identification input and noise (default 1)")
    p.add_argument("--json", metavar="OUT", help="also write the matrices and figures as JSON")


def run(args: argparse.Namespace) -> int:
    from hydro_plant import bilinear, parameters
    from hydro_plant.identification.excitation import (run_open_loop, step_experiments,
                                                       valve_doublets)

    from hydro_plant.durations import check_duration

    from hydro_bringup.errors import UserError
    from hydro_bringup.outputs import check_outputs

    check_outputs({"--json": args.json})
    if not args.identification_duration >= 1.0:
        raise UserError("--identification-duration must be at least 1 s")
    check_duration("--identification-duration", args.identification_duration, 1e-3)
    params = parameters.load(args.params)
    dt = 1e-3
    validation = step_experiments(params, dt)
    analytic = bilinear.analytic(params, working_load_pressure=args.working_load_pressure)
    u_id = valve_doublets(args.identification_duration, dt, seed=args.seed, amplitude=(0.5, 2.0))
    x_id = run_open_loop(params, u_id, dt, sensor_noise=True, seed=args.seed)
    identified = bilinear.identify(u_id, x_id, dt)
    report = {"params": params.name, "models": {}}
    for model in (analytic, identified):
        fit = bilinear.validate(model, validation, dt)
        print(model.describe())
        print("  validation NRMSE on valve step responses: " + ", ".join(
            f"{name} {value * 100:.1f} %" for name, value in fit.items()))
        print()
        report["models"][model.source] = {"A": model.A.tolist(), "N": model.N.tolist(),
                                          "b": model.b.tolist(),
                                          "C": model.C.tolist(), "nrmse": fit}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=2)
    return 0
