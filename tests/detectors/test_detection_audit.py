"""The detection audit: the wrapped detector's answers unchanged, its first detection checked against ground truth."""

from __future__ import annotations

import numpy as np

from imaginenav.core.protocols import ConfirmsTarget, Detection
from imaginenav.core.types import Intrinsics, View
from imaginenav.detectors.audit import DetectionAudit, LearnedBlobProbe, largest_blob

TABLE = {"chair": 1, "sofa": 2}


def view(chair_pixels: int = 0, depth: float = 2.0, labelled: bool = True) -> View:
    """A 40x40 view whose ground truth has a chair blob of ``chair_pixels`` pixels (a row-major run)."""
    category = np.zeros((40, 40), np.int32)
    category.flat[:chair_pixels] = 1
    return View(
        rgb=np.zeros((40, 40, 3), np.uint8),
        depth=np.full((40, 40), depth, np.float32),
        intrinsics=Intrinsics.from_hfov(40, 40, 79.0),
        camera_to_world=np.eye(4),
        category=category if labelled else None,
        depth_range=(0.5, 5.0),
    )


class Scripted:
    """Answers a scripted list of view indices per call."""

    def __init__(self, answers: list[list[int]]) -> None:
        self.answers = answers
        self.calls = 0

    def detect(self, target, views):
        fired = self.answers[self.calls]
        self.calls += 1
        return [Detection(view_index=i, pixel=(0, 0)) for i in fired]


def test_answers_pass_through_and_a_false_first_detection_is_recorded() -> None:
    inner = Scripted([[], [0], [1]])
    audit = DetectionAudit(inner, TABLE)
    assert audit.detect("chair", [view(0), view(0)]) == []
    # Fires on view 0, where the truth has 5 chair pixels (< 20): a false "target found".
    first = audit.detect("chair", [view(5), view(300)])
    assert [d.view_index for d in first] == [0]
    audit.detect("chair", [view(0), view(300)])  # later true detections do not change the verdict
    assert audit.summary() == {"detection_fired": True, "first_detection_true": False, "target_truly_seen": True}
    assert audit.calls == 3


def test_a_true_first_detection_and_an_episode_that_never_fires() -> None:
    audit = DetectionAudit(Scripted([[1]]), TABLE)
    audit.detect("chair", [view(0), view(60)])
    assert audit.summary()["first_detection_true"] is True
    quiet = DetectionAudit(Scripted([[]]), TABLE)
    quiet.detect("chair", [view(100)])
    assert quiet.summary() == {"detection_fired": False, "first_detection_true": None, "target_truly_seen": True}


def test_target_beyond_range_is_not_truly_seen_and_unlabelled_views_are_not_audited() -> None:
    far = DetectionAudit(Scripted([[0]]), TABLE)
    far.detect("chair", [view(400, depth=5.0)])  # at the sensor's max range
    assert far.summary() == {"detection_fired": True, "first_detection_true": False, "target_truly_seen": False}
    robot = DetectionAudit(Scripted([[0]]), TABLE)
    assert len(robot.detect("chair", [view(100, labelled=False)])) == 1
    assert robot.summary() == {"detection_fired": None, "first_detection_true": None, "target_truly_seen": None}


def test_the_wrapped_detectors_other_abilities_stay_visible() -> None:
    class Confirming(Scripted):
        def confirm(self, target, views):
            return True

    assert isinstance(DetectionAudit(Confirming([[]]), TABLE), ConfirmsTarget)
    assert not isinstance(DetectionAudit(Scripted([[]]), TABLE), ConfirmsTarget)


def test_the_probe_records_learned_blobs_under_each_depth_limit() -> None:
    class Segmenter:
        class_table = TABLE

        def class_index(self, target, who=""):
            return TABLE[target]

        def segment(self, views):
            classes = np.zeros((40, 40), np.int64)
            classes[:10, :10] = 1  # 100 px, the top half of them 4 m away (below)
            return [classes for _ in views]

    near_far = view(0)
    near_far.depth[:5, :] = 4.0
    audit = DetectionAudit(Scripted([[]]), TABLE, probe=LearnedBlobProbe(Segmenter(), [None, 3.0]))
    audit.detect("chair", [near_far])
    (record,) = audit.records
    assert (record.call, record.view, record.truth_pixels, record.fired) == (0, 0, 0, False)
    assert record.learned_blobs == [100, 50]


def test_largest_blob_is_eight_connected() -> None:
    mask = np.zeros((5, 5), bool)
    mask[0, 0] = mask[1, 1] = mask[2, 2] = True  # diagonal: one blob
    mask[4, 4] = True
    assert largest_blob(mask) == 3 and largest_blob(np.zeros((3, 3), bool)) == 0
