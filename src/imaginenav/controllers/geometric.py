"""A geometric point-goal controller: a local obstacle grid from depth, Dijkstra, discrete actions.

No learning and no map beyond the current sub-goal: at ``reset`` the goal (given in the agent's frame)
is fixed in the episode frame by odometry (gps + compass). Each ``act``:

1. Depth from every camera of the rig present in ``obs`` (``depth``, ``depth_k`` at the headings of
   the ``CameraSpec``) is back-projected into the episode frame. Points in a height band above the
   floor (``obstacle_min_height`` .. ``obstacle_max_height``) are obstacle hits in a local 2D grid
   (8 x 8 m at 5 cm by default, centred between the agent and the goal); each image column's ray is
   seen free up to its nearest obstacle (or its farthest point; max-range pixels count as free to
   max range). A cell is an obstacle when its hits outweigh half its free sightings, so a spurious
   hit is cleared by later views. Unknown cells are treated as free. A forward move that did not
   move the agent (a collision: something the cameras missed) marks the cells just ahead as obstacles.
2. Dijkstra (``scipy.sparse.csgraph``) on the 8-connected grid from the agent: cells nearer than the
   agent radius to an obstacle are impassable, within radius + margin costly, and a soft cost
   keeps the path off walls. The target is any passable cell within ``goal_region`` of the goal.
3. The path point ``lookahead`` metres ahead gives the action: turn toward it when the heading error
   exceeds ``turn_threshold_deg``, else move forward (unless the cells a step ahead are impassable,
   then turn toward the path side).

It returns None when the goal is within ``reach_distance`` (``status = "reached"``), or gives up
(``status = "gave_up"``, reason in ``give_up_reason``) when the step budget (``max_steps_base +
max_steps_per_metre * distance``) is spent, no path exists, or the collisions reach ``max_collisions``.

The pieces are public functions over (rows, cols) grids and ``GridNavigationConfig`` settings, so that
other mappers (``agents.fbe``) share them: ``depth_column_evidence`` / ``rig_depth_evidence`` (step 1),
``occupied_cells``, ``clearance_map``, ``path_cost``, ``grid_graph``, ``trace_path`` (step 2),
``lookahead_point``, ``bearing_to``, ``forward_probe``, ``step_is_clear``, ``steering_action`` (step 3),
``disk_points`` (the footprint) and ``collision_points``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from imaginenav.core.build import BuildContext, config_of
from imaginenav.core.geometry import RelativePose, camera_to_world, compose, relative_pose_to_goal
from imaginenav.core.observations import CameraSpec, agent_pose, camera_key, episode_position
from imaginenav.core.types import Action, Intrinsics

__all__ = [
    "GridNavigationConfig",
    "GeometricControllerConfig",
    "GeometricController",
    "ControllerInputError",
    "camera_rays",
    "depth_column_evidence",
    "rig_depth_evidence",
    "occupied_cells",
    "clearance_map",
    "path_cost",
    "grid_graph",
    "trace_path",
    "disk_points",
    "collision_points",
    "bearing_to",
    "lookahead_point",
    "forward_probe",
    "step_is_clear",
    "steering_action",
]

logger = logging.getLogger(__name__)

_NEIGHBOURS = ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))


class ControllerInputError(ValueError):
    """Observations or settings the controller cannot use (missing gps/compass/depth, wrong shapes)."""


@dataclass
class GridNavigationConfig:
    """Obstacles from depth, path costs near them, and steering on a grid: the settings the geometric
    controller shares with the agents that map with its functions (``agents.fbe``)."""

    cell_size: float = 0.05
    """Grid cell side, metres."""
    agent_radius: float = 0.18
    """The agent's radius, metres (habitat's ObjectNav agent); cells nearer an obstacle are impassable."""
    clearance_margin: float = 0.07
    """Cells within agent_radius + this of an obstacle are passable at a high cost (squeeze only if needed)."""
    soft_clearance: float = 0.45
    """Below this distance to an obstacle (metres) a small extra cost keeps the path off walls."""
    inflation_cost: float = 30.0
    """Extra cost per metre inside the clearance margin."""
    soft_cost: float = 2.0
    """Largest extra cost per metre of the soft clearance (at its inner edge)."""
    obstacle_min_height: float = 0.10
    """Points higher than this above the floor are obstacles, metres."""
    obstacle_max_height: float = 1.0
    """Points higher than this (overhangs the 0.88 m agent passes under) are not obstacles, metres."""
    pixel_stride: int = 2
    """Use every n-th depth pixel along each axis (speed)."""
    reach_distance: float = 0.3
    """A goal counts as reached within this distance, metres."""
    lookahead: float = 0.5
    """The path point this far along the path is steered to, metres."""
    turn_threshold_deg: float = 15.0
    """Turn when the heading error to the lookahead point exceeds this, degrees (half the 30 degree turn)."""
    turn_hysteresis_deg: float = 10.0
    """Extra heading error needed to undo the previous turn, degrees (stops left-right dithering)."""
    forward_step: float = 0.25
    """The env's move_forward distance, metres (to check the step ahead is clear, to detect collisions)."""
    collision_min_motion: float = 0.05
    """A forward move that moved the agent less than this (metres) counts as a collision."""


@dataclass
class GeometricControllerConfig(GridNavigationConfig):
    """Settings of the geometric point-goal controller (the grid and steering ones are inherited)."""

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


# -- Shared grid functions (the controller's pieces; ``agents.fbe`` maps and plans with them) ------------


def camera_rays(intrinsics: Intrinsics, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(x/z, y/z) of the OpenGL camera ray through every ``stride``-th pixel centre, each (rows, cols)."""
    u = (np.arange(0, intrinsics.width, stride) + 0.5 - intrinsics.cx) / intrinsics.fx
    v = (np.arange(0, intrinsics.height, stride) + 0.5 - intrinsics.cy) / intrinsics.fy
    return np.broadcast_to(u[None, :], (v.size, u.size)), np.broadcast_to(-v[:, None], (v.size, u.size))


def depth_column_evidence(
    depth: np.ndarray, camera_to_world_matrix: np.ndarray, camera_spec: CameraSpec, config: GridNavigationConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Obstacle points and seen-free sample points of one camera's depth image.

    ``depth``: (H, W) metres at the CameraSpec's resolution (every ``config.pixel_stride``-th pixel is
    used); ``camera_to_world_matrix``: the camera's 4x4 pose in the episode frame (y up, floor at 0).
    Returns ((M, 2), (K, 2)) episode-frame (right, forward) metres: points in the obstacle height band,
    and samples along each image column's ray up to its nearest obstacle (or its farthest point;
    max-range pixels count as free to max range).
    """
    depth = depth[:: config.pixel_stride, :: config.pixel_stride]
    x_over_z, y_over_z = camera_rays(camera_spec.intrinsics, config.pixel_stride)
    far = depth >= camera_spec.max_depth - 1e-4
    z = np.where(np.isfinite(depth), np.minimum(depth, camera_spec.max_depth), camera_spec.max_depth)
    rot, origin = camera_to_world_matrix[:3, :3], camera_to_world_matrix[:3, 3]
    cam = np.stack([x_over_z * z, y_over_z * z, -z], -1)
    world = cam @ rot.T + origin  # (rows, cols, 3) episode frame, y up, floor at 0
    height = world[..., 1]
    obstacle = ~far & (height >= config.obstacle_min_height) & (height <= config.obstacle_max_height)
    xy = np.stack([world[..., 0], -world[..., 2]], -1)  # (right, forward)
    cam_xy = np.array([origin[0], -origin[2]])
    horizontal = np.linalg.norm(xy - cam_xy, axis=-1)

    big = np.float64(1e9)
    nearest_obstacle = np.where(obstacle, horizontal, big).min(axis=0)
    farthest = np.where(obstacle, 0.0, horizontal).max(axis=0)
    has_obstacle = nearest_obstacle < big
    free_length = np.where(has_obstacle, nearest_obstacle - config.cell_size, farthest)
    free_length = np.clip(free_length, 0.0, camera_spec.max_depth)
    # Each column's horizontal direction, from its centre row's ray.
    mid = x_over_z.shape[0] // 2
    direction = np.stack([x_over_z[mid], y_over_z[mid], -np.ones(x_over_z.shape[1])], -1) @ rot.T
    direction = np.stack([direction[:, 0], -direction[:, 2]], -1)
    direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-9)
    steps = np.arange(0.0, camera_spec.max_depth, config.cell_size * 0.7)
    samples = cam_xy + direction[:, None, :] * steps[None, :, None]
    keep = steps[None, :] < free_length[:, None]
    return xy[obstacle], samples[keep]


def rig_depth_evidence(
    obs: Mapping[str, Any], pose: RelativePose, camera_spec: CameraSpec, config: GridNavigationConfig
) -> tuple[np.ndarray, np.ndarray]:
    """``depth_column_evidence`` of every rig camera present in ``obs`` (``depth``, ``depth_k``) at the
    agent's episode-frame ``pose``, concatenated: (obstacle points, seen-free points).

    Raises ControllerInputError when ``obs`` has no ``depth`` or a depth image is not the CameraSpec's size.
    """
    position = episode_position(pose)
    hits_xy, free_xy = [], []
    for k, offset in enumerate(camera_spec.rig_headings):
        key = camera_key("depth", k)
        if key not in obs:
            if k == 0:
                raise ControllerInputError("observation has no 'depth': the obstacle grid is built from depth")
            break
        depth = np.asarray(obs[key], dtype=np.float32)
        depth = depth.reshape(depth.shape[:2])
        if depth.shape != (camera_spec.intrinsics.height, camera_spec.intrinsics.width):
            raise ControllerInputError(
                f"{key} is {depth.shape[1]}x{depth.shape[0]} but the CameraSpec says "
                f"{camera_spec.intrinsics.width}x{camera_spec.intrinsics.height}"
            )
        pose_matrix = camera_to_world(position, pose.theta + offset, camera_spec.pitch, camera_spec.camera_height)
        hit, free = depth_column_evidence(depth, pose_matrix, camera_spec, config)
        hits_xy.append(hit)
        free_xy.append(free)
    return np.concatenate(hits_xy), np.concatenate(free_xy)


def occupied_cells(hits: np.ndarray, frees: np.ndarray) -> np.ndarray:
    """Bool grid: a cell's obstacle hits outweigh half its free sightings (one spurious hit is cleared)."""
    return (hits > 0) & (2 * hits >= frees)


def clearance_map(occupied: np.ndarray, cell_size: float) -> np.ndarray:
    """Distance from each cell centre to the nearest occupied cell, metres (inf when none is)."""
    if not occupied.any():
        return np.full(occupied.shape, np.inf)
    return ndimage.distance_transform_edt(~occupied) * cell_size


def path_cost(clearance: np.ndarray, config: GridNavigationConfig) -> tuple[np.ndarray, np.ndarray]:
    """Per-cell cost factor and passability from the clearance (metres) to obstacles.

    Impassable nearer than ``agent_radius``; cost ``1 + inflation_cost`` within ``agent_radius +
    clearance_margin``; beyond it a soft cost falling from ``soft_cost`` to 0 at ``soft_clearance``.
    """
    passable = clearance >= config.agent_radius
    inner = config.agent_radius + config.clearance_margin
    soft = np.clip((config.soft_clearance - clearance) / max(config.soft_clearance - inner, 1e-6), 0.0, 1.0)
    cost = 1.0 + np.where(clearance < inner, config.inflation_cost, config.soft_cost * soft)
    return cost, passable


def grid_graph(cost: np.ndarray, passable: np.ndarray, cell_size: float) -> csr_matrix:
    """8-connected graph of a (rows, cols) grid; node ``r * cols + c``; an edge's weight is its length
    (metres) times the mean cost of its ends.

    No edge enters an impassable cell; edges leave every cell (so a start wedged too near an
    obstacle can still get out).
    """
    rows, cols = cost.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    sources, targets, weights = [], [], []
    for dr, dc in _NEIGHBOURS:
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        src = index[r0:r1, c0:c1]
        dst = index[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        ok = passable[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        length = cell_size * (math.sqrt(2.0) if dr and dc else 1.0)
        w = length * 0.5 * (cost[r0:r1, c0:c1] + cost[r0 + dr : r1 + dr, c0 + dc : c1 + dc])
        sources.append(src[ok])
        targets.append(dst[ok])
        weights.append(w[ok])
    nodes = rows * cols
    return csr_matrix(
        (np.concatenate(weights), (np.concatenate(sources), np.concatenate(targets))), shape=(nodes, nodes)
    )


def trace_path(predecessors: np.ndarray, start: int, target: int) -> np.ndarray | None:
    """Node indices from ``start`` to ``target`` along a Dijkstra predecessor array; None if unconnected."""
    chain = [int(target)]
    while chain[-1] != start:
        node = int(predecessors[chain[-1]])
        if node < 0:
            return None
        chain.append(node)
    return np.asarray(chain[::-1])


def disk_points(centre: np.ndarray, radius: float, cell_size: float) -> np.ndarray:
    """(N, 2) points on a ``cell_size`` lattice within ``radius`` of ``centre`` (to mark a footprint)."""
    n = int(math.ceil(radius / cell_size)) + 1
    offsets = np.arange(-n, n + 1) * cell_size
    ox, oy = np.meshgrid(offsets, offsets)
    disk = np.stack([ox.ravel(), oy.ravel()], -1)
    return centre + disk[np.hypot(disk[:, 0], disk[:, 1]) <= radius]


def collision_points(position: np.ndarray, heading: float, config: GridNavigationConfig) -> np.ndarray:
    """(9, 2) points across the agent's width just ahead of it: where a blocked forward move hit."""
    forward = np.array([-math.sin(heading), math.cos(heading)])  # (right, forward) components
    right = np.array([math.cos(heading), math.sin(heading)])
    ahead = position + forward * (config.agent_radius + config.cell_size)
    lateral = np.linspace(-config.agent_radius, config.agent_radius, 9)[:, None] * right
    return ahead + lateral


def bearing_to(pose: RelativePose, point_xy: np.ndarray) -> float:
    """Direction of an episode-frame (right, forward) point from the agent, radians CCW positive."""
    rel = relative_pose_to_goal(pose, RelativePose(float(point_xy[0]), float(point_xy[1]), 0.0))
    return math.atan2(-rel.dx, rel.dy)


def lookahead_point(path: np.ndarray, lookahead: float) -> np.ndarray:
    """The point of a (K, 2) path ``lookahead`` metres along it (its last point when shorter)."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    return path[min(int(np.searchsorted(arc, lookahead)), len(path) - 1)]


def forward_probe(position: np.ndarray, heading: float, config: GridNavigationConfig) -> np.ndarray:
    """(7, 2) points: the agent's position, then six along its next forward step (see ``step_is_clear``)."""
    forward = np.array([-math.sin(heading), math.cos(heading)])
    samples = position + forward * np.linspace(config.cell_size, config.forward_step, 6)[:, None]
    return np.vstack([position, samples])


def step_is_clear(probe_clearance: np.ndarray, agent_radius: float) -> bool:
    """Whether a forward step is safe, from the clearance at the ``forward_probe`` points: clear of
    obstacles, or (wedged near one already) not getting any nearer to it."""
    here, ahead = probe_clearance[0], probe_clearance[1:]
    return bool((ahead >= min(agent_radius, here - 1e-6)).all())


def steering_action(
    bearing: float, last_action: int | None, config: GridNavigationConfig, forward_is_clear: Callable[[], bool]
) -> Action:
    """The action toward a point at ``bearing`` (radians, CCW positive): turn toward it when off by more
    than ``turn_threshold_deg`` (plus ``turn_hysteresis_deg`` to undo the last turn), else move forward
    if ``forward_is_clear()``, else turn toward the path's side."""
    turn = Action.TURN_LEFT if bearing > 0 else Action.TURN_RIGHT
    threshold = config.turn_threshold_deg
    if {turn, last_action} == {Action.TURN_LEFT, Action.TURN_RIGHT}:
        # Undoing the last turn needs a clearer case: no dithering on the 15 degree boundary.
        threshold += config.turn_hysteresis_deg
    if abs(bearing) > math.radians(threshold):
        return turn
    if forward_is_clear():
        return Action.MOVE_FORWARD
    # The step ahead is blocked although the path points there: turn toward the path's side.
    return Action.TURN_LEFT if bearing >= 0 else Action.TURN_RIGHT


class GeometricController:
    """PointGoalController over a local depth-built obstacle grid (see the module docstring)."""

    name = "geometric"

    def __init__(
        self, config: GeometricControllerConfig | None = None, camera_spec: CameraSpec | None = None
    ) -> None:
        self.config = config or GeometricControllerConfig()
        if self.config.goal_region >= self.config.reach_distance:
            raise ValueError("GeometricControllerConfig.goal_region must be below reach_distance")
        self.camera_spec = camera_spec
        self.status = "running"
        self.give_up_reason = ""
        self.steps = 0
        self.collisions = 0
        self.budget = 0
        self.goal_in_episode: RelativePose | None = None
        self.path: np.ndarray | None = None
        """The last planned path, (K, 2) episode-frame (right, forward) metres."""
        self._pending_goal: RelativePose | None = None
        self._grid_origin = np.zeros(2)
        self._grid_cells = 0
        self._hits: np.ndarray | None = None
        self._frees: np.ndarray | None = None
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
            raise ControllerInputError(
                "GeometricController needs a CameraSpec: pass camera_spec= or call set_camera_spec()"
            )
        missing = [key for key in ("gps", "compass") if key not in obs]
        if missing:
            raise ControllerInputError(f"observation lacks {missing}: the geometric controller tracks its goal by odometry")
        if self._pending_goal is not None:
            self._fix_goal(obs)
        if self.goal_in_episode is None:
            raise ControllerInputError("GeometricController.act called before reset(goal)")
        pose = agent_pose(obs)
        position = np.array([pose.dx, pose.dy])
        goal = np.array([self.goal_in_episode.dx, self.goal_in_episode.dy])
        cfg = self.config

        if self._last_action == Action.MOVE_FORWARD and self._last_position is not None:
            if np.linalg.norm(position - self._last_position) < cfg.collision_min_motion:
                self.collisions += 1
                self._mark_collision(position, pose.theta)
        if np.linalg.norm(goal - position) <= cfg.reach_distance:
            self.status = "reached"
            return None
        if self.steps >= self.budget:
            return self._give_up(f"step budget of {self.budget} spent")
        if self.collisions >= cfg.max_collisions:
            return self._give_up(f"{self.collisions} collisions")

        self._clear_footprint(position)
        self._integrate_depth(obs, pose)
        clearance = self._clearance()
        path = self._plan(position, goal, clearance)
        if path is None:
            return self._give_up("no path to the goal in the local grid")
        self.path = path
        action = self._steer(position, pose, path, clearance)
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
        self._grid_cells = int(math.ceil(side / cfg.cell_size))
        centre = np.array([(pose.dx + self.goal_in_episode.dx) / 2.0, (pose.dy + self.goal_in_episode.dy) / 2.0])
        self._grid_origin = centre - self._grid_cells * cfg.cell_size / 2.0
        self._hits = np.zeros((self._grid_cells, self._grid_cells), dtype=np.int32)
        self._frees = np.zeros_like(self._hits)

    def _cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row (forward), column (right) indices of (N, 2) episode-frame points, and which lie inside."""
        ij = np.floor((xy - self._grid_origin) / self.config.cell_size).astype(np.int64)
        col, row = ij[:, 0], ij[:, 1]
        inside = (row >= 0) & (row < self._grid_cells) & (col >= 0) & (col < self._grid_cells)
        return row, col, inside

    def _centre(self, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        cell = self.config.cell_size
        return np.stack([self._grid_origin[0] + (col + 0.5) * cell, self._grid_origin[1] + (row + 0.5) * cell], -1)

    def _add(self, grid: np.ndarray, xy: np.ndarray, amount: int = 1) -> None:
        row, col, inside = self._cells(xy)
        grid[row[inside], col[inside]] += amount  # once per cell per call: one sighting per step

    def _clear_footprint(self, position: np.ndarray) -> None:
        """The agent stands here, so no obstacle can: clear hits under its body."""
        cfg = self.config
        row, col, inside = self._cells(disk_points(position, max(cfg.agent_radius - cfg.cell_size, 0.0), cfg.cell_size))
        self._hits[row[inside], col[inside]] = 0

    def _mark_collision(self, position: np.ndarray, heading: float) -> None:
        """Cells just ahead of a blocked agent are obstacles (persistently: weight 5 sightings)."""
        self._add(self._hits, collision_points(position, heading, self.config), amount=5)
        logger.debug("collision %d at %s", self.collisions, position)

    def _integrate_depth(self, obs: Mapping[str, Any], pose: RelativePose) -> None:
        hits_xy, free_xy = rig_depth_evidence(obs, pose, self.camera_spec, self.config)
        self._add(self._frees, free_xy)
        self._add(self._hits, hits_xy)

    # -- planning ---------------------------------------------------------------------------------

    def _clearance(self) -> np.ndarray:
        """Distance from each cell centre to the nearest obstacle cell, metres."""
        return clearance_map(occupied_cells(self._hits, self._frees), self.config.cell_size)

    def _plan(self, position: np.ndarray, goal: np.ndarray, clearance: np.ndarray) -> np.ndarray | None:
        cfg = self.config
        n = self._grid_cells
        cost, passable = path_cost(clearance, cfg)

        row, col, inside = self._cells(position[None])
        if not inside[0]:
            logger.debug("agent left the local grid")
            return None
        start = int(row[0] * n + col[0])
        graph = grid_graph(cost, passable, cfg.cell_size)
        distances, predecessors = dijkstra(graph, indices=start, return_predecessors=True)

        rows, cols = np.nonzero(passable)
        centres = self._centre(rows, cols)
        near_goal = np.hypot(centres[:, 0] - goal[0], centres[:, 1] - goal[1]) <= cfg.goal_region
        targets = rows[near_goal] * n + cols[near_goal]
        if targets.size == 0:
            return None
        target_dist = distances[targets]
        best = int(np.argmin(target_dist))
        if not np.isfinite(target_dist[best]):
            return None
        chain = trace_path(predecessors, start, int(targets[best]))
        if chain is None:
            return None
        points = self._centre(chain // n, chain % n)
        points[0] = position
        return np.vstack([points, goal])

    def _steer(self, position: np.ndarray, pose: RelativePose, path: np.ndarray, clearance: np.ndarray) -> Action:
        bearing = bearing_to(pose, lookahead_point(path, self.config.lookahead))
        return steering_action(
            bearing, self._last_action, self.config, lambda: self._step_is_clear(position, pose.theta, clearance)
        )

    def _step_is_clear(self, position: np.ndarray, heading: float, clearance: np.ndarray) -> bool:
        row, col, inside = self._cells(forward_probe(position, heading, self.config))
        if not inside.all():
            return True  # beyond the local grid: unknown, treated as free
        return step_is_clear(clearance[row, col], self.config.agent_radius)

    def _give_up(self, reason: str) -> None:
        self.status = "gave_up"
        self.give_up_reason = reason
        logger.debug("geometric controller gave up after %d steps: %s", self.steps, reason)
        return None


# -- building from options (compose registry entry) --
def build_geometric_controller(options: Mapping[str, Any], ctx: BuildContext) -> GeometricController:
    """The ``geometric`` controller: ``options`` are :class:`GeometricControllerConfig` fields."""
    return GeometricController(config_of(GeometricControllerConfig, options), camera_spec=ctx.camera_spec)
