"""hydro sweep --out and --resume (JSON lines), and --scheduler without starting Dask."""
import json
import os
import subprocess
import sys

import pytest

from hydro_controller.distributed_sweep import chunk_size, parse_scheduler
from hydro_testing import hydro

# the progress display writes its lines where stderr is not a terminal (hydro_bringup.progress)
PROGRESS_LINES = {"HYDRO_PROGRESS": "1"}
SWEEP = ["sweep", "--scenario", "mismatch", "--duration", "0.1", "--vary",
         "payload_factor=0.6:1.6", "--samples", "4", "--seed", "3", "--controller", "nec",
         "exact_linearization"]


def records(path):
    """Return the header and every record of a results file by (law, index)."""
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    keys = [(r["law"], r["index"]) for r in lines[1:]]
    assert len(keys) == len(set(keys)), "a sample is in the file twice"
    return lines[0], {(r["law"], r["index"]): r for r in lines[1:]}


@pytest.mark.slow                  # hydro processes: 2-6 s
def test_sweep_without_scheduler_does_not_import_dask(tmp_path):
    code = ("import sys; from hydro_bringup.cli import main; "
            f"rc = main({SWEEP + ['--out', str(tmp_path / 'r.jsonl')]!r}); "
            "mods = [m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')]; "
            "print('DASK', mods); sys.exit(rc)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert "DASK []" in res.stdout


@pytest.mark.slow                  # hydro processes: 2-6 s
def test_out_writes_every_sample_and_resume_runs_only_the_rest(tmp_path):
    out, json_out = tmp_path / "r.jsonl", tmp_path / "r.json"
    first = hydro(*SWEEP, "--out", str(out))
    assert first.returncode == 0, first.stderr
    assert first.stderr == ""             # no progress display where stderr is not a terminal
    head, full = records(out)
    assert head == {"hydro_sweep": 1, "scenario": "mismatch", "scenario_digest": mismatch_digest(),
                    "duration_s": 0.1, "method": "monte-carlo", "seed": 3, "count": 4,
                    "varied": [["payload_factor", 0.6, 1.6]]}
    again = hydro(*SWEEP, "--out", str(out))          # an existing study is never overwritten
    assert again.returncode == 2 and "exists: give --resume" in again.stderr
    assert sorted(full) == sorted((law, i) for law in ("nec", "exact_linearization")
                                  for i in range(4))
    # interrupted: three records gone and the one before cut in the middle of its line
    lines = out.read_text().splitlines(keepends=True)
    out.write_text("".join(lines[:-4]) + lines[-4][:40])
    again = hydro(*SWEEP, "--out", str(out), "--resume", "--json", str(json_out),
                  env=PROGRESS_LINES)
    assert again.returncode == 0, again.stderr
    assert "5/8 runs" in again.stderr and "4/8 runs" not in again.stderr  # 4 held, 4 run
    # the rate counts the runs run, not those read back
    assert f"4 runs run, 4 read back from {out};" in again.stdout.splitlines()[0]
    _, resumed = records(out)
    assert resumed == full
    table = lambda text: text.splitlines()[1:]   # noqa: E731 (the first line has the wall time)
    assert table(again.stdout) == table(first.stdout)
    report = json.loads(json_out.read_text())
    assert [r["nec"] for r in report["runs"]] == [full["nec", i]["figures"] for i in range(4)]
    # nothing left to run: the summary comes from the file alone
    done = hydro(*SWEEP, "--out", str(out), "--resume")
    assert done.returncode == 0 and table(done.stdout) == table(first.stdout)
    assert f"0 runs run, 8 read back from {out};" in done.stdout.splitlines()[0]
    assert done.stdout.splitlines()[0].endswith("(nothing to run)")
    assert json.loads(json_out.read_text())["runs_run"] == 4


@pytest.mark.slow                  # one hydro process, interrupted
def test_an_interrupted_sweep_says_how_to_go_on(tmp_path):
    from hydro_testing import interrupt, start_hydro

    out = tmp_path / "r.jsonl"
    # 4000 runs: 30 s or so, so the interrupt sent after the 10 % line always finds it running (of
    # 400, all were done, 3 s in, before a loaded test process had sent it)
    args = [*SWEEP[:SWEEP.index("--samples")], "--samples", "4000", "--seed", "3", "--controller",
            "nec", "--threads", "1", "--out", str(out)]
    proc = start_hydro(*args, env={**os.environ, **PROGRESS_LINES})
    # the progress line at 10 %: the sweep is running, some results are in the file
    next(line for line in proc.stderr if "runs (10 %)" in line or proc.poll() is not None)
    _, err = interrupt(proc)
    assert proc.returncode == 130, err
    line = err.strip().splitlines()[-1]
    assert line.startswith("hydro sweep: interrupted after ") and line.endswith(
        f"go on with the same command and --resume --out {out}"), line
    ran = int(line.split("after ")[1].split(" runs run")[0])
    assert 400 <= ran < 4000 and len(out.read_text().splitlines()) - 1 >= 400


def mismatch_digest(duration: float = 0.1) -> str:
    """Return the digest of the swept scenario: mismatch, run for `duration` [s]."""
    import dataclasses

    from hydro_bringup.bag.series import scenario_digest
    from hydro_plant.scenario import resolve

    return scenario_digest(dataclasses.replace(resolve("mismatch"), duration=duration))


@pytest.mark.slow                  # one hydro process per case
@pytest.mark.parametrize("change, message", [
    ([], "holds other samples (scenario_digest 'sha256:edited'"),
    (["--seed", "4"], "holds other samples (seed 3, this sweep 4)"),
    (["--duration", "0.2"], "holds other samples (scenario_digest"),
    (["--vary", "friction_factor=1:2"], "holds other samples (varied"),
])
def test_resume_refuses_a_file_of_other_samples_in_one_line(tmp_path, change, message):
    out = tmp_path / "r.jsonl"
    digest = "sha256:edited" if not change else mismatch_digest()    # [] : the file was edited
    out.write_text(json.dumps({"hydro_sweep": 1, "scenario": "mismatch", "scenario_digest": digest,
                               "duration_s": 0.1, "method": "monte-carlo", "seed": 3, "count": 4,
                               "varied": [["payload_factor", 0.6, 1.6]]}) + "\n")
    args = [a if a != "0.1" or "--duration" not in change else change[1] for a in SWEEP]
    if change and change[0] != "--duration":
        args += change
    res = hydro(*args, "--out", str(out), "--resume")
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and message in res.stderr


@pytest.mark.slow                  # one hydro process per case
@pytest.mark.parametrize("args, message", [
    (["--resume"], "--resume needs --out RESULTS.jsonl"),
    (["--scheduler", "host:8786"], "--scheduler takes local, local:N or tcp://HOST:PORT"),
    (["--scheduler", "local:0"], "--scheduler local:N needs N >= 1"),
    (["--scheduler", "local:2", "--threads", "2"], "--threads is for the in-process threads"),
])
def test_bad_scheduler_and_resume_are_one_line(args, message):
    res = hydro(*SWEEP, *args)
    assert res.returncode == 2 and message in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_scheduler_spec_and_chunks():
    assert parse_scheduler("local") == ("local", None)
    assert parse_scheduler("local:3") == ("local", 3)
    assert parse_scheduler("tcp://127.0.0.1:8786") == ("tcp://127.0.0.1:8786", None)
    assert chunk_size({"nec": list(range(32)), "pd": list(range(32))}, 2) == 8
    assert chunk_size({"nec": list(range(10_000))}, 4) == 16
    assert chunk_size({"nec": [1]}, 8) == 1
