"""``HabitatNavEnv``: habitat-lab 3.0's ObjectNav behind our ``NavEnv`` API (``envs.base``).

habitat-lab and habitat-sim are imported when an env is made, never at import time. They need
Python 3.9/3.10 and conda (habitat-sim has no wheel for newer Pythons)::

    conda create -n habitat python=3.10 cmake=3.14.0 -y && conda activate habitat
    conda install habitat-sim=0.3 withbullet headless -c conda-forge -c aihabitat
    pip install habitat-lab==0.3.*     # then, in this repo: pip install -e .

Observations follow ``core.observations`` (depth in metres, gps/compass exactly habitat's) through
``envs.habitat.mapping``; goal ids are habitat's shifted by one when the dataset uses 0 (HM3D's
chair), so that 0 means "no object" in ``category`` images (``mapping.goal_id_offset``).
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import field, make_dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from imaginenav.core.build import config_of
from imaginenav.core.geometry import camera_to_world, quat_from_yaw
from imaginenav.core.observations import CameraSpec
from imaginenav.core.registry import MissingDependencyError
from imaginenav.core.types import Intrinsics, View
from imaginenav.envs.base import EpisodeSpec, GoalChangeError, TopDownMap
from imaginenav.envs.habitat.config import HabitatEnvConfig, benchmark_config_path, build_overrides, extra_sensor_specs
from imaginenav.envs.habitat.mapping import (
    agent_state_to_world,
    depth_to_metres,
    episode_to_world,
    goal_id_offset,
    instance_category_lut,
    map_metrics,
    map_observations,
    our_category_table,
    quat_to_xyzw,
    to_habitat_action,
    world_to_episode,
)

logger = logging.getLogger(__name__)

__all__ = [
    "HabitatNavEnv",
    "HabitatNotInstalledError",
    "HABITAT_INSTALL_HINT",
    "import_habitat",
    "structured_sensor",
    "episode_key",
]

HABITAT_INSTALL_HINT = (
    "habitat-sim 0.3.x and habitat-lab 0.3.x (no wheels for this Python; on Python 3.9 or 3.10: "
    "`conda install habitat-sim -c conda-forge -c aihabitat` and `pip install habitat-lab==0.3.*`; see docs/backends.md)"
)


def episode_key(ep: Any) -> str:
    """Our id of a habitat episode: ``<scene base name>:<habitat episode_id>``. habitat-lab's
    ``ObjectNavDatasetV1.from_json`` renumbers ``episode_id`` from 0 in each content (per-scene)
    file (``habitat/datasets/object_nav/object_nav_dataset.py``: ``episode.episode_id = str(i)``),
    so its ids repeat across the scenes of a split; with the scene they name one episode."""
    from imaginenav.world.episodes import scene_basename

    return f"{scene_basename(str(ep.scene_id))}:{ep.episode_id}"


class HabitatNotInstalledError(MissingDependencyError):
    """habitat-lab / habitat-sim are not importable."""


def import_habitat() -> Any:
    """``import habitat`` (and habitat_sim), or a ``HabitatNotInstalledError`` saying what to install."""
    try:
        import habitat  # noqa: F401
        import habitat_sim  # noqa: F401
    except ImportError as exc:
        raise HabitatNotInstalledError(f"the habitat env needs {HABITAT_INSTALL_HINT} ({exc})") from exc
    return habitat


def _habitat_sensor_classes() -> dict[str, type]:
    from habitat.config import default_structured_configs as dsc

    return {
        "HabitatSimRGBSensor": dsc.HabitatSimRGBSensorConfig,
        "HabitatSimDepthSensor": dsc.HabitatSimDepthSensorConfig,
        "HabitatSimSemanticSensor": dsc.HabitatSimSemanticSensorConfig,
    }


def structured_sensor(spec: Mapping[str, Any], sensor_classes: Mapping[str, type] | None = None) -> Any:
    """A habitat-lab structured sensor config (with its own ``uuid``) from an ``extra_sensor_specs`` entry.

    ``sensor_classes`` maps habitat's sensor type names to its config dataclasses (default: habitat-lab's).
    """
    base = (sensor_classes or _habitat_sensor_classes())[spec["type"]]
    # habitat-lab's own HeadRGBSensorConfig etc. add a `uuid` field the same way.
    cls = make_dataclass(f"ImagineNav{base.__name__}", [("uuid", str, field(default=spec["uuid"]))], bases=(base,))
    values = {k: v for k, v in spec.items() if k not in ("name", "type")}
    return cls(**values)


class HabitatNavEnv:
    """habitat-lab ObjectNav episodes (``config.BENCHMARKS``) as a ``NavEnv``, and a ``SceneIntrospection``
    (habitat's top-down map of the navmesh, the trajectory, world poses, the goals' view points)."""

    def __init__(self, config: HabitatEnvConfig | None = None):
        self.config = config or HabitatEnvConfig()
        habitat = import_habitat()
        from habitat.config import read_write

        cfg = self.config
        hab_config = habitat.get_config(benchmark_config_path(cfg), overrides=build_overrides(cfg))
        extra = extra_sensor_specs(cfg)
        if extra:
            with read_write(hab_config):
                sensors = hab_config.habitat.simulator.agents.main_agent.sim_sensors
                for spec in extra:
                    sensors[spec["name"]] = structured_sensor(spec)
        self.habitat_config = hab_config
        self._env = habitat.Env(config=hab_config)
        dataset = getattr(self._env, "_dataset", None)
        habitat_table = dict(getattr(dataset, "category_to_task_category_id", {}) or {})
        self._goal_offset = goal_id_offset(habitat_table)
        self.category_table: dict[str, int] = our_category_table(habitat_table)
        self.camera_spec = CameraSpec(
            intrinsics=Intrinsics.from_hfov(cfg.width, cfg.height, float(cfg.hfov_deg)),
            camera_height=cfg.camera_height,
            min_depth=cfg.min_depth,
            max_depth=cfg.max_depth,
            rig_headings=cfg.rig_headings,
        )
        self._category_lut: np.ndarray | None = None
        self._num_steps = 0
        self._collisions = 0
        self._called_stop = False
        self._positions: list[np.ndarray] = []
        """World positions of the agent this episode (after reset and after every step)."""
        self._yaws: list[float] = []
        """World headings beside ``_positions``."""

    @property
    def max_steps(self) -> int:
        return int(self.config.max_episode_steps)

    @property
    def has_semantics(self) -> bool:
        return bool(self.config.semantic)

    # -- NavEnv ---------------------------------------------------------------------------------
    def _map(self, obs: Mapping[str, Any]) -> dict[str, np.ndarray]:
        return map_observations(
            obs,
            min_depth=self.config.min_depth,
            max_depth=self.config.max_depth,
            depth_normalized=self.config.normalize_depth,
            num_cameras=len(self.config.rig_headings),
            category_lut=self._category_lut,
            goal_offset=self._goal_offset,
        )

    def _build_category_lut(self) -> None:
        if not self.config.semantic:
            return
        try:
            objects = self._env.sim.semantic_annotations().objects
            pairs = [(int(o.semantic_id), o.category.name()) for o in objects if o is not None and o.category is not None]
            self._category_lut = instance_category_lut(pairs, self.category_table)
        except Exception as exc:  # noqa: BLE001 - a scene without annotations still runs, without `category`
            logger.warning(
                "no semantic annotations for %s (%s); observations carry no 'category'",
                self.current_episode.scene_id,
                exc,
            )
            self._category_lut = None

    @property
    def episodes(self) -> list[EpisodeSpec]:
        """The loaded split's episodes, in habitat's order."""
        return [self._episode_spec(ep) for ep in self._env.episodes]

    def episodes_with_goal(self, goal: str) -> list[EpisodeSpec]:
        """The episodes whose own goal is ``goal`` (habitat's task cannot give an episode another)."""
        found = [e for e in self.episodes if e.object_category == goal]
        if not found:
            have = sorted({e.object_category for e in self.episodes})
            raise KeyError(f"no episode of this split has the goal {goal!r}; goals: {', '.join(have)}")
        return found

    def reset(self, episode_id: str | None = None, goal: str | None = None) -> dict[str, np.ndarray]:
        """Start habitat's next episode, or the one with ``episode_id``.

        habitat's task takes the goal from the dataset, so ``goal`` may only name the episode's own
        category (given with ``episode_id``); any other raises ``GoalChangeError``."""
        chosen = None
        if episode_id is not None:
            matches = [ep for ep in self._env.episodes if episode_key(ep) == str(episode_id)]
            if not matches:
                some = ", ".join(episode_key(ep) for ep in list(self._env.episodes)[:3])
                raise KeyError(
                    f"episode {episode_id!r} is not in the loaded habitat split {self.config.split!r} "
                    f"(ids are <scene>:<habitat id>, e.g. {some})"
                )
            chosen = matches[0]
        if goal is not None and (chosen is None or goal != self._episode_spec(chosen).object_category):
            where = f"episode {episode_id!r} has its own" if chosen is not None else "no episode_id was given"
            raise GoalChangeError(
                f"the habitat env cannot give an episode another goal (habitat's task reads it from the dataset): "
                f"asked for {goal!r}, but {where}"
            )
        if chosen is not None:
            # habitat's Env.reset() starts the episode set through `current_episode` instead of the next one.
            self._env.current_episode = chosen
        obs = self._env.reset()
        self._num_steps = 0
        self._collisions = 0
        self._called_stop = False
        self._positions, self._yaws = [], []
        self._record_pose()
        self._build_category_lut()
        return self._map(obs)

    def step(self, action: int | Mapping[str, Any]) -> dict[str, np.ndarray]:
        if self._env.episode_over:
            raise RuntimeError("habitat episode is over; call reset() before step()")
        name = to_habitat_action(action)
        obs = self._env.step(name)
        self._num_steps += 1
        self._called_stop = self._called_stop or name == "stop"
        if name == "move_forward" and bool(getattr(self._env.sim, "previous_step_collided", False)):
            self._collisions += 1
        self._record_pose()
        return self._map(obs)

    def _record_pose(self) -> None:
        state = self._env.sim.get_agent(0).get_state()
        position, yaw = agent_state_to_world(state.position, state.rotation)
        self._positions.append(position)
        self._yaws.append(float(yaw))

    @property
    def episode_over(self) -> bool:
        return bool(self._env.episode_over)

    @property
    def current_episode(self) -> EpisodeSpec:
        return self._episode_spec(self._env.current_episode)

    @staticmethod
    def _episode_spec(ep: Any) -> EpisodeSpec:
        return EpisodeSpec(
            episode_id=episode_key(ep),
            scene_id=str(ep.scene_id),
            object_category=str(getattr(ep, "object_category", "")),
            start_position=[float(v) for v in ep.start_position],
            start_rotation=quat_to_xyzw(ep.start_rotation),
            info=dict(getattr(ep, "info", None) or {}),
        )

    def get_metrics(self) -> dict[str, Any]:
        metrics: dict[str, Any] = dict(map_metrics(self._env.get_metrics()))
        metrics["num_steps"] = self._num_steps
        metrics["collisions"] = self._collisions
        # The episode's identity, as the built-in env's metrics carry it (run folders and eval rows read it).
        ep = self._env.current_episode
        metrics["episode_id"] = episode_key(ep)
        metrics["scene_id"] = str(ep.scene_id)
        metrics["object_category"] = str(getattr(ep, "object_category", ""))
        return metrics

    def episode_record(self) -> dict[str, Any]:
        """What the comparing report reads beside the metrics (``eval.episode.outcome_fields``):
        the world positions so far and whether the agent called STOP."""
        return {"positions": np.asarray(self._positions).tolist(), "called_stop": self._called_stop}

    def render_episode_pose(
        self, position: ArrayLike, yaw: float, heading_offsets: Sequence[float] = (0.0,), pitch: float = 0.0
    ) -> list[View]:
        """Render the main camera at an episode-frame pose for each heading offset; the agent is restored.

        The views are posed in the episode frame (``camera_to_world`` of the agents' frame)."""
        ep = self._env.current_episode
        views: list[View] = []
        with self._agent_restored():
            for offset in heading_offsets:
                world, world_yaw, _ = episode_to_world(ep.start_position, ep.start_rotation, position, yaw + offset)
                raw = self._render_at_world(world, world_yaw, pitch)
                views.append(self._view_from_raw(raw, position, yaw + offset, pitch, offset, "habitat render_episode_pose"))
        return views

    def render_world_pose(
        self, position: ArrayLike, yaw: float, heading_offsets: Sequence[float] = (0.0,), pitch: float = 0.0
    ) -> list[View]:
        """Render the main camera at a habitat *world* pose (a floor point and a heading about +y,
        the frame of a Habitat-Web demonstration's agent states) in the loaded scene; the agent is restored.

        The views are posed in habitat's world frame."""
        views: list[View] = []
        with self._agent_restored():
            for offset in heading_offsets:
                raw = self._render_at_world(np.asarray(position, dtype=float).reshape(3), yaw + offset, pitch)
                views.append(self._view_from_raw(raw, position, yaw + offset, pitch, offset, "habitat render_world_pose"))
        return views

    def load_scene(self, scene_id: str) -> None:
        """Make ``scene_id`` (a path, or its base name) the simulator's scene by starting the first
        loaded episode in it: habitat-lab's ``Env.reset`` reconfigures the simulator for the episode's
        scene (``habitat/core/env.py``: ``reset`` -> ``reconfigure`` -> ``HabitatSim.reconfigure``,
        which reloads only when the scene changes)."""
        from imaginenav.world.episodes import scene_basename

        want = scene_basename(scene_id)
        current = getattr(self._env, "current_episode", None)
        if current is not None and scene_basename(str(current.scene_id)) == want and self._positions:
            return
        for ep in self._env.episodes:
            if scene_basename(str(ep.scene_id)) == want:
                self.reset(episode_id=episode_key(ep))
                return
        have = sorted({scene_basename(str(ep.scene_id)) for ep in self._env.episodes})
        raise KeyError(f"no loaded habitat episode is in scene {scene_id!r}; scenes: {', '.join(have[:5])}")

    @contextlib.contextmanager
    def _agent_restored(self) -> Iterator[None]:
        agent = self._env.sim.get_agent(0)
        saved = agent.get_state()
        try:
            yield
        finally:
            agent.set_state(saved, reset_sensors=False, infer_sensor_states=False)

    def _render_at_world(self, world: np.ndarray, world_yaw: float, pitch: float) -> Mapping[str, Any]:
        """habitat-sim's raw sensor images with the agent at a world pose and its main cameras
        ``camera_height`` above it, tilted by ``pitch`` (``habitat_sim.AgentState``,
        ``Agent.set_state(state, reset_sensors, infer_sensor_states)``, ``Simulator.get_sensor_observations()``)."""
        import habitat_sim
        import quaternion as npq

        agent = self._env.sim.get_agent(0)
        main = [u for u in ("rgb", "depth", "semantic") if u in agent.get_state().sensor_states]
        quat = quat_from_yaw(world_yaw)
        body = npq.quaternion(quat[3], quat[0], quat[1], quat[2])
        tilt = npq.quaternion(math.cos(pitch / 2.0), math.sin(pitch / 2.0), 0.0, 0.0)
        state = habitat_sim.AgentState(np.asarray(world, dtype=np.float32), body)
        camera = (np.asarray(world, dtype=float) + np.array([0.0, self.config.camera_height, 0.0])).astype(np.float32)
        state.sensor_states = {u: habitat_sim.SixDOFPose(position=camera, rotation=body * tilt) for u in main}
        agent.set_state(state, reset_sensors=False, infer_sensor_states=False)
        return self._env.sim.get_sensor_observations()

    def _view_from_raw(
        self, raw: Mapping[str, Any], position: ArrayLike, yaw: float, pitch: float, offset: float, source: str
    ) -> View:
        cfg = self.config
        # Raw habitat-sim depth is metres, unclipped; rgb is RGBA.
        depth = depth_to_metres(raw["depth"], cfg.min_depth, cfg.max_depth, normalized=False)[:, :, 0]
        semantic = category = None
        if "semantic" in raw:
            semantic = np.asarray(raw["semantic"]).astype(np.int32).reshape(depth.shape)
            if self._category_lut is not None:
                ids = np.clip(semantic, 0, len(self._category_lut) - 1)
                category = np.where(semantic < len(self._category_lut), self._category_lut[ids], 0).astype(np.int32)
        return View(
            rgb=np.ascontiguousarray(np.asarray(raw["rgb"])[:, :, :3]).astype(np.uint8),
            depth=depth,
            intrinsics=self.camera_spec.intrinsics,
            camera_to_world=camera_to_world(np.asarray(position, dtype=float), yaw, pitch, cfg.camera_height),
            semantic=semantic,
            category=category,
            depth_range=(cfg.min_depth, cfg.max_depth),
            heading_offset=float(offset),
            meta={"source": source},
        )

    def render_pose(
        self, position: Sequence[float], yaw: float, heading_offsets: Sequence[float] = (0.0,), pitch: float = 0.0
    ) -> list[View]:
        """``PoseRenderer`` face: the same as ``render_episode_pose`` (agents work in the episode frame;
        ``render_world_pose`` takes habitat's world frame, as demonstrations do)."""
        return self.render_episode_pose(position, yaw, heading_offsets, pitch)

    # -- SceneIntrospection ---------------------------------------------------------------------
    def seen_area_m2(self) -> float:
        """Navigable floor area (m²) the trajectory so far revealed, by habitat's fog-of-war rule
        (``world.coverage.seen_area_m2``) over habitat's top-down map at the agent's floor."""
        from imaginenav.world.coverage import seen_area_m2

        top = self.top_down_map()
        return seen_area_m2(top.navigable, top.origin, top.cell, np.asarray(self._positions), np.asarray(self._yaws))

    def top_down_map(self, meters_per_pixel: float = 0.05) -> TopDownMap:
        """habitat's own top-down map (``maps.get_topdown_map_from_sim``, what its ``TopDownMap``
        measure draws) at the agent's floor: rows along z and columns along x from the navmesh's lower bound."""
        from habitat.utils.visualizations import maps

        sim = self._env.sim
        grid = np.asarray(maps.get_topdown_map_from_sim(sim, draw_border=True, meters_per_pixel=meters_per_pixel))
        lower, _ = sim.pathfinder.get_bounds()
        return TopDownMap(
            navigable=grid == maps.MAP_VALID_POINT,
            origin=(float(lower[0]), float(lower[2])),
            cell=float(meters_per_pixel),
        )

    @property
    def trajectory(self) -> np.ndarray:
        """(N, 3) positions of the current episode so far (start first), in its episode frame."""
        if not self._positions:
            return np.zeros((0, 3))
        ep = self._env.current_episode
        return np.array([world_to_episode(ep.start_position, ep.start_rotation, p, 0.0)[0] for p in self._positions])

    def episode_to_world_pose(self, position: ArrayLike, yaw: float) -> tuple[np.ndarray, float]:
        """An episode-frame (position, heading) in habitat's world frame."""
        ep = self._env.current_episode
        world, world_yaw, _ = episode_to_world(ep.start_position, ep.start_rotation, position, yaw)
        return world, world_yaw

    def goal_view_points(self, category: str) -> np.ndarray:
        """(N, 3) world view points of the current episode's goals; only its own category is known
        (habitat's episode carries the goals of its goal category)."""
        own = self.current_episode.object_category
        if category != own:
            raise KeyError(f"the habitat episode knows the view points of its goal {own!r} only, not of {category!r}")
        goals = self._env.current_episode.goals  # habitat's ObjectGoalNavEpisode: ObjectGoals with view points
        points = [vp.agent_state.position for goal in goals for vp in (goal.view_points or [])]
        return np.asarray(points, dtype=float).reshape(-1, 3)

    def close(self) -> None:
        env, self._env = getattr(self, "_env", None), None
        if env is not None:
            env.close()

    def __enter__(self) -> HabitatNavEnv:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


# -- building from options (compose registry entry) --
def build_habitat_env(options: Mapping[str, Any], *, dataset_root: str, split: str, sim: Any) -> HabitatNavEnv:
    """The ``habitat`` env: ``options`` are :class:`HabitatEnvConfig` fields, which hold habitat's own
    dataset and sensors (``dataset_root`` and ``sim`` are the built-in world's); the run's ``split``
    (``--split``) is habitat's split unless the options name one."""
    return HabitatNavEnv(config_of(HabitatEnvConfig, {"split": split, **dict(options)}))
