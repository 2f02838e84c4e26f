"""Checking a run's detector against ground truth, along the trajectory the agent actually drove.

:class:`DetectionAudit` wraps the detector an agent was built with and answers every call exactly as
the wrapped one does; beside that it reads the same views' ground-truth ``category`` channel with the
oracle's rule (:class:`~imaginenav.detectors.semantic.SemanticDetector`, at least ``min_pixels``
in-range target pixels in one blob) and keeps, per episode:

* ``detection_fired``: the detector reported the target at least once;
* ``first_detection_true``: the first call that reported it did so on a view where the ground truth
  has the target (None when it never fired): the event "target found" is a true positive;
* ``target_truly_seen``: some view the detector was given had the target by the ground truth.

Over episodes, precision is the share of ``first_detection_true`` among those that fired, recall the
share of episodes with a true first detection among those where the target was truly seen
(:func:`imaginenav.eval.aggregate.detection_scores`).

With a ``probe`` (:class:`LearnedBlobProbe`), each view's record also holds the learned model's
largest target blob under several depth limits, so the learned detector's thresholds can be chosen
afterwards over the same views (``imaginenav perception calibrate``).

An env whose views have no ``category`` channel (a robot) cannot be audited: the audit then records
nothing and reports None.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from imaginenav.core.protocols import Detection, TargetDetector
from imaginenav.core.types import View
from imaginenav.detectors.semantic import SemanticDetector, blob_sizes, in_range_mask

__all__ = ["DetectionAudit", "LearnedBlobProbe", "ViewRecord", "largest_blob", "GROUND_TRUTH_MIN_PIXELS"]

GROUND_TRUTH_MIN_PIXELS = 20
"""The oracle's rule for "the target is in this view": this many in-range target pixels in one blob."""


def largest_blob(mask: np.ndarray) -> int:
    """Pixels of the largest 8-connected blob of a boolean mask (0 for an empty one)."""
    return int(blob_sizes(mask)[1].max()) if mask.any() else 0


@dataclass
class ViewRecord:
    """One view the detector was given."""

    call: int
    """Index of the detector call (0 = the episode's first)."""
    view: int
    """Index of the view within the call."""
    truth_pixels: int
    """Largest in-range blob of the target in the ground truth (0 when below the oracle's rule)."""
    fired: bool
    """The audited detector reported the target in this view."""
    learned_blobs: list[int] = field(default_factory=list)
    """With a probe: the learned model's largest target blob under each of the probe's depth limits."""


class LearnedBlobProbe:
    """The segmentation model's largest target blob in a view, under several depth limits at once."""

    def __init__(self, segmenter: Any, max_distances: Sequence[float | None]) -> None:
        """``max_distances``: depth limits in metres (None: the sensor's range, as the detector's default)."""
        self.segmenter = segmenter
        self.max_distances = list(max_distances)

    def blobs(self, target: str, views: Sequence[View]) -> list[list[int]]:
        """Per view, the blob size under each depth limit (pixels at the sensor's max range never count)."""
        target_class = self.segmenter.class_index(target, "LearnedBlobProbe")
        out = []
        for view, classes in zip(views, self.segmenter.segment(views)):
            depth = np.asarray(view.depth, dtype=np.float32)
            target_mask = (np.asarray(classes) == target_class) & in_range_mask(view)
            out.append(
                [largest_blob(target_mask if limit is None else target_mask & (depth <= limit)) for limit in self.max_distances]
            )
        return out


class DetectionAudit(TargetDetector):
    """The wrapped detector's answers, each checked against the views' ground truth."""

    def __init__(
        self,
        detector: TargetDetector,
        category_table: Mapping[str, int],
        *,
        min_pixels: int = GROUND_TRUTH_MIN_PIXELS,
        probe: LearnedBlobProbe | None = None,
        keep_views: bool = False,
    ) -> None:
        """``category_table``: name -> id of the views' ``category`` channel (the env's);
        ``keep_views``: keep a :class:`ViewRecord` per view (calibration), else only the summary."""
        self.detector = detector
        self.truth = SemanticDetector(min_pixels=min_pixels, category_table=category_table)
        self.probe = probe
        self.keep_views = keep_views or probe is not None
        self.records: list[ViewRecord] = []
        self.calls = 0
        self.auditable = True
        self.detection_fired = False
        self.first_detection_true: bool | None = None
        self.target_truly_seen = False

    def __getattr__(self, name: str) -> Any:
        # The wrapped detector's other abilities (confirm, prompt hashes) stay visible to the agent.
        if name == "detector":
            raise AttributeError(name)
        return getattr(self.detector, name)

    def detect(self, target: str, views: Sequence[View]) -> list[Detection]:
        detections = self.detector.detect(target, views)
        call, self.calls = self.calls, self.calls + 1
        if not self.auditable or len(views) == 0:
            return detections
        if any(v.category is None for v in views):
            self.auditable = False  # no ground truth to check against (a robot's views)
            return detections
        fired_views = {d.view_index for d in detections}
        truth_pixels = [self._truth_pixels(target, v) for v in views]
        truly = [p >= self.truth.min_pixels for p in truth_pixels]
        self.target_truly_seen |= any(truly)
        if detections and not self.detection_fired:
            self.detection_fired = True
            self.first_detection_true = any(truly[i] for i in fired_views if 0 <= i < len(views))
        if self.keep_views:
            learned = self.probe.blobs(target, views) if self.probe is not None else [[] for _ in views]
            self.records.extend(
                ViewRecord(call=call, view=i, truth_pixels=truth_pixels[i], fired=i in fired_views, learned_blobs=learned[i])
                for i in range(len(views))
            )
        return detections

    def _truth_pixels(self, target: str, view: View) -> int:
        """The largest in-range target blob by the ground truth (0 when it is below the rule)."""
        found = self.truth.detect(target, [view])
        return int(found[0].score) if found else 0

    def summary(self) -> dict[str, Any]:
        """The episode's audit fields (None where the views had no ground truth)."""
        if not self.auditable:
            return {"detection_fired": None, "first_detection_true": None, "target_truly_seen": None}
        return {
            "detection_fired": self.detection_fired,
            "first_detection_true": self.first_detection_true,
            "target_truly_seen": self.target_truly_seen,
        }
