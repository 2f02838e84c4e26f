"""One episode of a run: seeded, built, driven by the one episode loop; its run folder; the demo.

``imaginenav run``, ``imaginenav demo`` and the episode function of ``imaginenav eval`` all go
through :func:`run_episode`, which drives the agent with :func:`imaginenav.core.loop.drive_episode`.
"""

from __future__ import annotations

import dataclasses
import logging
import random
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from imaginenav.compose.build import build_agent, build_env, seed_everything
from imaginenav.compose.config import RunConfig
from imaginenav.core.files import file_sha256
from imaginenav.core.loop import drive_episode
from imaginenav.core.protocols import LoadsWeights, RecordsHistory, UsesPrompts
from imaginenav.core.provenance import git_revision

logger = logging.getLogger(__name__)

__all__ = [
    "EpisodeRun",
    "FolderRun",
    "run_episode",
    "run_episode_to_folder",
    "checkpoint_hashes",
    "prompt_hashes",
    "agent_records",
    "run_demo",
]


@dataclass
class EpisodeRun:
    """A finished episode: the env's metrics, the agent (with its history) and the env."""

    metrics: dict[str, Any]
    agent: Any
    env: Any
    owns_env: bool
    """Whether :func:`run_episode` built the env (then :meth:`close` closes it)."""

    def close(self) -> None:
        """Close the env if this run built it."""
        if self.owns_env:
            self.env.close()


@dataclass
class FolderRun:
    """An episode written to its run folder."""

    metrics: dict[str, Any]
    folder: Path


def run_episode(
    config: RunConfig,
    *,
    env: Any = None,
    make_env: Callable[[RunConfig], Any] | None = None,
    episode_id: str | None = None,
    goal: str | None = None,
    record_images: bool | None = None,
    prepare_agent: Callable[[Any, Any], None] | None = None,
) -> EpisodeRun:
    """Run one episode of ``config``'s agent.

    The random streams are seeded first, then the env is ``env``, or made by ``make_env`` (e.g. a
    per-worker cache), or built here (and closed by :meth:`EpisodeRun.close`). Without
    ``episode_id`` one is drawn with the run's seed (among those whose house has ``goal``).
    ``record_images`` overrides ``config.agent.record_images``; ``prepare_agent(agent, env)`` is
    called once the agent is built, before its first step (the evaluation wraps its detector in a
    ground-truth audit there).
    """
    seed_everything(config.seed)
    owns_env = env is None and make_env is None
    if env is None:
        env = make_env(config) if make_env is not None else build_env(config)
    if episode_id is None:
        episodes = list(env.episodes) if goal is None else list(env.episodes_with_goal(goal))
        episode_id = str(episodes[random.Random(config.seed).randrange(len(episodes))].episode_id)
    # An env that cannot give this episode the goal raises GoalChangeError, a one-line error.
    obs = env.reset(episode_id=episode_id) if goal is None else env.reset(episode_id=episode_id, goal=goal)
    if record_images is not None:
        config = dataclasses.replace(config, agent=dataclasses.replace(config.agent, record_images=record_images))
    agent = build_agent(config, env, target_name=env.current_episode.object_category)
    if prepare_agent is not None:
        prepare_agent(agent, env)
    metrics = drive_episode(env, agent, obs)
    return EpisodeRun(metrics=metrics, agent=agent, env=env, owns_env=owns_env)


def checkpoint_hashes(agent: Any) -> dict[str, str]:
    """sha256 of the weights files the agent's components loaded (``LoadsWeights``), by class name."""
    out = {}
    # An agent's components are its attributes (an agent with __slots__ has none to hash).
    for part in (vars(agent) if hasattr(agent, "__dict__") else {}).values():
        if isinstance(part, LoadsWeights) and Path(part.checkpoint_path).exists():
            out[type(part).__name__] = file_sha256(part.checkpoint_path)
    return out


def prompt_hashes(agent: Any) -> dict[str, dict[str, str]]:
    """sha256 of the prompt templates the agent's components send (``UsesPrompts``), by class name
    and template name: a run records which prompt text its model read."""
    out = {}
    for part in (vars(agent) if hasattr(agent, "__dict__") else {}).values():
        if isinstance(part, UsesPrompts):
            out[type(part).__name__] = part.prompt_hashes()
    return out


def agent_records(agent: Any) -> tuple[list[Any], list[dict[str, Any]]]:
    """The agent's planning cycles and events where it keeps them (``RecordsHistory``), else empty."""
    if isinstance(agent, RecordsHistory):
        return list(agent.history), list(agent.events)
    return [], []


def _check_can_make(folder: Path) -> None:
    """``folder`` exists as a folder or can be made; an ``OSError`` naming it otherwise."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError) as exc:
        raise NotADirectoryError(f"cannot make the run folder {folder}: a file is in the way") from exc
    except OSError as exc:
        raise OSError(f"cannot make the run folder {folder}: {exc.strerror or exc}") from exc


def run_episode_to_folder(
    config: RunConfig, *, episode_id: str | None = None, goal: str | None = None, out_dir: Path | None = None
) -> FolderRun:
    """``imaginenav run``: one episode and its run folder (default ``runs/<run name>``)."""
    from imaginenav.runs.episode_report import write_episode_folder

    # Fail before the episode, not after it, when the folder cannot be made (a file in the way).
    _check_can_make(Path(out_dir) if out_dir is not None else Path(config.runs_dir))
    run = run_episode(config, episode_id=episode_id, goal=goal, record_images=True)
    try:
        metrics = run.metrics
        history, events = agent_records(run.agent)
        folder = Path(out_dir) if out_dir is not None else Path(config.runs_dir) / config.run_name(str(metrics["episode_id"]))
        record = {
            "config": config.to_dict(),
            "seeds": {"run": config.seed},
            "git_revision": git_revision(),
            "checkpoints": checkpoint_hashes(run.agent),
            "prompts": prompt_hashes(run.agent),
            "episode_id": metrics["episode_id"],
        }
        write_episode_folder(
            folder,
            metrics=metrics,
            history=history,
            events=events,
            env=run.env,
            run_record=record,
            target=metrics["object_category"],
        )
    finally:
        run.close()
    return FolderRun(metrics=metrics, folder=folder)


def run_demo(out_dir: Path, dataset_root: Path, shortest_path: bool = False) -> FolderRun:
    """``imaginenav demo``: a small built-in dataset (made once) and one episode with the defaults."""
    from imaginenav.world.dataset import make_dataset

    if not (Path(dataset_root) / "val" / "val.json.gz").exists():
        logger.info("making the demo dataset in %s", dataset_root)
        # No split file: anything in the folder is an interrupted making, replaced.
        make_dataset(Path(dataset_root), split="val", num_houses=3, episodes_per_house=4, seed=0, overwrite=True)
    config = RunConfig(dataset_root=str(dataset_root), split="val")
    if shortest_path:
        return _run_shortest_path_demo(config, Path(out_dir))
    return run_episode_to_folder(config, episode_id=None, out_dir=Path(out_dir))


def _run_shortest_path_demo(config: RunConfig, out_dir: Path) -> FolderRun:
    from imaginenav.agents.baselines import ShortestPathOracleAgent
    from imaginenav.runs.episode_report import write_episode_folder

    env = build_env(config)
    try:
        obs = env.reset()
        frames = [obs["rgb"]]
        metrics = drive_episode(
            env, ShortestPathOracleAgent(env), obs, on_step=lambda _action, after: frames.append(after["rgb"])
        )
        frames.pop()  # the frames are what the agent saw before each step: not the one after the last
        write_episode_folder(out_dir, metrics=metrics, history=[], events=[], env=env, target=metrics["object_category"])
        _save_frames(out_dir / "frames", frames)
    finally:
        env.close()
    return FolderRun(metrics=metrics, folder=out_dir)


def _save_frames(folder: Path, frames: list[Any], every: int = 4) -> None:
    from PIL import Image

    folder.mkdir(parents=True, exist_ok=True)
    for i, frame in enumerate(frames[::every]):
        Image.fromarray(frame).save(folder / f"frame_{i * every:03d}.png")
