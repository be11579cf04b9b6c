"""
Calling a compiled step from Python without numba's per-call typing.

A numba dispatcher types every argument on every call to pick its overload; for the drive
constants (a namedtuple of 35 floats) that alone costs ~20 us, more than the step it calls.
`bound` picks the overload once, for the types of example arguments, and returns its entry
point: the hot paths of the plant, the observers and the laws call that, always with
arguments of those same types (float64 arrays, Python floats, ints, the same tuples).
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
from pathlib import Path
from typing import Callable

from numba import typeof
from numba.core import config as numba_config


def bound(dispatcher, *example_args) -> Callable:
    """
    Return `dispatcher`'s compiled overload for the example arguments' types.

    Compiled (or loaded from numba's cache) at the first call, not here: a node that is
    started and stopped without stepping (`ros2 run`, a refused launch) compiles nothing.
    """
    types = tuple(typeof(a) for a in example_args)
    entry: list[Callable] = []

    def call(*args):
        if not entry:
            entry.append(dispatcher.compile(types))
        return entry[0](*args)
    return call


# the packages whose compiled functions call each other across files
COMPILED_PACKAGES = ("hydro_plant", "hydro_observer", "hydro_controller")


def sources_digest() -> str:
    """Return a digest of every source file of the compiled packages (what their code is)."""
    digest = hashlib.sha1()
    for package in COMPILED_PACKAGES:
        spec = importlib.util.find_spec(package)
        folders = list(spec.submodule_search_locations or []) if spec else []
        for folder in folders:
            for path in sorted(Path(folder).rglob("*.py")):
                digest.update(str(path.relative_to(folder)).encode())
                digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def keep_cache_with_sources() -> None:
    """
    Point numba's on-disk cache at a folder of its own for the compiled sources as they are.

    numba checks a cached function against its own file only: a function that calls one in
    another file (the batch kernel calls `control_step`, which calls `mechanics.bias_torques`)
    would run its old, cached code after that other file changed. Keyed by a digest of every
    source of the compiled packages, a changed source is a fresh cache, compiled once. Under
    NUMBA_CACHE_DIR when it is set, else ~/.cache/hydro/numba; called by each package's
    `__init__`, before any of its functions is compiled.
    """
    if getattr(numba_config, "_hydro_keyed", False):
        return
    base = Path(os.environ.get("NUMBA_CACHE_DIR") or Path.home() / ".cache" / "hydro" / "numba")
    os.environ["NUMBA_CACHE_DIR"] = str(base)          # child processes key it the same way
    setattr(numba_config, "CACHE_DIR", str(base / f"hydro-{sources_digest()}"))
    setattr(numba_config, "_hydro_keyed", True)
