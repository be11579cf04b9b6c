"""
mypy over the numeric packages and ruff over the whole tree (make lint runs them too).

mypy.ini names the packages (hydro_common, hydro_plant, hydro_observer, hydro_controller) and
ruff.toml the rules (the tests included); both read the sources only, nothing is run.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.linter
def test_mypy_is_clean_on_the_numeric_packages():
    out = subprocess.run([sys.executable, "-m", "mypy", "--python-executable", sys.executable,
                          "--config-file", str(REPO / "mypy.ini")],
                         cwd=REPO, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]
    assert "no issues found" in out.stdout


@pytest.mark.linter
def test_ruff_is_clean_over_the_tree_tests_included():
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache",
                          "--output-format", "concise", "."],
                         cwd=REPO, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]
