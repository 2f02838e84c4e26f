"""The segmentation network: LR-ASPP (torchvision) on a MobileNetV3 backbone, trained from scratch.

Input: RGB in [0, 1] (B, 3, H, W), optionally with depth as a fourth channel (metres divided by the
sensor's max range, so in [0, 1]); the network normalises its input itself (the mean/std are
buffers saved with the weights). Output: logits (B, C, H, W) at the input's size, class 0 being
"nothing" (no object and no structure: holes, the void past a window) and class ``k`` the
category ``class_names[k]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from torch import nn

__all__ = ["ARCHITECTURES", "SegmentationNet"]

ARCHITECTURES: tuple[str, ...] = ("lraspp_mobilenet_v3_large", "lraspp_mobilenet_v3_small")
"""The architectures a :class:`SegmentationNet` can be built with (both from torchvision, no
pretrained weights: nothing outside this world is learned from)."""

_RGB_MEAN = (0.485, 0.456, 0.406)
_RGB_STD = (0.229, 0.224, 0.225)


def _lraspp(architecture: str, num_classes: int, in_channels: int) -> nn.Module:
    from torchvision.models import mobilenet_v3_large, mobilenet_v3_small
    from torchvision.models._utils import IntermediateLayerGetter
    from torchvision.models.segmentation.lraspp import LRASPP

    if architecture == "lraspp_mobilenet_v3_large":
        backbone = mobilenet_v3_large(weights=None, dilated=True).features
    elif architecture == "lraspp_mobilenet_v3_small":
        backbone = mobilenet_v3_small(weights=None, dilated=True).features
    else:
        raise ValueError(f"unknown architecture {architecture!r}; choose from {', '.join(ARCHITECTURES)}")
    if in_channels != 3:
        # The stem conv takes depth too: a fresh conv of the same shape but for its input channels.
        stem = backbone[0][0]
        backbone[0][0] = nn.Conv2d(
            in_channels, stem.out_channels, stem.kernel_size, stem.stride, stem.padding, bias=stem.bias is not None
        )
    # As torchvision's lraspp_mobilenet_v3_large: C2 (output stride 8) and the last block (16).
    stages = [0] + [i for i, block in enumerate(backbone) if getattr(block, "_is_cn", False)] + [len(backbone) - 1]
    low, high = stages[-4], stages[-1]
    low_channels, high_channels = backbone[low].out_channels, backbone[high].out_channels
    getter = IntermediateLayerGetter(backbone, return_layers={str(low): "low", str(high): "high"})
    return LRASPP(getter, low_channels, high_channels, num_classes)


class SegmentationNet(nn.Module):
    """Per-pixel classes from RGB(-D): normalisation, then LR-ASPP on MobileNetV3."""

    def __init__(
        self,
        class_names: Sequence[str],
        architecture: str = "lraspp_mobilenet_v3_small",
        input_size: int = 128,
        use_depth: bool = False,
        max_depth: float = 5.0,
    ) -> None:
        """``class_names``: the name of each class index; index 0 must be ``"none"``."""
        super().__init__()
        names = [str(n) for n in class_names]
        if not names or names[0] != "none":
            raise ValueError(f"class_names must start with 'none' (class 0), got {names[:3]}")
        if len(set(names)) != len(names):
            raise ValueError("class_names must be unique")
        if input_size < 32 or input_size % 16:
            raise ValueError(f"input_size must be a multiple of 16 and >= 32, got {input_size}")
        if not max_depth > 0:
            raise ValueError(f"max_depth must be positive, got {max_depth}")
        self.class_names = names
        self.architecture = architecture
        self.input_size = int(input_size)
        self.use_depth = bool(use_depth)
        self.max_depth = float(max_depth)
        in_channels = 4 if use_depth else 3
        self.net = _lraspp(architecture, len(names), in_channels)
        for module in self.net.modules():
            if isinstance(module, nn.BatchNorm2d):
                # torchvision's MobileNetV3 uses 0.01, tuned for long ImageNet runs: from scratch in a
                # few hundred steps its running statistics lag so far behind that eval mode predicts
                # one class everywhere (measured: 53% vs 72% pixel accuracy in train mode).
                module.momentum = 0.1
        mean = list(_RGB_MEAN) + ([0.5] if use_depth else [])
        std = list(_RGB_STD) + ([0.3] if use_depth else [])
        self.register_buffer("input_mean", torch.tensor(mean, dtype=torch.float32).view(1, -1, 1, 1))
        self.register_buffer("input_std", torch.tensor(std, dtype=torch.float32).view(1, -1, 1, 1))

    @property
    def num_classes(self) -> int:
        return len(self.class_names)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """``images``: (B, 3 or 4, H, W) float, RGB in [0, 1] (then depth / max_depth); logits (B, C, H, W)."""
        expected = 4 if self.use_depth else 3
        if images.ndim != 4 or images.shape[1] != expected:
            raise ValueError(f"expected (B, {expected}, H, W) input, got {tuple(images.shape)}")
        mean, std = self.get_buffer("input_mean"), self.get_buffer("input_std")
        return self.net((images - mean) / std)["out"]

    def config(self) -> dict[str, Any]:
        """What rebuilds this network (stored beside its weights)."""
        return {
            "architecture": self.architecture,
            "class_names": list(self.class_names),
            "input_size": self.input_size,
            "use_depth": self.use_depth,
            "max_depth": self.max_depth,
        }

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> SegmentationNet:
        return cls(
            class_names=config["class_names"],
            architecture=config["architecture"],
            input_size=int(config["input_size"]),
            use_depth=bool(config.get("use_depth", False)),
            max_depth=float(config.get("max_depth", 5.0)),
        )
