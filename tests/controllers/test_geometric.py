"""The geometric point-goal controller in a tiny kinematic 2D world with ray-cast depth."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from imaginenav.controllers.geometric import ControllerInputError, GeometricController, GeometricControllerConfig
from imaginenav.core.geometry import RelativePose, apply_relative_pose, gps_compass, heading_vectors
from imaginenav.core.observations import CameraSpec
from imaginenav.core.protocols import PointGoalController
from imaginenav.core.types import Action, Intrinsics

CELL = 0.02
HALF = 6.0  # the world spans [-6, 6] m on x and z
WALL_HEIGHT = 2.5
CAMERA_HEIGHT = 0.88
AGENT_RADIUS = 0.18


class GridWorld:
    """Walls as occupied cells of a 2D grid over (x, z); full-height, floor at y = 0, ceiling at 2.5 m.

    Depth is ray-cast per image column (the first occupied cell along the column's ray), then per row
    the ray meets that wall, the floor or the ceiling. Moves: forward 0.25 m (none on collision, as
    habitat without sliding), turns of 30 degrees; gps and compass from ``core.geometry.gps_compass``.
    """

    def __init__(self, spec: CameraSpec) -> None:
        self.spec = spec
        n = int(round(2 * HALF / CELL))
        self.occupied = np.zeros((n, n), dtype=bool)  # [ix, iz]
        self.add_box(-HALF, -HALF, HALF, -HALF + 0.1)
        self.add_box(-HALF, HALF - 0.1, HALF, HALF)
        self.add_box(-HALF, -HALF, -HALF + 0.1, HALF)
        self.add_box(HALF - 0.1, -HALF, HALF, HALF)
        self.position = np.zeros(3)
        self.yaw = 0.0
        self.collisions = 0
        self._clearance: np.ndarray | None = None

    def add_box(self, x0: float, z0: float, x1: float, z1: float) -> None:
        i0, i1 = (int(math.floor((v + HALF) / CELL)) for v in (x0, x1))
        k0, k1 = (int(math.floor((v + HALF) / CELL)) for v in (z0, z1))
        self.occupied[i0 : i1 + 1, k0 : k1 + 1] = True
        self._clearance = None

    def add_hollow_box(self, cx: float, cz: float, side: float, thickness: float = 0.1) -> None:
        h = side / 2
        self.add_box(cx - h, cz - h, cx + h, cz - h + thickness)
        self.add_box(cx - h, cz + h - thickness, cx + h, cz + h)
        self.add_box(cx - h, cz - h, cx - h + thickness, cz + h)
        self.add_box(cx + h - thickness, cz - h, cx + h, cz + h)

    def clearance(self, x: float, z: float) -> float:
        if self._clearance is None:
            self._clearance = ndimage.distance_transform_edt(~self.occupied) * CELL
        i = int(math.floor((x + HALF) / CELL))
        k = int(math.floor((z + HALF) / CELL))
        return float(self._clearance[i, k])

    def depth(self, heading_offset: float) -> np.ndarray:
        spec = self.spec
        intr = spec.intrinsics
        forward, right = heading_vectors(self.yaw + heading_offset)
        xn = (np.arange(intr.width) + 0.5 - intr.cx) / intr.fx
        # Unnormalised horizontal ray per column: parameter t is the z-depth.
        dirs = forward[None, [0, 2]] + xn[:, None] * right[None, [0, 2]]
        t = np.arange(0.01, spec.max_depth + 0.5, 0.01)
        pts = self.position[[0, 2]][None, None, :] + dirs[:, None, :] * t[None, :, None]
        idx = np.floor((pts + HALF) / CELL).astype(int).clip(0, self.occupied.shape[0] - 1)
        hit = self.occupied[idx[..., 0], idx[..., 1]]
        wall = np.where(hit.any(axis=1), t[hit.argmax(axis=1)], np.inf)  # (W,)
        yn = -(np.arange(intr.height) + 0.5 - intr.cy) / intr.fy  # up positive
        with np.errstate(divide="ignore"):
            floor = np.where(yn < 0, CAMERA_HEIGHT / -yn, np.inf)
            ceiling = np.where(yn > 0, (WALL_HEIGHT - CAMERA_HEIGHT) / yn, np.inf)
        depth = np.minimum(np.minimum(wall[None, :], floor[:, None]), ceiling[:, None])
        return np.clip(depth, spec.min_depth, spec.max_depth).astype(np.float32)[..., None]

    def observe(self) -> dict:
        gps, compass = gps_compass(np.zeros(3), 0.0, self.position, self.yaw)
        obs = {"gps": gps, "compass": np.array([compass], np.float32)}
        for k, offset in enumerate(self.spec.rig_headings):
            obs["depth" if k == 0 else f"depth_{k}"] = self.depth(offset)
        return obs

    def step(self, action: int) -> dict:
        if action == Action.MOVE_FORWARD:
            new, _ = apply_relative_pose(self.position, self.yaw, RelativePose(0.0, 0.25))
            if self.clearance(new[0], new[2]) >= AGENT_RADIUS:
                self.position = new
            else:
                self.collisions += 1
        elif action == Action.TURN_LEFT:
            self.yaw += math.radians(30)
        elif action == Action.TURN_RIGHT:
            self.yaw -= math.radians(30)
        else:
            raise AssertionError(f"unexpected action {action}")
        return self.observe()

    def goal_world(self, goal: RelativePose) -> np.ndarray:
        return apply_relative_pose(self.position, self.yaw, goal)[0]


def make_spec(rig: int = 1) -> CameraSpec:
    return CameraSpec(
        intrinsics=Intrinsics.from_hfov(96, 72, 79.0),
        camera_height=CAMERA_HEIGHT,
        rig_headings=tuple(2 * math.pi * k / rig for k in range(rig)),
    )


def drive(world: GridWorld, controller: GeometricController, goal: RelativePose, limit: int = 80):
    obs = world.observe()
    goal_world = world.goal_world(goal)
    controller.reset(goal, obs)
    actions = []
    world.trajectory = [world.position.copy()]
    for _ in range(limit):
        action = controller.act(obs)
        if action is None:
            break
        actions.append(action)
        obs = world.step(action)
        world.trajectory.append(world.position.copy())
    error = float(np.hypot(*(world.position - goal_world)[[0, 2]]))
    return actions, error


@pytest.mark.parametrize(
    "goal",
    [RelativePose(0.0, 2.0), RelativePose(-1.2, 1.6), RelativePose(1.4, -1.4)],
    ids=["ahead", "front_left", "behind_right"],
)
def test_reaches_2m_goal_in_open_room(goal: RelativePose) -> None:
    world = GridWorld(make_spec())
    world.yaw = 0.4  # the episode frame is the start frame; the world heading does not matter
    controller = GeometricController(camera_spec=world.spec)
    assert isinstance(controller, PointGoalController)
    actions, error = drive(world, controller, goal)
    assert controller.status == "reached", controller.give_up_reason
    assert error <= 0.3 and len(actions) <= 40
    assert world.collisions == 0


@pytest.mark.parametrize("rig", [1, 6], ids=["one_camera", "six_camera_rig"])
def test_reaches_goal_around_an_obstacle(rig: int) -> None:
    world = GridWorld(make_spec(rig))
    world.add_box(-0.6, -1.1, 0.6, -0.9)  # a 1.2 m wide wall, 1 m ahead, across the straight line
    controller = GeometricController(camera_spec=world.spec)
    actions, error = drive(world, controller, RelativePose(0.0, 2.0))
    assert controller.status == "reached", controller.give_up_reason
    assert error <= 0.3 and len(actions) <= 40
    assert world.collisions <= 1
    # It went around the wall's end: where it crossed the wall's depth it was clear of its 0.6 m half-width.
    trajectory = np.array(world.trajectory)
    crossing = np.abs(trajectory[:, 2] + 1.0) <= 0.3
    assert crossing.any() and np.abs(trajectory[crossing, 0]).max() > 0.6 + AGENT_RADIUS


def test_gives_up_on_goal_inside_a_closed_box() -> None:
    world = GridWorld(make_spec())
    world.add_hollow_box(0.0, -2.0, side=1.2)
    controller = GeometricController(camera_spec=world.spec)
    actions, error = drive(world, controller, RelativePose(0.0, 2.0))
    assert controller.status == "gave_up"
    assert len(actions) <= controller.budget == 40
    assert error > 0.3


def test_goal_tracked_by_odometry_and_deferred_reset() -> None:
    world = GridWorld(make_spec())
    world.position = np.array([0.5, 0.0, -0.5])
    world.yaw = math.radians(-45)
    controller = GeometricController(camera_spec=world.spec)
    goal = RelativePose(0.3, 1.5)
    goal_world = world.goal_world(goal)
    controller.reset(goal)  # no obs: fixed at the first act
    obs = world.observe()
    for _ in range(60):
        action = controller.act(obs)
        if action is None:
            break
        obs = world.step(action)
    assert controller.status == "reached"
    assert np.hypot(*(world.position - goal_world)[[0, 2]]) <= 0.3
    assert controller.act(obs) is None  # stays done until the next reset


def test_budget_and_errors() -> None:
    spec = make_spec()
    config = GeometricControllerConfig(max_steps_base=3, max_steps_per_metre=0.0)
    controller = GeometricController(config, camera_spec=spec)
    world = GridWorld(spec)
    actions, _ = drive(world, controller, RelativePose(0.0, 3.0))
    assert controller.status == "gave_up" and len(actions) == 3 and "budget" in controller.give_up_reason
    with pytest.raises(ControllerInputError, match="CameraSpec"):
        GeometricController().act(world.observe())
    bad = GeometricController(camera_spec=spec)
    bad.reset(RelativePose(0.0, 2.0), world.observe())
    obs = world.observe()
    obs["depth"] = obs["depth"][:10]
    with pytest.raises(ControllerInputError, match="CameraSpec says"):
        bad.act(obs)
    with pytest.raises(ControllerInputError, match="odometry"):
        bad.act({"depth": obs["depth"]})


def test_config_composes_the_mapping_settings() -> None:
    """The controller's grid weighs a collision 5 sightings; options name nested fields as mappings."""
    assert GeometricControllerConfig().grid.collision_weight == 5
    config = GeometricControllerConfig(**{"grid": {"cell_size": 0.1}, "costs": {"soft_cost": 1.0}})
    assert config.grid.cell_size == 0.1 and config.grid.collision_weight == 5 and config.costs.soft_cost == 1.0
    with pytest.raises(ValueError, match="goal_region"):
        GeometricController(GeometricControllerConfig(steering={"reach_distance": 0.2}))


class ReadRecorder(dict):
    """An observation dict that records which keys were read (``in`` reads nothing)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.read: set[str] = set()

    def __getitem__(self, key):
        self.read.add(key)
        return super().__getitem__(key)

    def get(self, key, default=None):
        self.read.add(key)
        return super().get(key, default)


def camera_keys_read(obs: ReadRecorder) -> set[str]:
    return {key for key in obs.read if key.startswith("depth")}


def test_forward_sensing_reads_camera_0_on_act_and_the_rig_at_reset() -> None:
    world = GridWorld(make_spec(6))
    world.add_box(-0.6, -1.1, 0.6, -0.9)
    controller = GeometricController(camera_spec=world.spec)
    assert controller.config.sensing == "forward"
    obs = ReadRecorder(world.observe())
    controller.reset(RelativePose(0.0, 2.0), obs)
    assert camera_keys_read(obs) == {"depth"} | {f"depth_{k}" for k in range(1, 6)}  # the panorama
    mapped = controller.grid.frees.sum()
    obs.read.clear()
    action = controller.act(obs)  # the same observation: mapped already, not again
    assert action is not None and camera_keys_read(obs) == set() and controller.grid.frees.sum() == mapped
    for _ in range(40):
        obs = ReadRecorder(world.step(action))
        action = controller.act(obs)
        if action is None:
            break
        assert camera_keys_read(obs) == {"depth"}
    assert controller.status == "reached", controller.give_up_reason

    # A reset without an observation maps the rig at the next act (the agent's new sub-goal).
    controller.reset(RelativePose(0.0, 1.0))
    obs = ReadRecorder(world.observe())
    controller.act(obs)
    assert len(camera_keys_read(obs)) == 6


def test_forward_sensing_renders_only_camera_0_of_a_lazy_observation() -> None:
    """With a lazily rendered observation (camera 0 and the rest of the rig as two groups), a driving
    step renders one group."""
    from imaginenav.core.observations import LazyObservation

    world = GridWorld(make_spec(6))
    controller = GeometricController(camera_spec=world.spec)

    def lazy(obs: dict) -> LazyObservation:
        rest = [f"depth_{k}" for k in range(1, 6)]
        eager = {"gps": obs["gps"], "compass": obs["compass"]}
        return LazyObservation(eager, [(["depth"], lambda: {"depth": obs["depth"]}), (rest, lambda: {k: obs[k] for k in rest})])

    first = lazy(world.observe())
    controller.reset(RelativePose(0.0, 2.0), first)
    assert first.renders == 2
    action = controller.act(first)
    obs = lazy(world.step(action))
    controller.act(obs)
    assert obs.renders == 1 and obs.is_rendered("depth") and not obs.is_rendered("depth_1")


def test_rig_sensing_reads_every_camera_on_every_act() -> None:
    world = GridWorld(make_spec(6))
    controller = GeometricController(GeometricControllerConfig(sensing="rig"), camera_spec=world.spec)
    obs = ReadRecorder(world.observe())
    controller.reset(RelativePose(0.0, 2.0), obs)
    assert camera_keys_read(obs) == set()  # the rig is mapped on act, as before
    for _ in range(3):
        action = controller.act(obs)
        assert action is not None and len(camera_keys_read(obs)) == 6
        obs = ReadRecorder(world.step(action))
    with pytest.raises(ValueError, match="sensing 'all'"):
        GeometricControllerConfig(sensing="all")


@pytest.mark.parametrize("sensing", ["forward", "rig"])
def test_incremental_plan_equals_a_rebuild_on_every_act(sensing: str) -> None:
    """Around a wall and through clutter: each act's clearance equals the from-scratch clearance (capped
    where costs stop depending on it), and its path costs what a fresh whole-grid Dijkstra from the
    agent's cell finds; not every act searches."""
    from imaginenav.mapping.costmap import clearance_reach
    from imaginenav.mapping.planning import clearance_map, grid_distances, path_cost

    world = GridWorld(make_spec(6))
    world.add_box(-0.6, -1.1, 0.6, -0.9)
    world.add_box(0.9, -2.2, 1.1, -1.6)
    world.add_box(-1.3, -1.9, -0.9, -1.7)
    config = GeometricControllerConfig(sensing=sensing)
    controller = GeometricController(config, camera_spec=world.spec)
    obs = world.observe()
    controller.reset(RelativePose(0.0, 2.4), obs)
    reach = clearance_reach(config.grid.agent_radius, config.costs)
    acts = 0
    for _ in range(50):
        action = controller.act(obs)
        if action is None:
            break
        acts += 1
        grid = controller.grid
        clearance = clearance_map(grid.occupied(), grid.cell_size)
        np.testing.assert_array_equal(controller.costmap.clearance, np.minimum(clearance, reach))
        cost, passable = path_cost(clearance, config.grid.agent_radius, config.costs)
        (row,), (col,), _ = grid.index(controller.path[:1])
        distances, _ = grid_distances(cost, passable, int(row * grid.cells + col), grid.cell_size)
        assert controller.planner.cost == pytest.approx(distances[controller.planner.near_goal & passable].min(), rel=1e-9)
        obs = world.step(action)
    assert controller.status == "reached", controller.give_up_reason
    assert world.collisions <= 1
    assert 1 <= controller.planner.searches < acts
