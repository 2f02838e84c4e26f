"""The semantic detector: ground-truth masks of the built-in world (the oracle detector).

A view's ``category`` channel holds the true category of every pixel (the built-in world renders it;
habitat's semantic sensor plus the scene's annotations give the same). The detector reports the
target category's pixels, **within the depth sensor's range only**: pixels whose depth is at the
max range (the target farther than the sensor sees) are not "detected", as a detector working from
the depth-registered image could not place them. Pixels clipped at the min range count (the target
is just near). The detection's pixel is the centroid of the largest connected blob
(``scipy.ndimage.label``, 8-connected), snapped to the blob pixel nearest it when the centroid
falls outside the blob (an L-shaped chair); its mask is that blob and its score the blob's pixel
count.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import ndimage

from imaginenav.core.build import BuildContext, keyword_options
from imaginenav.core.categories import SemanticsRequiredError, resolve_category_id
from imaginenav.core.protocols import Detection, TargetDetector
from imaginenav.core.types import View

__all__ = ["SemanticDetector", "in_range_mask", "blob_sizes"]

_EIGHT_CONNECTED = np.ones((3, 3), dtype=bool)
FAR_TOLERANCE = 1e-5
"""Depth within this of the sensor's max range (metres) counts as beyond range."""


def in_range_mask(view: View, far_tolerance: float = FAR_TOLERANCE) -> np.ndarray:
    """Pixels whose depth is finite and short of the sensor's max range (the detectors' rule)."""
    depth = np.asarray(view.depth)
    return np.isfinite(depth) & (depth < view.depth_range[1] - far_tolerance)


def blob_sizes(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """8-connected blobs of a boolean mask: the label image and each label's pixel count (label 0,
    the background, counted 0)."""
    labels, count = ndimage.label(mask, structure=_EIGHT_CONNECTED)
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    sizes[0] = 0
    return labels, sizes


class SemanticDetector(TargetDetector):
    """Finds the target category in each view's ``category`` channel, one detection per view at most."""

    name = "semantic"

    def __init__(
        self, min_pixels: int = 20, category_table: Mapping[str, int] | None = None, far_tolerance: float = FAR_TOLERANCE
    ) -> None:
        """``min_pixels``: the largest blob must have at least this many in-range pixels to count;
        ``far_tolerance``: depth within this of the max range (metres) counts as beyond range."""
        if min_pixels < 1:
            raise ValueError(f"min_pixels must be >= 1, got {min_pixels}")
        self.min_pixels = int(min_pixels)
        self.far_tolerance = float(far_tolerance)
        self.category_table: dict[str, int] | None = dict(category_table) if category_table is not None else None

    def set_category_table(self, table: Mapping[str, int]) -> None:
        """Category name -> id of the views' ``category`` channel (e.g. ``env.category_table``)."""
        self.category_table = dict(table)

    def detect(self, target: str, views: Sequence[View]) -> list[Detection]:
        """Detections in view order (views without the target in range give none)."""
        target_id = resolve_category_id(target, self.category_table, "SemanticDetector")
        detections = []
        for index, view in enumerate(views):
            if view.category is None:
                raise SemanticsRequiredError(
                    f"view {index} has no category channel: the semantic detector reads ground-truth categories "
                    f"(the built-in world's 'category' observation)"
                )
            detection = self._detect_one(index, view, target_id)
            if detection is not None:
                detections.append(detection)
        return detections

    def _detect_one(self, index: int, view: View, target_id: int) -> Detection | None:
        category = np.asarray(view.category)
        depth = np.asarray(view.depth)
        if depth.shape != category.shape:
            raise ValueError(f"view {index}: depth shape {depth.shape} does not match category {category.shape}")
        mask = (category == target_id) & in_range_mask(view, self.far_tolerance)
        if np.count_nonzero(mask) < self.min_pixels:
            return None
        labels, sizes = blob_sizes(mask)
        largest = int(np.argmax(sizes))
        if sizes[largest] < self.min_pixels:
            return None
        blob = labels == largest
        rows, cols = np.nonzero(blob)
        cv, cu = rows.mean(), cols.mean()
        # The pixel containing the centroid (pixel i spans [i, i + 1), its centre at i + 0.5).
        u, v = int(np.floor(cu + 0.5)), int(np.floor(cv + 0.5))
        if not blob[v, u]:
            nearest = int(np.argmin((rows - cv) ** 2 + (cols - cu) ** 2))
            u, v = int(cols[nearest]), int(rows[nearest])
        return Detection(view_index=index, pixel=(u, v), mask=blob, score=float(sizes[largest]))


# -- building from options (compose registry entry) --
def build_semantic_detector(options: Mapping[str, Any], ctx: BuildContext) -> SemanticDetector:
    """The ``semantic`` detector: ``options`` are its keyword arguments; the category table is the env's."""
    return SemanticDetector(
        category_table=ctx.category_table, **keyword_options(SemanticDetector, options, given=("category_table",))
    )
