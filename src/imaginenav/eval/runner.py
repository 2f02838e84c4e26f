"""Parallel, resumable episode runs: one JSONL line per finished episode, written as it finishes.

A run is a list of :class:`EpisodeJob` and an episode function ``fn(job) -> dict`` (a top-level
function, or a ``"module:function"`` string, so that spawned workers can import it). The parent
process alone appends each finished episode to the results file (flush + fsync), keyed by
``(method, episode_id)``. Starting again on the same file skips the episodes already done, so a run
killed at any point loses at most the episodes that were running, and none is counted twice.

An episode whose function raises is recorded with ``"status": "error"`` (its message and traceback
in the row); it does not count as done, and the next run on the same file retries it. Readers
(:func:`load_results`) keep one row per episode: its last ``"ok"`` row, else its last error row.

Backends:

- ``workers=1``: in this process (no thread limits are applied to the parent).
- ``workers>1``: a ``ProcessPoolExecutor`` started with ``spawn`` (a pool forked after an EGL context
  hangs), each worker limited to ``threads_per_worker`` threads (OMP/MKL/OpenBLAS/llvmpipe).
- ``ray_address``: each episode a Ray task (``"local"`` starts a Ray instance here with
  ``workers * threads_per_worker`` CPUs; ``"auto"`` or ``"host:port"`` joins a cluster).
"""

from __future__ import annotations

import collections
import concurrent.futures
import dataclasses
import hashlib
import importlib
import json
import logging
import math
import multiprocessing
import os
import pickle
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Union

logger = logging.getLogger(__name__)

EpisodeFn = Callable[["EpisodeJob"], dict]
FnRef = Union[str, EpisodeFn]

STATUS_OK = "ok"
STATUS_ERROR = "error"
RESERVED_KEYS = ("method", "episode_id", "split", "seed", "status", "config_sha256", "wall_time_s",
                 "error", "traceback")
"""Keys the runner writes into every row; an episode function may not return other values for them."""
NONDETERMINISTIC_KEYS = ("wall_time_s",)
"""Row keys that differ between two runs of the same job (drop them to compare runs)."""
THREAD_ENV_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "LP_NUM_THREADS",
                   "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")
"""Thread-count variables read by OpenMP (torch), MKL, OpenBLAS, Mesa llvmpipe, numexpr, Accelerate."""
_MAX_TRACEBACK_CHARS = 8000


class EvalRunError(Exception):
    """Base class of the runner's errors."""


class ResultsFileError(EvalRunError):
    """The results file is damaged in a way a kill cannot cause (not just a torn last line)."""


class ResumeMismatchError(EvalRunError):
    """A finished episode in the results file was run with another seed or config than this job."""


class DuplicateJobError(EvalRunError):
    """Two jobs share one (method, episode_id) key."""


class ResultsFileLockedError(EvalRunError):
    """Another process is writing the same results file."""


class EpisodeFnError(EvalRunError):
    """The episode function cannot be resolved or used."""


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
    the order or the worker the episode runs in. 32 bits fit numpy's legacy seeding and torch.
    """
    text = f"imaginenav-episode-seed\x00{int(run_seed)}\x00{method}\x00{episode_id}"
    return int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:4], "big")


def build_jobs(methods: Mapping[str, dict], episode_ids: Iterable[str], *, split: str,
               run_seed: int) -> list[EpisodeJob]:
    """Every (method, episode) pair as a job, method-major, each with its derived seed."""
    episode_ids = [str(e) for e in episode_ids]
    return [EpisodeJob(method=m, episode_id=e, split=split, seed=derive_episode_seed(run_seed, m, e),
                       config=dict(cfg))
            for m, cfg in methods.items() for e in episode_ids]


def config_fingerprint(config: Mapping[str, Any]) -> str:
    """First 16 hex digits of sha256 of the config as canonical JSON (to detect a changed config).

    Values JSON cannot hold are taken by ``repr``: keep configs to plain data, so that the
    fingerprint is the same in every process."""
    text = json.dumps(_to_jsonable(config, lenient=True), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


# --------------------------------------------------------------------------- results file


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
                logger.warning("%s: dropping a torn last line (%d bytes, from a killed run): %s",
                               path, len(raw), exc)
                break
            raise ResultsFileError(f"{path}:{i + 1}: not a JSON object ({exc}); only a torn last "
                                   f"line can come from a kill: repair or remove that line") from None
        for key in ("method", "episode_id"):
            if not isinstance(row.get(key), str):
                raise ResultsFileError(f"{path}:{i + 1}: row has no string {key!r}: not a results file "
                                       f"written by imaginenav.eval.runner")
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


class _ResultsWriter:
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
def _exclusive_lock(results_path: Path) -> Iterator[None]:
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
            raise ResultsFileLockedError(f"{results_path} is being written by another run "
                                         f"(lock {lock_path} held)") from None
        yield
    finally:
        os.close(fd)  # closing releases the lock; the kernel also releases it on SIGKILL


# --------------------------------------------------------------------------- the episode itself


def _to_jsonable(obj: Any, *, lenient: bool = False) -> Any:
    """Plain JSON types from numpy scalars/arrays, tuples, paths and dataclasses."""
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    if isinstance(obj, Mapping):
        return {str(k): _to_jsonable(v, lenient=lenient) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_to_jsonable(v, lenient=lenient) for v in obj]
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return _to_jsonable(dataclasses.asdict(obj), lenient=lenient)
    if hasattr(obj, "tolist") and hasattr(obj, "dtype"):  # numpy scalar or array, without importing numpy
        return _to_jsonable(obj.tolist(), lenient=lenient)
    if hasattr(obj, "item") and callable(obj.item):  # e.g. a 0-d torch tensor
        try:
            return _to_jsonable(obj.item(), lenient=lenient)
        except (TypeError, ValueError):
            pass
    if lenient:
        return repr(obj)
    raise TypeError(f"value of type {type(obj).__name__} is not JSON-serialisable")


def _row_head(job: EpisodeJob, status: str) -> dict:
    return {"method": job.method, "episode_id": job.episode_id, "split": job.split, "seed": job.seed,
            "status": status, "config_sha256": config_fingerprint(job.config)}


def _error_row(job: EpisodeJob, error: str, tb: str | None = None, wall_time_s: float | None = None) -> dict:
    row = _row_head(job, STATUS_ERROR)
    row["error"] = error
    if tb:
        row["traceback"] = tb[-_MAX_TRACEBACK_CHARS:]
    if wall_time_s is not None:
        row["wall_time_s"] = wall_time_s
    return row


def _resolve_fn(ref: FnRef) -> EpisodeFn:
    """The callable behind a ``"module:function"`` string (or the callable itself)."""
    if callable(ref):
        return ref
    if not isinstance(ref, str) or ":" not in ref:
        raise EpisodeFnError(f"episode function must be a callable or a 'module:function' string, got {ref!r}")
    module_name, _, qualname = ref.partition(":")
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as exc:
        raise EpisodeFnError(f"cannot import module {module_name!r} of episode function {ref!r}: {exc}") from exc
    for part in qualname.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise EpisodeFnError(f"module {module_name!r} has no attribute {qualname!r} (episode function {ref!r})")
    if not callable(obj):
        raise EpisodeFnError(f"episode function {ref!r} is not callable")
    return obj


_FN_CACHE: dict[str, EpisodeFn] = {}


def _resolve_cached(ref: FnRef) -> EpisodeFn:
    if callable(ref):
        return ref
    if ref not in _FN_CACHE:
        _FN_CACHE[ref] = _resolve_fn(ref)
    return _FN_CACHE[ref]


def _limit_torch_threads(threads: int | None) -> None:
    # torch reads OMP_NUM_THREADS when first imported; this catches a torch imported before that.
    torch = sys.modules.get("torch")
    if threads and torch is not None and hasattr(torch, "set_num_threads"):
        if torch.get_num_threads() != threads:
            torch.set_num_threads(threads)


def _execute_job(fn_ref: FnRef, job: EpisodeJob, threads: int | None) -> dict:
    """Run one episode; any exception becomes an error row (never raised to the caller)."""
    t0 = time.perf_counter()
    try:
        fn = _resolve_cached(fn_ref)
        _limit_torch_threads(threads)
        result = fn(job)
        if not isinstance(result, Mapping):
            raise EpisodeFnError(f"episode function returned {type(result).__name__}, expected a dict")
        result = _to_jsonable(result)
    except (Exception, SystemExit) as exc:  # SystemExit: a library's exit() must not end the run
        return _error_row(job, f"{type(exc).__name__}: {exc}", traceback.format_exc(),
                          round(time.perf_counter() - t0, 4))
    row = _row_head(job, STATUS_OK)
    for key, value in result.items():
        if key in RESERVED_KEYS:
            if key not in row or value != row[key]:
                return _error_row(job, f"episode function returned the runner's key {key!r}={value!r} "
                                       f"(the runner's value: {row.get(key)!r}): rename it")
            continue
        row[key] = value
    row["wall_time_s"] = round(time.perf_counter() - t0, 4)
    return row


# --------------------------------------------------------------------------- worker processes


def _set_thread_env(threads: int) -> None:
    for name in THREAD_ENV_VARS:
        os.environ[name] = str(threads)


def _watch_parent(parent_pid: int) -> None:
    # A SIGKILLed parent leaves spawn workers blocked on their queue for ever: exit when it is gone.
    while True:
        time.sleep(0.5)
        if os.getppid() != parent_pid:
            os._exit(1)


def _init_worker(threads: int, parent_pid: int) -> None:
    """Pool initializer: one-thread numerical libraries, and exit when the parent dies."""
    _set_thread_env(threads)
    _limit_torch_threads(threads)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True,
                     name="imaginenav-parent-watch").start()


@contextmanager
def _child_thread_env(threads: int) -> Iterator[None]:
    """Thread limits in os.environ while the pool spawns workers: they must precede any import in
    the child (spawn imports the parent's main module before the initializer runs)."""
    saved = {name: os.environ.get(name) for name in THREAD_ENV_VARS}
    _set_thread_env(threads)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _run_in_process(todo: Sequence[EpisodeJob], fn_ref: FnRef, record: Callable[[dict], None]) -> None:
    for job in todo:
        record(_execute_job(fn_ref, job, None))


def _run_pool(todo: Sequence[EpisodeJob], fn_ref: FnRef, workers: int, threads: int,
              record: Callable[[dict], None]) -> None:
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("spawn")
    pending = collections.deque(todo)
    max_in_flight = 2 * workers  # bounded, so that a dying pool takes few episodes with it
    with _child_thread_env(threads):
        while pending:
            pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(threads, os.getpid()))
            in_flight: dict[concurrent.futures.Future, EpisodeJob] = {}
            broken = False
            try:
                while in_flight or (pending and not broken):
                    while pending and not broken and len(in_flight) < max_in_flight:
                        job = pending.popleft()
                        in_flight[pool.submit(_execute_job, fn_ref, job, threads)] = job
                    done, _ = concurrent.futures.wait(in_flight, return_when=concurrent.futures.FIRST_COMPLETED)
                    for fut in done:
                        job = in_flight.pop(fut)
                        try:
                            row = fut.result()
                        except BrokenProcessPool:
                            broken = True
                            row = _error_row(job, "BrokenProcessPool: a worker process died while this "
                                                  "episode was running or queued; retried on the next run")
                        except Exception as exc:  # e.g. the job could not be pickled
                            row = _error_row(job, f"{type(exc).__name__}: {exc}", traceback.format_exc())
                        record(row)
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            pool.shutdown(wait=True)
            if broken:
                logger.error("a worker process died; starting a new pool for the %d episodes left", len(pending))


# --------------------------------------------------------------------------- Ray


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise EvalRunError("ray_address given but Ray is not installed: pip install 'imaginenav[ray]'") from exc
    return ray


def _fn_for_ray(fn: FnRef) -> FnRef:
    """A "module:qualname" string where fn is importable by name (Ray workers need not share our
    sys.path modules by reference); otherwise the callable, which Ray pickles by value."""
    if isinstance(fn, str):
        return fn
    module, qualname = getattr(fn, "__module__", None), getattr(fn, "__qualname__", "")
    if module and module != "__main__" and "<" not in qualname:
        try:
            if _resolve_fn(f"{module}:{qualname}") is fn:
                return f"{module}:{qualname}"
        except EpisodeFnError:
            pass
    return fn


def _ray_execute_job(fn_ref: FnRef, job: EpisodeJob, threads: int, sys_path: list[str]) -> dict:
    """Body of the Ray task: the driver's sys.path (so "module:function" resolves), thread limits."""
    for entry in sys_path:
        if entry not in sys.path:
            sys.path.append(entry)
    _set_thread_env(threads)
    return _execute_job(fn_ref, job, threads)


def _run_ray(todo: Sequence[EpisodeJob], fn_ref: FnRef, workers: int, threads: int, ray_address: str,
             record: Callable[[dict], None]) -> None:
    ray = _import_ray()
    started_here = False
    if ray.is_initialized():
        logger.info("using the Ray instance already initialised in this process")
    elif ray_address == "local":
        ray.init(num_cpus=workers * threads, include_dashboard=False)
        started_here = True
    else:
        ray.init(address=ray_address)
        started_here = True
    try:
        task = ray.remote(_ray_execute_job).options(num_cpus=threads, max_retries=0)
        ref_arg = _fn_for_ray(fn_ref)
        sys_path = [p for p in sys.path if p]
        cpus = int(ray.cluster_resources().get("CPU", workers * threads))
        max_in_flight = max(2, 2 * max(1, cpus // threads))
        pending = collections.deque(todo)
        in_flight: dict[Any, EpisodeJob] = {}
        try:
            while pending or in_flight:
                while pending and len(in_flight) < max_in_flight:
                    job = pending.popleft()
                    in_flight[task.remote(ref_arg, job, threads, sys_path)] = job
                done, _ = ray.wait(list(in_flight), num_returns=1)
                for obj_ref in done:
                    job = in_flight.pop(obj_ref)
                    try:
                        row = ray.get(obj_ref)
                    except Exception as exc:  # a crashed worker or an unpicklable argument
                        row = _error_row(job, f"{type(exc).__name__}: {exc}")
                    record(row)
        except BaseException:
            for obj_ref in in_flight:
                ray.cancel(obj_ref, force=True)
            raise
    finally:
        if started_here:
            ray.shutdown()


# --------------------------------------------------------------------------- progress and entry point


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


def _check_picklable(fn: FnRef) -> None:
    try:
        pickle.dumps(fn)
    except Exception as exc:
        raise EpisodeFnError(f"episode function {fn!r} cannot be sent to worker processes ({exc}): use a "
                             f"top-level function or a 'module:function' string") from exc


def run_jobs(jobs: Sequence[EpisodeJob], fn: FnRef, results_path: str | os.PathLike, *, workers: int = 1,
             ray_address: str | None = None, progress: bool = True, threads_per_worker: int = 1,
             in_process: bool | None = None) -> list[dict]:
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
    _resolve_fn(fn)  # fail here, not in every worker
    results_path = Path(results_path)
    results_path.parent.mkdir(parents=True, exist_ok=True)

    with _exclusive_lock(results_path):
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
                        f"config {fingerprint}: use a new results file for a changed run")
                continue
            n_retry += old is not None
            todo.append(job)
        done_keys = {job.key for job in jobs} - {job.key for job in todo}
        logger.info("%s: %d jobs, %d already done, %d failed before and retried, %d to run", results_path,
                    len(jobs), len(done_keys), n_retry, len(todo) - n_retry)

        bar = _Progress(len(jobs), (existing[k] for k in done_keys), progress)
        writer = _ResultsWriter(results_path)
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
                    _run_ray(todo, fn, workers, threads_per_worker, ray_address, record)
                elif in_process if in_process is not None else workers == 1:
                    _run_in_process(todo, fn, record)
                else:
                    _check_picklable(fn)
                    _run_pool(todo, fn, workers, threads_per_worker, record)
        finally:
            writer.close()
            bar.close()

    rows = [existing[job.key] for job in jobs]
    n_error = sum(row.get("status") == STATUS_ERROR for row in rows)
    if n_error:
        logger.warning("%d of %d episodes ended in an error; run again on %s to retry them",
                       n_error, len(rows), results_path)
    return rows
