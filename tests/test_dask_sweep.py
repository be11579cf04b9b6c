"""
hydro sweep on real Dask clusters: a LocalCluster and `dask scheduler` + `dask worker`.

Bit for bit the figures of the in-process sweep, and every sample exactly once when a
worker is killed mid-run. Only 127.0.0.1; every process started here is stopped here.
"""
import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hydro_testing import hydro, start_hydro

BIN = Path(sys.executable).parent                 # dask, dask-worker: the pinned set's
# the progress display writes its lines where stderr is not a terminal (hydro_bringup.progress)
PROGRESS_LINES = {"HYDRO_PROGRESS": "1"}
SWEEP = ["sweep", "--scenario", "mismatch", "--vary", "payload_factor=0.6:1.6",
         "--vary", "friction_factor=0.5:3", "--seed", "5", "--controller", "nec", "exact_linearization"]


def records(path):
    """Return every record of a results file by (law, index), each asserted to be once."""
    lines = [json.loads(line) for line in Path(path).read_text().splitlines()[1:]]
    keys = [(r["law"], r["index"]) for r in lines]
    assert len(keys) == len(set(keys)), "a sample is in the file twice"
    return {(r["law"], r["index"]): r for r in lines}


def stop(process):
    """Stop a process this test started: SIGTERM, then SIGKILL after 10 s."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@contextlib.contextmanager
def cluster(tmp_path, workers=2):
    """Start `dask scheduler` and `workers` single-threaded `dask worker` on 127.0.0.1."""
    started = []
    info = tmp_path / "scheduler.json"
    try:
        started.append(subprocess.Popen(
            [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(info)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.monotonic() + 60
        while not info.exists() or not info.read_text().strip():
            assert time.monotonic() < deadline and started[0].poll() is None, "no scheduler"
            time.sleep(0.2)
        address = json.loads(info.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(workers):
            started.append(subprocess.Popen(
                [str(BIN / "dask"), "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                 "--no-nanny", "--no-dashboard", "--death-timeout", "60"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        yield address, started[1:]
    finally:
        for p in reversed(started):
            stop(p)


@pytest.mark.slow                  # starts a LocalCluster and a scheduler with two workers
def test_the_same_figures_in_threads_on_a_local_cluster_and_on_remote_workers(tmp_path):
    args = [*SWEEP, "--duration", "0.5", "--samples", "16"]
    runs = {}
    with cluster(tmp_path) as (address, _):
        for name, extra in [("threads", []), ("local", ["--scheduler", "local:2"]),
                            ("remote", ["--scheduler", address])]:
            out = tmp_path / f"{name}.jsonl"
            res = hydro(*args, "--out", str(out), *extra, env=PROGRESS_LINES)
            assert res.returncode == 0, res.stderr
            assert "32/32 runs" in res.stderr
            runs[name] = (records(out), res.stdout.splitlines()[1:])
    assert len(runs["threads"][0]) == 32
    assert runs["local"] == runs["threads"]            # bit for bit: JSON keeps every bit
    assert runs["remote"] == runs["threads"]


@pytest.mark.slow                  # a scheduler, two workers, one SIGKILLed mid-run
def test_a_worker_killed_mid_run_loses_no_sample(tmp_path):
    out = tmp_path / "r.jsonl"
    total = 2 * 24
    with cluster(tmp_path) as (address, workers):
        sweep = start_hydro(*SWEEP, "--duration", "3", "--samples", "24", "--out", str(out),
                            "--scheduler", address, env={**os.environ, **PROGRESS_LINES})
        try:
            deadline = time.monotonic() + 240
            while not out.exists() or len(out.read_text().splitlines()) < 1 + 4:
                assert sweep.poll() is None and time.monotonic() < deadline, "no results"
                time.sleep(0.1)
            held = len(out.read_text().splitlines()) - 1
            assert held < total, "the sweep ended before the worker could be killed"
            os.kill(workers[0].pid, signal.SIGKILL)
            print(f"SIGKILLed a worker with {held}/{total} results in")
            workers[0].wait(10)
            stdout, stderr = sweep.communicate(timeout=300)
        finally:
            stop(sweep)
    assert sweep.returncode == 0, stderr
    assert f"{total}/{total} runs" in stderr and "24 samples" in stdout
    assert sorted(records(out)) == sorted((law, i) for law in ("nec", "exact_linearization")
                                          for i in range(24))
