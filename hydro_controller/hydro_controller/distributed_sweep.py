"""
The sweep on a Dask cluster: a scheduler's workers run chunks of samples.

Imported only when a sweep is given a scheduler, so that Dask is needed for nothing else.
Each task is one chunk of samples under one law: the worker builds the chunk's scenarios
from the scenario and the factor values and runs them on the compiled loop
(`batch.run_many`, one thread: a worker process per core), compiling the kernel, or loading
numba's on-disk cache, once per process. Results stream back as the chunks finish
(`as_completed`); a chunk lost with its worker is run again by Dask, and a sample that
arrives twice is passed on once. The figures are those of the in-process sweep, bit for
bit: the samples are fixed by the driver and each scenario's sensor noise is seeded.
"""
from __future__ import annotations

import math
import os

import numpy as np

from hydro_plant.scenario import Scenario

from . import batch
from .sweep import OnResult, Todo, variants


def parse_scheduler(text: str) -> tuple[str, int | None]:
    """
    Return ('local', N or None) or (address, None) for --scheduler; ValueError if neither.

    'local' or 'local:N' is a LocalCluster of N processes, else a 'tcp://HOST:PORT'
    scheduler.
    """
    if text == "local" or text.startswith("local:"):
        count = text.partition(":")[2]
        if count and not (count.isdigit() and int(count) >= 1):
            raise ValueError(f"--scheduler local:N needs N >= 1, got {text!r}")
        return "local", int(count) if count else None
    host, sep, port = text.removeprefix("tcp://").rpartition(":")
    if not text.startswith("tcp://") or not sep or not host or not port.isdigit():
        raise ValueError(f"--scheduler takes local, local:N or tcp://HOST:PORT, got {text!r}")
    return text, None


def run_chunk(scenario: Scenario, names: list[str], rows: list[list[float]],
              indices: list[int], law: str) -> tuple[str, list[tuple[int, dict]]]:
    """Run one chunk of samples under one law on this worker: (law, [(index, figures)])."""
    figures = batch.run_many(variants(scenario, names, rows), law, threads=1)
    return law, list(zip(indices, figures))


def chunk_size(todo: Todo, slots: int) -> int:
    """Return samples per task: about four tasks per worker thread, at most 16 samples."""
    runs = sum(map(len, todo.values()))
    return max(1, min(16, math.ceil(runs / (4 * max(slots, 1)))))


def local_cluster(workers: int | None = None):
    """Return a LocalCluster of `workers` processes (default one per core), one thread each."""
    from dask.distributed import LocalCluster

    return LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                        processes=True, host="127.0.0.1", dashboard_address=None)


def run_on(client, scenario: Scenario, names: list[str], factors: np.ndarray, todo: Todo,
           on_result: OnResult, chunk: int | None = None) -> None:
    """Run the samples of `todo` on a Dask client's cluster, each result to `on_result`."""
    from dask.distributed import as_completed

    client.wait_for_workers(1, timeout=120)
    size = chunk or chunk_size(todo, sum(client.nthreads().values()))
    tasks = [client.submit(run_chunk, scenario, names, factors[indices[k:k + size]].tolist(),
                           indices[k:k + size], law, pure=False)
             for law, indices in todo.items() for k in range(0, len(indices), size)]
    seen: set[tuple[str, int]] = set()
    for future in as_completed(tasks):
        law, results = future.result()
        future.release()
        for index, figures in results:
            if (law, index) not in seen:
                seen.add((law, index))
                on_result(law, index, figures)


def run(scheduler: str, scenario: Scenario, names: list[str], factors: np.ndarray, todo: Todo,
        on_result: OnResult, chunk: int | None = None) -> None:
    """
    Run the samples of `todo` on a Dask cluster, each result to `on_result` as it arrives.

    `scheduler` as --scheduler takes it; OSError when the scheduler cannot be reached.
    """
    from dask.distributed import Client

    address, workers = parse_scheduler(scheduler)
    cluster = local_cluster(workers) if address == "local" else None
    try:
        with Client(cluster if cluster is not None else address, timeout="20s") as client:
            run_on(client, scenario, names, factors, todo, on_result, chunk)
    finally:
        if cluster is not None:
            cluster.close()
