"""Planners: pick the most promising option (imagined view) for finding the target
(``core.protocols.Planner``): ``semantic`` (the offline stand-in, not a VLM), ``vlm`` (paper 3.3),
``random``.

May import: ``core``, ``vlm`` and ``perception`` (the semantic planner's learned semantics).
"""
