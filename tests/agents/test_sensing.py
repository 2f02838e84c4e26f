"""The sensing contract on the built-in env: what each agent reads between panoramas.

The built-in env hands out ``LazyObservation``s, so whether an agent read the rig cameras on a step
is visible afterwards (``is_rendered('rgb_1')``): with 'forward' sensing the rig is read only at a
panorama (a planning cycle, a new sub-goal), with 'rig' on every step.
"""

from __future__ import annotations

from typing import Any

import pytest

from imaginenav.agents.fbe import FBEAgentConfig, FrontierExplorationAgent
from imaginenav.compose.build import build_agent
from imaginenav.compose.config import ComponentSpec, RunConfig, sim_for
from imaginenav.core.observations import LazyObservation
from imaginenav.detectors.semantic import SemanticDetector
from imaginenav.envs.builtin import BuiltinEnvConfig, BuiltinNavEnv

pytestmark = pytest.mark.gl


def drive(env: BuiltinNavEnv, agent: Any, episode_id: str, limit: int) -> list[bool]:
    """Run one episode (at most ``limit`` steps); per step, whether the agent read the rig cameras."""
    obs = env.reset(episode_id=episode_id)
    agent.reset()
    read_rig = []
    while not env.episode_over and len(read_rig) < limit:
        assert isinstance(obs, LazyObservation)
        action = agent.act(obs)
        read_rig.append(obs.is_rendered("rgb_1"))
        assert obs.is_rendered("rgb"), "every agent reads its forward camera"
        obs = env.step(action)
    return read_rig


def imaginenav_config(root: str, sensing: str) -> RunConfig:
    from imaginenav.agents.imaginenav import ImagineNavAgentConfig

    return RunConfig(
        dataset_root=root,
        split="val",
        sim=sim_for(resolution=(64, 64), panorama="rig", max_steps=80),
        agent=ImagineNavAgentConfig(sensing=sensing, record_images=False),
        proposer=ComponentSpec("uniform"),
        synthesizer=ComponentSpec("warp"),
        # The oracle's detector: this episode's course then does not hang on a model's mistakes.
        detector=ComponentSpec("semantic"),
        planner=ComponentSpec("semantic", {"semantics": "labels"}),
        controller=ComponentSpec("geometric", {"sensing": sensing}),
    )


@pytest.mark.parametrize("sensing", ["forward", "rig"])
def test_imaginenav_reads_the_rig_only_at_panoramas(builtin_dataset, sensing: str) -> None:
    config = imaginenav_config(str(builtin_dataset), sensing)
    env = BuiltinNavEnv(BuiltinEnvConfig(dataset_root=str(builtin_dataset), split="val", sim=config.sim))
    try:
        agent = build_agent(config, env)
        read_rig = drive(env, agent, str(env.episodes[0].episode_id), limit=80)
    finally:
        env.close()
    cycles = len(agent.history)
    assert cycles >= 1 and len(read_rig) > cycles
    if sensing == "rig":
        assert all(read_rig)
    else:
        # A panorama per cycle, plus one per new sub-goal toward a seen target.
        approaches = sum(e["event"] == "approach" for e in agent.events)
        assert read_rig[0] and sum(read_rig) <= cycles + approaches, (sum(read_rig), cycles, approaches)


@pytest.mark.parametrize("sensing", ["forward", "rig"])
def test_fbe_reads_the_rig_only_when_choosing_a_goal(builtin_dataset, sensing: str) -> None:
    sim = sim_for(resolution=(64, 64), panorama="rig", max_steps=120)
    env = BuiltinNavEnv(BuiltinEnvConfig(dataset_root=str(builtin_dataset), split="val", sim=sim))
    names = {v: k for k, v in env.category_table.items()}
    agent = FrontierExplorationAgent(
        FBEAgentConfig(sensing=sensing),
        env.camera_spec,
        detector=SemanticDetector(category_table=env.category_table),
        category_names=names,
    )
    try:
        read_rig = drive(env, agent, str(env.episodes[0].episode_id), limit=120)
    finally:
        env.close()
    if sensing == "rig":
        assert all(read_rig)
    else:
        # The first step chooses the first goal; every later panorama is a goal chosen (a replan,
        # after a collision too) or a new sub-goal toward the seen target.
        approaches = sum(e["event"] == "approach" for e in agent.events)
        panoramas = 1 + agent.stats["replans"] + agent.stats["collisions"] + approaches
        assert read_rig[0] and 1 < sum(read_rig) <= panoramas, (sum(read_rig), agent.stats, approaches)
        assert sum(read_rig) < len(read_rig) // 2


def test_sensing_mode_is_checked() -> None:
    from imaginenav.agents.imaginenav import ImagineNavAgentConfig

    with pytest.raises(ValueError, match="sensing 'all'"):
        ImagineNavAgentConfig(sensing="all")
    with pytest.raises(ValueError, match="sensing 'all'"):
        FBEAgentConfig(sensing="all")
