"""What an evaluation runs: :class:`EpisodeJob` (a method on one episode, with its seed and config).

A job's ``config`` is plain JSON-able data; :func:`config_fingerprint` of it is written into every
results row, and a resumed run refuses a finished episode whose fingerprint differs.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Iterable, Mapping
from typing import Any

from imaginenav.core.errors import InputError
from imaginenav.core.files import to_jsonable
from imaginenav.core.perception import split_perception_suffix

__all__ = ["EvalRunError", "EpisodeJob", "derive_episode_seed", "build_jobs", "config_fingerprint"]


class EvalRunError(InputError):
    """Base class of the evaluation runner's errors."""


@dataclasses.dataclass
class EpisodeJob:
    """One episode to run with one method."""

    method: str
    """Name of the method (a row of the results table), e.g. ``"imaginenav"``."""
    episode_id: str
    """Episode id within the split (unique per method)."""
    split: str
    """Dataset split, e.g. ``"val"``."""
    seed: int
    """Seed for everything random in this episode (see :func:`derive_episode_seed`)."""
    config: dict = dataclasses.field(default_factory=dict)
    """Resolved, JSON-serialisable configuration of the method for this episode."""

    @property
    def key(self) -> tuple[str, str]:
        """The results-file key, ``(method, episode_id)``."""
        return (self.method, self.episode_id)


def derive_episode_seed(run_seed: int, method: str, episode_id: str) -> int:
    """A seed in ``[0, 2**32)`` for one episode, from sha256 of (run seed, method, episode id).

    It is the same in every process and on every machine (unlike ``hash()``), and does not depend on
    the order or the worker the episode runs in. 32 bits fit numpy's legacy seeding and torch. The
    method's perception suffix (``-learned-perception``, ``-oracle-perception``) is left out: a
    method's two perceptions run an episode on the same random streams (paired), and rows written
    before the suffix existed, when the unsuffixed name meant the oracle's perception, keep their
    seeds under ``<method>-oracle-perception``.
    """
    method = split_perception_suffix(method)[0]
    text = f"imaginenav-episode-seed\x00{int(run_seed)}\x00{method}\x00{episode_id}"
    return int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:4], "big")


def build_jobs(methods: Mapping[str, dict], episode_ids: Iterable[str], *, split: str, run_seed: int) -> list[EpisodeJob]:
    """Every (method, episode) pair as a job, method-major, each with its derived seed."""
    episode_ids = [str(e) for e in episode_ids]
    return [
        EpisodeJob(method=m, episode_id=e, split=split, seed=derive_episode_seed(run_seed, m, e), config=dict(cfg))
        for m, cfg in methods.items()
        for e in episode_ids
    ]


def config_fingerprint(config: Mapping[str, Any]) -> str:
    """First 16 hex digits of sha256 of the config as canonical JSON (to detect a changed config).

    Values JSON cannot hold are taken by ``repr``: keep configs to plain data, so that the
    fingerprint is the same in every process."""
    text = json.dumps(to_jsonable(config, lenient=True), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]
