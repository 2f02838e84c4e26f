"""The episode function of ``imaginenav eval``: ``run_episode(job) -> metrics row``.

Workers import it by name (``imaginenav.eval.episode:run_episode``), so it builds everything from
the job's plain-data config; each worker process keeps its env (and renderer) between episodes.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any

from imaginenav.eval.runner import EpisodeJob

logger = logging.getLogger(__name__)

__all__ = ["run_episode", "run_config_for"]

_ENV_CACHE: dict[str, Any] = {}


def run_config_for(job: EpisodeJob):
    """The ``RunConfig`` of an ImagineNav-family method for this job."""
    from imaginenav.factory import ComponentSpec, RunConfig, _default_sim
    from imaginenav.agents.imaginenav import ImagineNavAgentConfig

    cfg = job.config
    method = cfg["method"]
    sim = _default_sim()
    if cfg.get("resolution"):
        sim.sensor.width, sim.sensor.height = cfg["resolution"]
    if cfg.get("panorama", "rig") == "turn":
        sim.sensor.rig_headings_deg = (0.0,)
    if cfg.get("max_steps"):
        sim.max_steps = int(cfg["max_steps"])
    specs = {
        kind: ComponentSpec(method.get(kind, default), dict(method.get(f"{kind}_options", {})))
        for kind, default in (
            ("proposer", "where2imagine"),
            ("synthesizer", "warp"),
            ("planner", "semantic"),
            ("detector", "semantic"),
            ("controller", "geometric"),
        )
    }
    return RunConfig(
        env=cfg.get("env", "builtin"),
        env_options=dict(cfg.get("env_options") or {}),
        dataset_root=cfg["dataset_root"],
        split=job.split,
        sim=sim,
        agent=ImagineNavAgentConfig(panorama=cfg.get("panorama", "rig"), record_images=bool(cfg.get("run_folders"))),
        seed=job.seed,
        **specs,
    )


def _env_for(config) -> Any:
    from imaginenav.factory import build_env

    key = f"{config.env}|{config.env_options}|{config.dataset_root}|{config.split}|{config.sim}"
    if key not in _ENV_CACHE:
        for old in _ENV_CACHE.values():
            old.close()
        _ENV_CACHE.clear()
        _ENV_CACHE[key] = build_env(config)
    return _ENV_CACHE[key]


def _baseline_agent(method: dict[str, Any], env, seed: int):
    from imaginenav.factory import BuildContext, DETECTORS, ComponentSpec, _build

    if method["agent"] == "random":
        from imaginenav.agents.baselines import RandomAgent

        return RandomAgent(seed=seed, max_steps=env.sim_config.max_steps)
    if method["agent"] == "fbe":
        from imaginenav.agents.fbe import FBEAgentConfig, FrontierExplorationAgent

        detector = None
        if method.get("detector"):
            ctx = BuildContext(camera_spec=env.camera_spec, category_table=dict(env.category_table), seed=seed, env=env)
            detector = _build(DETECTORS, ComponentSpec(method["detector"], dict(method.get("detector_options", {}))), ctx)
        names = {v: k for k, v in env.category_table.items()}
        return FrontierExplorationAgent(FBEAgentConfig(**method.get("agent_options", {})), env.camera_spec, detector=detector, category_names=names)
    raise KeyError(f"unknown agent {method['agent']!r}")


def run_episode(job: EpisodeJob) -> dict[str, Any]:
    """Run ``job.method`` on ``job.episode_id``; returns its metrics and model usage."""
    from imaginenav.factory import build_agent, checkpoint_hashes, seed_everything

    config = run_config_for(job)
    method = job.config["method"]
    seed_everything(job.seed)
    env = _env_for(config)
    obs = env.reset(episode_id=job.episode_id)
    if method["agent"] == "imaginenav":
        agent = build_agent(config, env, target_name=env.current_episode.object_category)
    else:
        agent = _baseline_agent(method, env, job.seed)
    agent.reset()
    while not env.episode_over:
        obs = env.step(agent.act(obs))
    metrics = env.get_metrics()
    row: dict[str, Any] = {k: v for k, v in metrics.items()}
    row["cycles"] = len(getattr(agent, "history", []))
    row.update(_usage(agent))
    folder = job.config.get("run_folders")
    if folder:
        from imaginenav.runs.episode_report import write_episode_folder

        out = Path(folder) / job.method / f"ep{job.episode_id}"
        write_episode_folder(
            out,
            metrics=metrics,
            history=getattr(agent, "history", []),
            events=getattr(agent, "events", []),
            env=env,
            run_record={"job": dataclasses.asdict(job), "checkpoints": checkpoint_hashes(agent) if hasattr(agent, "proposer") else {}},
            target=metrics["object_category"],
        )
        row["run_folder"] = str(out)
    return row


def _usage(agent) -> dict[str, Any]:
    """VLM calls (cached ones cost nothing), tokens and estimated cost of this episode."""
    totals = {"vlm_calls": 0, "vlm_cached_calls": 0, "vlm_tokens": 0, "vlm_cost_usd": 0.0, "planner_fallbacks": 0}
    for rec in getattr(agent, "history", []):
        usage = rec.decision.get("usage") or {}
        totals["vlm_calls"] += int(usage.get("api_calls", 0))
        totals["vlm_cached_calls"] += int(usage.get("cached_calls", 0))
        totals["vlm_tokens"] += int(usage.get("total_tokens", 0))
        totals["vlm_cost_usd"] += float(usage.get("cost_usd", 0.0))
        totals["planner_fallbacks"] += int(bool(rec.decision.get("fallback")))
    totals["vlm_cost_usd"] = round(totals["vlm_cost_usd"], 6)
    return totals
