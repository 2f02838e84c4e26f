"""A geometric point-goal controller: a local obstacle grid from depth, Dijkstra, discrete actions.

No learning and no map beyond the current sub-goal: at ``reset`` the goal (given in the agent's frame)
is fixed in the episode frame by odometry (gps + compass). Each ``act``:

1. Depth is back-projected into the episode frame (``mapping.evidence``): with ``sensing="forward"``
   (the default) the forward camera's (``depth``: the new view) on each ``act``, and every rig camera
   in the observation given to ``reset(goal, obs)`` (the agent has just taken a panorama, or got a new
   sub-goal; a reset without one reads the rig at the next ``act``); with ``sensing="rig"`` every
   camera (``depth``, ``depth_k`` at the headings of the ``CameraSpec``) on every ``act``. Points in a
   height band above the floor are obstacle hits in a local occupancy grid (``mapping.grid``; 8 x 8 m
   at 5 cm by default, centred between the agent and the goal); each image column's ray is seen free
   up to its nearest obstacle. A cell is an obstacle when its hits outweigh half its free sightings,
   so a spurious hit is cleared by later views. Unknown cells are treated as free. A forward move that
   did not move the agent (a collision: something the cameras missed) marks the cells just ahead as
   obstacles, with a weight of 5 sightings (``MapGridConfig.collision_weight``): later views can
   still clear a misjudged bump.
2. Dijkstra on the 8-connected grid (``mapping.planning``'s graph and costs): cells nearer than the
   agent radius to an obstacle are impassable, within radius + margin costly, and a soft cost
   keeps the path off walls. The target is any passable cell within ``goal_region`` of the goal.
   Incrementally (``mapping.costmap``): clearance and costs are recomputed only around the cells
   whose obstacle state changed; the search runs from the goal region (every cell's cost to it and
   its next cell on the way), and the path is the walk along it from the agent's cell. A new search
   is made only when a cell on that walk changed its cost or passability, some cell became cheaper
   (a shorter way may have opened), or the walk finds no target; so the path is always a cheapest
   one on the current grid, and the controller gives up only on a fresh search.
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
from imaginenav.core.observations import CameraSpec, agent_pose, check_sensing
from imaginenav.mapping.config import MapGridConfig, PathCostConfig, SteeringConfig, config_from
from imaginenav.mapping.costmap import CostMap, GoalPlanner
from imaginenav.mapping.evidence import DepthInputError, rig_depth_evidence
from imaginenav.mapping.grid import OccupancyGrid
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
    sensing: str = "forward"
    """Which cameras are mapped: "forward" (camera 0 on each ``act``; every rig camera of the
    observation given to ``reset``) or "rig" (every camera on every ``act``)."""

    def __post_init__(self) -> None:
        check_sensing(self.sensing, "GeometricControllerConfig")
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
        self.costmap: CostMap | None = None
        """Clearance, costs and passability of ``grid``, kept current by each ``act``."""
        self.planner: GoalPlanner | None = None
        """Cheapest paths to the current goal on ``costmap`` (searched again only when needed)."""
        self._pending_goal: RelativePose | None = None
        self._pending_panorama = False
        self._mapped_obs: Mapping[str, Any] | None = None
        self._last_action: int | None = None
        self._last_position: np.ndarray | None = None

    def set_camera_spec(self, camera_spec: CameraSpec) -> None:
        """The cameras' intrinsics, height, depth range and rig headings (the env's ``camera_spec``)."""
        self.camera_spec = camera_spec

    # -- PointGoalController ----------------------------------------------------------------------

    def reset(self, goal: RelativePose, obs: Mapping[str, Any] | None = None) -> None:
        """Start driving to ``goal`` (agent frame now); without ``obs`` it is fixed at the next ``act``.

        With ``sensing="forward"`` every rig camera of ``obs`` (or, without it, of the next ``act``'s
        observation) is mapped: the agent's panorama at a new sub-goal."""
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
        self._pending_panorama = self.config.sensing == "forward"
        self._mapped_obs = None
        if obs is not None:
            self._fix_goal(obs)
            if self._pending_panorama:
                self._check_ready(obs)
                self._map(obs, agent_pose(obs))

    def act(self, obs: Mapping[str, Any]) -> int | None:
        if self.status != "running":
            return None
        self._check_ready(obs)
        if self._pending_goal is not None:
            self._fix_goal(obs)
        if self.goal_in_episode is None or self.grid is None or self.costmap is None or self.planner is None:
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
            self._give_up(f"step budget of {self.budget} spent")
            return None
        if self.collisions >= cfg.max_collisions:
            self._give_up(f"{self.collisions} collisions")
            return None

        if obs is not self._mapped_obs:  # reset has mapped this very observation's panorama already
            self._map(obs, pose)
        self._mapped_obs = None
        self.costmap.update(grid.occupied())
        clearance = self.costmap.clearance
        path = self._plan(position, goal)
        if path is None:
            self._give_up("no path to the goal in the local grid")
            return None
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

    def _check_ready(self, obs: Mapping[str, Any]) -> None:
        if self.camera_spec is None:
            raise ControllerInputError("GeometricController needs a CameraSpec: pass camera_spec= or call set_camera_spec()")
        missing = [key for key in ("gps", "compass") if key not in obs]
        if missing:
            raise ControllerInputError(f"observation lacks {missing}: the geometric controller tracks its goal by odometry")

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
        grid = self.grid = OccupancyGrid(side, cfg.grid.cell_size, centre)
        self.costmap = CostMap(grid.shape, grid.cell_size, cfg.grid.agent_radius, cfg.costs)
        goal_xy = np.array([self.goal_in_episode.dx, self.goal_in_episode.dy])
        self.planner = GoalPlanner(grid, self.costmap, goal_xy, cfg.goal_region)

    def _map(self, obs: Mapping[str, Any], pose: RelativePose) -> None:
        """Clear the agent's footprint and add the depth evidence of the cameras this step reads."""
        assert self.grid is not None and self.camera_spec is not None
        cfg = self.config
        cameras = None if cfg.sensing == "rig" or self._pending_panorama else 1
        self._pending_panorama = False
        self.grid.clear_footprint(np.array([pose.dx, pose.dy]), cfg.grid.agent_radius)
        try:
            hits_xy, free_xy = rig_depth_evidence(obs, pose, self.camera_spec, cfg.grid, cameras=cameras)
        except DepthInputError as error:
            raise ControllerInputError(str(error)) from None
        self.grid.add_sightings(hits_xy, free_xy)
        self._mapped_obs = obs

    def _mark_collision(self, position: np.ndarray, heading: float) -> None:
        """Cells just ahead of a blocked agent are obstacles (``collision_weight`` sightings)."""
        assert self.grid is not None
        grid_cfg = self.config.grid
        points = collision_points(position, heading, agent_radius=grid_cfg.agent_radius, cell_size=grid_cfg.cell_size)
        self.grid.mark_collision(points, grid_cfg.collision_weight)
        logger.debug("collision %d at %s", self.collisions, position)

    # -- planning ---------------------------------------------------------------------------------

    def _plan(self, position: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        """A cheapest path from the agent to a passable cell within ``goal_region`` of the goal, then the goal."""
        assert self.grid is not None and self.planner is not None
        cells = self.planner.path_cells(position)
        if cells is None:
            logger.debug("no path from %s in the local grid", position)
            return None
        points = self.grid.centre(cells[:, 0], cells[:, 1])
        points[0] = position
        return np.vstack([points, goal])

    def _give_up(self, reason: str) -> None:
        self.status = "gave_up"
        self.give_up_reason = reason
        logger.debug("geometric controller gave up after %d steps: %s", self.steps, reason)


# -- building from options (compose registry entry) --
def build_geometric_controller(options: Mapping[str, Any], ctx: BuildContext) -> GeometricController:
    """The ``geometric`` controller: ``options`` are :class:`GeometricControllerConfig` fields."""
    return GeometricController(config_of(GeometricControllerConfig, options), camera_spec=ctx.camera_spec)
