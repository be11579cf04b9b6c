"""
Every benchmark of `make bench` runs, for a moment (tiny durations and counts).

So that none rots unseen between two `make bench` runs: the offline ones here in the fast
tier, the Dask one marked slow (a LocalCluster), those that start ROS 2 processes marked dds,
in one process run of `hydro_bringup.bench.benchmarks` (rclpy is initialised there, not in pytest's
process). What a benchmark measures is not checked here: speed belongs in `make bench`.
"""
from __future__ import annotations

import functools
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from hydro_bringup.bench import benchmarks as bench

# name -> keyword arguments for a run of a moment
OFFLINE = {"plant": {"sim_seconds": 0.05, "reference_seconds": 0.01},
           "offline_sim": {"duration": 0.2, "reference_seconds": 0.01},
           "sweep": {"samples": 2, "one_by_one": 1, "duration": 0.05}}
SLOW = {"dask_sweep": {"samples": 2, "duration": 0.05}}
# the default arrangement only (each arrangement is one more suite launch)
DEFAULT_ONLY = "bench._arrangements()[-1:]"
DDS = {"dds_loop": f"duration=0.2, arrangements={DEFAULT_ONLY}",
       "executors": "duration=0.2", "ring": "trips=50",
       "recorder": "messages=200, rates=(1000,)",
       "realtime": f"duration=0.5, arrangements={DEFAULT_ONLY}",
       "realtime_floor": "duration=0.5",
       "foxglove": "duration=0.2, rounds=1",
       "publish_cost": "count=100, history_count=500, runs=1",
       "node_work": "steps=50, rounds=1"}
# those that run the loop at 1 kHz on the wall clock
REALTIME = ("realtime", "realtime_floor")


def _rows_of(output: Path, names) -> dict[str, list[dict]]:
    """Return the rows `bench.main` stored beside its markdown, by benchmark."""
    stored = json.loads(output.with_suffix(".json").read_text())
    assert sorted(stored) == sorted(names)
    text = output.read_text()
    for name in names:
        assert stored[name]["rows"], name
        for row in stored[name]["rows"]:
            assert f"| {name} (" in text and row["figure"] in text
    return {name: stored[name]["rows"] for name in names}


def _check(rows: list[dict]) -> None:
    """Every row: a finite value, reference and ratio, the ratio value / reference."""
    for row in rows:
        assert row["unit"] and row["reference_name"] and row["figure"]
        assert all(math.isfinite(row[k]) for k in ("value", "reference", "ratio")), row
        assert row["reference"] > 0 and row["value"] >= 0, row
        assert row["ratio"] == pytest.approx(row["value"] / row["reference"], rel=1e-9), row


def test_every_benchmark_is_run_by_one_of_these_tests():
    assert sorted([*OFFLINE, *SLOW, *DDS]) == sorted(bench.BENCHMARKS)
    # the arrangements the DDS benchmarks leave out here are valid --compose values
    from hydro_bringup.launch.run import parse_compose

    assert [len(parse_compose(compose)) for _, compose in bench._arrangements()] == [0, 1, 1]


def _run_in_process(names: dict, tmp_path: Path, monkeypatch) -> dict[str, list[dict]]:
    for name, kwargs in names.items():
        monkeypatch.setitem(bench.BENCHMARKS, name,
                            functools.partial(bench.BENCHMARKS[name], **kwargs))
    output = tmp_path / "benchmarks.md"
    assert bench.main([*names, "--output", str(output)]) == 0
    return _rows_of(output, names)


def test_the_offline_benchmarks_run(tmp_path, monkeypatch):
    rows = _run_in_process(OFFLINE, tmp_path, monkeypatch)
    for name in OFFLINE:
        _check(rows[name])
    assert "0.05 s each" in rows["sweep"][0]["figure"]


@pytest.mark.slow                  # a Dask LocalCluster of 1, then of 2 worker processes
def test_the_dask_benchmark_runs(tmp_path, monkeypatch):
    rows = _run_in_process(SLOW, tmp_path, monkeypatch)["dask_sweep"]
    _check(rows)
    assert len(rows) == 2 and "2 samples" in rows[0]["figure"]


def _run_in_a_process(names: dict, tmp_path: Path) -> dict[str, list[dict]]:
    """Run `names` (name -> keyword arguments as code) in one process; their stored rows."""
    output = tmp_path / "benchmarks.md"
    code = "\n".join(
        ["import functools, sys", "from hydro_bringup.bench import benchmarks as bench"]
        + [f"bench.BENCHMARKS[{name!r}] = functools.partial(bench.BENCHMARKS[{name!r}], "
           f"{kwargs})" for name, kwargs in names.items()]
        + [f"sys.exit(bench.main({[*names, '--output', str(output)]!r}))"])
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    rows = _rows_of(output, names)
    for name in names:
        # a late-command share of 0 % is a real figure; p99 latency may be unknown on 0.5 s
        _check([r for r in rows[name] if "p99" not in r["figure"]])
    return rows


@pytest.mark.dds
def test_the_lockstep_dds_benchmarks_run(tmp_path):
    rows = _run_in_a_process({name: DDS[name] for name in DDS if name not in REALTIME}, tmp_path)
    assert rows["recorder"][0]["note"] == "1000/s: 200/200"
    assert len(rows["dds_loop"]) == 1
    assert len(rows["foxglove"]) == 3 and len(rows["publish_cost"]) == 3
    # the bus ran the five nodes: the process's row, then one row per node
    assert len(rows["node_work"]) == 6 and "50 lockstep steps" in rows["node_work"][0]["note"]


@pytest.mark.dds
@pytest.mark.realtime               # 1 kHz on the wall clock: run alone (make test's last pass)
def test_the_realtime_benchmarks_run(tmp_path):
    rows = _run_in_a_process({name: DDS[name] for name in REALTIME}, tmp_path)
    assert len(rows["realtime"]) == 4
    # the floor beside the suite, with and without recording: late % and p99 of each, the CPU
    floor = rows["realtime_floor"]
    assert len(floor) == 10 and sum("the floor" in r["figure"] for r in floor) == 4
    assert all(r["value"] > 0 for r in floor if "CPU" in r["figure"])
