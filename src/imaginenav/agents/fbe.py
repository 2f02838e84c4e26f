"""Frontier-based exploration (FBE; Yamauchi, "A frontier-based approach for autonomous exploration",
CIRA 1997): the paper's table 1 baseline row "FBE".

The agent keeps a 2D occupancy map of the episode frame built from depth alone, and repeatedly drives to
the nearest *frontier*, the boundary between seen free space and unseen space:

1. **Map.** Depth from the cameras the agent reads (``sensing``: 'rig', every rig camera on every
   step, the FBE baseline as it always ran; 'forward', the sensing contract every other method
   has: the forward camera on every step and the whole rig when it chooses a new frontier goal) is back-projected (``mapping.evidence``'s
   per-column evidence: points in a height band above the floor are obstacle hits, each
   image column's ray is free up to its nearest hit or its farthest point). A cell is occupied when
   its hits outweigh half its free sightings; it is *known* once seen at all. Small unseen holes
   between far rays are closed morphologically. The agent's footprint is free. A forward move that
   did not move the agent (a collision) marks the cells just ahead as occupied for good
   (``MapGridConfig.collision_weight``, 10,000 sightings).
2. **Frontiers.** Known free cells 4-adjacent to unknown cells (unknown cells hugging an obstacle do
   not count: they are the unseen backs of walls), 8-connected clusters from ``scipy.ndimage.label``,
   clusters shorter than ``min_frontier_size`` dropped.
3. **Nearest frontier.** Dijkstra from the agent over known free cells inflated by the agent radius
   (``mapping.planning``'s cost model and grid graph, the geometric controller's too). A cluster's goal is its nearest reachable
   passable cell within ``frontier_goal_radius``; the cluster with the nearest goal wins.
4. **Driving.** Turn toward the path point ``lookahead`` ahead when the heading error exceeds
   ``turn_threshold_deg``, else move forward 0.25 m. Replan when the goal is reached, its frontier
   vanished, the path got blocked, or the goal's step budget ran out; a goal reached while its frontier
   remains (or given up on) is blacklisted.
5. **Target.** With a detector, every view the agent reads is checked; once the target is detected, exploration
   stops and the agent approaches it exactly as the ImagineNav agent does (``approach_target``: stand
   ``approach_distance`` from the target's observed surface points, face it, STOP). Without one (or
   when no reachable frontier remains) it STOPs once everything reachable is explored.

The map is a ``mapping.OccupancyGrid``: (right, forward) metres in the episode frame, row index along
forward, column along right.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Generator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from imaginenav.agents.imaginenav import ImagineNavAgentConfig, approach_target
from imaginenav.controllers.geometric import GeometricController, GeometricControllerConfig, controller_grid_config
from imaginenav.core.body import TURN_ANGLE_DEG
from imaginenav.core.build import BuildContext, config_of
from imaginenav.core.errors import InputError
from imaginenav.core.geometry import RelativePose
from imaginenav.core.observations import CameraSpec, agent_pose, check_sensing, views_from_observations
from imaginenav.core.types import Action, CycleRecord
from imaginenav.mapping.config import MapGridConfig, PathCostConfig, SteeringConfig, config_from
from imaginenav.mapping.evidence import DepthInputError, rig_depth_evidence
from imaginenav.mapping.frontiers import (
    FrontierGoal,
    MapWindow,
    frontier_goal_candidates,
    frontier_near,
    frontier_window,
    goal_invalid,
    window_probe_is_clear,
)
from imaginenav.mapping.grid import OccupancyGrid
from imaginenav.mapping.planning import grid_path, path_cost
from imaginenav.mapping.steering import (
    advance_on_path,
    bearing_to,
    collision_points,
    forward_probe,
    forward_step_blocked,
    steer_on_path,
)

__all__ = ["FBEAgentConfig", "FrontierExplorationAgent", "FBEInputError"]

logger = logging.getLogger(__name__)

_WALL_BAND = 5
"""Unseen cells within a 5 x 5 cell square of an obstacle are the unseen backs of walls, not frontiers."""


class FBEInputError(InputError, ValueError):
    """Observations or settings the FBE agent cannot use (no gps/compass/depth, wrong shapes, no target name)."""


def fbe_grid_config() -> MapGridConfig:
    """FBE's default map: every 4th depth pixel (64 x 64 of a 256 x 256 view); a collision's cells
    stay occupied for good (weight 10,000)."""
    return MapGridConfig(pixel_stride=4)


def fbe_approach_config() -> ImagineNavAgentConfig:
    """The ImagineNav agent's approach settings, without keeping images."""
    return ImagineNavAgentConfig(record_images=False)


@dataclass
class FBEAgentConfig:
    """Settings of the frontier-based exploration agent; its map, path costs and steering are
    ``mapping``'s, its approach to a detected target the ImagineNav agent's (each given as a config,
    or as a mapping of the fields to change)."""

    grid: MapGridConfig = field(default_factory=fbe_grid_config)
    """The occupancy map's cells, body radius, obstacle band, depth stride (4) and collision weight."""
    costs: PathCostConfig = field(default_factory=PathCostConfig)
    """Path costs near obstacles."""
    steering: SteeringConfig = field(default_factory=SteeringConfig)
    """Reaching a goal, lookahead, turning, the step probe and the collision test."""
    approach: ImagineNavAgentConfig = field(default_factory=fbe_approach_config)
    """With a detector: the approach to the target (``approach_distance``, ``stop_tolerance``,
    ``max_approach_attempts``, ``min_waypoint_distance`` of ``agents.imaginenav.approach_target``);
    its ``turn_angle_deg`` and ``sensing`` are this config's, its other fields are unused."""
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
    turn_angle_deg: float = TURN_ANGLE_DEG
    """The env's turn angle, degrees."""
    initial_spin: bool | None = None
    """Turn a full circle before exploring; None: only when the rig's cameras do not see all around."""
    face_frontier: bool | None = None
    """On reaching a goal whose frontier remains, turn to look at it before moving on; None: only when
    the rig does not see all around."""
    stop_when_explored: bool = True
    """STOP when no reachable frontier remains (False: turn in place until the env's step limit)."""
    sensing: str = "rig"
    """'rig': every camera on every step (FBE as it always ran: the ``fbe`` method); 'forward': the
    forward camera each step and the whole rig (a panorama) when choosing a new frontier goal, the
    contract every other method reads by (the ``fbe-forward`` method)."""

    def __post_init__(self) -> None:
        check_sensing(self.sensing, "FBEAgentConfig")
        self.grid = config_from(self.grid, fbe_grid_config)
        self.costs = config_from(self.costs, PathCostConfig)
        self.steering = config_from(self.steering, SteeringConfig)
        self.approach = config_from(self.approach, fbe_approach_config)


@dataclass(kw_only=True)
class _FBEGoal(FrontierGoal):
    """A frontier goal, with the frontier point to look at on arrival."""

    frontier_point: np.ndarray
    """The frontier cell nearest to the goal, (right, forward) metres."""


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
        if cfg.grid.pixel_stride < 1:
            raise FBEInputError(f"pixel_stride must be >= 1, got {cfg.grid.pixel_stride}")
        if cfg.grid.cell_size <= 0 or cfg.map_size <= 4 * cfg.grid.cell_size:
            raise FBEInputError(f"cell_size {cfg.grid.cell_size} and map_size {cfg.map_size} make no map")
        self.camera_spec = camera_spec
        self.detector = detector
        self.approach_controller = approach_controller
        self.category_names = {int(k): str(v) for k, v in (category_names or {}).items()}
        self._sees_all_around = _rig_sees_all_around(camera_spec)
        self.map = OccupancyGrid(cfg.map_size, cfg.grid.cell_size)
        self.history: list[CycleRecord] = []
        """Always empty: FBE has no planning cycles (it is ``RecordsHistory`` for its events)."""
        self.events: list[dict[str, Any]] = []
        self.stats: dict[str, Any] = {}
        self.status = "exploring"
        """'exploring', 'approaching' (target seen), 'explored' (no frontier left) or 'stopped'."""
        self.goal: _FBEGoal | None = None
        self.trajectory: list[np.ndarray] = []
        """The agent's (right, forward) positions, one per ``act``."""
        self.reset()

    # ------------------------------------------------------------------ habitat Agent API
    def reset(self) -> None:
        cfg = self.config
        self.map = OccupancyGrid(cfg.map_size, cfg.grid.cell_size)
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
        self._obs: Mapping[str, Any] = {}
        """This step's observation (read again when a panorama is due mid-step)."""
        self._panorama_read = False
        """Whether this step's observation has been read on every camera."""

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
        if forward_step_blocked(self._last_action, self._last_position, position, cfg.steering.collision_min_motion):
            self.stats["collisions"] += 1
            self._mark_collision(position, pose.theta)
        self._last_position = position
        # A panorama before choosing a goal (the first step, or after a collision dropped the goal).
        panorama = cfg.sensing == "rig" or (self.goal is None and self.status == "exploring" and self._spin_left == 0)
        self._obs, self._panorama_read = obs, panorama
        self._integrate(obs, pose, position, None if panorama else 1)

        if self.status == "stopped":
            return Action.STOP
        if self._approach is not None:
            return self._continue_approach(obs)
        action = self._detect(obs, None if panorama else 1)
        if action is not None:
            return action
        if self.status == "explored":
            return self._explored_action()
        if self._spin_left > 0:
            self._spin_left -= 1
            return Action.TURN_LEFT
        return self._explore(pose, position)

    def _detect(self, obs: Mapping[str, Any], cameras: int | None) -> int | None:
        """Look for the target in the first ``cameras`` views (None: all); on a detection, start the approach."""
        if self.detector is None:
            return None
        target = self._target(obs)
        views = views_from_observations(obs, self.camera_spec, cameras)
        detections = self.detector.detect(target, views)
        if not detections:
            return None
        self.status = "approaching"
        self._approach = self._start_approach(obs, target, detections, views)
        return self._continue_approach(obs, first=True)

    def _read_panorama(self, pose: RelativePose, position: np.ndarray) -> int | None:
        """Read the whole rig (with forward sensing, before choosing a new goal); the approach's first
        action when the target is in it."""
        self._panorama_read = True
        self._integrate(self._obs, pose, position, None)
        return self._detect(self._obs, None)

    def _explore(self, pose: RelativePose, position: np.ndarray) -> int:
        cfg = self.config
        window = self._frontier_window()

        goal = self.goal
        if self._face_target is not None:
            action = self._face(pose, window)
            if action is not None:
                return action
        if goal is not None:
            reason = goal_invalid(
                goal,
                self.map,
                window,
                position,
                reach_distance=cfg.steering.reach_distance,
                frontier_radius=1.5 * cfg.frontier_goal_radius,
                agent_radius=cfg.grid.agent_radius,
            )
            if reason is not None:
                self.goal = None
                if reason == "reached" and self._should_face() and self._frontier_near(goal.cell, window):
                    # Look at the frontier before giving up on it: one camera may not have seen it yet.
                    self.stats["goals_reached"] += 1
                    self._log("goal_reached", goal=goal.point.tolist(), steps=goal.steps, facing=True)
                    self._face_target = goal.frontier_point
                    self._face_goal = goal.point.copy()
                    self._face_turns = 0
                    action = self._face(pose, window)
                    if action is not None:
                        return action
                else:
                    self._finish_goal(goal, reason, window)
                goal = None
        if goal is None:
            if not self._panorama_read:
                # Forward sensing: look all around before choosing the next goal.
                action = self._read_panorama(pose, position)
                if action is not None:
                    return action
                window = self._frontier_window()
            goal = self.goal = self._plan(position, window)
            if goal is None:
                self.status = "explored"
                self._log("explored", coverage_cells=int(np.count_nonzero(window.seen)))
                return self._explored_action()
        goal.steps += 1
        return int(self._steer(position, pose, goal, window))

    def _frontier_window(self) -> MapWindow:
        """The map's window around everything seen, with its frontiers, as this config asks."""
        cfg = self.config
        return frontier_window(
            self.map, margin=1.0, close_holes=cfg.close_holes, wall_band=_WALL_BAND, min_frontier_size=cfg.min_frontier_size
        )

    def _explored_action(self) -> int:
        if self.config.stop_when_explored:
            self.status = "stopped"
            return Action.STOP
        return Action.TURN_LEFT

    # ------------------------------------------------------------------ map
    def _integrate(self, obs: Mapping[str, Any], pose: RelativePose, position: np.ndarray, cameras: int | None) -> None:
        """Add the depth evidence of the first ``cameras`` rig cameras (None: every one)."""
        cfg = self.config
        try:
            hits_xy, free_xy = rig_depth_evidence(obs, pose, self.camera_spec, cfg.grid, cameras=cameras)
        except DepthInputError as error:
            raise FBEInputError(str(error)) from None
        self.map.add_step_evidence(hits_xy, free_xy, position, cfg.grid.agent_radius)

    def _mark_collision(self, position: np.ndarray, heading: float) -> None:
        """Cells just ahead of a blocked agent are obstacles the cameras missed."""
        grid = self.config.grid
        points = collision_points(position, heading, agent_radius=grid.agent_radius, cell_size=grid.cell_size)
        self.map.mark_collision(points, grid.collision_weight)
        self.goal = None  # replan around it
        self._log("collision", position=position.tolist())

    # ------------------------------------------------------------------ frontiers and planning
    def _frontier_near(self, cell: tuple[int, int], window: MapWindow, radius: float | None = None) -> bool:
        cfg = self.config
        radius = 1.5 * cfg.frontier_goal_radius if radius is None else radius
        return frontier_near(window.frontier, cell, window.offset, radius, cfg.grid.cell_size)

    def _finish_goal(self, goal: _FBEGoal, reason: str, window: MapWindow) -> None:
        if reason == "reached":
            self.stats["goals_reached"] += 1
        if reason == "budget" or (reason == "reached" and self._frontier_near(goal.cell, window)):
            # Reached (or failed to reach) and the frontier is still there: it cannot be resolved from here.
            self._blacklist.append(goal.point.copy())
            self.stats["goals_blacklisted"] += 1
        self._log("goal_" + reason, goal=goal.point.tolist(), steps=goal.steps)

    def _plan(self, position: np.ndarray, window: MapWindow) -> _FBEGoal | None:
        """The path to the nearest reachable frontier goal (Dijkstra from the agent), or None."""
        t0 = time.perf_counter()
        self.stats["replans"] += 1
        cfg = self.config
        n = window.free.shape[0]
        offset = window.offset
        row, col, inside = self.map.window_index(position[None], offset, (n, n))
        if not inside[0]:
            logger.warning("FBE agent left its %.0f m map; stopping exploration", cfg.map_size)
            return None
        if not window.frontier.any():
            return None
        cost, passable = path_cost(window.clearance, cfg.grid.agent_radius, cfg.costs)
        passable &= window.free
        candidates = frontier_goal_candidates(
            self.map,
            window,
            (row[0], col[0]),
            cost,
            passable,
            goal_radius=cfg.frontier_goal_radius,
            position=position,
            reach_distance=cfg.steering.reach_distance,
            blacklist=self._blacklist,
            blacklist_radius=cfg.blacklist_radius,
        )
        cand_r, cand_c, distances = candidates.rows, candidates.cols, candidates.distances
        self.stats["plan_seconds"] += time.perf_counter() - t0
        if len(cand_r) == 0:
            return None
        best = int(np.argmin(distances[cand_r, cand_c]))
        goal_r, goal_c = int(cand_r[best]), int(cand_c[best])
        path = grid_path(self.map, candidates.predecessors, candidates.start, goal_r * n + goal_c, offset, n, position)
        if path is None:
            return None
        distance = float(distances[goal_r, goal_c])
        frontier_point = self.map.centre(
            np.array([candidates.nearest_rows[goal_r, goal_c] + offset[0]]),
            np.array([candidates.nearest_cols[goal_r, goal_c] + offset[1]]),
        )[0]
        goal = _FBEGoal(
            cell=(goal_r + int(offset[0]), goal_c + int(offset[1])),
            point=path[-1].copy(),
            frontier_point=frontier_point,
            path=path,
            distance=distance,
            budget=int(math.ceil(cfg.goal_steps_base + cfg.goal_steps_per_metre * distance)),
        )
        self._log("goal", goal=goal.point.tolist(), distance=distance, clusters=int(len(np.unique(window.frontier)) - 1))
        return goal

    # ------------------------------------------------------------------ steering
    def _steer(self, position: np.ndarray, pose: RelativePose, goal: _FBEGoal, window: MapWindow) -> int:
        cfg = self.config
        goal.progress, rest = advance_on_path(goal.path, goal.progress, position)
        return steer_on_path(
            pose,
            rest,
            self._last_action,
            cfg.steering,
            lambda: window_probe_is_clear(
                self.map,
                window,
                forward_probe(position, pose.theta, cell_size=cfg.grid.cell_size, step=cfg.steering.forward_step),
                cfg.grid.agent_radius,
            ),
        )

    def _face(self, pose: RelativePose, window: MapWindow) -> int | None:
        """Turn toward ``_face_target`` (at most half a circle); None once facing it."""
        cfg = self.config
        target = self._face_target
        assert target is not None
        bearing = bearing_to(pose, target)
        max_turns = int(round(180.0 / cfg.turn_angle_deg))
        if abs(bearing) > math.radians(cfg.steering.turn_threshold_deg) and self._face_turns < max_turns:
            self._face_turns += 1
            return int(Action.TURN_LEFT if bearing > 0 else Action.TURN_RIGHT)
        # Facing it: if its frontier is still there, it cannot be seen from here.
        row, col, _ = self.map.index(target[None])
        if self._frontier_near((int(row[0]), int(col[0])), window, radius=cfg.frontier_goal_radius):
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

    def _start_approach(self, obs: Mapping[str, Any], target: str, detections, views) -> Generator[int, Mapping[str, Any], Any]:
        """The ImagineNav agent's approach-and-stop behaviour (``approach_target``), logged here."""
        cfg = self.config
        # The approach reads the cameras as the agent does (its sensing, not the approach config's).
        settings = dataclasses.replace(cfg.approach, turn_angle_deg=cfg.turn_angle_deg, sensing=cfg.sensing)
        controller = self.approach_controller or GeometricController(
            GeometricControllerConfig(
                grid=dataclasses.replace(
                    controller_grid_config(), agent_radius=cfg.grid.agent_radius, pixel_stride=cfg.grid.pixel_stride
                ),
                sensing=cfg.sensing,
            ),
            camera_spec=self.camera_spec,
        )
        return approach_target(
            obs,
            target,
            detections,
            views,
            config=settings,
            camera_spec=self.camera_spec,
            detector=self.detector,
            controller=controller,
            log=self._log,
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
