"""``HabitatAgentWrapper``: one of our agents as a ``habitat.Agent``, for habitat-lab's ``Benchmark``.

::

    import habitat
    from imaginenav.envs.habitat.agent import HabitatAgentWrapper
    benchmark = habitat.Benchmark("benchmark/nav/objectnav/objectnav_hm3d.yaml")
    metrics = benchmark.evaluate(HabitatAgentWrapper(my_agent, habitat_category_table=table), num_episodes=100)

habitat's raw observations are mapped to ours first (``envs.habitat.mapping.map_observations``):
the stock benchmark yaml keeps habitat's ``normalize_depth: True``, hence the default
``depth_normalized=True``; HM3D's goal ids are shifted by one (``mapping.goal_id_offset``).
The base class is ``habitat.Agent`` when habitat-lab is importable, else ``object``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from imaginenav.core.protocols import Agent
from imaginenav.envs.habitat.mapping import goal_id_offset, map_observations

try:  # habitat-lab is optional; the wrapper works (and is tested) without it.
    from habitat.core.agent import Agent as _HabitatAgentBase
except ImportError:  # pragma: no cover - depends on the environment
    _HabitatAgentBase = object

HABITAT_AGENT_AVAILABLE = _HabitatAgentBase is not object

__all__ = ["HabitatAgentWrapper", "HABITAT_AGENT_AVAILABLE"]


class HabitatAgentWrapper(_HabitatAgentBase):  # type: ignore[misc, valid-type]
    """Runs ``agent`` (our ``Agent``) on habitat-lab observations; ``act`` returns ``{"action": id}``."""

    def __init__(
        self,
        agent: Agent,
        *,
        min_depth: float = 0.5,
        max_depth: float = 5.0,
        depth_normalized: bool = True,
        num_cameras: int = 1,
        habitat_category_table: Mapping[str, int] | None = None,
    ):
        self.agent = agent
        self.min_depth = min_depth
        self.max_depth = max_depth
        self.depth_normalized = depth_normalized
        self.num_cameras = num_cameras
        self.goal_offset = goal_id_offset(habitat_category_table) if habitat_category_table else 0

    def reset(self) -> None:
        self.agent.reset()

    def act(self, observations: Mapping[str, Any]) -> dict[str, int]:
        obs = map_observations(
            observations,
            min_depth=self.min_depth,
            max_depth=self.max_depth,
            depth_normalized=self.depth_normalized,
            num_cameras=self.num_cameras,
            goal_offset=self.goal_offset,
        )
        action = self.agent.act(obs)
        if isinstance(action, Mapping):
            action = action["action"]
        return {"action": int(action)}
