"""The Gymnasium face of any ``NavEnv``: ``reset(seed, options) -> (obs, info)``, ``step -> 5-tuple``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from imaginenav.core.observations import camera_key
from imaginenav.core.types import Action
from imaginenav.envs.base import NavEnv

__all__ = ["ObjectNavGymEnv", "observation_space_for"]

SUCCESS_REWARD = 2.5
"""habitat-lab's ObjectNav success reward."""


def observation_space_for(env: NavEnv) -> spaces.Dict:
    """The Dict space of ``env``'s observations (from its camera spec and ``has_semantics``)."""
    spec = env.camera_spec
    h, w = spec.intrinsics.height, spec.intrinsics.width
    entries: dict[str, spaces.Space] = {}
    semantic = env.has_semantics
    for k in range(len(spec.rig_headings)):
        entries[camera_key("rgb", k)] = spaces.Box(0, 255, (h, w, 3), np.uint8)
        entries[camera_key("depth", k)] = spaces.Box(spec.min_depth, spec.max_depth, (h, w, 1), np.float32)
        if semantic:
            big = np.iinfo(np.int32).max
            entries[camera_key("semantic", k)] = spaces.Box(0, big, (h, w, 1), np.int32)
            entries[camera_key("category", k)] = spaces.Box(0, big, (h, w, 1), np.int32)
    entries["objectgoal"] = spaces.Box(0, max(env.category_table.values(), default=0), (1,), np.int64)
    entries["gps"] = spaces.Box(-1000.0, 1000.0, (2,), np.float32)  # metres; houses are far smaller
    entries["compass"] = spaces.Box(-np.pi, np.pi, (1,), np.float32)
    return spaces.Dict(entries)


class ObjectNavGymEnv(gym.Env):
    """Gymnasium env over a habitat-style ``NavEnv``.

    Reward: the decrease of geodesic distance to the goal's view points each step, plus
    ``SUCCESS_REWARD`` on success. ``terminated`` when STOP is called; ``truncated`` at the step
    limit without STOP. ``options={"episode_id": ...}`` picks an episode.
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, nav_env: NavEnv, render_mode: str | None = None) -> None:
        self.nav_env = nav_env
        self.render_mode = render_mode
        self.observation_space = observation_space_for(nav_env)
        self.action_space = spaces.Discrete(len(Action))
        self._last_obs: dict[str, np.ndarray] | None = None
        self._last_distance = 0.0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        episode_id = (options or {}).get("episode_id")
        if episode_id is None and seed is not None:
            # A seed picks the episode, so that reset(seed=s) is reproducible.
            episodes = self.nav_env.episodes
            episode_id = episodes[int(self.np_random.integers(len(episodes)))].episode_id
        # Gymnasium's spaces take a plain dict: every camera of the rig is read (a lazy observation renders them).
        obs = dict(self.nav_env.reset(episode_id=episode_id) if episode_id is not None else self.nav_env.reset())
        self._last_obs = obs
        metrics = self.nav_env.get_metrics()
        self._last_distance = float(metrics["distance_to_goal"])
        return obs, self._info(metrics)

    def step(self, action):
        obs = dict(self.nav_env.step(int(action)))
        self._last_obs = obs
        metrics = self.nav_env.get_metrics()
        distance = float(metrics["distance_to_goal"])
        reward = self._last_distance - distance + (SUCCESS_REWARD if metrics["success"] else 0.0)
        self._last_distance = distance
        terminated = int(action) == Action.STOP
        truncated = self.nav_env.episode_over and not terminated
        return obs, float(reward), bool(terminated), bool(truncated), self._info(metrics)

    def _info(self, metrics: dict[str, Any]) -> dict[str, Any]:
        return {"metrics": metrics, "episode_id": self.nav_env.current_episode.episode_id}

    def render(self):
        if self._last_obs is None:
            return None
        return self._last_obs["rgb"]

    def close(self) -> None:
        self.nav_env.close()
