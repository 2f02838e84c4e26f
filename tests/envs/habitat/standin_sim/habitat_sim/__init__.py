"""A stand-in for habitat-sim (no wheel for this Python) under habitat-lab's real code.

habitat-lab's own ``HabitatSim`` (``habitat/sims/habitat_simulator/habitat_simulator.py``) subclasses
``habitat_sim.Simulator`` and calls it through ``super()``; with this package first on ``sys.path``
that base is :class:`Simulator` below, so habitat-lab's simulator wrapper, its sensors (clipping and
normalising depth, dropping alpha), its ObjectNav task, actions and measures (``DistanceToGoal``,
``Success``, ``SPL``, ``SoftSPL`` through ``geodesic_distance``) all run for real. Only what
habitat-sim itself does is stood in for, by the built-in world: the scene file an episode names is
one of ``imaginenav world make``'s houses (its ``.glb`` and ``.json``), rendered by
``world.render.Renderer``, with ``world.navgrid.NavGrid`` as the navmesh.

Each class and method names the habitat-sim 0.3 signature it mimics (``habitat_sim/simulator.py``,
``habitat_sim/agent/agent.py``, ``habitat_sim/nav`` bindings, ``habitat_sim/sensor`` bindings).
Names habitat-lab imports at module level but the ObjectNav path never calls resolve to inert
stubs (``__getattr__`` below; ``habitat_lab_checks.py`` does the same for ``magnum`` and
``corrade``). Not a test module: pytest never imports it (``habitat_lab_checks.py`` puts its
folder on ``sys.path`` inside the habitat-lab venv only).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import quaternion as npq  # numpy-quaternion: habitat-sim's rotation type

__version__ = "0.3.standin"


class _Fields:
    """habitat-sim's config structs (pybind11 classes with many fields). habitat-lab's
    ``overwrite_config`` copies every key of its config onto them after a ``hasattr`` check: the
    stand-in has every field (unset ones read None) and reads only those it uses."""

    def __init__(self, **kwargs: Any) -> None:
        self.__dict__.update(kwargs)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        return None


class SimulatorConfiguration(_Fields):
    """``habitat_sim.SimulatorConfiguration()``: ``scene_id``, ``scene_dataset_config_file``, ``allow_sliding``, ..."""

    def __init__(self) -> None:
        super().__init__(scene_id="", allow_sliding=True)


class AgentConfiguration(_Fields):
    """``habitat_sim.AgentConfiguration(height=1.5, radius=0.1, sensor_specifications=[], action_space={})``."""

    def __init__(self) -> None:
        super().__init__(height=1.5, radius=0.1, sensor_specifications=[], action_space={})


class CameraSensorSpec(_Fields):
    """``habitat_sim.CameraSensorSpec()``: ``uuid``, ``sensor_type``, ``resolution`` [h, w], ``hfov``,
    ``position``, ``orientation`` (Euler [pitch, yaw, roll], radians)."""

    def __init__(self) -> None:
        super().__init__(uuid="", resolution=[480, 640], hfov=90.0, position=[0.0, 1.5, 0.0], orientation=[0.0, 0.0, 0.0])


EquirectangularSensorSpec = FisheyeSensorDoubleSphereSpec = CameraSensorSpec


class SensorType:
    """``habitat_sim.SensorType`` (an enum)."""

    NONE, COLOR, DEPTH, SEMANTIC = "NONE", "COLOR", "DEPTH", "SEMANTIC"


class SensorSubType:
    """``habitat_sim.SensorSubType`` (an enum)."""

    PINHOLE, ORTHOGRAPHIC, EQUIRECTANGULAR, FISHEYE = "PINHOLE", "ORTHOGRAPHIC", "EQUIRECTANGULAR", "FISHEYE"


class FisheyeSensorModelType:
    """``habitat_sim.FisheyeSensorModelType`` (an enum)."""

    DOUBLE_SPHERE = "DOUBLE_SPHERE"


class ActuationSpec(_Fields):
    """``habitat_sim.ActuationSpec(amount, constraint=None)`` (habitat_sim/agent/controls)."""

    def __init__(self, amount: float, constraint: float | None = None) -> None:
        super().__init__(amount=float(amount), constraint=constraint)


class ActionSpec(_Fields):
    """``habitat_sim.ActionSpec(name, actuation=None)`` (habitat_sim/agent/agent.py)."""

    def __init__(self, name: str, actuation: ActuationSpec | None = None) -> None:
        super().__init__(name=name, actuation=actuation)


class Configuration(_Fields):
    """``habitat_sim.Configuration(sim_cfg, agents)`` (habitat_sim/simulator.py)."""

    def __init__(self, sim_cfg: SimulatorConfiguration, agents: list[AgentConfiguration]) -> None:
        super().__init__(sim_cfg=sim_cfg, agents=agents, enable_batch_renderer=False)


class SixDOFPose(_Fields):
    """``habitat_sim.SixDOFPose(position=np.zeros(3), rotation=quaternion(1, 0, 0, 0))`` (habitat_sim/agent/agent.py)."""

    def __init__(self, position: Any = None, rotation: Any = None) -> None:
        super().__init__(
            position=np.zeros(3, np.float32) if position is None else np.asarray(position, np.float32),
            rotation=_as_quat(rotation),
        )


class AgentState(_Fields):
    """``habitat_sim.AgentState(position=np.zeros(3), rotation=quaternion(1, 0, 0, 0), sensor_states={})``
    (habitat_sim/agent/agent.py; ``sensor_states`` are absolute poses by sensor uuid)."""

    def __init__(self, position: Any = None, rotation: Any = None, sensor_states: dict | None = None) -> None:
        super().__init__(
            position=np.zeros(3, np.float32) if position is None else np.asarray(position, np.float32),
            rotation=_as_quat(rotation),
            sensor_states=dict(sensor_states or {}),
        )


def _as_quat(rotation: Any) -> Any:
    """habitat-sim's ``Agent.set_state`` takes a quaternion or its coefficients [x, y, z, w]
    (``habitat_sim.utils.common.quat_from_coeffs``)."""
    if rotation is None:
        return npq.quaternion(1.0, 0.0, 0.0, 0.0)
    if isinstance(rotation, npq.quaternion):
        return rotation
    x, y, z, w = (float(v) for v in rotation)
    return npq.quaternion(w, x, y, z)


def _yaw_quat(angle: float) -> Any:
    return npq.quaternion(math.cos(angle / 2.0), 0.0, math.sin(angle / 2.0), 0.0)


def _pitch_quat(angle: float) -> Any:
    return npq.quaternion(math.cos(angle / 2.0), math.sin(angle / 2.0), 0.0, 0.0)


def _rotate(q: Any, v: Any) -> np.ndarray:
    return npq.rotate_vectors(q, np.asarray(v, dtype=float))


class ShortestPath(_Fields):
    """``habitat_sim.ShortestPath()``: ``requested_start``, ``requested_end``; ``points``, ``geodesic_distance`` set by ``find_path``."""

    def __init__(self) -> None:
        super().__init__(requested_start=None, requested_end=None, points=[], geodesic_distance=math.inf)


class MultiGoalShortestPath(_Fields):
    """``habitat_sim.MultiGoalShortestPath()``: ``requested_start``, ``requested_ends``; ``geodesic_distance`` set by ``find_path``."""

    def __init__(self) -> None:
        super().__init__(requested_start=None, requested_ends=None, points=[], geodesic_distance=math.inf)


class PathFinder:
    """``habitat_sim.nav.PathFinder`` over the house's ``NavGrid`` (our stand-in for its navmesh)."""

    def __init__(self, grid: Any) -> None:
        self._grid = grid
        self._fields: dict[bytes, np.ndarray] = {}

    def get_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``PathFinder.get_bounds() -> (lower, upper)`` corners of the navmesh's bounding box."""
        g = self._grid
        rows, cols = g.shape
        lower = np.array([g.origin[0], g.floor_y, g.origin[1]], np.float32)
        upper = np.array([g.origin[0] + cols * g.cell, g.floor_y + 0.1, g.origin[1] + rows * g.cell], np.float32)
        return lower, upper

    def is_navigable(self, point: Any, max_y_delta: float = 0.5) -> bool:
        """``PathFinder.is_navigable(pt, max_y_delta=0.5) -> bool``."""
        return bool(self._grid.is_navigable(np.asarray(point, float)))

    def get_random_navigable_point(self, max_tries: int = 10, island_index: int = -1) -> np.ndarray:
        """``PathFinder.get_random_navigable_point(max_tries=10, island_index=-1)`` (seeded here: tests repeat)."""
        return self._grid.sample_navigable_point(np.random.default_rng(0)).astype(np.float32)

    def find_path(self, path: ShortestPath | MultiGoalShortestPath) -> bool:
        """``PathFinder.find_path(path) -> bool``: sets ``path.geodesic_distance`` (inf when unreachable)."""
        ends = path.requested_ends if isinstance(path, MultiGoalShortestPath) else [path.requested_end]
        ends = np.asarray(ends, dtype=float).reshape(-1, 3)
        key = ends.tobytes()
        if key not in self._fields:  # habitat's DistanceToGoal asks for the same goals every step
            self._fields[key] = self._grid.distance_field(ends)
        distance = float(self._grid.field_value(self._fields[key], np.asarray(path.requested_start, float)))
        path.geodesic_distance = distance
        path.points = [np.asarray(path.requested_start, np.float32)] + ([ends[0].astype(np.float32)] if ends.size else [])
        return math.isfinite(distance)

    def get_topdown_view(self, meters_per_pixel: float, height: float) -> np.ndarray:
        """``PathFinder.get_topdown_view(meters_per_pixel, height) -> bool array``: rows along z and
        columns along x from ``get_bounds()``'s lower corner (habitat-sim's layout)."""
        lower, upper = self.get_bounds()
        xs = lower[0] + (np.arange(int((upper[0] - lower[0]) / meters_per_pixel)) + 0.5) * meters_per_pixel
        zs = lower[2] + (np.arange(int((upper[2] - lower[2]) / meters_per_pixel)) + 0.5) * meters_per_pixel
        gx, gz = np.meshgrid(xs, zs)
        ij = self._grid.world_to_cell(np.stack([gx, gz], axis=-1))
        inside = self._grid.in_bounds(ij)
        ij = np.clip(ij, 0, np.array(self._grid.shape) - 1)
        return inside & self._grid.navigable[ij[..., 0], ij[..., 1]]


class NavMeshSettings(_Fields):
    """``habitat_sim.nav.NavMeshSettings()`` with ``set_defaults()`` (the navmesh is the house's grid here)."""

    def set_defaults(self) -> None:
        """``NavMeshSettings.set_defaults()``."""


class Agent:
    """``habitat_sim.Agent``: a body with sensors that follow it; ``act`` moves it."""

    def __init__(self, config: AgentConfiguration, step_filter: Any) -> None:
        self.agent_config = config
        self._step_filter = step_filter
        self._body = AgentState()
        # Each sensor's pose relative to the body, as habitat-sim keeps its sensor nodes as children.
        self._relative = {s.uuid: self._spec_pose(s) for s in config.sensor_specifications}
        self.sensors = {s.uuid: s for s in config.sensor_specifications}

    @staticmethod
    def _spec_pose(spec: CameraSensorSpec) -> tuple[np.ndarray, Any]:
        pitch, yaw, _roll = (float(v) for v in (spec.orientation or (0.0, 0.0, 0.0)))
        return np.asarray(spec.position, float), _yaw_quat(yaw) * _pitch_quat(pitch)

    def _sensor_states(self) -> dict[str, SixDOFPose]:
        b = self._body
        return {
            u: SixDOFPose(np.asarray(b.position, float) + _rotate(b.rotation, p), b.rotation * q)
            for u, (p, q) in self._relative.items()
        }

    @property
    def state(self) -> AgentState:
        """``Agent.state`` (habitat-lab's maps read ``state.position``)."""
        return self.get_state()

    def get_state(self) -> AgentState:
        """``Agent.get_state() -> AgentState`` (a copy, sensor states absolute)."""
        b = self._body
        return AgentState(np.array(b.position), b.rotation, self._sensor_states())

    def set_state(
        self, state: AgentState, reset_sensors: bool = True, infer_sensor_states: bool = True, is_initial: bool = False
    ) -> None:
        """``Agent.set_state(state, reset_sensors=True, infer_sensor_states=True, is_initial=False)``:
        the body from ``state``; sensors follow it (their spec poses when ``reset_sensors``), or, with
        ``infer_sensor_states=False``, take ``state.sensor_states``' absolute poses."""
        self._body = AgentState(state.position, state.rotation)
        if reset_sensors:
            self._relative = {s.uuid: self._spec_pose(s) for s in self.agent_config.sensor_specifications}
        if not infer_sensor_states:
            inverse = self._body.rotation.inverse()
            for uuid, pose in (state.sensor_states or {}).items():
                offset = _rotate(inverse, np.asarray(pose.position, float) - self._body.position)
                self._relative[uuid] = (offset, inverse * _as_quat(pose.rotation))

    def act(self, action_id: Any) -> bool:
        """``Agent.act(action_id) -> bool`` (collided): habitat-sim's ``move_forward`` (along the body's
        -z, through the simulator's navmesh step filter) and ``turn_left``/``turn_right`` (about +y)."""
        spec = self.agent_config.action_space[action_id]
        amount = float(spec.actuation.amount) if spec.actuation is not None else 0.0
        body = self._body
        if spec.name == "move_forward":
            target = np.asarray(body.position, float) + _rotate(body.rotation, [0.0, 0.0, -amount])
            new, collided = self._step_filter(np.asarray(body.position, float), target)
            body.position = np.asarray(new, np.float32)
            return bool(collided)
        if spec.name in ("turn_left", "turn_right"):
            sign = 1.0 if spec.name == "turn_left" else -1.0
            body.rotation = body.rotation * _yaw_quat(sign * math.radians(amount))
            return False
        raise NotImplementedError(f"the stand-in habitat-sim has no action {spec.name!r}")


class _SemanticObject:
    """habitat-sim's ``SemanticObject``: ``id``, ``semantic_id``, ``category.name()``, ``aabb.center/sizes``."""

    def __init__(self, annotation: Any) -> None:
        self.id = f"{annotation.category}_{annotation.instance_id}"
        self.semantic_id = int(annotation.instance_id)
        name = str(annotation.category)
        self.category = _Fields(name=lambda n=name: n, index=lambda: self.semantic_id)
        self.aabb = _Fields(center=np.asarray(annotation.center), sizes=np.asarray(annotation.size))


class _TemplateManager:
    """``Simulator.get_object_template_manager()``'s ``load_configs(path)`` (habitat-lab calls it per extra object path)."""

    def load_configs(self, path: str, *args: Any) -> list[int]:
        return []


class Simulator:
    """``habitat_sim.Simulator(config: Configuration)`` (habitat_sim/simulator.py) over a built-in house."""

    def __init__(self, config: Configuration) -> None:
        self.config = config
        self._load(config)

    def _load(self, config: Configuration) -> None:
        from imaginenav.world.config import SensorConfig, SimConfig
        from imaginenav.world.io import load_scene
        from imaginenav.world.world import BuiltinScene

        agent_cfg = config.agents[0]
        cameras = agent_cfg.sensor_specifications
        sizes = {(tuple(s.resolution), float(s.hfov)) for s in cameras}
        if len(sizes) != 1:
            raise NotImplementedError(f"the stand-in habitat-sim renders one camera size; got {sorted(sizes)}")
        (height, width), hfov = sizes.pop()
        sensor = SensorConfig(width=int(width), height=int(height), hfov_deg=hfov, camera_height=0.0)
        sim = SimConfig(
            sensor=sensor,
            agent_radius=float(agent_cfg.radius),
            agent_height=float(agent_cfg.height),
            allow_sliding=bool(config.sim_cfg.allow_sliding),
        )
        self._scene_id = str(config.sim_cfg.scene_id)
        self._house = BuiltinScene(load_scene(self._scene_id), sim, scene_id=self._scene_id)
        self.pathfinder = PathFinder(self._house.grid)
        allow_sliding = sim.allow_sliding
        self.agents = [Agent(agent_cfg, lambda a, b: self._house.grid.try_step(a, b, allow_sliding=allow_sliding))]
        self.semantic_scene = _Fields(objects=[_SemanticObject(o) for o in self._house.scene.objects])
        self._cameras = {s.uuid: s for s in cameras}
        self.reset()

    def get_object_template_manager(self) -> _TemplateManager:
        """``Simulator.get_object_template_manager() -> ObjectAttributesManager``."""
        return _TemplateManager()

    def get_agent(self, agent_id: int) -> Agent:
        """``Simulator.get_agent(agent_id) -> Agent``."""
        return self.agents[agent_id]

    def reset(self, agent_ids: Any = None) -> dict[str, Any]:
        """``Simulator.reset(agent_ids=None) -> observations``: agents back to their initial state
        (a navigable point here; habitat-lab then sets the episode's start)."""
        start = self.pathfinder.get_random_navigable_point()
        self.agents[0].set_state(AgentState(start), reset_sensors=True)
        return self.get_sensor_observations()

    def step(self, action: Any, dt: float = 1.0 / 60.0) -> dict[str, Any]:
        """``Simulator.step(action, dt=1/60) -> observations`` with ``collided``."""
        collided = self.agents[0].act(action)
        observations = self.get_sensor_observations()
        observations["collided"] = collided
        return observations

    def step_physics(self, dt: float = 1.0 / 60.0) -> None:
        """``Simulator.step_physics(dt=1/60)``: habitat-lab's task calls it after every action; the
        stand-in has no physics (habitat-sim without bullet neither moves anything here)."""

    def get_sensor_observations(self, agent_ids: Any = 0) -> dict[str, np.ndarray]:
        """``Simulator.get_sensor_observations(agent_ids=0) -> {uuid: image}``: raw images, rgb as
        RGBA uint8, depth in metres (unclipped), semantic as uint32 instance ids."""
        states = self.agents[0].get_state().sensor_states
        poses: dict[tuple, list[str]] = {}
        for uuid in self._cameras:
            s = states[uuid]
            key = (tuple(np.round(s.position, 6)), tuple(np.round(npq.as_float_array(s.rotation), 6)))
            poses.setdefault(key, []).append(uuid)
        out: dict[str, np.ndarray] = {}
        matrices = []
        for uuids in poses.values():
            s = states[uuids[0]]
            m = np.eye(4)
            m[:3, :3] = npq.as_rotation_matrix(s.rotation)
            m[:3, 3] = np.asarray(s.position, float)
            matrices.append(m)
        views = self._house.renderer.render(matrices)
        for uuids, view in zip(poses.values(), views):
            for uuid in uuids:
                kind = self._cameras[uuid].sensor_type
                if kind == SensorType.COLOR:
                    rgba = np.full(view.rgb.shape[:2] + (4,), 255, np.uint8)
                    rgba[..., :3] = view.rgb
                    out[uuid] = rgba
                elif kind == SensorType.DEPTH:
                    out[uuid] = np.asarray(view.depth, np.float32)
                elif kind == SensorType.SEMANTIC:
                    out[uuid] = np.asarray(view.semantic, np.uint32)
        return out

    def reconfigure(self, config: Configuration) -> None:
        """``Simulator.reconfigure(config)``: loads the scene ``config.sim_cfg.scene_id`` names."""
        self.close()
        self.config = config
        self._load(config)

    def seed(self, new_seed: int) -> None:
        """``Simulator.seed(new_seed)``."""

    def close(self, destroy: bool = True) -> None:
        """``Simulator.close(destroy=True)``."""
        house = getattr(self, "_house", None)
        if house is not None:
            house.close()


class _Inert(type):
    """An inert stub class whose every attribute is another (``habitat_sim.physics.X.Y``)."""

    def __getattr__(cls, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        return _inert(name)


def _inert(name: str) -> type:
    return _Inert(name, (), {"__init__": lambda self, *a, **k: None})


def __getattr__(name: str) -> Any:
    # Names habitat-lab reads from habitat_sim at module level (base classes, type hints, enums of
    # other tasks) but the ObjectNav path never calls.
    if name.startswith("__"):
        raise AttributeError(name)
    value = _inert(name)
    globals()[name] = value
    return value
