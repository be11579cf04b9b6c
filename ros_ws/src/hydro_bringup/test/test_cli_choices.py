"""
The same choices mean the same in every command: --controller laws, observer names.

In-process, no DDS: everything here is refused or computed before a node would start.
"""
import json
from types import SimpleNamespace

import pytest

from hydro_bringup.cli import build_parser, main
from hydro_bringup.commands.launch import Outcome, _combined
from hydro_bringup.errors import UserError
from hydro_bringup.laws import chosen_laws

LAWS = ("nec", "exact_linearization", "pd", "bls_quadratic")


def test_chosen_laws_keep_the_order_given_each_once_and_all_means_every_law():
    assert chosen_laws(["pd", "nec", "pd"], LAWS) == ["pd", "nec"]
    assert chosen_laws(["all"], LAWS) == list(LAWS)
    with pytest.raises(UserError, match="^--controller all stands alone, got nec all$"):
        chosen_laws(["nec", "all"], LAWS)
    with pytest.raises(UserError, match=r"^scenario arm has 3 axes: --controller must be one of "
                                        r"nec, pd \(or several, or all\), got bls_quadratic$"):
        chosen_laws(["nec", "bls_quadratic"], ("nec", "pd"), "scenario arm has 3 axes: ")


@pytest.mark.parametrize("command", [["sim"], ["launch"],
                                     ["sweep", "--vary", "payload_factor=0.6:1.6"]])
def test_every_command_with_controller_takes_one_several_or_all(command):
    parser = build_parser()
    argv = [command[0], "--scenario", "nominal", *command[1:]]
    assert parser.parse_args([*argv, "--controller", "pd"]).controller == ["pd"]
    assert parser.parse_args([*argv, "--controller", "nec", "pd"]).controller == ["nec", "pd"]
    assert parser.parse_args([*argv, "--controller", "all"]).controller == ["all"]
    with pytest.raises(SystemExit) as exc:
        parser.parse_args([*argv, "--controller", "fuzzy"])
    assert exc.value.code == 2


def test_sim_runs_exactly_the_laws_asked_for(tmp_path):
    out = tmp_path / "two.json"
    assert main(["sim", "--scenario", "nominal", "--controller", "pd", "nec", "--duration", "0.2",
                 "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert list(report["controllers"]) == ["pd", "nec"]
    assert report["controllers"]["nec"]["rms_error_rad"] > 0


ARM = ("scenario multi_axis has 3 joints: --controller must be one of nec, exact_linearization, "
       "exact_linearization_integral, adrc, arc, pd")
ONE_RUN = "--log and --record keep one run: give one law, not "
ALONE = "--controller all stands alone"


@pytest.mark.parametrize("argv, message", [
    (["sim", "--scenario", "nominal", "--controller", "all", "pd"], ALONE),
    (["sim", "--scenario", "nominal", "--engine", "compiled", "--controller", "nec",
      "bls_quadratic"],
     "--engine compiled: --controller must be one of nec, exact_linearization, "
     "exact_linearization_integral, adrc, arc, pd (or several, or all), got bls_quadratic"),
    (["sim", "--scenario", "multi_axis", "--controller", "bls_quadratic"], ARM),
    (["sweep", "--scenario", "nominal", "--vary", "payload_factor=0.6:1.6",
      "--controller", "pd", "all"], ALONE),
    (["launch", "--scenario", "nominal", "--controller", "nec", "pd", "--log", "x.npz"],
     ONE_RUN + "nec pd (several laws run the suite once each)"),
    (["launch", "--scenario", "nominal", "--controller", "all", "--record", "bag"],
     ONE_RUN + "nec exact_linearization exact_linearization_integral adrc arc pd bls_quadratic"),
    (["launch", "--scenario", "multi_axis", "--controller", "pd", "bls_quadratic"], ARM),
])
def test_a_bad_choice_of_laws_is_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err


def test_the_json_of_several_launches_has_every_law_and_each_runs_own_figures():
    common = {"scenario": "nominal", "duration_s": 1.0, "control_period_s": 1e-3,
              "observer": "nec", "mode": "lockstep"}

    def outcome(law, wall):
        run = SimpleNamespace(controller=law, metrics={"rms_error_rad": wall / 1e4})
        return Outcome(run, {**common, "wall_time_s": wall, "late_commands": 0,
                             "controllers": {law: run.metrics}})

    report = _combined([outcome("nec", 3.0), outcome("pd", 2.5)])
    assert report == {**common,
                      "controllers": {"nec": {"rms_error_rad": 3e-4},
                                      "pd": {"rms_error_rad": 2.5e-4}},
                      "runs": {"nec": {"wall_time_s": 3.0, "late_commands": 0},
                               "pd": {"wall_time_s": 2.5, "late_commands": 0}}}


@pytest.mark.parametrize("target, node", [
    ("nec", "nec_observer"), ("bilinear", "bilinear_observer"),
    ("bilinear_observer", "bilinear_observer"), ("nec_fast", "nec_fast")])
def test_swap_observer_takes_the_launch_observer_names_and_node_names(target, node):
    assert build_parser().parse_args(["swap-observer", target]).target == node
