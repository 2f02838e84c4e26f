"""Target detectors: find the goal category in the current views
(``core.protocols.TargetDetector``): ``semantic`` (ground-truth masks, an oracle), ``learned`` (the segmentation model's masks) and ``vlm``.

May import: ``core``, ``vlm`` and ``perception``.
"""
