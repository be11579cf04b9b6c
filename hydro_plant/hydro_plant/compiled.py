"""
Calling a compiled step from Python without numba's per-call typing.

A numba dispatcher types every argument on every call to pick its overload; for the drive
constants (a namedtuple of 35 floats) that alone costs ~20 us, more than the step it calls.
`bound` picks the overload once, for the types of example arguments, and returns its entry
point: the hot paths of the plant, the observers and the laws call that, always with
arguments of those same types (float64 arrays, Python floats, ints, the same tuples).
"""
from __future__ import annotations

from typing import Callable

from numba import typeof


def bound(dispatcher, *example_args) -> Callable:
    """Return `dispatcher`'s compiled overload for the example arguments' types (cached)."""
    return dispatcher.compile(tuple(typeof(a) for a in example_args))
