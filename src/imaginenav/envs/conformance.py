"""The conformance check every env adapter passes (in the spirit of Gymnasium's ``check_env``).

``check_nav_env(env)`` checks both env contracts of ``envs.base``: the ``NavEnv`` members, the
observation contract (``imaginenav.core.observations``), the habitat-style episode API (``max_steps``,
``episodes``, ``reset(episode_id=..., goal=...)``) and the metrics, over a short episode; and, for an
env that is a ``SceneIntrospection``, its top-down map, trajectory, world poses and goal view points.
It raises ``AssertionError`` naming the first thing that is wrong.

Both kinds of observation pass the same checks: a plain dict (Habitat, a robot driver) and a
``LazyObservation`` (the built-in env). For every kind, an observation kept and read after later
steps holds what it held at its own step: the start's rig equals ``render_episode_pose`` at the
origin, and a mid-episode observation equals the one a replay of the same actions reads at once
(no buffer is overwritten, no lazy entry is rendered at a later pose). For a ``LazyObservation``
also: listing its keys (``in``, iteration, ``len``) renders nothing, camera 0 read alone does not
render the rest of the rig, and a group once rendered is not rendered again. ``check_gym_env`` runs
Gymnasium's own ``check_env`` on the Gymnasium face.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from imaginenav.core.geometry import wrap_angle, yaw_from_quat
from imaginenav.core.observations import LazyObservation, agent_pose, camera_key, episode_position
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
CAMERA_CHANNELS = ("rgb", "depth", "semantic", "category")
REPLAY_ACTIONS = (int(Action.TURN_LEFT), int(Action.MOVE_FORWARD), int(Action.TURN_RIGHT))
"""Actions to the mid-episode observation that ``_check_kept_observation`` keeps (then one more step)."""


def _check_members(env: Any) -> None:
    # Looked up statically: reading a property such as `current_episode` before the first reset may raise.
    missing = [name for name in NAV_ENV_MEMBERS if inspect.getattr_static(env, name, _ABSENT) is _ABSENT]
    assert not missing, f"{type(env).__name__} lacks NavEnv members {missing}"


def _check_obs(env: NavEnv, obs: Mapping[str, Any]) -> None:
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


def _camera_entries(env: NavEnv, obs: Any, cameras: range | None = None) -> dict[str, np.ndarray]:
    """Copies of every camera entry ``obs`` has (all rig cameras, or ``cameras``), reading them."""
    ks = range(len(env.camera_spec.rig_headings)) if cameras is None else cameras
    keys = [camera_key(c, k) for k in ks for c in CAMERA_CHANNELS]
    return {key: np.array(obs[key]) for key in keys if key in obs}


def _check_lazy_listing(env: NavEnv, obs: LazyObservation) -> None:
    """Keys are listed without rendering; camera 0 alone renders camera 0 alone; once is enough."""
    spec = env.camera_spec
    cameras = len(spec.rig_headings)
    assert obs.renders == 0, "a LazyObservation was rendered before anything read it"
    listed = list(obs)
    assert len(obs) == len(listed) == len(set(listed)), "a LazyObservation's len() or iteration repeats or misses keys"
    needed = [camera_key(c, k) for k in range(cameras) for c in ("rgb", "depth")]
    missing = [key for key in needed if key not in obs or key not in listed]
    assert not missing, f"a LazyObservation does not list {missing}"
    camera_keys = [key for key in listed if any(key == camera_key(c, k) for k in range(cameras) for c in CAMERA_CHANNELS)]
    assert obs.renders == 0 and not any(obs.is_rendered(key) for key in camera_keys), (
        "listing a LazyObservation's keys (in, iteration, len) rendered camera entries"
    )
    obs["rgb"]
    assert obs.renders == 1, f"reading camera 0's rgb rendered {obs.renders} groups, not one"
    zero = {camera_key(c, 0) for c in CAMERA_CHANNELS}
    rendered = [key for key in camera_keys if key not in zero and obs.is_rendered(key)]
    assert not rendered, f"reading camera 0 alone also rendered {rendered[:4]} (the rest of the rig)"
    assert all(obs.is_rendered(key) for key in camera_keys if key in zero), (
        "reading camera 0's rgb left its other channels unrendered"
    )
    for key in camera_keys:
        obs[key]
    total = obs.renders
    for key in camera_keys:
        obs[key]
    assert obs.renders == total, "reading a LazyObservation's entries a second time rendered them again"


def _check_same_entries(kept: dict[str, np.ndarray], fresh: dict[str, np.ndarray], what: str) -> None:
    assert kept.keys() == fresh.keys(), f"{what}: entries {sorted(kept)} != {sorted(fresh)}"
    for key in kept:
        assert np.array_equal(kept[key], fresh[key]), f"{what}: {key!r} differs"


def _check_start_rig(env: NavEnv, first: Any) -> None:
    """``first`` (the reset's observation, read only now, after later steps) against
    ``render_episode_pose`` at the origin: rgb of every camera (and, for a LazyObservation, whose
    entries come from that renderer, every channel)."""
    spec = env.camera_spec
    entries = _camera_entries(env, first)
    views = env.render_episode_pose([0.0, 0.0, 0.0], 0.0, heading_offsets=tuple(spec.rig_headings))
    assert len(views) == len(spec.rig_headings), "render_episode_pose gave a view count other than the rig's"
    lazy = isinstance(first, LazyObservation)
    for k, view in enumerate(views):
        rendered: dict[str, np.ndarray | None] = {
            "rgb": view.rgb,
            "depth": view.depth[..., None],
            "semantic": None if view.semantic is None else view.semantic[..., None],
            "category": None if view.category is None else view.category[..., None],
        }
        for channel in CAMERA_CHANNELS if lazy else ("rgb",):
            key, expected = camera_key(channel, k), rendered[channel]
            if key not in entries or expected is None:
                continue
            assert np.array_equal(entries[key], expected), (
                f"the start's {key!r}, read after later steps, differs from render_episode_pose at the start"
            )


def _check_kept_observation(env: NavEnv, episode_id: str) -> None:
    """An observation kept and read after later steps equals the one a replay reads at once."""
    env.reset(episode_id=episode_id)
    for action in REPLAY_ACTIONS[:-1]:
        kept = env.step(action)
    env.step(REPLAY_ACTIONS[-1])
    env.step(int(Action.MOVE_FORWARD))
    late = _camera_entries(env, kept)
    env.reset(episode_id=episode_id)
    for action in REPLAY_ACTIONS[:-1]:
        fresh = env.step(action)
    _check_same_entries(late, _camera_entries(env, fresh), "an observation read after two later steps vs read at once")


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
    first = obs  # kept unread: its rig is read after later steps (_check_start_rig)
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
    if isinstance(obs, LazyObservation):
        _check_lazy_listing(env, obs)
    _check_obs(env, obs)
    turn = float(obs["compass"][0]) - float(before["compass"][0])
    assert turn > 0, "turn_left must increase the compass (CCW positive)"
    assert np.allclose(obs["gps"], before["gps"], atol=1e-4), "a turn moved the agent"
    for _ in range(steps):
        obs = env.step({"action": int(Action.MOVE_FORWARD)})
        _check_obs(env, obs)
    _check_start_rig(env, first)
    _check_obs(env, first)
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
    _check_kept_observation(env, episode.episode_id)


def check_gym_env(gym_env: Any) -> None:
    """Gymnasium's own checker on the Gymnasium face."""
    from gymnasium.utils.env_checker import check_env

    check_env(gym_env, skip_render_check=True)
