"""The learned detector: the target found in the masks of the segmentation model, with depth.

All views of a call go through the model in one batched forward
(:class:`~imaginenav.perception.segmenter.Segmenter`); a view's predicted class map then plays the
part of the oracle's ``category`` channel, and the target is found exactly as
:class:`~imaginenav.detectors.semantic.SemanticDetector` finds it (largest 8-connected blob of
in-range target pixels, at least ``min_pixels`` of them; its centroid pixel snapped into the blob),
with pixels farther than ``max_distance`` dropped first. The views' own ``category`` channel is
never read. The model is closed-set (the built-in world's categories): another target is an
``UnknownTargetError`` pointing at the ``vlm`` detector.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from imaginenav.core.build import BuildContext, keyword_options
from imaginenav.core.protocols import Detection, TargetDetector
from imaginenav.core.types import View
from imaginenav.detectors.semantic import SemanticDetector

__all__ = ["LearnedDetector"]


class LearnedDetector(TargetDetector):
    """Finds the target category in the segmentation model's masks of each view, one detection per view at most."""

    name = "learned"

    def __init__(
        self,
        checkpoint: str | None = None,
        min_pixels: int = 20,
        max_distance: float | None = None,
        device: str = "cpu",
        segmenter: Any = None,
    ) -> None:
        """``checkpoint``: the segmentation model (None: the packaged one); ``min_pixels``: the
        largest blob must have at least this many in-range target pixels; ``max_distance``: target
        pixels farther than this (depth, metres) are dropped (None: only those at the sensor's max
        range); ``segmenter``: a ready :class:`Segmenter` instead of ``checkpoint`` (tests).
        Both thresholds are to be calibrated on val episodes."""
        if max_distance is not None and not max_distance > 0:
            raise ValueError(f"max_distance must be positive or None, got {max_distance}")
        self.max_distance = None if max_distance is None else float(max_distance)
        if segmenter is None:
            from imaginenav.perception.segmenter import shared_segmenter

            segmenter = shared_segmenter(checkpoint, device=device)
        self.segmenter = segmenter
        # The blob rule is the oracle's, read on the model's class ids.
        self._blobs = SemanticDetector(min_pixels=min_pixels, category_table=segmenter.class_table)

    @property
    def min_pixels(self) -> int:
        return self._blobs.min_pixels

    def detect(self, target: str, views: Sequence[View]) -> list[Detection]:
        """Detections in view order (views without the target in range give none)."""
        target_class = self.segmenter.class_index(target, "LearnedDetector")
        if len(views) == 0:
            return []
        masks = self.segmenter.segment(views)
        seen = []
        for view, classes in zip(views, masks):
            classes = np.asarray(classes)
            if self.max_distance is not None:
                depth = np.asarray(view.depth, dtype=np.float32)
                classes = np.where(np.isfinite(depth) & (depth <= self.max_distance), classes, 0)
            # Only the target's class matters to the blob rule: the rest goes to 0.
            seen.append(view.with_(category=np.where(classes == target_class, target_class, 0).astype(np.int32), semantic=None))
        return self._blobs.detect(target, seen)


# -- building from options (compose registry entry) --
def build_learned_detector(options: Mapping[str, Any], ctx: BuildContext) -> LearnedDetector:
    """The ``learned`` detector: ``options`` are its keyword arguments (checkpoint, min_pixels, max_distance, device)."""
    return LearnedDetector(**keyword_options(LearnedDetector, options, given=("segmenter",)))
