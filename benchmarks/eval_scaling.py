"""Episodes per hour with 1 and 2 worker processes (each one thread), through ``run_jobs``.

Usage::

    .venv/bin/python benchmarks/eval_scaling.py                       # CPU-bound stand-in episodes
    .venv/bin/python benchmarks/eval_scaling.py --episodes 8 --work 40
    .venv/bin/python benchmarks/eval_scaling.py --fn real --episodes 4   # once the agent exists

Both measurements run in spawn worker processes (``in_process=False`` also for one worker), so
they pay the same start-up and thread limits. The last line of output is one JSON object:
``{"episodes_per_hour_1": ..., "episodes_per_hour_2": ..., "speedup": ...}``.
"""

from __future__ import annotations

import argparse
import json
import logging
import tempfile
import time
from pathlib import Path

import numpy as np

from imaginenav.eval.runner import EpisodeJob, build_jobs, run_jobs

logger = logging.getLogger("eval_scaling")

# TODO(lead): the real episode function, once it exists. It takes an EpisodeJob (method, episode_id,
# split, seed, config) and returns the episode's metrics dict; fill in make_jobs(..., real=True) below.
REAL_EPISODE_FN = "imaginenav.eval.episode:run_episode"


def cpu_bound_episode(job: EpisodeJob) -> dict:
    """Stand-in episode: ``config["work"]`` blocks of single-threaded numpy work, seeded by the job."""
    rng = np.random.default_rng(job.seed)
    a = rng.standard_normal((128, 128))
    for _ in range(int(job.config.get("work", 20))):
        for _ in range(50):
            a = np.tanh(a @ a.T / 128.0)
    success = bool(rng.random() < 0.5)
    return {"success": success, "spl": float(rng.uniform(0.3, 1.0)) if success else 0.0,
            "num_steps": int(rng.integers(20, 500)), "checksum": float(a.sum())}


def make_jobs(n: int, *, real: bool, work: int, run_seed: int) -> list[EpisodeJob]:
    """``n`` jobs for the stand-in, or (TODO(lead)) ``n`` episodes of a real split for the agent."""
    if real:
        # TODO(lead): the method config and episode ids of a small split, e.g.
        # build_jobs({"imaginenav": resolved_config}, first_n_episode_ids(split, n), split=..., run_seed=...)
        raise NotImplementedError("--fn real: fill in benchmarks/eval_scaling.py:make_jobs for the agent")
    return build_jobs({"cpu_bound": {"work": work}}, [f"bench-{i}" for i in range(n)], split="bench",
                      run_seed=run_seed)


def episodes_per_hour(jobs: list[EpisodeJob], run_episode_fn, workers: int, threads_per_worker: int) -> float:
    """Run the jobs into a fresh results file; episodes per hour of wall time, pool start included."""
    with tempfile.TemporaryDirectory(prefix="eval_scaling_") as tmp:
        t0 = time.perf_counter()
        rows = run_jobs(jobs, run_episode_fn, Path(tmp) / "results.jsonl", workers=workers,
                        threads_per_worker=threads_per_worker, in_process=False, progress=False)
        elapsed = time.perf_counter() - t0
    errors = [r for r in rows if r.get("status") == "error"]
    if errors:
        raise SystemExit(f"{len(errors)} benchmark episodes failed, first: {errors[0].get('error')}")
    logger.info("workers=%d: %d episodes in %.2f s", workers, len(rows), elapsed)
    return len(rows) * 3600.0 / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=8, help="episodes per measurement")
    parser.add_argument("--fn", choices=("dummy", "real"), default="dummy",
                        help=f"episode function: the CPU-bound stand-in, or {REAL_EPISODE_FN}")
    parser.add_argument("--work", type=int, default=20, help="stand-in work blocks per episode")
    parser.add_argument("--threads-per-worker", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")

    run_episode_fn = REAL_EPISODE_FN if args.fn == "real" else cpu_bound_episode
    jobs = make_jobs(args.episodes, real=args.fn == "real", work=args.work, run_seed=args.seed)
    eph_1 = episodes_per_hour(jobs, run_episode_fn, 1, args.threads_per_worker)
    eph_2 = episodes_per_hour(jobs, run_episode_fn, 2, args.threads_per_worker)
    print(json.dumps({"episodes_per_hour_1": round(eph_1, 1), "episodes_per_hour_2": round(eph_2, 1),
                      "speedup": round(eph_2 / eph_1, 3), "episodes": len(jobs), "fn": args.fn}))


if __name__ == "__main__":
    main()
