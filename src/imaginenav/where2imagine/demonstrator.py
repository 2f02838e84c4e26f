"""Human-like ObjectNav demonstrations in the built-in world, written as Habitat-Web episodes.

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

:func:`record_demonstrations` runs it on a split of ``imaginenav world make`` and writes the
episodes with their ``reference_replay`` (``where2imagine.demos.write_demonstrations``), plus a
summary (success rate, SPL, fraction of turn actions, and the same for habitat's shortest-path
follower on the same episodes as the reference a demonstration should fall below).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import time
import zlib
from collections import deque
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from scipy import ndimage

from imaginenav.core.body import CAMERA_HEIGHT, FORWARD_STEP
from imaginenav.core.geometry import RelativePose, camera_to_world
from imaginenav.core.loop import drive_episode
from imaginenav.core.observations import CameraSpec, agent_pose
from imaginenav.core.types import Action, View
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
    "DemoRun",
    "episode_rng",
    "run_demonstration",
    "record_demonstrations",
    "summarize_runs",
    "turn_fraction",
    "BuiltinPoseRenderer",
    "builtin_render_fn",
    "SUMMARY_NAME",
]

log = logging.getLogger(__name__)

SUMMARY_NAME = "demonstrations_summary.json"
PROGRESS_DIR = "_progress"
_TURNS = (int(Action.TURN_LEFT), int(Action.TURN_RIGHT))
_GOAL_CHECKS = ("reached", "budget", "vanished", "blocked")
"""A goal's checks in the demonstrator's order (a goal out of steps is blacklisted even if its frontier went)."""


class DemonstratorError(RuntimeError):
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
    return np.random.default_rng([int(seed), zlib.crc32(f"{scene_id}|{episode_id}".encode("utf-8"))])


def turn_fraction(actions: Sequence[int]) -> float:
    """Share of TURN_LEFT / TURN_RIGHT among the actions taken."""
    actions = list(actions)
    if not actions:
        return 0.0
    return sum(1 for a in actions if int(a) in _TURNS) / len(actions)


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
        self._last_narrow = -10**6
        self._last_room_look = -10**6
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
            raise DemonstratorError("the demonstrator needs the 'category' and 'objectgoal' observations (BuiltinEnvConfig.semantic)")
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
            position, heading, agent_radius=grid.agent_radius, cell_size=grid.cell_size, gap_cells=0.5, width_fraction=0.5, count=3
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
        window = frontier_window(self.map, margin=1.5, close_holes=True, wall_band=wall_band, min_frontier_size=cfg.min_frontier_size)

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
            pick = members[np.argmin(np.linalg.norm(centres[members] - middle, axis=1) + 0.1 * distances[cand_r[members], cand_c[members]])]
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
            self._last_narrow = -10**6
            if self.rng.random() < cfg.room_look_probability:
                k = int(self.rng.integers(1, 3))
                first = self._random_turn()
                self._queue.extend([first] * k + [self._opposite(first)] * (2 * k))
                self._log("room_look", turns=3 * k)

    def _free_width(self, pose: RelativePose, position: np.ndarray, occupied: np.ndarray, offset: np.ndarray, reach: float = 2.0) -> float:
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


# ---------------------------------------------------------------------------------------------------
# Running and recording
# ---------------------------------------------------------------------------------------------------


@dataclass
class DemoRun:
    """One recorded demonstration: world poses per frame (frame 0: the start) and its metrics."""

    episode_id: str
    scene_id: str
    object_category: str
    positions: list[list[float]]
    yaws: list[float]
    actions: list[int]
    """``actions[i]`` led to frame ``i``; ``actions[0]`` is the placeholder STOP."""
    metrics: dict[str, Any]
    events: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @staticmethod
    def from_json(raw: Mapping[str, Any]) -> "DemoRun":
        return DemoRun(**{k: raw[k] for k in ("episode_id", "scene_id", "object_category", "positions", "yaws", "actions", "metrics")}, events=list(raw.get("events", [])))


def run_demonstration(env: Any, demonstrator: HumanLikeDemonstrator, episode_id: str, rng: np.random.Generator) -> DemoRun:
    """Run one episode of ``env`` (a ``BuiltinNavEnv``) with the demonstrator, recording every pose."""
    obs = env.reset(episode_id=episode_id)
    demonstrator.reset(rng)
    state = env.agent_state
    positions = [[float(v) for v in state.position]]
    yaws = [float(state.yaw)]
    actions = [int(Action.STOP)]

    def record(action: int, _obs: Mapping[str, Any]) -> None:
        state = env.agent_state
        positions.append([float(v) for v in state.position])
        yaws.append(float(state.yaw))
        actions.append(int(action))

    final = drive_episode(env, demonstrator, obs, reset_agent=False, on_step=record)
    metrics = {k: v for k, v in final.items() if isinstance(v, (int, float, str, bool))}
    taken = actions[1:]
    metrics["turn_fraction"] = turn_fraction(taken)
    metrics["saw_target"] = any(e["event"] == "target_seen" for e in demonstrator.events)
    episode = env.current_episode
    return DemoRun(
        episode_id=str(episode.episode_id),
        scene_id=episode.scene_id,
        object_category=episode.object_category,
        positions=positions,
        yaws=yaws,
        actions=actions,
        metrics=metrics,
        events=list(demonstrator.events),
    )


def _run_reference(env: Any, episode_id: str) -> dict[str, float]:
    """habitat's shortest-path follower on the same episode: the SPL ceiling and its turn fraction."""
    from imaginenav.world.navgrid import ShortestPathFollower

    sim = env.sim_config
    obs = env.reset(episode_id=episode_id)
    follower = ShortestPathFollower(
        env.scene.grid, goal_radius=sim.success_distance, forward_step=sim.forward_step, turn_angle=math.radians(sim.turn_angle_deg)
    )
    field = env.scene.goal_distance_field(env.dataset, env.current_episode.object_category)
    actions: list[int] = []
    metrics = drive_episode(env, _FollowerAgent(env, follower, field), obs, reset_agent=False, on_step=lambda action, _obs: actions.append(action))
    return {"success": float(metrics["success"]), "spl": float(metrics["spl"]), "turn_fraction": turn_fraction(actions), "num_steps": len(actions)}


class _FollowerAgent:
    """The shortest-path follower as an agent (STOP where it has no next action)."""

    def __init__(self, env: Any, follower: Any, field: np.ndarray) -> None:
        self.env, self.follower, self.field = env, follower, field

    def reset(self) -> None:
        pass

    def act(self, observations: Mapping[str, Any]) -> int:
        state = self.env.agent_state
        action = self.follower.get_next_action(state.position, state.yaw, self.field)
        return int(Action.STOP if action is None else action)


def _make_env(
    dataset_root: str | os.PathLike, split: str, episode_ids: Sequence[str], sensor_size: int, *, scene_id: str | None = None, semantic: bool = True
):
    """A one-camera built-in env over ``episode_ids``; with ``scene_id`` it reads only that house's file."""
    from imaginenav.envs.builtin import BuiltinEnvConfig, BuiltinNavEnv
    from imaginenav.world.config import SensorConfig, SimConfig
    from imaginenav.world.episodes import read_dataset, scene_basename

    dataset = None
    if scene_id is not None:
        content = Path(dataset_root) / split / "content" / f"{scene_basename(scene_id)}.json.gz"
        # A house's content file holds its episodes, goals and category tables: no need to read the split.
        if content.is_file():
            dataset = read_dataset(content)
    sensor = SensorConfig(width=int(sensor_size), height=int(sensor_size))
    config = BuiltinEnvConfig(
        dataset_root=str(dataset_root), split=split, sim=SimConfig(sensor=sensor), episode_ids=list(episode_ids), semantic=semantic
    )
    return BuiltinNavEnv(config, dataset=dataset)


def _record_scene(job: Mapping[str, Any]) -> dict[str, Any]:
    """Worker: the demonstrations (and references) of one house's episodes."""
    t0 = time.perf_counter()
    config = DemonstratorConfig(**job["config"])
    env = _make_env(job["dataset_root"], job["split"], job["episode_ids"], job["sensor_size"], scene_id=job["scene_id"])
    try:
        demonstrator = HumanLikeDemonstrator(env, config)
        runs, references = [], []
        for episode_id in job["episode_ids"]:
            scene_id = next(e.scene_id for e in env.episodes if str(e.episode_id) == str(episode_id))
            run = run_demonstration(env, demonstrator, episode_id, episode_rng(job["seed"], scene_id, episode_id))
            runs.append(run.to_json())
            if job["reference"]:
                references.append(_run_reference(env, episode_id))
    finally:
        env.close()
    return {
        "scene_id": job["scene_id"],
        "config_hash": job["config_hash"],
        "runs": runs,
        "references": references,
        "seconds": time.perf_counter() - t0,
        "steps": int(sum(len(r["actions"]) - 1 for r in runs)),
    }


def summarize_runs(runs: Sequence[DemoRun], references: Sequence[Mapping[str, float]] = ()) -> dict[str, Any]:
    """Success rate, SPL, turn fraction (pooled over all actions) and path length of the runs."""
    if not runs:
        return {"episodes": 0}
    actions = [a for r in runs for a in r.actions[1:]]
    out: dict[str, Any] = {
        "episodes": len(runs),
        "success_rate": float(np.mean([r.metrics["success"] for r in runs])),
        "spl": float(np.mean([r.metrics["spl"] for r in runs])),
        "soft_spl": float(np.mean([r.metrics.get("soft_spl", 0.0) for r in runs])),
        "turn_fraction": turn_fraction(actions),
        "mean_steps": float(np.mean([len(r.actions) - 1 for r in runs])),
        "mean_path_length": float(np.mean([r.metrics.get("path_length", 0.0) for r in runs])),
        "saw_target_rate": float(np.mean([bool(r.metrics.get("saw_target")) for r in runs])),
        "collisions_per_episode": float(np.mean([r.metrics.get("collisions", 0) for r in runs])),
        "frames": int(sum(len(r.actions) for r in runs)),
    }
    if references:
        ref_actions = sum(int(r["num_steps"]) for r in references)
        out["shortest_path"] = {
            "success_rate": float(np.mean([r["success"] for r in references])),
            "spl": float(np.mean([r["spl"] for r in references])),
            "turn_fraction": float(sum(r["turn_fraction"] * r["num_steps"] for r in references) / max(ref_actions, 1)),
            "mean_steps": float(np.mean([r["num_steps"] for r in references])),
        }
    return out


def _demo_episode(run: DemoRun, source_info: Mapping[str, Any], camera_height: float, seed: int):
    from imaginenav.where2imagine.demos import demo_episode

    info = dict(source_info)
    info["demonstrator"] = {"seed": int(seed), **{k: run.metrics[k] for k in ("success", "spl", "num_steps", "turn_fraction") if k in run.metrics}}
    return demo_episode(
        run.episode_id,
        run.scene_id,
        run.object_category,
        run.positions,
        run.yaws,
        run.actions,
        camera_height=camera_height,
        info=info,
    )


def record_demonstrations(
    dataset_root: str | os.PathLike,
    split: str,
    out_root: str | os.PathLike,
    *,
    num_episodes: int | None = None,
    seed: int = 0,
    progress: bool = True,
    config: DemonstratorConfig | None = None,
    workers: int = 1,
    sensor_size: int = 128,
    reference: bool = True,
) -> dict[str, Any]:
    """Record human-like demonstrations of ``split``'s episodes into ``out_root/{split}`` (Habitat-Web layout).

    ``num_episodes``: the first this many episodes of the split (default all). Houses are done one
    per job (``workers`` processes, started with 'spawn'); each finished house is kept under
    ``out_root/{split}/_progress`` so an interrupted run resumes where it stopped. ``sensor_size``:
    the demonstrator's own camera (square, pixels; the dataset builder renders its frames anew).
    ``reference``: also run habitat's shortest-path follower on each episode for the summary.
    Returns the summary, also written to ``out_root/{split}/demonstrations_summary.json``.
    """
    from tqdm.auto import tqdm

    from imaginenav.world.episodes import read_dataset
    from imaginenav.where2imagine.demos import write_demonstrations

    t0 = time.perf_counter()
    if num_episodes is not None and num_episodes < 1:
        raise DemonstratorError(f"num_episodes must be at least 1, got {num_episodes}")
    if workers < 1:
        raise DemonstratorError(f"workers must be at least 1, got {workers}")
    config = config or DemonstratorConfig()
    dataset_root = Path(dataset_root)
    dataset = read_dataset(dataset_root, split)
    episodes = list(dataset.episodes)
    if num_episodes is not None:
        episodes = episodes[: int(num_episodes)]
    if not episodes:
        raise DemonstratorError(f"split {split!r} of {dataset_root} has no episodes")
    by_scene: dict[str, list[str]] = {}
    for episode in episodes:
        by_scene.setdefault(episode.scene_id, []).append(str(episode.episode_id))
    config_dict = asdict(config)
    settings = {"config": config_dict, "seed": int(seed), "sensor_size": int(sensor_size), "reference": bool(reference), "split": split}
    config_hash = hashlib.sha256(json.dumps(settings, sort_keys=True).encode("utf-8")).hexdigest()[:16]
    split_dir = Path(out_root) / split
    progress_dir = split_dir / PROGRESS_DIR
    progress_dir.mkdir(parents=True, exist_ok=True)

    done: dict[str, dict[str, Any]] = {}
    jobs = []
    for scene_id, ids in by_scene.items():
        cached = _read_progress(progress_dir, scene_id)
        wanted = [str(i) for i in ids]
        if cached is not None and cached.get("config_hash") == config_hash and [r["episode_id"] for r in cached["runs"]] == wanted:
            done[scene_id] = cached
            continue
        jobs.append(
            {
                "scene_id": scene_id,
                "episode_ids": wanted,
                "dataset_root": str(dataset_root),
                "split": split,
                "config": config_dict,
                "config_hash": config_hash,
                "seed": int(seed),
                "sensor_size": int(sensor_size),
                "reference": bool(reference),
            }
        )
    if done:
        log.info("resuming: %d of %d houses already recorded in %s", len(done), len(by_scene), progress_dir)
    bar = tqdm(total=len(by_scene), initial=len(done), desc=f"demonstrations ({split})", unit="house", disable=not progress)

    def finish(result: dict[str, Any]) -> None:
        _write_progress(progress_dir, result)
        done[result["scene_id"]] = result
        bar.update(1)
        bar.set_postfix(steps_per_s=f"{result['steps'] / max(result['seconds'], 1e-9):.0f}")

    if workers > 1 and len(jobs) > 1:
        import multiprocessing

        # 'spawn': a pool forked after an EGL context exists hangs (DESIGN.md); each worker renders its own.
        with ProcessPoolExecutor(max_workers=int(workers), mp_context=multiprocessing.get_context("spawn")) as pool:
            for result in pool.map(_record_scene, jobs):
                finish(result)
    else:
        for job in jobs:
            finish(_record_scene(job))
    bar.close()

    camera_height = CAMERA_HEIGHT
    runs: list[DemoRun] = []
    references: list[dict[str, float]] = []
    per_house = []
    episode_info = {(e.scene_id, str(e.episode_id)): e.info for e in episodes}
    for scene_id in by_scene:
        result = done[scene_id]
        scene_runs = [DemoRun.from_json(r) for r in result["runs"]]
        runs.extend(scene_runs)
        references.extend(result.get("references", []))
        per_house.append(
            {
                "scene_id": scene_id,
                "episodes": len(scene_runs),
                "steps": int(result["steps"]),
                "seconds": round(float(result["seconds"]), 2),
                "steps_per_second": round(result["steps"] / max(result["seconds"], 1e-9), 1),
                "success_rate": float(np.mean([r.metrics["success"] for r in scene_runs])),
            }
        )
    demo_episodes = [_demo_episode(r, episode_info.get((r.scene_id, r.episode_id), {}), camera_height, seed) for r in runs]
    scenes = set(by_scene)
    goals_by_category = {
        key: [g.to_json() for g in goals]
        for key, goals in dataset.goals_by_category.items()
        if any(key.startswith(os.path.basename(s) + "_") for s in scenes)
    }
    split_path = write_demonstrations(
        out_root,
        split,
        demo_episodes,
        category_to_task_category_id=dataset.category_to_task_category_id,
        category_to_scene_annotation_category_id=dataset.category_to_scene_annotation_category_id,
        goals_by_category=goals_by_category,
    )
    summary = summarize_runs(runs, references)
    summary.update(
        {
            "split": split,
            "dataset_root": str(dataset_root),
            "out": str(split_path),
            "houses": len(by_scene),
            "seed": int(seed),
            "sensor_size": int(sensor_size),
            "config": config_dict,
            "config_hash": config_hash,
            "seconds_total": round(time.perf_counter() - t0, 1),
            "seconds_per_house": round(float(np.mean([h["seconds"] for h in per_house])), 2),
            "per_house": per_house,
        }
    )
    (split_dir / SUMMARY_NAME).write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    # The split is written in full; the per-house progress files are no longer needed.
    for path in progress_dir.glob("*.json.gz"):
        path.unlink()
    progress_dir.rmdir()
    log.info(
        "demonstrations of %s: %d episodes, success %.2f, SPL %.3f, turn fraction %.2f (shortest path: SPL %s, turns %s) -> %s",
        split,
        summary["episodes"],
        summary["success_rate"],
        summary["spl"],
        summary["turn_fraction"],
        f"{summary['shortest_path']['spl']:.3f}" if "shortest_path" in summary else "-",
        f"{summary['shortest_path']['turn_fraction']:.2f}" if "shortest_path" in summary else "-",
        split_path,
    )
    return summary


def _progress_path(progress_dir: Path, scene_id: str) -> Path:
    from imaginenav.where2imagine.demos import scene_key

    return progress_dir / f"{scene_key(scene_id)}.json.gz"


def _read_progress(progress_dir: Path, scene_id: str) -> dict[str, Any] | None:
    import gzip

    path = _progress_path(progress_dir, scene_id)
    if not path.is_file():
        return None
    try:
        with gzip.open(path, "rt", encoding="utf-8") as handle:
            return json.load(handle)
    except (OSError, EOFError, ValueError):
        log.warning("ignoring an unreadable progress file %s (the house is recorded again)", path)
        return None


def _write_progress(progress_dir: Path, result: Mapping[str, Any]) -> None:
    import gzip

    path = _progress_path(progress_dir, result["scene_id"])
    tmp = path.with_name(path.name + ".tmp")
    with gzip.open(tmp, "wt", encoding="utf-8") as handle:
        json.dump(result, handle)
    os.replace(tmp, path)


# ---------------------------------------------------------------------------------------------------
# Rendering demonstration frames in the built-in world (for dataset.build_dataset)
# ---------------------------------------------------------------------------------------------------


class BuiltinPoseRenderer:
    """``core.protocols.PoseRenderer`` over one built-in house (world frame), for replaying demonstrations."""

    def __init__(self, world_root: str | os.PathLike, scene_id: str, sensor_size: int = 256, semantic: bool = False) -> None:
        from imaginenav.world.config import SensorConfig, SimConfig
        from imaginenav.world.world import SceneCache

        self.sim = SimConfig(sensor=SensorConfig(width=int(sensor_size), height=int(sensor_size)))
        self._cache = SceneCache(Path(world_root), self.sim, capacity=1)
        try:
            self.scene = self._cache.get(scene_id)
        except FileNotFoundError as exc:
            raise DemonstratorError(f"house {scene_id!r} not found under {world_root}: {exc}") from exc
        self.semantic = semantic

    def render_pose(self, position: Sequence[float], yaw: float, heading_offsets: Sequence[float] = (0.0,), pitch: float = 0.0) -> list[View]:
        h = self.sim.sensor.camera_height
        poses = [camera_to_world(np.asarray(position, float), float(yaw) + off, pitch, h) for off in heading_offsets]
        return self.scene.renderer.render(poses, heading_offsets=list(heading_offsets))

    def close(self) -> None:
        self._cache.close()


def builtin_render_fn(world_root: str | os.PathLike, sensor_size: int = 256) -> Callable[[str, np.ndarray, float], View]:
    """``render(scene_id, position, yaw) -> View`` over the houses of a ``world make`` root (one house loaded at a time)."""
    from imaginenav.where2imagine.dataset import render_fn_from_pose_renderers

    return render_fn_from_pose_renderers(lambda scene_id: BuiltinPoseRenderer(world_root, scene_id, sensor_size))
