"""A content-addressed on-disk cache of VLM replies.

The key is a sha256 over everything that decides the reply: model, system prompt, the conversation's
text, the image pixels (with shape, dtype and the encoding sent) and the sampling settings. Each entry
is one JSON file ``<dir>/<key[:2]>/<key>.json`` written atomically (temp file in the same folder,
fsync, ``os.replace``), so several processes may share a cache: a reader sees a whole entry or none.
A file that does not hold a valid entry (bad JSON, wrong schema, truncated) is a miss, logged as a
warning and counted in ``corrupt_count``; the next write of that key replaces it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from imaginenav.core.files import atomic_write_bytes

__all__ = ["VLMCache", "CachedReply", "cache_key", "CACHE_SCHEMA_VERSION"]

logger = logging.getLogger(__name__)

CACHE_SCHEMA_VERSION = 1
_USAGE_KEYS = ("prompt_tokens", "completion_tokens", "total_tokens")


@dataclass(frozen=True)
class CachedReply:
    """A stored reply: the model's text and the usage the original call reported."""

    text: str
    usage: dict[str, int] = field(default_factory=dict)
    model: str = ""


def _image_digest(image: np.ndarray) -> str:
    array = np.ascontiguousarray(image)
    digest = hashlib.sha256()
    digest.update(f"{array.dtype.str}|{array.shape}|".encode())
    digest.update(array.tobytes())
    return digest.hexdigest()


def cache_key(
    *,
    model: str,
    system: str | None,
    messages: Sequence[str],
    images: Sequence[np.ndarray],
    temperature: float,
    max_tokens: int,
    detail: str,
    image_format: str = "png",
) -> str:
    """sha256 hex digest identifying one request.

    ``messages`` are the conversation's texts in order (the prompt, then any assistant/user turns of a
    re-ask); ``images`` the pixel arrays sent (hashed with shape and dtype, so the PNG encoder's
    version does not matter; ``image_format`` is in the key since JPEG changes what the model sees).
    """
    payload = {
        "v": CACHE_SCHEMA_VERSION,
        "model": model,
        "system": system,
        "messages": list(messages),
        "images": [_image_digest(np.asarray(image)) for image in images],
        "temperature": float(temperature),
        "max_tokens": int(max_tokens),
        "detail": detail,
        "image_format": image_format,
    }
    encoded = json.dumps(payload, sort_keys=True, ensure_ascii=True, separators=(",", ":")).encode()
    return hashlib.sha256(encoded).hexdigest()


class VLMCache:
    """Replies stored by request key under ``directory`` (created if missing); safe across processes."""

    def __init__(self, directory: str | os.PathLike[str]) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.hits = 0
        self.misses = 0
        self.corrupt_count = 0
        self.writes = 0
        self._lock = threading.Lock()

    def __repr__(self) -> str:
        return (
            f"VLMCache(directory={str(self.directory)!r}, hits={self.hits}, misses={self.misses}, "
            f"corrupt={self.corrupt_count}, writes={self.writes})"
        )

    def path_for(self, key: str) -> Path:
        """The file holding ``key``'s entry."""
        if len(key) != 64 or any(c not in "0123456789abcdef" for c in key):
            raise ValueError(f"cache key must be a sha256 hex digest, got {key!r}")
        return self.directory / key[:2] / f"{key}.json"

    def get(self, key: str) -> CachedReply | None:
        """The stored reply for ``key``, or None (a miss; corrupt entries count as misses)."""
        path = self.path_for(key)
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            self._count(miss=True)
            return None
        except OSError as exc:
            logger.warning("VLM cache entry %s unreadable (%s); treating as a miss", path, exc)
            self._count(miss=True, corrupt=True)
            return None
        try:
            entry = _validate_entry(json.loads(raw.decode("utf-8")), key)
        except (ValueError, UnicodeDecodeError) as exc:
            logger.warning("VLM cache entry %s is corrupt (%s); treating as a miss", path, exc)
            self._count(miss=True, corrupt=True)
            return None
        self._count(hit=True)
        return entry

    def put(self, key: str, reply: CachedReply) -> Path:
        """Store ``reply`` under ``key`` atomically; returns the entry's path."""
        path = self.path_for(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        entry = {
            "schema": CACHE_SCHEMA_VERSION,
            "key": key,
            "model": reply.model,
            "text": reply.text,
            "usage": {k: int(reply.usage.get(k, 0) or 0) for k in _USAGE_KEYS},
        }
        data = json.dumps(entry, ensure_ascii=False, sort_keys=True).encode("utf-8")
        atomic_write_bytes(path, data, sync_folder=True)
        with self._lock:
            self.writes += 1
        return path

    def stats(self) -> dict[str, int]:
        return {"hits": self.hits, "misses": self.misses, "corrupt": self.corrupt_count, "writes": self.writes}

    def _count(self, *, hit: bool = False, miss: bool = False, corrupt: bool = False) -> None:
        with self._lock:
            self.hits += int(hit)
            self.misses += int(miss)
            self.corrupt_count += int(corrupt)


def _validate_entry(entry: Any, key: str) -> CachedReply:
    if not isinstance(entry, dict):
        raise ValueError(f"entry is a {type(entry).__name__}, not an object")
    if entry.get("schema") != CACHE_SCHEMA_VERSION:
        raise ValueError(f"schema {entry.get('schema')!r} is not {CACHE_SCHEMA_VERSION}")
    if entry.get("key") != key:
        raise ValueError("entry's key does not match its file name")
    text = entry.get("text")
    if not isinstance(text, str):
        raise ValueError("entry has no text")
    usage = entry.get("usage")
    if not isinstance(usage, dict) or any(
        not isinstance(usage.get(k), int) or isinstance(usage.get(k), bool) for k in _USAGE_KEYS
    ):
        raise ValueError("entry's usage is malformed")
    model = entry.get("model", "")
    return CachedReply(text=text, usage={k: usage[k] for k in _USAGE_KEYS}, model=model if isinstance(model, str) else "")
