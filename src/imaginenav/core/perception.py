"""Which perception the offline stack reads by default: the learned model, or the oracle's labels.

``"oracle"``: the ``semantic`` detector (the env's ground-truth masks) and the semantic planner
reading the imagined views' warped label channel. ``"learned"``: the ``learned`` detector and the
semantic planner running the segmentation model on each imagined RGB image. Methods name either
explicitly with a ``-oracle-perception`` / ``-learned-perception`` suffix (``eval.methods``);
:data:`DEFAULT_PERCEPTION` decides the rest (the ``run``/``demo`` defaults and unsuffixed methods).
Imports nothing.
"""

__all__ = ["PERCEPTIONS", "DEFAULT_PERCEPTION", "PERCEPTION_DETECTOR", "PERCEPTION_PLANNER_SEMANTICS"]

PERCEPTIONS = ("learned", "oracle")
"""The perceptions a method can be run with."""

DEFAULT_PERCEPTION = "oracle"
"""The default perception. Switching the project to learned perception is this one line
(``"learned"``), once the packaged model is trained on the final houses."""

PERCEPTION_DETECTOR = {"learned": "learned", "oracle": "semantic"}
"""Perception -> the detector (registry name) that reads it."""

PERCEPTION_PLANNER_SEMANTICS = {"learned": "learned", "oracle": "labels"}
"""Perception -> the semantic planner's ``semantics`` option."""
