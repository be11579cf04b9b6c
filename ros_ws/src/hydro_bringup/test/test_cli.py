"""The hydro command line: help on every subcommand, clear one-line errors, real figures."""
import json
import subprocess
import sys

import pytest

from hydro_bringup.cli import SUBCOMMANDS, main


def hydro(*args):
    return subprocess.run([sys.executable, "-m", "hydro_bringup.cli", *args], capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("command", sorted(SUBCOMMANDS))
def test_every_subcommand_has_help(command):
    out = hydro(command, "--help")
    assert out.returncode == 0 and f"usage: hydro {command}" in out.stdout


def test_unknown_parameter_set_is_one_line_and_exit_2():
    out = hydro("bilinearize", "--params", "no_such_set")
    assert out.returncode == 2
    assert out.stderr.strip() == ("hydro bilinearize: error: no parameter set named 'no_such_set'; "
                                  "shipped: bench_rig, keel_vo70")


def test_bilinearize_reports_the_fit_of_both_models(tmp_path, capsys):
    out_json = tmp_path / "bls.json"
    assert main(["bilinearize", "--params", "keel_vo70", "--identification-duration", "10", "--json", str(out_json)]) == 0
    printed = capsys.readouterr().out
    assert "validation NRMSE on valve step responses" in printed
    report = json.loads(out_json.read_text())
    analytic = report["models"]["analytic"]
    assert analytic["nrmse"]["load_pressure"] < 0.10
    assert len(analytic["A"]) == 3 and analytic["N"][2][2] < 0.0    # flow gain falls with load pressure
