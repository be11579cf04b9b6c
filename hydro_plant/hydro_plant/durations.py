"""
The one range rule for how long a run lasts.

A scenario's `duration` and every command line's `--duration` (sim, launch, sweep, record,
bilinearize) are checked by it before anything starts.

A run lasts from `MIN_DURATION` (1 ms) to `MAX_DURATION` (1e5 s, about 28 h), and, with
its control period T, at least one step and at most `MAX_STEPS` (1e7) steps: the offline
loop keeps a per-step log of 17 float64 (136 bytes a step, 1.4 GB at the limit), so a
longer run would end in a MemoryError after the work started, and a shorter one in an
empty log.
"""
from __future__ import annotations

import math
from typing import Any

from .parameters import ParameterError

MIN_DURATION = 1e-3        # s
MAX_DURATION = 1e5         # s
MAX_STEPS = 10_000_000


def check_duration(where: str, value: Any, control_period: float | None = None) -> float:
    """
    Return `value` [s] as a float within the rule above.

    The step bounds apply only when the control period [s] is given. ParameterError otherwise,
    starting with `where` ("'duration'", "--duration") unless that is empty (an argparse type,
    which names the option itself).
    """
    named = f"{where} = " if where else ""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{where + ' ' if where else ''}must be a number of seconds, "
                             f"got {value!r}")
    value = float(value)
    if not math.isfinite(value) or not MIN_DURATION <= value <= MAX_DURATION:
        raise ParameterError(f"{named}{value:g} s is out of range "
                             f"[{MIN_DURATION:g}, {MAX_DURATION:g}] s")
    if control_period is not None:
        steps = round(value / control_period)
        if not 1 <= steps <= MAX_STEPS:
            raise ParameterError(f"{named}{value:g} s is {steps:g} control steps of "
                                 f"{control_period:g} s; a run takes 1 to {MAX_STEPS:g} steps")
    return value
