"""The results file: one JSON line per finished episode, appended (flush + fsync) as it finishes.

Rows are keyed by ``(method, episode_id)``. A torn last line (a kill in mid-write) is dropped and
can be repaired; any other damage is an error. Readers (:func:`load_results`) keep one row per
episode: its last ``"ok"`` row, else its last error row. One writer at a time
(:func:`exclusive_lock`).
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from imaginenav.eval.jobs import EpisodeJob, EvalRunError, config_fingerprint

logger = logging.getLogger(__name__)

__all__ = [
    "STATUS_OK",
    "STATUS_ERROR",
    "RESERVED_KEYS",
    "NONDETERMINISTIC_KEYS",
    "ResultsFileError",
    "ResultsFileLockedError",
    "read_results",
    "final_rows",
    "load_results",
    "ResultsWriter",
    "exclusive_lock",
    "row_head",
    "error_row",
]

STATUS_OK = "ok"
STATUS_ERROR = "error"
RESERVED_KEYS = ("method", "episode_id", "split", "seed", "status", "config_sha256", "wall_time_s", "error", "traceback")
"""Keys the runner writes into every row; an episode function may not return other values for them."""
NONDETERMINISTIC_KEYS = ("wall_time_s",)
"""Row keys that differ between two runs of the same job (drop them to compare runs)."""
_MAX_TRACEBACK_CHARS = 8000


class ResultsFileError(EvalRunError):
    """The results file is damaged in a way a kill cannot cause (not just a torn last line)."""


class ResultsFileLockedError(EvalRunError):
    """Another process is writing the same results file."""


def _parse_lines(path: Path) -> tuple[list[dict], bool]:
    """Rows of a JSONL results file, and whether a torn last line was dropped."""
    data = path.read_bytes()
    lines = data.split(b"\n")
    ends_clean = data.endswith(b"\n") or not data
    if ends_clean:
        lines = lines[:-1]
    rows: list[dict] = []
    torn = False
    for i, raw in enumerate(lines):
        is_last = i == len(lines) - 1
        if not raw.strip():
            continue
        try:
            row = json.loads(raw.decode("utf-8"))
            if not isinstance(row, dict):
                raise ValueError(f"expected a JSON object, got {type(row).__name__}")
        except ValueError as exc:
            if is_last:
                torn = True
                logger.warning("%s: dropping a torn last line (%d bytes, from a killed run): %s", path, len(raw), exc)
                break
            raise ResultsFileError(
                f"{path}:{i + 1}: not a JSON object ({exc}); only a torn last "
                f"line can come from a kill: repair or remove that line"
            ) from None
        for key in ("method", "episode_id"):
            if not isinstance(row.get(key), str):
                raise ResultsFileError(
                    f"{path}:{i + 1}: row has no string {key!r}: not a results file written by imaginenav.eval"
                )
        rows.append(row)
    return rows, torn or not ends_clean


def read_results(path: str | os.PathLike, *, repair: bool = False) -> list[dict]:
    """Every row of a results file in file order (retries included); ``[]`` if it does not exist.

    A torn last line (a kill in mid-write) is dropped and logged; with ``repair`` the file is then
    rewritten cleanly (atomically), so that appending goes on after a whole line.
    """
    path = Path(path)
    if not path.exists():
        return []
    rows, needs_rewrite = _parse_lines(path)
    if repair and needs_rewrite:
        tmp = path.with_name(path.name + ".repair.tmp")
        with open(tmp, "w", encoding="utf-8") as f:
            for row in rows:
                f.write(json.dumps(row) + "\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        logger.warning("%s: rewritten with its %d whole rows", path, len(rows))
    return rows


def final_rows(rows: Iterable[dict]) -> dict[tuple[str, str], dict]:
    """One row per (method, episode_id): the last ``"ok"`` row, else the last error row."""
    out: dict[tuple[str, str], dict] = {}
    for row in rows:
        key = (row["method"], row["episode_id"])
        old = out.get(key)
        if old is None or row.get("status", STATUS_OK) == STATUS_OK or old.get("status") == STATUS_ERROR:
            out[key] = row
    return out


def load_results(path: str | os.PathLike) -> list[dict]:
    """The results of a run, one row per episode (see :func:`final_rows`), in first-seen order."""
    return list(final_rows(read_results(path)).values())


class ResultsWriter:
    """Appends rows to the results file, each flushed and fsynced at once."""

    def __init__(self, path: Path):
        self.path = path
        self._file = open(path, "a", encoding="utf-8")

    def write(self, row: dict) -> dict:
        try:
            line = json.dumps(row)
        except (TypeError, ValueError) as exc:  # never lose the run to one unserialisable value
            row = {k: row[k] for k in ("method", "episode_id", "split", "seed") if k in row}
            row.update(status=STATUS_ERROR, error=f"result not JSON-serialisable: {exc}")
            line = json.dumps(row)
        self._file.write(line + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())
        return json.loads(line)  # what the file holds is what callers get back

    def close(self) -> None:
        self._file.close()


@contextmanager
def exclusive_lock(results_path: Path) -> Iterator[None]:
    """An exclusive lock on ``<results>.lock`` so that two runs never append to one file."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    lock_path = results_path.with_name(results_path.name + ".lock")
    fd = os.open(lock_path, os.O_CREAT | os.O_RDWR, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ResultsFileLockedError(f"{results_path} is being written by another run (lock {lock_path} held)") from None
        yield
    finally:
        os.close(fd)  # closing releases the lock; the kernel also releases it on SIGKILL


def row_head(job: EpisodeJob, status: str) -> dict:
    """The runner's keys of a job's row."""
    return {
        "method": job.method,
        "episode_id": job.episode_id,
        "split": job.split,
        "seed": job.seed,
        "status": status,
        "config_sha256": config_fingerprint(job.config),
    }


def error_row(job: EpisodeJob, error: str, tb: str | None = None, wall_time_s: float | None = None) -> dict:
    """The row of a job that failed (retried by the next run on the same file)."""
    row = row_head(job, STATUS_ERROR)
    row["error"] = error
    if tb:
        row["traceback"] = tb[-_MAX_TRACEBACK_CHARS:]
    if wall_time_s is not None:
        row["wall_time_s"] = wall_time_s
    return row


def rename_rows(results_path: str | os.PathLike, moves: dict[tuple[str, str], tuple[str, str]]) -> dict[str, int]:
    """Give the rows of ``(method, config_sha256)`` in ``moves`` their new ``(method, config_sha256)``,
    rewriting the file atomically under its lock; returns how many rows each new method took. Only
    rows whose old name *and* fingerprint match move, so a row of another config is never relabelled;
    a row whose new key is already taken stays where it is."""
    from imaginenav.core.files import atomic_write_text

    path = Path(results_path)
    counts: dict[str, int] = {new: 0 for new, _ in moves.values()}
    if not path.is_file() or not moves:
        return counts
    with exclusive_lock(path):
        rows = read_results(path, repair=True)
        taken = {(str(r.get("method")), str(r.get("episode_id"))) for r in rows}
        changed = False
        for row in rows:
            move = moves.get((str(row.get("method")), str(row.get("config_sha256"))))
            if move is None or (move[0], str(row.get("episode_id"))) in taken:
                continue
            taken.add((move[0], str(row.get("episode_id"))))
            row["method"], row["config_sha256"] = move
            counts[move[0]] += 1
            changed = True
        if changed:
            atomic_write_text(path, "".join(json.dumps(r) + "\n" for r in rows))
    return counts
