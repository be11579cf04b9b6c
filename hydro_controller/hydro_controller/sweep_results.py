"""
A sweep's results as JSON lines, written as they arrive and read back to resume.

The first line is the header: what defines the samples (scenario, duration, method, seed,
count and the varied ranges). Every further line is one finished sample under one law:
{"index", "law", "factors", "figures"}. A study that stopped (killed, a lost cluster)
goes on where it stopped: `read` returns what the file holds, refusing a file of other
samples, and drops a last line cut short by the interruption.
"""
from __future__ import annotations

import json
import os

FORMAT = 1


def header(scenario_name: str, duration: float, ranges: list[tuple[str, float, float]],
           count: int, seed: int, grid: bool, digest: str | None = None) -> dict:
    """
    Return the header line of a sweep: everything that decides its samples.

    `digest` is what the scenario is as loaded (its values and its parameter set's), so
    an edited scenario file under the same name is not resumed as if it were the same.
    """
    return {"hydro_sweep": FORMAT, "scenario": scenario_name, "scenario_digest": digest,
            "duration_s": float(duration), "method": "grid" if grid else "monte-carlo",
            "seed": None if grid else seed, "count": count,
            "varied": [[name, float(lo), float(hi)] for name, lo, hi in ranges]}


def read(path: str, expected: dict) -> dict[str, dict[int, dict]]:
    """
    Return the figures the file holds: law -> sample index -> figures.

    ValueError (one line) when its header is not `expected`; a last line cut short is
    dropped from the file.
    """
    with open(path, "rb") as fh:
        lines = fh.read().split(b"\n")
    try:
        head = json.loads(lines[0])
    except ValueError:
        raise ValueError(f"{path} is not a hydro sweep results file") from None
    if not isinstance(head, dict) or head.get("hydro_sweep") != FORMAT:
        raise ValueError(f"{path} is not a hydro sweep results file")
    for key, value in expected.items():
        if head.get(key) != value:
            raise ValueError(f"--resume: {path} holds other samples ({key} {head.get(key)!r}, "
                             f"this sweep {value!r})")
    out: dict[str, dict[int, dict]] = {}
    good = len(lines[0]) + 1
    for n, line in enumerate(lines[1:], start=1):
        if not line.strip():
            good += len(line) + 1
            continue
        try:
            record = json.loads(line)
        except ValueError:
            if n == len(lines) - 1:           # cut short: the run stopped mid-line
                break
            raise ValueError(f"{path}: line {n + 1} is not JSON") from None
        out.setdefault(record["law"], {}).setdefault(int(record["index"]), record["figures"])
        good += len(line) + 1
    if good < os.path.getsize(path):
        with open(path, "rb+") as fh:
            fh.truncate(good)
    return out


class Writer:
    """Append one line per finished sample and law, flushed as it arrives."""

    def __init__(self, path: str, head: dict, append: bool = False) -> None:
        self.fh = open(path, "a" if append else "w")
        if not append:
            self._line(head)

    def _line(self, obj: dict) -> None:
        self.fh.write(json.dumps(obj, allow_nan=False) + "\n")
        self.fh.flush()

    def write(self, index: int, law: str, factors: dict, figures: dict) -> None:
        """Write one sample's figures under one law."""
        self._line({"index": index, "law": law, "factors": factors, "figures": figures})

    def close(self) -> None:
        """Close the file."""
        self.fh.close()
