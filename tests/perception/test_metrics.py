"""Confusion matrix and IoU on a hand-counted case."""

from __future__ import annotations

import numpy as np
import pytest

from imaginenav.perception.metrics import class_scores, confusion_matrix, mean_iou


def test_iou_precision_recall_from_one_confusion_matrix() -> None:
    truth = np.array([[0, 1, 1, 2], [2, 2, 1, 0]])
    predicted = np.array([[0, 1, 2, 2], [2, 1, 1, 0]])
    confusion = confusion_matrix(truth, predicted, 3)
    assert confusion.sum() == 8 and confusion[1, 2] == 1 and confusion[2, 1] == 1
    scores = class_scores(confusion, ["none", "chair", "bed"])
    # chair: 2 true positives, 1 missed, 1 false: IoU 2/4, precision 2/3, recall 2/3.
    assert scores["chair"]["iou"] == pytest.approx(0.5)
    assert scores["chair"]["precision"] == pytest.approx(2 / 3) and scores["chair"]["recall"] == pytest.approx(2 / 3)
    assert mean_iou(confusion, ["none", "chair", "bed"], ["chair", "bed"]) == pytest.approx(0.5)


def test_absent_classes_do_not_count_in_the_mean() -> None:
    confusion = confusion_matrix(np.array([1, 1]), np.array([1, 1]), 3)
    scores = class_scores(confusion, ["none", "chair", "bed"])
    assert scores["bed"]["iou"] is None and scores["bed"]["pixels"] == 0
    assert mean_iou(confusion, ["none", "chair", "bed"], ["chair", "bed"]) == 1.0
    assert mean_iou(confusion, ["none", "chair", "bed"], ["bed"]) is None
