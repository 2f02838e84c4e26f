"""The segmentation trainer on a synthetic view set: it learns, resumes, stops on time and exports."""

from __future__ import annotations

import json

import pytest

from imaginenav.perception.checkpoint import load_segmentation_checkpoint
from imaginenav.perception.trainer import PerceptionTrainConfig, PerceptionTrainError, train_segmentation

from .conftest import write_synthetic_view_set


def _config(tmp_path, **changes) -> PerceptionTrainConfig:
    base = dict(
        train_views=str(tmp_path / "train"),
        val_views=str(tmp_path / "val"),
        out_dir=str(tmp_path / "run"),
        input_size=32,
        batch_size=4,
        epochs=1,
        threads=1,
        progress=False,
    )
    base.update(changes)
    return PerceptionTrainConfig(**base)


@pytest.fixture
def view_sets(tmp_path):
    write_synthetic_view_set(tmp_path / "train", views=8, seed=0)
    write_synthetic_view_set(tmp_path / "val", views=4, seed=1)
    return tmp_path


def test_train_then_resume_continues_from_the_last_epoch(view_sets) -> None:
    first = train_segmentation(_config(view_sets, epochs=1))
    assert first["epochs_done"] == 1 and first["finished"]
    second = train_segmentation(_config(view_sets, epochs=2))
    assert second["epochs_done"] == 2
    log = [json.loads(line) for line in (view_sets / "run" / "train_log.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in log] == [1, 2]  # epoch 1 was not trained again
    model, config = load_segmentation_checkpoint(second["export"])
    assert config["dtype"] == "float16" and config["extra"]["best_epoch"] in (1, 2)
    assert model.class_names == ["none", "chair", "bed", "wall"]
    assert second["export_mb"] < 25


def test_max_minutes_stops_after_an_epoch_and_exports_the_best(view_sets) -> None:
    summary = train_segmentation(_config(view_sets, epochs=3, max_minutes=0.0))
    assert summary["epochs_done"] == 1 and summary["stopped_early"] and not summary["finished"]
    assert (view_sets / "run" / "perception_seg.safetensors").is_file()


def test_another_architecture_in_the_same_folder_is_refused(view_sets) -> None:
    train_segmentation(_config(view_sets, epochs=1))
    with pytest.raises(PerceptionTrainError, match="another architecture"):
        train_segmentation(_config(view_sets, epochs=2, architecture="lraspp_mobilenet_v3_large"))


def test_missing_folders_are_refused(tmp_path) -> None:
    with pytest.raises(PerceptionTrainError, match="needs"):
        train_segmentation(PerceptionTrainConfig(train_views=str(tmp_path)))


def test_an_rgbd_stage_starts_from_an_rgb_model_predicting_as_it_did(view_sets) -> None:
    import torch

    rgb = train_segmentation(_config(view_sets, epochs=1))
    rgb_model, _ = load_segmentation_checkpoint(rgb["export"])
    # epochs=0 is refused, so a stage of one epoch at lr 0 keeps the initial weights.
    rgbd = train_segmentation(
        _config(view_sets, epochs=1, out_dir=str(view_sets / "rgbd"), use_depth=True, init_from=rgb["export"], lr=0.0)
    )
    rgbd_model, config = load_segmentation_checkpoint(rgbd["export"])
    assert config["use_depth"] and rgbd_model.net.backbone["0"][0].weight.shape[1] == 4
    assert torch.count_nonzero(rgbd_model.net.backbone["0"][0].weight[:, 3]) == 0
    x = torch.rand(2, 3, 32, 32)
    with torch.inference_mode():
        before = rgb_model(x).argmax(dim=1)
        after = rgbd_model(torch.cat([x, torch.rand(2, 1, 32, 32)], dim=1)).argmax(dim=1)
    # BatchNorm running statistics move in the lr-0 epoch, so compare most pixels, not all.
    assert (before == after).float().mean() > 0.5


def test_init_from_another_architecture_is_refused(view_sets) -> None:
    rgb = train_segmentation(_config(view_sets, epochs=1))
    with pytest.raises(PerceptionTrainError, match="another architecture"):
        train_segmentation(
            _config(
                view_sets, out_dir=str(view_sets / "large"), architecture="lraspp_mobilenet_v3_large", init_from=rgb["export"]
            )
        )
