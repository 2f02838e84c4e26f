"""The Where2Imagine network: one RGB view in, one relative waypoint pose ``(dx, dy, theta)`` out.

Paper (section 3.2, table 4): a ResNet-18 trained from scratch, its last layer replaced by a
regression head, predicting the pose of the human demonstrator ``T`` frames later relative to the
current frame: ``dx`` lateral (metres, right positive), ``dy`` forward (metres), ``theta`` the change
of heading (radians, counter-clockwise positive), the frames of ``imaginenav.core.geometry``.

The model regresses *normalised* targets (``(t - mean) / std`` with the training targets' mean and
std, stored in the model's buffers and its checkpoint); :meth:`Where2ImagineNet.predict` undoes it.

Images go in as uint8 RGB. :func:`resize_rgb` (PIL, bilinear, a square squash of the whole field of
view) is the one resize used both to build the training shards and at inference, so train and test
pictures are made the same way.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from imaginenav.core.errors import InputError

__all__ = [
    "BACKBONES",
    "DEFAULT_INPUT_SIZE",
    "IMAGE_MEAN",
    "IMAGE_STD",
    "Where2ImagineNet",
    "build_backbone",
    "inference_network",
    "resize_rgb",
    "parameter_count",
]

BACKBONES = ("resnet18", "resnet34", "mobilenet_v3_small")
"""Backbones this project trains, all from scratch (``weights=None``). Not the paper's table 4: its
rows are ResNet-18 and ViT each trained from scratch (TFS) and fine-tuned from pretrained weights
(FT), and DINOv2 and MAE frozen under a five-layer MLP; ResNet-18 from scratch is its best row (and
ours). The FT, DINOv2 and MAE rows need pretrained weights this project cannot fetch, and a ViT is
not offered. ResNet-34 and MobileNet-v3-small are our own from-scratch alternatives (a size and a
speed comparison), not rows of that table."""

DEFAULT_INPUT_SIZE = 128
"""Square input side in pixels. The shipped checkpoint uses 128 (or less) to stay fast on a CPU."""

IMAGE_MEAN = (0.485, 0.456, 0.406)
IMAGE_STD = (0.229, 0.224, 0.225)

POSE_DIM = 3


class UnknownBackboneError(InputError, ValueError):
    """A backbone name that is not one of :data:`BACKBONES`."""


def build_backbone(name: str, out_features: int = POSE_DIM) -> nn.Module:
    """A torchvision classifier with random weights and its last layer replaced by ``out_features`` outputs."""
    import torchvision.models as tvm  # lazy: torchvision import is slow

    if name == "resnet18":
        net = tvm.resnet18(weights=None)
        net.fc = nn.Linear(net.fc.in_features, out_features)
        head = net.fc
    elif name == "resnet34":
        net = tvm.resnet34(weights=None)
        net.fc = nn.Linear(net.fc.in_features, out_features)
        head = net.fc
    elif name == "mobilenet_v3_small":
        net = tvm.mobilenet_v3_small(weights=None)
        last = net.classifier[-1]
        net.classifier[-1] = nn.Linear(last.in_features, out_features)
        head = net.classifier[-1]
    else:
        raise UnknownBackboneError(f"unknown Where2Imagine backbone {name!r}; choose one of: {', '.join(BACKBONES)}")
    # A small head makes the first predictions sit near the training mean (0 in normalised units),
    # so the loss starts at about the mean-predictor baseline instead of far above it.
    nn.init.normal_(head.weight, std=0.01)
    nn.init.zeros_(head.bias)
    return net


def _as_vector(values: Sequence[float] | None, default: float) -> torch.Tensor:
    if values is None:
        return torch.full((POSE_DIM,), float(default))
    tensor = torch.as_tensor(values, dtype=torch.float32).reshape(-1)
    if tensor.numel() != POSE_DIM:
        raise ValueError(f"expected {POSE_DIM} values (dx, dy, theta), got {tensor.numel()}")
    return tensor.clone()


class Where2ImagineNet(nn.Module):
    """Backbone + 3-value regression head, with the target normalisation kept in buffers."""

    def __init__(
        self,
        backbone: str = "resnet18",
        input_size: int = DEFAULT_INPUT_SIZE,
        target_mean: Sequence[float] | None = None,
        target_std: Sequence[float] | None = None,
        image_mean: Sequence[float] = IMAGE_MEAN,
        image_std: Sequence[float] = IMAGE_STD,
    ) -> None:
        super().__init__()
        if not 16 <= int(input_size) <= 512:
            raise ValueError(f"input_size must be between 16 and 512 pixels, got {input_size}")
        self.backbone_name = backbone
        self.input_size = int(input_size)
        self.net = build_backbone(backbone)
        std = _as_vector(target_std, 1.0)
        if torch.any(std <= 0):
            raise ValueError(f"target_std must be positive, got {std.tolist()}")
        self.register_buffer("target_mean", _as_vector(target_mean, 0.0))
        self.register_buffer("target_std", std)
        self.register_buffer("image_mean", torch.as_tensor(image_mean, dtype=torch.float32).reshape(1, 3, 1, 1))
        self.register_buffer("image_std", torch.as_tensor(image_std, dtype=torch.float32).reshape(1, 3, 1, 1))

    # -- targets -----------------------------------------------------------------------------
    def normalize_targets(self, targets: torch.Tensor) -> torch.Tensor:
        return (targets - self.target_mean) / self.target_std

    def denormalize_targets(self, outputs: torch.Tensor) -> torch.Tensor:
        return outputs * self.target_std + self.target_mean

    # -- images ------------------------------------------------------------------------------
    def to_float_images(self, images: torch.Tensor) -> torch.Tensor:
        """uint8 ``(B, H, W, 3)`` (or float ``(B, 3, H, W)`` in [0, 1]) to float ``(B, 3, S, S)`` in [0, 1].

        Resized (bilinear, antialiased) to the input size when the images are another size; moved
        to the model's device.
        """
        images = images.to(self.image_mean.device)
        if images.dtype == torch.uint8:
            x = images.permute(0, 3, 1, 2).float().div_(255.0)
        else:
            x = images.float()
        if x.shape[-1] != self.input_size or x.shape[-2] != self.input_size:
            x = nn.functional.interpolate(
                x, size=(self.input_size, self.input_size), mode="bilinear", align_corners=False, antialias=True
            )
        return x

    def normalize_images(self, x: torch.Tensor) -> torch.Tensor:
        """Float images in [0, 1] to the network's input (per-channel mean/std)."""
        return (x - self.image_mean) / self.image_std

    def prepare_images(self, images: torch.Tensor) -> torch.Tensor:
        """uint8 ``(B, H, W, 3)`` images to the network's normalised input ``(B, 3, S, S)``."""
        return self.normalize_images(self.to_float_images(images))

    # -- inference ---------------------------------------------------------------------------
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised input ``(B, 3, S, S)`` to normalised targets ``(B, 3)``."""
        return self.net(x)

    @torch.inference_mode()
    def predict(self, images: torch.Tensor | np.ndarray) -> torch.Tensor:
        """uint8 images ``(B, H, W, 3)`` to poses ``(B, 3)`` = ``(dx, dy, theta)`` in metres and radians."""
        if isinstance(images, np.ndarray):
            images = torch.from_numpy(np.ascontiguousarray(images))
        was_training = self.training
        self.eval()
        try:
            out = self.forward(self.prepare_images(images))
        finally:
            self.train(was_training)
        return self.denormalize_targets(out.float())

    def config(self) -> dict:
        """What a checkpoint needs to rebuild this model (besides the weights)."""
        return {
            "backbone": self.backbone_name,
            "input_size": self.input_size,
            "target_mean": [float(v) for v in self.target_mean.tolist()],
            "target_std": [float(v) for v in self.target_std.tolist()],
            "image_mean": [float(v) for v in self.image_mean.reshape(-1).tolist()],
            "image_std": [float(v) for v in self.image_std.reshape(-1).tolist()],
        }


def inference_network(model: Where2ImagineNet) -> nn.Module:
    """A copy of ``model.net`` made for CPU inference: each batch norm folded into its convolution
    (``torch.fx``), the weights in channels-last order, eval mode. The same function as ``model.net``
    in eval mode (to float rounding), with fewer passes over the activations; the model is untouched.

    Feed it :meth:`Where2ImagineNet.prepare_images` output (or any NCHW batch); channels-last input
    saves a layout conversion. A backbone ``torch.fx`` cannot trace is only copied and reordered.
    """
    import copy
    import logging

    from torch.fx.experimental import optimization

    net = copy.deepcopy(model.net).eval()
    try:
        net = optimization.fuse(net)
    except Exception as exc:  # a traced-graph failure: the unfused copy is still correct
        logging.getLogger(__name__).debug("batch norms not folded for %s: %s", model.backbone_name, exc)
    return net.to(memory_format=torch.channels_last).eval()


def resize_rgb(rgb: np.ndarray, size: int) -> np.ndarray:
    """An RGB(A) image ``(H, W, 3|4)`` resized to ``(size, size, 3)`` uint8 (PIL bilinear, whole view)."""
    from PIL import Image

    array = np.asarray(rgb)
    if array.ndim != 3 or array.shape[2] not in (3, 4):
        raise ValueError(f"expected an (H, W, 3) RGB image, got shape {array.shape}")
    array = array[:, :, :3]
    if array.dtype != np.uint8:
        array = np.clip(array, 0, 255).astype(np.uint8)
    if array.shape[0] == size and array.shape[1] == size:
        return np.ascontiguousarray(array)
    image = Image.fromarray(np.ascontiguousarray(array))
    return np.asarray(image.resize((size, size), Image.BILINEAR), dtype=np.uint8)


def parameter_count(model: nn.Module) -> int:
    return int(sum(p.numel() for p in model.parameters()))
