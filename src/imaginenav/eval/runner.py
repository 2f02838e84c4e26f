"""Parallel, resumable episode runs: the jobs not yet done, run by an executor, written as they finish.

A run is a list of :class:`~imaginenav.eval.jobs.EpisodeJob` and an episode function ``fn(job) ->
dict`` (see :mod:`imaginenav.eval.executors`). The parent process alone appends each finished
episode to the results file (:mod:`imaginenav.eval.results`), keyed by ``(method, episode_id)``.
Starting again on the same file skips the episodes already done, so a run killed at any point loses
at most the episodes that were running, and none is counted twice.

An episode whose function raises is recorded with ``"status": "error"`` (its message and traceback
in the row); it does not count as done, and the next run on the same file retries it.

Executors: ``workers=1`` in this process; ``workers>1`` a spawn process pool of thread-limited
workers; ``ray_address`` Ray tasks.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from imaginenav.eval.executors import FnRef, check_picklable, resolve_fn, run_in_process, run_pool, run_ray
from imaginenav.eval.jobs import EpisodeJob, EvalRunError, config_fingerprint
from imaginenav.eval.results import STATUS_ERROR, STATUS_OK, ResultsWriter, exclusive_lock, final_rows, read_results

logger = logging.getLogger(__name__)

__all__ = ["ResumeMismatchError", "DuplicateJobError", "run_jobs"]


class ResumeMismatchError(EvalRunError):
    """A finished episode in the results file was run with another seed or config than this job."""


class DuplicateJobError(EvalRunError):
    """Two jobs share one (method, episode_id) key."""


class _Progress:
    """tqdm bar of episodes done/total with running SR and SPL over this job set."""

    def __init__(self, total: int, done_rows: Iterable[dict], enabled: bool):
        self.n_success = self.n_spl = self.sum_success = self.sum_spl = 0.0
        self.n_error = 0
        initial = 0
        for row in done_rows:
            self._add(row)
            initial += 1
        self.bar = None
        if enabled:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="ep", desc="episodes", dynamic_ncols=True)
            self.bar.set_postfix_str(self._postfix(), refresh=False)

    def _add(self, row: dict) -> None:
        if row.get("status", STATUS_OK) != STATUS_OK:
            self.n_error += 1
            return
        for key, attr in (("success", "success"), ("spl", "spl")):
            value = row.get(key)
            if isinstance(value, (bool, int, float)) and math.isfinite(float(value)):
                setattr(self, f"n_{attr}", getattr(self, f"n_{attr}") + 1)
                setattr(self, f"sum_{attr}", getattr(self, f"sum_{attr}") + float(value))

    def _postfix(self) -> str:
        sr = f"{100 * self.sum_success / self.n_success:.1f}%" if self.n_success else "-"
        spl = f"{100 * self.sum_spl / self.n_spl:.1f}%" if self.n_spl else "-"
        return f"SR {sr} SPL {spl}" + (f" errors {self.n_error}" if self.n_error else "")

    def update(self, row: dict) -> None:
        self._add(row)
        if self.bar is not None:
            self.bar.set_postfix_str(self._postfix(), refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _check_jobs(jobs: Sequence[EpisodeJob]) -> None:
    seen: set[tuple[str, str]] = set()
    for i, job in enumerate(jobs):
        if not isinstance(job, EpisodeJob):
            raise TypeError(f"jobs[{i}] is a {type(job).__name__}, expected EpisodeJob")
        if not isinstance(job.seed, int) or isinstance(job.seed, bool):
            raise TypeError(f"jobs[{i}] ({job.method}, {job.episode_id}): seed must be an int, got {job.seed!r}")
        if job.key in seen:
            raise DuplicateJobError(f"two jobs for method {job.method!r}, episode {job.episode_id!r}")
        seen.add(job.key)


def run_jobs(
    jobs: Sequence[EpisodeJob],
    fn: FnRef,
    results_path: str | os.PathLike,
    *,
    workers: int = 1,
    ray_address: str | None = None,
    progress: bool = True,
    threads_per_worker: int = 1,
    in_process: bool | None = None,
    on_start: Callable[[], object] | None = None,
) -> list[dict]:
    """Run every job not yet done in ``results_path``; return one row per job, in job order.

    Args:
        jobs: the episodes to run; their (method, episode_id) keys must be unique.
        fn: ``fn(job) -> dict`` of JSON-serialisable metrics (``success``, ``spl``, ``soft_spl``,
            ``distance_to_goal``, ``num_steps``, ``object_category``, ...): a top-level function or a
            ``"module:function"`` string (workers import it).
        results_path: the JSONL file, created if missing, appended to and resumed from.
        workers: number of parallel episodes (process pool, or Ray CPUs for ``ray_address="local"``).
        ray_address: ``None`` (no Ray), ``"local"``, ``"auto"`` or a cluster address.
        progress: show a tqdm bar (episodes, running SR/SPL, ETA).
        threads_per_worker: thread limit of each worker process (and CPUs per Ray task).
        in_process: run in this process; default: when ``workers == 1`` and no Ray. ``False`` with
            ``workers=1`` gives one thread-limited worker process (fair scaling measurements);
            ``True`` runs the episodes one after another here, whatever ``workers`` says.
        on_start: called once the results file is locked and every finished episode in it matches
            its job (so a refused run writes nothing, e.g. no ``run.json``), before any job runs.

    Raises:
        ResumeMismatchError: an episode already done in the file had another seed or config.
        ResultsFileError, ResultsFileLockedError, DuplicateJobError, EpisodeFnError.
    """
    jobs = list(jobs)
    _check_jobs(jobs)
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive int, got {workers!r}")
    if not isinstance(threads_per_worker, int) or threads_per_worker < 1:
        raise ValueError(f"threads_per_worker must be a positive int, got {threads_per_worker!r}")
    resolve_fn(fn)  # fail here, not in every worker
    results_path = Path(results_path)
    results_path.parent.mkdir(parents=True, exist_ok=True)

    with exclusive_lock(results_path):
        existing = final_rows(read_results(results_path, repair=True))
        todo: list[EpisodeJob] = []
        n_retry = 0
        for job in jobs:
            old = existing.get(job.key)
            if old is not None and old.get("status", STATUS_OK) == STATUS_OK:
                fingerprint = config_fingerprint(job.config)
                if old.get("seed") != job.seed or old.get("config_sha256", fingerprint) != fingerprint:
                    raise ResumeMismatchError(
                        f"{results_path}: episode ({job.method}, {job.episode_id}) was run with seed "
                        f"{old.get('seed')} / config {old.get('config_sha256')}, this job has seed {job.seed} / "
                        f"config {fingerprint}: use a new results file for a changed run"
                    )
                continue
            n_retry += old is not None
            todo.append(job)
        done_keys = {job.key for job in jobs} - {job.key for job in todo}
        logger.info(
            "%s: %d jobs, %d already done, %d failed before and retried, %d to run",
            results_path,
            len(jobs),
            len(done_keys),
            n_retry,
            len(todo) - n_retry,
        )

        if on_start is not None:
            on_start()
        bar = _Progress(len(jobs), (existing[k] for k in done_keys), progress)
        writer = ResultsWriter(results_path)
        job_keys = {job.key for job in jobs}

        def record(row: dict) -> None:
            row = writer.write(row)
            key = (row["method"], row["episode_id"])
            if key in job_keys:
                existing[key] = row
            bar.update(row)
            if row.get("status") == STATUS_ERROR:
                logger.error("episode (%s, %s) failed: %s", row["method"], row["episode_id"], row.get("error"))

        try:
            if todo:
                if ray_address is not None:
                    run_ray(todo, fn, workers, threads_per_worker, ray_address, record)
                elif in_process if in_process is not None else workers == 1:
                    run_in_process(todo, fn, record)
                else:
                    check_picklable(fn)
                    run_pool(todo, fn, workers, threads_per_worker, record)
        finally:
            writer.close()
            bar.close()

    rows = [existing[job.key] for job in jobs]
    n_error = sum(row.get("status") == STATUS_ERROR for row in rows)
    if n_error:
        logger.warning("%d of %d episodes ended in an error; run again on %s to retry them", n_error, len(rows), results_path)
    return rows
