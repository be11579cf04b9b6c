"""The ``hydro`` command line: one entry point, a subcommand per task, ``--help`` on each."""
from __future__ import annotations

import argparse
import os
import sys
from typing import Callable

from hydro_common.errors import ParameterError

from .errors import UserError

# subcommand name -> (module under hydro_bringup.commands, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "bilinearize": ("bilinearize",
                    "print the bilinear model of a parameter set and its fit to the truth plant"),
    "sim": ("sim", "run plant, observer, controller and trajectory offline; print, JSON, plot"),
    "sweep": ("sweep",
              "robustness sweep: vary truth factors, compare controllers over the whole range"),
    "margins": ("margins", "margins of the linearised sampled loop at the valve input, per law; "
                           "stability boundaries; noise to the valve"),
    "design": ("design", "the design rule over a declared uncertainty range: M0, bandwidths, "
                         "the worst corner and its margins"),
    "launch": ("launch", "start the node suite (composed by default) and run a scenario over DDS"),
    "record": ("record", "record topics to a rosbag2 (MCAP) bag"),
    "bag": ("bag", "inspect (info) or repair (recover) a bag"),
    "swap-observer": ("swap_observer", "switch the active observer of a running loop"),
    "replay": ("replay", "republish a bag with its recorded timing and QoS"),
    "evaluate": ("evaluate", "run an observer over a recorded run and compare it with the truth"),
    "plot": ("plot", "plot a recorded run: tracking error, n and n_hat, pressures, valve"),
    "identify": ("identify", "identify the nominal model from recorded runs (no truth): "
                             "gravity, inertia, friction, valve, leakage, bulk modulus"),
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """
    Return hydro's parser: every subcommand with its options, or only `only`'s.

    `only` (a subcommand, or "" for none): the others are listed by name and help line but
    their modules are not imported, so a command starts without the imports of every other
    (`hydro bag info` needs no scipy.signal).
    """
    import importlib

    from .arguments import OneLineParser

    parser = OneLineParser(
        prog="hydro",
        description="Simulate, control, record and replay the hydrostatic keel drive.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, helptext) in SUBCOMMANDS.items():
        if only is not None and name != only:
            sub.add_parser(name, help=helptext)
            continue
        mod = importlib.import_module(f"hydro_bringup.commands.{module}")
        p = sub.add_parser(name, help=helptext, description=mod.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.set_defaults(run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    # the subcommand is the first word that is no option (hydro itself takes none with a value)
    chosen = next((word for word in argv if not word.startswith("-")), "")
    parser = build_parser(chosen if chosen in SUBCOMMANDS else "")
    args = parser.parse_args(argv)
    run: Callable[[argparse.Namespace], int] | None = getattr(args, "run", None)
    if run is None:
        parser.print_help()
        return 2
    try:
        return int(run(args) or 0)
    except (UserError, ParameterError) as exc:
        print(f"hydro {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hydro {args.command}: interrupted", file=sys.stderr)
        return 130


def entry() -> None:
    """
    Run `hydro` as a program (the console script) and exit with its code.

    At once (os._exit, after flushing) if a launch left its DDS entities standing because
    a node of the suite died abruptly (suite.ABANDONED): tearing them down, also in the
    interpreter's finalisation, can crash the launcher.
    """
    code = main()
    suite = sys.modules.get("hydro_bringup.launch.run")
    if suite is not None and suite.ABANDONED:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
