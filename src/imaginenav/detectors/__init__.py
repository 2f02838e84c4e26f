"""Target detectors: find the goal category in the current views
(``core.protocols.TargetDetector``): ``semantic`` (ground-truth masks, an oracle) and ``vlm``.

May import: ``core`` and ``vlm``.
"""
