"""
Argument types of the hydro command line, and its parser that reports an error in one line.

The types check a value while the command line is parsed, before anything starts, and
argparse names the option in the message (`argument --threads: ...`).
"""
from __future__ import annotations

import argparse
import math

from hydro_plant.durations import check_duration
from hydro_plant.parameters import ParameterError


class OneLineParser(argparse.ArgumentParser):
    """
    An ArgumentParser whose errors are one line and exit code 2.

    As every other user error of the command line (the usage stays one `--help` away).
    """

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None


def duration(text: str) -> float:
    """
    Check a run's duration [s] by `hydro_plant.durations.check_duration`.

    That is the scenario files' rule; the command checks the step count again once it knows the
    control period.
    """
    try:
        return check_duration("", _float(text))
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def duration_or_zero(text: str) -> float:
    """As `duration`, or 0 for "until stopped" (hydro record)."""
    value = _float(text)
    if value == 0.0:
        return 0.0
    try:
        return check_duration("", value)
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(f"{exc} (or 0: until stopped)") from None


def count(text: str) -> int:
    """Return a whole number >= 1 (threads, processes)."""
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return value


def finite(text: str) -> float:
    """Any finite number."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def domain_id(text: str) -> int:
    """Return a ROS domain id, a whole number 0 ... 232 (what Fast DDS's UDP ports allow)."""
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not 0 <= value <= 232:
        raise argparse.ArgumentTypeError(f"must be a ROS domain id, 0 ... 232, got {text!r}")
    return value
