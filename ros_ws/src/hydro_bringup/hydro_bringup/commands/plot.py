"""
Plot a recorded run.

Tracking error, n against n_hat, chamber pressures and the valve command (for a several-axis run:
the end point's x, y and eq. 59 error and every axis's n against n_hat). A bag without truth (a
real keel) plots the measured angle and the recorded n_hat alone.
"""
from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", metavar="BAG", help="a bag recorded by hydro launch --record")
    p.add_argument("-o", "--output", required=True, metavar="FIG.png", help="figure to write")
    p.add_argument("--scenario", metavar="NAME_OR_PATH",
                   help="scenario (default: the one the bag was recorded with)")
    p.add_argument("--force", action="store_true",
                   help="use the recorded scenario file even if it changed since the recording")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from hydro_bringup.bag.reader import open_bag, require_intact
    from hydro_controller.closed_loop import RunResult, joint_columns, metrics

    from hydro_bringup.bag.series import recording_notes, scenario_of, step_log
    from hydro_bringup.bag.errors import BagError
    from hydro_bringup.errors import UserError
    from hydro_bringup.outputs import check_outputs
    from hydro_bringup.plots import pyplot, plot_arm_runs

    check_outputs({"--output": args.output})
    try:
        bag = require_intact(open_bag(args.bag))
        scenario = scenario_of(bag, args.scenario, force=args.force)
        log = step_log(bag, scenario, require_truth=False)
    except BagError as exc:
        raise UserError(str(exc)) from None
    steps = log.steps
    _, notes = recording_notes(bag, scenario, log)
    for line in notes:
        print(line)
    if scenario.axes > 1:                                 # several joints: the paper's Fig. 4-5
        arm = log.log(steps, scenario)
        run = RunResult(scenario=scenario.name, controller="recorded", observer="recorded",
                        joints=scenario.joint_names, log=arm, metrics=metrics(arm, scenario))
        plot_arm_runs([run], args.output,
                      title=f"{bag.path.name}: scenario {scenario.name} (recorded)")
        print(f"wrote {args.output} ({np.isfinite(arm['angle'][:, 0]).sum()} steps, "
              f"{scenario.axes} axes)")
        return 0
    data = joint_columns(log.log(steps, scenario), 0)
    t = data["time"]
    plt = pyplot()
    fig, ax = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    ax[0].plot(t, 1e3 * (data["angle_ref"] - data["angle"]), lw=1)
    ax[0].set_ylabel("tracking error q_d - q [mrad]")
    if log.truth:
        ax[1].plot(t, 1e-3 * data["disturbance_true"], "k", lw=1.2, alpha=0.6, label="true n")
    ax[1].plot(t, 1e-3 * data["disturbance_hat"], lw=1, label="n_hat (recorded estimate)")
    ax[1].set_ylabel("n [kN m]")
    ax[1].legend(fontsize=8)
    ax[2].plot(t, 1e-5 * data["pressure_a"], lw=1, label="p_A")
    ax[2].plot(t, 1e-5 * data["pressure_b"], lw=1, label="p_B")
    ax[2].set_ylabel("chamber pressure [bar g]")
    ax[2].legend(fontsize=8)
    ax[3].plot(t, data["valve_volts"], lw=1)
    ax[3].set_ylabel("valve command [V]")
    ax[3].set_xlabel("sim time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    fig.suptitle(f"{bag.path.name}: scenario {scenario.name}, {len(t)} steps"
                 + ("" if log.truth else " (no truth recorded: the measured angle)"))
    fig.tight_layout()
    fig.savefig(args.output, dpi=90)
    plt.close(fig)
    print(f"wrote {args.output} ({np.isfinite(data['angle']).sum()} steps)")
    return 0
