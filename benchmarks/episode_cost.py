"""What one evaluation episode costs, on the pinned baseline and on this tree, on the same episodes.

Usage::

    .venv/bin/python benchmarks/episode_cost.py                     # 12 episodes in 6 val houses, 128 x 128
    .venv/bin/python benchmarks/episode_cost.py --houses 6 --episodes-per-house 3 --baseline-tree /tmp/base

The baseline is the code before the cheaper-episodes work, pinned at commit ``BASELINE_COMMIT``:
a checkout of it (``--baseline-tree``; made with ``git worktree add`` when missing) runs in its own
child processes (``PYTHONPATH=<tree>/src``), so nothing changed in this tree can move it. The
dataset is made by the *baseline's* ``world make`` (val split, ``--houses`` houses, ``--episodes-per-house``
each), so both sides read the same files. Each (side, method) runs in one child process with one
thread (as an eval worker: ``THREAD_ENV_VARS`` = 1), every episode with the eval's own episode
function (``imaginenav.eval.episode:run_episode``) and the seed the baseline's eval would give it;
the first episode is run once more, untimed, before timing starts (start-up, first house load).
Sides alternate per method, and the order flips from one method to the next.

Methods (baseline name -> this tree's name): ``imaginenav`` -> ``imaginenav``, ``uniform-warp`` ->
``uniform-warp``, ``fbe`` (every camera every step) -> ``fbe-forward`` (the sensing contract every
method now has: the forward camera each step, the rig when choosing a goal).

Perception (``--perception``): the baseline's detector and planner read the env's ground-truth labels,
so by default this tree's side runs its ``-oracle-perception`` methods too (the same perception on
both sides: the figure is what sensing, control and the planning cycle cost). ``--perception learned``
runs this tree's default instead (the segmentation model on every observed and imagined view), which
adds the network's cost to the new side.

Per step, the CPU time of ``env.step`` plus the agent's ``act`` (this tree renders cameras lazily,
inside ``act``, when the agent reads them) is recorded, and a step is a *planning-cycle step* when
the agent's history grew during its ``act`` (the panorama, proposals, imagination and the choice);
every other step is a *driving step*. ``cpu_s_per_episode`` is the process CPU time of the whole
episode (reset, agent building, every step).

Printed: one line per method and side, then the pooled figures; the last line is one JSON object:
``ms_per_driving_step``, ``ms_per_planning_cycle`` and ``cpu_s_per_episode`` (each ``{"baseline",
"new"}``, pooled), ``speedup`` (pooled whole-episode CPU, baseline / new; target >= 5) and
``speedup_by_method`` (target >= 3 each), ``speedup_per_step`` (CPU per step, baseline / new: the
speed-up before longer episodes take some back), ``protocol_hours_2_workers`` (7 methods x 200 episodes at
this tree's pooled cost per episode, on 2 workers), and per method the SR and SPL of both sides with
the paired difference (new - baseline) and its 95% bootstrap interval.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

logger = logging.getLogger("episode_cost")

BASELINE_COMMIT = "62f3fac"
"""The code before the cheaper-episodes issue (its benchmarks' reference)."""
METHODS = (("imaginenav", "imaginenav"), ("uniform-warp", "uniform-warp"), ("fbe", "fbe-forward"))
"""(baseline method, this tree's method) pairs."""
TARGET_SPEEDUP = 5.0
TARGET_SPEEDUP_PER_METHOD = 3.0
PROTOCOL_METHODS, PROTOCOL_EPISODES = 7, 200
REPO = Path(__file__).resolve().parents[1]
THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "LP_NUM_THREADS", "NUMEXPR_NUM_THREADS")


# ---------------------------------------------------------------------------------------- child side
def _job(method_name: str, seed_name: str, episode_id: str, dataset: str, resolution: int) -> Any:
    """The eval job of this tree's API (new: typed JobConfig; baseline: a plain dict config)."""
    try:
        from imaginenav.eval.jobs import EpisodeJob, derive_episode_seed
        from imaginenav.eval.methods import JobConfig, resolve_methods

        method = resolve_methods([method_name])[method_name]
        config = JobConfig(method=method, dataset_root=dataset, resolution=(resolution, resolution)).to_dict()
    except ImportError:  # the baseline tree
        from imaginenav.eval.methods import resolve_methods  # type: ignore[no-redef]
        from imaginenav.eval.runner import EpisodeJob, derive_episode_seed  # type: ignore[no-redef]

        method = resolve_methods([method_name])[method_name]
        config = {
            "dataset_root": dataset,
            "env": "builtin",
            "env_options": {},
            "resolution": [resolution, resolution],
            "panorama": "rig",
            "max_steps": None,
            "method": method,
        }
    return EpisodeJob(
        method=method_name, episode_id=episode_id, split="val", seed=derive_episode_seed(0, seed_name, episode_id), config=config
    )


def _instrument(steps: list[tuple[float, bool]]) -> None:
    """Time every env step and agent act (CPU), and mark the acts in which a planning cycle began."""
    from imaginenav.agents.fbe import FrontierExplorationAgent
    from imaginenav.agents.imaginenav import ImagineNavAgent
    from imaginenav.envs.builtin import BuiltinNavEnv

    pending = {"env": 0.0}
    env_step = BuiltinNavEnv.step

    def timed_step(self: Any, action: Any) -> Any:
        t0 = time.process_time()
        out = env_step(self, action)
        pending["env"] = time.process_time() - t0
        return out

    BuiltinNavEnv.step = timed_step  # type: ignore[method-assign]
    for cls in (ImagineNavAgent, FrontierExplorationAgent):
        act = cls.act

        def timed_act(self: Any, obs: Any, _act: Any = act) -> int:
            cycles = len(getattr(self, "history", []))
            t0 = time.process_time()
            action = _act(self, obs)
            spent = time.process_time() - t0 + pending["env"]
            pending["env"] = 0.0
            steps.append((spent, len(getattr(self, "history", [])) > cycles))
            return action

        cls.act = timed_act  # type: ignore[method-assign]


def child_main(args: argparse.Namespace) -> None:
    from imaginenav.eval.episode import run_episode

    steps: list[tuple[float, bool]] = []
    _instrument(steps)
    ids = args.episode_ids.split(",")
    run_episode(_job(args.method, args.seed_name, ids[0], args.dataset, args.resolution))  # warm-up, untimed
    rows = []
    for episode_id in ids:
        steps.clear()
        t0 = time.process_time()
        row = run_episode(_job(args.method, args.seed_name, episode_id, args.dataset, args.resolution))
        cpu = time.process_time() - t0
        rows.append(
            {
                "episode_id": episode_id,
                "cpu_s": cpu,
                "steps": int(row["num_steps"]),
                "success": float(row["success"]),
                "spl": float(row["spl"]),
                "cycle_step_s": [s for s, cycle in steps if cycle],
                "driving_step_s": [s for s, cycle in steps if not cycle],
            }
        )
    print(json.dumps(rows))


# --------------------------------------------------------------------------------------- parent side
def _baseline_tree(path: Path) -> Path:
    if (path / "src" / "imaginenav").is_dir():
        return path
    logger.info("checking out %s into %s", BASELINE_COMMIT, path)
    subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(path), BASELINE_COMMIT], check=True)
    return path


def _child_env(tree: Path) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"))
    env.update({name: "1" for name in THREAD_VARS})
    return env


def _with_perception(method: str, perception: str) -> str:
    """This tree's method name under the chosen perception (the plain name is the learned default)."""
    return f"{method}-oracle-perception" if perception == "oracle" else method


def _make_dataset(tree: Path, out: Path, houses: int, per_house: int, seed: int) -> list[str]:
    code = "import sys; from imaginenav.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = ["world", "make", "--split", "val", "--houses", str(houses), "--episodes-per-house", str(per_house)]
    subprocess.run([sys.executable, "-c", code, *argv, "--seed", str(seed), "--out", str(out)], env=_child_env(tree), check=True)
    import gzip

    with gzip.open(out / "val" / "val.json.gz", "rt") as f:
        content = json.load(f)
    if not content.get("episodes"):  # habitat's layout: episodes in the per-scene content files
        content = {"episodes": []}
        for path in sorted((out / "val" / "content").glob("*.json.gz")):
            with gzip.open(path, "rt") as f:
                content["episodes"] += json.load(f)["episodes"]
    return [str(e["episode_id"]) for e in content["episodes"]]


def _run_side(tree: Path, method: str, seed_name: str, ids: list[str], dataset: Path, resolution: int) -> list[dict]:
    argv = [sys.executable, __file__, "--child", "--method", method, "--seed-name", seed_name]
    argv += ["--episode-ids", ",".join(ids), "--dataset", str(dataset), "--resolution", str(resolution)]
    done = subprocess.run(argv, env=_child_env(tree), check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _pooled(rows: list[dict]) -> dict[str, Any]:
    driving = [s for r in rows for s in r["driving_step_s"]]
    cycles = [s for r in rows for s in r["cycle_step_s"]]
    return {
        "ms_per_driving_step": 1000 * float(np.mean(driving)) if driving else None,
        "ms_per_planning_cycle": 1000 * float(np.mean(cycles)) if cycles else None,
        "cpu_s_per_episode": float(np.mean([r["cpu_s"] for r in rows])),
        "steps_per_episode": float(np.mean([r["steps"] for r in rows])),
        "cpu_ms_per_step": 1000 * float(np.sum([r["cpu_s"] for r in rows]) / max(1, np.sum([r["steps"] for r in rows]))),
        "sr": float(np.mean([r["success"] for r in rows])),
        "spl": float(np.mean([r["spl"] for r in rows])),
    }


def _paired(base: list[dict], new: list[dict], key: str, seed: int = 0) -> dict[str, float]:
    """Mean of new - baseline over the same episodes, with a 95% bootstrap interval."""
    diff = np.array([n[key] - b[key] for b, n in zip(base, new)])
    rng = np.random.default_rng(seed)
    means = rng.choice(diff, size=(2000, len(diff))).mean(axis=1)
    return {"mean": float(diff.mean()), "ci95": [float(np.quantile(means, 0.025)), float(np.quantile(means, 0.975))]}


def _ms(value: float | None) -> str:
    return "    —   " if value is None else f"{value:7.1f} ms"


def _line(name: str, side: str, p: dict[str, Any]) -> str:
    return (
        f"{name:<22} {side:<8} driving step {_ms(p['ms_per_driving_step'])}  planning cycle {_ms(p['ms_per_planning_cycle'])}  "
        f"episode {p['cpu_s_per_episode']:6.2f} CPU s ({p['steps_per_episode']:.0f} steps)  SR {p['sr']:.2f}  SPL {p['spl']:.3f}"
    )


def parent_main(args: argparse.Namespace) -> None:
    load_before = os.getloadavg()
    base_tree = _baseline_tree(Path(args.baseline_tree))
    with tempfile.TemporaryDirectory(prefix="episode_cost_") as tmp:
        dataset = Path(tmp) / "world"
        ids = _make_dataset(base_tree, dataset, args.houses, args.episodes_per_house, args.seed)
        if args.episodes:
            ids = ids[: args.episodes]
        logger.info("%d episodes in %d houses (made by %s's world make)", len(ids), args.houses, BASELINE_COMMIT)
        sides: dict[str, dict[str, list[dict]]] = {"baseline": {}, "new": {}}
        methods = [m for m in METHODS if not args.methods or m[0] in args.methods.split(",")]
        for i, (base_name, new_name) in enumerate(methods):
            order = [("baseline", base_tree, base_name), ("new", REPO, _with_perception(new_name, args.perception))]
            for side, tree, name in order if i % 2 == 0 else order[::-1]:
                t0 = time.perf_counter()
                sides[side][base_name] = _run_side(tree, name, base_name, ids, dataset, args.resolution)
                logger.info("%s %s: %.0f s", side, name, time.perf_counter() - t0)
    load_after = os.getloadavg()
    out: dict[str, Any] = {
        "episodes": len(ids),
        "houses": args.houses,
        "resolution": args.resolution,
        "perception": args.perception,
        "methods": {},
    }
    for base_name, new_name in methods:
        b, n = _pooled(sides["baseline"][base_name]), _pooled(sides["new"][base_name])
        print(_line(f"{base_name} -> {new_name}", "baseline", b))
        print(_line(f"{base_name} -> {new_name}", "new", n))
        out["methods"][new_name] = {
            "baseline": b,
            "new": n,
            "speedup": b["cpu_s_per_episode"] / n["cpu_s_per_episode"],
            "sr_difference": _paired(sides["baseline"][base_name], sides["new"][base_name], "success"),
            "spl_difference": _paired(sides["baseline"][base_name], sides["new"][base_name], "spl"),
        }
    pooled = {side: _pooled([r for rows in sides[side].values() for r in rows]) for side in sides}
    print(_line("pooled", "baseline", pooled["baseline"]))
    print(_line("pooled", "new", pooled["new"]))
    speedup = pooled["baseline"]["cpu_s_per_episode"] / pooled["new"]["cpu_s_per_episode"]
    by_method = {m: v["speedup"] for m, v in out["methods"].items()}
    hours = PROTOCOL_METHODS * PROTOCOL_EPISODES * pooled["new"]["cpu_s_per_episode"] / 2 / 3600
    print(
        f"speedup {speedup:.2f} (target >= {TARGET_SPEEDUP}); by method {json.dumps({k: round(v, 2) for k, v in by_method.items()})}"
    )
    print(f"7 methods x 200 episodes on 2 workers: {hours:.2f} h; load average {load_before[0]:.2f} -> {load_after[0]:.2f}")
    out.update(
        {
            key: {"baseline": pooled["baseline"][key], "new": pooled["new"][key]}
            for key in ("ms_per_driving_step", "ms_per_planning_cycle", "cpu_s_per_episode")
        }
    )
    out.update(
        {
            "speedup": speedup,
            "speedup_by_method": by_method,
            # Whole-episode CPU per step: how much of the speed-up longer (forward-sensing) episodes took back.
            "speedup_per_step": pooled["baseline"]["cpu_ms_per_step"] / pooled["new"]["cpu_ms_per_step"],
            "steps_per_episode": {side: pooled[side]["steps_per_episode"] for side in pooled},
            "targets": {"speedup": TARGET_SPEEDUP, "speedup_by_method": TARGET_SPEEDUP_PER_METHOD},
            "protocol_hours_2_workers": hours,
            "baseline_commit": BASELINE_COMMIT,
            "load_average": [load_before[0], load_after[0]],
            "cpu_count": os.cpu_count(),
        }
    )
    print(json.dumps(out))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--houses", type=int, default=6)
    parser.add_argument("--episodes-per-house", type=int, default=2)
    parser.add_argument("--episodes", type=int, default=0, help="only the first N episodes (0: all)")
    parser.add_argument("--seed", type=int, default=0, help="the dataset's seed")
    parser.add_argument("--resolution", type=int, default=128)
    parser.add_argument("--methods", default="", help="only these baseline method names, comma-separated (default: all three)")
    parser.add_argument(
        "--perception",
        choices=("oracle", "learned"),
        default="oracle",
        help="this tree's perception: oracle (ground-truth labels, as the baseline reads) or learned (its default)",
    )
    parser.add_argument("--baseline-tree", default=str(REPO.parent / "wt-baseline"), help=f"a checkout of {BASELINE_COMMIT}")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--method", help=argparse.SUPPRESS)
    parser.add_argument("--seed-name", help=argparse.SUPPRESS)
    parser.add_argument("--episode-ids", help=argparse.SUPPRESS)
    parser.add_argument("--dataset", help=argparse.SUPPRESS)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    if args.child:
        child_main(args)
    else:
        parent_main(args)


if __name__ == "__main__":
    main()
