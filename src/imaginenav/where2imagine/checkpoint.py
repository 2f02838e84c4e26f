"""Where2Imagine checkpoints: ``<name>.safetensors`` (weights) + ``<name>.json`` (how it was made).

The JSON beside the weights records the backbone, input size, the target normalisation (mean/std
of the training targets, in ``dx, dy, theta`` order), ``T``, the sha256 of the dataset manifest,
the training steps and the git revision of the code. A copy of the same JSON sits in the
safetensors header (``__metadata__["config"]``), so a lone weights file still loads.

``fp16=True`` stores the floating-point weights as float16 (a ResNet-18 is then about 22 MB);
they are cast back to float32 on load.
"""

from __future__ import annotations

import datetime as _dt
import logging
import os
from pathlib import Path
from typing import Any

import torch

from imaginenav.core.errors import InputError
from imaginenav.core.provenance import git_revision
from imaginenav.core.weights import (
    checkpoint_paths,
    load_state_exactly,
    read_float32_tensors,
    read_weights_config,
    storable_state,
    write_weights,
)
from imaginenav.where2imagine.model import Where2ImagineNet

__all__ = [
    "CHECKPOINT_FORMAT",
    "CheckpointError",
    "MissingCheckpointError",
    "checkpoint_paths",
    "save_checkpoint",
    "load_checkpoint",
    "read_checkpoint_config",
    "check_checkpoint",
]

log = logging.getLogger(__name__)

CHECKPOINT_FORMAT = "imaginenav.where2imagine/v1"


class CheckpointError(InputError, RuntimeError):
    """A Where2Imagine checkpoint that is missing, unreadable or does not fit the model."""


class MissingCheckpointError(CheckpointError, FileNotFoundError):
    """No checkpoint file where one was looked for."""


def save_checkpoint(
    model: Where2ImagineNet,
    path: str | os.PathLike,
    *,
    fp16: bool = False,
    T: int | None = None,
    dataset_manifest_sha256: str | None = None,
    train_steps: int | None = None,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write ``<path>.safetensors`` and ``<path>.json``; returns the weights path."""
    tensors = storable_state(model, fp16=fp16, keep_float32=("target_", "image_"))
    config: dict[str, Any] = {
        "format": CHECKPOINT_FORMAT,
        **model.config(),
        "T": T,
        "dataset_manifest_sha256": dataset_manifest_sha256,
        "train_steps": train_steps,
        "dtype": "float16" if fp16 else "float32",
        "git_revision": git_revision(),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "outputs": ["dx (m, right)", "dy (m, forward)", "theta (rad, CCW)"],
    }
    if extra:
        config["extra"] = extra
    weights_path = write_weights(path, tensors, config)
    log.info("wrote Where2Imagine checkpoint %s (%s)", weights_path, config["dtype"])
    return weights_path


def read_checkpoint_config(path: str | os.PathLike) -> dict[str, Any]:
    """The JSON config of a checkpoint (the sidecar file, else the copy in the weights header)."""
    weights_path, config_path = checkpoint_paths(path)
    if not weights_path.is_file():
        raise MissingCheckpointError(f"Where2Imagine checkpoint not found: {weights_path}")
    config, from_header = read_weights_config(weights_path, config_path, CheckpointError, "Where2Imagine")
    if from_header:
        log.warning("no %s beside %s; using the config embedded in the weights", config_path.name, weights_path.name)
    return config


def _weights_and_config(path: str | os.PathLike) -> tuple[Path, dict[str, Any]]:
    """A checkpoint's weights path and its config, which must name this checkpoint format."""
    weights_path, _ = checkpoint_paths(path)
    config = read_checkpoint_config(weights_path)
    if config.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"{weights_path} is not a Where2Imagine checkpoint (format {config.get('format')!r}, expected {CHECKPOINT_FORMAT!r})"
        )
    return weights_path, config


def check_checkpoint(path: str | os.PathLike) -> Path:
    """The weights path of a checkpoint checked without loading its weights (its file is there, its
    config reads and names this format, its safetensors header opens); else the
    :class:`CheckpointError` that loading it would raise. Cheap: for checking before a long run."""
    weights_path, config = _weights_and_config(path)
    from safetensors import safe_open

    try:
        with safe_open(str(weights_path), framework="pt") as handle:
            handle.keys()
    except Exception as exc:  # safetensors raises its own error types for corrupt headers
        raise CheckpointError(f"cannot read Where2Imagine checkpoint {weights_path}: {exc}") from exc
    return weights_path


def load_checkpoint(path: str | os.PathLike, *, device: str | torch.device = "cpu") -> tuple[Where2ImagineNet, dict[str, Any]]:
    """Rebuild the model of a checkpoint, in float32 and eval mode, with its config dict."""
    weights_path, config = _weights_and_config(path)
    state = read_float32_tensors(weights_path, CheckpointError, "Where2Imagine")
    try:
        model = Where2ImagineNet(
            backbone=config["backbone"],
            input_size=int(config["input_size"]),
            target_mean=config["target_mean"],
            target_std=config["target_std"],
            image_mean=config.get("image_mean", (0.485, 0.456, 0.406)),
            image_std=config.get("image_std", (0.229, 0.224, 0.225)),
        )
    except (KeyError, ValueError) as exc:
        raise CheckpointError(f"checkpoint config of {weights_path} is incomplete or invalid: {exc}") from exc
    load_state_exactly(model, state, weights_path, CheckpointError, f"a {config['backbone']} Where2Imagine model")
    model.to(device).eval()
    return model, config
