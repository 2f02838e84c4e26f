"""Conversions between habitat-lab's observations/metrics/actions/agent states and ours, hand-worked."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from imaginenav.core.geometry import quat_from_yaw
from imaginenav.core.observations import agent_pose
from imaginenav.core.types import Action
from imaginenav.envs.habitat.mapping import (
    agent_state_to_world,
    depth_to_metres,
    episode_gps_compass,
    episode_to_world,
    goal_id_offset,
    habitat_action_id,
    instance_category_lut,
    map_metrics,
    map_observations,
    our_category_table,
    quat_to_xyzw,
    to_habitat_action,
    world_to_episode,
)

HM3D_TABLE = {"chair": 0, "bed": 1, "plant": 2, "toilet": 3, "tv_monitor": 4, "sofa": 5}


def test_actions_map_to_habitat_names_and_ids():
    assert to_habitat_action(0) == "stop"
    assert to_habitat_action(Action.MOVE_FORWARD) == "move_forward"
    assert to_habitat_action({"action": 2}) == "turn_left"
    assert to_habitat_action(np.int64(3)) == "turn_right"
    assert to_habitat_action("LOOK_UP") == "look_up"
    assert to_habitat_action({"action": "look_down"}) == "look_down"
    assert habitat_action_id("turn_right") == 3
    with pytest.raises(ValueError, match="unknown action 9"):
        to_habitat_action(9)
    with pytest.raises(ValueError, match="unknown action name"):
        to_habitat_action("jump")
    with pytest.raises(ValueError, match="'action' key"):
        to_habitat_action({"act": 1})


def test_depth_to_metres():
    normalized = np.array([[0.0, 0.5], [1.0, 0.25]], np.float32)
    m = depth_to_metres(normalized, 0.5, 5.0, normalized=True)
    assert m.shape == (2, 2, 1) and m.dtype == np.float32
    np.testing.assert_allclose(m[..., 0], [[0.5, 2.75], [5.0, 1.625]])
    raw = np.array([[0.0, 2.0], [9.0, np.float32(4.999)]], np.float32)[..., None]
    np.testing.assert_allclose(depth_to_metres(raw, 0.5, 5.0, normalized=False)[..., 0], [[0.5, 2.0], [5.0, 4.999]], rtol=1e-6)
    with pytest.raises(ValueError, match="depth must be"):
        depth_to_metres(np.zeros((2, 2, 3)), 0.5, 5.0, False)


def test_map_observations():
    rgba = np.zeros((4, 6, 4), np.uint8)
    rgba[..., 0] = 200
    rgba[..., 3] = 255
    sem = np.array([[0, 1, 2, 5, 7, 1]] * 4, np.uint32)
    obs = {
        "rgb": rgba,
        "depth": np.full((4, 6, 1), 0.5, np.float32),
        "rgb_1": rgba[..., :3],
        "depth_1": np.full((4, 6, 1), 1.0, np.float32),
        "semantic": sem[..., None],
        "objectgoal": np.array([4]),
        "gps": np.array([1.5, -0.5], np.float64),
        "compass": np.array([0.3], np.float64),
        "unrelated": 3,
    }
    lut = instance_category_lut([(1, "chair"), (2, "TV"), (5, "couch")], our_category_table(HM3D_TABLE))
    out = map_observations(obs, depth_normalized=True, num_cameras=2, category_lut=lut, goal_offset=1)
    assert out["rgb"].shape == (4, 6, 3) and out["rgb"].dtype == np.uint8 and out["rgb"][0, 0, 0] == 200
    assert out["depth"].shape == (4, 6, 1) and out["depth"][0, 0, 0] == pytest.approx(2.75)
    assert out["depth_1"][0, 0, 0] == pytest.approx(5.0) and out["rgb_1"].shape == (4, 6, 3)
    assert out["semantic"].dtype == np.int32 and out["semantic"].shape == (4, 6, 1)
    assert out["category"][0, :, 0].tolist() == [0, 1, 5, 6, 0, 1]  # 7 is beyond the LUT: none
    assert out["objectgoal"].tolist() == [5] and out["objectgoal"].dtype == np.int64  # tv_monitor
    assert out["gps"].dtype == np.float32 and out["gps"].shape == (2,)
    assert out["compass"].shape == (1,) and "unrelated" not in out
    pose = agent_pose(out)
    assert (pose.dx, pose.dy) == pytest.approx((-0.5, 1.5)) and pose.theta == pytest.approx(0.3)


def test_goal_ids_are_shifted_off_zero_in_one_place():
    assert goal_id_offset(HM3D_TABLE) == 1
    assert our_category_table(HM3D_TABLE) == {"chair": 1, "bed": 2, "plant": 3, "toilet": 4, "tv_monitor": 5, "sofa": 6}
    assert goal_id_offset({"chair": 1, "bed": 2}) == 0
    assert our_category_table({"chair": 1}) == {"chair": 1}


def test_map_metrics():
    got = map_metrics(
        {
            "distance_to_goal": 1.25,
            "success": 1.0,
            "spl": np.float32(0.5),
            "top_down_map": {"map": 1},
            "collisions": {"count": 2},
        }
    )
    assert got["distance_to_goal"] == 1.25 and got["success"] == 1.0 and got["spl"] == 0.5
    assert math.isnan(got["soft_spl"])
    assert "top_down_map" not in got and "collisions" not in got
    assert all(isinstance(v, float) for v in got.values())


def test_quaternion_forms():
    q = quat_from_yaw(0.7)
    npq_like = SimpleNamespace(w=q[3], x=q[0], y=q[1], z=q[2])
    magnum_like = SimpleNamespace(vector=(q[0], q[1], q[2]), scalar=q[3])
    for form in (q, np.array(q), npq_like, magnum_like):
        assert quat_to_xyzw(form) == pytest.approx(q)
    with pytest.raises(ValueError, match="4 numbers"):
        quat_to_xyzw([0, 1, 0])
    pos, yaw = agent_state_to_world(np.array([1.0, 0.1, 2.0]), npq_like)
    assert yaw == pytest.approx(0.7) and pos.tolist() == [1.0, 0.1, 2.0]


START = [1.0, 0.2, 3.0]
START_ROT = quat_from_yaw(math.pi / 2)  # facing -x


def test_world_to_episode_hand_worked():
    # 2 m ahead of a start that faces -x, same heading.
    p, yaw = world_to_episode(START, START_ROT, [-1.0, 0.2, 3.0], math.pi / 2)
    np.testing.assert_allclose(p, [0.0, 0.0, -2.0], atol=1e-12)
    assert yaw == pytest.approx(0.0)
    # 1 m to its right (facing -x, right is -z), 0.1 m higher, turned right by 90°.
    p, yaw = world_to_episode(START, START_ROT, [1.0, 0.3, 2.0], 0.0)
    np.testing.assert_allclose(p, [1.0, 0.1, 0.0], atol=1e-12)
    assert yaw == pytest.approx(-math.pi / 2)


def test_episode_to_world_is_the_inverse():
    rng = np.random.default_rng(0)
    for _ in range(20):
        p = rng.uniform(-5, 5, 3)
        yaw = rng.uniform(-math.pi, math.pi)
        world, world_yaw, quat = episode_to_world(START, START_ROT, p, yaw)
        back, back_yaw = world_to_episode(START, START_ROT, world, world_yaw)
        np.testing.assert_allclose(back, p, atol=1e-9)
        assert math.remainder(back_yaw - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
        assert quat == pytest.approx(quat_from_yaw(world_yaw))
    world, world_yaw, _ = episode_to_world(START, START_ROT, [0.0, 0.0, -2.0], 0.0)
    np.testing.assert_allclose(world, [-1.0, 0.2, 3.0], atol=1e-12)


def _rotate(q_xyzw, v):
    x, y, z, w = q_xyzw
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    return r @ np.asarray(v, float)


def test_gps_compass_match_habitats_sensors():
    # Hand-worked: 2 m forward and 1 m right of the start, turned left by 90°.
    gps, compass = episode_gps_compass(START, START_ROT, [-1.0, 0.2, 2.0], quat_from_yaw(math.pi))
    np.testing.assert_allclose(gps, [2.0, 1.0], atol=1e-6)
    assert compass == pytest.approx(math.pi / 2)
    # habitat's EpisodicGPSSensor: rotate (p - start) by the start rotation's inverse, return [-z, x].
    rng = np.random.default_rng(1)
    inv = [-START_ROT[0], -START_ROT[1], -START_ROT[2], START_ROT[3]]
    for _ in range(10):
        p = np.array(START) + rng.uniform(-4, 4, 3) * [1, 0, 1]
        local = _rotate(inv, p - np.array(START))
        gps, _ = episode_gps_compass(START, START_ROT, p, quat_from_yaw(0.3))
        np.testing.assert_allclose(gps, [-local[2], local[0]], atol=1e-6)


def test_instance_category_lut():
    ours = our_category_table(HM3D_TABLE)
    lut = instance_category_lut(
        [(1, "chair"), (2, "TV"), (5, "Couch"), (3, "wall"), (4, "potted plant"), (6, "tv_monitor")], ours
    )
    assert lut.tolist() == [0, 1, 5, 0, 3, 6, 5]
    assert instance_category_lut([], ours).tolist() == [0]
