"""Export and load of segmentation checkpoints: round trip, size, damaged files."""

from __future__ import annotations

import json

import pytest
import torch

from imaginenav.perception.checkpoint import (
    MissingPerceptionCheckpointError,
    PerceptionCheckpointError,
    default_checkpoint_path,
    load_segmentation_checkpoint,
    save_segmentation_checkpoint,
)
from imaginenav.perception.model import SegmentationNet


def test_fp16_round_trip_keeps_the_predictions(tiny_net, tmp_path) -> None:
    path = save_segmentation_checkpoint(tiny_net, tmp_path / "seg", extra={"note": "test"})
    assert path.name == "seg.safetensors" and (tmp_path / "seg.json").is_file()
    loaded, config = load_segmentation_checkpoint(tmp_path / "seg")
    assert config["dtype"] == "float16" and config["extra"] == {"note": "test"}
    assert loaded.class_names == tiny_net.class_names
    x = torch.rand(2, 3, 32, 32)
    with torch.no_grad():
        assert torch.allclose(loaded(x), tiny_net(x), atol=0.05)
        agree = (loaded(x).argmax(1) == tiny_net(x).argmax(1)).float().mean()
    assert agree > 0.95


def test_a_lone_weights_file_loads_from_its_embedded_config(tiny_net, tmp_path) -> None:
    save_segmentation_checkpoint(tiny_net, tmp_path / "seg")
    (tmp_path / "seg.json").unlink()
    loaded, config = load_segmentation_checkpoint(tmp_path / "seg.safetensors")
    assert config["architecture"] == "lraspp_mobilenet_v3_small" and loaded.input_size == 32


@pytest.mark.parametrize("architecture", ["lraspp_mobilenet_v3_small", "lraspp_mobilenet_v3_large"])
def test_exported_models_fit_the_25_mb_budget(architecture, tmp_path) -> None:
    net = SegmentationNet(["none", *[f"c{i}" for i in range(29)]], architecture, input_size=128)
    path = save_segmentation_checkpoint(net, tmp_path / "seg")
    assert path.stat().st_size < 25e6


def test_missing_damaged_and_foreign_files_are_clear_errors(tiny_net, tmp_path) -> None:
    with pytest.raises(MissingPerceptionCheckpointError, match="not found"):
        load_segmentation_checkpoint(tmp_path / "absent")
    save_segmentation_checkpoint(tiny_net, tmp_path / "seg")
    (tmp_path / "seg.safetensors").write_bytes(b"garbage")
    with pytest.raises(PerceptionCheckpointError, match="cannot read"):
        load_segmentation_checkpoint(tmp_path / "seg")
    config = json.loads((tmp_path / "seg.json").read_text())
    (tmp_path / "seg.json").write_text(json.dumps({**config, "format": "imaginenav.where2imagine/v1"}))
    with pytest.raises(PerceptionCheckpointError, match="not a segmentation checkpoint"):
        load_segmentation_checkpoint(tmp_path / "seg")


def test_the_packaged_path_is_in_the_package_checkpoints_folder() -> None:
    path = default_checkpoint_path()
    assert path.parent.name == "checkpoints" and path.suffix == ".safetensors"
