"""The Where2Imagine network and its checkpoints."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from imaginenav.where2imagine.checkpoint import (
    CheckpointError,
    MissingCheckpointError,
    load_checkpoint,
    read_checkpoint_config,
    save_checkpoint,
)
from imaginenav.where2imagine.model import Where2ImagineNet, resize_rgb

torch.set_num_threads(2)


def _images(n=6, h=40, w=48, seed=0):
    return np.random.default_rng(seed).integers(0, 256, size=(n, h, w, 3), dtype=np.uint8)


def test_predict_undoes_the_target_normalisation():
    model = Where2ImagineNet("resnet18", 32, target_mean=[0.2, 1.5, -0.1], target_std=[0.5, 0.4, 0.3])
    model.eval()
    with torch.no_grad():
        normalised = model(model.prepare_images(torch.from_numpy(_images())))
    poses = model.predict(_images())
    assert poses.shape == (6, 3)
    assert torch.allclose(poses, normalised * torch.tensor([0.5, 0.4, 0.3]) + torch.tensor([0.2, 1.5, -0.1]), atol=1e-5)
    assert torch.allclose(model.normalize_targets(model.denormalize_targets(normalised)), normalised, atol=1e-6)


@pytest.mark.parametrize("backbone", ["resnet34", "mobilenet_v3_small"])
def test_other_backbones_build_and_predict(backbone):
    model = Where2ImagineNet(backbone, 32)
    assert model.predict(_images(2)).shape == (2, 3)


def test_unknown_backbone_and_bad_sizes_are_errors():
    with pytest.raises(ValueError, match="unknown Where2Imagine backbone 'vgg'"):
        Where2ImagineNet("vgg")
    with pytest.raises(ValueError, match="input_size"):
        Where2ImagineNet("resnet18", 8)


def test_fp16_checkpoint_round_trip_gives_close_outputs(tmp_path):
    torch.manual_seed(0)
    model = Where2ImagineNet("resnet18", 32, target_mean=[0.2, 1.5, -0.1], target_std=[0.5, 0.4, 0.3])
    # A head that is not near zero, so outputs depend on the whole network, and a few
    # training-mode passes so the batch-norm statistics are not the defaults.
    torch.nn.init.normal_(model.net.fc.weight, std=1.0)
    with torch.no_grad():
        for _ in range(3):
            model(model.prepare_images(torch.from_numpy(_images(8, seed=1))))
    model.eval()
    images = _images()
    expected = model.predict(images)
    path = save_checkpoint(model, tmp_path / "w2i", fp16=True, T=11, dataset_manifest_sha256="abc", train_steps=7)
    assert path == tmp_path / "w2i.safetensors" and (tmp_path / "w2i.json").is_file()
    assert path.stat().st_size < 30e6  # ResNet-18 in float16: about 22 MB
    loaded, config = load_checkpoint(tmp_path / "w2i.safetensors")
    assert config["backbone"] == "resnet18" and config["input_size"] == 32 and config["T"] == 11
    assert config["target_mean"] == pytest.approx([0.2, 1.5, -0.1]) and config["target_std"] == pytest.approx([0.5, 0.4, 0.3])
    assert config["dataset_manifest_sha256"] == "abc" and config["train_steps"] == 7 and config["dtype"] == "float16"
    assert "git_revision" in config
    got = loaded.predict(images)
    spread = float((expected - expected.mean(dim=0)).abs().max())
    assert spread > 1e-2  # the images give different poses: the comparison below has teeth
    assert float((got - expected).abs().max()) < 0.02 * spread
    # The stem without extension names the same checkpoint; the JSON beside it is what was written.
    assert read_checkpoint_config(tmp_path / "w2i") == json.loads((tmp_path / "w2i.json").read_text())


def test_lone_weights_file_loads_from_its_embedded_config(tmp_path):
    model = Where2ImagineNet("resnet18", 32)
    save_checkpoint(model, tmp_path / "solo")
    (tmp_path / "solo.json").unlink()
    loaded, config = load_checkpoint(tmp_path / "solo.safetensors")
    assert config["input_size"] == 32 and loaded.input_size == 32


def test_missing_and_corrupt_checkpoints_give_one_line_errors(tmp_path):
    with pytest.raises(MissingCheckpointError, match="not found") as missing:
        load_checkpoint(tmp_path / "nothing.safetensors")
    assert "\n" not in str(missing.value) and isinstance(missing.value, FileNotFoundError)
    (tmp_path / "bad.safetensors").write_bytes(b"\x00garbage" * 10)
    with pytest.raises(CheckpointError, match="cannot read") as corrupt:
        load_checkpoint(tmp_path / "bad.safetensors")
    assert "\n" not in str(corrupt.value)
    model = Where2ImagineNet("resnet18", 32)
    save_checkpoint(model, tmp_path / "r18")
    config = json.loads((tmp_path / "r18.json").read_text())
    config["backbone"] = "resnet34"
    (tmp_path / "r18.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError, match="does not fit a resnet34"):
        load_checkpoint(tmp_path / "r18")


def test_resize_rgb_is_square_uint8_and_drops_alpha():
    rgba = np.zeros((30, 40, 4), dtype=np.uint8)
    rgba[..., 0] = 200
    out = resize_rgb(rgba, 16)
    assert out.shape == (16, 16, 3) and out.dtype == np.uint8 and np.all(out[..., 0] == 200)
    with pytest.raises(ValueError, match="RGB image"):
        resize_rgb(np.zeros((4, 4)), 8)
