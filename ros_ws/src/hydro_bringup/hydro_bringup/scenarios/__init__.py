"""Shipped scenarios: `resolve` turns a name or a path into a validated Scenario."""
from __future__ import annotations

from pathlib import Path

from hydro_plant import scenario as scenario_file

SCENARIO_DIR = Path(__file__).resolve().parent


def available() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def resolve(name_or_path: str) -> scenario_file.Scenario:
    """Load a shipped scenario by name (``mismatch``) or any scenario file by path."""
    path = Path(name_or_path)
    if not path.exists() and not path.suffix:
        path = SCENARIO_DIR / f"{name_or_path}.yaml"
        if not path.exists():
            raise scenario_file.ScenarioError(
                f"no scenario named {name_or_path!r}; shipped: {', '.join(available())} (or give a path)")
    return scenario_file.load(path)
