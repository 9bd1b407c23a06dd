"""The habits that keep the code clean, checked on every test run (so CI fails on a regression):
ruff's lint rules, ruff's formatting, and mypy, each configured in pyproject.toml.

The tools come with the test extra (`pip install -e ".[test]"`); a finding fails the test and the
tool's own report is the failure message.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

COMMANDS = {
    "ruff check": [sys.executable, "-m", "ruff", "check", "jetocp"],
    "ruff format --check": [sys.executable, "-m", "ruff", "format", "--check", "jetocp"],
    "mypy": [sys.executable, "-m", "mypy"],  # files and settings: [tool.mypy] in pyproject.toml
}


@pytest.mark.parametrize("name", list(COMMANDS))
def test_tool_finds_nothing(name: str) -> None:
    r = subprocess.run(COMMANDS[name], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"`{name}` found problems (fix them, or run `ruff format jetocp`):\n{r.stdout}{r.stderr}"
