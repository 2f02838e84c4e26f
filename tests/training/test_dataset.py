"""The pairs builder: filters, house split, shards, manifest and resume, on constructed trajectories."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from imaginenav.core.geometry import camera_to_world
from imaginenav.core.types import Action, Intrinsics, View
from imaginenav.training.dataset import (
    PairFilters,
    PairsDatasetError,
    PairShards,
    build_dataset,
    depth_score,
    epoch_order,
    read_manifest,
)
from imaginenav.training.demos import Trajectory

torch.set_num_threads(2)

INTR = Intrinsics.from_hfov(16, 16, 79.0)
WALL_X = -0.5  # views from x < WALL_X face a wall 0.6 m away


class FakeRenderer:
    """Depth from the pose: a wall 0.6 m ahead when x < WALL_X, open (4 m) elsewhere; colour codes the frame."""

    def __init__(self, fail_after: int | None = None) -> None:
        self.calls = 0
        self.fail_after = fail_after

    def __call__(self, scene_id, position, yaw):
        if self.fail_after is not None and self.calls >= self.fail_after:
            raise RuntimeError("renderer crashed")
        self.calls += 1
        depth = np.full((16, 16), 0.6 if position[0] < WALL_X else 4.0, dtype=np.float32)
        rgb = np.zeros((16, 16, 3), dtype=np.uint8)
        rgb[..., 0] = int(round(position[2] * -40)) % 256
        rgb[..., 1] = int(round(math.degrees(yaw))) % 256
        return View(rgb=rgb, depth=depth, intrinsics=INTR, camera_to_world=camera_to_world(position, yaw, 0.0, 0.88))


def _walk(episode_id, scene, actions, start=(0.0, 0.0, 0.0), pitch_frames=()):
    """Poses from actions by dead reckoning (0.25 m forward, 30 deg turns, LOOK_DOWN pitches -30 deg)."""
    position = np.array(start, dtype=float)
    yaw, pitch = 0.0, 0.0
    positions, yaws, pitches = [position.copy()], [yaw], [0.0]
    for a in actions:
        if a == Action.MOVE_FORWARD:
            position = position + 0.25 * np.array([-math.sin(yaw), 0.0, -math.cos(yaw)])
        elif a == Action.TURN_LEFT:
            yaw += math.radians(30)
        elif a == Action.TURN_RIGHT:
            yaw -= math.radians(30)
        elif a == Action.LOOK_DOWN:
            pitch -= math.radians(30)
        elif a == Action.LOOK_UP:
            pitch += math.radians(30)
        positions.append(position.copy())
        yaws.append(yaw)
        pitches.append(pitch)
    return Trajectory(
        episode_id=episode_id,
        scene_id=f"mp3d/{scene}/{scene}.glb",
        positions=np.array(positions),
        yaws=np.array(yaws),
        actions=np.array([Action.STOP, *actions]),
        pitches=np.array(pitches),
    )


F, L, R, D, U = Action.MOVE_FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT, Action.LOOK_DOWN, Action.LOOK_UP


def _trajectories():
    # A: 8 forward steps starting at x = -1 facing -z: every view of A faces the wall (x < -0.5).
    a = _walk("A", "house1", [F] * 8, start=(-1.0, 0.0, 0.0))
    # B: open views; turns then forwards: frames whose next T=2 steps turn twice (60 deg) fail |theta| <= 30.
    b = _walk("B", "house1", [L, L, F, F, F, R, F, F], start=(2.0, 0.0, 0.0))
    # C: a look-down at frame 2..3 (pitched frames), and standing still at the end.
    c = _walk("C", "house2", [F, D, U, F, L, R, L, R], start=(3.0, 0.0, 0.0))
    return [a, b, c]


def test_depth_score_reads_normalised_mean_or_median():
    depth = np.array([[0.5, 5.0], [0.5, 0.5]], dtype=np.float32)
    assert depth_score(depth, (0.5, 5.0), "mean") == pytest.approx(0.25)
    assert depth_score(depth, (0.5, 5.0), "median") == pytest.approx(0.0)


def test_filters_remove_what_they_should_and_nothing_else(tmp_path):
    renderer = FakeRenderer()
    manifest = build_dataset(
        _trajectories(), renderer, tmp_path / "ds", T=2, image_size=8, split_by_scene={"house1": "train", "house2": "train"}
    )
    counts = manifest["splits"]["train"]["counts"]
    # Pairs: A 9-2=7, B 7, C 7 -> 21.
    assert counts["pairs"] == 21
    # C frames 2 (after LOOK_DOWN) is pitched; frame 3 is level again (LOOK_UP).
    assert counts["after_pitch"] == 20
    # B's theta over 2 steps: frame 0 (L,L)=60, 1 (L,F)=30 kept, 5 (R,F)=-30 kept, 4 (F,R)=-30 kept -> only frame 0 fails.
    # C: frame 3 (F,L)=30 ok, 4 (L,R)=0, 5 (R,L)=0, 6 (L,R)=0 -> none fail; frame 0 (F,D) fine.
    assert counts["after_theta"] == 19
    assert counts["after_static"] == 19  # the static filter is off by default ...
    assert counts["static_pairs"] == 4  # ... but C's frames 4, 5, 6 (spinning in place) and frame 1 (D,U) are counted
    # Depth: A's 7 views face the wall -> dropped; nothing else.
    assert counts["rendered"] == 19 and counts["dropped_depth"] == 7
    assert counts["written"] == manifest["splits"]["train"]["count"] == 12
    assert renderer.calls == 19

    data = PairShards(tmp_path / "ds", "train")
    kept = sorted(zip(data.episode_ids.tolist(), data.frame_idx.tolist()))
    expected = [("B", t) for t in range(1, 7)] + [("C", t) for t in (0, 1, 3, 4, 5, 6)]
    assert kept == sorted(expected)
    image, target = data[0]
    assert image.shape == (8, 8, 3) and image.dtype == torch.uint8 and target.shape == (3,)
    assert np.all(np.abs(data.targets[:, 2]) <= math.radians(30) + 1e-6)

    # The same build with the static filter on drops exactly C's standing-still pairs.
    strict = build_dataset(
        _trajectories(),
        FakeRenderer(),
        tmp_path / "strict",
        T=2,
        image_size=8,
        split_by_scene={"house1": "train", "house2": "train"},
        filters=PairFilters(min_distance=0.1),
    )
    assert strict["splits"]["train"]["count"] == 12 - 4
    strict_data = PairShards(tmp_path / "strict", "train")
    assert set(zip(strict_data.episode_ids.tolist(), strict_data.frame_idx.tolist())) == set(expected) - {
        ("C", t) for t in (1, 4, 5, 6)
    }


def test_split_is_by_house_and_manifest_records_how(tmp_path):
    trajectories = [_walk(f"{h}-{k}", f"house{h}", [F] * 5, start=(float(h), 0.0, 0.0)) for h in range(5) for k in range(2)]
    manifest = build_dataset(
        trajectories, FakeRenderer(), tmp_path / "ds", T=3, image_size=8, val_fraction=0.4, seed=3, source="unit test"
    )
    train_houses = set(manifest["splits"]["train"]["houses"])
    val_houses = set(manifest["splits"]["val"]["houses"])
    assert len(val_houses) == 2 and not train_houses & val_houses and len(train_houses | val_houses) == 5
    val = PairShards(tmp_path / "ds", "val")
    assert {s.split("/")[1] for s in val.scene_ids.tolist()} == val_houses
    on_disk = read_manifest(tmp_path / "ds")
    assert on_disk["T"] == 3 and on_disk["image_size"] == 8 and on_disk["source"] == "unit test"
    assert on_disk["filters"]["depth_threshold"] == 0.3 and on_disk["filters"]["depth_statistic"] == "mean"
    assert on_disk["seed"] == 3 and "git_revision" in on_disk["code_version"]
    # The same seed draws the same houses.
    again = build_dataset(trajectories, FakeRenderer(), tmp_path / "again", T=3, image_size=8, val_fraction=0.4, seed=3)
    assert set(again["splits"]["val"]["houses"]) == val_houses


def test_interrupted_build_resumes_without_redoing_shards(tmp_path):
    trajectories = [_walk(f"E{k}", "house9", [F, F, L, F, F, R, F, F, F], start=(float(k), 0.0, 0.0)) for k in range(3)]
    kwargs = dict(T=2, image_size=8, split_by_scene={"house9": "train"}, shard_size=4)
    clean = build_dataset(trajectories, FakeRenderer(), tmp_path / "clean", **kwargs)

    crashing = FakeRenderer(fail_after=10)
    with pytest.raises(PairsDatasetError, match="rendering scene .* failed: renderer crashed"):
        build_dataset(trajectories, crashing, tmp_path / "ds", **kwargs)
    written = sorted((tmp_path / "ds" / "train").glob("shard_*.npz"))
    assert len(written) == 2  # 8 pairs kept from the first 10 renders: two full shards survive
    with pytest.raises(PairsDatasetError, match="unfinished build"):
        read_manifest(tmp_path / "ds")

    finishing = FakeRenderer()
    manifest = build_dataset(trajectories, finishing, tmp_path / "ds", **kwargs)
    assert finishing.calls == clean["splits"]["train"]["counts"]["rendered"] - 8
    assert manifest["splits"]["train"]["counts"] == clean["splits"]["train"]["counts"]
    a, b = PairShards(tmp_path / "ds", "train"), PairShards(tmp_path / "clean", "train")
    assert np.array_equal(a.targets, b.targets) and np.array_equal(a.frame_idx, b.frame_idx)
    assert np.array_equal(np.stack([a[i][0].numpy() for i in range(len(a))]), np.stack([b[i][0].numpy() for i in range(len(b))]))

    # Complete: a rerun renders nothing; other inputs into the same folder are refused.
    idle = FakeRenderer()
    build_dataset(trajectories, idle, tmp_path / "ds", **kwargs)
    assert idle.calls == 0
    with pytest.raises(PairsDatasetError, match="other inputs"):
        build_dataset(trajectories[:2], FakeRenderer(), tmp_path / "ds", **kwargs)


def test_lazy_shards_match_in_memory_and_epoch_order_is_seeded(tmp_path):
    trajectories = [_walk(f"E{k}", "house9", [F] * 8, start=(float(k), 0.0, 0.0)) for k in range(3)]
    build_dataset(
        trajectories, FakeRenderer(), tmp_path / "ds", T=2, image_size=8, split_by_scene={"house9": "train"}, shard_size=5
    )
    memory = PairShards(tmp_path / "ds", "train", in_memory=True)
    lazy = PairShards(tmp_path / "ds", "train", in_memory=False)
    assert len(memory) == len(lazy) == 21 and len(lazy.shard_files) == 5
    order = epoch_order(lazy, epoch=0, seed=1)
    assert sorted(order.tolist()) == list(range(21))
    assert np.array_equal(order, epoch_order(lazy, epoch=0, seed=1))
    assert not np.array_equal(order, epoch_order(lazy, epoch=1, seed=1))
    for i in order:
        assert torch.equal(lazy[i][0], memory[i][0]) and torch.equal(lazy[i][1], memory[i][1])
    with pytest.raises(PairsDatasetError, match="no split 'val'"):
        PairShards(tmp_path / "ds", "val")
    manifest = json.loads((tmp_path / "ds" / "manifest.json").read_text())
    assert manifest["render"]["depth_range"] == [0.5, 5.0]


def test_pose_renderer_adapter_loads_each_house_once(tmp_path):
    made, closed = [], []

    class SceneRenderer:
        def __init__(self, scene_id):
            self.scene_id = scene_id
            self.draw = FakeRenderer()

        def render_pose(self, position, yaw, heading_offsets=(0.0,), pitch=0.0):
            assert tuple(heading_offsets) == (0.0,)
            return [self.draw(self.scene_id, position, yaw)]

        def close(self):
            closed.append(self.scene_id)

    def factory(scene_id):
        made.append(scene_id)
        return SceneRenderer(scene_id)

    from imaginenav.training.dataset import render_fn_from_pose_renderers

    # Houses interleaved in the input: the builder groups them, so each scene loads once.
    trajectories = [_walk(f"{h}{k}", h, [F] * 4, start=(float(k), 0.0, 0.0)) for k in range(2) for h in ("hA", "hB")]
    build_dataset(
        trajectories,
        render_fn_from_pose_renderers(factory),
        tmp_path / "ds",
        T=2,
        image_size=8,
        split_by_scene={"hA": "train", "hB": "train"},
    )
    assert made == ["mp3d/hA/hA.glb", "mp3d/hB/hB.glb"] and closed == ["mp3d/hA/hA.glb"]
