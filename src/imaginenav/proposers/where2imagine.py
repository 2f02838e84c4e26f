"""The Where2Imagine proposer (paper section 3.2): a learned waypoint for each view.

Each view's RGB is resized as the training shards were (PIL to the dataset's image size, then
the model's own resize to its input size), the six views go through the network in one batch, the predicted
``(dx, dy, theta)`` (in that view's camera frame) is pulled back to the free space the view's depth
shows, and one ``Proposal`` per view comes back.

Train a checkpoint with ``imaginenav where2imagine train`` (see ``imaginenav.training``);
the package looks for a shipped one at ``imaginenav/checkpoints/where2imagine_t11.safetensors``.
"""

from __future__ import annotations

import functools
import logging
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from imaginenav.core.build import BuildContext, keyword_options
from imaginenav.core.geometry import RelativePose
from imaginenav.core.protocols import Proposal
from imaginenav.core.types import View
from imaginenav.proposers.common import PullBackProposer
from imaginenav.where2imagine.checkpoint import MissingCheckpointError

if TYPE_CHECKING:
    import torch

__all__ = [
    "Where2ImagineProposer",
    "MissingCheckpointError",
    "default_checkpoint_path",
    "check_proposer_checkpoint",
    "DEFAULT_CHECKPOINT_NAME",
]

log = logging.getLogger(__name__)

DEFAULT_CHECKPOINT_NAME = "where2imagine_t11.safetensors"


def default_checkpoint_path() -> Path:
    """Where the package-shipped checkpoint lives (it may not exist)."""
    from importlib.resources import files

    return Path(str(files("imaginenav"))) / "checkpoints" / DEFAULT_CHECKPOINT_NAME


def _weights_path(checkpoint: str | os.PathLike | None) -> Path:
    """The weights file of ``checkpoint`` (None: the shipped one); refused, saying how to make one, when missing."""
    from imaginenav.where2imagine.checkpoint import checkpoint_paths

    path = Path(checkpoint) if checkpoint is not None else default_checkpoint_path()
    weights, _ = checkpoint_paths(path)
    if not weights.is_file():
        raise MissingCheckpointError(
            f"Where2Imagine checkpoint not found at {weights}; train one with "
            f"`imaginenav where2imagine train --data-dir DATASET --out-dir OUT` and pass "
            f"checkpoint=OUT/where2imagine_t11.safetensors (or choose the 'uniform' proposer)"
        )
    return weights


def check_proposer_checkpoint(checkpoint: str | os.PathLike | None = None) -> Path:
    """The weights file the proposer would load for ``checkpoint`` (its option; None: the shipped
    one), checked without loading it: the error the proposer would raise, before a long run starts."""
    from imaginenav.where2imagine.checkpoint import check_checkpoint

    return check_checkpoint(_weights_path(checkpoint))


@functools.lru_cache(maxsize=4)
def _loaded_network(path: str, stamp: tuple[int, int], device: str) -> tuple[Any, dict[str, Any], Any]:
    """``(model, config, inference network)`` of a weights file, loaded once per process, file
    version (``stamp``: mtime and size, so a rewritten checkpoint is read again) and device. An eval
    worker builds a proposer for every episode, and reading, building and folding the network took
    about 0.8 s per episode under cProfile. The objects are shared by the proposers built from them, which
    only run them (inference mode, no training)."""
    import torch

    from imaginenav.where2imagine.checkpoint import load_checkpoint
    from imaginenav.where2imagine.model import inference_network

    model, config = load_checkpoint(Path(path), device=torch.device(device))
    # The network as it runs here: batch norms folded, channels-last (``model`` stays as loaded).
    return model, config, inference_network(model)


class Where2ImagineProposer(PullBackProposer):
    """Learned waypoints: one network forward over all views, then the depth pull-back."""

    uses_imagination: bool = True

    def __init__(
        self,
        checkpoint: str | os.PathLike | None = None,
        device: str = "cpu",
        threads: int | None = None,
        *,
        pull_back: bool = True,
        margin: float = 0.3,
        agent_radius: float = 0.18,
        camera_height: float | None = None,
    ) -> None:
        import torch

        weights = _weights_path(checkpoint)
        if threads:
            torch.set_num_threads(int(threads))
        self.device = torch.device(device)
        stat = weights.stat()
        self.model, self.config, self.inference_net = _loaded_network(
            str(weights.resolve()), (stat.st_mtime_ns, stat.st_size), str(self.device)
        )
        model_config = self.model.config()
        self._image_mean = np.asarray(model_config["image_mean"], dtype=np.float32)
        self._image_std = np.asarray(model_config["image_std"], dtype=np.float32)
        self.checkpoint_path = weights
        self.input_size = int(self.config["input_size"])
        # Resize as the training shards were made (PIL to the dataset's size); the model resizes on.
        self.image_size = int((self.config.get("extra") or {}).get("dataset_image_size") or self.input_size)
        super().__init__(pull_back=pull_back, margin=margin, agent_radius=agent_radius, camera_height=camera_height)
        self.last_raw: list[RelativePose] = []
        log.info(
            "Where2Imagine proposer: %s (%s, %d px, T=%s) on %s",
            weights.name,
            self.config.get("backbone"),
            self.input_size,
            self.config.get("T"),
            self.device,
        )

    def describe(self) -> dict[str, Any]:
        """Provenance for run records."""
        from imaginenav.core.files import file_sha256

        return {
            "checkpoint": str(self.checkpoint_path),
            "sha256": file_sha256(self.checkpoint_path),
            "backbone": self.config.get("backbone"),
            "input_size": self.input_size,
            "T": self.config.get("T"),
        }

    def predict(self, views: Sequence[View]) -> list[RelativePose]:
        """The network's poses for the views, before any pull-back: one forward over all the views."""
        import torch

        from imaginenav.where2imagine.model import resize_rgb

        if not views:
            return []
        # PIL per view: the resize the training shards were made with (a batched resize would differ).
        batch = np.stack([resize_rgb(v.rgb, self.image_size) for v in views])
        with torch.inference_mode():
            poses = self.model.denormalize_targets(self.inference_net(self._network_input(batch)).float())
        return [RelativePose(float(dx), float(dy), float(theta)) for dx, dy, theta in poses.cpu().numpy().astype(float)]

    def _network_input(self, batch: np.ndarray) -> torch.Tensor:
        """uint8 ``(B, H, W, 3)`` to the normalised channels-last input. At the model's input size the
        normalisation runs in numpy (the same float32 operations as ``prepare_images``), as a few small
        torch ops each cost a parallel region, where a descheduled thread stalls the other."""
        import torch

        if batch.shape[1] != self.input_size or batch.shape[2] != self.input_size:
            images = self.model.prepare_images(torch.from_numpy(batch))
            return images.contiguous(memory_format=torch.channels_last)
        x = batch.astype(np.float32)
        x /= np.float32(255.0)
        x -= self._image_mean
        x /= self._image_std
        # (B, H, W, 3) memory seen as (B, 3, H, W): channels-last strides, no copy.
        return torch.from_numpy(x).permute(0, 3, 1, 2).to(self.device)

    def propose(self, views: Sequence[View]) -> list[Proposal]:
        raw = self.predict(views)
        proposals = self._pull_back_all(views, raw)
        self.last_raw = raw
        return proposals


# -- building from options (compose registry entry) --
def build_where2imagine_proposer(options: Mapping[str, Any], ctx: BuildContext) -> Where2ImagineProposer:
    """The ``where2imagine`` proposer: ``options`` are its keyword arguments; the camera height is the env's."""
    return Where2ImagineProposer(
        camera_height=ctx.camera_spec.camera_height,
        **keyword_options(Where2ImagineProposer, options, given=("camera_height",)),
    )
