"""A geometric point-goal controller: a local obstacle grid from depth, Dijkstra, discrete actions.

No learning and no map beyond the current sub-goal: at ``reset`` the goal (given in the agent's frame)
is fixed in the episode frame by odometry (gps + compass). Each ``act``:

1. Depth from every camera of the rig present in ``obs`` (``depth``, ``depth_k`` at the headings of
   the ``CameraSpec``) is back-projected into the episode frame (``mapping.evidence``). Points in a
   height band above the floor are obstacle hits in a local occupancy grid (``mapping.grid``; 8 x 8 m
   at 5 cm by default, centred between the agent and the goal); each image column's ray is seen free
   up to its nearest obstacle. A cell is an obstacle when its hits outweigh half its free sightings,
   so a spurious hit is cleared by later views. Unknown cells are treated as free. A forward move that
   did not move the agent (a collision: something the cameras missed) marks the cells just ahead as
   obstacles, with a weight of 5 sightings (``MapGridConfig.collision_weight``): later views can
   still clear a misjudged bump.
2. Dijkstra (``mapping.planning``) on the 8-connected grid from the agent: cells nearer than the
   agent radius to an obstacle are impassable, within radius + margin costly, and a soft cost
   keeps the path off walls. The target is any passable cell within ``goal_region`` of the goal.
3. The path point ``lookahead`` metres ahead gives the action (``mapping.steering``): turn toward it
   when the heading error exceeds ``turn_threshold_deg``, else move forward (unless the cells a step
   ahead are impassable, then turn toward the path side).

It returns None when the goal is within ``reach_distance`` (``status = "reached"``), or gives up
(``status = "gave_up"``, reason in ``give_up_reason``) when the step budget (``max_steps_base +
max_steps_per_metre * distance``) is spent, no path exists, or the collisions reach ``max_collisions``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from imaginenav.core.build import BuildContext, config_of
from imaginenav.core.errors import InputError
from imaginenav.core.geometry import RelativePose, compose
from imaginenav.core.observations import CameraSpec, agent_pose
from imaginenav.mapping.config import MapGridConfig, PathCostConfig, SteeringConfig, config_from
from imaginenav.mapping.evidence import DepthInputError, rig_depth_evidence
from imaginenav.mapping.grid import OccupancyGrid
from imaginenav.mapping.planning import clearance_map, grid_distances, grid_path, path_cost
from imaginenav.mapping.steering import (
    collision_points,
    forward_probe,
    forward_step_blocked,
    probe_is_clear,
    steer_on_path,
)

__all__ = ["GeometricControllerConfig", "GeometricController", "ControllerInputError"]

logger = logging.getLogger(__name__)

_WHOLE_GRID = np.zeros(2, dtype=np.int64)
"""The window offset of the controller's grid: it plans on all of it."""


class ControllerInputError(InputError, ValueError):
    """Observations or settings the controller cannot use (missing gps/compass/depth, wrong shapes)."""


def controller_grid_config() -> MapGridConfig:
    """The controller's default grid: a collision weighs 5 sightings (later views may clear it)."""
    return MapGridConfig(collision_weight=5)


@dataclass
class GeometricControllerConfig:
    """Settings of the geometric point-goal controller; its grid, path costs and steering are
    ``mapping``'s (given as configs, or as mappings of the fields to change)."""

    grid: MapGridConfig = field(default_factory=controller_grid_config)
    """The local occupancy grid: cells, body radius, obstacle band, depth stride, collision weight (5)."""
    costs: PathCostConfig = field(default_factory=PathCostConfig)
    """Path costs near obstacles."""
    steering: SteeringConfig = field(default_factory=SteeringConfig)
    """Reaching, lookahead, turning, the step probe and the collision test."""
    grid_size: float = 8.0
    """Side of the local obstacle grid, metres (grown when the goal is far; centred between agent and goal)."""
    grid_margin: float = 2.0
    """The grid reaches at least this far beyond the agent and the goal, metres."""
    goal_region: float = 0.25
    """The planner aims at any passable cell within this of the goal, metres (below reach_distance)."""
    max_steps_base: int = 16
    """Step budget: this many steps ..."""
    max_steps_per_metre: float = 12.0
    """... plus this many per metre of goal distance (40 for a 2 m goal)."""
    max_collisions: int = 6
    """Give up after this many forward moves that did not move the agent."""

    def __post_init__(self) -> None:
        self.grid = config_from(self.grid, controller_grid_config)
        self.costs = config_from(self.costs, PathCostConfig)
        self.steering = config_from(self.steering, SteeringConfig)


class GeometricController:
    """PointGoalController over a local depth-built obstacle grid (see the module docstring)."""

    name = "geometric"

    def __init__(self, config: GeometricControllerConfig | None = None, camera_spec: CameraSpec | None = None) -> None:
        self.config = config or GeometricControllerConfig()
        if self.config.goal_region >= self.config.steering.reach_distance:
            raise ValueError("GeometricControllerConfig.goal_region must be below steering.reach_distance")
        self.camera_spec = camera_spec
        self.status = "running"
        self.give_up_reason = ""
        self.steps = 0
        self.collisions = 0
        self.budget = 0
        self.goal_in_episode: RelativePose | None = None
        self.path: np.ndarray | None = None
        """The last planned path, (K, 2) episode-frame (right, forward) metres."""
        self.grid: OccupancyGrid | None = None
        """The local obstacle grid of the current goal (made when the goal is fixed)."""
        self._pending_goal: RelativePose | None = None
        self._last_action: int | None = None
        self._last_position: np.ndarray | None = None

    def set_camera_spec(self, camera_spec: CameraSpec) -> None:
        """The cameras' intrinsics, height, depth range and rig headings (the env's ``camera_spec``)."""
        self.camera_spec = camera_spec

    # -- PointGoalController ----------------------------------------------------------------------

    def reset(self, goal: RelativePose, obs: Mapping[str, Any] | None = None) -> None:
        """Start driving to ``goal`` (agent frame now); without ``obs`` it is fixed at the next ``act``."""
        if not all(math.isfinite(v) for v in goal.as_tuple()):
            raise ControllerInputError(f"goal has non-finite values: {goal}")
        self.status = "running"
        self.give_up_reason = ""
        self.steps = 0
        self.collisions = 0
        self.path = None
        self._last_action = None
        self._last_position = None
        self.goal_in_episode = None
        self._pending_goal = goal
        if obs is not None:
            self._fix_goal(obs)

    def act(self, obs: Mapping[str, Any]) -> int | None:
        if self.status != "running":
            return None
        if self.camera_spec is None:
            raise ControllerInputError("GeometricController needs a CameraSpec: pass camera_spec= or call set_camera_spec()")
        missing = [key for key in ("gps", "compass") if key not in obs]
        if missing:
            raise ControllerInputError(f"observation lacks {missing}: the geometric controller tracks its goal by odometry")
        if self._pending_goal is not None:
            self._fix_goal(obs)
        if self.goal_in_episode is None or self.grid is None:
            raise ControllerInputError("GeometricController.act called before reset(goal)")
        pose = agent_pose(obs)
        position = np.array([pose.dx, pose.dy])
        goal = np.array([self.goal_in_episode.dx, self.goal_in_episode.dy])
        cfg = self.config
        grid = self.grid

        if forward_step_blocked(self._last_action, self._last_position, position, cfg.steering.collision_min_motion):
            self.collisions += 1
            self._mark_collision(position, pose.theta)
        if np.linalg.norm(goal - position) <= cfg.steering.reach_distance:
            self.status = "reached"
            return None
        if self.steps >= self.budget:
            return self._give_up(f"step budget of {self.budget} spent")
        if self.collisions >= cfg.max_collisions:
            return self._give_up(f"{self.collisions} collisions")

        grid.clear_footprint(position, cfg.grid.agent_radius)
        try:
            hits_xy, free_xy = rig_depth_evidence(obs, pose, self.camera_spec, cfg.grid)
        except DepthInputError as error:
            raise ControllerInputError(str(error)) from None
        grid.add_sightings(hits_xy, free_xy)
        clearance = clearance_map(grid.occupied(), grid.cell_size)
        path = self._plan(position, goal, clearance)
        if path is None:
            return self._give_up("no path to the goal in the local grid")
        self.path = path
        action = steer_on_path(
            pose,
            path,
            self._last_action,
            cfg.steering,
            lambda: probe_is_clear(
                grid,
                forward_probe(position, pose.theta, cell_size=cfg.grid.cell_size, step=cfg.steering.forward_step),
                clearance,
                _WHOLE_GRID,
                cfg.grid.agent_radius,
            ),
        )
        self.steps += 1
        self._last_action = action
        self._last_position = position
        return int(action)

    # -- goal and grid --------------------------------------------------------------------------

    def _fix_goal(self, obs: Mapping[str, Any]) -> None:
        goal = self._pending_goal
        assert goal is not None
        self._pending_goal = None
        pose = agent_pose(obs)
        self.goal_in_episode = compose(pose, RelativePose(goal.dx, goal.dy, 0.0))
        distance = goal.distance
        cfg = self.config
        self.budget = int(math.ceil(cfg.max_steps_base + cfg.max_steps_per_metre * distance))
        side = max(cfg.grid_size, distance + 2.0 * cfg.grid_margin)
        centre = np.array([(pose.dx + self.goal_in_episode.dx) / 2.0, (pose.dy + self.goal_in_episode.dy) / 2.0])
        self.grid = OccupancyGrid(side, cfg.grid.cell_size, centre)

    def _mark_collision(self, position: np.ndarray, heading: float) -> None:
        """Cells just ahead of a blocked agent are obstacles (``collision_weight`` sightings)."""
        assert self.grid is not None
        grid_cfg = self.config.grid
        points = collision_points(position, heading, agent_radius=grid_cfg.agent_radius, cell_size=grid_cfg.cell_size)
        self.grid.mark_collision(points, grid_cfg.collision_weight)
        logger.debug("collision %d at %s", self.collisions, position)

    # -- planning ---------------------------------------------------------------------------------

    def _plan(self, position: np.ndarray, goal: np.ndarray, clearance: np.ndarray) -> np.ndarray | None:
        """The path from the agent to the nearest passable cell within ``goal_region`` of the goal, then the goal."""
        cfg = self.config
        grid = self.grid
        assert grid is not None
        n = grid.cells
        cost, passable = path_cost(clearance, cfg.grid.agent_radius, cfg.costs)

        row, col, inside = grid.index(position[None])
        if not inside[0]:
            logger.debug("agent left the local grid")
            return None
        start = int(row[0] * n + col[0])
        distances, predecessors = grid_distances(cost, passable, start, grid.cell_size)

        rows, cols = np.nonzero(passable)
        centres = grid.centre(rows, cols)
        near_goal = np.hypot(centres[:, 0] - goal[0], centres[:, 1] - goal[1]) <= cfg.goal_region
        rows, cols = rows[near_goal], cols[near_goal]
        if rows.size == 0:
            return None
        target_dist = distances[rows, cols]
        best = int(np.argmin(target_dist))
        if not np.isfinite(target_dist[best]):
            return None
        points = grid_path(grid, predecessors, start, int(rows[best] * n + cols[best]), _WHOLE_GRID, n, position)
        if points is None:
            return None
        return np.vstack([points, goal])

    def _give_up(self, reason: str) -> None:
        self.status = "gave_up"
        self.give_up_reason = reason
        logger.debug("geometric controller gave up after %d steps: %s", self.steps, reason)
        return None


# -- building from options (compose registry entry) --
def build_geometric_controller(options: Mapping[str, Any], ctx: BuildContext) -> GeometricController:
    """The ``geometric`` controller: ``options`` are :class:`GeometricControllerConfig` fields."""
    return GeometricController(config_of(GeometricControllerConfig, options), camera_spec=ctx.camera_spec)
