"""What a run was: ``run.json`` with resolved config, seeds, code revision, checkpoint hashes, machine."""

from __future__ import annotations

import dataclasses
import datetime
import enum
import hashlib
import json
import logging
import os
import platform
import subprocess
import sys
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

logger = logging.getLogger(__name__)

RUN_RECORD_NAME = "run.json"
_LIBRARIES = ("numpy", "scipy", "torch", "torchvision", "moderngl", "gymnasium", "ray", "openai")


class RunRecordError(Exception):
    """A run record cannot be written (e.g. a named checkpoint does not exist)."""


def git_revision(path: str | os.PathLike | None = None) -> str | None:
    """``HEAD``'s commit of the checkout holding ``path`` (default: this package), with ``-dirty``
    appended when tracked files differ from it; ``None`` outside a checkout or without git."""
    cwd = Path(path) if path is not None else Path(__file__).resolve().parent
    if cwd.is_file():
        cwd = cwd.parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True,
                              timeout=10)
        if head.returncode != 0:
            return None
        revision = head.stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=cwd,
                                capture_output=True, text=True, timeout=30)
        if status.returncode == 0 and status.stdout.strip():
            revision += "-dirty"
        return revision or None
    except (OSError, subprocess.SubprocessError, ValueError):
        return None


def file_sha256(path: str | os.PathLike, *, chunk_bytes: int = 1 << 20) -> str:
    """Hex sha256 of a file's bytes, or of a folder's files (sorted relative path and hash of each)."""
    path = Path(path)
    if path.is_dir():
        digest = hashlib.sha256()
        for file in sorted(p for p in path.rglob("*") if p.is_file()):
            digest.update(file.relative_to(path).as_posix().encode("utf-8") + b"\x00")
            digest.update(file_sha256(file, chunk_bytes=chunk_bytes).encode("ascii") + b"\n")
        return digest.hexdigest()
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(chunk_bytes):
            digest.update(chunk)
    return digest.hexdigest()


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, enum.Enum):
        return _jsonable(obj.value)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return _jsonable(dataclasses.asdict(obj))
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if hasattr(obj, "tolist") and hasattr(obj, "dtype"):
        return obj.tolist()
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    return repr(obj)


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


def write_run_record(out_dir: str | os.PathLike, config: Any, seeds: Mapping[str, int],
                     checkpoints: Mapping[str, str | os.PathLike | None] | None = None) -> Path:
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
        hashed[name] = {"path": str(ckpt_path.resolve()), "sha256": file_sha256(ckpt_path),
                        "bytes": ckpt_path.stat().st_size if ckpt_path.is_file() else None}
    now = datetime.datetime.now(datetime.timezone.utc)
    record = {
        "time_utc": now.isoformat(timespec="seconds"),
        "config": _jsonable(config),
        "seeds": _jsonable(dict(seeds)),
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
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(record, indent=2, sort_keys=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path
