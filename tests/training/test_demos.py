"""Habitat-Web demonstration files: the real layout read and written, and poses worked by hand.

Sign conventions (core.geometry): habitat world y up, an agent at identity rotation faces -z, yaw
CCW (left) positive; a relative pose (dx, dy, theta) is dx to the right, dy forward, theta the
change of heading CCW positive, all in the agent's frame at the earlier state.
"""

from __future__ import annotations

import gzip
import json
import math

import numpy as np
import pytest

from imaginenav.core.geometry import quat_from_yaw, relative_pose
from imaginenav.core.types import Action
from imaginenav.training.dataset import pair_targets
from imaginenav.training.demos import (
    DemoFormatError,
    action_id,
    demo_episode,
    iter_trajectories,
    pitch_from_quat,
    read_demonstrations,
    trajectory_from_episode,
    write_demonstrations,
)
from imaginenav.world.episodes import scene_basename

SQ = math.sqrt(3.0) / 2.0


def _state(position, yaw, pitch=0.0):
    """An AgentStateSpec as Habitat-Web stores it: body pose + per-sensor poses relative to the body."""
    sensor_rotation = [math.sin(pitch / 2.0), 0.0, 0.0, math.cos(pitch / 2.0)]
    return {
        "position": [float(v) for v in position],
        "rotation": quat_from_yaw(yaw),
        "sensor_data": {
            "rgb": {"position": [0.0, 0.88, 0.0], "rotation": sensor_rotation},
            "depth": {"position": [0.0, 0.88, 0.0], "rotation": sensor_rotation},
        },
    }


def _turn_then_move_replay(start=(1.0, 0.1, 2.0)):
    """Start facing -z; TURN_LEFT 30 deg; MOVE_FORWARD 0.25 m; LOOK_DOWN; STOP."""
    x, y, z = start
    yaw = math.radians(30.0)
    moved = (x - 0.25 * math.sin(yaw), y, z - 0.25 * math.cos(yaw))
    return [
        {"action": "STOP", "agent_state": _state(start, 0.0)},
        {"action": "TURN_LEFT", "agent_state": _state(start, yaw)},
        {"action": "MOVE_FORWARD", "agent_state": _state(moved, yaw)},
        {"action": "LOOK_DOWN", "agent_state": _state(moved, yaw, pitch=-math.radians(30.0))},
        {"action": "STOP", "agent_state": _state(moved, yaw, pitch=-math.radians(30.0))},
    ]


def _episode(episode_id, scene, replay, category="chair"):
    """An episode with exactly the fields of Habitat-Web's objectnav_mp3d_70k content files."""
    return {
        "episode_id": episode_id,
        "scene_id": f"mp3d/{scene}/{scene}.glb",
        "start_position": replay[0]["agent_state"]["position"],
        "start_rotation": replay[0]["agent_state"]["rotation"],
        "info": {"geodesic_distance": 3.2, "euclidean_distance": 2.9, "closest_goal_object_id": 7},
        "goals": [],
        "start_room": None,
        "shortest_paths": None,
        "object_category": category,
        "reference_replay": replay,
        "is_thda": False,
        "scene_dataset": "mp3d",
        "scene_state": None,
        "attempts": 1,
    }


def _write_gz(path, data):
    path.parent.mkdir(parents=True, exist_ok=True)
    with gzip.open(path, "wt", encoding="utf-8") as handle:
        json.dump(data, handle)


@pytest.fixture()
def habitat_web_split(tmp_path):
    """objectnav_mp3d_70k's layout: train/train.json.gz + train/content/{scene}.json.gz."""
    tables = {
        "category_to_task_category_id": {"chair": 0, "table": 1},
        "category_to_mp3d_category_id": {"chair": 3, "table": 5},
    }
    _write_gz(tmp_path / "train" / "train.json.gz", {"episodes": [], **tables})
    straight = [
        {"action": "STOP" if i == 0 else "MOVE_FORWARD", "agent_state": _state((0.0, 0.0, -0.25 * i), 0.0)} for i in range(6)
    ]
    goal = {"object_id": 7, "object_category": "chair", "position": [0, 0, -3], "view_points": []}
    _write_gz(
        tmp_path / "train" / "content" / "17DRP5sb8fy.json.gz",
        {
            "episodes": [_episode("A1:1", "17DRP5sb8fy", _turn_then_move_replay()), _episode("A1:2", "17DRP5sb8fy", straight)],
            "goals_by_category": {"17DRP5sb8fy.glb_chair": [goal]},
            **tables,
        },
    )
    _write_gz(
        tmp_path / "train" / "content" / "1LXtFkjw3qL.json.gz",
        {"episodes": [_episode("B2:1", "1LXtFkjw3qL", straight, category="table")], **tables},
    )
    return tmp_path


def test_relative_pose_of_a_turn_then_a_move_is_hand_computed():
    replay = _turn_then_move_replay()
    s0, s2 = replay[0]["agent_state"], replay[2]["agent_state"]
    from imaginenav.core.geometry import yaw_from_quat

    rel = relative_pose(s0["position"], yaw_from_quat(s0["rotation"]), s2["position"], yaw_from_quat(s2["rotation"]))
    # Turned 30 deg left then 0.25 m forward: 0.125 m to the LEFT (dx < 0), 0.2165 m ahead, theta +30 deg.
    assert rel.dx == pytest.approx(-0.125, abs=1e-9)
    assert rel.dy == pytest.approx(0.25 * SQ, abs=1e-9)
    assert rel.theta == pytest.approx(math.radians(30.0), abs=1e-9)
    # From the turned state the same move is straight ahead.
    s1 = replay[1]["agent_state"]
    rel = relative_pose(s1["position"], yaw_from_quat(s1["rotation"]), s2["position"], yaw_from_quat(s2["rotation"]))
    assert (rel.dx, rel.dy, rel.theta) == pytest.approx((0.0, 0.25, 0.0), abs=1e-9)


def test_reader_yields_expected_trajectories_and_pairs(habitat_web_split):
    for path, split in ((habitat_web_split, "train"), (habitat_web_split / "train" / "train.json.gz", None)):
        dataset = read_demonstrations(path, split)
        assert [ep.episode_id for ep in dataset.episodes] == ["A1:1", "A1:2", "B2:1"]
    assert dataset.category_to_task_category_id == {"chair": 0, "table": 1}
    assert dataset.category_to_scene_annotation_category_id == {"chair": 3, "table": 5}
    assert "17DRP5sb8fy.glb_chair" in dataset.goals_by_category
    assert dataset.episodes[0].extra["attempts"] == 1

    trajectories = list(iter_trajectories(dataset.episodes))
    first = trajectories[0]
    assert first.house == "17DRP5sb8fy" and first.object_category == "chair"
    assert list(first.actions) == [Action.STOP, Action.TURN_LEFT, Action.MOVE_FORWARD, Action.LOOK_DOWN, Action.STOP]
    assert np.allclose(np.degrees(first.yaws), [0, 30, 30, 30, 30])
    assert np.allclose(np.degrees(first.pitches), [0, 0, 0, -30, -30])
    assert np.allclose(first.positions[2], [1.0 - 0.125, 0.1, 2.0 - 0.25 * SQ])

    frames, targets = pair_targets(first, T=2)
    assert list(frames) == [0, 1, 2]
    assert targets[0] == pytest.approx([-0.125, 0.25 * SQ, math.radians(30.0)], abs=1e-6)
    assert targets[1] == pytest.approx([0.0, 0.25, 0.0], abs=1e-6)
    assert targets[2] == pytest.approx([0.0, 0.0, 0.0], abs=1e-6)

    straight = trajectories[2]
    frames, targets = pair_targets(straight, T=3)
    assert list(frames) == [0, 1, 2]
    assert np.allclose(targets, [[0.0, 0.75, 0.0]] * 3, atol=1e-6)

    only_b = read_demonstrations(habitat_web_split, "train", scenes=["1LXtFkjw3qL"])
    assert [ep.episode_id for ep in only_b.episodes] == ["B2:1"]


def test_write_then_read_round_trips_in_habitat_layout(habitat_web_split, tmp_path):
    dataset = read_demonstrations(habitat_web_split, "train")
    out = tmp_path / "written"
    split_file = write_demonstrations(
        out,
        "train",
        dataset.episodes,
        category_to_task_category_id=dataset.category_to_task_category_id,
        goals_by_category=dataset.goals_by_category,
    )
    assert split_file == out / "train" / "train.json.gz"
    with gzip.open(out / "train" / "content" / "17DRP5sb8fy.json.gz", "rt") as handle:
        content = json.load(handle)
    raw = content["episodes"][0]
    # The keys habitat's ObjectGoalNavEpisode and ReplayActionSpec / AgentStateSpec take.
    assert {"episode_id", "scene_id", "start_position", "start_rotation", "object_category", "reference_replay"} <= set(raw)
    assert set(raw["reference_replay"][0]) == {"action", "agent_state"}
    assert set(raw["reference_replay"][0]["agent_state"]) == {"position", "rotation", "sensor_data"}
    assert set(content["category_to_task_category_id"]) == set(content["category_to_scene_annotation_category_id"])
    assert list(content["goals_by_category"]) == ["17DRP5sb8fy.glb_chair"]

    again = read_demonstrations(out, "train")
    assert [ep.episode_id for ep in again.episodes] == [ep.episode_id for ep in dataset.episodes]
    for a, b in zip(iter_trajectories(again.episodes), iter_trajectories(dataset.episodes)):
        assert np.allclose(a.positions, b.positions) and np.allclose(a.yaws, b.yaws)
        assert np.array_equal(a.actions, b.actions) and np.allclose(a.pitches, b.pitches)


def test_episode_without_poses_is_a_clear_error_and_skipped(habitat_web_split):
    dataset = read_demonstrations(habitat_web_split, "train")
    episode = dataset.episodes[1]
    episode.reference_replay[3].position = None
    episode.reference_replay[3].rotation = None
    with pytest.raises(DemoFormatError, match="step 3 has no agent_state"):
        trajectory_from_episode(episode)
    assert [t.episode_id for t in iter_trajectories(dataset.episodes)] == ["A1:1", "B2:1"]


def test_bad_files_and_actions_give_one_line_errors(tmp_path):
    with pytest.raises(DemoFormatError, match="not found"):
        read_demonstrations(tmp_path / "nope.json.gz")
    (tmp_path / "bad.json.gz").write_bytes(b"not gzip")
    with pytest.raises(DemoFormatError, match="cannot read"):
        read_demonstrations(tmp_path / "bad.json.gz")
    with pytest.raises(DemoFormatError, match="unknown ObjectNav action 'jump'"):
        action_id("jump")
    assert action_id("moveForward") == Action.MOVE_FORWARD and action_id("TURN_RIGHT") == Action.TURN_RIGHT


def test_house_of_habitat_web_scene_ids_and_pitch():
    assert scene_basename("mp3d/17DRP5sb8fy/17DRP5sb8fy.glb") == "17DRP5sb8fy"
    assert scene_basename("hm3d/train/00744-1S7LAXRdDqK/1S7LAXRdDqK.basis.glb") == "1S7LAXRdDqK"
    # Pitch does not depend on a yaw composed with it.
    yaw, pitch = 0.7, math.radians(-30)
    qy = np.array(quat_from_yaw(yaw))
    qp = np.array([math.sin(pitch / 2), 0, 0, math.cos(pitch / 2)])
    # Hamilton product qy * qp in [x, y, z, w] order.
    x1, y1, z1, w1 = qy
    x2, y2, z2, w2 = qp
    q = [
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
    ]
    assert pitch_from_quat(q) == pytest.approx(pitch)
    assert pitch_from_quat(qp) == pytest.approx(pitch)


def test_demo_episode_from_poses_round_trips_through_the_files(tmp_path):
    positions = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-0.125, 0.0, -0.25 * SQ], [-0.125, 0.0, -0.25 * SQ]]
    yaws = [0.0, math.radians(30), math.radians(30), math.radians(30)]
    actions = [Action.STOP, Action.TURN_LEFT, Action.MOVE_FORWARD, Action.LOOK_DOWN]
    pitches = [0.0, 0.0, 0.0, -math.radians(30)]
    episode = demo_episode("demo:0", "builtin/house_3.glb", "bed", positions, yaws, actions, pitches=pitches)
    assert [s.action for s in episode.reference_replay] == ["STOP", "TURN_LEFT", "MOVE_FORWARD", "LOOK_DOWN"]
    write_demonstrations(tmp_path, "val", [episode], category_to_task_category_id={"bed": 0})
    (read_back,) = read_demonstrations(tmp_path, "val").episodes
    traj = trajectory_from_episode(read_back)
    assert traj.house == "house_3" and np.allclose(traj.positions, positions)
    assert np.allclose(traj.yaws, yaws) and np.allclose(traj.pitches, pitches)
    assert list(traj.actions) == [int(a) for a in actions]
    with pytest.raises(DemoFormatError, match="one entry per frame"):
        demo_episode("bad", "s.glb", "bed", positions, yaws[:2], actions)
