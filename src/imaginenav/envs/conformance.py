"""The conformance check every env adapter passes (in the spirit of Gymnasium's ``check_env``).

``check_nav_env(env)`` checks both env contracts of ``envs.base``: the ``NavEnv`` members, the
observation contract (``imaginenav.core.observations``), the habitat-style episode API (``max_steps``,
``episodes``, ``reset(episode_id=..., goal=...)``) and the metrics, over a short episode; and, for an
env that is a ``SceneIntrospection``, its top-down map, trajectory, world poses and goal view points.
It raises ``AssertionError`` naming the first thing that is wrong. ``check_gym_env`` runs
Gymnasium's own ``check_env`` on the Gymnasium face.
"""

from __future__ import annotations

import inspect
import math
from typing import Any

import numpy as np

from imaginenav.core.geometry import wrap_angle, yaw_from_quat
from imaginenav.core.observations import agent_pose, camera_key, episode_position
from imaginenav.core.types import Action
from imaginenav.envs.base import EpisodeSpec, GoalChangeError, NavEnv, SceneIntrospection, TopDownMap

__all__ = ["check_nav_env", "check_scene_introspection", "check_gym_env"]

METRIC_KEYS = ("distance_to_goal", "success", "spl", "soft_spl", "num_steps")
NAV_ENV_MEMBERS = (
    "camera_spec",
    "category_table",
    "has_semantics",
    "max_steps",
    "episodes",
    "episodes_with_goal",
    "reset",
    "step",
    "episode_over",
    "current_episode",
    "get_metrics",
    "render_episode_pose",
    "close",
)
_ABSENT = object()


def _check_members(env: Any) -> None:
    # Looked up statically: reading a property such as `current_episode` before the first reset may raise.
    missing = [name for name in NAV_ENV_MEMBERS if inspect.getattr_static(env, name, _ABSENT) is _ABSENT]
    assert not missing, f"{type(env).__name__} lacks NavEnv members {missing}"


def _check_obs(env: NavEnv, obs: dict[str, np.ndarray]) -> None:
    spec = env.camera_spec
    h, w = spec.intrinsics.height, spec.intrinsics.width
    for k in range(len(spec.rig_headings)):
        rgb, depth = obs.get(camera_key("rgb", k)), obs.get(camera_key("depth", k))
        assert rgb is not None and depth is not None, f"camera {k}: rgb/depth missing"
        assert rgb.shape == (h, w, 3) and rgb.dtype == np.uint8, f"{camera_key('rgb', k)}: {rgb.shape} {rgb.dtype}"
        assert depth.shape == (h, w, 1) and depth.dtype == np.float32, f"{camera_key('depth', k)}: {depth.shape} {depth.dtype}"
        assert depth.min() >= spec.min_depth - 1e-4 and depth.max() <= spec.max_depth + 1e-4, "depth outside the sensor range"
        for name in ("semantic", "category"):
            sem = obs.get(camera_key(name, k))
            if sem is not None:
                assert sem.shape == (h, w, 1) and np.issubdtype(sem.dtype, np.integer), (
                    f"{camera_key(name, k)}: {sem.shape} {sem.dtype}"
                )
    assert obs["gps"].shape == (2,) and obs["gps"].dtype == np.float32, "gps must be (2,) float32"
    assert obs["compass"].shape == (1,) and obs["compass"].dtype == np.float32, "compass must be (1,) float32"
    assert -math.pi - 1e-5 <= float(obs["compass"][0]) <= math.pi + 1e-5, "compass outside [-pi, pi]"
    assert obs["objectgoal"].shape == (1,) and np.issubdtype(obs["objectgoal"].dtype, np.integer), "objectgoal must be (1,) int"
    assert int(obs["objectgoal"][0]) in set(env.category_table.values()), "objectgoal id not in the category table"


def check_scene_introspection(env: SceneIntrospection, episode: EpisodeSpec, obs: dict[str, np.ndarray], num_steps: int) -> None:
    """Check ``env``'s ``SceneIntrospection`` members against its current ``episode``, ``num_steps``
    steps in, ``obs`` the last observation."""
    traj = np.asarray(env.trajectory, dtype=float)
    assert traj.shape == (num_steps + 1, 3), (
        f"trajectory is {traj.shape}, not ({num_steps + 1}, 3): the start and one position per step"
    )
    assert np.allclose(traj[0], 0.0, atol=1e-4), "trajectory does not start at the episode frame's origin"
    gps_position = episode_position(agent_pose(obs))
    assert np.allclose(traj[-1][[0, 2]], gps_position[[0, 2]], atol=1e-3), "trajectory's last position is not where gps says"
    world, yaw = env.episode_to_world_pose([0.0, 0.0, 0.0], 0.0)
    assert np.allclose(world, episode.start_position, atol=1e-4), "episode_to_world_pose of the origin is not the start position"
    assert abs(wrap_angle(yaw - yaw_from_quat(episode.start_rotation))) < 1e-4, (
        "episode_to_world_pose of heading 0 is not the start heading"
    )
    top = env.top_down_map()
    assert isinstance(top, TopDownMap), f"top_down_map() returned {type(top).__name__}, not a TopDownMap"
    nav = np.asarray(top.navigable)
    assert nav.ndim == 2 and nav.dtype == bool and nav.any(), (
        "top_down_map().navigable must be a 2-D bool grid with navigable cells"
    )
    assert top.cell > 0, "top_down_map().cell must be positive"
    col = (float(episode.start_position[0]) - top.origin[0]) / top.cell
    row = (float(episode.start_position[2]) - top.origin[1]) / top.cell
    assert 0 <= col < nav.shape[1] and 0 <= row < nav.shape[0], "the start position lies outside the top-down map"
    points = np.asarray(env.goal_view_points(episode.object_category))
    assert points.ndim == 2 and points.shape[1] == 3 and len(points), (
        "goal_view_points must be (N, 3), N > 0, for the episode's goal"
    )


def _check_goal_override(env: NavEnv, episode_id: str) -> None:
    own = env.current_episode.object_category
    env.reset(episode_id=episode_id, goal=own)
    assert env.current_episode.object_category == own, "reset(goal=its own goal) changed the goal"
    for other in sorted(set(env.category_table) - {own}):
        try:
            obs = env.reset(episode_id=episode_id, goal=other)
        except GoalChangeError:
            return  # the env says it cannot change goals: allowed
        except LookupError:
            continue  # this house has no such object
        assert env.current_episode.object_category == other, "reset(goal=...) did not change the episode's goal"
        assert int(obs["objectgoal"][0]) == env.category_table[other], "objectgoal does not name the new goal"
        return


def check_nav_env(env: NavEnv, steps: int = 6) -> None:
    """Run a short episode on ``env`` and check the contracts."""
    _check_members(env)
    assert isinstance(env.max_steps, int) and env.max_steps > steps + 2, f"max_steps must be an int above {steps + 2}"
    assert isinstance(env.has_semantics, bool), "has_semantics must be a bool"
    episodes = list(env.episodes)
    assert episodes, "episodes is empty"
    obs = env.reset()
    assert isinstance(env, NavEnv), "not a NavEnv"
    _check_obs(env, obs)
    assert not env.episode_over, "episode over right after reset"
    assert np.allclose(obs["gps"], 0.0, atol=1e-4) and abs(float(obs["compass"][0])) < 1e-4, "gps/compass not zero at the start"
    episode = env.current_episode
    assert episode.object_category in env.category_table, "episode goal not in the category table"
    assert str(episode.episode_id) in {str(e.episode_id) for e in episodes}, "the episode reset() started is not in episodes"
    with_goal = {str(e.episode_id) for e in env.episodes_with_goal(episode.object_category)}
    assert str(episode.episode_id) in with_goal, "episodes_with_goal(its own goal) leaves out the current episode"
    metrics = env.get_metrics()
    for key in METRIC_KEYS:
        assert key in metrics, f"metric {key!r} missing"
    # A left turn changes the compass by +turn (CCW positive) and leaves gps unchanged.
    before = obs
    obs = env.step(int(Action.TURN_LEFT))
    _check_obs(env, obs)
    turn = float(obs["compass"][0]) - float(before["compass"][0])
    assert turn > 0, "turn_left must increase the compass (CCW positive)"
    assert np.allclose(obs["gps"], before["gps"], atol=1e-4), "a turn moved the agent"
    for _ in range(steps):
        obs = env.step({"action": int(Action.MOVE_FORWARD)})
        _check_obs(env, obs)
    obs = env.step(int(Action.STOP))
    assert env.episode_over, "STOP did not end the episode"
    metrics = env.get_metrics()
    assert metrics["num_steps"] == steps + 2, f"num_steps {metrics['num_steps']} != {steps + 2}"
    assert 0.0 <= metrics["spl"] <= 1.0 and 0.0 <= metrics["soft_spl"] <= 1.0, "spl/soft_spl outside [0, 1]"
    assert metrics["success"] in (0.0, 1.0, True, False), "success must be 0/1"
    try:
        env.step(int(Action.MOVE_FORWARD))
    except RuntimeError:
        pass
    else:  # pragma: no cover - the failure message is the point
        raise AssertionError("step after the episode ended must raise RuntimeError")
    if isinstance(env, SceneIntrospection):
        check_scene_introspection(env, env.current_episode, obs, steps + 2)
    _check_goal_override(env, episode.episode_id)
    # render_episode_pose at the start pose sees what the first observation saw.
    first = env.reset(episode_id=episode.episode_id)
    assert env.current_episode.episode_id == episode.episode_id, "reset(episode_id=...) started another episode"
    views = env.render_episode_pose([0.0, 0.0, 0.0], 0.0)
    assert np.array_equal(views[0].rgb, first["rgb"]), "render_episode_pose at the start differs from the observation"


def check_gym_env(gym_env: Any) -> None:
    """Gymnasium's own checker on the Gymnasium face."""
    from gymnasium.utils.env_checker import check_env

    check_env(gym_env, skip_render_check=True)
