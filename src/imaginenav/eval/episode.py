"""The episode function of ``imaginenav eval``: ``run_episode(job) -> metrics row``.

Workers import it by name (``imaginenav.eval.episode:run_episode``), so it builds everything from
the job's plain-data config (:class:`~imaginenav.eval.methods.JobConfig`); each worker process
keeps its env (and renderer) between episodes.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any

from imaginenav.compose.build import build_env
from imaginenav.compose.config import RunConfig
from imaginenav.compose.episode import agent_records, checkpoint_hashes, prompt_hashes
from imaginenav.compose.episode import run_episode as run_config_episode
from imaginenav.eval.jobs import EpisodeJob
from imaginenav.eval.methods import JobConfig

logger = logging.getLogger(__name__)

__all__ = ["run_episode", "run_config_for"]

_ENV_CACHE: dict[str, Any] = {}


def run_config_for(job: EpisodeJob) -> RunConfig:
    """The ``RunConfig`` of this job's method on its episode."""
    return JobConfig.from_dict(job.config).run_config(split=job.split, seed=job.seed)


def _env_for(config: RunConfig) -> Any:
    """This worker's env for ``config`` (one at a time: a new one closes the old)."""
    key = f"{config.env}|{config.env_options}|{config.dataset_root}|{config.split}|{config.sim}"
    if key not in _ENV_CACHE:
        for old in _ENV_CACHE.values():
            old.close()
        _ENV_CACHE.clear()
        _ENV_CACHE[key] = build_env(config)
    return _ENV_CACHE[key]


def run_episode(job: EpisodeJob) -> dict[str, Any]:
    """Run ``job.method`` on ``job.episode_id``; returns its metrics and model usage."""
    config = run_config_for(job)
    run = run_config_episode(config, make_env=_env_for, episode_id=job.episode_id, prepare_agent=audit_detector)
    metrics, agent = run.metrics, run.agent
    history, events = agent_records(agent)
    row: dict[str, Any] = dict(metrics)
    row["cycles"] = len(history)
    row.update(_usage(history))
    # The env's own limit (NavEnv.max_steps): habitat's comes from its config, not the built-in sim's.
    row.update(outcome_fields(run.env, agent, metrics, events, max_steps=run.env.max_steps))
    folder = job.config.get("run_folders")
    if folder:
        from imaginenav.runs.episode_report import write_episode_folder

        out = Path(folder) / job.method / f"ep{job.episode_id}"
        write_episode_folder(
            out,
            metrics=metrics,
            history=history,
            events=events,
            env=run.env,
            run_record={"job": dataclasses.asdict(job), "checkpoints": checkpoint_hashes(agent), "prompts": prompt_hashes(agent)},
            target=metrics["object_category"],
        )
        row["run_folder"] = str(out)
    return row


def audit_detector(agent: Any, env: Any, **audit_options: Any) -> None:
    """Wrap the agent's detector, if it has one, in a ground-truth :class:`DetectionAudit` (the
    env's category table); its answers are unchanged."""
    from imaginenav.detectors.audit import DetectionAudit

    table = getattr(env, "category_table", None)
    if getattr(agent, "detector", None) is not None and table:
        agent.detector = DetectionAudit(agent.detector, table, **audit_options)


def outcome_fields(
    env: Any, agent: Any, metrics: dict[str, Any], events: list[dict[str, Any]], *, max_steps: int | None
) -> dict[str, Any]:
    """What the comparing report reads of an episode beside its metrics: the start-to-goal
    ``geodesic_distance`` (the episode's ``info``; the built-in env's record), ``called_stop``, ``target_detected`` (a
    ``target_seen`` event; None for an agent that keeps no events or has no detector),
    ``stuck_share``, ``revisit_share`` and ``failure_kind`` (:mod:`imaginenav.eval.failures`), and
    ``area_seen_m2`` with ``area_seen_per_100_steps`` from an env that reports it
    (``core.protocols.ReportsSeenArea``; None otherwise); ``stops_vetoed`` (the agent's stop check
    refused a STOP: 'stop_vetoed' events) and, from an env that knows the goal distance at each step
    (``ReportsGoalDistance``), how many of those would have been false stops (``false_stops_avoided``:
    farther than the success distance) and how many would have succeeded (``true_stops_vetoed``);
    from a detector wrapped by :func:`audit_detector`, ``detection_fired``, ``first_detection_true``
    and ``target_truly_seen`` (:mod:`imaginenav.detectors.audit`; None otherwise)."""
    from imaginenav.core.protocols import RecordsHistory, ReportsGoalDistance, ReportsSeenArea
    from imaginenav.eval.failures import failure_kind, revisit_share, stuck_share

    episode = getattr(env, "current_episode", None)
    info = getattr(episode, "info", None) or {}
    record = env.episode_record() if callable(getattr(env, "episode_record", None)) else {}
    # habitat's episodes carry info; the built-in env's record has the same figure (the episode's
    # info["geodesic_distance"], its start distance where the info lacks it)
    geodesic = info.get("geodesic_distance") if isinstance(info, dict) else None
    if geodesic is None:
        geodesic = record.get("shortest_path_length")
    positions = record.get("positions")
    called_stop = record.get("called_stop")
    steps = metrics.get("num_steps")
    if called_stop is None and steps is not None and max_steps is not None:
        called_stop = int(steps) < int(max_steps)  # an episode ends early only by STOP
    # A STOP as the last of the step budget's actions (the random agent's) is the budget running
    # out, not a decision to stop: the steps ran out.
    stopped_early = called_stop
    if called_stop and steps is not None and max_steps is not None and int(steps) >= int(max_steps):
        stopped_early = False
    detected: bool | None = None
    if isinstance(agent, RecordsHistory) and getattr(agent, "detector", None) is not None:
        detected = any(e.get("event") == "target_seen" for e in events)
    seen = float(env.seen_area_m2()) if isinstance(env, ReportsSeenArea) else None
    vetoes = [int(e["step"]) for e in events if e.get("event") == "stop_vetoed"]
    avoided: int | None = None
    if isinstance(env, ReportsGoalDistance) and record.get("success_distance") is not None:
        limit = float(record["success_distance"])
        avoided = sum(env.distance_to_goal_at_step(step) > limit for step in vetoes)
    per_100 = None if seen is None or not steps else 100.0 * seen / int(steps)
    from imaginenav.detectors.audit import DetectionAudit

    audit = getattr(agent, "detector", None)
    audited = audit.summary() if isinstance(audit, DetectionAudit) else {}
    return {
        **{key: audited.get(key) for key in ("detection_fired", "first_detection_true", "target_truly_seen")},
        "geodesic_distance": None if geodesic is None else float(geodesic),
        "called_stop": None if called_stop is None else bool(called_stop),
        "target_detected": detected,
        "stuck_share": None if positions is None else round(stuck_share(positions), 4),
        "revisit_share": None if positions is None else round(revisit_share(positions), 4),
        "area_seen_m2": None if seen is None else round(seen, 3),
        "area_seen_per_100_steps": None if per_100 is None else round(per_100, 3),
        "stops_vetoed": len(vetoes),
        "false_stops_avoided": avoided,
        "true_stops_vetoed": None if avoided is None else len(vetoes) - avoided,
        "failure_kind": failure_kind(
            success=bool(metrics.get("success")), called_stop=stopped_early, target_detected=detected, positions=positions
        ),
    }


def _usage(history: list[Any]) -> dict[str, Any]:
    """VLM calls (cached ones cost nothing), tokens and estimated cost of this episode; its planner
    fallbacks, and its VLM decisions (those whose usage is a VLM exchange's) and how many fell back."""
    totals = {
        "vlm_calls": 0,
        "vlm_cached_calls": 0,
        "vlm_tokens": 0,
        "vlm_cost_usd": 0.0,
        "planner_fallbacks": 0,
        "vlm_decisions": 0,
        "vlm_fallbacks": 0,
    }
    for rec in history:
        usage = rec.decision.get("usage") or {}
        # A VLM planner's decision carries its exchange's counters (ExchangeLog.usage), even one
        # refused without a call (circuit open); other planners' usage has none.
        if "api_calls" in usage:
            totals["vlm_decisions"] += 1
            totals["vlm_fallbacks"] += int(bool(rec.decision.get("fallback")))
        totals["vlm_calls"] += int(usage.get("api_calls", 0))
        totals["vlm_cached_calls"] += int(usage.get("cached_calls", 0))
        totals["vlm_tokens"] += int(usage.get("total_tokens", 0))
        totals["vlm_cost_usd"] += float(usage.get("cost_usd", 0.0))
        totals["planner_fallbacks"] += int(bool(rec.decision.get("fallback")))
    totals["vlm_cost_usd"] = round(totals["vlm_cost_usd"], 6)
    return totals
