"""The built-in world behind the env API: habitat's ObjectNav rules on procedural houses.

``BuiltinNavEnv`` is the habitat-style face (``reset() -> obs``, ``step(action) -> obs``,
``episode_over``, ``get_metrics()``); ``imaginenav.envs.gym.ObjectNavGymEnv`` is the Gymnasium face
over it. Rules (habitat ObjectNav HM3D): move_forward 0.25 m, turns and tilts 30°, agent radius
0.18 m, no sliding, 500 steps, success = STOP within 0.1 m (geodesic) of a goal view point.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from imaginenav.core.build import keyword_options
from imaginenav.core.geometry import camera_to_world, gps_compass, heading_vectors, wrap_angle, yaw_from_quat
from imaginenav.core.loop import drive_episode
from imaginenav.core.observations import CameraSpec, LazyObservation, camera_key
from imaginenav.core.protocols import Agent
from imaginenav.core.types import Action, Intrinsics, View
from imaginenav.envs.base import EpisodeSpec, NavEnv, TopDownMap
from imaginenav.world import metrics as nav_metrics
from imaginenav.world.config import SimConfig
from imaginenav.world.episodes import (
    DatasetFormatError,
    ObjectNavDataset,
    ObjectNavEpisode,
    UnknownEpisodeError,
    UnknownGoalError,
    read_dataset,
)
from imaginenav.world.world import BuiltinScene, SceneCache

logger = logging.getLogger(__name__)

__all__ = ["BuiltinEnvConfig", "BuiltinNavEnv", "Benchmark", "BodyState"]


@dataclass
class BuiltinEnvConfig:
    """Which dataset the built-in env runs and with which body."""

    dataset_root: str = "data/builtin"
    """Folder written by ``imaginenav world make`` (habitat's ObjectNav layout plus ``scenes/``)."""
    split: str = "val"
    """Dataset split to run."""
    sim: SimConfig = field(default_factory=SimConfig)
    """Sensors and rules."""
    episode_ids: list[str] | None = None
    """Only these episodes, in this order (default: all, in the dataset's order)."""
    semantic: bool = True
    """Render the ``semantic`` (instance ids) and ``category`` channels."""


@dataclass
class BodyState:
    """The simulated body's pose in the world frame (what ``move_forward`` and the turns change)."""

    position: np.ndarray
    yaw: float
    pitch: float = 0.0


class BuiltinNavEnv:
    """habitat-style ObjectNav env over the built-in world: an ``envs.base.NavEnv`` and a
    ``SceneIntrospection`` (its house's plan, the trajectory, world poses, goal view points)."""

    def __init__(self, config: BuiltinEnvConfig, dataset: ObjectNavDataset | None = None, scenes: SceneCache | None = None):
        self.config = config
        self.sim_config = config.sim
        self.dataset = dataset if dataset is not None else read_dataset(config.dataset_root, config.split)
        self.scenes = scenes if scenes is not None else SceneCache(Path(config.dataset_root), config.sim)
        episodes = list(self.dataset.episodes)
        if config.episode_ids is not None:
            by_id = {str(e.episode_id): e for e in episodes}
            missing = [i for i in config.episode_ids if str(i) not in by_id]
            if missing:
                raise UnknownEpisodeError(f"episodes not in split {config.split!r}: {missing[:5]}")
            episodes = [by_id[str(i)] for i in config.episode_ids]
        self.episodes: list[ObjectNavEpisode] = episodes
        sensor = config.sim.sensor
        self.camera_spec = CameraSpec(
            intrinsics=Intrinsics.from_hfov(sensor.width, sensor.height, sensor.hfov_deg),
            camera_height=sensor.camera_height,
            min_depth=sensor.min_depth,
            max_depth=sensor.max_depth,
            rig_headings=sensor.rig_headings,
        )
        self.category_table: dict[str, int] = dict(self.dataset.category_to_task_category_id)
        self._next_index = 0
        self._episode: ObjectNavEpisode | None = None
        self._scene: BuiltinScene | None = None
        self._state: BodyState | None = None
        self._positions: list[np.ndarray] = []
        self._yaws: list[float] = []
        self._over = True

    @property
    def max_steps(self) -> int:
        return int(self.sim_config.max_steps)

    @property
    def has_semantics(self) -> bool:
        return bool(self.config.semantic)

    # ------------------------------------------------------------------ episode control
    def reset(self, episode_id: str | None = None, goal: str | None = None) -> LazyObservation:
        """Start the next episode (or ``episode_id``) and return its first observation.

        ``goal`` replaces the episode's goal category by any category its house has (open
        vocabulary); the shortest path length is then the geodesic distance from the start.
        """
        if episode_id is not None:
            matches = [e for e in self.episodes if str(e.episode_id) == str(episode_id)]
            if not matches:
                raise UnknownEpisodeError(f"episode {episode_id!r} is not in split {self.config.split!r}")
            episode = matches[0]
        else:
            if not self.episodes:
                raise RuntimeError(f"split {self.config.split!r} has no episodes")
            episode = self.episodes[self._next_index % len(self.episodes)]
            self._next_index += 1
        if goal is not None and goal != episode.object_category:
            self.dataset.goals_for(episode.scene_id, goal)  # raises UnknownGoalError naming what it has
            if goal not in self.category_table:
                raise UnknownGoalError(f"goal {goal!r} has no category id in this dataset")
            info = {k: v for k, v in episode.info.items() if k != "geodesic_distance"}
            episode = dataclasses.replace(episode, object_category=goal, info={**info, "goal_override": True})
        scene = self.scenes.get(episode.scene_id)
        _check_start(episode, scene)
        _check_goal(episode, scene, self.dataset)
        self._episode = episode
        self._scene = scene
        yaw = yaw_from_quat(episode.start_rotation)
        self._state = BodyState(np.asarray(episode.start_position, float), yaw, 0.0)
        self._start_position = self._state.position.copy()
        self._start_yaw = yaw
        self._goal_field = self._scene.goal_distance_field(self.dataset, episode.object_category)
        self._positions = [self._state.position.copy()]
        self._yaws = [float(self._state.yaw)]
        self._actions: list[int] = []
        self._collisions = 0
        self._called_stop = False
        self._over = False
        self._start_distance = self._scene.field_value(self._goal_field, self._state.position)
        return self._observe()

    def step(self, action: int | Mapping[str, Any]) -> LazyObservation:
        if self._over:
            raise RuntimeError("episode is over; call reset()")
        if isinstance(action, Mapping):
            action = action["action"]
        action = Action(int(action))
        cfg = self.sim_config
        state = self._state
        self._actions.append(int(action))
        if action == Action.STOP:
            self._called_stop = True
        elif action == Action.MOVE_FORWARD:
            forward, _ = heading_vectors(state.yaw)
            target = state.position + cfg.forward_step * forward
            new_position, collided = self._scene.grid.try_step(state.position, target, allow_sliding=cfg.allow_sliding)
            state.position = np.asarray(new_position, float)
            self._collisions += int(bool(collided))
        elif action == Action.TURN_LEFT:
            state.yaw = wrap_angle(state.yaw + math.radians(cfg.turn_angle_deg))
        elif action == Action.TURN_RIGHT:
            state.yaw = wrap_angle(state.yaw - math.radians(cfg.turn_angle_deg))
        elif action in (Action.LOOK_UP, Action.LOOK_DOWN):
            sign = 1.0 if action == Action.LOOK_UP else -1.0
            limit = math.radians(cfg.max_tilt_deg)
            state.pitch = float(np.clip(state.pitch + sign * math.radians(cfg.tilt_angle_deg), -limit, limit))
        self._positions.append(state.position.copy())
        self._yaws.append(float(state.yaw))
        if self._called_stop or len(self._actions) >= cfg.max_steps:
            self._over = True
        return self._observe()

    @property
    def episode_over(self) -> bool:
        return self._over

    @property
    def current_episode(self) -> EpisodeSpec:
        e = self._require_episode()
        return EpisodeSpec(
            episode_id=str(e.episode_id),
            scene_id=e.scene_id,
            object_category=e.object_category,
            start_position=list(e.start_position),
            start_rotation=list(e.start_rotation),
        )

    def get_metrics(self) -> dict[str, Any]:
        """habitat's metrics of the current episode so far."""
        e = self._require_episode()
        record = self.episode_record()
        out = nav_metrics.episode_metrics(record)
        out.update(
            {
                "num_steps": len(self._actions),
                "collisions": self._collisions,
                "episode_id": str(e.episode_id),
                "scene_id": e.scene_id,
                "object_category": e.object_category,
            }
        )
        return out

    def episode_record(self) -> dict[str, Any]:
        """Everything the metrics need, as plain data (see ``world.metrics.episode_metrics``)."""
        e = self._require_episode()
        return {
            "positions": np.asarray(self._positions).tolist(),
            "called_stop": self._called_stop,
            "start_distance": float(self._start_distance),
            "shortest_path_length": float(e.info.get("geodesic_distance") or self._start_distance),
            "final_distance": float(self._scene.field_value(self._goal_field, self._state.position)),
            "success_distance": self.sim_config.success_distance,
        }

    def seen_area_m2(self) -> float:
        """Navigable floor area (m²) the trajectory so far revealed, by habitat's fog-of-war rule
        (``world.coverage.seen_area_m2``: a 90° cone, 5 m, line of sight over the nav grid)."""
        from imaginenav.world.coverage import seen_area_m2

        self._require_episode()
        grid = self.scene.grid
        return seen_area_m2(
            grid.navigable, (grid.origin[0], grid.origin[1]), grid.cell, np.asarray(self._positions), np.asarray(self._yaws)
        )

    def distance_to_goal_at_step(self, step: int) -> float:
        """Geodesic distance (m) to the goal's nearest view point after ``step`` actions (0: the start)."""
        self._require_episode()
        if not 0 <= step < len(self._positions):
            raise IndexError(f"step {step} is not in this episode (0..{len(self._positions) - 1})")
        return float(self._scene.field_value(self._goal_field, self._positions[step]))

    def episodes_with_goal(self, goal: str) -> list[ObjectNavEpisode]:
        """Episodes whose house has an object of category ``goal``."""
        found = [e for e in self.episodes if goal in self.dataset.categories_in_scene(e.scene_id)]
        if not found:
            have = sorted({c for e in self.episodes for c in self.dataset.categories_in_scene(e.scene_id)})
            raise UnknownGoalError(f"no house in split {self.config.split!r} has a {goal!r}; categories: {', '.join(have)}")
        return found

    # ------------------------------------------------------------------ rendering
    def _episode_to_world(self) -> np.ndarray:
        return camera_to_world(self._start_position, self._start_yaw)

    def _observe(self) -> LazyObservation:
        """This step's observation: gps, compass and the goal at once; camera 0 and the rest of the
        rig each rendered when first read (observe on demand: a driving step reads camera 0 only)."""
        state = self._state
        position, yaw, pitch = state.position.copy(), float(state.yaw), float(state.pitch)
        headings = tuple(self.camera_spec.rig_headings)
        gps, compass = gps_compass(self._start_position, self._start_yaw, state.position, state.yaw)
        eager = {
            "gps": gps.astype(np.float32),
            "compass": np.array([compass], dtype=np.float32),
            "objectgoal": np.array([self.category_table[self._episode.object_category]], dtype=np.int64),
        }
        channels = ("rgb", "depth", "semantic", "category") if self.config.semantic else ("rgb", "depth")

        def render(cameras: range) -> Callable[[], dict[str, np.ndarray]]:
            def entries() -> dict[str, np.ndarray]:
                views = self._render_world(position, yaw, [headings[k] for k in cameras], pitch)
                out: dict[str, np.ndarray] = {}
                for k, view in zip(cameras, views):
                    out[camera_key("rgb", k)] = view.rgb
                    out[camera_key("depth", k)] = view.depth[..., None]
                    if self.config.semantic:
                        out[camera_key("semantic", k)] = view.semantic[..., None]
                        out[camera_key("category", k)] = view.category[..., None]
                return out

            return entries

        groups = [(range(0, 1), render(range(0, 1)))]
        if len(headings) > 1:
            groups.append((range(1, len(headings)), render(range(1, len(headings)))))
        return LazyObservation(eager, [([camera_key(c, k) for k in cams for c in channels], fn) for cams, fn in groups])

    def _render_world(self, position, yaw: float, heading_offsets: Sequence[float], pitch: float) -> list[View]:
        h = self.sim_config.sensor.camera_height
        poses = [camera_to_world(position, yaw + off, pitch, h) for off in heading_offsets]
        return self._scene.renderer.render(poses, heading_offsets=list(heading_offsets))

    def render_episode_pose(
        self, position: ArrayLike, yaw: float, heading_offsets: Sequence[float] = (0.0,), pitch: float = 0.0
    ) -> list[View]:
        """Render cameras at a pose given in the episode frame; the views are posed in that frame."""
        world_from_episode = self._episode_to_world()
        p = world_from_episode @ np.array([*np.asarray(position, float)[:3], 1.0])
        views = self._render_world(p[:3], self._start_yaw + yaw, heading_offsets, pitch)
        episode_from_world = np.linalg.inv(world_from_episode)
        for view in views:
            view.camera_to_world = episode_from_world @ view.camera_to_world
        return views

    # ------------------------------------------------------------------ introspection for pictures
    @property
    def scene(self) -> BuiltinScene:
        if self._scene is None:
            raise RuntimeError("no episode yet; call reset()")
        return self._scene

    @property
    def trajectory(self) -> np.ndarray:
        """(N, 3) positions visited in the current episode (start first), in its episode frame."""
        if self._state is None:
            return np.zeros((0, 3))
        episode_from_world = np.linalg.inv(self._episode_to_world())
        world = np.asarray(self._positions, dtype=float).reshape(-1, 3)
        return world @ episode_from_world[:3, :3].T + episode_from_world[:3, 3]

    def top_down_map(self) -> TopDownMap:
        """The house's plan with its navigable grid."""
        scene = self.scene
        grid = scene.grid
        return TopDownMap(
            navigable=grid.navigable, origin=(float(grid.origin[0]), float(grid.origin[1])), cell=grid.cell, plan=scene.scene
        )

    def goal_view_points(self, category: str) -> np.ndarray:
        """(N, 3) world view points of every ``category`` object of the current house."""
        return self.scene.goal_view_points(self.dataset, category)

    @property
    def agent_state(self) -> BodyState:
        if self._state is None:
            raise RuntimeError("no episode yet; call reset()")
        return self._state

    def episode_to_world_pose(self, position: ArrayLike, yaw: float) -> tuple[np.ndarray, float]:
        """An episode-frame (position, heading) in the world frame."""
        p = self._episode_to_world() @ np.array([*np.asarray(position, float)[:3], 1.0])
        return p[:3], wrap_angle(self._start_yaw + yaw)

    def _require_episode(self) -> ObjectNavEpisode:
        if self._episode is None:
            raise RuntimeError("no episode yet; call reset()")
        return self._episode

    def close(self) -> None:
        self.scenes.close()


FLOOR_HEIGHT_TOLERANCE = 0.5
"""How far (metres) an episode's start or a goal's view point may lie above or below the floor."""


def _check_start(episode: ObjectNavEpisode, scene: BuiltinScene) -> None:
    """An episode whose start is off the navigable grid is refused, never moved onto it (a start
    outside the house would otherwise be snapped in and the episode scored as if it began there)."""
    position = np.asarray(episode.start_position, float)
    grid = scene.grid
    if position.shape != (3,) or not np.all(np.isfinite(position)):
        raise DatasetFormatError(f"episode {episode.episode_id}: start_position {episode.start_position!r} is not three numbers")
    if not grid.is_navigable(position) or abs(position[1] - grid.floor_y) > FLOOR_HEIGHT_TOLERANCE:
        raise DatasetFormatError(
            f"episode {episode.episode_id} ({episode.scene_id}): start_position {position.round(3).tolist()} is not on "
            f"the house's navigable floor (floor at y = {grid.floor_y:.2f} m); fix or drop the episode"
        )


def _check_goal(episode: ObjectNavEpisode, scene: BuiltinScene, dataset: ObjectNavDataset) -> None:
    """An episode whose goal has no view point on the navigable grid is refused: the goal would
    otherwise be snapped to the nearest navigable cell, and success measured at a place the dataset
    does not name. (A few view points off the grid are normal, from a coarser grid or a wider agent
    than the dataset's: they are snapped, as habitat snaps to its navmesh.)"""
    category = episode.object_category
    where = f"episode {episode.episode_id} ({episode.scene_id}): goal {category!r}"
    points = scene.goal_view_points(dataset, category)
    if len(points) == 0:
        raise DatasetFormatError(f"{where} has no view points in goals_by_category; fix or drop the episode")
    if not np.all(np.isfinite(points)):
        raise DatasetFormatError(f"{where} has view points that are not numbers; fix or drop the episode")
    grid = scene.grid
    cells = grid.world_to_cell(points)
    inside = grid.in_bounds(cells)
    on_floor = np.zeros(len(points), bool)
    on_floor[inside] = grid.navigable[cells[inside, 0], cells[inside, 1]]
    on_floor &= np.abs(points[:, 1] - grid.floor_y) <= FLOOR_HEIGHT_TOLERANCE
    if not on_floor.any():
        raise DatasetFormatError(
            f"{where}: none of its {len(points)} view points is on the house's navigable floor (floor at y = "
            f"{grid.floor_y:.2f} m; the first is at {points[0].round(3).tolist()}); fix or drop the episode"
        )


class Benchmark:
    """habitat-lab's ``Benchmark`` loop: runs an ``Agent`` over episodes and averages the metrics."""

    def __init__(self, env: NavEnv) -> None:
        self.env = env

    def evaluate(self, agent: Agent, num_episodes: int | None = None) -> dict[str, float]:
        per_episode = self.run(agent, num_episodes)
        keys = [k for k, v in per_episode[0].items() if isinstance(v, (int, float, bool))] if per_episode else []
        return {k: float(np.mean([float(m[k]) for m in per_episode])) for k in keys}

    def run(self, agent: Agent, num_episodes: int | None = None) -> list[dict[str, Any]]:
        total = len(self.env.episodes) if num_episodes is None else num_episodes
        return [drive_episode(self.env, agent, self.env.reset()) for _ in range(total)]


# -- building from options (compose registry entry) --
def build_builtin_env(options: Mapping[str, Any], *, dataset_root: str, split: str, sim: SimConfig) -> BuiltinNavEnv:
    """The ``builtin`` env: ``options`` are further :class:`BuiltinEnvConfig` fields (``episode_ids``)."""
    options = keyword_options(BuiltinEnvConfig, options, given=("dataset_root", "split", "sim"))
    return BuiltinNavEnv(BuiltinEnvConfig(dataset_root=dataset_root, split=split, sim=sim, **options))
