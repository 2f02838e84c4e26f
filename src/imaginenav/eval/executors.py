"""Where episodes run: in this process, in a spawn process pool, or as Ray tasks.

An episode function ``fn(job) -> dict`` is a top-level function or a ``"module:function"`` string
(spawned workers import it). :func:`execute_job` runs one job and turns any exception into an error
row; each executor hands every finished row to ``record`` (the runner's writer) as it finishes.

- in process (no thread limits are applied to the parent);
- a ``ProcessPoolExecutor`` started with ``spawn`` (a pool forked after an EGL context hangs), each
  worker limited to ``threads`` threads (OMP/MKL/OpenBLAS/llvmpipe) and exiting when the parent dies;
- Ray: ``"local"`` starts a Ray instance here with ``workers * threads`` CPUs; ``"auto"`` or
  ``"host:port"`` joins a cluster.
"""

from __future__ import annotations

import collections
import concurrent.futures
import importlib
import logging
import multiprocessing
import os
import pickle
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any

from imaginenav.core.files import to_jsonable
from imaginenav.core.threads import THREAD_ENV_VARS
from imaginenav.eval.jobs import EpisodeJob, EvalRunError
from imaginenav.eval.results import RESERVED_KEYS, STATUS_OK, error_row, row_head

logger = logging.getLogger(__name__)

__all__ = [
    "EpisodeFn",
    "FnRef",
    "THREAD_ENV_VARS",
    "EpisodeFnError",
    "resolve_fn",
    "execute_job",
    "check_picklable",
    "run_in_process",
    "run_pool",
    "run_ray",
]

EpisodeFn = Callable[[EpisodeJob], dict]
FnRef = str | EpisodeFn
Record = Callable[[dict], None]
"""Takes each finished row (the runner writes it to the results file)."""


class EpisodeFnError(EvalRunError):
    """The episode function cannot be resolved or used."""


def resolve_fn(ref: FnRef) -> EpisodeFn:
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
        _FN_CACHE[ref] = resolve_fn(ref)
    return _FN_CACHE[ref]


def _limit_torch_threads(threads: int | None) -> None:
    # torch reads OMP_NUM_THREADS when first imported; this catches a torch imported before that.
    torch = sys.modules.get("torch")
    if threads and torch is not None and hasattr(torch, "set_num_threads"):
        if torch.get_num_threads() != threads:
            torch.set_num_threads(threads)


def execute_job(fn_ref: FnRef, job: EpisodeJob, threads: int | None) -> dict:
    """Run one episode; any exception becomes an error row (never raised to the caller)."""
    t0 = time.perf_counter()
    try:
        fn = _resolve_cached(fn_ref)
        _limit_torch_threads(threads)
        result = fn(job)
        if not isinstance(result, Mapping):
            raise EpisodeFnError(f"episode function returned {type(result).__name__}, expected a dict")
        result = to_jsonable(result)
    except (Exception, SystemExit) as exc:  # SystemExit: a library's exit() must not end the run
        return error_row(job, f"{type(exc).__name__}: {exc}", traceback.format_exc(), round(time.perf_counter() - t0, 4))
    row = row_head(job, STATUS_OK)
    for key, value in result.items():
        if key in RESERVED_KEYS:
            if key not in row or value != row[key]:
                return error_row(
                    job,
                    f"episode function returned the runner's key {key!r}={value!r} "
                    f"(the runner's value: {row.get(key)!r}): rename it",
                )
            continue
        row[key] = value
    row["wall_time_s"] = round(time.perf_counter() - t0, 4)
    return row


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
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True, name="imaginenav-parent-watch").start()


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


def run_in_process(todo: Sequence[EpisodeJob], fn_ref: FnRef, record: Record) -> None:
    for job in todo:
        record(execute_job(fn_ref, job, None))


def run_pool(todo: Sequence[EpisodeJob], fn_ref: FnRef, workers: int, threads: int, record: Record) -> None:
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("spawn")
    pending = collections.deque(todo)
    max_in_flight = 2 * workers  # bounded, so that a dying pool takes few episodes with it
    with _child_thread_env(threads):
        while pending:
            pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(threads, os.getpid())
            )
            in_flight: dict[concurrent.futures.Future, EpisodeJob] = {}
            broken = False
            try:
                while in_flight or (pending and not broken):
                    while pending and not broken and len(in_flight) < max_in_flight:
                        job = pending.popleft()
                        in_flight[pool.submit(execute_job, fn_ref, job, threads)] = job
                    done, _ = concurrent.futures.wait(in_flight, return_when=concurrent.futures.FIRST_COMPLETED)
                    for fut in done:
                        job = in_flight.pop(fut)
                        try:
                            row = fut.result()
                        except BrokenProcessPool:
                            broken = True
                            row = error_row(
                                job,
                                "BrokenProcessPool: a worker process died while this "
                                "episode was running or queued; retried on the next run",
                            )
                        except Exception as exc:  # e.g. the job could not be pickled
                            row = error_row(job, f"{type(exc).__name__}: {exc}", traceback.format_exc())
                        record(row)
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            pool.shutdown(wait=True)
            if broken:
                logger.error("a worker process died; starting a new pool for the %d episodes left", len(pending))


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
            if resolve_fn(f"{module}:{qualname}") is fn:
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
    return execute_job(fn_ref, job, threads)


def run_ray(todo: Sequence[EpisodeJob], fn_ref: FnRef, workers: int, threads: int, ray_address: str, record: Record) -> None:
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
                        row = error_row(job, f"{type(exc).__name__}: {exc}")
                    record(row)
        except BaseException:
            for obj_ref in in_flight:
                ray.cancel(obj_ref, force=True)
            raise
    finally:
        if started_here:
            ray.shutdown()


def check_picklable(fn: FnRef) -> None:
    try:
        pickle.dumps(fn)
    except Exception as exc:
        raise EpisodeFnError(
            f"episode function {fn!r} cannot be sent to worker processes ({exc}): use a "
            f"top-level function or a 'module:function' string"
        ) from exc
