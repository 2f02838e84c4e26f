"""Frontier-based exploration (FBE; Yamauchi, "A frontier-based approach for autonomous exploration",
CIRA 1997): the paper's table 1 baseline row "FBE".

The agent keeps a 2D occupancy map of the episode frame built from depth alone, and repeatedly drives to
the nearest *frontier*, the boundary between seen free space and unseen space:

1. **Map.** Depth from every rig camera present in ``obs`` is back-projected (the geometric
   controller's per-column evidence: points in a height band above the floor are obstacle hits, each
   image column's ray is free up to its nearest hit or its farthest point). A cell is occupied when
   its hits outweigh half its free sightings; it is *known* once seen at all. Small unseen holes
   between far rays are closed morphologically. The agent's footprint is free. A forward move that
   did not move the agent (a collision) marks the cells just ahead as occupied for good.
2. **Frontiers.** Known free cells 4-adjacent to unknown cells (unknown cells hugging an obstacle do
   not count: they are the unseen backs of walls), 8-connected clusters from ``scipy.ndimage.label``,
   clusters shorter than ``min_frontier_size`` dropped.
3. **Nearest frontier.** Dijkstra from the agent over known free cells inflated by the agent radius
   (the geometric controller's cost model and grid graph). A cluster's goal is its nearest reachable
   passable cell within ``frontier_goal_radius``; the cluster with the nearest goal wins.
4. **Driving.** Turn toward the path point ``lookahead`` ahead when the heading error exceeds
   ``turn_threshold_deg``, else move forward 0.25 m. Replan when the goal is reached, its frontier
   vanished, the path got blocked, or the goal's step budget ran out; a goal reached while its frontier
   remains (or given up on) is blacklisted.
5. **Target.** With a detector, every observation is checked; once the target is detected, exploration
   stops and the agent approaches it exactly as the ImagineNav agent does (``approach_target``: stand
   ``approach_distance`` from the target's observed surface points, face it, STOP). Without one (or
   when no reachable frontier remains) it STOPs once everything reachable is explored.

The map uses the geometric controller's conventions: (right, forward) metres in the episode frame,
row index along forward, column along right.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Any, Generator, Mapping

import numpy as np
from scipy import ndimage
from scipy.sparse.csgraph import dijkstra

from imaginenav.agents.imaginenav import ImagineNavAgentConfig, approach_target
from imaginenav.controllers.geometric import (
    ControllerInputError,
    GeometricController,
    GeometricControllerConfig,
    GridNavigationConfig,
    bearing_to,
    clearance_map,
    collision_points,
    disk_points,
    forward_probe,
    grid_graph,
    lookahead_point,
    occupied_cells,
    path_cost,
    rig_depth_evidence,
    steering_action,
    step_is_clear,
    trace_path,
)
from imaginenav.core.build import BuildContext, config_of
from imaginenav.core.geometry import RelativePose
from imaginenav.core.observations import CameraSpec, agent_pose, views_from_observations
from imaginenav.core.types import Action

__all__ = [
    "FBEAgentConfig",
    "FrontierExplorationAgent",
    "OccupancyMap",
    "FBEInputError",
    "close_seen_gaps",
    "frontier_clusters",
    "grid_distances",
    "frontier_goal_cells",
    "away_from",
    "path_is_passable",
    "probe_is_clear",
    "advance_on_path",
]

logger = logging.getLogger(__name__)

_EIGHT_CONNECTED = ndimage.generate_binary_structure(2, 2)
_COLLISION_WEIGHT = 10_000
"""Hits added to a cell a collision revealed: no number of free sightings outweighs them."""


class FBEInputError(ValueError):
    """Observations or settings the FBE agent cannot use (no gps/compass/depth, wrong shapes, no target name)."""


@dataclass
class FBEAgentConfig(GridNavigationConfig):
    """Settings of the frontier-based exploration agent (the map's obstacle, cost and steering settings
    are the geometric controller's, inherited)."""

    pixel_stride: int = 4
    """Use every n-th depth pixel along each axis (speed: 64 x 64 of a 256 x 256 view)."""
    map_size: float = 40.0
    """Side of the square map centred on the start, metres (evidence beyond it is dropped)."""
    close_holes: bool = True
    """Close one-cell unseen gaps between far rays (morphological closing of the seen mask)."""
    min_frontier_size: float = 0.4
    """Frontier clusters with fewer cells than this length (metres) are dropped as noise."""
    frontier_goal_radius: float = 0.5
    """A frontier's goal is a passable cell within this of it, metres (frontiers hug walls and doorframes)."""
    blacklist_radius: float = 0.5
    """Goal cells within this of a blacklisted goal (reached with the frontier left, or given up) are skipped."""
    goal_steps_base: int = 20
    """Step budget of one frontier goal: this many steps ..."""
    goal_steps_per_metre: float = 10.0
    """... plus this many per metre of its geodesic distance; past it the goal is blacklisted."""
    turn_angle_deg: float = 30.0
    """The env's turn angle, degrees."""
    initial_spin: bool | None = None
    """Turn a full circle before exploring; None: only when the rig's cameras do not see all around."""
    face_frontier: bool | None = None
    """On reaching a goal whose frontier remains, turn to look at it before moving on; None: only when
    the rig does not see all around."""
    approach_distance: float = 0.8
    """With a detector: stop this far (m, horizontally) from the target's observed surface."""
    stop_tolerance: float = 0.25
    """Call STOP within approach_distance + this of the surface, target in view."""
    max_approach_attempts: int = 4
    """Sub-goals tried toward a detected target before stopping where the agent is."""
    stop_when_explored: bool = True
    """STOP when no reachable frontier remains (False: turn in place until the env's step limit)."""


class OccupancyMap:
    """Hit and free-sighting counts on a square grid of the episode frame, (right, forward) metres.

    Cell ``[row, col]`` spans ``origin + (col, row) * cell_size`` (right, forward) and one cell on.
    """

    def __init__(self, size: float, cell_size: float) -> None:
        self.cell_size = float(cell_size)
        self.cells = int(math.ceil(size / cell_size))
        self.origin = np.full(2, -self.cells * self.cell_size / 2.0)
        self.hits = np.zeros((self.cells, self.cells), dtype=np.int32)
        self.frees = np.zeros_like(self.hits)
        self.lo = np.array([self.cells, self.cells])
        """Smallest (row, col) touched so far; with ``hi`` bounds the part of the map in use."""
        self.hi = np.array([-1, -1])
        self.dropped_points = 0

    def index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row, column of (N, 2) (right, forward) points and which lie inside the map."""
        ij = np.floor((np.asarray(xy, float).reshape(-1, 2) - self.origin) / self.cell_size).astype(np.int64)
        col, row = ij[:, 0], ij[:, 1]
        inside = (row >= 0) & (row < self.cells) & (col >= 0) & (col < self.cells)
        return row, col, inside

    def centre(self, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        """(N, 2) (right, forward) centres of cells."""
        c = self.cell_size
        return np.stack([self.origin[0] + (np.asarray(col) + 0.5) * c, self.origin[1] + (np.asarray(row) + 0.5) * c], -1)

    def add(self, grid: np.ndarray, xy: np.ndarray, amount: int = 1) -> None:
        """Add ``amount`` once per cell that any of the points fall in."""
        row, col, inside = self.index(xy)
        self.dropped_points += int(np.count_nonzero(~inside))
        if not inside.any():
            return
        row, col = row[inside], col[inside]
        grid[row, col] += amount
        self.lo = np.minimum(self.lo, [row.min(), col.min()])
        self.hi = np.maximum(self.hi, [row.max(), col.max()])

    def add_evidence(self, hits_xy: np.ndarray, free_xy: np.ndarray, position: np.ndarray, agent_radius: float) -> None:
        """One step's depth evidence (obstacle points, seen-free points) with the agent's footprint at
        ``position`` seen free and cleared of hits: it stands there, so nothing else does."""
        self.add(self.frees, np.concatenate([free_xy, disk_points(position, agent_radius, self.cell_size)]))
        self.add(self.hits, hits_xy)
        footprint = disk_points(position, max(agent_radius - self.cell_size, 0.0), self.cell_size)
        row, col, inside = self.index(footprint)
        self.hits[row[inside], col[inside]] = 0

    def window_index(
        self, xy: np.ndarray, offset: np.ndarray, shape: tuple[int, ...]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row, column of (N, 2) (right, forward) points in a window of the map (its first cell at map
        (row, col) ``offset``, ``shape`` cells) and which lie inside both the map and the window."""
        row, col, inside = self.index(xy)
        row, col = row - offset[0], col - offset[1]
        ok = inside & (row >= 0) & (row < shape[0]) & (col >= 0) & (col < shape[1])
        return row, col, ok

    def window_path(
        self, predecessors: np.ndarray, start: int, target: int, offset: np.ndarray, cols: int, position: np.ndarray
    ) -> np.ndarray | None:
        """(K, 2) (right, forward) centres of the cells on the Dijkstra path from window node ``start`` to
        ``target`` (``row * cols + col``; see ``grid_distances``), the first moved to ``position``; None
        when unconnected."""
        chain = trace_path(predecessors, start, target)
        if chain is None:
            return None
        path = self.centre(chain // cols + offset[0], chain % cols + offset[1])
        path[0] = position
        return path

    def occupied(self, window: tuple[slice, slice] | None = None) -> np.ndarray:
        """Bool map (or window of it): hits outweigh half the free sightings."""
        hits, frees = (self.hits, self.frees) if window is None else (self.hits[window], self.frees[window])
        return occupied_cells(hits, frees)

    def seen(self, window: tuple[slice, slice] | None = None) -> np.ndarray:
        """Bool map (or window of it): any evidence at all."""
        hits, frees = (self.hits, self.frees) if window is None else (self.hits[window], self.frees[window])
        return (hits > 0) | (frees > 0)

    def free(self, window: tuple[slice, slice] | None = None) -> np.ndarray:
        """Bool map (or window of it): seen and not occupied."""
        return self.seen(window) & ~self.occupied(window)

    def lookup(self, mask: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """``mask`` at (N, 2) (right, forward) points; False outside the map."""
        row, col, inside = self.index(xy)
        out = np.zeros(len(row), bool)
        out[inside] = mask[row[inside], col[inside]]
        return out

    def window(self, margin: int) -> tuple[slice, slice]:
        """A square part of the map around everything touched, ``margin`` cells beyond it.

        Square: the planners index it as n x n cells.
        """
        if (self.hi < 0).any():
            c = self.cells // 2
            lo, hi = np.array([c, c]), np.array([c, c])
        else:
            lo, hi = self.lo, self.hi
        side = min(self.cells, int((hi - lo).max()) + 1 + 2 * margin)
        centre = (lo + hi + 1) // 2
        start = np.clip(centre - side // 2, 0, self.cells - side)
        return slice(int(start[0]), int(start[0]) + side), slice(int(start[1]), int(start[1]) + side)


@dataclass
class _Goal:
    """The frontier goal being driven to."""

    cell: tuple[int, int]
    """Map (row, col) of the goal cell."""
    point: np.ndarray
    """Its centre, (right, forward) metres."""
    frontier_point: np.ndarray
    """The frontier cell nearest to the goal, (right, forward) metres (what to look at on arrival)."""
    path: np.ndarray
    """(K, 2) (right, forward) metres from the agent to the goal."""
    distance: float
    """Geodesic cost-weighted distance at planning time, metres."""
    budget: int
    steps: int = 0
    progress: int = 0
    """Index of the path point last passed."""


class FrontierExplorationAgent:
    """habitat ``Agent``: ``reset()``, then ``act(observations) -> action id`` (see the module docstring)."""

    name = "fbe"

    def __init__(
        self,
        config: FBEAgentConfig | None = None,
        camera_spec: CameraSpec | None = None,
        detector=None,
        category_names: Mapping[int, str] | None = None,
        *,
        approach_controller=None,
    ) -> None:
        """``detector``: any ``TargetDetector`` (none: explore only); ``category_names``: goal id -> name
        (the dataset's table inverted), needed with a detector; ``approach_controller``: the
        ``PointGoalController`` that drives to a detected target (default: a geometric controller)."""
        self.config = config or FBEAgentConfig()
        if camera_spec is None:
            raise FBEInputError("FrontierExplorationAgent needs the env's CameraSpec (camera_spec=env.camera_spec)")
        cfg = self.config
        if cfg.pixel_stride < 1:
            raise FBEInputError(f"pixel_stride must be >= 1, got {cfg.pixel_stride}")
        if cfg.cell_size <= 0 or cfg.map_size <= 4 * cfg.cell_size:
            raise FBEInputError(f"cell_size {cfg.cell_size} and map_size {cfg.map_size} make no map")
        self.camera_spec = camera_spec
        self.detector = detector
        self.approach_controller = approach_controller
        self.category_names = {int(k): str(v) for k, v in (category_names or {}).items()}
        self._sees_all_around = _rig_sees_all_around(camera_spec)
        self.map = OccupancyMap(cfg.map_size, cfg.cell_size)
        self.events: list[dict[str, Any]] = []
        self.stats: dict[str, Any] = {}
        self.status = "exploring"
        """'exploring', 'approaching' (target seen), 'explored' (no frontier left) or 'stopped'."""
        self.goal: _Goal | None = None
        self.trajectory: list[np.ndarray] = []
        """The agent's (right, forward) positions, one per ``act``."""
        self.reset()

    # ------------------------------------------------------------------ habitat Agent API
    def reset(self) -> None:
        cfg = self.config
        self.map = OccupancyMap(cfg.map_size, cfg.cell_size)
        self.events = []
        self.stats = {
            "steps": 0,
            "replans": 0,
            "goals_reached": 0,
            "goals_blacklisted": 0,
            "collisions": 0,
            "act_seconds": 0.0,
            "plan_seconds": 0.0,
        }
        self.status = "exploring"
        self.goal = None
        self.trajectory = []
        self._blacklist: list[np.ndarray] = []
        self._last_action: int | None = None
        self._last_position: np.ndarray | None = None
        spin = cfg.initial_spin if cfg.initial_spin is not None else not self._sees_all_around
        self._spin_left = int(round(360.0 / cfg.turn_angle_deg)) if spin else 0
        self._face_target: np.ndarray | None = None
        """A frontier point to turn toward before planning again (one-camera rigs)."""
        self._face_goal = np.zeros(2)
        self._face_turns = 0
        self._approach: Generator[int, Mapping[str, Any], None] | None = None

    def act(self, observations: Mapping[str, Any]) -> int:
        t0 = time.perf_counter()
        action = int(self._act(observations))
        self._last_action = action
        self.stats["steps"] += 1
        self.stats["act_seconds"] += time.perf_counter() - t0
        return action

    # ------------------------------------------------------------------ one step
    def _act(self, obs: Mapping[str, Any]) -> int:
        missing = [key for key in ("gps", "compass") if key not in obs]
        if missing:
            raise FBEInputError(f"observation lacks {missing}: the FBE agent maps in the episode frame by odometry")
        pose = agent_pose(obs)
        position = np.array([pose.dx, pose.dy])
        self.trajectory.append(position)
        cfg = self.config
        if self._last_action == Action.MOVE_FORWARD and self._last_position is not None:
            if np.linalg.norm(position - self._last_position) < cfg.collision_min_motion:
                self.stats["collisions"] += 1
                self._mark_collision(position, pose.theta)
        self._last_position = position
        self._integrate(obs, pose, position)

        if self.status == "stopped":
            return Action.STOP
        if self._approach is not None:
            return self._continue_approach(obs)
        if self.detector is not None:
            target = self._target(obs)
            views = views_from_observations(obs, self.camera_spec)
            detections = self.detector.detect(target, views)
            if detections:
                self.status = "approaching"
                self._approach = self._start_approach(obs, target, detections, views)
                return self._continue_approach(obs, first=True)
        if self.status == "explored":
            return self._explored_action()
        if self._spin_left > 0:
            self._spin_left -= 1
            return Action.TURN_LEFT
        return self._explore(pose, position)

    def _explore(self, pose: RelativePose, position: np.ndarray) -> int:
        cfg = self.config
        rows, cols = self.map.window(margin=int(math.ceil(1.0 / cfg.cell_size)))
        occupied = self.map.occupied((rows, cols))
        seen = self.map.seen((rows, cols))
        if cfg.close_holes:
            seen = close_seen_gaps(seen)
        free = seen & ~occupied
        clearance = clearance_map(occupied, cfg.cell_size)
        frontier = self._frontier(free, seen, occupied)
        offset = np.array([rows.start, cols.start])

        goal = self.goal
        if self._face_target is not None:
            action = self._face(pose, frontier, offset)
            if action is not None:
                return action
        if goal is not None:
            reason = self._goal_invalid(goal, position, frontier, clearance, offset)
            if reason is not None:
                self.goal = None
                if reason == "reached" and self._should_face() and self._frontier_near(goal, frontier, offset):
                    # Look at the frontier before giving up on it: one camera may not have seen it yet.
                    self.stats["goals_reached"] += 1
                    self._log("goal_reached", goal=goal.point.tolist(), steps=goal.steps, facing=True)
                    self._face_target = goal.frontier_point
                    self._face_goal = goal.point.copy()
                    self._face_turns = 0
                    action = self._face(pose, frontier, offset)
                    if action is not None:
                        return action
                else:
                    self._finish_goal(goal, reason, frontier, offset)
                goal = None
        if goal is None:
            goal = self.goal = self._plan(position, free, clearance, frontier, offset)
            if goal is None:
                self.status = "explored"
                self._log("explored", coverage_cells=int(np.count_nonzero(seen)))
                return self._explored_action()
        goal.steps += 1
        return int(self._steer(position, pose, goal, clearance, offset))

    def _explored_action(self) -> int:
        if self.config.stop_when_explored:
            self.status = "stopped"
            return Action.STOP
        return Action.TURN_LEFT

    # ------------------------------------------------------------------ map
    def _integrate(self, obs: Mapping[str, Any], pose: RelativePose, position: np.ndarray) -> None:
        cfg = self.config
        try:
            hits_xy, free_xy = rig_depth_evidence(obs, pose, self.camera_spec, cfg)
        except ControllerInputError as error:
            raise FBEInputError(str(error)) from None
        self.map.add_evidence(hits_xy, free_xy, position, cfg.agent_radius)

    def _mark_collision(self, position: np.ndarray, heading: float) -> None:
        """Cells just ahead of a blocked agent are obstacles the cameras missed."""
        self.map.add(self.map.hits, collision_points(position, heading, self.config), amount=_COLLISION_WEIGHT)
        self.goal = None  # replan around it
        self._log("collision", position=position.tolist())

    # ------------------------------------------------------------------ frontiers and planning
    def _frontier(self, free: np.ndarray, seen: np.ndarray, occupied: np.ndarray) -> np.ndarray:
        """Labelled frontier clusters (0: none) of the window, small ones dropped."""
        cfg = self.config
        return frontier_clusters(free, seen, occupied, wall_band=5, min_size=cfg.min_frontier_size, cell_size=cfg.cell_size)

    def _frontier_near(self, goal: _Goal, frontier: np.ndarray, offset: np.ndarray, radius: float | None = None) -> bool:
        cfg = self.config
        radius = 1.5 * cfg.frontier_goal_radius if radius is None else radius
        n = int(math.ceil(radius / cfg.cell_size))
        r, c = goal.cell[0] - offset[0], goal.cell[1] - offset[1]
        patch = frontier[max(0, r - n) : r + n + 1, max(0, c - n) : c + n + 1]
        return bool(patch.any())

    def _goal_invalid(
        self, goal: _Goal, position: np.ndarray, frontier: np.ndarray, clearance: np.ndarray, offset: np.ndarray
    ) -> str | None:
        """Why the current goal must be replaced, or None."""
        cfg = self.config
        if np.linalg.norm(position - goal.point) <= cfg.reach_distance:
            return "reached"
        if not self._frontier_near(goal, frontier, offset):
            return "vanished"
        if goal.steps >= goal.budget:
            return "budget"
        # The rest of the path must stay passable (new obstacles seen, a collision).
        if not path_is_passable(self.map, goal.path[goal.progress + 1 :], clearance, offset, cfg.agent_radius):
            return "blocked"
        return None

    def _finish_goal(self, goal: _Goal, reason: str, frontier: np.ndarray, offset: np.ndarray) -> None:
        if reason == "reached":
            self.stats["goals_reached"] += 1
        if reason == "budget" or (reason == "reached" and self._frontier_near(goal, frontier, offset)):
            # Reached (or failed to reach) and the frontier is still there: it cannot be resolved from here.
            self._blacklist.append(goal.point.copy())
            self.stats["goals_blacklisted"] += 1
        self._log("goal_" + reason, goal=goal.point.tolist(), steps=goal.steps)

    def _plan(
        self, position: np.ndarray, free: np.ndarray, clearance: np.ndarray, frontier: np.ndarray, offset: np.ndarray
    ) -> _Goal | None:
        """The path to the nearest reachable frontier goal (Dijkstra from the agent), or None."""
        t0 = time.perf_counter()
        self.stats["replans"] += 1
        cfg = self.config
        n = free.shape[0]
        row, col, inside = self.map.window_index(position[None], offset, (n, n))
        if not inside[0]:
            logger.warning("FBE agent left its %.0f m map; stopping exploration", cfg.map_size)
            return None
        if not frontier.any():
            return None
        cost, passable = path_cost(clearance, cfg)
        passable &= free
        start = int(row[0] * n + col[0])
        distances, predecessors = grid_distances(cost, passable, start, cfg.cell_size)

        cand_r, cand_c, near_r, near_c = frontier_goal_cells(distances, passable, frontier, cfg.cell_size, cfg.frontier_goal_radius)
        centres = self.map.centre(cand_r + offset[0], cand_c + offset[1])
        keep = away_from(centres, position, cfg.reach_distance, self._blacklist, cfg.blacklist_radius)
        cand_r, cand_c = cand_r[keep], cand_c[keep]
        self.stats["plan_seconds"] += time.perf_counter() - t0
        if len(cand_r) == 0:
            return None
        best = int(np.argmin(distances[cand_r, cand_c]))
        goal_r, goal_c = int(cand_r[best]), int(cand_c[best])
        path = self.map.window_path(predecessors, start, goal_r * n + goal_c, offset, n, position)
        if path is None:
            return None
        distance = float(distances[goal_r, goal_c])
        frontier_point = self.map.centre(
            np.array([near_r[goal_r, goal_c] + offset[0]]), np.array([near_c[goal_r, goal_c] + offset[1]])
        )[0]
        goal = _Goal(
            cell=(goal_r + int(offset[0]), goal_c + int(offset[1])),
            point=path[-1].copy(),
            frontier_point=frontier_point,
            path=path,
            distance=distance,
            budget=int(math.ceil(cfg.goal_steps_base + cfg.goal_steps_per_metre * distance)),
        )
        self._log("goal", goal=goal.point.tolist(), distance=distance, clusters=int(len(np.unique(frontier)) - 1))
        return goal

    # ------------------------------------------------------------------ steering
    def _steer(self, position: np.ndarray, pose: RelativePose, goal: _Goal, clearance: np.ndarray, offset: np.ndarray) -> Action:
        goal.progress, rest = advance_on_path(goal.path, goal.progress, position)
        bearing = bearing_to(pose, lookahead_point(rest, self.config.lookahead))
        return steering_action(
            bearing, self._last_action, self.config, lambda: self._step_is_clear(position, pose.theta, clearance, offset)
        )

    def _step_is_clear(self, position: np.ndarray, heading: float, clearance: np.ndarray, offset: np.ndarray) -> bool:
        return probe_is_clear(self.map, forward_probe(position, heading, self.config), clearance, offset, self.config.agent_radius)

    def _face(self, pose: RelativePose, frontier: np.ndarray, offset: np.ndarray) -> int | None:
        """Turn toward ``_face_target`` (at most half a circle); None once facing it."""
        cfg = self.config
        target = self._face_target
        bearing = bearing_to(pose, target)
        max_turns = int(round(180.0 / cfg.turn_angle_deg))
        if abs(bearing) > math.radians(cfg.turn_threshold_deg) and self._face_turns < max_turns:
            self._face_turns += 1
            return int(Action.TURN_LEFT if bearing > 0 else Action.TURN_RIGHT)
        # Facing it: if its frontier is still there, it cannot be seen from here.
        row, col, _ = self.map.index(target[None])
        probe = _Goal(cell=(int(row[0]), int(col[0])), point=target, frontier_point=target, path=target[None], distance=0.0, budget=0)
        if self._frontier_near(probe, frontier, offset, radius=self.config.frontier_goal_radius):
            self._blacklist.append(self._face_goal)
            self.stats["goals_blacklisted"] += 1
        self._face_target = None
        return None

    def _should_face(self) -> bool:
        face = self.config.face_frontier
        return face if face is not None else not self._sees_all_around

    # ------------------------------------------------------------------ target
    def _target(self, obs: Mapping[str, Any]) -> str:
        if "objectgoal" not in obs:
            raise FBEInputError("observation lacks 'objectgoal': the detector needs the goal category")
        goal_id = int(np.asarray(obs["objectgoal"]).reshape(-1)[0])
        if goal_id not in self.category_names:
            raise FBEInputError(
                f"goal id {goal_id} has no name; give the agent category_names (id -> name, e.g. from env.category_table)"
            )
        return self.category_names[goal_id]

    def _start_approach(self, obs: Mapping[str, Any], target: str, detections, views) -> Generator[int, Mapping[str, Any], None]:
        """The ImagineNav agent's approach-and-stop behaviour (``approach_target``), logged here."""
        cfg = self.config
        settings = ImagineNavAgentConfig(
            approach_distance=cfg.approach_distance,
            stop_tolerance=cfg.stop_tolerance,
            max_approach_attempts=cfg.max_approach_attempts,
            turn_angle_deg=cfg.turn_angle_deg,
            record_images=False,
        )
        controller = self.approach_controller or GeometricController(
            GeometricControllerConfig(agent_radius=cfg.agent_radius, pixel_stride=cfg.pixel_stride),
            camera_spec=self.camera_spec,
        )
        return approach_target(
            obs, target, detections, views,
            config=settings, camera_spec=self.camera_spec, detector=self.detector, controller=controller, log=self._log,
        )

    def _continue_approach(self, obs: Mapping[str, Any], first: bool = False) -> int:
        assert self._approach is not None
        try:
            action = next(self._approach) if first else self._approach.send(obs)
        except StopIteration:
            action = Action.STOP
        if int(action) == Action.STOP:
            self.status = "stopped"
            self._approach = None
        return int(action)

    def _log(self, kind: str, **data: Any) -> None:
        event = {"step": self.stats["steps"], "event": kind, **data}
        self.events.append(event)
        logger.debug("%s", event)

    # ------------------------------------------------------------------ introspection
    def known_free(self, xy: np.ndarray) -> np.ndarray:
        """Whether the map holds (N, 2) (right, forward) points as seen and free."""
        return self.map.lookup(self.map.free(), xy)

    def seen(self, xy: np.ndarray) -> np.ndarray:
        """Whether the map has any evidence at (N, 2) (right, forward) points."""
        return self.map.lookup(self.map.seen(), xy)


# -- Shared frontier pieces (the FBE agent's; ``where2imagine.demonstrator`` explores with them too) --------


def close_seen_gaps(seen: np.ndarray) -> np.ndarray:
    """The seen mask with one-cell unseen gaps between far rays closed (a 3 x 3 morphological closing)."""
    return seen | _erode(_dilate(seen, 3), 3)


def frontier_clusters(
    free: np.ndarray, seen: np.ndarray, occupied: np.ndarray, *, wall_band: int, min_size: float, cell_size: float
) -> np.ndarray:
    """Labelled frontier clusters (0: none) of a window: free cells 4-adjacent to unseen cells, 8-connected.

    Unseen cells within a ``wall_band`` x ``wall_band`` square of an obstacle do not count: they are the
    unseen backs of walls, not openings. Clusters of fewer cells than ``min_size`` metres are dropped.
    """
    unknown = ~seen & ~_dilate(occupied, wall_band)
    frontier = free & _dilate_four(unknown)
    labels, count = ndimage.label(frontier, structure=_EIGHT_CONNECTED)
    if count == 0:
        return labels
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    small = sizes < max(1, int(math.ceil(min_size / cell_size)))
    small[0] = True
    labels[small[labels]] = 0
    return labels


def grid_distances(cost: np.ndarray, passable: np.ndarray, start: int, cell_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Dijkstra over ``grid_graph`` from node ``start`` (``row * cols + col``): the (rows, cols) distances
    (metres times cost; inf where unreachable) and the predecessor array for ``trace_path``."""
    distances, predecessors = dijkstra(grid_graph(cost, passable, cell_size), indices=start, return_predecessors=True)
    return distances.reshape(passable.shape), predecessors


def frontier_goal_cells(
    distances: np.ndarray, passable: np.ndarray, frontier: np.ndarray, cell_size: float, goal_radius: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Candidate frontier goals: reachable passable cells within ``goal_radius`` (metres) of a frontier.

    Returns their rows and columns, and the (rows, cols) grids of each cell's nearest frontier cell's row
    and column (a candidate belongs to the cluster nearest to it).
    """
    to_frontier, (near_r, near_c) = ndimage.distance_transform_edt(frontier == 0, return_indices=True)
    candidate = passable & np.isfinite(distances) & (to_frontier * cell_size <= goal_radius)
    cand_r, cand_c = np.nonzero(candidate)
    return cand_r, cand_c, near_r, near_c


def away_from(
    centres: np.ndarray, position: np.ndarray, reach_distance: float, blacklist: list[np.ndarray], blacklist_radius: float
) -> np.ndarray:
    """Which (N, 2) goal points are worth driving to: beyond ``reach_distance`` of ``position`` (nearer
    would be "reached" at once) and beyond ``blacklist_radius`` of every blacklisted goal."""
    keep = np.linalg.norm(centres - position, axis=1) > reach_distance
    if blacklist:
        black = np.asarray(blacklist)
        d2 = ((centres[:, None, :] - black[None, :, :]) ** 2).sum(-1)
        keep &= d2.min(axis=1) > blacklist_radius**2
    return keep


def path_is_passable(
    occupancy: OccupancyMap, points: np.ndarray, clearance: np.ndarray, offset: np.ndarray, agent_radius: float
) -> bool:
    """Whether (N, 2) path points all lie in the window (``clearance``, first cell ``offset``) at least
    ``agent_radius`` from obstacles (new obstacles seen or a collision may block a planned path)."""
    if not len(points):
        return True
    row, col, ok = occupancy.window_index(points, offset, clearance.shape)
    return bool(ok.all() and not (clearance[row, col] < agent_radius).any())


def probe_is_clear(
    occupancy: OccupancyMap, probe: np.ndarray, clearance: np.ndarray, offset: np.ndarray, agent_radius: float
) -> bool:
    """``step_is_clear`` at the probe points (the position, then points along the step) in the window;
    True when a point lies outside it (nothing known there to block the step)."""
    row, col, ok = occupancy.window_index(probe, offset, clearance.shape)
    if not ok.all():
        return True
    return step_is_clear(clearance[row, col], agent_radius)


def advance_on_path(path: np.ndarray, progress: int, position: np.ndarray) -> tuple[int, np.ndarray]:
    """The new progress along a (K, 2) path (the index of its point nearest ``position`` from ``progress``
    on, never going back) and the path still ahead, starting at ``position``."""
    progress += int(np.argmin(np.linalg.norm(path[progress:] - position, axis=1)))
    rest = np.vstack([position, path[progress + 1 :]]) if progress + 1 < len(path) else np.vstack([position, path[-1]])
    return progress, rest


def _dilate(mask: np.ndarray, size: int) -> np.ndarray:
    """Binary dilation by a size x size square (separable max filter: faster than binary_dilation)."""
    return ndimage.maximum_filter(mask.view(np.uint8), size=size, mode="constant", cval=0).view(bool)


def _erode(mask: np.ndarray, size: int) -> np.ndarray:
    """Binary erosion by a size x size square; outside the array counts as set (no border loss)."""
    return ndimage.minimum_filter(mask.view(np.uint8), size=size, mode="constant", cval=1).view(bool)


def _dilate_four(mask: np.ndarray) -> np.ndarray:
    """The mask and its 4-neighbours (a binary dilation by the 4-connected cross, without its overhead)."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out


def _rig_sees_all_around(spec: CameraSpec) -> bool:
    """Whether the rig's horizontal fields of view together cover the full circle."""
    hfov = math.radians(spec.intrinsics.hfov_deg)
    headings = sorted(h % (2 * math.pi) for h in spec.rig_headings)
    gaps = [b - a for a, b in zip(headings, headings[1:])] + [headings[0] + 2 * math.pi - headings[-1]]
    return max(gaps) <= hfov + 1e-6


# -- building from options (compose registry entry) --
def build_fbe_agent(options: Mapping[str, Any], ctx: BuildContext) -> FrontierExplorationAgent:
    """The ``fbe`` agent: ``options`` are :class:`FBEAgentConfig` fields; the run's detector, if it
    names one, recognises the target (else the agent explores only)."""
    names = {v: k for k, v in ctx.category_table.items()}
    return FrontierExplorationAgent(
        config_of(FBEAgentConfig, options), ctx.camera_spec, detector=ctx.parts.get("detector"), category_names=names
    )
