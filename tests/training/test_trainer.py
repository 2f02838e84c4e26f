"""Training on a tiny synthetic dataset: the loss falls, checkpoints are written, resume is exact."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace

import numpy as np
import pytest
import torch

from imaginenav.training.cli import main
from imaginenav.training.config import TrainConfig
from imaginenav.training.dataset import PairShards, write_pairs_dataset
from imaginenav.training.trainer import augment_batch, evaluate_loss, hflip_batch, latest_checkpoint, mean_predictor_loss, train
from imaginenav.where2imagine.checkpoint import load_checkpoint

torch.set_num_threads(2)

SIZE = 32


def _synthetic(n, rng):
    """Images that show their label: a white bar at a column set by dx, the red level by dy, green by theta.

    (Levels, not shapes, so a global-pooling network picks them up in a few steps; the test's
    augmentation is therefore blur only, which keeps the levels.)
    """
    targets = np.stack([rng.uniform(-1, 1, n), rng.uniform(1, 2, n), rng.uniform(-0.5, 0.5, n)], axis=1).astype(np.float32)
    images = np.zeros((n, SIZE, SIZE, 3), dtype=np.uint8)
    for i, (dx, dy, theta) in enumerate(targets):
        col = int((dx + 1) / 2 * (SIZE - 4))
        images[i, :, col : col + 4, :] = 255
        images[i, ..., 0] = np.maximum(images[i, ..., 0], int((dy - 1) * 200))
        images[i, ..., 1] = np.maximum(images[i, ..., 1], int((theta + 0.5) * 200))
    return images, targets


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    rng = np.random.default_rng(0)
    train_images, train_targets = _synthetic(48, rng)
    val_images, val_targets = _synthetic(16, rng)
    root = tmp_path_factory.mktemp("w2i") / "ds"
    write_pairs_dataset(
        root,
        {"train": {"images": train_images, "targets": train_targets}, "val": {"images": val_images, "targets": val_targets}},
        T=11,
        image_size=SIZE,
        shard_size=20,
    )
    return root


def _config(data_dir, out_dir, **changes):
    base = TrainConfig(
        data_dir=str(data_dir),
        out_dir=str(out_dir),
        input_size=SIZE,
        batch_size=8,
        max_steps=10,
        lr=1e-3,
        warmup_steps=0,
        eval_every=5,
        checkpoint_every=5,
        log_every=2,
        num_workers=0,
        augment=True,
        color_jitter=0.0,
        blur_prob=0.5,
        progress=False,
    )
    return replace(base, **changes)


def _train_losses(out_dir):
    lines = [json.loads(line) for line in (out_dir / "train_log.jsonl").read_text().splitlines()]
    return [rec["loss"] for rec in lines if "loss" in rec]


def test_training_lowers_the_loss_checkpoints_and_resumes_exactly(tiny_dataset, tmp_path):
    full = train(_config(tiny_dataset, tmp_path / "full"))
    assert full["finished"] and full["steps"] == 10 and full["resumed_from_step"] is None
    losses = _train_losses(tmp_path / "full")
    assert len(losses) == 5 and np.mean(losses[-2:]) < 0.7 * losses[0]
    assert full["val_loss"] < full["baseline_val_loss"]  # held-out houses: better than always predicting the mean
    assert full["baseline_val_loss"] == pytest.approx(
        mean_predictor_loss(PairShards(tiny_dataset, "val").targets, *PairShards(tiny_dataset, "train").target_stats()), rel=1e-5
    )
    exported = tmp_path / "full" / "where2imagine_t11.safetensors"
    assert full["model"] == str(exported) and exported.is_file()
    model, config = load_checkpoint(exported)
    assert config["T"] == 11 and config["train_steps"] == 10 and config["dtype"] == "float16"
    assert config["dataset_manifest_sha256"] == full["dataset_manifest_sha256"]

    # Interrupted after step 5 (mid-epoch: 6 batches an epoch): a run folder holding only that checkpoint.
    resumed_dir = tmp_path / "resumed" / "checkpoints"
    resumed_dir.mkdir(parents=True)
    for f in (tmp_path / "full" / "checkpoints").glob("step_00000005.*"):
        shutil.copy(f, resumed_dir / f.name)
    saved = torch.load(latest_checkpoint(tmp_path / "resumed"), weights_only=True)
    assert saved["step"] == 5 and (saved["epoch"], saved["batch_in_epoch"]) == (0, 5)
    assert all(int(s["step"]) == 5 for s in saved["optimizer"]["state"].values())
    rest = train(_config(tiny_dataset, tmp_path / "resumed"))
    assert rest["resumed_from_step"] == 5 and rest["steps"] == 10 and rest["steps_this_run"] == 5 and rest["finished"]

    final_full = torch.load(latest_checkpoint(tmp_path / "full"), weights_only=True)
    final_resumed = torch.load(latest_checkpoint(tmp_path / "resumed"), weights_only=True)
    for key, state in final_full["optimizer"]["state"].items():
        other = final_resumed["optimizer"]["state"][key]
        assert torch.allclose(state["exp_avg"], other["exp_avg"], atol=1e-6)
        assert torch.allclose(state["exp_avg_sq"], other["exp_avg_sq"], atol=1e-8)
    a, _ = load_checkpoint(latest_checkpoint(tmp_path / "full").with_suffix(".safetensors"))
    b, _ = load_checkpoint(latest_checkpoint(tmp_path / "resumed").with_suffix(".safetensors"))
    for (name, pa), pb in zip(a.state_dict().items(), b.state_dict().values()):
        assert torch.allclose(pa.float(), pb.float(), atol=1e-5), name

    # Done: another call trains nothing more.
    again = train(_config(tiny_dataset, tmp_path / "resumed"))
    assert again["steps_this_run"] == 0 and again["steps"] == 10


def test_stop_after_leaves_a_checkpoint_to_resume_from(tiny_dataset, tmp_path):
    part = train(_config(tiny_dataset, tmp_path / "run", stop_after=2))
    assert not part["finished"] and part["steps"] == 2 and part["model"] is None
    saved = torch.load(latest_checkpoint(tmp_path / "run"), weights_only=True)
    assert saved["step"] == 2 and (saved["epoch"], saved["batch_in_epoch"]) == (0, 2)
    assert all(int(s["step"]) == 2 for s in saved["optimizer"]["state"].values())
    assert not (tmp_path / "run" / "where2imagine_t11.safetensors").exists()


def test_evaluate_loss_of_a_mean_predictor_is_the_baseline(tiny_dataset):
    train_set, val_set = PairShards(tiny_dataset, "train"), PairShards(tiny_dataset, "val")
    mean, std = train_set.target_stats()
    from imaginenav.where2imagine.model import Where2ImagineNet

    model = Where2ImagineNet("resnet18", SIZE, target_mean=mean, target_std=std)
    torch.nn.init.zeros_(model.net.fc.weight)  # outputs exactly 0: the training mean
    assert evaluate_loss(model, val_set, batch_size=5) == pytest.approx(mean_predictor_loss(val_set.targets, mean, std), rel=1e-5)


def test_cli_reports_bad_data_dir_in_one_line(tmp_path, capsys):
    assert main(["train", "--data-dir", str(tmp_path / "missing"), "--out-dir", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("imaginenav where2imagine train: error: no Where2Imagine dataset manifest") and "\n" not in err


@pytest.mark.slow
def test_export_best_holds_the_weights_of_the_lowest_held_out_loss(tiny_dataset, tmp_path):
    summary = train(_config(tiny_dataset, tmp_path / "run", export_weights="best", max_steps=15, eval_every=3, lr=3e-3))
    records = [json.loads(line) for line in (tmp_path / "run" / "train_log.jsonl").read_text().splitlines()]
    evaluations = [(rec["val_loss"], rec["step"]) for rec in records if "val_loss" in rec]
    best_loss, best_step = min(evaluations)
    assert len(evaluations) == 5
    assert summary["exported_step"] == best_step and summary["exported_val_loss"] == pytest.approx(best_loss)
    model, config = load_checkpoint(summary["model"])
    assert config["train_steps"] == best_step and config["extra"]["total_train_steps"] == 15
    assert config["extra"]["last_val_loss"] == pytest.approx(evaluations[-1][0])
    # The exported fp16 weights give the best evaluation's loss again (up to fp16 rounding).
    assert evaluate_loss(model, PairShards(tiny_dataset, "val")) == pytest.approx(best_loss, rel=0.02, abs=1e-3)


@pytest.mark.slow  # CI time; the resume test beside it covers the checkpoint path
def test_a_fresh_run_does_not_export_an_earlier_runs_best_weights(tiny_dataset, tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "best_val.json").write_text(json.dumps({"extra": {"val_loss": -1.0}}))  # better than any real loss
    summary = train(_config(tiny_dataset, out, export_weights="best", resume=False))
    assert summary["finished"] and summary["exported_val_loss"] >= 0.0


def test_hflip_mirrors_the_image_and_negates_dx_and_theta():
    images = torch.arange(2 * 3 * 2 * 4, dtype=torch.float32).reshape(2, 3, 2, 4)
    targets = torch.tensor([[0.5, 1.5, 0.2], [-0.3, 1.0, -0.1]])
    flipped, new_targets = hflip_batch(images, targets, torch.tensor([True, False]))
    assert torch.equal(flipped[0], images[0].flip(-1)) and torch.equal(flipped[1], images[1])
    assert torch.allclose(new_targets[0], torch.tensor([-0.5, 1.5, -0.2]))
    assert torch.equal(new_targets[1], targets[1])
    assert torch.equal(targets[0], torch.tensor([0.5, 1.5, 0.2]))  # inputs untouched


def test_colour_augmentations_keep_labels_and_range():
    x = torch.rand(8, 3, 16, 16)
    targets = torch.randn(8, 3)
    generator = torch.Generator().manual_seed(0)
    out, out_targets = augment_batch(x, targets, generator, color_jitter=0.3, blur_prob=1.0, hflip=False)
    assert torch.equal(out_targets, targets)
    assert out.shape == x.shape and float(out.min()) >= 0.0 and float(out.max()) <= 1.0
    assert not torch.allclose(out, x)
    again, _ = augment_batch(x, targets, torch.Generator().manual_seed(0), color_jitter=0.3, blur_prob=1.0)
    assert torch.equal(out, again)
