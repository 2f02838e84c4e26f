"""Deterministic stand-in episode functions for the runner tests (importable by spawned workers).

Run as a script it runs a slow job set, so that a test can SIGKILL it part-way::

    DUMMY_EPISODE_DELAY_S=0.2 python tests/eval/dummy_episode.py RESULTS.jsonl N_EPISODES WORKERS
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

CATEGORIES = ("chair", "bed", "plant", "toilet", "tv_monitor", "sofa")


def deterministic_episode(job) -> dict:
    """Metrics drawn from job.seed only; first sleeps $DUMMY_EPISODE_DELAY_S (kept out of the config,
    so that slow and fast runs of the same jobs have the same config fingerprint)."""
    time.sleep(float(os.environ.get("DUMMY_EPISODE_DELAY_S", "0")))
    rng = np.random.default_rng(job.seed)
    success = bool(rng.random() < float(job.config.get("p_success", 0.5)))
    steps = int(rng.integers(20, 500))
    spl = float(rng.uniform(0.2, 1.0)) if success else 0.0
    dtg = 0.05 if success else float(rng.uniform(0.5, 8.0))
    return {
        "success": success,
        "spl": spl,
        "soft_spl": max(spl, float(rng.uniform(0.0, 0.6))),
        "distance_to_goal": dtg,
        "num_steps": np.int64(steps),  # a numpy scalar: the runner must store it as plain JSON
        "object_category": CATEGORIES[int(job.episode_id.rsplit("-", 1)[-1]) % len(CATEGORIES)],
    }


def flaky_episode(job) -> dict:
    """Raises while the file named by job.config["fail_marker"] exists and the id is listed."""
    marker = job.config.get("fail_marker")
    if marker and os.path.exists(marker) and job.episode_id in job.config.get("fail_ids", []):
        raise RuntimeError(f"simulated failure in {job.episode_id}")
    return deterministic_episode(job)


def not_a_dict_episode(job):
    return [1, 2, 3]


def make_jobs(n: int, *, run_seed: int = 7, methods=("random", "imaginenav")):
    from imaginenav.eval.jobs import build_jobs

    cfgs = {m: {"p_success": 0.3 + 0.4 * i} for i, m in enumerate(methods)}
    return build_jobs(cfgs, [f"ep-{i}" for i in range(n)], split="val", run_seed=run_seed)


def main(argv: list[str]) -> None:
    import logging

    from imaginenav.eval.runner import run_jobs

    logging.basicConfig(level=logging.INFO)
    results_path, n, workers = Path(argv[0]), int(argv[1]), int(argv[2])
    jobs = make_jobs(n)
    run_jobs(jobs, "dummy_episode:deterministic_episode", results_path, workers=workers, progress=False)


if __name__ == "__main__":
    main(sys.argv[1:])


def reserved_key_episode(job) -> dict:
    return {"success": True, "status": "timeout"}


def thread_env_episode(job) -> dict:
    """Reports the thread limits the worker runs under."""
    names = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "LP_NUM_THREADS")
    return {"env": {n: os.environ.get(n) for n in names}, "pid": os.getpid()}
