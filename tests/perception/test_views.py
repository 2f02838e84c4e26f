"""View sets: the pose mix, the shard plan, and resumable rendering in compact houses."""

from __future__ import annotations

import numpy as np
import pytest

from imaginenav.perception.views import (
    POSE_KINDS,
    ViewSetConfig,
    ViewSetError,
    _shard_plan,
    build_view_set,
    load_view_set,
    parse_pose_mix,
)


def test_pose_mix_is_normalised_and_unknown_kinds_are_refused() -> None:
    assert parse_pose_mix("path=1,random=3") == {"path": 0.25, "random": 0.75}
    with pytest.raises(ViewSetError, match="unknown pose kind"):
        parse_pose_mix("path=1,orbit=1")
    with pytest.raises(ViewSetError, match="positive"):
        parse_pose_mix("path=0")


def test_shards_spread_the_views_over_the_houses_one_house_each() -> None:
    plan = _shard_plan(ViewSetConfig(views=11, shard_size=3), num_houses=2)
    assert plan == [(0, 3), (0, 3), (1, 3), (1, 2)]
    assert sum(n for _, n in plan) == 11


def test_missing_inputs_are_one_clear_error(tmp_path) -> None:
    with pytest.raises(ViewSetError, match="--dataset"):
        build_view_set(ViewSetConfig(out=str(tmp_path)))
    with pytest.raises(ViewSetError, match="manifest"):
        build_view_set(ViewSetConfig(dataset=str(tmp_path), out=str(tmp_path / "v")))
    with pytest.raises(ViewSetError, match="not a view set"):
        load_view_set(tmp_path)


@pytest.mark.slow  # renders in two compact houses (~10 s)
def test_view_sets_render_resume_and_refuse_another_config(builtin_dataset, tmp_path) -> None:
    config = ViewSetConfig(
        dataset=str(builtin_dataset), split="val", out=str(tmp_path / "v"), views=8, shard_size=2, resolution=32, progress=False
    )
    manifest = build_view_set(config)
    assert len(manifest["shards"]) == 4 and len(manifest["scene_ids"]) == 2
    first = load_view_set(tmp_path / "v")
    assert first["rgb"].shape == (8, 32, 32, 3) and first["category"].shape == (8, 32, 32)
    assert set(np.unique(first["kind"])) <= set(range(len(POSE_KINDS)))
    assert (first["category"] > 0).mean() > 0.5  # walls, floors, furniture: labels are there
    # A lost shard is rendered again, the same views (each shard's poses are seeded by its index).
    (tmp_path / "v" / "shard_00002.npz").unlink()
    with pytest.raises(ViewSetError, match="incomplete"):
        load_view_set(tmp_path / "v")
    build_view_set(config)
    again = load_view_set(tmp_path / "v")
    assert np.array_equal(again["camera_to_world"], first["camera_to_world"]) and np.array_equal(again["rgb"], first["rgb"])
    with pytest.raises(ViewSetError, match="another config"):
        build_view_set(ViewSetConfig(**{**config.__dict__, "seed": 1}))
    # Two worker processes render the same views into the same config's folder.
    build_view_set(ViewSetConfig(**{**config.__dict__, "out": str(tmp_path / "w"), "workers": 2}))
    parallel = load_view_set(tmp_path / "w")
    assert np.array_equal(parallel["rgb"], first["rgb"]) and np.array_equal(parallel["category"], first["category"])
