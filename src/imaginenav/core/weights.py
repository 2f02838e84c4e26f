"""Weights files of the project's torch models: ``<name>.safetensors`` beside ``<name>.json``.

The JSON says how the weights were made; a copy of it sits in the safetensors header
(``__metadata__["config"]``), so a lone weights file still loads. Shared by the Where2Imagine and
segmentation checkpoints, which differ in their configs and errors only. torch and safetensors are
imported when called.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from imaginenav.core.files import atomic_write_bytes

__all__ = [
    "checkpoint_paths",
    "storable_state",
    "write_weights",
    "read_weights_config",
    "read_float32_tensors",
    "load_state_exactly",
]


def checkpoint_paths(path: str | os.PathLike) -> tuple[Path, Path]:
    """``(weights, config)`` paths of a checkpoint named with or without its extension."""
    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".safetensors", ".json") else path
    return stem.with_name(stem.name + ".safetensors"), stem.with_name(stem.name + ".json")


def storable_state(model: Any, *, fp16: bool, keep_float32: tuple[str, ...] = ()) -> dict[str, Any]:
    """The model's state dict on the CPU, contiguous, its floating-point tensors as float16 when
    ``fp16`` except those whose names start with one of ``keep_float32`` (normalisation buffers:
    tiny, and their precision matters)."""
    import torch

    tensors: dict[str, torch.Tensor] = {}
    for name, tensor in model.state_dict().items():
        tensor = tensor.detach().to("cpu")
        if fp16 and tensor.is_floating_point() and not (keep_float32 and name.startswith(keep_float32)):
            tensor = tensor.to(torch.float16)
        tensors[name] = tensor.contiguous().clone()
    return tensors


def write_weights(path: str | os.PathLike, tensors: Mapping[str, Any], config: Mapping[str, Any]) -> Path:
    """Write the weights (the config in their header) and the config beside them, each atomically;
    returns the weights path."""
    from safetensors.torch import save

    weights_path, config_path = checkpoint_paths(path)
    weights_path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(dict(config), indent=2, sort_keys=True)
    atomic_write_bytes(weights_path, save(dict(tensors), metadata={"format": "pt", "config": text}))
    atomic_write_bytes(config_path, (text + "\n").encode("utf-8"))
    return weights_path


def read_weights_config(weights_path: Path, config_path: Path, error: type[Exception], what: str) -> tuple[Any, bool]:
    """``(config, from_header)``: the sidecar JSON, else the copy in the weights' header; ``error``
    (with ``what`` naming the kind of checkpoint) when neither reads."""
    if config_path.is_file():
        try:
            return json.loads(config_path.read_text(encoding="utf-8")), False
        except (OSError, ValueError) as exc:
            raise error(f"cannot read checkpoint config {config_path}: {exc}") from exc
    from safetensors import safe_open

    try:
        with safe_open(str(weights_path), framework="pt") as handle:
            metadata = handle.metadata() or {}
    except Exception as exc:  # safetensors raises its own error types for corrupt headers
        raise error(f"cannot read {what} checkpoint {weights_path}: {exc}") from exc
    if "config" not in metadata:
        raise error(f"checkpoint {weights_path} has no {config_path.name} beside it and no embedded config")
    return json.loads(metadata["config"]), True


def read_float32_tensors(weights_path: Path, error: type[Exception], what: str) -> dict[str, Any]:
    """The weights' tensors on the CPU, floating-point ones as float32; ``error`` for a truncated
    or garbled file."""
    from safetensors.torch import load_file

    try:
        tensors = load_file(str(weights_path), device="cpu")
    except Exception as exc:  # a truncated or garbled file
        raise error(f"cannot read {what} checkpoint {weights_path}: {exc}") from exc
    return {name: t.float() if t.is_floating_point() else t for name, t in tensors.items()}


def load_state_exactly(model: Any, state: Mapping[str, Any], weights_path: Path, error: type[Exception], fits: str) -> None:
    """Load ``state`` into ``model``; ``error`` naming what is missing and unexpected unless every
    tensor fits (``fits`` says what the weights should have fitted, e.g. "a resnet18 model")."""
    missing, unexpected = model.load_state_dict(dict(state), strict=False)
    if missing or unexpected:
        raise error(
            f"checkpoint {weights_path} does not fit {fits} "
            f"(missing {len(missing)} tensors, e.g. {missing[:2]}; unexpected {len(unexpected)}, e.g. {unexpected[:2]})"
        )
