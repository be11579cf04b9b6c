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


FOXGLOVE_PORT = 8765          # the Foxglove app's default for a WebSocket connection


def port(text: str) -> int:
    """Return a TCP port, 1 to 65535 (0: any free one)."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be a TCP port 0..65535, got {text!r}")
    return value


def add_foxglove_arguments(p: argparse.ArgumentParser, what: str) -> None:
    """Add --foxglove [PORT] and --foxglove-host HOST (the live view's server)."""
    p.add_argument("--foxglove", nargs="?", const=FOXGLOVE_PORT, type=port, metavar="PORT",
                   help=f"serve {what} to the Foxglove app on ws://HOST:PORT (the live view, "
                        f"hydro_bringup live_view; default port {FOXGLOVE_PORT}, 0: any free one)")
    p.add_argument("--foxglove-host", metavar="HOST",
                   help="with --foxglove: the address to bind to (default 127.0.0.1, this host "
                        "only; 0.0.0.0: every interface)")


def foxglove_endpoint(args: argparse.Namespace) -> tuple[str, int] | None:
    """
    Return (host, port) of --foxglove, None without it; check the address can be bound now.

    Raises ValueError in one line: --foxglove-host without --foxglove, a port in use, an address
    not of this host.
    """
    import socket

    if args.foxglove is None:
        if args.foxglove_host is not None:
            raise ValueError("--foxglove-host needs --foxglove [PORT]")
        return None
    host = args.foxglove_host or "127.0.0.1"
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, args.foxglove))
        except OSError as exc:
            raise ValueError(f"--foxglove {args.foxglove} --foxglove-host {host}: cannot serve "
                             f"there: {exc.strerror or exc}") from None
    return host, args.foxglove


def domain_id(text: str) -> int:
    """Return a ROS domain id, a whole number 0 ... 232 (what Fast DDS's UDP ports allow)."""
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not 0 <= value <= 232:
        raise argparse.ArgumentTypeError(f"must be a ROS domain id, 0 ... 232, got {text!r}")
    return value
