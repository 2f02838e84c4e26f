"""Perception from pixels: the learned segmentation model of the built-in world and its runtime.

``model`` (the network: a torchvision LR-ASPP on MobileNetV3 trained from scratch, RGB or RGB-D
to a per-pixel class), ``checkpoint`` (fp16 safetensors + JSON config), ``segmenter`` (the runtime
that detectors and planners call: views in, per-pixel category names' indices out, one batched
forward), ``metrics`` (confusion matrices, IoU); and, for making the model, ``views`` (view sets
rendered in a dataset's houses, resumable shards), ``trainer`` and ``evaluate`` (docs/perception.md).

The model is closed-set: it knows the categories of the built-in world it was trained on; an open
vocabulary goes to the ``vlm`` detector.

May import: ``core``, ``world`` (view sets are rendered in its houses) and ``synthesizers`` (the
evaluation of imagined views warps them). Torch is imported lazily by the runtime's users.
"""
