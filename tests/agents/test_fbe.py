"""The frontier-based exploration baseline: a synthetic two-room world (fast) and the built-in houses (GL)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from imaginenav.agents.fbe import FBEAgentConfig, FBEInputError, FrontierExplorationAgent
from imaginenav.core.geometry import RelativePose, apply_relative_pose, gps_compass, heading_vectors
from imaginenav.core.observations import CameraSpec
from imaginenav.core.protocols import Agent
from imaginenav.core.types import Action, Intrinsics
from imaginenav.detectors.semantic import SemanticDetector
from imaginenav.mapping.config import MapGridConfig

CELL = 0.02
HALF = 5.0  # the world spans [-5, 5] m on x and z
WALL_HEIGHT = 2.5
CAMERA_HEIGHT = 0.88
AGENT_RADIUS = 0.18
CHAIR_ID = 3


class TwoRoomWorld:
    """Full-height boxes on a 2D grid over (x, z), floor at y = 0, ceiling at 2.5 m.

    Two 4 x 4 m rooms side by side (x in [-4, 0] and [0, 4], z in [-3, 1]) joined by a 1 m door in
    the wall x = 0 at z in [-1.5, -0.5]. Depth is ray-cast per image column (first occupied cell),
    then per row the ray meets that box, the floor or the ceiling; a box cell may carry a category id
    (the ``category`` channel). ``invisible`` cells stop the agent but not the cameras. Moves: forward
    0.25 m (none on collision, as habitat without sliding), turns of 30 degrees.
    """

    def __init__(self, spec: CameraSpec, start=(-2.0, -1.0), yaw: float = 0.0) -> None:
        self.spec = spec
        n = int(round(2 * HALF / CELL))
        self.occupied = np.zeros((n, n), dtype=bool)  # [ix, iz]
        self.category = np.zeros((n, n), dtype=np.int32)
        self.invisible = np.zeros((n, n), dtype=bool)
        t = 0.1
        for x0, z0, x1, z1 in [(-4 - t, -3 - t, 4 + t, -3), (-4 - t, 1, 4 + t, 1 + t), (-4 - t, -3, -4, 1), (4, -3, 4 + t, 1)]:
            self.add_box(x0, z0, x1, z1)
        self.add_box(-t / 2, -3, t / 2, -1.5)
        self.add_box(-t / 2, -0.5, t / 2, 1)
        self.add_box(-3.0, -2.6, -2.2, -2.0)  # a cupboard in room A
        self.add_box(1.0, 0.0, 1.8, 0.6)  # a table in room B
        self.start = np.array([start[0], 0.0, start[1]])
        self.start_yaw = yaw
        self.position = self.start.copy()
        self.yaw = yaw
        self.collisions = 0
        self._clearance: np.ndarray | None = None

    def _cells(self, x0: float, z0: float, x1: float, z1: float) -> tuple[slice, slice]:
        i0, i1 = (int(math.floor((v + HALF) / CELL)) for v in (x0, x1))
        k0, k1 = (int(math.floor((v + HALF) / CELL)) for v in (z0, z1))
        return slice(i0, i1 + 1), slice(k0, k1 + 1)

    def add_box(self, x0: float, z0: float, x1: float, z1: float, category: int = 0) -> None:
        cells = self._cells(x0, z0, x1, z1)
        self.occupied[cells] = True
        self.category[cells] = category
        self._clearance = None

    def add_invisible(self, x0: float, z0: float, x1: float, z1: float) -> None:
        self.invisible[self._cells(x0, z0, x1, z1)] = True
        self._clearance = None

    def clearance_grid(self) -> np.ndarray:
        if self._clearance is None:
            self._clearance = ndimage.distance_transform_edt(~(self.occupied | self.invisible)) * CELL
        return self._clearance

    def _index(self, x: float, z: float) -> tuple[int, int]:
        return int(math.floor((x + HALF) / CELL)), int(math.floor((z + HALF) / CELL))

    def reachable_points(self) -> np.ndarray:
        """World (x, z) centres of the cells the agent's centre can reach from the start."""
        passable = self.clearance_grid() >= AGENT_RADIUS
        labels, _ = ndimage.label(passable)
        ix, iz = np.nonzero(labels == labels[self._index(self.start[0], self.start[2])])
        return np.stack([(ix + 0.5) * CELL - HALF, (iz + 0.5) * CELL - HALF], -1)

    def to_episode(self, xz: np.ndarray) -> np.ndarray:
        """World (x, z) points as episode-frame (right, forward) points."""
        forward, right = heading_vectors(self.start_yaw)
        delta = np.stack([xz[:, 0] - self.start[0], np.zeros(len(xz)), xz[:, 1] - self.start[2]], -1)
        return np.stack([delta @ right, delta @ forward], -1)

    def _render(self, heading_offset: float) -> tuple[np.ndarray, np.ndarray]:
        spec = self.spec
        intr = spec.intrinsics
        forward, right = heading_vectors(self.yaw + heading_offset)
        xn = (np.arange(intr.width) + 0.5 - intr.cx) / intr.fx
        dirs = forward[None, [0, 2]] + xn[:, None] * right[None, [0, 2]]  # parameter t is the z-depth
        t = np.arange(0.01, spec.max_depth + 0.5, 0.01)
        pts = self.position[[0, 2]][None, None, :] + dirs[:, None, :] * t[None, :, None]
        idx = np.floor((pts + HALF) / CELL).astype(int).clip(0, self.occupied.shape[0] - 1)
        hit = self.occupied[idx[..., 0], idx[..., 1]]
        first = hit.argmax(axis=1)
        any_hit = hit.any(axis=1)
        wall = np.where(any_hit, t[first], np.inf)
        cols = np.arange(intr.width)
        wall_category = np.where(any_hit, self.category[idx[cols, first, 0], idx[cols, first, 1]], 0)
        yn = -(np.arange(intr.height) + 0.5 - intr.cy) / intr.fy  # up positive
        with np.errstate(divide="ignore"):
            floor = np.where(yn < 0, CAMERA_HEIGHT / -yn, np.inf)
            ceiling = np.where(yn > 0, (WALL_HEIGHT - CAMERA_HEIGHT) / yn, np.inf)
        surface = np.minimum(floor, ceiling)[:, None]
        depth = np.minimum(wall[None, :], surface)
        category = np.where(wall[None, :] <= surface, wall_category[None, :], 0).astype(np.int32)
        return np.clip(depth, spec.min_depth, spec.max_depth).astype(np.float32)[..., None], category[..., None]

    def observe(self) -> dict:
        gps, compass = gps_compass(self.start, self.start_yaw, self.position, self.yaw)
        obs = {"gps": gps, "compass": np.array([compass], np.float32), "objectgoal": np.array([CHAIR_ID])}
        intr = self.spec.intrinsics
        for k, offset in enumerate(self.spec.rig_headings):
            suffix = "" if k == 0 else f"_{k}"
            depth, category = self._render(offset)
            obs["depth" + suffix] = depth
            obs["category" + suffix] = category
            obs["rgb" + suffix] = np.zeros((intr.height, intr.width, 3), np.uint8)
        return obs

    def step(self, action: int) -> dict:
        if action == Action.MOVE_FORWARD:
            new, _ = apply_relative_pose(self.position, self.yaw, RelativePose(0.0, 0.25))
            if self.clearance_grid()[self._index(new[0], new[2])] >= AGENT_RADIUS:
                self.position = new
            else:
                self.collisions += 1
        elif action == Action.TURN_LEFT:
            self.yaw += math.radians(30)
        elif action == Action.TURN_RIGHT:
            self.yaw -= math.radians(30)
        elif action != Action.STOP:
            raise AssertionError(f"unexpected action {action}")
        return self.observe()


def make_spec(rig: int) -> CameraSpec:
    return CameraSpec(
        intrinsics=Intrinsics.from_hfov(96, 72, 79.0),
        camera_height=CAMERA_HEIGHT,
        rig_headings=tuple(2 * math.pi * k / rig for k in range(rig)),
    )


def run(world: TwoRoomWorld, agent: FrontierExplorationAgent, limit: int) -> list[int]:
    """Act until STOP or ``limit`` actions; the actions taken, STOP included."""
    agent.reset()
    obs = world.observe()
    actions = []
    world.trajectory = [world.position.copy()]
    for _ in range(limit):
        action = agent.act(obs)
        actions.append(action)
        if action == Action.STOP:
            break
        obs = world.step(action)
        world.trajectory.append(world.position.copy())
    return actions


def coverage(world: TwoRoomWorld, agent: FrontierExplorationAgent, points_xz: np.ndarray | None = None) -> float:
    """Fraction of the reachable cells (or the given world points) the agent's map has seen."""
    points_xz = world.reachable_points() if points_xz is None else points_xz
    return float(agent.seen(world.to_episode(points_xz)).mean())


def occupied_near(agent: FrontierExplorationAgent, xy: np.ndarray, radius: float) -> np.ndarray:
    """Whether the agent's map has an occupied cell within ``radius`` of each (right, forward) point."""
    offsets = np.stack(np.meshgrid(*[np.arange(-radius, radius + 1e-9, 0.02)] * 2), -1).reshape(-1, 2)
    offsets = offsets[np.hypot(offsets[:, 0], offsets[:, 1]) <= radius]
    occupied = agent.map.occupied()
    return np.array([agent.map.lookup(occupied, p + offsets).any() for p in xy])


# ---------------------------------------------------------------------------------------------------
# Synthetic world (default suite)
# ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("rig", [6, 1], ids=["six_camera_rig", "one_camera"])
def test_explores_both_rooms_then_stops(rig: int) -> None:
    world = TwoRoomWorld(make_spec(rig), yaw=0.5)
    agent = FrontierExplorationAgent(FBEAgentConfig(grid=MapGridConfig(pixel_stride=1)), world.spec)
    assert isinstance(agent, Agent)
    actions = run(world, agent, limit=400)
    assert actions[-1] == Action.STOP and agent.status == "stopped", agent.events[-5:]
    assert coverage(world, agent) >= 0.95
    # It went through the door into room B (x > 0), and never bumped into anything.
    assert np.asarray(world.trajectory)[:, 0].max() > 1.0
    assert world.collisions == 0
    # The map's obstacles are the walls: the wall between the rooms is occupied, the door open.
    wall = world.to_episode(np.array([[0.0, -2.5], [0.0, 0.5]]))
    door = world.to_episode(np.array([[0.0, -1.0]]))
    assert occupied_near(agent, wall, 0.1).all()
    assert agent.known_free(door).all() and not occupied_near(agent, door, 0.3).any()
    spin = [Action.TURN_LEFT] * 12  # one camera sees 79 degrees: a look around first
    assert (actions[:12] == spin) == (rig == 1)


def test_collisions_mark_an_unseen_obstacle_and_exploration_ends() -> None:
    """A glass pane closes the door: the cameras see room B, the body cannot enter it."""
    world = TwoRoomWorld(make_spec(6))
    world.add_invisible(-0.05, -1.6, 0.05, -0.4)
    agent = FrontierExplorationAgent(FBEAgentConfig(grid=MapGridConfig(pixel_stride=1)), world.spec)
    actions = run(world, agent, limit=300)
    assert actions[-1] == Action.STOP and agent.status == "stopped"
    assert 1 <= world.collisions <= 4 and agent.stats["collisions"] == world.collisions
    assert np.asarray(world.trajectory)[:, 0].max() < 0.0
    # The pane is in the map now, where the agent bumped into it; room A is covered.
    assert occupied_near(agent, world.to_episode(np.array([[0.0, -1.0]])), 0.35).all()
    room_a = world.reachable_points()
    assert coverage(world, agent, room_a) >= 0.95


def test_semantic_detector_target_approached_and_stop() -> None:
    world = TwoRoomWorld(make_spec(6))
    chair = (0.5, 0.4, 0.9, 0.8)  # in room B, behind the wall between the rooms: not in view from room A's middle
    world.add_box(*chair, category=CHAIR_ID)
    detector = SemanticDetector(category_table={"chair": CHAIR_ID})
    agent = FrontierExplorationAgent(
        FBEAgentConfig(grid=MapGridConfig(pixel_stride=1)), world.spec, detector=detector, category_names={CHAIR_ID: "chair"}
    )
    actions = run(world, agent, limit=300)
    assert actions[-1] == Action.STOP and agent.status == "stopped"
    kinds = [e["event"] for e in agent.events]
    seen_at = next(e["step"] for e in agent.events if e["event"] == "target_seen")
    assert kinds[-1] == "stop" and seen_at >= 5 and "goal" in kinds[: kinds.index("target_seen")]
    # Stopped about approach_distance from the chair's surface, facing it.
    here = world.position[[0, 2]]
    nearest = np.clip(here, chair[:2], chair[2:])
    assert 0.5 <= float(np.hypot(*(nearest - here))) <= 0.8 + 0.25 + 0.15
    forward, _ = heading_vectors(world.yaw)
    centre = np.array([(chair[0] + chair[2]) / 2, (chair[1] + chair[3]) / 2])
    assert forward[[0, 2]] @ (centre - here) / np.linalg.norm(centre - here) >= math.cos(math.radians(30))
    assert world.collisions == 0


def test_bad_input_errors() -> None:
    spec = make_spec(1)
    world = TwoRoomWorld(spec)
    with pytest.raises(FBEInputError, match="CameraSpec"):
        FrontierExplorationAgent(FBEAgentConfig())
    agent = FrontierExplorationAgent(FBEAgentConfig(), spec)
    obs = world.observe()
    with pytest.raises(FBEInputError, match="gps"):
        agent.act({k: v for k, v in obs.items() if k != "gps"})
    with pytest.raises(FBEInputError, match="no 'depth'"):
        agent.act({k: v for k, v in obs.items() if k != "depth"})
    with pytest.raises(FBEInputError, match="CameraSpec says"):
        agent.act({**obs, "depth": obs["depth"][:10]})
    blind = FrontierExplorationAgent(FBEAgentConfig(), spec, detector=SemanticDetector(category_table={"chair": CHAIR_ID}))
    with pytest.raises(FBEInputError, match="category_names"):
        blind.act(obs)


# ---------------------------------------------------------------------------------------------------
# Built-in houses (EGL rendering)
# ---------------------------------------------------------------------------------------------------


def builtin_env(root, rig: int, semantic: bool):
    from imaginenav.envs.builtin import BuiltinEnvConfig, BuiltinNavEnv
    from imaginenav.world.config import SensorConfig, SimConfig

    headings = SensorConfig.panorama_headings(rig) if rig > 1 else (0.0,)
    sim = SimConfig(sensor=SensorConfig(rig_headings_deg=headings))  # 256 x 256 views
    return BuiltinNavEnv(BuiltinEnvConfig(dataset_root=str(root), split="val", sim=sim, semantic=semantic))


def reachable_in_episode_frame(env) -> np.ndarray:
    """(N, 2) (right, forward) centres of the navigable cells connected to the episode's start."""
    from imaginenav.core.geometry import camera_to_world, yaw_from_quat

    grid = env.scene.grid
    episode = env.current_episode
    start = np.asarray(episode.start_position, float)
    labels = grid.components
    cells = np.argwhere(labels == labels[tuple(grid.world_to_cell(start))])
    world = grid.cell_to_world(cells)
    episode_from_world = np.linalg.inv(camera_to_world(start, yaw_from_quat(episode.start_rotation)))
    local = (episode_from_world @ np.c_[world, np.ones(len(world))].T).T
    return np.stack([local[:, 0], -local[:, 2]], -1)


def explore_builtin(env, agent, episode_id: str) -> tuple[float, dict]:
    obs = env.reset(episode_id=episode_id)
    agent.reset()
    reachable = reachable_in_episode_frame(env)
    while not env.episode_over:
        obs = env.step(agent.act(obs))
    return float(agent.seen(reachable).mean()), env.get_metrics()


def first_episode_of_each_house(env) -> list[str]:
    firsts: dict[str, str] = {}
    for episode in env.episodes:
        firsts.setdefault(episode.scene_id, str(episode.episode_id))
    return list(firsts.values())


@pytest.mark.gl
# Both slow (CI time): FBE in a built-in house stays in the default suite through the detector test.
@pytest.mark.parametrize(
    "rig",
    [pytest.param(6, marks=pytest.mark.slow), pytest.param(1, marks=pytest.mark.slow)],
    ids=["six_camera_rig", "one_camera"],
)
def test_covers_a_builtin_house(builtin_dataset, rig: int) -> None:
    env = builtin_env(builtin_dataset, rig, semantic=False)
    agent = FrontierExplorationAgent(FBEAgentConfig(), env.camera_spec)
    try:
        covered, metrics = explore_builtin(env, agent, first_episode_of_each_house(env)[0])
    finally:
        env.close()
    assert covered >= 0.9, (covered, agent.stats)
    assert metrics["num_steps"] <= 500 and agent.status == "stopped"  # it ran out of frontiers, not of steps


@pytest.mark.gl
@pytest.mark.slow
@pytest.mark.parametrize("rig", [6, 1], ids=["six_camera_rig", "one_camera"])
def test_covers_every_builtin_house(builtin_dataset, rig: int) -> None:
    env = builtin_env(builtin_dataset, rig, semantic=False)
    agent = FrontierExplorationAgent(FBEAgentConfig(), env.camera_spec)
    try:
        coverages = [explore_builtin(env, agent, episode_id)[0] for episode_id in first_episode_of_each_house(env)]
    finally:
        env.close()
    assert min(coverages) >= 0.9, coverages


@pytest.mark.gl
def test_semantic_detector_finds_the_target_in_a_builtin_house(builtin_dataset) -> None:
    env = builtin_env(builtin_dataset, 6, semantic=True)
    detector = SemanticDetector(category_table=env.category_table)
    names = {v: k for k, v in env.category_table.items()}
    agent = FrontierExplorationAgent(FBEAgentConfig(), env.camera_spec, detector=detector, category_names=names)
    house = env.episodes[0].scene_id
    results = []
    try:
        for episode in [e for e in env.episodes if e.scene_id == house]:
            _, metrics = explore_builtin(env, agent, str(episode.episode_id))
            results.append((metrics["success"], [e["event"] for e in agent.events]))
            if metrics["success"]:
                break
    finally:
        env.close()
    success, events = results[-1]
    assert success == 1.0, [r[0] for r in results]
    assert "target_seen" in events and events[-1] == "stop"


def test_config_composes_mapping_and_approach_settings_from_options() -> None:
    """Options (eval's ``agent_options``) name nested fields as mappings; FBE's own defaults stay."""
    assert FBEAgentConfig().grid == MapGridConfig(pixel_stride=4, collision_weight=10_000)
    config = FBEAgentConfig(
        **{"grid": {"cell_size": 0.1}, "steering": {"lookahead": 0.7}, "approach": {"approach_distance": 1.0}}
    )
    assert config.grid == MapGridConfig(cell_size=0.1, pixel_stride=4)
    assert config.steering.lookahead == 0.7 and config.steering.reach_distance == 0.3
    assert config.approach.approach_distance == 1.0 and config.approach.record_images is False
