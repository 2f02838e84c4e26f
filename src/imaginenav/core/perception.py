"""Which perception the offline stack reads by default: the learned model, or the oracle's labels.

``"oracle"``: the ``semantic`` detector (the env's ground-truth masks) and the semantic planner
reading the imagined views' warped label channel. ``"learned"``: the ``learned`` detector and the
semantic planner running the segmentation model on each imagined RGB image. Methods name either
explicitly with a ``-oracle-perception`` / ``-learned-perception`` suffix (``eval.methods``);
:data:`DEFAULT_PERCEPTION` decides the rest (the ``run``/``demo`` defaults and unsuffixed methods).
Imports nothing.
"""

__all__ = [
    "PERCEPTIONS",
    "DEFAULT_PERCEPTION",
    "PERCEPTION_DETECTOR",
    "PERCEPTION_PLANNER_SEMANTICS",
    "PERCEPTION_SUFFIXES",
    "split_perception_suffix",
]

PERCEPTIONS = ("learned", "oracle")
"""The perceptions a method can be run with."""

DEFAULT_PERCEPTION = "learned"
"""The default perception: the packaged segmentation model (``imaginenav/checkpoints/perception_seg``,
trained on the built-in world's train houses, its detector thresholds chosen on val episodes). The
oracle's labels are a named row (``-oracle-perception``, ``--detector semantic``), never the default."""

PERCEPTION_DETECTOR = {"learned": "learned", "oracle": "semantic"}
"""Perception -> the detector (registry name) that reads it."""

PERCEPTION_PLANNER_SEMANTICS = {"learned": "learned", "oracle": "labels"}
"""Perception -> the semantic planner's ``semantics`` option."""

PERCEPTION_SUFFIXES: dict[str, str] = {f"-{p}-perception": p for p in PERCEPTIONS}
"""Method-name suffix -> the perception it pins (``imaginenav-learned-perception``)."""


def split_perception_suffix(method: str) -> tuple[str, str | None]:
    """``("imaginenav", "oracle")`` of ``"imaginenav-oracle-perception"``; ``(method, None)`` without a suffix."""
    for suffix, perception in PERCEPTION_SUFFIXES.items():
        if method.endswith(suffix):
            return method[: -len(suffix)], perception
    return method, None
