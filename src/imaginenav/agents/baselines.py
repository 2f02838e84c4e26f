"""Baseline agents: the shortest-path oracle and the random walk."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from imaginenav.core.build import BuildContext, keyword_options
from imaginenav.core.types import Action

__all__ = ["ShortestPathOracleAgent", "RandomAgent"]


class ShortestPathOracleAgent:
    """Follows the geodesic shortest path to the goal's view points and stops there.

    An *oracle*: it reads the simulator's navigable grid and the goal's view points, which no real
    agent may. It checks that episodes are solvable and gives the SPL ceiling.
    """

    def __init__(self, env) -> None:
        from imaginenav.world.navgrid import ShortestPathFollower

        self.env = env
        self._follower_cls = ShortestPathFollower
        self._follower = None

    def reset(self) -> None:
        self._follower = None

    def act(self, observations: Mapping[str, Any]) -> int:
        env = self.env
        if self._follower is None:
            sim = env.sim_config
            self._follower = self._follower_cls(
                env.scene.grid,
                goal_radius=sim.success_distance,
                forward_step=sim.forward_step,
                turn_angle=np.radians(sim.turn_angle_deg),
            )
        field = env.scene.goal_distance_field(env.dataset, env.current_episode.object_category)
        state = env.agent_state
        action = self._follower.get_next_action(state.position, state.yaw, field)
        return int(Action.STOP if action is None else action)


class RandomAgent:
    """Uniformly random moves (forward twice as likely as each turn), STOP only at the step limit."""

    def __init__(self, seed: int = 0, max_steps: int = 500) -> None:
        self.seed = seed
        self.max_steps = max_steps
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._steps = 0

    def act(self, observations: Mapping[str, Any]) -> int:
        self._steps += 1
        if self._steps >= self.max_steps:
            return int(Action.STOP)
        return int(self._rng.choice([Action.MOVE_FORWARD, Action.MOVE_FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT]))


# -- building from options (compose registry entry) --
def build_random_agent(options: Mapping[str, Any], ctx: BuildContext) -> RandomAgent:
    """The ``random`` agent, seeded with the run's seed, stopping at the env's step limit."""
    return RandomAgent(
        seed=ctx.seed, max_steps=ctx.env.max_steps, **keyword_options(RandomAgent, options, given=("seed", "max_steps"))
    )
