"""What a run was: ``run.json`` with resolved config, seeds, code revision, checkpoint hashes, machine."""

from __future__ import annotations

import datetime
import json
import logging
import os
import platform
import sys
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

from imaginenav.core.errors import InputError
from imaginenav.core.files import atomic_write_json, file_sha256, to_jsonable
from imaginenav.core.provenance import git_revision

logger = logging.getLogger(__name__)

RUN_RECORD_NAME = "run.json"
_LIBRARIES = ("numpy", "scipy", "torch", "torchvision", "moderngl", "gymnasium", "ray", "openai")


class RunRecordError(InputError):
    """A run record cannot be written (e.g. a named checkpoint does not exist)."""


def _package_version() -> str | None:
    try:
        return metadata.version("imaginenav")
    except metadata.PackageNotFoundError:
        from imaginenav import __version__

        return __version__


def _library_versions() -> dict[str, str]:
    versions = {}
    for name in _LIBRARIES:
        try:
            versions[name] = metadata.version(name)  # metadata only: imports nothing heavy
        except metadata.PackageNotFoundError:
            pass
    return versions


def write_run_record(
    out_dir: str | os.PathLike,
    config: Any,
    seeds: Mapping[str, int],
    checkpoints: Mapping[str, str | os.PathLike | None] | None = None,
) -> Path:
    """Write ``out_dir/run.json``; return its path.

    ``config`` is the resolved config (a dict or a dataclass); ``seeds`` names every seed used;
    ``checkpoints`` maps a name to a weights file or folder (hashed) or ``None`` (none used).
    An older ``run.json`` that differs (a resumed run) is kept as ``run.<its time>.json``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    hashed: dict[str, Any] = {}
    for name, ckpt in (checkpoints or {}).items():
        if ckpt is None:
            hashed[name] = None
            continue
        ckpt_path = Path(ckpt)
        if not ckpt_path.exists():
            raise RunRecordError(f"checkpoint {name!r} not found at {ckpt_path}")
        hashed[name] = {
            "path": str(ckpt_path.resolve()),
            "sha256": file_sha256(ckpt_path),
            "bytes": ckpt_path.stat().st_size if ckpt_path.is_file() else None,
        }
    now = datetime.datetime.now(datetime.timezone.utc)
    record = {
        "time_utc": now.isoformat(timespec="seconds"),
        "config": to_jsonable(config, lenient=True),
        "seeds": to_jsonable(dict(seeds), lenient=True),
        "git_revision": git_revision(),
        "package_version": _package_version(),
        "checkpoints": hashed,
        "python": sys.version,
        "executable": sys.executable,
        "platform": platform.platform(),
        "machine": platform.machine(),
        "hostname": platform.node(),
        "cpu_count": os.cpu_count(),
        "argv": list(sys.argv),
        "libraries": _library_versions(),
    }
    path = out_dir / RUN_RECORD_NAME
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            old = None
        keep = {k: v for k, v in record.items() if k != "time_utc"}
        if old is None or {k: v for k, v in old.items() if k != "time_utc"} != keep:
            stamp = (old or {}).get("time_utc", "unknown").replace(":", "")
            backup = out_dir / f"run.{stamp}.json"
            os.replace(path, backup)
            logger.info("kept the previous run record as %s", backup)
    atomic_write_json(path, record)
    return path
