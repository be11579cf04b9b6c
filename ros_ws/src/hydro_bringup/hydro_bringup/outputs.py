"""
Check where a command will write its results before it does any work.

A run of minutes must not end in a traceback because `--json` names a missing directory: every
command with `--json`, `--out` (a file), `--plot`, `--log`, `--node-logs` or `-o/--output` (a
figure) calls `check_outputs` first, which refuses in one line (UserError, exit 2) a target whose
parent directory is missing, that is a directory, that cannot be created or written (no permission,
/proc, /sys), a figure whose suffix matplotlib cannot write (or has none: it would append `.png`),
and a `--log` not ending in `.npz` (numpy would append it). Nothing is left behind: a probe file is
removed again, an existing file is opened for appending and closed, unchanged.
"""
from __future__ import annotations

import os
from pathlib import Path

from .errors import UserError

# option -> what it names
KINDS = {"--json": "file", "--out": "file", "--plot": "figure", "--output": "figure",
         "--log": "npz", "--node-logs": "directory"}


def figure_types() -> list[str]:
    """File suffixes matplotlib writes without extra programs (pgf needs LaTeX)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return sorted(set(FigureCanvasBase.get_supported_filetypes()) - {"pgf"})


def _probe_file(option: str, path: Path) -> None:
    """Create and remove `path`, or open an existing one for appending: raise if that fails."""
    try:
        if path.exists():
            if path.is_file():
                with open(path, "ab"):
                    pass
            elif not os.access(path, os.W_OK):
                raise PermissionError(13, "Permission denied")
            return
    except OSError as exc:
        raise UserError(f"{option} '{path}' cannot be written: {exc.strerror or exc}") from None
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        os.close(fd)
        os.unlink(path)
    except OSError as exc:
        raise UserError(f"{option} '{path}' cannot be created there: "
                        f"{exc.strerror or exc}") from None


def _check_parent(option: str, path: Path) -> None:
    parent = path.absolute().parent
    if not parent.is_dir():
        raise UserError(f"{option} '{path}': its directory '{parent}' does not exist "
                        f"(a typo? create it first)")


def check_output(option: str, path: str | Path, kind: str) -> None:
    """
    Refuse (UserError) an output `path` of `kind` that cannot be written.

    `kind`: file, figure, npz, directory; see the module docstring.
    """
    path = Path(path)
    if kind == "directory":
        if path.exists() and not path.is_dir():
            raise UserError(f"{option} '{path}' exists and is not a directory")
        if path.is_dir():
            _probe_file(option, path / ".hydro_write_probe")
            return
        _check_parent(option, path)
        try:
            path.mkdir()
            path.rmdir()
        except OSError as exc:
            raise UserError(f"{option} '{path}' cannot be created there: "
                            f"{exc.strerror or exc}") from None
        return
    if path.is_dir():
        raise UserError(f"{option} '{path}' is a directory; give a file name")
    if kind == "figure":
        suffix = path.suffix.lower().lstrip(".")
        types = figure_types()
        if suffix not in types:
            said = (f"has the suffix .{suffix}" if suffix
                    else "has no suffix (matplotlib would add .png)")
            raise UserError(f"{option} '{path}' {said}; matplotlib writes "
                            f"{', '.join('.' + t for t in types)}")
    if kind == "npz" and path.suffix != ".npz":
        raise UserError(f"{option} '{path}' does not end in .npz (numpy would write '{path}.npz')")
    _check_parent(option, path)
    _probe_file(option, path)


def check_outputs(options: dict[str, str | None]) -> None:
    """
    Run `check_output` for every option given.

    The options: {"--json": args.json, "--plot": args.plot, ...}; None: not given. The kind
    follows the option's name (`KINDS`).
    """
    for option, path in options.items():
        if path:
            check_output(option, path, KINDS[option])
