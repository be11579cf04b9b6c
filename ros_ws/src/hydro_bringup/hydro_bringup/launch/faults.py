"""
Fault schedules for fault-injection runs: what goes wrong, when, for how long.

A schedule is a list of `Fault`s, written ``KIND:START:DURATION`` (sim seconds) for the
command faults and ``kill:START:NODE`` for killing a node:

  nan       the valve command's voltage is replaced by NaN
  inf       ... by +inf
  overrange ... by 1000 V (far beyond the valve's +/-10 V input)
  dropout   the command is not delivered at all
  kill      the node NODE is sent SIGKILL (by the launcher)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

COMMAND_FAULTS = {"nan": float("nan"), "inf": float("inf"), "overrange": 1000.0, "dropout": None}
KINDS = (*COMMAND_FAULTS, "kill")


@dataclass(frozen=True)
class Fault:
    kind: str
    start: float             # sim time [s]
    duration: float = 0.0    # s (command faults)
    node: str = ""           # the node to kill (kill)

    def active(self, t: float, period: float) -> bool:
        """Whether the command of sim time t is hit (steps with start <= t < start + duration)."""
        return self.start - 0.5 * period <= t < self.start + self.duration - 0.5 * period

    def __str__(self) -> str:
        return f"kill:{self.start:g}:{self.node}" if self.kind == "kill" else \
            f"{self.kind}:{self.start:g}:{self.duration:g}"


def parse_fault(text: str) -> Fault:
    """
    'nan:1.0:0.05' | 'dropout:2:0.2' | 'kill:3:nec_observer' -> Fault.

    ValueError naming the problem.
    """
    parts = text.strip().split(":")
    if len(parts) != 3 or parts[0] not in KINDS:
        raise ValueError(f"fault {text!r} is not KIND:START:DURATION or kill:START:NODE "
                         f"(KIND one of {', '.join(COMMAND_FAULTS)})")
    kind, start_text, last = parts
    try:
        start = float(start_text)
    except ValueError:
        raise ValueError(
            f"fault {text!r}: start {start_text!r} is not a number of seconds") from None
    if not (math.isfinite(start) and start >= 0):
        raise ValueError(f"fault {text!r}: start must be >= 0 s")
    if kind == "kill":
        if not last:
            raise ValueError(f"fault {text!r}: kill needs a node name")
        return Fault(kind, start, node=last)
    try:
        duration = float(last)
    except ValueError:
        raise ValueError(f"fault {text!r}: duration {last!r} is not a number of seconds") from None
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"fault {text!r}: duration must be > 0 s")
    return Fault(kind, start, duration)


def parse_schedule(text: str) -> list[Fault]:
    """'f;f;...' -> [Fault, ...] in time order."""
    return sorted((parse_fault(item) for item in text.split(";") if item.strip()),
                  key=lambda f: f.start)


def command_fault(faults: list[Fault], t: float, period: float) -> Fault | None:
    """Return the command fault that hits the command of sim time t, if any."""
    for f in faults:
        if f.kind in COMMAND_FAULTS and f.active(t, period):
            return f
    return None
