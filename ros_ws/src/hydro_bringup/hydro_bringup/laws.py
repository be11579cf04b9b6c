"""`--controller` in every command that takes it: one or several control laws, or `all`."""
from __future__ import annotations

import argparse
from collections.abc import Sequence

from .errors import UserError

ALL = "all"


def add_controller_argument(p: argparse.ArgumentParser, laws: Sequence[str], default: list[str],
                            what: str) -> None:
    """Add --controller LAW [LAW ...] | all, `laws` the ones the command knows."""
    p.add_argument("--controller", nargs="+", default=default, choices=[*laws, ALL], metavar="LAW",
                   help=f"{what}: one or several of {', '.join(laws)}, or {ALL} "
                        f"(default {' '.join(default)})")


def chosen_laws(requested: list[str], available: Sequence[str], context: str = "") -> list[str]:
    """
    Return the laws asked for, in the order given and each once; `all`: every law `available`.

    UserError (one line, after `context`) for a law not available there, or `all` with others.
    """
    if ALL in requested:
        if len(requested) > 1:
            raise UserError(f"--controller {ALL} stands alone, got {' '.join(requested)}")
        return list(available)
    unknown = [law for law in requested if law not in available]
    if unknown:
        raise UserError(f"{context}--controller must be one of {', '.join(available)} (or "
                        f"several, or {ALL}), got {', '.join(unknown)}")
    return list(dict.fromkeys(requested))


def scenario_laws(requested: list[str], scenario, among: Sequence[str] | None = None,
                  context: str = "") -> list[str]:
    """
    Return the laws asked for among those that apply to `scenario`'s joints.

    `among` narrows them (e.g. to the compiled kernel's); a refusal says how many joints
    the scenario has when it has several, then `context`.
    """
    from hydro_controller.laws import laws_for

    available = [law for law in laws_for(scenario) if among is None or law in among]
    joints = (f"scenario {scenario.name} has {scenario.axes} joints: "
              if scenario.axes > 1 else "")
    return chosen_laws(requested, available, joints + context)
