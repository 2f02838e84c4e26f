"""The ground-truth semantic detector on hand-made views."""

from __future__ import annotations

import numpy as np
import pytest

from imaginenav.core.categories import SemanticsRequiredError, UnknownTargetError
from imaginenav.core.protocols import TargetDetector
from imaginenav.core.types import Intrinsics, View
from imaginenav.detectors.semantic import SemanticDetector

TABLE = {"chair": 3, "sofa": 4}


def view(category: np.ndarray, depth: float | np.ndarray = 2.0) -> View:
    h, w = category.shape
    return View(
        rgb=np.zeros((h, w, 3), np.uint8),
        depth=np.broadcast_to(np.asarray(depth, np.float32), (h, w)).copy(),
        intrinsics=Intrinsics.from_hfov(w, h, 79.0),
        camera_to_world=np.eye(4),
        category=category.astype(np.int32),
    )


def test_centroid_of_the_largest_blob() -> None:
    cat = np.zeros((60, 80), np.int32)
    cat[10:20, 30:50] = 3  # 200 px, centre (40, 15)
    cat[40:45, 5:10] = 3  # a smaller chair
    cat[30:40, 60:70] = 4  # a sofa
    detector = SemanticDetector(min_pixels=20, category_table=TABLE)
    assert isinstance(detector, TargetDetector)
    detections = detector.detect("chair", [view(np.zeros_like(cat)), view(cat)])
    assert len(detections) == 1
    d = detections[0]
    assert d.view_index == 1 and d.pixel == (40, 15) and d.score == 200
    assert d.mask.sum() == 200 and d.mask[15, 40] and not d.mask[42, 7]


def test_centroid_off_the_blob_snaps_onto_it() -> None:
    cat = np.zeros((40, 40), np.int32)
    cat[5:35, 5:9] = 3  # an L: a leg ...
    cat[31:35, 5:35] = 3  # ... and a seat
    (d,) = SemanticDetector(category_table=TABLE).detect("chair", [view(cat)])
    u, v = d.pixel
    assert d.mask[v, u]


def test_out_of_range_and_small_targets_are_not_detected() -> None:
    cat = np.zeros((40, 40), np.int32)
    cat[10:30, 10:30] = 3
    depth = np.full((40, 40), 2.0, np.float32)
    depth[10:30, 10:30] = 5.0  # the chair is beyond the sensor's max range
    detector = SemanticDetector(min_pixels=20, category_table=TABLE)
    assert detector.detect("chair", [view(cat, depth)]) == []
    depth[10:30, 10:12] = 3.0  # 40 pixels of it in range
    (d,) = detector.detect("chair", [view(cat, depth)])
    assert d.score == 40
    assert SemanticDetector(min_pixels=50, category_table=TABLE).detect("chair", [view(cat, depth)]) == []


def test_clear_errors() -> None:
    cat = np.zeros((10, 10), np.int32)
    with pytest.raises(UnknownTargetError, match="category table"):
        SemanticDetector().detect("chair", [view(cat)])
    detector = SemanticDetector(category_table=TABLE)
    with pytest.raises(SemanticsRequiredError, match="category channel"):
        detector.detect("chair", [view(cat).with_(category=None)])
    with pytest.raises(UnknownTargetError, match="toaster"):
        detector.detect("toaster", [view(cat)])
