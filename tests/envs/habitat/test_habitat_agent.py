"""HabitatAgentWrapper: our agent behind habitat.Agent's reset()/act() -> {"action": id}."""

from __future__ import annotations

import numpy as np
import pytest

from imaginenav.core.protocols import Agent
from imaginenav.envs.habitat.agent import HABITAT_AGENT_AVAILABLE, HabitatAgentWrapper


class RecordingAgent:
    def __init__(self, actions):
        self.actions = list(actions)
        self.seen = []
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def act(self, observations):
        self.seen.append(observations)
        return self.actions.pop(0)


def _habitat_obs():
    return {
        "rgb": np.zeros((4, 5, 3), np.uint8),
        "depth": np.full((4, 5, 1), 0.5, np.float32),  # habitat's default normalize_depth: True
        "objectgoal": np.array([0]),
        "gps": np.array([0.5, 0.25]),
        "compass": np.array([0.1]),
    }


def test_wrapper_maps_observations_and_returns_action_dicts():
    inner = RecordingAgent([1, {"action": 3}, np.int64(0)])
    agent = HabitatAgentWrapper(inner, habitat_category_table={"chair": 0, "bed": 1})
    assert isinstance(agent, Agent)
    agent.reset()
    assert inner.resets == 1
    assert agent.act(_habitat_obs()) == {"action": 1}
    assert agent.act(_habitat_obs()) == {"action": 3}
    out = agent.act(_habitat_obs())
    assert out == {"action": 0} and type(out["action"]) is int
    seen = inner.seen[0]
    assert seen["depth"][0, 0, 0] == pytest.approx(2.75)  # metres, as core.observations says
    assert seen["objectgoal"].tolist() == [1]  # chair, shifted off 0 as in HabitatNavEnv
    assert seen["gps"].dtype == np.float32


def test_wrapper_depth_in_metres_passes_through():
    inner = RecordingAgent([2])
    agent = HabitatAgentWrapper(inner, depth_normalized=False)
    obs = _habitat_obs()
    obs["depth"][:] = 3.0
    agent.act(obs)
    assert inner.seen[0]["depth"][0, 0, 0] == pytest.approx(3.0)
    assert inner.seen[0]["objectgoal"].tolist() == [0]  # no table given: habitat's ids as they are


def test_wrapper_is_a_habitat_agent_when_habitat_is_installed():
    habitat = pytest.importorskip(
        "habitat", reason="habitat-lab 0.3.x not installed (pip install habitat-lab==0.3.*, Python 3.9/3.10)"
    )
    assert HABITAT_AGENT_AVAILABLE
    assert isinstance(HabitatAgentWrapper(RecordingAgent([])), habitat.Agent)
