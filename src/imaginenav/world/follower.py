"""habitat's greedy shortest-path follower over a ``NavGrid`` and a goal distance field.

Imports ``core.types`` (action ids) and ``core.body`` (step and turn defaults); the grid is passed in.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from imaginenav.core.body import FORWARD_STEP, TURN_ANGLE_DEG
from imaginenav.core.types import Action

if TYPE_CHECKING:
    from imaginenav.world.navgrid import NavGrid

__all__ = ["ShortestPathFollower"]


class ShortestPathFollower:
    """Greedy geodesic follower: habitat's ``ShortestPathFollower`` (habitat-sim's
    ``GreedyGeodesicFollower``) over a ``NavGrid`` and a goal distance field.

    Each call scores the primitives ``[LEFT] * k + [FORWARD]`` and ``[RIGHT] * k + [FORWARD]`` for
    ``k * turn_angle < pi`` by habitat's reward (geodesic progress per step, -0.0125 per turn,
    -0.25 for a collision, -0.05 when ending within 0.2 m of the navigable edge), stops early when a
    primitive scores above 0.99, and returns its first action. Left/right thrashing (16 alternating
    turns) is broken by committing to the whole best primitive, as habitat does.
    """

    _COLLISION_COST = 0.25
    _CLOSE_TO_OBSTACLE = 0.2
    _GOOD_ENOUGH = 0.99

    def __init__(
        self,
        grid: NavGrid,
        goal_radius: float | None = None,
        forward_step: float = FORWARD_STEP,
        turn_angle: float = math.radians(TURN_ANGLE_DEG),
        allow_sliding: bool = False,
        fix_thrashing: bool = True,
        thrashing_threshold: int = 16,
    ) -> None:
        self.grid = grid
        self.forward_step = float(forward_step)
        self.goal_radius = 0.75 * self.forward_step if goal_radius is None else float(goal_radius)
        """STOP when the field value at the agent is at most this (habitat's default: 0.75 steps)."""
        self.turn_angle = float(turn_angle)
        self.allow_sliding = bool(allow_sliding)
        self.fix_thrashing = fix_thrashing
        self.thrashing_threshold = int(thrashing_threshold)
        self._actions: list[int] = []
        self._committed: list[int] = []

    def reset(self) -> None:
        self._actions.clear()
        self._committed.clear()

    def _reward(self, field: np.ndarray, position: np.ndarray, yaw: float, distance: float, turns: int) -> float:
        forward = np.array([-math.sin(yaw), 0.0, -math.cos(yaw)])
        new_position, collided = self.grid.try_step(position, position + self.forward_step * forward, self.allow_sliding)
        after = self.grid.field_value(field, new_position)
        if not np.isfinite(after):
            return -math.inf
        ij = self.grid.world_to_cell(new_position)
        clearance = self.grid.clearance[ij[0], ij[1]] if self.grid.in_bounds(ij) else 0.0
        return (
            (distance - after) / self.forward_step
            - 0.0125 * turns
            - (self._COLLISION_COST if collided else 0.0)
            - (0.05 if clearance < self._CLOSE_TO_OBSTACLE else 0.0)
        )

    def _is_thrashing(self) -> bool:
        acts = self._actions
        n = self.thrashing_threshold
        if len(acts) < n:
            return False
        last = acts[-1]
        if last not in (Action.TURN_LEFT, Action.TURN_RIGHT):
            return False
        for k in range(2, min(n + 1, len(acts) + 1)):
            prev = acts[-k]
            if not (
                (prev == Action.TURN_RIGHT and last == Action.TURN_LEFT)
                or (prev == Action.TURN_LEFT and last == Action.TURN_RIGHT)
            ):
                return False
            last = prev
        return True

    def best_primitive(self, position, yaw: float, distance_field: np.ndarray) -> list[int] | None:
        """The best ``[turn] * k + [FORWARD]`` sequence, ``[STOP]`` at the goal, None when stuck."""
        position = np.asarray(position, float).reshape(3)
        distance = self.grid.field_value(distance_field, position)
        if not np.isfinite(distance):
            return None
        if distance <= self.goal_radius:
            return [int(Action.STOP)]
        best_reward = -self._COLLISION_COST
        best: list[int] | None = None
        left_yaw = right_yaw = float(yaw)
        turns = 0
        angle = 0.0
        while angle < math.pi - 1e-9:
            for turn, turn_yaw in ((Action.TURN_LEFT, left_yaw), (Action.TURN_RIGHT, right_yaw)):
                reward = self._reward(distance_field, position, turn_yaw, distance, turns)
                if reward > best_reward:
                    best_reward = reward
                    best = [int(turn)] * turns + [int(Action.MOVE_FORWARD)]
            if best_reward > self._GOOD_ENOUGH:
                break
            left_yaw += self.turn_angle
            right_yaw -= self.turn_angle
            turns += 1
            angle += self.turn_angle
        return best

    def get_next_action(self, position, yaw: float, distance_field: np.ndarray) -> int | None:
        """Next action id toward the goal set of ``distance_field``: ``Action.STOP`` once the field at
        ``position`` is within ``goal_radius``; None when no move makes progress (habitat's
        ``GreedyFollowerError``) or the goal is unreachable."""
        if self._committed:
            action = self._committed.pop(0)
            self._actions.append(action)
            return action
        primitive = self.best_primitive(position, yaw, distance_field)
        if primitive is None:
            return None
        if self.fix_thrashing and len(primitive) > 1 and self._is_thrashing():
            self._committed = primitive[1:]
        action = primitive[0]
        self._actions.append(action)
        return action
