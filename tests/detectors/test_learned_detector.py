"""The learned detector on synthetic views: the model's masks, not the views' labels, decide."""

from __future__ import annotations

import numpy as np
import pytest

from imaginenav.core.categories import UnknownTargetError
from imaginenav.core.protocols import TargetDetector
from imaginenav.core.types import Intrinsics, View
from imaginenav.detectors.learned import LearnedDetector


class FakeSegmenter:
    """Returns given class maps; counts its calls (one batched forward per detect)."""

    class_table = {"chair": 1, "sofa": 2}

    def __init__(self, maps: list[np.ndarray]) -> None:
        self.maps = maps
        self.calls: list[int] = []

    def class_index(self, category: str, who: str = "") -> int:
        if category not in self.class_table:
            raise UnknownTargetError(f"{category} is not known (closed-set)")
        return self.class_table[category]

    def segment(self, views):
        self.calls.append(len(views))
        return [m.copy() for m in self.maps[: len(views)]]


def view(depth: float | np.ndarray = 2.0, shape=(60, 80)) -> View:
    h, w = shape
    return View(
        rgb=np.zeros((h, w, 3), np.uint8),
        depth=np.broadcast_to(np.asarray(depth, np.float32), (h, w)).copy(),
        intrinsics=Intrinsics.from_hfov(w, h, 79.0),
        camera_to_world=np.eye(4),
        category=np.full((h, w), 1, np.int32),  # the oracle's labels say "chair everywhere": never read
        depth_range=(0.5, 5.0),
    )


def test_detects_the_largest_blob_of_the_models_mask_in_one_forward() -> None:
    chair = np.zeros((60, 80), np.int64)
    chair[10:20, 30:50] = 1  # 200 px, centre (40, 15)
    chair[40:45, 5:10] = 1
    sofa = np.zeros((60, 80), np.int64)
    sofa[30:40, 60:70] = 2
    segmenter = FakeSegmenter([sofa, chair, np.zeros((60, 80), np.int64)])
    detector = LearnedDetector(segmenter=segmenter, min_pixels=20)
    assert isinstance(detector, TargetDetector)
    detections = detector.detect("chair", [view(), view(), view()])
    assert segmenter.calls == [3]
    assert len(detections) == 1
    d = detections[0]
    assert d.view_index == 1 and d.pixel == (40, 15) and d.score == 200 and d.mask.sum() == 200


def test_min_pixels_max_distance_and_the_sensors_range() -> None:
    chair = np.zeros((60, 80), np.int64)
    chair[10:20, 30:50] = 1
    depth = np.full((60, 80), 2.0, np.float32)
    depth[10:20, 30:40] = 4.0  # half the chair is 4 m away
    assert len(LearnedDetector(segmenter=FakeSegmenter([chair]), min_pixels=201).detect("chair", [view()])) == 0
    near = LearnedDetector(segmenter=FakeSegmenter([chair]), min_pixels=20, max_distance=3.0).detect("chair", [view(depth)])
    assert near[0].score == 100 and not near[0].mask[15, 35]
    # At the sensor's max range nothing counts, whatever max_distance says.
    assert LearnedDetector(segmenter=FakeSegmenter([chair])).detect("chair", [view(5.0)]) == []


def test_unknown_targets_and_bad_options_are_refused() -> None:
    detector = LearnedDetector(segmenter=FakeSegmenter([]))
    with pytest.raises(UnknownTargetError, match="closed-set"):
        detector.detect("fridge", [view()])
    assert detector.detect("chair", []) == []
    with pytest.raises(ValueError, match="max_distance"):
        LearnedDetector(segmenter=FakeSegmenter([]), max_distance=0.0)


def test_with_a_real_tiny_model_the_registry_builds_it_from_a_checkpoint(tmp_path) -> None:
    import torch

    from imaginenav.compose.registry import DETECTORS
    from imaginenav.core.build import BuildContext
    from imaginenav.core.observations import CameraSpec
    from imaginenav.perception.checkpoint import save_segmentation_checkpoint
    from imaginenav.perception.model import SegmentationNet

    torch.manual_seed(0)
    net = SegmentationNet(["none", "chair", "sofa"], input_size=32)
    save_segmentation_checkpoint(net, tmp_path / "seg")
    build = DETECTORS.resolve("learned")
    DETECTORS.check_options("learned", {"checkpoint": "x", "min_pixels": 1, "max_distance": 3.0})
    spec = CameraSpec.__new__(CameraSpec)  # the builder does not read the camera spec
    detector = build(
        {"checkpoint": str(tmp_path / "seg"), "min_pixels": 1}, BuildContext(camera_spec=spec, category_table={}, seed=0)
    )
    detections = detector.detect("chair", [view(), view()])
    assert all(d.view_index in (0, 1) and d.score >= 1 for d in detections)


def test_thresholds_default_to_the_checkpoints_calibration() -> None:
    chair = np.zeros((60, 80), np.int64)
    chair[10:20, 30:50] = 1  # 200 px, half of them 4 m away below
    depth = np.full((60, 80), 2.0, np.float32)
    depth[10:20, 30:40] = 4.0
    segmenter = FakeSegmenter([chair])
    segmenter.config = {"detector": {"min_pixels": 150, "max_distance": 3.0}}
    calibrated = LearnedDetector(segmenter=segmenter)
    assert (calibrated.min_pixels, calibrated.max_distance) == (150, 3.0)
    assert calibrated.detect("chair", [view(depth)]) == []  # 100 near pixels < 150
    # Given values win over the calibration; max_distance=None is the sensor's range.
    explicit = LearnedDetector(segmenter=segmenter, min_pixels=20, max_distance=None)
    assert explicit.detect("chair", [view(depth)])[0].score == 200
    # A checkpoint without a calibration: the oracle's rule (20 px) and the sensor's range.
    plain = LearnedDetector(segmenter=FakeSegmenter([chair]))
    assert (plain.min_pixels, plain.max_distance) == (20, None)
    with pytest.raises(ValueError, match="calibrated"):
        LearnedDetector(segmenter=FakeSegmenter([chair]), max_distance="far")
    # Calibrated at 30x40 (a quarter of these 60x80 views): 50 px there is 200 px here.
    quarter = FakeSegmenter([chair, chair])
    quarter.config = {"detector": {"min_pixels": 50, "max_distance": None, "resolution": [40, 30]}}
    scaled = LearnedDetector(segmenter=quarter)
    assert len(scaled.detect("chair", [view(depth)])) == 1  # 200 px >= 200
    chair[10, 30] = 0
    assert scaled.detect("chair", [view(depth)]) == []  # 199 px < 200
