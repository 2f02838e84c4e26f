"""Segmentation scores from one confusion matrix accumulated over all pixels of a view set."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["confusion_matrix", "class_scores", "mean_iou"]


def confusion_matrix(truth: np.ndarray, predicted: np.ndarray, num_classes: int) -> np.ndarray:
    """(C, C) int64 counts, rows the true class, columns the predicted one; pixels whose true class
    is outside ``[0, C)`` are ignored."""
    truth = np.asarray(truth).ravel().astype(np.int64)
    predicted = np.asarray(predicted).ravel().astype(np.int64)
    if truth.shape != predicted.shape:
        raise ValueError(f"truth and prediction differ in size: {truth.size} vs {predicted.size}")
    keep = (truth >= 0) & (truth < num_classes) & (predicted >= 0) & (predicted < num_classes)
    return np.bincount(truth[keep] * num_classes + predicted[keep], minlength=num_classes * num_classes).reshape(
        num_classes, num_classes
    )


def class_scores(confusion: np.ndarray, class_names: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Per class: IoU, precision, recall (None where undefined: a class neither present nor
    predicted) and the number of true pixels."""
    confusion = np.asarray(confusion, dtype=np.float64)
    tp = np.diag(confusion)
    truth = confusion.sum(axis=1)
    predicted = confusion.sum(axis=0)
    out: dict[str, dict[str, Any]] = {}
    for k, name in enumerate(class_names):
        union = truth[k] + predicted[k] - tp[k]
        out[name] = {
            "iou": float(tp[k] / union) if union > 0 else None,
            "precision": float(tp[k] / predicted[k]) if predicted[k] > 0 else None,
            "recall": float(tp[k] / truth[k]) if truth[k] > 0 else None,
            "pixels": int(truth[k]),
        }
    return out


def mean_iou(confusion: np.ndarray, class_names: Sequence[str], over: Sequence[str] | None = None) -> float | None:
    """Mean IoU over the classes ``over`` (default: all) that are present in the truth; None if none is."""
    scores = class_scores(confusion, class_names)
    names = list(over) if over is not None else list(class_names)
    values = [scores[n]["iou"] for n in names if n in scores and scores[n]["pixels"] > 0 and scores[n]["iou"] is not None]
    return float(np.mean(values)) if values else None
