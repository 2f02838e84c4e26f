"""Shared helpers of the perception tests: a synthetic view set (no rendering) and a tiny model."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from imaginenav.perception.views import POSE_KINDS, VIEW_SET_FORMAT

SYNTHETIC_CATEGORIES = {"chair": 1, "bed": 2, "wall": 3}
"""A small category table: two goal categories and a structure one."""


def write_synthetic_view_set(folder: Path, views: int = 8, size: int = 32, seed: int = 0, shard_size: int = 4) -> Path:
    """A view set of flat-coloured images: a red square is a chair, a green one a bed, the rest
    wall; written in the format ``make-views`` writes."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    shards = []
    for index, start in enumerate(range(0, views, shard_size)):
        n = min(shard_size, views - start)
        rgb = np.full((n, size, size, 3), 90, np.uint8)
        category = np.full((n, size, size), 3, np.uint8)
        for k in range(n):
            for cid, colour in ((1, (220, 30, 30)), (2, (30, 200, 40))):
                r, c = rng.integers(0, size - 10, 2)
                rgb[k, r : r + 10, c : c + 10] = colour
                category[k, r : r + 10, c : c + 10] = cid
        buffer = io.BytesIO()
        np.savez_compressed(
            buffer,
            rgb=rgb,
            depth=np.full((n, size, size), 2.0, np.float16),
            category=category,
            camera_to_world=np.tile(np.eye(4, dtype=np.float32), (n, 1, 1)),
            kind=np.zeros(n, np.int8),
            scene_id=np.array("synthetic"),
        )
        name = f"shard_{index:05d}.npz"
        (folder / name).write_bytes(buffer.getvalue())
        shards.append({"file": name, "scene_id": "synthetic", "views": n})
    manifest = {
        "format": VIEW_SET_FORMAT,
        "config": {"synthetic": True, "views": views, "poses": POSE_KINDS[0]},
        "dataset": str(folder),
        "categories": SYNTHETIC_CATEGORIES,
        "scene_ids": ["synthetic"],
        "shards": shards,
    }
    (folder / "manifest.json").write_text(json.dumps(manifest))
    return folder


@pytest.fixture
def tiny_net():
    """An untrained small network over the synthetic table, at 32²."""
    import torch

    from imaginenav.perception.model import SegmentationNet
    from imaginenav.perception.trainer import class_names_of

    torch.manual_seed(0)
    return SegmentationNet(class_names_of(SYNTHETIC_CATEGORIES), "lraspp_mobilenet_v3_small", input_size=32).eval()
