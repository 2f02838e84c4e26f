"""The human-like ObjectNav demonstrator: an agent that moves as Habitat-Web's people did.

Habitat-Web's demonstrations (Ramrakhya et al., CVPR 2022) are people tele-operating the agent
with the four ObjectNav actions. They do not walk the shortest path: they look around first, walk
through doorways toward open, unseen space, pause now and then (there is no no-op action, so a pause
is a turn away and back), glance around on entering a room, steer loosely, and walk straight to the
target once they see it. Where2Imagine learns where they go next, so the demonstrations of the
built-in world have to move that way, not like a planner.

:class:`HumanLikeDemonstrator` does, in this order of priority each step:

1. **Target in view** (the goal category in the ``category`` channel of its own observation, within
   the depth range, at least ``min_target_pixels``): from then on it walks the shortest path to the
   view points of the instance(s) it sees, as a person walks to what they see (this phase, and only
   it, uses the house's navigable grid and goal view points), with an occasional glance aside, and
   calls STOP on arrival.
2. **Scripted turns** queued by the behaviours below (the start look-around, pauses, room glances).
3. **Exploration** from what it has observed only: an occupancy map of the episode frame built from
   its depth and odometry (gps + compass) with ``mapping.OccupancyGrid`` and ``mapping.evidence``,
   frontiers (seen free cells next to unseen ones; ``mapping.frontiers``, as the FBE agent's) and
   paths (``mapping.planning``), and a *human* choice of frontier: a random draw
   (seeded) weighted by ``exp(utility / temperature)`` where the utility rewards long frontiers,
   unseen area behind them, door-like openings (a 0.5-1.6 m frontier with obstacles at both ends),
   distance from where it has already been (unexplored rooms) and being ahead, and charges the
   walking distance, so it is not the nearest cell. It walks to the chosen opening's middle with a
   heading tolerance drawn per goal (imperfect steering).

Behaviours: at the start a full turn (``full_turn_probability``) or a partial one; a pause-as-turn
with ``pause_probability`` per step; a short look to one side and the other on entering a room
(detected from its own map: free width across its heading narrow, then wide within a few steps); a
turn away after repeated collisions. Everything random comes from one generator seeded by the
run's seed and the episode (:func:`episode_rng`), so a demonstration is reproducible.

Running it over a split and writing the episodes is :mod:`imaginenav.training.recording`.
"""

from __future__ import annotations

import math
import zlib
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage

from imaginenav.core.body import FORWARD_STEP
from imaginenav.core.errors import InputError
from imaginenav.core.geometry import RelativePose
from imaginenav.core.observations import CameraSpec, agent_pose
from imaginenav.core.types import Action
from imaginenav.mapping.config import MapGridConfig, PathCostConfig, config_from
from imaginenav.mapping.evidence import DepthInputError, rig_depth_evidence
from imaginenav.mapping.frontiers import FrontierGoal, MapWindow, frontier_goal_candidates, frontier_window, goal_invalid
from imaginenav.mapping.grid import OccupancyGrid
from imaginenav.mapping.planning import grid_path, path_cost
from imaginenav.mapping.steering import (
    advance_on_path,
    bearing_to,
    collision_points,
    forward_probe,
    forward_step_blocked,
    lookahead_point,
    probe_is_clear,
    turn_toward,
    undoes_turn,
)

__all__ = [
    "DemonstratorConfig",
    "DemonstratorError",
    "HumanLikeDemonstrator",
    "demonstrator_path_costs",
    "episode_rng",
]

_GOAL_CHECKS = ("reached", "budget", "vanished", "blocked")
"""A goal's checks in the demonstrator's order (a goal out of steps is blacklisted even if its frontier went)."""


class DemonstratorError(InputError, RuntimeError):
    """A split or a setting the demonstrator cannot work with."""


def demonstrator_path_costs() -> PathCostConfig:
    """A person's path costs: 2 extra per metre within 0.25 m of an obstacle, falling to none at
    0.45 m; no heavier inflation nearer walls than that (doorways are walked through, not avoided)."""
    return PathCostConfig(clearance_margin=0.07, soft_clearance=0.45, inflation_cost=2.0, soft_cost=2.0)


@dataclass
class DemonstratorConfig:
    """How the human-like demonstrator behaves (see the module docstring)."""

    # -- its own map --------------------------------------------------------------------------
    grid: MapGridConfig = field(default_factory=MapGridConfig)
    """Its occupancy map (``mapping``): cells, body radius, obstacle band, depth stride, collision weight."""
    costs: PathCostConfig = field(default_factory=demonstrator_path_costs)
    """Path costs near obstacles."""
    map_size: float = 40.0
    """Side of the square map centred on the start, metres."""
    # -- looking around at the start ----------------------------------------------------------
    full_turn_probability: float = 0.6
    """Chance the demonstration starts with a full turn in place (else a partial one)."""
    partial_turn_range: tuple[int, int] = (2, 7)
    """Turns of a partial look-around at the start (inclusive range)."""
    # -- choosing where to go -----------------------------------------------------------------
    min_frontier_size: float = 0.4
    """Frontier clusters shorter than this (metres) are ignored."""
    frontier_goal_radius: float = 0.6
    """A frontier's goal is a passable cell within this of it, metres."""
    openness_radius: float = 1.5
    """Unseen area is counted within this of a frontier's middle, metres."""
    size_weight: float = 1.0
    """Utility per log(1 + frontier length in metres)."""
    openness_weight: float = 1.0
    """Utility per log(1 + unseen square metres behind the frontier)."""
    door_weight: float = 1.0
    """Utility of a door-like frontier (an opening with obstacles at both ends)."""
    door_width_range: tuple[float, float] = (0.5, 1.6)
    """Length of a door-like frontier, metres."""
    novelty_weight: float = 1.0
    """Utility of a frontier 4 m or more from everywhere it has been (linear below)."""
    forward_weight: float = 2.5
    """Utility per cosine of the frontier's bearing (ahead preferred: people keep their direction)."""
    distance_weight: float = 0.8
    """Utility charged per log(1 + walking distance in metres)."""
    temperature: float = 0.5
    """Softness of the frontier draw (0: always the best utility)."""
    # -- walking ------------------------------------------------------------------------------
    reach_distance: float = 0.35
    """A frontier goal counts as reached within this, metres."""
    lookahead: float = 0.9
    """Steer to the path point this far ahead, metres."""
    heading_tolerance_deg: tuple[float, float] = (16.0, 32.0)
    """Heading error accepted before turning, drawn per goal from this range (imperfect steering)."""
    goal_steps_base: int = 25
    """Step budget of a frontier goal: this many steps plus ..."""
    goal_steps_per_metre: float = 8.0
    """... this many per metre of walking distance."""
    collision_min_motion: float = 0.05
    """A forward move shorter than this was a collision, metres."""
    collisions_before_turning_away: int = 2
    """After this many collisions in a row, turn away and choose again."""
    give_up_turns: int = 12
    """With no reachable frontier, turn in place this many steps before giving up (STOP)."""
    careful_clearance: float = 0.45
    """Nearer than this to an obstacle (a doorway), it steers carefully: heading tolerance 15 degrees."""
    # -- hesitations --------------------------------------------------------------------------
    pause_probability: float = 0.012
    """Chance per exploring step of a pause: a turn away and back (sometimes two)."""
    room_look_probability: float = 0.4
    """Chance of a short look around on entering a room."""
    narrow_width: float = 1.5
    """Free width across the heading below which it is in a doorway or corridor, metres."""
    wide_width: float = 2.6
    """Free width above which it is in a room, metres."""
    room_entry_window: int = 5
    """A room is entered when wide within this many steps of being narrow."""
    room_look_cooldown: int = 25
    """Steps between two room look-arounds at least."""
    look_on_arrival_probability: float = 0.12
    """Chance of a glance (one or two turns and back) on reaching a frontier goal."""
    # -- the target ---------------------------------------------------------------------------
    min_target_pixels: int = 20
    """Target pixels (in depth range) needed to count the target as seen."""
    min_target_fraction: float = 0.0015
    """... and at least this fraction of the image."""
    approach_pause_probability: float = 0.006
    """Chance per approaching step of a glance aside and back."""
    success_distance: float = 0.1
    """The follower walks until this close (geodesic) to a view point (habitat's success distance)."""

    def __post_init__(self) -> None:
        self.grid = config_from(self.grid, MapGridConfig)
        self.costs = config_from(self.costs, demonstrator_path_costs)
        cell_size = self.grid.cell_size
        if cell_size <= 0 or self.map_size <= 20 * cell_size:
            raise DemonstratorError(f"cell_size {cell_size} and map_size {self.map_size} make no map")
        if self.grid.pixel_stride < 1:
            raise DemonstratorError(f"pixel_stride must be >= 1, got {self.grid.pixel_stride}")
        if self.temperature < 0:
            raise DemonstratorError(f"temperature must be >= 0, got {self.temperature}")
        lo, hi = self.partial_turn_range
        if not 0 <= lo <= hi:
            raise DemonstratorError(f"partial_turn_range must be 0 <= lo <= hi, got {self.partial_turn_range}")


def episode_rng(seed: int, scene_id: str, episode_id: str) -> np.random.Generator:
    """The generator of one demonstration: the same for the same seed and episode, whatever the order."""
    return np.random.default_rng([int(seed), zlib.crc32(f"{scene_id}|{episode_id}".encode())])


@dataclass(kw_only=True)
class _WalkGoal(FrontierGoal):
    """The frontier goal being walked to, with its heading tolerance."""

    tolerance: float
    """Heading error (radians) accepted before turning."""


class HumanLikeDemonstrator:
    """An ObjectNav agent that moves like a Habitat-Web human (``reset(rng)``, ``act(obs) -> action``).

    It needs the env only for the target phase (goal view points and the navigable grid, once the
    target is in view; see the module docstring) and its ``camera_spec``/``category_table``.
    """

    def __init__(self, env: Any, config: DemonstratorConfig | None = None) -> None:
        self.env = env
        self.config = config or DemonstratorConfig()
        self.camera_spec: CameraSpec = env.camera_spec
        if len(self.camera_spec.rig_headings) != 1:
            raise DemonstratorError("the demonstrator drives one camera, as Habitat-Web's people did; use a one-camera rig")
        self.reset(np.random.default_rng(0))

    # ------------------------------------------------------------------ agent API
    def reset(self, rng: np.random.Generator) -> None:
        cfg = self.config
        self.rng = rng
        self.map = OccupancyGrid(cfg.map_size, cfg.grid.cell_size)
        self.phase = "looking"
        """'looking' (start look-around), 'exploring', 'approaching' (target seen), 'stopped'."""
        self.events: list[dict[str, Any]] = []
        self.steps = 0
        self.goal: _WalkGoal | None = None
        self.visited: list[np.ndarray] = []
        self._queue: deque[int] = deque()
        self._last_action: int | None = None
        self._last_position: np.ndarray | None = None
        self._collision_run = 0
        self._no_goal_steps = 0
        self._approach_stuck = 0
        self._blocked_turns = 0
        self._blocked_turn = int(Action.TURN_LEFT)
        self._last_narrow = -(10**6)
        self._last_room_look = -(10**6)
        self._follower = None
        self._field: np.ndarray | None = None
        self._blacklist: list[np.ndarray] = []
        turns = int(round(360.0 / self._turn_deg()))
        if rng.random() < cfg.full_turn_probability:
            count = turns
        else:
            count = int(rng.integers(cfg.partial_turn_range[0], cfg.partial_turn_range[1] + 1))
        direction = int(Action.TURN_LEFT) if rng.random() < 0.5 else int(Action.TURN_RIGHT)
        self._queue.extend([direction] * count)
        self._log("look_around", turns=count)

    def act(self, obs: Mapping[str, Any]) -> int:
        action = int(self._act(obs))
        self._last_action = action
        self.steps += 1
        return action

    # ------------------------------------------------------------------ one step
    def _act(self, obs: Mapping[str, Any]) -> int:
        cfg = self.config
        pose = agent_pose(obs)
        position = np.array([pose.dx, pose.dy])
        self.visited.append(position)
        blocked = forward_step_blocked(self._last_action, self._last_position, position, cfg.collision_min_motion)
        if blocked:
            self._collision(position, pose.theta)
        elif blocked is not None:
            self._collision_run = 0
        self._last_position = position
        self._integrate(obs, pose, position)

        if self.phase == "stopped":
            return Action.STOP
        if self.phase != "approaching":
            instances = self._target_seen(obs)
            if instances is not None:
                # From here on it may walk as a person walks to what they see: the layout is allowed.
                self.phase = "approaching"
                self._queue.clear()
                self.goal = None
                self._start_approach(instances)
        if self.phase == "approaching":
            return self._approach()
        if self._queue:
            return self._queue.popleft()
        self.phase = "exploring"
        return self._explore(pose, position)

    # ------------------------------------------------------------------ target
    def _target_seen(self, obs: Mapping[str, Any]) -> list[int] | None:
        """The instance ids of the target seen in this observation (maybe none known), or None if unseen."""
        cfg = self.config
        if "category" not in obs or "objectgoal" not in obs:
            raise DemonstratorError(
                "the demonstrator needs the 'category' and 'objectgoal' observations (BuiltinEnvConfig.semantic)"
            )
        goal_id = int(np.asarray(obs["objectgoal"]).reshape(-1)[0])
        category = np.asarray(obs["category"]).reshape(np.asarray(obs["category"]).shape[:2])
        depth = np.asarray(obs["depth"], dtype=np.float32).reshape(category.shape)
        mask = (category == goal_id) & (depth < self.camera_spec.max_depth - 1e-4)
        needed = max(cfg.min_target_pixels, int(math.ceil(cfg.min_target_fraction * mask.size)))
        count = int(np.count_nonzero(mask))
        if count < needed:
            return None
        instances: list[int] = []
        if "semantic" in obs:
            semantic = np.asarray(obs["semantic"]).reshape(category.shape)
            ids, counts = np.unique(semantic[mask], return_counts=True)
            instances = [int(i) for i, c in zip(ids, counts) if c >= cfg.min_target_pixels]
        self._log("target_seen", pixels=count, instances=instances)
        return instances

    def _start_approach(self, instances: Sequence[int]) -> None:
        """The follower and the field to the view points of the goals it sees (else all goals)."""
        from imaginenav.world.navgrid import ShortestPathFollower

        env, cfg = self.env, self.config
        sim = env.sim_config
        episode = env.current_episode
        grid = env.scene.grid
        goals = env.dataset.goals_for(episode.scene_id, episode.object_category)
        seen = [g for g in goals if int(g.object_id) in set(instances)] if instances else []
        points = np.concatenate([g.view_point_positions() for g in (seen or goals)])
        self._field = grid.distance_field(points) if seen else env.scene.goal_distance_field(env.dataset, episode.object_category)
        self._follower = ShortestPathFollower(
            grid, goal_radius=cfg.success_distance, forward_step=sim.forward_step, turn_angle=math.radians(sim.turn_angle_deg)
        )

    def _approach(self) -> int:
        cfg, env = self.config, self.env
        if self._queue:
            return self._queue.popleft()
        state = env.agent_state
        action = self._follower.get_next_action(state.position, state.yaw, self._field)
        if action is None:
            # The seen instance's view points are out of reach from here: any goal of the category.
            field = env.scene.goal_distance_field(env.dataset, env.current_episode.object_category)
            if field is not self._field:
                self._field = field
                self._follower.reset()
                action = self._follower.get_next_action(state.position, state.yaw, field)
        if action is None:
            # Wedged against something where no move makes clean progress (habitat's
            # GreedyFollowerError): step out the way that moves it, as a person backs off a corner.
            self._approach_stuck += 1
            escape = self._unwedge(state.position, state.yaw, self._field)
            if escape and self._approach_stuck <= 6:
                self._queue.extend(escape[1:])
                self._follower.reset()
                self._log("unwedge", actions=len(escape))
                return escape[0]
        if action is None or int(action) == Action.STOP:
            self.phase = "stopped"
            self._log("stop", reached=action is not None)
            return Action.STOP
        self._approach_stuck = 0
        if int(action) == Action.MOVE_FORWARD and self.rng.random() < cfg.approach_pause_probability:
            turn = self._random_turn()
            self._queue.extend([self._opposite(turn)])
            self._log("glance")
            return turn
        return int(action)

    def _unwedge(self, position: np.ndarray, yaw: float, field: np.ndarray) -> list[int] | None:
        """Turns and a forward step along the heading whose step moves it most toward the goal."""
        grid, sim = self.env.scene.grid, self.env.sim_config
        turn = math.radians(sim.turn_angle_deg)
        count = int(round(2 * math.pi / turn))
        here = grid.field_value(field, position)
        best, best_score = None, -math.inf
        for k in range(count):
            heading = yaw + k * turn
            forward = np.array([-math.sin(heading), 0.0, -math.cos(heading)])
            new, _ = grid.try_step(position, position + sim.forward_step * forward, sim.allow_sliding)
            moved = float(np.linalg.norm(np.asarray(new) - position))
            if moved < 0.02:
                continue
            after = grid.field_value(field, new)
            score = (here - after if np.isfinite(after) else -10.0) + 0.5 * moved
            if score > best_score:
                best, best_score = k, score
        if best is None:
            return None
        turns = [int(Action.TURN_LEFT)] * best if best <= count // 2 else [int(Action.TURN_RIGHT)] * (count - best)
        return turns + [int(Action.MOVE_FORWARD)]

    # ------------------------------------------------------------------ map
    def _integrate(self, obs: Mapping[str, Any], pose: RelativePose, position: np.ndarray) -> None:
        grid = self.config.grid
        try:
            hits, free = rig_depth_evidence(obs, pose, self.camera_spec, grid)
        except DepthInputError as error:
            raise DemonstratorError(f"the demonstrator maps from depth: {error}") from None
        self.map.add_step_evidence(hits, free, position, grid.agent_radius)

    def _collision(self, position: np.ndarray, heading: float) -> None:
        cfg = self.config
        grid = cfg.grid
        # Something is right ahead of the body's front (half a cell); mark a narrow strip (half its
        # width), not the whole width, so a bump on a door jamb does not close the doorway in its map.
        points = collision_points(
            position,
            heading,
            agent_radius=grid.agent_radius,
            cell_size=grid.cell_size,
            gap_cells=0.5,
            width_fraction=0.5,
            count=3,
        )
        self.map.mark_collision(points, grid.collision_weight)
        self._collision_run += 1
        self.goal = None
        self._log("collision")
        if self._collision_run >= cfg.collisions_before_turning_away and self.phase != "approaching":
            # A person who keeps bumping turns away and looks for another way.
            turn = self._random_turn()
            self._queue.extend([turn] * int(self.rng.integers(2, 4)))
            self._collision_run = 0

    # ------------------------------------------------------------------ exploring
    def _explore(self, pose: RelativePose, position: np.ndarray) -> int:
        cfg = self.config
        # Unseen cells within about 10 cm of an obstacle are the backs of walls, not openings.
        wall_band = 2 * max(1, int(round(0.1 / cfg.grid.cell_size))) + 1
        window = frontier_window(
            self.map, margin=1.5, close_holes=True, wall_band=wall_band, min_frontier_size=cfg.min_frontier_size
        )

        self._room_entry(pose, position, window.occupied, window.offset)
        if self._queue:
            return self._queue.popleft()

        goal = self.goal
        if goal is not None:
            reason = goal_invalid(
                goal,
                self.map,
                window,
                position,
                reach_distance=cfg.reach_distance,
                frontier_radius=1.2 * cfg.frontier_goal_radius,
                agent_radius=cfg.grid.agent_radius,
                checks=_GOAL_CHECKS,
            )
            if reason is not None:
                self._log("goal_" + reason, steps=goal.steps)
                if reason == "budget":
                    self._blacklist.append(goal.point.copy())
                self.goal = goal = None
                if reason == "reached" and self.rng.random() < cfg.look_on_arrival_probability:
                    self._queue_glance(int(self.rng.integers(1, 3)))
                    return self._queue.popleft()
        if goal is None:
            goal = self.goal = self._choose_goal(pose, position, window)
            if goal is None:
                self._no_goal_steps += 1
                if self._no_goal_steps > cfg.give_up_turns:
                    # Nothing left to explore that it can reach, after looking around: it gives up.
                    self.phase = "stopped"
                    self._log("explored")
                    return Action.STOP
                # Look around in place first: a turn may show a way out (or the target).
                return int(Action.TURN_LEFT)
            self._no_goal_steps = 0
        goal.steps += 1
        if self.rng.random() < cfg.pause_probability:
            self._queue_glance(1 if self.rng.random() < 0.7 else 2)
            self._log("pause")
            return self._queue.popleft()
        return self._steer(position, pose, goal, window.clearance, window.offset)

    def _choose_goal(self, pose: RelativePose, position: np.ndarray, window: MapWindow) -> _WalkGoal | None:
        """Draw a frontier by its human utility; the path to the middle of its opening."""
        cfg = self.config
        cell_size = cfg.grid.cell_size
        frontier, offset, occupied = window.frontier, window.offset, window.occupied
        n = window.free.shape[0]
        if not frontier.any():
            return None
        row, col, inside = self.map.window_index(position[None], offset, (n, n))
        if not inside[0]:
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
            reach_distance=cfg.reach_distance,
            blacklist=self._blacklist,
            blacklist_radius=0.5,
        )
        cand_r, cand_c, centres, distances = candidates.rows, candidates.cols, candidates.centres, candidates.distances
        if len(cand_r) == 0:
            return None
        cand_label = frontier[candidates.nearest_rows[cand_r, cand_c], candidates.nearest_cols[cand_r, cand_c]]

        unknown = (~window.seen).astype(np.float32)
        box = max(3, int(round(2 * cfg.openness_radius / cell_size)) | 1)
        unseen_area = ndimage.uniform_filter(unknown, size=box, mode="constant") * (box * cell_size) ** 2
        visited = np.asarray(self.visited)
        options = []
        for label in np.unique(cand_label):
            cells = np.argwhere(frontier == label)
            middle_rc = cells.mean(axis=0)
            middle = self.map.centre(np.array([middle_rc[0] + offset[0]]), np.array([middle_rc[1] + offset[1]]))[0]
            members = np.flatnonzero(cand_label == label)
            # The passable cell nearest the opening's middle (a person heads for the middle of a door).
            pick = members[
                np.argmin(np.linalg.norm(centres[members] - middle, axis=1) + 0.1 * distances[cand_r[members], cand_c[members]])
            ]
            walk = float(distances[cand_r[pick], cand_c[pick]])
            length = self._extent(cells) * cell_size
            door = self._door_like(cells, length, occupied)
            mr, mc = int(round(middle_rc[0])), int(round(middle_rc[1]))
            unseen = float(unseen_area[min(max(mr, 0), n - 1), min(max(mc, 0), n - 1)])
            novelty = float(np.min(np.linalg.norm(visited - middle, axis=1))) if len(visited) else 0.0
            bearing = bearing_to(pose, middle)
            utility = (
                cfg.size_weight * math.log1p(len(cells) * cell_size)
                + cfg.openness_weight * math.log1p(unseen)
                + cfg.door_weight * float(door)
                + cfg.novelty_weight * min(novelty, 4.0) / 4.0
                + cfg.forward_weight * math.cos(bearing)
                - cfg.distance_weight * math.log1p(walk)
            )
            options.append((utility, int(pick), walk, length, door, unseen))
        utilities = np.array([o[0] for o in options])
        if cfg.temperature > 0:
            p = np.exp((utilities - utilities.max()) / cfg.temperature)
            k = int(self.rng.choice(len(options), p=p / p.sum()))
        else:
            k = int(np.argmax(utilities))
        utility, pick, walk, length, door, unseen = options[k]
        goal_r, goal_c = int(cand_r[pick]), int(cand_c[pick])
        path = grid_path(self.map, candidates.predecessors, candidates.start, goal_r * n + goal_c, offset, n, position)
        if path is None:
            return None
        lo, hi = cfg.heading_tolerance_deg
        goal = _WalkGoal(
            cell=(goal_r + int(offset[0]), goal_c + int(offset[1])),
            point=path[-1].copy(),
            path=path,
            distance=walk,
            budget=int(math.ceil(cfg.goal_steps_base + cfg.goal_steps_per_metre * walk)),
            tolerance=math.radians(float(self.rng.uniform(lo, hi))),
        )
        self._log(
            "goal",
            point=[round(float(v), 2) for v in goal.point],
            options=len(options),
            rank=int((utilities > utility).sum()),
            walk=round(walk, 2),
            length=round(length, 2),
            door=bool(door),
            unseen=round(unseen, 1),
        )
        return goal

    @staticmethod
    def _extent(cells: np.ndarray) -> float:
        """Length of a cluster of cells along its main axis, in cells."""
        if len(cells) < 2:
            return float(len(cells))
        centred = cells - cells.mean(axis=0)
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        along = centred @ vt[0]
        return float(along.max() - along.min() + 1.0)

    def _door_like(self, cells: np.ndarray, length: float, occupied: np.ndarray) -> bool:
        """A short frontier with obstacles at both of its ends: an opening in a wall."""
        cfg = self.config
        lo, hi = cfg.door_width_range
        if not lo <= length <= hi or len(cells) < 2:
            return False
        centred = cells - cells.mean(axis=0)
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        along = centred @ vt[0]
        reach = int(math.ceil(0.35 / cfg.grid.cell_size))
        n = occupied.shape[0]
        for end in (cells[int(np.argmin(along))], cells[int(np.argmax(along))]):
            r, c = int(end[0]), int(end[1])
            if not occupied[max(0, r - reach) : min(n, r + reach + 1), max(0, c - reach) : min(n, c + reach + 1)].any():
                return False
        return True

    def _room_entry(self, pose: RelativePose, position: np.ndarray, occupied: np.ndarray, offset: np.ndarray) -> None:
        """A short look around when it comes out of a doorway or corridor into a wide space."""
        cfg = self.config
        width = self._free_width(pose, position, occupied, offset)
        if width < cfg.narrow_width:
            self._last_narrow = self.steps
            return
        if (
            width >= cfg.wide_width
            and self.steps - self._last_narrow <= cfg.room_entry_window
            and self.steps - self._last_room_look >= cfg.room_look_cooldown
        ):
            self._last_room_look = self.steps
            self._last_narrow = -(10**6)
            if self.rng.random() < cfg.room_look_probability:
                k = int(self.rng.integers(1, 3))
                first = self._random_turn()
                self._queue.extend([first] * k + [self._opposite(first)] * (2 * k))
                self._log("room_look", turns=3 * k)

    def _free_width(
        self, pose: RelativePose, position: np.ndarray, occupied: np.ndarray, offset: np.ndarray, reach: float = 2.0
    ) -> float:
        """Free distance to the left plus to the right of the agent (unseen counts as free), metres."""
        cfg = self.config
        right = np.array([math.cos(pose.theta), math.sin(pose.theta)])
        steps = np.arange(cfg.grid.cell_size, reach + 1e-9, cfg.grid.cell_size)
        total = 0.0
        for side in (right, -right):
            points = position + steps[:, None] * side
            row, col, ok = self.map.window_index(points, offset, occupied.shape)
            hit = np.zeros(len(points), bool)
            hit[ok] = occupied[row[ok], col[ok]]
            total += float(steps[int(np.argmax(hit))]) if hit.any() else reach
        return total

    def _steer(self, position: np.ndarray, pose: RelativePose, goal: _WalkGoal, clearance: np.ndarray, offset: np.ndarray) -> int:
        cfg = self.config
        goal.progress, rest = advance_on_path(goal.path, goal.progress, position)
        bearing = bearing_to(pose, lookahead_point(rest, cfg.lookahead))
        clear = self._step_is_clear(position, pose.theta, clearance, offset)
        if self._blocked_turns > 0:
            # Blocked: keep turning one way (never left-right) until a step is clear that does not
            # lead away from the path just ahead; after a full turn, give the goal up.
            near = lookahead_point(rest, 0.3)
            if clear and abs(bearing_to(pose, near)) <= math.radians(90.0):
                self._blocked_turns = 0
                return int(Action.MOVE_FORWARD)
            self._blocked_turns += 1
            if self._blocked_turns > int(round(360.0 / self._turn_deg())):
                self._blacklist.append(goal.point.copy())
                self.goal = None
                self._blocked_turns = 0
                self._log("goal_stuck")
            return self._blocked_turn
        turn = int(turn_toward(bearing))
        tolerance = goal.tolerance
        row, col, inside = self.map.window_index(position[None], offset, clearance.shape)
        if inside[0] and clearance[row[0], col[0]] < cfg.careful_clearance:
            tolerance = min(tolerance, math.radians(15.0))
        if undoes_turn(turn, self._last_action):
            tolerance += math.radians(10.0)  # no left-right dithering
        if abs(bearing) > tolerance:
            return turn
        if clear:
            return int(Action.MOVE_FORWARD)
        near = lookahead_point(rest, 0.3)
        self._blocked_turns = 1
        self._blocked_turn = int(turn_toward(bearing_to(pose, near)))
        return self._blocked_turn

    def _step_is_clear(self, position: np.ndarray, heading: float, clearance: np.ndarray, offset: np.ndarray) -> bool:
        grid = self.config.grid
        probe = forward_probe(position, heading, cell_size=grid.cell_size, step=FORWARD_STEP, samples=4)
        return probe_is_clear(self.map, probe, clearance, offset, grid.agent_radius)

    # ------------------------------------------------------------------ small things
    def _turn_deg(self) -> float:
        return float(self.env.sim_config.turn_angle_deg)

    def _random_turn(self) -> int:
        return int(Action.TURN_LEFT) if self.rng.random() < 0.5 else int(Action.TURN_RIGHT)

    @staticmethod
    def _opposite(turn: int) -> int:
        return int(Action.TURN_RIGHT) if int(turn) == Action.TURN_LEFT else int(Action.TURN_LEFT)

    def _queue_glance(self, turns: int) -> None:
        first = self._random_turn()
        self._queue.extend([first] * turns + [self._opposite(first)] * turns)

    def _log(self, kind: str, **data: Any) -> None:
        self.events.append({"step": self.steps, "event": kind, **data})
