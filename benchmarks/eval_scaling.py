"""Episodes per hour with 1 and 2 worker processes (each one thread), through ``run_jobs``.

Usage::

    .venv/bin/python benchmarks/eval_scaling.py                       # CPU-bound stand-in episodes
    .venv/bin/python benchmarks/eval_scaling.py --episodes 8 --work 40
    .venv/bin/python benchmarks/eval_scaling.py --fn real             # the agent on the built-in world
    .venv/bin/python benchmarks/eval_scaling.py --fn real --method imaginenav --max-steps 0 --dataset data/builtin

Both measurements run in spawn worker processes (``in_process=False`` also for one worker), so
they pay the same start-up and thread limits (torch, OpenMP, BLAS and Mesa's llvmpipe: one thread
per worker by default). ``--fn real`` runs the eval's episode function
(``imaginenav.eval.episode:run_episode``) on a small built-in dataset made in a temporary folder
(``--houses`` houses, two episodes each; or ``--dataset``), ``--episodes`` episodes (default 16)
of ``--method`` (default ``uniform-warp``: offline, needs no checkpoint), each episode cut at
``--max-steps`` steps (default 200, so that the episodes are about equally long and the two
workers share the work evenly; 0 keeps the env's 500). Episodes per hour include the pool's start.
Each real row also gets the CPU seconds its worker spent on it; ``cpu_share_N`` (CPU over wall
time per episode, averaged) shows how much of a core each worker got: on a machine shared with
other work, a low share in the 2-worker arm says the speedup was lost to the load, not the code.
The last line of output is one JSON object:
``{"episodes_per_hour_1": ..., "episodes_per_hour_2": ..., "speedup": ..., ...}``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from imaginenav.eval.jobs import EpisodeJob, build_jobs
from imaginenav.eval.runner import run_jobs

logger = logging.getLogger("eval_scaling")

REAL_EPISODE_FN = "imaginenav.eval.episode:run_episode"
"""The eval's episode function: an EpisodeJob (method, episode_id, split, seed, config) -> metrics."""
TARGET_SPEEDUP = 1.8
"""The issue's target for 2 workers over 1."""


def cpu_bound_episode(job: EpisodeJob) -> dict:
    """Stand-in episode: ``config["work"]`` blocks of single-threaded numpy work, seeded by the job."""
    rng = np.random.default_rng(job.seed)
    a = rng.standard_normal((128, 128))
    for _ in range(int(job.config.get("work", 20))):
        for _ in range(50):
            a = np.tanh(a @ a.T / 128.0)
    success = bool(rng.random() < 0.5)
    return {
        "success": success,
        "spl": float(rng.uniform(0.3, 1.0)) if success else 0.0,
        "num_steps": int(rng.integers(20, 500)),
        "checksum": float(a.sum()),
    }


def real_episode(job: EpisodeJob) -> dict:
    """``REAL_EPISODE_FN`` (which honours ``job.config["max_steps"]``), its row with the CPU seconds
    the worker process spent on it (all its threads: compare with the wall time to see how much of
    the machine it got)."""
    from imaginenav.eval import episode

    cpu_start = time.process_time()
    row = episode.run_episode(job)
    row["cpu_time_s"] = round(time.process_time() - cpu_start, 3)
    return row


def make_real_dataset(root: Path, *, split: str, houses: int, seed: int) -> Path:
    """A small built-in dataset (two episodes per house) for the real arm."""
    from imaginenav.world.dataset import make_dataset

    make_dataset(root, split=split, num_houses=houses, episodes_per_house=2, seed=seed, progress=False)
    return root


def make_jobs(
    n: int,
    *,
    real: bool,
    work: int,
    run_seed: int,
    dataset_root: Path | None = None,
    split: str = "val",
    method: str = "uniform-warp",
    max_steps: int = 0,
) -> list[EpisodeJob]:
    """``n`` jobs for the stand-in, or the first ``n`` episodes of ``split`` for ``method``."""
    if real:
        from imaginenav.eval.methods import resolve_methods
        from imaginenav.world.episodes import read_dataset

        if dataset_root is None:
            raise ValueError("--fn real needs a dataset root")
        episode_ids = [str(e.episode_id) for e in read_dataset(str(dataset_root), split).episodes][:n]
        if len(episode_ids) < n:
            raise SystemExit(f"split {split!r} of {dataset_root} has {len(episode_ids)} episodes, {n} asked for")
        config: dict = {"method": resolve_methods([method])[method].to_dict(), "dataset_root": str(dataset_root)}
        if max_steps:
            config["max_steps"] = int(max_steps)
        return build_jobs({method: config}, episode_ids, split=split, run_seed=run_seed)
    return build_jobs({"cpu_bound": {"work": work}}, [f"bench-{i}" for i in range(n)], split="bench", run_seed=run_seed)


def episodes_per_hour(jobs: list[EpisodeJob], run_episode_fn, workers: int, threads_per_worker: int) -> tuple[float, list[dict]]:
    """Run the jobs into a fresh results file; episodes per hour of wall time (pool start included),
    and the result rows."""
    with tempfile.TemporaryDirectory(prefix="eval_scaling_") as tmp:
        t0 = time.perf_counter()
        rows = run_jobs(
            jobs,
            run_episode_fn,
            Path(tmp) / "results.jsonl",
            workers=workers,
            threads_per_worker=threads_per_worker,
            in_process=False,
            progress=False,
        )
        elapsed = time.perf_counter() - t0
    errors = [r for r in rows if r.get("status") == "error"]
    if errors:
        raise SystemExit(f"{len(errors)} benchmark episodes failed, first: {errors[0].get('error')}")
    logger.info("workers=%d: %d episodes in %.2f s", workers, len(rows), elapsed)
    return len(rows) * 3600.0 / elapsed, rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=None, help="episodes per measurement (default: 8 stand-in, 16 real)")
    parser.add_argument(
        "--fn", choices=("dummy", "real"), default="dummy", help=f"episode function: the CPU-bound stand-in, or {REAL_EPISODE_FN}"
    )
    parser.add_argument("--work", type=int, default=20, help="stand-in work blocks per episode")
    parser.add_argument("--threads-per-worker", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--method", default="uniform-warp", help="real arm: a method of imaginenav.eval.methods")
    parser.add_argument("--max-steps", type=int, default=200, help="real arm: step limit per episode (0: the env's)")
    parser.add_argument("--dataset", default=None, help="real arm: an existing built-in dataset root")
    parser.add_argument("--split", default="val", help="real arm: dataset split")
    parser.add_argument("--houses", type=int, default=8, help="real arm: houses of the temporary dataset")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    real = args.fn == "real"
    n = args.episodes if args.episodes is not None else (16 if real else 8)

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="eval_scaling_data_") as tmp:
        dataset_root = None
        if real:
            dataset_root = (
                Path(args.dataset)
                if args.dataset
                else make_real_dataset(Path(tmp) / "houses", split=args.split, houses=args.houses, seed=args.seed)
            )
        jobs = make_jobs(
            n,
            real=real,
            work=args.work,
            run_seed=args.seed,
            dataset_root=dataset_root,
            split=args.split,
            method=args.method,
            max_steps=args.max_steps,
        )
        run_episode_fn = real_episode if real else cpu_bound_episode
        eph_1, rows_1 = episodes_per_hour(jobs, run_episode_fn, 1, args.threads_per_worker)
        eph_2, rows_2 = episodes_per_hour(jobs, run_episode_fn, 2, args.threads_per_worker)
    load_after = os.getloadavg()

    result = {
        "episodes_per_hour_1": round(eph_1, 1),
        "episodes_per_hour_2": round(eph_2, 1),
        "speedup": round(eph_2 / eph_1, 3),
        "target_speedup": TARGET_SPEEDUP,
        "meets_target": eph_2 / eph_1 >= TARGET_SPEEDUP,
        "episodes": len(jobs),
        "fn": args.fn,
        "threads_per_worker": args.threads_per_worker,
        "load_average_before": [round(v, 2) for v in load_before],
        "load_average_after": [round(v, 2) for v in load_after],
        "cpu_count": os.cpu_count(),
    }
    if real:
        steps_1 = [int(r.get("num_steps", 0)) for r in rows_1]
        result.update(
            {
                "method": args.method,
                "max_steps": args.max_steps or None,
                "num_steps_1": steps_1,
                "num_steps_2": [int(r.get("num_steps", 0)) for r in rows_2],
                "success_1": [bool(r.get("success")) for r in rows_1],
                "episode_wall_s_1": [r.get("wall_time_s") for r in rows_1],
                "episode_wall_s_2": [r.get("wall_time_s") for r in rows_2],
                "episode_cpu_s_1": [r.get("cpu_time_s") for r in rows_1],
                "episode_cpu_s_2": [r.get("cpu_time_s") for r in rows_2],
            }
        )
        cpu_1 = sum(r["cpu_time_s"] for r in rows_1)
        cpu_2 = sum(r["cpu_time_s"] for r in rows_2)
        # CPU per episode should not change with the worker count; if it holds while the wall time
        # grows, the workers were waiting for a core (the machine's load), not for each other.
        result["cpu_s_per_episode_1"] = round(cpu_1 / len(rows_1), 3)
        result["cpu_s_per_episode_2"] = round(cpu_2 / len(rows_2), 3)
        result["cpu_share_2"] = round(sum(r["cpu_time_s"] / r["wall_time_s"] for r in rows_2) / len(rows_2), 3)
        result["cpu_share_1"] = round(sum(r["cpu_time_s"] / r["wall_time_s"] for r in rows_1) / len(rows_1), 3)
        print(
            f"{args.method} on {len(jobs)} built-in episodes (cut at {args.max_steps or 'the env limit of'} steps), "
            f"{args.threads_per_worker} thread(s) per worker; steps per episode {steps_1}"
        )
    print(
        f"1 worker: {eph_1:.1f} episodes/h; 2 workers: {eph_2:.1f} episodes/h; speedup {eph_2 / eph_1:.2f} "
        f"(target {TARGET_SPEEDUP}); load average {result['load_average_before']} -> {result['load_average_after']}"
    )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
