"""Where2Imagine evaluation: grid visibility from depth, the held-out loss, and the proposer comparison."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from imaginenav.core.geometry import camera_to_world
from imaginenav.core.types import Intrinsics, View
from imaginenav.training.dataset import write_pairs_dataset
from imaginenav.training.evaluate import (
    PROPOSER_NAMES,
    EvaluationError,
    compare_proposers,
    held_out_loss,
    proposers_table,
    visible_cells,
)
from imaginenav.where2imagine.checkpoint import save_checkpoint
from imaginenav.where2imagine.model import Where2ImagineNet

torch.set_num_threads(2)


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    """An untrained 32 px model whose outputs sit near the mean of its (made-up) training targets."""
    torch.manual_seed(0)
    model = Where2ImagineNet("resnet18", 32, target_mean=[0.1, 1.5, 0.05], target_std=[0.5, 0.7, 0.4])
    path = tmp_path_factory.mktemp("ckpt") / "where2imagine_t11"
    return save_checkpoint(model, path, fp16=True, T=11, extra={"dataset_image_size": 32, "loss": "mse"})


def test_visible_cells_are_those_in_view_and_before_the_surface():
    intr = Intrinsics.from_hfov(64, 64, 90.0)
    # A camera 0.88 m up at the origin looking down -z at a wall whose depth is 3 m everywhere.
    view = View(
        rgb=np.zeros((64, 64, 3), np.uint8),
        depth=np.full((64, 64), 3.0, np.float32),
        intrinsics=intr,
        camera_to_world=camera_to_world([0.0, 0.0, 0.0], 0.0, 0.0, 0.88),
        depth_range=(0.5, 5.0),
    )
    points = np.array(
        [
            [0.0, 0.0, -2.0],  # ahead, before the wall: seen
            [1.0, 0.0, -2.5],  # ahead-right, inside the 90 degree field of view: seen
            [0.0, 0.0, -4.0],  # behind the wall
            [0.0, 0.0, 2.0],  # behind the camera
            [3.0, 0.0, -1.0],  # outside the field of view
            [0.0, 0.0, -0.5],  # below the bottom of the image (too close to the feet)
        ]
    )
    assert visible_cells(view, points).tolist() == [True, True, False, False, False, False]
    # Farther than the sensor's range is unseen even with nothing in the way.
    far = view.with_(depth=np.full((64, 64), 5.0, np.float32))
    assert visible_cells(far, np.array([[0.0, 0.0, -4.5], [0.0, 0.0, -5.5]])).tolist() == [True, False]


def test_held_out_loss_is_the_train_module_loss_next_to_the_mean_predictor(tmp_path, tiny_checkpoint):
    rng = np.random.default_rng(1)
    targets = np.stack([rng.normal(0.1, 0.5, 40), rng.normal(1.5, 0.7, 40), rng.normal(0.05, 0.4, 40)], 1)
    images = rng.integers(0, 255, (40, 32, 32, 3), dtype=np.uint8)
    write_pairs_dataset(
        tmp_path / "pairs",
        {"train": {"images": images[:20], "targets": targets[:20]}, "val": {"images": images[20:], "targets": targets[20:]}},
        T=11,
        image_size=32,
    )
    result = held_out_loss(tiny_checkpoint, tmp_path / "pairs", "val")
    normalised = (targets[20:] - [0.1, 1.5, 0.05]) / np.array([0.5, 0.7, 0.4])
    assert result["pairs"] == 20 and result["loss_kind"] == "mse"
    assert result["mean_predictor_loss"] == pytest.approx(float(np.mean(normalised**2)), rel=1e-4)
    # An untrained head predicts about the mean: its loss is near the mean predictor's.
    assert abs(result["loss"] - result["mean_predictor_loss"]) < 0.5
    assert result["mean_target_distance"] == pytest.approx(float(np.hypot(targets[20:, 0], targets[20:, 1]).mean()), rel=1e-5)
    assert 1.0 < result["mean_predicted_distance"] < 2.0  # about the training mean's 1.5 m


@pytest.mark.gl
def test_compare_proposers_on_held_out_houses(builtin_dataset, tiny_checkpoint, tmp_path):
    result = compare_proposers(
        builtin_dataset, "val", tiny_checkpoint, num_poses=3, seed=1, out_dir=tmp_path, num_figures=1, sensor_size=64
    )
    rows = {r["proposer"]: r for r in result["rows"]}
    assert list(rows) == list(PROPOSER_NAMES)
    for row in rows.values():
        assert row["poses"] == 3 and row["proposals"] == 18
        assert 0.0 <= row["navigable_fraction"] <= 1.0
        assert row["new_area_per_proposal"] >= 0.0
        # Off-floor proposals count zero area: per proposal = per navigable proposal x navigable share.
        assert row["new_area_per_proposal"] == pytest.approx(row["new_area_per_navigable_proposal"] * row["navigable_fraction"])
    assert rows["uniform 2 m"]["mean_distance"] == pytest.approx(2.0)
    # The open views are the same views for every proposer; uniform's are 2 m there too.
    assert len({row["open_view_fraction"] for row in rows.values()}) == 1
    assert 0.0 < rows["uniform 2 m"]["open_view_fraction"] < 1.0
    assert rows["uniform 2 m"]["mean_distance_open_views"] == pytest.approx(2.0)
    assert rows["uniform 2 m"]["pulled_back_fraction"] == 0.0
    assert rows["uniform 2 m + pull-back"]["mean_distance"] < 2.0
    assert rows["uniform 2 m + pull-back"]["pulled_back_fraction"] > 0.0
    # The untrained model sits at its target mean: about 1.5 m ahead of each view.
    assert 1.0 < rows["where2imagine"]["mean_distance"] < 2.0
    assert result["table"].count("\n") == len(PROPOSER_NAMES) + 1
    assert (tmp_path / "proposers.md").read_text().startswith("| proposer |")
    figure = tmp_path / "figure7_0.png"
    assert result["figures"] == [str(figure)]
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_missing_checkpoint_is_one_clear_error(builtin_dataset, tmp_path):
    with pytest.raises(EvaluationError, match="checkpoint not found"):
        compare_proposers(builtin_dataset, "val", tmp_path / "nothing.safetensors", num_poses=1)
    with pytest.raises(EvaluationError, match="num_poses"):
        compare_proposers(builtin_dataset, "val", tmp_path / "nothing.safetensors", num_poses=0)


def test_table_has_one_line_per_proposer():
    row = {
        "proposer": "x",
        "proposals": 6,
        "navigable_fraction": 0.5,
        "mean_distance": 1.25,
        "mean_distance_open_views": 1.75,
        "new_area_per_proposal": 1.0,
        "new_area_per_navigable_proposal": 2.0,
        "new_area_per_pose": 3.0,
        "pulled_back_fraction": 0.0,
    }
    table = proposers_table([row, {**row, "proposer": "y"}])
    assert table.splitlines()[2].startswith("| x | 6 | 0.50 | 1.25 | 1.75 |")
    assert len(table.splitlines()) == 4
