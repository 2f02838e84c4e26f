"""The learned detector: the target found in the masks of the segmentation model, with depth.

All views of a call go through the model in one batched forward
(:class:`~imaginenav.perception.segmenter.Segmenter`); a view's predicted class map then plays the
part of the oracle's ``category`` channel, and the target is found exactly as
:class:`~imaginenav.detectors.semantic.SemanticDetector` finds it (largest 8-connected blob of
in-range target pixels, at least ``min_pixels`` of them; its centroid pixel snapped into the blob),
with pixels farther than ``max_distance`` dropped first; both thresholds default to those chosen on
val episodes and recorded in the checkpoint (:mod:`imaginenav.eval.perception`). The views' own ``category`` channel is
never read. The model is closed-set (the built-in world's categories): another target is an
``UnknownTargetError`` pointing at the ``vlm`` detector.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from imaginenav.core.build import BuildContext, keyword_options
from imaginenav.core.protocols import Detection, TargetDetector
from imaginenav.core.types import View
from imaginenav.detectors.semantic import SemanticDetector

__all__ = ["LearnedDetector", "CALIBRATED", "DEFAULT_MIN_PIXELS"]

CALIBRATED = "calibrated"
"""A threshold taken from the checkpoint's ``detector`` record (written by ``perception calibrate``)."""
DEFAULT_MIN_PIXELS = 20
"""min_pixels of a checkpoint that records no calibration (the oracle's rule)."""


class LearnedDetector(TargetDetector):
    """Finds the target category in the segmentation model's masks of each view, one detection per view at most."""

    name = "learned"

    def __init__(
        self,
        checkpoint: str | None = None,
        min_pixels: int | None = None,
        max_distance: float | str | None = CALIBRATED,
        device: str = "cpu",
        segmenter: Any = None,
    ) -> None:
        """``checkpoint``: the segmentation model (None: the packaged one); ``min_pixels``: the
        largest blob must have at least this many in-range target pixels (None: the value calibrated
        on val episodes and recorded in the checkpoint, scaled by the views' pixel count against the
        calibration's, since a blob's size scales with the image's area; else 20); ``max_distance``: target pixels
        farther than this (depth, metres) are dropped (None: only those at the sensor's max range;
        "calibrated": the checkpoint's calibrated value, else None); ``segmenter``: a ready
        :class:`Segmenter` instead of ``checkpoint`` (tests). ``imaginenav perception calibrate``
        chooses and records both."""
        if segmenter is None:
            from imaginenav.perception.segmenter import shared_segmenter

            segmenter = shared_segmenter(checkpoint, device=device)
        self.segmenter = segmenter
        calibrated = (getattr(segmenter, "config", None) or {}).get("detector") or {}
        if max_distance == CALIBRATED:
            max_distance = calibrated.get("max_distance")
        elif isinstance(max_distance, str):
            raise ValueError(f"max_distance must be a number, None or {CALIBRATED!r}, got {max_distance!r}")
        if max_distance is not None and not float(max_distance) > 0:
            raise ValueError(f"max_distance must be positive or None, got {max_distance}")
        self.max_distance = None if max_distance is None else float(max_distance)
        # Pixels of the views the calibrated min_pixels was chosen on (None: use it as it is).
        self._calibrated_area: int | None = None
        if min_pixels is None:
            min_pixels = int(calibrated.get("min_pixels", DEFAULT_MIN_PIXELS))
            size = calibrated.get("resolution")
            self._calibrated_area = int(size[0]) * int(size[1]) if size else None
        # The blob rule is the oracle's, read on the model's class ids.
        self._blobs = SemanticDetector(min_pixels=min_pixels, category_table=segmenter.class_table)
        self._blobs_by_area: dict[int, SemanticDetector] = {}

    @property
    def min_pixels(self) -> int:
        """The threshold at the calibration's resolution (or as given)."""
        return self._blobs.min_pixels

    def _blobs_for(self, view: View) -> SemanticDetector:
        area = int(np.asarray(view.depth).size)
        if self._calibrated_area is None or area == self._calibrated_area:
            return self._blobs
        if area not in self._blobs_by_area:
            scaled = max(1, round(self._blobs.min_pixels * area / self._calibrated_area))
            self._blobs_by_area[area] = SemanticDetector(min_pixels=scaled, category_table=self._blobs.category_table)
        return self._blobs_by_area[area]

    def detect(self, target: str, views: Sequence[View]) -> list[Detection]:
        """Detections in view order (views without the target in range give none)."""
        target_class = self.segmenter.class_index(target, "LearnedDetector")
        if len(views) == 0:
            return []
        masks = self.segmenter.segment(views)
        detections = []
        for index, (view, classes) in enumerate(zip(views, masks)):
            classes = np.asarray(classes)
            if self.max_distance is not None:
                depth = np.asarray(view.depth, dtype=np.float32)
                classes = np.where(np.isfinite(depth) & (depth <= self.max_distance), classes, 0)
            # Only the target's class matters to the blob rule: the rest goes to 0.
            seen = view.with_(category=np.where(classes == target_class, target_class, 0).astype(np.int32), semantic=None)
            found = self._blobs_for(view).detect(target, [seen])
            detections.extend(dataclasses.replace(d, view_index=index) for d in found)
        return detections


# -- building from options (compose registry entry) --
def build_learned_detector(options: Mapping[str, Any], ctx: BuildContext) -> LearnedDetector:
    """The ``learned`` detector: ``options`` are its keyword arguments (checkpoint, min_pixels, max_distance, device)."""
    return LearnedDetector(**keyword_options(LearnedDetector, options, given=("segmenter",)))
