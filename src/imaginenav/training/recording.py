"""Recording human-like demonstrations over a split of the built-in world, as Habitat-Web episodes.

:func:`record_demonstrations` runs :class:`~imaginenav.training.demonstrator.HumanLikeDemonstrator`
on a split of ``imaginenav world make``, one house per job (worker processes optional), keeps each
finished house in a progress file so an interrupted run resumes, and writes the episodes with their
``reference_replay`` (:func:`imaginenav.training.demos.write_demonstrations`), plus a summary
(success rate, SPL, fraction of turn actions, and the same for habitat's shortest-path follower on
the same episodes as the reference a demonstration should fall below).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from imaginenav.core.body import CAMERA_HEIGHT
from imaginenav.core.files import atomic_write_bytes, atomic_write_text, gzip_bytes, read_json_gz
from imaginenav.core.loop import drive_episode
from imaginenav.core.types import Action
from imaginenav.training.demonstrator import DemonstratorConfig, DemonstratorError, HumanLikeDemonstrator, episode_rng
from imaginenav.training.demos import demo_episode, write_demonstrations
from imaginenav.world.episodes import read_dataset, scene_basename

__all__ = [
    "DemoRun",
    "run_demonstration",
    "record_demonstrations",
    "summarize_runs",
    "turn_fraction",
    "SUMMARY_NAME",
]

log = logging.getLogger(__name__)

SUMMARY_NAME = "demonstrations_summary.json"
PROGRESS_DIR = "_progress"
_TURNS = (int(Action.TURN_LEFT), int(Action.TURN_RIGHT))


def turn_fraction(actions: Sequence[int]) -> float:
    """Share of TURN_LEFT / TURN_RIGHT among the actions taken."""
    actions = list(actions)
    if not actions:
        return 0.0
    return sum(1 for a in actions if int(a) in _TURNS) / len(actions)


@dataclass
class DemoRun:
    """One recorded demonstration: world poses per frame (frame 0: the start) and its metrics."""

    episode_id: str
    scene_id: str
    object_category: str
    positions: list[list[float]]
    yaws: list[float]
    actions: list[int]
    """``actions[i]`` led to frame ``i``; ``actions[0]`` is the placeholder STOP."""
    metrics: dict[str, Any]
    events: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @staticmethod
    def from_json(raw: Mapping[str, Any]) -> DemoRun:
        return DemoRun(
            **{k: raw[k] for k in ("episode_id", "scene_id", "object_category", "positions", "yaws", "actions", "metrics")},
            events=list(raw.get("events", [])),
        )


def run_demonstration(env: Any, demonstrator: HumanLikeDemonstrator, episode_id: str, rng: np.random.Generator) -> DemoRun:
    """Run one episode of ``env`` (a ``BuiltinNavEnv``) with the demonstrator, recording every pose."""
    obs = env.reset(episode_id=episode_id)
    demonstrator.reset(rng)
    state = env.agent_state
    positions = [[float(v) for v in state.position]]
    yaws = [float(state.yaw)]
    actions = [int(Action.STOP)]

    def record(action: int, _obs: Mapping[str, Any]) -> None:
        state = env.agent_state
        positions.append([float(v) for v in state.position])
        yaws.append(float(state.yaw))
        actions.append(int(action))

    final = drive_episode(env, demonstrator, obs, reset_agent=False, on_step=record)
    metrics = {k: v for k, v in final.items() if isinstance(v, (int, float, str, bool))}
    taken = actions[1:]
    metrics["turn_fraction"] = turn_fraction(taken)
    metrics["saw_target"] = any(e["event"] == "target_seen" for e in demonstrator.events)
    episode = env.current_episode
    return DemoRun(
        episode_id=str(episode.episode_id),
        scene_id=episode.scene_id,
        object_category=episode.object_category,
        positions=positions,
        yaws=yaws,
        actions=actions,
        metrics=metrics,
        events=list(demonstrator.events),
    )


def _run_reference(env: Any, episode_id: str) -> dict[str, float]:
    """habitat's shortest-path follower on the same episode: the SPL ceiling and its turn fraction."""
    from imaginenav.world.navgrid import ShortestPathFollower

    sim = env.sim_config
    obs = env.reset(episode_id=episode_id)
    follower = ShortestPathFollower(
        env.scene.grid,
        goal_radius=sim.success_distance,
        forward_step=sim.forward_step,
        turn_angle=math.radians(sim.turn_angle_deg),
    )
    field = env.scene.goal_distance_field(env.dataset, env.current_episode.object_category)
    actions: list[int] = []
    metrics = drive_episode(
        env, _FollowerAgent(env, follower, field), obs, reset_agent=False, on_step=lambda action, _obs: actions.append(action)
    )
    return {
        "success": float(metrics["success"]),
        "spl": float(metrics["spl"]),
        "turn_fraction": turn_fraction(actions),
        "num_steps": len(actions),
    }


class _FollowerAgent:
    """The shortest-path follower as an agent (STOP where it has no next action)."""

    def __init__(self, env: Any, follower: Any, field: np.ndarray) -> None:
        self.env, self.follower, self.field = env, follower, field

    def reset(self) -> None:
        pass

    def act(self, observations: Mapping[str, Any]) -> int:
        state = self.env.agent_state
        action = self.follower.get_next_action(state.position, state.yaw, self.field)
        return int(Action.STOP if action is None else action)


def _make_env(
    dataset_root: str | os.PathLike,
    split: str,
    episode_ids: Sequence[str],
    sensor_size: int,
    *,
    scene_id: str | None = None,
    semantic: bool = True,
):
    """A one-camera built-in env over ``episode_ids``; with ``scene_id`` it reads only that house's file."""
    from imaginenav.envs.builtin import BuiltinEnvConfig, BuiltinNavEnv
    from imaginenav.world.config import SensorConfig, SimConfig

    dataset = None
    if scene_id is not None:
        content = Path(dataset_root) / split / "content" / f"{scene_basename(scene_id)}.json.gz"
        # A house's content file holds its episodes, goals and category tables: no need to read the split.
        if content.is_file():
            dataset = read_dataset(content)
    sensor = SensorConfig(width=int(sensor_size), height=int(sensor_size))
    config = BuiltinEnvConfig(
        dataset_root=str(dataset_root),
        split=split,
        sim=SimConfig(sensor=sensor),
        episode_ids=list(episode_ids),
        semantic=semantic,
    )
    return BuiltinNavEnv(config, dataset=dataset)


def _record_scene(job: Mapping[str, Any]) -> dict[str, Any]:
    """Worker: the demonstrations (and references) of one house's episodes."""
    t0 = time.perf_counter()
    config = DemonstratorConfig(**job["config"])
    env = _make_env(job["dataset_root"], job["split"], job["episode_ids"], job["sensor_size"], scene_id=job["scene_id"])
    try:
        demonstrator = HumanLikeDemonstrator(env, config)
        runs, references = [], []
        for episode_id in job["episode_ids"]:
            scene_id = next(e.scene_id for e in env.episodes if str(e.episode_id) == str(episode_id))
            run = run_demonstration(env, demonstrator, episode_id, episode_rng(job["seed"], scene_id, episode_id))
            runs.append(run.to_json())
            if job["reference"]:
                references.append(_run_reference(env, episode_id))
    finally:
        env.close()
    return {
        "scene_id": job["scene_id"],
        "config_hash": job["config_hash"],
        "runs": runs,
        "references": references,
        "seconds": time.perf_counter() - t0,
        "steps": int(sum(len(r["actions"]) - 1 for r in runs)),
    }


def summarize_runs(runs: Sequence[DemoRun], references: Sequence[Mapping[str, float]] = ()) -> dict[str, Any]:
    """Success rate, SPL, turn fraction (pooled over all actions) and path length of the runs."""
    if not runs:
        return {"episodes": 0}
    actions = [a for r in runs for a in r.actions[1:]]
    out: dict[str, Any] = {
        "episodes": len(runs),
        "success_rate": float(np.mean([r.metrics["success"] for r in runs])),
        "spl": float(np.mean([r.metrics["spl"] for r in runs])),
        "soft_spl": float(np.mean([r.metrics.get("soft_spl", 0.0) for r in runs])),
        "turn_fraction": turn_fraction(actions),
        "mean_steps": float(np.mean([len(r.actions) - 1 for r in runs])),
        "mean_path_length": float(np.mean([r.metrics.get("path_length", 0.0) for r in runs])),
        "saw_target_rate": float(np.mean([bool(r.metrics.get("saw_target")) for r in runs])),
        "collisions_per_episode": float(np.mean([r.metrics.get("collisions", 0) for r in runs])),
        "frames": int(sum(len(r.actions) for r in runs)),
    }
    if references:
        ref_actions = sum(int(r["num_steps"]) for r in references)
        out["shortest_path"] = {
            "success_rate": float(np.mean([r["success"] for r in references])),
            "spl": float(np.mean([r["spl"] for r in references])),
            "turn_fraction": float(sum(r["turn_fraction"] * r["num_steps"] for r in references) / max(ref_actions, 1)),
            "mean_steps": float(np.mean([r["num_steps"] for r in references])),
        }
    return out


def _demo_episode(run: DemoRun, source_info: Mapping[str, Any], camera_height: float, seed: int):
    info = dict(source_info)
    info["demonstrator"] = {
        "seed": int(seed),
        **{k: run.metrics[k] for k in ("success", "spl", "num_steps", "turn_fraction") if k in run.metrics},
    }
    return demo_episode(
        run.episode_id,
        run.scene_id,
        run.object_category,
        run.positions,
        run.yaws,
        run.actions,
        camera_height=camera_height,
        info=info,
    )


def record_demonstrations(
    dataset_root: str | os.PathLike,
    split: str,
    out_root: str | os.PathLike,
    *,
    num_episodes: int | None = None,
    seed: int = 0,
    progress: bool = True,
    config: DemonstratorConfig | None = None,
    workers: int = 1,
    sensor_size: int = 128,
    reference: bool = True,
) -> dict[str, Any]:
    """Record human-like demonstrations of ``split``'s episodes into ``out_root/{split}`` (Habitat-Web layout).

    ``num_episodes``: the first this many episodes of the split (default all). Houses are done one
    per job (``workers`` processes, started with 'spawn'); each finished house is kept under
    ``out_root/{split}/_progress`` so an interrupted run resumes where it stopped. ``sensor_size``:
    the demonstrator's own camera (square, pixels; the dataset builder renders its frames anew).
    ``reference``: also run habitat's shortest-path follower on each episode for the summary.
    Returns the summary, also written to ``out_root/{split}/demonstrations_summary.json``.
    """
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    if num_episodes is not None and num_episodes < 1:
        raise DemonstratorError(f"num_episodes must be at least 1, got {num_episodes}")
    if workers < 1:
        raise DemonstratorError(f"workers must be at least 1, got {workers}")
    config = config or DemonstratorConfig()
    dataset_root = Path(dataset_root)
    dataset = read_dataset(dataset_root, split)
    episodes = list(dataset.episodes)
    if num_episodes is not None:
        episodes = episodes[: int(num_episodes)]
    if not episodes:
        raise DemonstratorError(f"split {split!r} of {dataset_root} has no episodes")
    by_scene: dict[str, list[str]] = {}
    for episode in episodes:
        by_scene.setdefault(episode.scene_id, []).append(str(episode.episode_id))
    config_dict = asdict(config)
    settings = {
        "config": config_dict,
        "seed": int(seed),
        "sensor_size": int(sensor_size),
        "reference": bool(reference),
        "split": split,
    }
    config_hash = hashlib.sha256(json.dumps(settings, sort_keys=True).encode("utf-8")).hexdigest()[:16]
    split_dir = Path(out_root) / split
    progress_dir = split_dir / PROGRESS_DIR
    progress_dir.mkdir(parents=True, exist_ok=True)

    done: dict[str, dict[str, Any]] = {}
    jobs = []
    for scene_id, ids in by_scene.items():
        cached = _read_progress(progress_dir, scene_id)
        wanted = [str(i) for i in ids]
        if (
            cached is not None
            and cached.get("config_hash") == config_hash
            and [r["episode_id"] for r in cached["runs"]] == wanted
        ):
            done[scene_id] = cached
            continue
        jobs.append(
            {
                "scene_id": scene_id,
                "episode_ids": wanted,
                "dataset_root": str(dataset_root),
                "split": split,
                "config": config_dict,
                "config_hash": config_hash,
                "seed": int(seed),
                "sensor_size": int(sensor_size),
                "reference": bool(reference),
            }
        )
    if done:
        log.info("resuming: %d of %d houses already recorded in %s", len(done), len(by_scene), progress_dir)
    bar = tqdm(total=len(by_scene), initial=len(done), desc=f"demonstrations ({split})", unit="house", disable=not progress)

    def finish(result: dict[str, Any]) -> None:
        _write_progress(progress_dir, result)
        done[result["scene_id"]] = result
        bar.update(1)
        bar.set_postfix(steps_per_s=f"{result['steps'] / max(result['seconds'], 1e-9):.0f}")

    if workers > 1 and len(jobs) > 1:
        import multiprocessing

        # 'spawn': a pool forked after an EGL context exists hangs (DESIGN.md); each worker renders its own.
        with ProcessPoolExecutor(max_workers=int(workers), mp_context=multiprocessing.get_context("spawn")) as pool:
            for result in pool.map(_record_scene, jobs):
                finish(result)
    else:
        for job in jobs:
            finish(_record_scene(job))
    bar.close()

    camera_height = CAMERA_HEIGHT
    runs: list[DemoRun] = []
    references: list[dict[str, float]] = []
    per_house = []
    episode_info = {(e.scene_id, str(e.episode_id)): e.info for e in episodes}
    for scene_id in by_scene:
        result = done[scene_id]
        scene_runs = [DemoRun.from_json(r) for r in result["runs"]]
        runs.extend(scene_runs)
        references.extend(result.get("references", []))
        per_house.append(
            {
                "scene_id": scene_id,
                "episodes": len(scene_runs),
                "steps": int(result["steps"]),
                "seconds": round(float(result["seconds"]), 2),
                "steps_per_second": round(result["steps"] / max(result["seconds"], 1e-9), 1),
                "success_rate": float(np.mean([r.metrics["success"] for r in scene_runs])),
            }
        )
    demo_episodes = [_demo_episode(r, episode_info.get((r.scene_id, r.episode_id), {}), camera_height, seed) for r in runs]
    scenes = set(by_scene)
    goals_by_category = {
        key: [g.to_json() for g in goals]
        for key, goals in dataset.goals_by_category.items()
        if any(key.startswith(os.path.basename(s) + "_") for s in scenes)
    }
    split_path = write_demonstrations(
        out_root,
        split,
        demo_episodes,
        category_to_task_category_id=dataset.category_to_task_category_id,
        category_to_scene_annotation_category_id=dataset.category_to_scene_annotation_category_id,
        goals_by_category=goals_by_category,
    )
    summary = summarize_runs(runs, references)
    summary.update(
        {
            "split": split,
            "dataset_root": str(dataset_root),
            "out": str(split_path),
            "houses": len(by_scene),
            "seed": int(seed),
            "sensor_size": int(sensor_size),
            "config": config_dict,
            "config_hash": config_hash,
            "seconds_total": round(time.perf_counter() - t0, 1),
            "seconds_per_house": round(float(np.mean([h["seconds"] for h in per_house])), 2),
            "per_house": per_house,
        }
    )
    atomic_write_text(split_dir / SUMMARY_NAME, json.dumps(summary, indent=2) + "\n")
    # The split is written in full; the per-house progress files are no longer needed.
    for path in progress_dir.glob("*.json.gz"):
        path.unlink()
    progress_dir.rmdir()
    log.info(
        "demonstrations of %s: %d episodes, success %.2f, SPL %.3f, turn fraction %.2f (shortest path: SPL %s, turns %s) -> %s",
        split,
        summary["episodes"],
        summary["success_rate"],
        summary["spl"],
        summary["turn_fraction"],
        f"{summary['shortest_path']['spl']:.3f}" if "shortest_path" in summary else "-",
        f"{summary['shortest_path']['turn_fraction']:.2f}" if "shortest_path" in summary else "-",
        split_path,
    )
    return summary


def _progress_path(progress_dir: Path, scene_id: str) -> Path:
    return progress_dir / f"{scene_basename(scene_id)}.json.gz"


def _read_progress(progress_dir: Path, scene_id: str) -> dict[str, Any] | None:
    path = _progress_path(progress_dir, scene_id)
    if not path.is_file():
        return None
    try:
        return read_json_gz(path)
    except (OSError, EOFError, ValueError):
        log.warning("ignoring an unreadable progress file %s (the house is recorded again)", path)
        return None


def _write_progress(progress_dir: Path, result: Mapping[str, Any]) -> None:
    atomic_write_bytes(_progress_path(progress_dir, result["scene_id"]), gzip_bytes(json.dumps(result).encode("utf-8")))
