"""
A scenario and every parameter file it names, as text: what a bag carries to stand alone.

`collect` reads a scenario file and the files of its systems: ``params`` and ``design_params``
(a drive set, or an arm and each joint's drive set), keyed by role::

    scenario                 the scenario file's YAML text
    params, design_params    the system files' text
    params/<joint>, ...      an arm's drive set of that joint

`rebuild` loads the same scenario from those texts alone, on any machine: the system references
point at the embedded texts (written to a temporary directory under their own file names, so
names and digests are those of the recording), never at a path of the machine that recorded.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import yaml

from . import parameters, system
from hydro_common.safe_yaml import load_yaml, loads
from .scenario import Scenario, ScenarioError, parse

SYSTEM_ROLES = ("params", "design_params")


def system_file(ref: str, base_dir: Path) -> Path:
    """Return the file a system reference of a scenario names (beside it, a path, or shipped)."""
    if (base_dir / ref).is_file():
        return base_dir / ref
    path = Path(ref)
    if path.suffix or path.exists():
        return path
    arm = system.ARMS_DIR / f"{ref}.yaml"
    return arm if arm.is_file() else parameters.PARAMS_DIR / f"{ref}.yaml"


def _drive_file(ref: str) -> Path:
    """Return the file an arm's `drive:` names (a path or a shipped drive set)."""
    path = Path(ref)
    return path if (path.suffix or path.exists()) else parameters.PARAMS_DIR / f"{ref}.yaml"


def collect(path: str | Path) -> dict[str, str]:
    """Return the scenario file's text and every parameter file it names, by role."""
    path = Path(path)
    files = {"scenario": path.read_text()}
    doc = load_yaml(path, "scenario file")
    if not isinstance(doc, dict):
        raise ScenarioError(f"{path}: a scenario file must be a YAML mapping")
    for role in SYSTEM_ROLES:
        ref = doc.get(role)
        if not isinstance(ref, str):
            continue
        sys_file = system_file(ref, path.parent)
        files[role] = sys_file.read_text()
        arm = loads(files[role], str(sys_file))
        joints = arm.get("joints") if isinstance(arm, dict) else None
        for joint, spec in (joints or {}).items():
            if isinstance(spec, dict) and isinstance(spec.get("drive"), str):
                files[f"{role}/{joint}"] = _drive_file(spec["drive"]).read_text()
    return files


def rebuild(files: dict[str, str], name: str = "recorded") -> Scenario:
    """
    Load the scenario `collect` gave, from its texts alone; ScenarioError if they do not load.

    The scenario's `source` says it came from embedded text.
    """
    if "scenario" not in files:
        raise ScenarioError("no embedded scenario text")
    doc = loads(files["scenario"], "the embedded scenario")
    if not isinstance(doc, dict):
        raise ScenarioError("the embedded scenario is not a YAML mapping")
    with tempfile.TemporaryDirectory(prefix="hydro-scenario-") as tmp:
        for role in SYSTEM_ROLES:
            if role not in files or not isinstance(doc.get(role), str):
                continue
            folder = Path(tmp) / role
            folder.mkdir()
            text = files[role]
            arm = loads(text, f"the embedded {role}")
            if isinstance(arm, dict) and isinstance(arm.get("joints"), dict):
                for joint, spec in arm["joints"].items():
                    key = f"{role}/{joint}"
                    if key in files and isinstance(spec, dict) and isinstance(spec.get("drive"),
                                                                              str):
                        drive = folder / joint / f"{Path(spec['drive']).stem}.yaml"
                        drive.parent.mkdir()
                        drive.write_text(files[key])
                        spec["drive"] = str(drive)
                text = yaml.safe_dump(arm, sort_keys=False)
            target = folder / f"{Path(doc[role]).stem}.yaml"
            target.write_text(text)
            doc[role] = str(target)
        scenario = parse(doc, name=name)
    scenario.source = "embedded"
    return scenario
