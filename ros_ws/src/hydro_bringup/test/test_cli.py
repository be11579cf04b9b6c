"""The hydro command line: help on every subcommand, clear one-line errors, real figures."""
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from hydro_bringup.cli import SUBCOMMANDS, main
from hydro_testing import hydro


@pytest.mark.slow                  # one hydro process per subcommand: 1-2 s each, 15-20 s in all
@pytest.mark.parametrize("command", sorted(SUBCOMMANDS))
def test_every_subcommand_has_help(command):
    out = hydro(command, "--help")
    assert out.returncode == 0 and f"usage: hydro {command}" in out.stdout


def _options():
    """Yield (command, option, argparse action) of every option of every subcommand."""
    import argparse

    from hydro_bringup.cli import build_parser

    def walk(name, parser):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub, subparser in action.choices.items():
                    yield from walk(f"{name} {sub}".strip(), subparser)
            elif action.option_strings and action.nargs != 0 and not action.required:
                yield name, action.option_strings[-1], action

    yield from walk("", build_parser())


UNITS = {"S": "[s]", "BYTES": "[bytes]", "HZ": "Hz", "RAD_S": "rad/s", "PA": "Pa"}


def test_every_option_says_its_default_and_unit():
    missing = []
    for command, option, action in _options():
        text, default = action.help or "", action.default
        if not (default is None or default is False or default == []) and "default" not in text:
            missing.append(f"hydro {command} {option}: no default ({default!r}): {text}")
        unit = UNITS.get(action.metavar)
        # a unit in brackets, or after a number ("default 0.25 s")
        after_number = r"\d " + re.escape((unit or "").strip("[]")) + r"\b"
        if unit and unit not in text and not re.search(after_number, text):
            missing.append(f"hydro {command} {option} {action.metavar}: no unit {unit}: {text}")
    assert not missing, "\n".join(missing)
    helps = {(c, o): a.help for c, o, a in _options()}
    assert "[s]" in helps["swap-observer", "--timeout"] and "default 10" in helps[
        "swap-observer", "--timeout"]
    for command, option, default in (("record", "--compression", "default zstd"),
                                     ("record", "--max-bag-size", "default 0"),
                                     ("record", "--max-bag-duration", "default 0"),
                                     ("launch", "--max-bag-size", "default 0")):
        assert default in helps[command, option], (command, option)


def test_the_foxglove_client_is_a_command_with_help():
    out = subprocess.run([sys.executable, "-m", "hydro_bringup.live.foxglove_client", "--help"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    assert "usage: python -m hydro_bringup.live.foxglove_client" in out.stdout
    assert "--set" in out.stdout and "default ws://127.0.0.1:8765" in out.stdout
    down = subprocess.run([sys.executable, "-m", "hydro_bringup.live.foxglove_client", "--url",
                           "ws://127.0.0.1:9", "--timeout", "0.2"],
                          capture_output=True, text=True, timeout=60)
    assert down.returncode == 2
    assert down.stderr.startswith("foxglove_client: cannot connect to ws://127.0.0.1:9")


def test_unknown_parameter_set_is_one_line_and_exit_2():
    out = hydro("bilinearize", "--params", "no_such_set")
    assert out.returncode == 2
    assert out.stderr.strip() == ("hydro bilinearize: error: no parameter set named "
                                  "'no_such_set'; shipped: bench_rig, keel_vo70")


@pytest.mark.slow
def test_bilinearize_reports_the_fit_of_both_models(tmp_path, capsys):
    out_json = tmp_path / "bls.json"
    assert main(["bilinearize", "--params", "keel_vo70", "--identification-duration", "10",
                 "--json", str(out_json)]) == 0
    printed = capsys.readouterr().out
    assert "validation NRMSE on valve step responses" in printed
    report = json.loads(out_json.read_text())
    analytic = report["models"]["analytic"]
    assert analytic["nrmse"]["load_pressure"] < 0.10
    # flow gain falls with load pressure
    assert len(analytic["A"]) == 3 and analytic["N"][2][2] < 0.0


@pytest.mark.slow
def test_sim_writes_the_documented_json_and_the_figure(tmp_path):
    out_json, out_png = tmp_path / "run.json", tmp_path / "run.png"
    assert main(["sim", "--scenario", "mismatch", "--controller", "all", "--duration", "3",
                 "--json", str(out_json),
                 "--plot", str(out_png)]) == 0
    report = json.loads(out_json.read_text())
    assert report["scenario"] == "mismatch" and report["duration_s"] == 3.0
    # the seven laws (issue 15: the strong baselines with the paper's three and PD)
    assert set(report["controllers"]) == {"nec", "exact_linearization",
                                          "exact_linearization_integral", "adrc", "arc", "pd",
                                          "bls_quadratic"}
    keys = {"rms_error_rad", "max_error_rad", "rms_position_error_m", "max_position_error_m",
            "rms_disturbance_error_Nm", "observer_settle_time_s", "valve_saturation_fraction",
            "max_pressure_Pa",
            "min_angle_rad", "max_angle_rad", "valve_chatter_V", "limit_cycle_amplitude_rad",
            "limit_cycle_frequency_Hz"}
    for name, figures in report["controllers"].items():
        assert keys <= set(figures), name
    # no observer: null
    assert report["controllers"]["pd"]["rms_disturbance_error_Nm"] is None
    assert report["controllers"]["nec"]["rms_disturbance_error_Nm"] > 0
    nec, el = report["controllers"]["nec"], report["controllers"]["exact_linearization"]
    assert nec["rms_error_rad"] < el["rms_error_rad"]
    assert out_png.stat().st_size > 10_000 and out_png.read_bytes()[:4] == b"\x89PNG"


def test_sim_refuses_a_bad_scenario_in_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("params: keel_vo70\nduration: 2\ntrajectory: {kind: tack, start_deg: 30}\n")
    out = hydro("sim", "--scenario", str(bad))
    assert (out.returncode == 2 and "needs 'end_deg'" in out.stderr
            and "Traceback" not in out.stderr)
    out = hydro("sim", "--scenario", "no_such")
    assert out.returncode == 2 and ("no scenario named 'no_such'; shipped: demo, "
                                    "identification, identification_back, impact, mismatch, "
                                    "multi_axis, "
                                    "multi_axis_nominal, multi_axis_robust, nominal, offshore, "
                                    "robust, soak" in out.stderr)


@pytest.mark.slow                  # three-axis closed-loop runs
def test_sim_runs_several_axes_with_per_axis_figures_and_the_end_point_error(tmp_path):
    out_json, out_png = tmp_path / "arm.json", tmp_path / "arm.png"
    res = hydro("sim", "--scenario", "multi_axis", "--duration", "2", "--json", str(out_json),
                "--plot", str(out_png))
    assert res.returncode == 0, res.stderr
    assert "max eig(M0 M(q)^-1) along the reference" in res.stdout
    report = json.loads(out_json.read_text())
    assert (report["joints"] == ["slew", "boom", "jib"]
            and len(report["nominal_inertias_kg_m2"]) == 3)
    # every law but bls_quadratic (one joint only)
    assert set(report["controllers"]) == {"nec", "exact_linearization",
                                          "exact_linearization_integral", "adrc", "arc", "pd"}
    for name, figures in report["controllers"].items():
        assert set(figures["axes"]) == {"slew", "boom", "jib"}, name
        assert 0 < figures["rms_position_error_m"] <= figures["max_position_error_m"]
        rms_xyz = np.array(figures["rms_position_error_xyz_m"])
        assert figures["rms_position_error_m"] == pytest.approx(np.sqrt(np.sum(rms_xyz ** 2)),
                                                                rel=1e-9)
        for axis in figures["axes"].values():
            assert {"rms_error_rad", "max_error_rad", "rms_disturbance_error_Nm",
                    "valve_saturation_fraction", "valve_chatter_V",
                    "limit_cycle_amplitude_rad", "max_pressure_Pa"} <= set(axis)
    assert report["controllers"]["pd"]["axes"]["boom"]["rms_disturbance_error_Nm"] is None
    assert out_png.stat().st_size > 10_000
    out = hydro("sim", "--scenario", "multi_axis", "--controller", "bls_quadratic")
    assert out.returncode == 2 and ("has 3 joints: --controller must be one of nec, "
                                    "exact_linearization, exact_linearization_integral, adrc, "
                                    "arc, pd") in out.stderr


@pytest.mark.slow                  # three-axis closed-loop runs
def test_sweep_of_several_axes_compares_the_end_point_error(tmp_path):
    out_json = tmp_path / "arm_sweep.json"
    res = hydro("sweep", "--scenario", "multi_axis", "--duration", "2", "--vary",
                "payload_factor=0.6:1.6",
                "--vary", "friction_factor=0.5:3", "--samples", "3", "--json", str(out_json))
    assert res.returncode == 0, res.stderr
    assert "rms P_err median" in res.stdout and "[mm]" in res.stdout
    report = json.loads(out_json.read_text())
    assert report["varied"] == {"payload_factor": [0.6, 1.6], "friction_factor": [0.5, 3.0]}
    assert len(report["runs"]) == 3
    for r in report["runs"]:
        assert set(r["nec"]["axes"]) == {"slew", "boom", "jib"}
        assert r["nec"]["rms_position_error_m"] < r["exact_linearization"]["rms_position_error_m"]
    bad = hydro("sweep", "--scenario", "multi_axis", "--vary", "inertia_factor=1:2")
    assert (bad.returncode == 2
            and "the truth factors are payload_factor, friction_factor" in bad.stderr)


@pytest.mark.slow                  # a sweep with its figure, ~8 s
def test_sweep_writes_every_sample_and_the_figure(tmp_path):
    out_json, out_png = tmp_path / "sweep.json", tmp_path / "sweep.png"
    res = hydro("sweep", "--scenario", "mismatch", "--duration", "3", "--vary",
                "payload_factor=0.6:1.6",
                "--vary", "friction_factor=0.5:3", "--samples", "6", "--seed", "2", "--json",
                str(out_json),
                "--plot", str(out_png), env={"HYDRO_PROGRESS": "1"})
    assert res.returncode == 0, res.stderr
    # the progress display's lines (stderr is not a terminal: asked for with HYDRO_PROGRESS)
    # every law by default: 6 samples x 6 compiled laws
    assert "36/36 runs (100 %)" in res.stderr
    report = json.loads(out_json.read_text())
    assert report["samples"] == 6 and report["method"] == "monte-carlo" and report["seed"] == 2
    assert report["varied"] == {"payload_factor": [0.6, 1.6], "friction_factor": [0.5, 3.0]}
    assert len(report["runs"]) == 6
    for r in report["runs"]:
        assert 0.6 <= r["payload_factor"] <= 1.6 and 0.5 <= r["friction_factor"] <= 3.0
        assert r["nec"]["rms_error_rad"] < r["exact_linearization"]["rms_error_rad"]
    assert set(report["summary"]) == {"nec", "exact_linearization",
                                      "exact_linearization_integral", "adrc", "arc", "pd"}
    assert out_png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args, message", [
    (["--vary", "payload=0.6:1.6"], "cannot vary 'payload'"),
    (["--vary", "payload_factor=0.6"], "NAME=LOW:HIGH"),
    (["--vary", "payload_factor=0.01:1.6"], "LOW <= HIGH"),
    (["--vary", "payload_factor=0.6:1.6", "--grid", "1"], "--grid K needs"),
])
def test_sweep_refuses_bad_ranges_in_one_line(args, message):
    res = hydro("sweep", "--scenario", "mismatch", *args)
    assert (res.returncode == 2 and message in res.stderr
            and len(res.stderr.strip().splitlines()) == 1), res.stderr


# --- issue 22: outputs checked before any work, durations and counts checked as they are parsed

def one_line_refusal(res, *needles):
    err = res.stderr.strip()
    assert res.returncode == 2 and "Traceback" not in err and len(err.splitlines()) == 1, err
    for needle in needles:
        assert needle in err, err


@pytest.mark.parametrize("kind, target, message", [
    ("file", "missing/x.json", "does not exist (a typo? create it first)"),
    ("file", ".", "is a directory; give a file name"),
    ("file", "/proc/hydro.json", "cannot be created there: No such file or directory"),
    ("file", "/sys/hydro.json", "cannot be created there: Permission denied"),
    ("figure", "fig.bmp", "has the suffix .bmp; matplotlib writes"),
    ("figure", "fig", "has no suffix (matplotlib would add .png)"),
    ("figure", ".", "is a directory"),
    ("npz", "log.txt", "does not end in .npz"),
    ("directory", "missing/logs", "does not exist"),
    ("directory", "a_file", "exists and is not a directory"),
    ("directory", "/proc/hydro_logs", "cannot be created"),
])
def test_every_kind_of_unwritable_output_is_refused(tmp_path, monkeypatch, kind, target, message):
    from hydro_bringup.errors import UserError
    from hydro_bringup.outputs import check_output

    monkeypatch.chdir(tmp_path)
    (tmp_path / "a_file").write_text("x")
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(UserError, match=re.escape(message)):
        check_output("--x", target, kind)
    assert sorted(p.name for p in tmp_path.iterdir()) == before         # no probe left behind
    for kind, ok in (("file", "new.json"), ("figure", "new.pdf"), ("npz", "a.npz"),
                     ("directory", "logs"), ("directory", "."), ("file", "a_file")):
        check_output("--x", ok, kind)
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert (tmp_path / "a_file").read_text() == "x"


SIM = ["sim", "--scenario", "nominal", "--duration", "0.05"]
SWEEP = ["sweep", "--scenario", "mismatch", "--duration", "0.05", "--vary", "payload_factor=1:2",
         "--samples", "1"]
LAUNCH = ["launch", "--scenario", "nominal", "--duration", "0.05"]


@pytest.mark.parametrize("args", [
    [*SIM, "--json", "/proc/x.json"], [*SIM, "--plot", "/proc/x.png"],
    [*SWEEP, "--json", "/proc/x.json"], [*SWEEP, "--plot", "/proc/x.png"],
    [*LAUNCH, "--json", "/proc/x.json"], [*LAUNCH, "--plot", "/proc/x.png"],
    [*LAUNCH, "--log", "/proc/x.npz"], [*LAUNCH, "--node-logs", "/proc/x_logs"],
    ["evaluate", "no_such_bag", "--json", "/proc/x.json"],
    ["plot", "no_such_bag", "-o", "/proc/x.png"],
    ["bilinearize", "--identification-duration", "1", "--json", "/proc/x.json"],
])
def test_results_that_cannot_be_written_are_refused_before_any_work(args):
    """Today each ran to the end (launch: the whole suite) and lost its results in a traceback."""
    res = hydro(*args)
    one_line_refusal(res, f"'{args[-1]}' cannot be created there")
    assert "scenario " not in res.stdout                                   # nothing ran


def test_a_plot_into_an_existing_directory_is_refused_not_renamed(tmp_path):
    res = hydro(*SIM, "--controller", "pd", "--plot", str(tmp_path))
    one_line_refusal(res, "is a directory")
    assert not tmp_path.with_suffix(".png").exists()


NOMINAL = ["--scenario", "nominal"]
VARY = ["--vary", "payload_factor=1:2"]


@pytest.mark.parametrize("args, message", [
    (["sim", *NOMINAL, "--duration", "inf"], "argument --duration: inf s is out of range"),
    (["sim", *NOMINAL, "--duration", "1e-9"], "argument --duration: 1e-09 s is out of range"),
    (["sim", *NOMINAL, "--duration", "1e9"], "argument --duration: 1e+09 s is out of range"),
    (["sim", *NOMINAL, "--duration", "50000"], "--duration = 50000 s is 5e+07 control steps"),
    (["launch", *NOMINAL, "--duration", "1e-9"], "argument --duration: 1e-09 s is out of range"),
    (["launch", "--scenario", "multi_axis", "--duration", "inf"], "argument --duration: inf s"),
    (["sweep", "--scenario", "mismatch", *VARY, "--duration", "1e9"],
     "argument --duration: 1e+09 s"),
    (["sweep", "--scenario", "mismatch", *VARY, "--threads", "0"],
     "argument --threads: must be a whole number >= 1, got '0'"),
    (["sweep", "--scenario", "multi_axis", *VARY, "--threads", "-1"],
     "argument --threads: must be a whole number >= 1, got '-1'"),
    (["bilinearize", "--identification-duration", "inf"],
     "argument --identification-duration: inf s"),
    (["record", "-a", "-o", "never_written", "--duration", "-1"],
     "argument --duration: -1 s is out of range"),
    (["replay", "no_such_bag", "--start-offset", "inf"],
     "argument --start-offset: must be a finite number"),
])
def test_numbers_out_of_range_are_refused_naming_the_option(args, message, tmp_path):
    res = subprocess.run([sys.executable, "-m", "hydro_bringup.cli", *args], capture_output=True,
                         text=True, timeout=60, cwd=tmp_path)
    one_line_refusal(res, message)
    assert not (tmp_path / "never_written").exists()


def test_a_yaml_bomb_scenario_is_one_line_at_once(tmp_path):
    path = tmp_path / "laughs.yaml"
    levels = 'l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n' + "".join(
        f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]\n" for i in range(1, 9))
    path.write_text(levels + "params: keel_vo70\nduration: 1\n"
                    "trajectory: {kind: step, end_deg: 5}\ndescription: *l8\n")
    res = hydro("sim", "--scenario", str(path), "--duration", "0.1")
    one_line_refusal(res, f"scenario file {path}: its aliases expand it beyond")


@pytest.mark.slow                  # linearisations of two laws at three points, ~6 s
def test_margins_prints_and_writes_each_law_s_margins(tmp_path):
    out_json = tmp_path / "m.json"
    res = hydro("margins", "--scenario", "nominal", "--controller", "nec", "--no-boundaries",
                "--json", str(out_json))
    assert res.returncode == 0, res.stderr
    assert "GM" in res.stdout and "[dB]" in res.stdout and "noise to valve" in res.stdout
    report = json.loads(out_json.read_text())
    (law,) = report["laws"]
    points = law["joints"]["keel_cant"]["points"]
    assert len(points) == 3 and all(p["stable"] for p in points)
    # the design margins hold on nominal with the default inner loop (measured >= 6.3 dB)
    assert law["joints"]["keel_cant"]["short_of_required"] == []
    assert 0 < law["noise_to_valve_V"]["all"][0] < 0.1
    bad = hydro("margins", "--scenario", "nominal", "--times", "99")
    assert bad.returncode == 2 and "--times must be inside" in bad.stderr


@pytest.mark.slow                  # linearisations and corner runs: 53 s of CPU (a 12 s tack 123)
def test_design_names_the_corner_that_fails(tmp_path):
    """
    A range no M0 holds: inertia 0.2..3 x nominal (J/M0 spans 15x).

    Measured (2026-12-22, a 3 s tack; the 8 s one gives the same verdict): no M0 holds both
    ends; the chosen one leaves the light end at 26.8 deg of phase margin and the heavy end's
    hydraulic mode undamped (spectral radius 1.0008, 0 dB).
    """
    path = tmp_path / "wide.yaml"
    path.write_text("params: keel_vo70\nduration: 5\ntrajectory: {kind: tack, start_deg: 30, "
                    "end_deg: -30, start_time: 0.5, move_time: 3.0}\n"
                    "uncertainty: {inertia_factor: [0.2, 3.0]}\n")
    res = hydro("design", "--scenario", str(path), "--json", str(tmp_path / "d.json"))
    report = json.loads((tmp_path / "d.json").read_text())
    assert res.returncode == 1 and "cannot be held with these margins" in res.stdout
    assert not report["holds"] and report["worst_corner"]["factors"] == {"inertia_factor": 3.0}
    assert "worst corner: inertia_factor 3" in res.stdout and "M0 =" in res.stdout


@pytest.mark.slow                  # two laws' candidates at two corners of a 3 s tack, ~20 s
def test_design_of_several_laws_compares_them_at_the_nominal_model_too(tmp_path):
    """
    The corners of a declared payload range, and the model itself between them.

    Measured (noise off): NEC 0.20x and 0.29x computed torque + integral at payload 0.8 and
    1.2, and 3.1x at the model, where a law built on the model is nearly exact.
    """
    path = tmp_path / "narrow.yaml"
    path.write_text("params: keel_vo70\nduration: 3\ntrajectory: {kind: tack, start_deg: 30, "
                    "end_deg: -30, start_time: 0.5, move_time: 2.0}\n"
                    "uncertainty: {payload_factor: [0.8, 1.2]}\n")
    res = hydro("design", "--scenario", str(path), "--controller", "nec",
                "exact_linearization_integral", "--json", str(tmp_path / "d.json"))
    assert res.returncode == 0, res.stderr
    points = json.loads((tmp_path / "d.json").read_text())["comparison"]["points"]
    assert [p["factors"] for p in points] == [{"payload_factor": 0.8}, {"payload_factor": 1.2},
                                              {"payload_factor": 1.0}]
    assert points[2]["model"] and points[2]["ratio"] > 1.0 > max(p["ratio"] for p in points[:2])
    assert "the least gain at the nominal model" in res.stdout
