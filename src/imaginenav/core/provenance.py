"""Where a result came from: the git revision of the code that made it."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

__all__ = ["git_revision"]


def git_revision(path: str | os.PathLike[str] | None = None) -> str | None:
    """``HEAD``'s commit of the checkout holding ``path`` (default: this package), with ``-dirty``
    appended when tracked files differ from it; ``None`` outside a checkout or without git."""
    cwd = Path(path) if path is not None else Path(__file__).resolve().parent
    if cwd.is_file():
        cwd = cwd.parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, timeout=10)
        if head.returncode != 0:
            return None
        revision = head.stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=cwd, capture_output=True, text=True, timeout=30
        )
        if status.returncode == 0 and status.stdout.strip():
            revision += "-dirty"
        return revision or None
    except (OSError, subprocess.SubprocessError, ValueError):
        return None
