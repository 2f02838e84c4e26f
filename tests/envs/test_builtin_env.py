"""The built-in env: conformance, habitat's rules, the Gymnasium face, the Benchmark loop."""

import math

import numpy as np
import pytest

from imaginenav.agents.baselines import ShortestPathOracleAgent
from imaginenav.core.types import Action
from imaginenav.envs.base import NavEnv, SceneIntrospection, TopDownMap
from imaginenav.envs.builtin import Benchmark, BodyState, BuiltinEnvConfig, BuiltinNavEnv
from imaginenav.envs.conformance import check_gym_env, check_nav_env
from imaginenav.envs.gym_env import ObjectNavGymEnv
from imaginenav.world.config import SensorConfig, SimConfig

pytestmark = pytest.mark.gl


def make_env(root, rig=False, **kw):
    sensor = SensorConfig(width=64, height=64, rig_headings_deg=SensorConfig.panorama_headings(6) if rig else (0.0,))
    return BuiltinNavEnv(BuiltinEnvConfig(dataset_root=str(root), split="val", sim=SimConfig(sensor=sensor), **kw))


@pytest.mark.parametrize("rig", [False, True])
def test_builtin_env_conforms(builtin_dataset, rig):
    env = make_env(builtin_dataset, rig=rig)
    check_nav_env(env)
    env.close()


def test_builtin_scene_introspection_in_world_and_episode_frames(builtin_dataset):
    env = make_env(builtin_dataset)
    assert isinstance(env, SceneIntrospection) and env.trajectory.shape == (0, 3)  # nothing before the first reset
    assert env.max_steps == 500 and env.has_semantics is True
    env.reset()
    assert isinstance(env, NavEnv) and isinstance(env.agent_state, BodyState)
    for action in (Action.TURN_LEFT, Action.MOVE_FORWARD, Action.MOVE_FORWARD):
        env.step(int(action))
    world = np.asarray([env.episode_to_world_pose(p, 0.0)[0] for p in env.trajectory])
    # The trajectory is in the episode frame; taken to the world it is where the body went.
    np.testing.assert_allclose(world[-1], env.agent_state.position, atol=1e-9)
    np.testing.assert_allclose(world[0], env.current_episode.start_position, atol=1e-9)
    top = env.top_down_map()
    assert isinstance(top, TopDownMap) and top.plan is env.scene.scene and top.navigable is env.scene.grid.navigable
    points = env.goal_view_points(env.current_episode.object_category)
    assert points.shape[1] == 3 and len(points) > 0
    env.close()


def test_gym_face_passes_gymnasium_check_env(builtin_dataset):
    env = ObjectNavGymEnv(make_env(builtin_dataset))
    check_gym_env(env)
    obs, info = env.reset(seed=3)
    obs2, info2 = env.reset(seed=3)
    assert info["episode_id"] == info2["episode_id"] and np.array_equal(obs["rgb"], obs2["rgb"])
    _, _, terminated, truncated, _ = env.step(int(Action.STOP))
    assert terminated and not truncated
    env.close()


def test_walking_into_a_wall_never_passes_or_slides(builtin_dataset):
    env = make_env(builtin_dataset)
    env.reset()
    grid = env.scene.grid
    collided_once = False
    for _ in range(60):
        before = env.agent_state.position.copy()
        env.step(int(Action.MOVE_FORWARD))
        after = env.agent_state.position
        moved = np.linalg.norm(after - before)
        assert grid.is_navigable(after), "agent left the navigable area"
        assert moved <= 0.25 + 1e-6
        if env.get_metrics()["collisions"] and moved < 0.25 - 1e-6:
            collided_once = True
            # No sliding: a shortened step stays on the line it was taken along.
            forward = np.array([-math.sin(env.agent_state.yaw), 0, -math.cos(env.agent_state.yaw)])
            lateral = (after - before) - np.dot(after - before, forward) * forward
            assert np.linalg.norm(lateral) < 1e-6
    assert collided_once, "60 steps straight ahead never hit a wall"
    env.close()


def test_step_limit_ends_the_episode(builtin_dataset):
    sensor = SensorConfig(width=32, height=32)
    env = BuiltinNavEnv(BuiltinEnvConfig(dataset_root=str(builtin_dataset), sim=SimConfig(sensor=sensor, max_steps=5)))
    env.reset()
    for _ in range(5):
        env.step(int(Action.TURN_LEFT))
    assert env.episode_over and env.get_metrics()["success"] == 0
    env.close()


def test_goal_override_and_unknown_goal(builtin_dataset):
    env = make_env(builtin_dataset)
    episode = env.episodes[0]
    other = [c for c in env.dataset.categories_in_scene(episode.scene_id) if c != episode.object_category][0]
    obs = env.reset(episode_id=episode.episode_id, goal=other)
    assert env.current_episode.object_category == other
    assert int(obs["objectgoal"][0]) == env.category_table[other]
    with pytest.raises(LookupError, match="it has"):
        env.reset(episode_id=episode.episode_id, goal="spaceship")
    env.close()


def test_shortest_path_oracle_solves_every_episode(builtin_dataset):
    env = make_env(builtin_dataset)
    results = Benchmark(env).run(ShortestPathOracleAgent(env))
    assert len(results) == len(env.episodes)
    assert all(r["success"] == 1.0 for r in results), [(r["episode_id"], r["distance_to_goal"]) for r in results]
    assert np.mean([r["spl"] for r in results]) >= 0.9
    env.close()


def test_an_episode_starting_off_the_navigable_floor_is_refused_not_moved(builtin_dataset):
    import dataclasses

    from imaginenav.envs.builtin import BuiltinEnvConfig, BuiltinNavEnv
    from imaginenav.world.config import SensorConfig, SimConfig
    from imaginenav.world.episodes import DatasetError, read_dataset

    dataset = read_dataset(builtin_dataset, "val")
    first = dataset.episodes[0]
    sim = SimConfig(sensor=SensorConfig(width=16, height=16))
    for start in ([500.0, 0.0, 500.0], [first.start_position[0], first.start_position[1] + 3.0, first.start_position[2]]):
        dataset.episodes[0] = dataclasses.replace(first, start_position=start)
        env = BuiltinNavEnv(BuiltinEnvConfig(dataset_root=str(builtin_dataset), split="val", sim=sim), dataset=dataset)
        try:
            with pytest.raises(DatasetError, match=rf"episode {first.episode_id} .*not on the house's navigable floor"):
                env.reset(episode_id=first.episode_id)
        finally:
            env.close()


@pytest.mark.slow  # tests/test_reliability.py runs the same refusal fast (CI keeps under 15 minutes)
def test_an_episode_whose_goal_view_points_are_all_off_the_floor_is_refused_not_snapped(builtin_dataset):
    import copy

    from imaginenav.world.episodes import DatasetError, read_dataset

    dataset = read_dataset(builtin_dataset, "val")
    first = dataset.episodes[0]
    goals = dataset.goals_for(first.scene_id, first.object_category)
    points = [vp.agent_state.position for g in goals for vp in g.view_points]
    assert len(points) > 1
    sim = SimConfig(sensor=SensorConfig(width=16, height=16))

    def env_with(move) -> BuiltinNavEnv:
        moved = copy.deepcopy(goals)
        for i, vp in enumerate(vp for g in moved for vp in g.view_points):
            vp.agent_state.position = move(i, list(vp.agent_state.position))
        edited = copy.deepcopy(dataset)
        edited.goals_by_category[first.goals_key] = moved
        return BuiltinNavEnv(BuiltinEnvConfig(dataset_root=str(builtin_dataset), split="val", sim=sim), dataset=edited)

    for move in (
        lambda i, p: [500.0, p[1], 500.0],  # outside the house
        lambda i, p: [p[0], p[1] + 3.0, p[2]],  # above the floor (on the next storey, were there one)
    ):
        env = env_with(move)
        try:
            with pytest.raises(DatasetError, match=rf"episode {first.episode_id} .*goal '{first.object_category}': none of its"):
                env.reset(episode_id=first.episode_id)
        finally:
            env.close()
    # Some view points off the grid (a coarser grid than the dataset's) are snapped as before.
    env = env_with(lambda i, p: p if i == 0 else [500.0, p[1], 500.0])
    try:
        env.reset(episode_id=first.episode_id)
        assert np.isfinite(env.get_metrics()["distance_to_goal"])
    finally:
        env.close()
