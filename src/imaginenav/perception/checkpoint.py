"""Segmentation checkpoints: ``<name>.safetensors`` (weights, fp16 by default) + ``<name>.json``.

The JSON records the network's config (architecture, class names, input size, depth input), how
it was trained (view sets, epochs, the val scores it was selected on) and the git revision; a copy
sits in the safetensors header (``__metadata__["config"]``), so a lone weights file still loads.
The shipped model is ``imaginenav/checkpoints/{DEFAULT_CHECKPOINT_NAME}`` (made by
``scripts/train_perception.sh``).
"""

from __future__ import annotations

import datetime as _dt
import logging
import os
from pathlib import Path
from typing import Any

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

__all__ = [
    "CHECKPOINT_FORMAT",
    "DEFAULT_CHECKPOINT_NAME",
    "PerceptionCheckpointError",
    "MissingPerceptionCheckpointError",
    "default_checkpoint_path",
    "checkpoint_paths",
    "save_segmentation_checkpoint",
    "load_segmentation_checkpoint",
    "read_checkpoint_config",
]

log = logging.getLogger(__name__)

CHECKPOINT_FORMAT = "imaginenav.perception/v1"
DEFAULT_CHECKPOINT_NAME = "perception_seg"
"""The shipped model's file name in ``imaginenav/checkpoints/`` (without extension)."""


class PerceptionCheckpointError(InputError, RuntimeError):
    """A segmentation checkpoint that is missing, unreadable or does not fit the network."""


class MissingPerceptionCheckpointError(PerceptionCheckpointError, FileNotFoundError):
    """No checkpoint file where one was looked for."""


def default_checkpoint_path() -> Path:
    """The packaged model's weights path (it may not exist before the model is shipped)."""
    return Path(__file__).resolve().parent.parent / "checkpoints" / f"{DEFAULT_CHECKPOINT_NAME}.safetensors"


def save_segmentation_checkpoint(
    model: Any, path: str | os.PathLike, *, fp16: bool = True, extra: dict[str, Any] | None = None
) -> Path:
    """Write ``<path>.safetensors`` and ``<path>.json`` for a :class:`SegmentationNet`; returns the weights path."""
    # The input normalisation stays float32 (tiny, and its precision matters).
    tensors = storable_state(model, fp16=fp16, keep_float32=("input_",))
    config: dict[str, Any] = {
        "format": CHECKPOINT_FORMAT,
        **model.config(),
        "dtype": "float16" if fp16 else "float32",
        "git_revision": git_revision(),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    if extra:
        config["extra"] = extra
    weights_path = write_weights(path, tensors, config)
    log.info("wrote segmentation checkpoint %s (%s)", weights_path, config["dtype"])
    return weights_path


def read_checkpoint_config(path: str | os.PathLike) -> dict[str, Any]:
    """The JSON config of a checkpoint (the sidecar, else the copy in the weights header), checked to
    name this format."""
    weights_path, config_path = checkpoint_paths(path)
    if not weights_path.is_file():
        raise MissingPerceptionCheckpointError(
            f"segmentation checkpoint not found: {weights_path} (train one with scripts/train_perception.sh, "
            "or pass checkpoint=PATH)"
        )
    config, _ = read_weights_config(weights_path, config_path, PerceptionCheckpointError, "segmentation")
    if not isinstance(config, dict) or config.get("format") != CHECKPOINT_FORMAT:
        found = config.get("format") if isinstance(config, dict) else None
        raise PerceptionCheckpointError(
            f"{weights_path} is not a segmentation checkpoint (format {found!r}, expected {CHECKPOINT_FORMAT!r})"
        )
    return config


def load_segmentation_checkpoint(path: str | os.PathLike, *, device: str = "cpu") -> tuple[Any, dict[str, Any]]:
    """The :class:`SegmentationNet` of a checkpoint, float32 and in eval mode, with its config."""
    from imaginenav.perception.model import SegmentationNet

    weights_path, _ = checkpoint_paths(path)
    config = read_checkpoint_config(weights_path)
    state = read_float32_tensors(weights_path, PerceptionCheckpointError, "segmentation")
    try:
        model = SegmentationNet.from_config(config)
    except (KeyError, ValueError, TypeError) as exc:
        raise PerceptionCheckpointError(f"checkpoint config of {weights_path} is incomplete or invalid: {exc}") from exc
    load_state_exactly(model, state, weights_path, PerceptionCheckpointError, f"a {config['architecture']} network")
    model.to(device).eval()
    return model, config
