"""The conformance check every env adapter passes (in the spirit of Gymnasium's ``check_env``).

``check_nav_env(env)`` drives a ``NavEnv`` through a short episode and checks the observation
contract (``imaginenav.core.observations``), the habitat-style episode API and the metrics; it
raises ``AssertionError`` naming the first thing that is wrong. ``check_gym_env`` runs Gymnasium's
own ``check_env`` on the Gymnasium face.
"""

from __future__ import annotations

import math

import numpy as np

from imaginenav.core.observations import camera_key
from imaginenav.core.types import Action

__all__ = ["check_nav_env", "check_gym_env"]

METRIC_KEYS = ("distance_to_goal", "success", "spl", "soft_spl", "num_steps")


def _check_obs(env, obs) -> None:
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
                assert sem.shape == (h, w, 1) and np.issubdtype(sem.dtype, np.integer), f"{camera_key(name, k)}: {sem.shape} {sem.dtype}"
    assert obs["gps"].shape == (2,) and obs["gps"].dtype == np.float32, "gps must be (2,) float32"
    assert obs["compass"].shape == (1,) and obs["compass"].dtype == np.float32, "compass must be (1,) float32"
    assert -math.pi - 1e-5 <= float(obs["compass"][0]) <= math.pi + 1e-5, "compass outside [-pi, pi]"
    assert obs["objectgoal"].shape == (1,) and np.issubdtype(obs["objectgoal"].dtype, np.integer), "objectgoal must be (1,) int"
    assert int(obs["objectgoal"][0]) in set(env.category_table.values()), "objectgoal id not in the category table"


def check_nav_env(env, steps: int = 6) -> None:
    """Run a short episode on ``env`` and check the contract."""
    obs = env.reset()
    _check_obs(env, obs)
    assert not env.episode_over, "episode over right after reset"
    assert np.allclose(obs["gps"], 0.0, atol=1e-4) and abs(float(obs["compass"][0])) < 1e-4, "gps/compass not zero at the start"
    episode = env.current_episode
    assert episode.object_category in env.category_table, "episode goal not in the category table"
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
    # render_episode_pose at the start pose sees what the first observation saw.
    first = env.reset(episode_id=episode.episode_id)
    views = env.render_episode_pose([0.0, 0.0, 0.0], 0.0)
    assert np.array_equal(views[0].rgb, first["rgb"]), "render_episode_pose at the start differs from the observation"


def check_gym_env(gym_env) -> None:
    """Gymnasium's own checker on the Gymnasium face."""
    from gymnasium.utils.env_checker import check_env

    check_env(gym_env, skip_render_check=True)
