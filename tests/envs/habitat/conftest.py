"""Fixtures of the habitat tests: the habitat-lab test venv's python."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def habitat_lab_python() -> str:
    """The python of the habitat-lab test venv (``scripts/setup_habitat_lab_env.sh``); skips saying
    how to make it when there is none."""
    python = os.environ.get("IMAGINENAV_HABITAT_LAB_PYTHON")
    if not python:
        cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        candidate = cache / "imaginenav" / "habitat-lab-venv" / "bin" / "python"
        python = str(candidate) if candidate.exists() else ""
    if not python or not Path(python).exists():
        pytest.skip("needs the habitat-lab test venv: run `source scripts/setup_habitat_lab_env.sh` (scripts/test.sh does)")
    return python
