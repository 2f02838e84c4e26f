"""The runtime of the learned perception: views in, a per-pixel class map per view out.

:class:`Segmenter` runs a :class:`~imaginenav.perception.model.SegmentationNet` on a batch of
views in one forward: each view's RGB (and depth, when the model takes it) is resized to the
model's input size (bilinear for RGB, nearest for depth), the argmax classes are resized back to
the view's size (nearest). :func:`shared_segmenter` loads a checkpoint once per process, so the
detector and the planner of a run share one model.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from imaginenav.core.categories import UnknownTargetError, resolve_category_id
from imaginenav.core.types import View

__all__ = ["Segmenter", "shared_segmenter"]


class Segmenter:
    """Per-pixel classes of views by a segmentation network (``class_names[k]`` is class ``k``)."""

    def __init__(self, model: Any, config: dict[str, Any] | None = None, device: str = "cpu") -> None:
        self.model = model.to(device).eval()
        self.config = dict(config or model.config())
        self.device = device
        self.class_names: list[str] = list(model.class_names)
        self.class_table: dict[str, int] = {name: k for k, name in enumerate(self.class_names) if k > 0}
        """Category name -> class index (class 0, "none", is not a category)."""

    @classmethod
    def from_checkpoint(cls, path: str | os.PathLike | None = None, device: str = "cpu") -> Segmenter:
        """The model of ``path`` (None: the packaged one)."""
        from imaginenav.perception.checkpoint import default_checkpoint_path, load_segmentation_checkpoint

        model, config = load_segmentation_checkpoint(path if path is not None else default_checkpoint_path(), device=device)
        return cls(model, config, device=device)

    def class_index(self, category: str, who: str = "the learned perception") -> int:
        """The class index of a category name (compared normalised); an ``UnknownTargetError``
        naming the model's categories when it has none (the model is closed-set)."""
        try:
            return resolve_category_id(category, self.class_table, who)
        except UnknownTargetError as exc:
            raise UnknownTargetError(
                f"{who}: {exc} — the segmentation model is closed-set (the built-in world's categories); "
                "the vlm detector takes other categories"
            ) from None

    def segment(self, views: Sequence[View]) -> list[np.ndarray]:
        """One (H, W) int64 class map per view, at the view's size, from one batched forward."""
        if len(views) == 0:
            return []
        rgb = [np.asarray(v.rgb) for v in views]
        depth = [np.asarray(v.depth, dtype=np.float32) for v in views] if self.model.use_depth else None
        maps = self.segment_arrays(rgb, depth)
        return list(maps)

    def segment_arrays(self, rgb: Sequence[np.ndarray], depth: Sequence[np.ndarray] | None = None) -> list[np.ndarray]:
        """Class maps of (H, W, 3) uint8 images (and (H, W) depths in metres when the model takes
        depth), each at its own size."""
        import torch
        import torch.nn.functional as F

        size = self.model.input_size
        if self.model.use_depth and depth is None:
            raise ValueError("this segmentation model takes depth: pass the views' depth")
        batch = []
        for k, image in enumerate(rgb):
            if image.ndim != 3 or image.shape[2] != 3:
                raise ValueError(f"image {k}: expected (H, W, 3) RGB, got shape {image.shape}")
            x = torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1)[None].float().div_(255.0)
            if x.shape[-2:] != (size, size):
                x = F.interpolate(x, size=(size, size), mode="bilinear", align_corners=False, antialias=True)
            if self.model.use_depth:
                assert depth is not None
                d = torch.from_numpy(np.ascontiguousarray(depth[k], dtype=np.float32))[None, None]
                # Non-finite depth is "no reading", as the trainer's depth dropout blanks it: zero.
                d = torch.nan_to_num(d, nan=0.0, posinf=0.0, neginf=0.0).clamp_(0.0, self.model.max_depth) / self.model.max_depth
                if d.shape[-2:] != (size, size):
                    d = F.interpolate(d, size=(size, size), mode="nearest")
                x = torch.cat([x, d], dim=1)
            batch.append(x)
        with torch.inference_mode():
            logits = self.model(torch.cat(batch).to(self.device)).cpu()
        # numpy's argmax over the class axis takes about half of torch's on one thread (an eval
        # worker; (B, 30, 128, 128) logits; with 2 threads at batch 6 they are about even); both
        # return the first maximum, so the maps are the same.
        classes = logits.numpy().argmax(axis=1)
        out = []
        for k, image in enumerate(rgb):
            h, w = image.shape[:2]
            if (h, w) != (size, size):
                resized = F.interpolate(torch.from_numpy(classes[k])[None, None].float(), size=(h, w), mode="nearest")
                out.append(resized[0, 0].numpy().astype(np.int64))
            else:
                out.append(classes[k].astype(np.int64))
        return out


@functools.lru_cache(maxsize=4)
def _cached(path: str, device: str) -> Segmenter:
    return Segmenter.from_checkpoint(path, device=device)


def shared_segmenter(path: str | os.PathLike | None = None, device: str = "cpu") -> Segmenter:
    """The segmenter of a checkpoint (None: the packaged one), loaded once per process and device."""
    from imaginenav.perception.checkpoint import checkpoint_paths, default_checkpoint_path

    weights, _ = checkpoint_paths(path if path is not None else default_checkpoint_path())
    return _cached(str(Path(weights).resolve()), device)
