"""Figures of a run: the paper's Fig. 3-5 (tracking error per controller, n against n_hat)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hydro_controller.pressure_limits import FIGURES as PRESSURE_LIMITS


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_runs(runs: list, path: str | Path, title: str = "") -> Path:
    """
    Return the run figure.

    For one joint (the keel) the bulb's position error (eq. 59), angle tracking, and true n against
    n_hat (the paper's Fig. 3); for several, `plot_arm_runs` (Fig. 4-5).
    """
    if len(runs[0].joints) > 1:
        return plot_arm_runs(runs, path, title)
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 10), sharex=True)
    ax_err, ax_q, ax_n = axes
    for r in runs:
        log = r.joint_log(0)
        t = log["time"]
        p_err = np.linalg.norm(r.log["end_point_ref"] - r.log["end_point"], axis=1)
        ax_err.plot(t, 1e3 * p_err, label=r.controller, lw=1)
        ax_q.plot(t, np.degrees(log["angle"]), label=f"q ({r.controller})", lw=1)
        if not np.all(np.isnan(log["disturbance_hat"])):
            ax_n.plot(t, 1e-3 * log["disturbance_hat"],
                      label=f"n_hat ({r.controller}, {r.observer} observer)", lw=1)
    if runs:
        log = runs[0].log
        ax_q.plot(log["time"], np.degrees(log["angle_ref"]), "k--", label="q_d", lw=1)
        ax_n.plot(log["time"], 1e-3 * log["disturbance_true"], "k", label="true n", lw=1.2,
                  alpha=0.6)
    ax_err.set_ylabel("bulb position error P_err [mm]")
    ax_err.set_yscale("symlog", linthresh=1.0)
    ax_q.set_ylabel("cant angle [deg]")
    ax_n.set_ylabel("lumped nonlinearity n [kN m]")
    ax_n.set_xlabel("time [s]")
    return _save(plt, fig, axes, title, path, dpi=90)


def _save(plt, fig, axes, title: str, path: str | Path, dpi: int) -> Path:
    """Grid and legend on every panel, the title, and the PNG written (its directory made)."""
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    fig.suptitle(title or "hydro sim")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_arm_runs(runs: list, path: str | Path, title: str = "") -> Path:
    """
    Return the paper's Fig. 4-5 for several axes.

    end-point error in x and in y per controller, the eq. 59 error, and n against n_hat of every
    axis (NEC).
    """
    plt = pyplot()
    joints = runs[0].joints
    fig, axes = plt.subplots(3 + len(joints), 1, figsize=(10, 4 + 2.6 * (2 + len(joints))),
                             sharex=True)
    for r in runs:
        d = r.log["end_point_ref"] - r.log["end_point"]
        t = r.log["time"]
        axes[0].plot(t, 1e3 * d[:, 0], label=r.controller, lw=1)
        axes[1].plot(t, 1e3 * d[:, 1], label=r.controller, lw=1)
        axes[2].plot(t, 1e3 * np.linalg.norm(d, axis=1), label=r.controller, lw=1)
        for j, name in enumerate(joints):
            if not np.all(np.isnan(r.log["disturbance_hat"][:, j])):
                axes[3 + j].plot(t, 1e-3 * r.log["disturbance_hat"][:, j], lw=1,
                                 label=f"n_hat ({r.controller}, {r.observer} observer)")
    for j, name in enumerate(joints):
        axes[3 + j].plot(runs[0].log["time"], 1e-3 * runs[0].log["disturbance_true"][:, j], "k",
                         lw=1.2, alpha=0.6,
                         label=f"true n ({runs[0].controller})")
        axes[3 + j].set_ylabel(f"n, {name} [kN m]")
    axes[0].set_ylabel("x_d - x [mm]")
    axes[1].set_ylabel("y_d - y [mm]")
    axes[2].set_ylabel("P_err (eq. 59) [mm]")
    for ax in axes[:3]:
        ax.set_yscale("symlog", linthresh=1.0)
    axes[-1].set_xlabel("time [s]")
    return _save(plt, fig, axes, title, path, dpi=80)


W = 28           # the controller column: the longest law name, exact_linearization_integral


def format_arm_table(runs: list) -> str:
    """Return the printed summary for several axes: the end point (eq. 59), then each axis."""
    rows = [f"{'controller':{W}s} {'rms P_err':>10s} {'max P_err':>10s} {'rms x':>8s} "
            f"{'rms y':>8s} {'rms z':>8s}",
            f"{'':{W}s} {'[mm]':>10s} {'[mm]':>10s} {'[mm]':>8s} {'[mm]':>8s} {'[mm]':>8s}"]
    for r in runs:
        m = r.metrics
        x, y, z = (1e3 * v for v in m["rms_position_error_xyz_m"])
        rows.append(f"{r.controller:{W}s} {1e3 * m['rms_position_error_m']:10.2f} "
                    f"{1e3 * m['max_position_error_m']:10.2f} {x:8.2f} {y:8.2f} {z:8.2f}")
    rows += ["",
             f"{'controller':{W}s} {'axis':6s} {'rms err':>9s} {'max err':>9s} {'rms n err':>10s} "
             f"{'sat':>6s} {'chatter':>8s} {'limit cycle':>17s} {'max p':>7s} {LIMITS_HEAD} "
             f"{'range':>16s}",
             f"{'':{W}s} {'':6s} {'[mrad]':>9s} {'[mrad]':>9s} {'[kN m]':>10s} {'[%]':>6s} "
             f"{'[V]':>8s} {'[mrad @ Hz]':>17s} {'[bar]':>7s} {LIMITS_UNITS} {'[deg]':>16s}"]
    for r in runs:
        for name, a in r.metrics["axes"].items():
            n_err = ("-" if a["rms_disturbance_error_Nm"] is None
                     else f"{a['rms_disturbance_error_Nm'] / 1e3:.2f}")
            q_range = (f"{math.degrees(a['min_angle_rad']):.1f}.."
                       f"{math.degrees(a['max_angle_rad']):.1f}")
            rows.append(f"{r.controller:{W}s} {name:6s} {1e3 * a['rms_error_rad']:9.3f} "
                        f"{1e3 * a['max_error_rad']:9.3f} {n_err:>10s} "
                        f"{100 * a['valve_saturation_fraction']:6.2f} {_valve(a)} "
                        f"{a['max_pressure_Pa'] / 1e5:7.1f} {_limits(a)} {q_range:>16s}")
    return "\n".join(rows)


# the shares of the steps at a pressure limit (hydro_controller.pressure_limits): the load
# pressure at the torque ceiling, a chamber at its relief pressure, at the tank pressure
LIMITS_HEAD = f"{'at p_L max':>10s} {'relief':>6s} {'tank':>6s}"
LIMITS_UNITS = f"{'[%]':>10s} {'[%]':>6s} {'[%]':>6s}"


def _limits(figures: dict) -> str:
    """Return the three pressure-limit columns [%] of a joint's figures ('-' unknown)."""
    cells = ["-" if figures.get(f) is None else f"{100 * figures[f]:.2f}"
             for f in PRESSURE_LIMITS]
    return f"{cells[0]:>10s} {cells[1]:>6s} {cells[2]:>6s}"


def _valve(figures: dict) -> str:
    """Return the chatter [V] and limit-cycle [mrad @ Hz] columns of a joint's figures."""
    chatter = figures.get("valve_chatter_V")
    amplitude = figures.get("limit_cycle_amplitude_rad")
    cycle = ("none" if amplitude is None
             else f"{1e3 * amplitude:.3f} @ {figures['limit_cycle_frequency_Hz']:.1f}")
    return f"{'-' if chatter is None else f'{chatter:.3f}':>8s} {cycle:>17s}"


def format_table(runs: list) -> str:
    """
    Return the printed summary.

    One row per controller, units in the header (several joints: `format_arm_table`).
    """
    if len(runs[0].joints) > 1:
        return format_arm_table(runs)
    head = (f"{'controller':{W}s} {'rms err':>9s} {'max err':>9s} {'rms P_err':>10s} "
            f"{'max P_err':>10s} {'rms n err':>10s} {'settle':>7s} {'sat':>6s} {'chatter':>8s} "
            f"{'limit cycle':>17s} {'max p':>7s} {LIMITS_HEAD} {'q range':>15s}")
    units = (f"{'':{W}s} {'[mrad]':>9s} {'[mrad]':>9s} {'[mm]':>10s} {'[mm]':>10s} "
             f"{'[kN m]':>10s} {'[s]':>7s} {'[%]':>6s} {'[V]':>8s} {'[mrad @ Hz]':>17s} "
             f"{'[bar]':>7s} {LIMITS_UNITS} {'[deg]':>15s}")
    rows = [head, units]
    for r in runs:
        m = r.metrics
        n_err = ("-" if m["rms_disturbance_error_Nm"] is None
                 else f"{m['rms_disturbance_error_Nm'] / 1e3:.2f}")
        settle = ("-" if m["observer_settle_time_s"] is None
                  else f"{m['observer_settle_time_s']:.3f}")
        q_range = f"{math.degrees(m['min_angle_rad']):.1f}..{math.degrees(m['max_angle_rad']):.1f}"
        rows.append(f"{r.controller:{W}s} {1e3 * m['rms_error_rad']:9.3f} "
                    f"{1e3 * m['max_error_rad']:9.3f} {1e3 * m['rms_position_error_m']:10.2f} "
                    f"{1e3 * m['max_position_error_m']:10.2f} {n_err:>10s} {settle:>7s} "
                    f"{100 * m['valve_saturation_fraction']:6.2f} {_valve(m)} "
                    f"{m['max_pressure_Pa'] / 1e5:7.1f} {_limits(m)} {q_range:>15s}")
    return "\n".join(rows)


def plot_sweep(result, path: str | Path) -> Path:
    """RMS tracking error of each controller against each varied factor (one panel per factor)."""
    plt = pyplot()
    names = result.names
    fig, axes = plt.subplots(1, len(names), figsize=(6 * len(names), 4.5), squeeze=False)
    for ax, (j, name) in zip(axes[0], enumerate(names)):
        for c in result.figures:
            ax.scatter(result.factors[:, j], 1e3 * result.column(c, result.rms_figure), s=10,
                       label=c, alpha=0.7)
        ax.set_yscale("log")
        ax.set_xlabel(f"{name} (truth / nominal)")
        ax.set_ylabel("RMS end-point error P_err (eq. 59) [mm]"
                      if result.rms_figure == "rms_position_error_m"
                      else "RMS tracking error [mrad]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.suptitle(f"{result.scenario}: {len(result.factors)} samples ({result.method})")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_loop_gains(scenario, laws: list[str], path: str | Path) -> Path:
    """Bode plot of each law's loop gain L at the valve input (first joint, middle point)."""
    from hydro_controller.margins import loop_gain_at

    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(10, 8), sharex=True)
    for law in laws:
        omega, loop = loop_gain_at(scenario, law)
        axes[0].semilogx(omega, 20 * np.log10(np.abs(loop)), label=law, lw=1)
        axes[1].semilogx(omega, np.degrees(np.unwrap(np.angle(loop))), label=law, lw=1)
    axes[0].axhline(0.0, color="k", lw=0.8)
    axes[1].axhline(-180.0, color="k", lw=0.8)
    axes[0].set_ylabel("|L| [dB]")
    axes[1].set_ylabel("phase of L [deg]")
    axes[1].set_xlabel("frequency [rad/s]")
    return _save(plt, fig, axes, f"{scenario.name}: loop gain at the valve input", path, dpi=90)
