"""Train Where2Imagine on a pairs dataset and export a checkpoint: :class:`Where2ImagineTrainer`.

Usage::

    imaginenav where2imagine train --data-dir data/where2imagine_t11 --out-dir runs/w2i_t11 --epochs 30
    imaginenav where2imagine train --data-dir data/where2imagine_t11 --out-dir runs/w2i_t11 --max-steps 2000 \\
        --backbone mobilenet_v3_small --input-size 96 --batch-size 128 --device cuda

    from imaginenav.training.config import TrainConfig
    from imaginenav.training.trainer import Where2ImagineTrainer
    summary = Where2ImagineTrainer(TrainConfig(data_dir=..., out_dir=...)).run()

What it does: regresses the normalised ``(dx, dy, theta)`` (mean/std of the *training* targets,
stored with the model) with MSE (or smooth L1), AdamW (or Adam) with a warm-up + cosine schedule,
label-preserving augmentations (colour jitter, blur; a horizontal flip only with ``--hflip``, which
negates ``dx`` and ``theta`` with the image), the held-out (val, other houses) loss every
``eval_every`` steps next to the loss of always predicting the training mean (1.0 for MSE when the
val targets look like the training ones), and a checkpoint (weights as safetensors + optimizer,
schedule and RNG state in a torch file) every ``checkpoint_every`` steps. Running the same command
again resumes from the latest checkpoint in ``out_dir`` with the same step, optimizer state and data
order. When the last step is done it exports ``<out_dir>/<export_name>.safetensors`` + ``.json``
(float16 by default) for ``Where2ImagineProposer``: the last step's weights, or with
``--export-weights best`` those of the lowest held-out loss (kept as ``best_val.safetensors`` while
training; the shipped model is made this way, as training on a few dozen houses overfits).
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from imaginenav.core.files import atomic_write_text, file_sha256
from imaginenav.training.config import TrainConfig
from imaginenav.training.dataset import PairsDatasetError, PairShards, epoch_order, read_manifest
from imaginenav.where2imagine.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from imaginenav.where2imagine.model import BACKBONES, Where2ImagineNet

__all__ = [
    "Where2ImagineTrainer",
    "train",
    "evaluate_loss",
    "mean_predictor_loss",
    "augment_batch",
    "hflip_batch",
    "latest_checkpoint",
]

log = logging.getLogger(__name__)

CHECKPOINT_DIR = "checkpoints"
BEST_NAME = "best_val"
"""out_dir/best_val.safetensors (+ .json): the weights of the lowest held-out loss so far."""


# -- losses and evaluation ------------------------------------------------------------------------


def _per_sample_loss(pred: torch.Tensor, target: torch.Tensor, kind: str) -> torch.Tensor:
    if kind == "mse":
        return (pred - target).pow(2).mean(dim=1)
    if kind == "smooth_l1":
        return nn.functional.smooth_l1_loss(pred, target, reduction="none").mean(dim=1)
    raise ValueError(f"loss must be 'mse' or 'smooth_l1', got {kind!r}")


@torch.no_grad()
def evaluate_loss(
    model: Where2ImagineNet,
    data: Any,
    *,
    loss: str = "mse",
    batch_size: int = 256,
    num_workers: int = 0,
    amp: bool = False,
    return_predictions: bool = False,
) -> float | tuple[float, np.ndarray]:
    """Mean per-sample loss on normalised targets over a dataset (or an iterable of batches).

    With ``return_predictions``: ``(loss, predictions)``, the ``(N, 3)`` predicted poses in metres
    and radians from the same pass.
    """
    from torch.utils.data import DataLoader, Dataset

    loader = data
    if isinstance(data, (Dataset, PairShards)):
        loader = DataLoader(data, batch_size=batch_size, shuffle=False, num_workers=num_workers)
    device = model.target_mean.device
    was_training = model.training
    model.eval()
    total, count = 0.0, 0
    predictions: list[np.ndarray] = []
    try:
        for images, targets in loader:
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=amp and device.type == "cuda"):
                out = model(model.prepare_images(images))
            per = _per_sample_loss(out.float(), model.normalize_targets(targets.to(device).float()), loss)
            total += float(per.sum())
            count += int(per.numel())
            if return_predictions:
                predictions.append(model.denormalize_targets(out.float()).cpu().numpy())
    finally:
        model.train(was_training)
    value = total / count if count else float("nan")
    if return_predictions:
        return value, np.concatenate(predictions) if predictions else np.zeros((0, 3), dtype=np.float32)
    return value


def mean_predictor_loss(targets: np.ndarray, mean: np.ndarray, std: np.ndarray, loss: str = "mse") -> float:
    """The loss of always predicting the training mean (0 in normalised units) on ``targets``."""
    if len(targets) == 0:
        return float("nan")
    normalised = torch.from_numpy((np.asarray(targets, np.float32) - mean) / std)
    return float(_per_sample_loss(torch.zeros_like(normalised), normalised, loss).mean())


# -- augmentation ---------------------------------------------------------------------------------


def _gray(x: torch.Tensor) -> torch.Tensor:
    return 0.299 * x[:, 0:1] + 0.587 * x[:, 1:2] + 0.114 * x[:, 2:3]


def _gaussian_blur(x: torch.Tensor, sigma: float) -> torch.Tensor:
    radius = 2
    coords = torch.arange(-radius, radius + 1, dtype=x.dtype, device=x.device)
    kernel = torch.exp(-(coords**2) / (2 * sigma**2))
    kernel = kernel / kernel.sum()
    channels = x.shape[1]
    padded = nn.functional.pad(x, (radius, radius, radius, radius), mode="reflect")
    out = nn.functional.conv2d(padded, kernel.view(1, 1, 1, -1).repeat(channels, 1, 1, 1), groups=channels)
    return nn.functional.conv2d(out, kernel.view(1, 1, -1, 1).repeat(channels, 1, 1, 1), groups=channels)


def hflip_batch(images: torch.Tensor, targets: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mirror the images where ``mask`` is set (last axis = width) and negate their ``dx`` and ``theta``.

    A mirrored view is the mirror world, where the future pose has the same forward distance but the
    opposite lateral offset and turn.
    """
    images = images.clone()
    targets = targets.clone()
    images[mask] = images[mask].flip(-1)
    targets[mask, 0] = -targets[mask, 0]
    targets[mask, 2] = -targets[mask, 2]
    return images, targets


def augment_batch(
    x: torch.Tensor,
    targets: torch.Tensor,
    generator: torch.Generator,
    *,
    color_jitter: float = 0.3,
    blur_prob: float = 0.2,
    hflip: bool = False,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Label-preserving augmentations of float images ``(B, 3, H, W)`` in [0, 1] (and the flip's labels).

    Random numbers come from ``generator`` on the CPU, so a run is reproducible and resumable.
    """
    b = x.shape[0]

    def uniform(lo: float, hi: float, n: int = b) -> torch.Tensor:
        return (lo + (hi - lo) * torch.rand(n, generator=generator)).to(x.device)

    if color_jitter > 0:
        j = float(color_jitter)
        brightness = uniform(1 - j, 1 + j).view(b, 1, 1, 1)
        contrast = uniform(1 - j, 1 + j).view(b, 1, 1, 1)
        saturation = uniform(1 - j, 1 + j).view(b, 1, 1, 1)
        x = (x * brightness).clamp_(0, 1)
        mean = _gray(x).mean(dim=(1, 2, 3), keepdim=True)
        x = ((x - mean) * contrast + mean).clamp_(0, 1)
        gray = _gray(x)
        x = ((x - gray) * saturation + gray).clamp_(0, 1)
    if blur_prob > 0:
        chosen = torch.rand(b, generator=generator) < blur_prob
        sigma = float(0.1 + 1.1 * torch.rand(1, generator=generator))
        if bool(chosen.any()):
            chosen = chosen.to(x.device)
            x = x.clone()
            x[chosen] = _gaussian_blur(x[chosen], sigma)
    if hflip:
        flip = (torch.rand(b, generator=generator) < 0.5).to(x.device)
        x, targets = hflip_batch(x, targets, flip)
    return x, targets


# -- checkpoints ----------------------------------------------------------------------------------


def _step_name(step: int) -> str:
    return f"step_{step:08d}"


def latest_checkpoint(out_dir: str | os.PathLike) -> Path | None:
    """The newest complete training checkpoint (its ``.pt`` path) in ``out_dir/checkpoints``."""
    folder = Path(out_dir) / CHECKPOINT_DIR
    if not folder.is_dir():
        return None
    complete = [p for p in folder.glob("step_*.pt") if p.with_suffix(".safetensors").is_file()]
    return max(complete, key=lambda p: p.name) if complete else None


def _save_training_checkpoint(
    out_dir: Path, model: Where2ImagineNet, state: dict[str, Any], *, T: int, manifest_sha: str, keep: int
) -> Path:
    folder = out_dir / CHECKPOINT_DIR
    name = _step_name(state["step"])
    save_checkpoint(model, folder / name, fp16=False, T=T, dataset_manifest_sha256=manifest_sha, train_steps=state["step"])
    # The .pt is written last and atomically: its presence marks a complete checkpoint. torch.save
    # writes the temporary file itself (the archive's record names come from the file's name).
    pt_path = folder / f"{name}.pt"
    tmp = pt_path.with_name(pt_path.name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, pt_path)
    for old in sorted(folder.glob("step_*.pt"))[: -max(1, keep)]:
        for suffix in (".pt", ".safetensors", ".json"):
            old.with_suffix(suffix).unlink(missing_ok=True)
    return pt_path


def _best_saved_val(out_dir: Path) -> float:
    """The held-out loss of out_dir's best weights (inf when there are none)."""
    path = out_dir / f"{BEST_NAME}.json"
    try:
        return float(json.loads(path.read_text(encoding="utf-8"))["extra"]["val_loss"])
    except (OSError, ValueError, KeyError, TypeError):
        return float("inf")


def _resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    device = torch.device(name)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise RuntimeError(f"device {name!r} asked for, but torch sees no CUDA GPU")
    return device


def _lr_lambda(total_steps: int, warmup_steps: int, schedule: str) -> Callable[[int], float]:
    warmup = min(warmup_steps, max(total_steps // 10, 0))

    def factor(step: int) -> float:
        if warmup > 0 and step < warmup:
            return (step + 1) / warmup
        if schedule == "constant":
            return 1.0
        progress = (step - warmup) / max(1, total_steps - warmup)
        return 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))

    if schedule not in ("cosine", "constant"):
        raise ValueError(f"lr_schedule must be 'cosine' or 'constant', got {schedule!r}")
    return factor


def _append_log(path: Path, record: dict[str, Any]) -> None:
    with open(path, "a", encoding="utf-8") as handle:
        handle.write(json.dumps(record) + "\n")


# -- training -------------------------------------------------------------------------------------


def _validate(config: TrainConfig) -> None:
    if config.backbone not in BACKBONES:
        raise ValueError(f"unknown backbone {config.backbone!r}; choose one of: {', '.join(BACKBONES)}")
    if config.optimizer not in ("adam", "adamw"):
        raise ValueError(f"optimizer must be 'adam' or 'adamw', got {config.optimizer!r}")
    if config.loss not in ("mse", "smooth_l1"):
        raise ValueError(f"loss must be 'mse' or 'smooth_l1', got {config.loss!r}")
    if config.export_weights not in ("last", "best"):
        raise ValueError(f"export_weights must be 'last' or 'best', got {config.export_weights!r}")


class Where2ImagineTrainer:
    """One training run: built from a :class:`TrainConfig` (data, model, optimiser, schedule, and the
    state of an earlier run in ``out_dir`` when it resumes), then :meth:`run`.

    The order in which things are made and random numbers drawn is part of the contract: the same
    config and data give the same weights, whether the run goes through at once or stops and resumes.
    """

    def __init__(self, config: TrainConfig) -> None:
        _validate(config)
        if config.threads:
            torch.set_num_threads(int(config.threads))
        self.config = config
        self._started = time.perf_counter()
        self.device = _resolve_device(config.device)
        self.out_dir = Path(config.out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self._load_data()

        torch.manual_seed(config.seed)
        mean, std = self.train_set.target_stats()
        self.model = Where2ImagineNet(config.backbone, config.input_size, target_mean=mean, target_std=std).to(self.device)
        optim_cls = torch.optim.AdamW if config.optimizer == "adamw" else torch.optim.Adam
        # foreach=True: torch's per-tensor Adam loop is ~25x slower on the CPU (1.4 s vs 0.05 s a step
        # for a ResNet-18 measured here); the multi-tensor path gives the same numbers.
        self.optimizer = optim_cls(self.model.parameters(), lr=config.lr, weight_decay=config.weight_decay, foreach=True)
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(
            self.optimizer, _lr_lambda(self.total_steps, config.warmup_steps, config.lr_schedule)
        )
        self.aug_generator = torch.Generator().manual_seed(config.seed + 1)
        self.step = self.epoch = self.batch_in_epoch = 0
        self.best_val = float("inf")
        self.resumed_from: int | None = None
        self.last_checkpoint: Path | None = latest_checkpoint(self.out_dir) if config.resume else None
        if self.last_checkpoint is not None:
            self._resume(self.last_checkpoint)
        else:
            for suffix in (".safetensors", ".json"):  # a fresh run: best weights of an earlier one are not ours
                (self.out_dir / f"{BEST_NAME}{suffix}").unlink(missing_ok=True)
        self.model.train()
        if self.device.type == "cuda":
            self.model.to(memory_format=torch.channels_last)

        norm_mean, norm_std = self.model.target_mean.cpu().numpy(), self.model.target_std.cpu().numpy()
        self.baseline_val = (
            mean_predictor_loss(self.val_set.targets, norm_mean, norm_std, config.loss)
            if self.val_set is not None
            else float("nan")
        )
        self.baseline_train = mean_predictor_loss(self.train_set.targets, norm_mean, norm_std, config.loss)
        self.log_path = self.out_dir / "train_log.jsonl"
        self.start_step = self.step
        self.last_val = float("nan")
        self.last_train_loss = float("nan")
        self.use_amp = config.amp and self.device.type == "cuda"
        self._running, self._running_count = 0.0, 0
        self._images_seen, self._timed = 0, 0.0
        self._stopped_early = False

    # -- set-up ----------------------------------------------------------------------------------
    def _load_data(self) -> None:
        config = self.config
        self.manifest = read_manifest(config.data_dir)
        self.manifest_sha = file_sha256(Path(config.data_dir) / "manifest.json")
        self.T = int(self.manifest["T"])
        self.train_set = PairShards(config.data_dir, "train")
        self.val_set: PairShards | None = None
        if self.manifest["splits"].get("val", {}).get("count", 0) > 0:
            self.val_set = PairShards(config.data_dir, "val")
        else:
            log.warning("dataset %s has no val split: no held-out loss will be reported", config.data_dir)
        if len(self.train_set) < 2:
            raise PairsDatasetError(f"the training split of {config.data_dir} has {len(self.train_set)} pairs; need at least 2")
        self.batch_size = min(config.batch_size, len(self.train_set))
        self.steps_per_epoch = len(self.train_set) // self.batch_size
        self.total_steps = int(config.max_steps) if config.max_steps is not None else int(config.epochs) * self.steps_per_epoch
        if self.total_steps < 1:
            raise ValueError("the run has no steps: give epochs >= 1 or max_steps >= 1")

    def _resume(self, latest: Path) -> None:
        config, out_dir = self.config, self.out_dir
        saved = torch.load(latest, map_location="cpu", weights_only=True)
        loaded, loaded_config = load_checkpoint(latest.with_suffix(".safetensors"), device=self.device)
        if (loaded_config["backbone"], int(loaded_config["input_size"])) != (config.backbone, config.input_size):
            raise CheckpointError(
                f"{out_dir} holds a {loaded_config['backbone']} run at {loaded_config['input_size']} px; "
                f"use another out_dir for {config.backbone} at {config.input_size} px (or resume=False)"
            )
        if saved.get("dataset_manifest_sha256") != self.manifest_sha:
            log.warning("resuming %s on a dataset whose manifest differs from the one it started on", out_dir)
        self.model.load_state_dict(loaded.state_dict())
        self.optimizer.load_state_dict(saved["optimizer"])
        self.scheduler.load_state_dict(saved["scheduler"])
        self.aug_generator.set_state(saved["aug_rng"])
        torch.set_rng_state(saved["torch_rng"])
        self.step, self.epoch, self.batch_in_epoch = int(saved["step"]), int(saved["epoch"]), int(saved["batch_in_epoch"])
        self.best_val = float(saved.get("best_val", self.best_val))
        # The best weights may have been written after the last checkpoint's state: take their loss.
        self.best_val = min(self.best_val, _best_saved_val(out_dir))
        if int(saved.get("total_steps", self.total_steps)) != self.total_steps:
            log.warning(
                "the run's total steps changed (%s -> %s): the schedule changes with it",
                saved.get("total_steps"),
                self.total_steps,
            )
        self.resumed_from = self.step
        log.info("resumed %s from step %d (epoch %d, batch %d)", out_dir, self.step, self.epoch, self.batch_in_epoch)

    # -- state -----------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """What a resume needs besides the weights: position, optimiser, schedule, RNG states."""
        return {
            "step": self.step,
            "epoch": self.epoch,
            "batch_in_epoch": self.batch_in_epoch,
            "total_steps": self.total_steps,
            "optimizer": self.optimizer.state_dict(),
            "scheduler": self.scheduler.state_dict(),
            "aug_rng": self.aug_generator.get_state(),
            "torch_rng": torch.get_rng_state(),
            "best_val": self.best_val,
            "dataset_manifest_sha256": self.manifest_sha,
            "config": {k: v for k, v in asdict(self.config).items()},
        }

    def save_state(self) -> Path:
        """A training checkpoint of this step in ``out_dir/checkpoints``; returns its ``.pt`` path."""
        return _save_training_checkpoint(
            self.out_dir,
            self.model,
            self.state_dict(),
            T=self.T,
            manifest_sha=self.manifest_sha,
            keep=self.config.keep_checkpoints,
        )

    # -- evaluation ------------------------------------------------------------------------------
    def evaluate(self) -> None:
        """The held-out loss now; the weights go to ``best_val`` when it is the lowest so far."""
        if self.val_set is None:
            return
        config = self.config
        self.last_val = evaluate_loss(
            self.model, self.val_set, loss=config.loss, batch_size=config.eval_batch_size, amp=self.use_amp
        )
        if self.last_val < self.best_val:
            save_checkpoint(
                self.model,
                self.out_dir / BEST_NAME,
                T=self.T,
                dataset_manifest_sha256=self.manifest_sha,
                train_steps=self.step,
                extra={"val_loss": self.last_val},
            )
        self.best_val = min(self.best_val, self.last_val)
        log.info("step %d: val loss %.4f (mean-predictor baseline %.4f)", self.step, self.last_val, self.baseline_val)
        _append_log(self.log_path, {"step": self.step, "val_loss": self.last_val, "baseline_val_loss": self.baseline_val})

    # -- training --------------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        """Train to the last step (or to ``stop_after``), export when finished; returns the summary
        (also written to ``out_dir/summary.json``)."""
        from tqdm.auto import tqdm

        progress = self.config.progress
        with tqdm(
            total=self.total_steps,
            initial=self.step,
            desc="where2imagine train",
            unit="step",
            disable=None if progress is None else not progress,
        ) as bar:
            while self.step < self.total_steps and not self._stopped_early:
                self._run_epoch(bar)
        if self._running_count:
            self.last_train_loss = self._running / self._running_count

        finished = self.step >= self.total_steps
        if finished:
            self.evaluate()
            if self.last_checkpoint is None or self.last_checkpoint.name != f"{_step_name(self.step)}.pt":
                self.last_checkpoint = self.save_state()
        exported, exported_step, exported_val = self.export() if finished else (None, self.step, self.last_val)
        summary = self._summary(finished, exported, exported_step, exported_val)
        atomic_write_text(self.out_dir / "summary.json", json.dumps(summary, indent=2) + "\n")
        if finished:
            log.info(
                "Where2Imagine trained: %d steps, val loss %.4f vs mean-predictor %.4f; model %s",
                self.step,
                self.last_val,
                self.baseline_val,
                exported,
            )
        else:
            log.info("stopped at step %d of %d; run again to resume from %s", self.step, self.total_steps, self.last_checkpoint)
        return summary

    def _epoch_loader(self) -> Any:
        """The rest of this epoch's batches (its seeded order, from ``batch_in_epoch``, up to the last step)."""
        from torch.utils.data import DataLoader

        order = epoch_order(self.train_set, self.epoch, self.config.seed)
        batches = order[: self.steps_per_epoch * self.batch_size].reshape(self.steps_per_epoch, self.batch_size)[
            self.batch_in_epoch :
        ]
        batches = batches[: self.total_steps - self.step]
        return DataLoader(
            self.train_set,
            batch_sampler=batches.tolist(),
            num_workers=self.config.num_workers,
            pin_memory=self.device.type == "cuda",
        )

    def _run_epoch(self, bar: Any) -> None:
        loader = self._epoch_loader()
        tick = time.perf_counter()
        for images, targets in loader:
            value = self.train_step(images, targets)
            self.step += 1
            self.batch_in_epoch += 1
            self._running += value
            self._running_count += 1
            now = time.perf_counter()
            self._images_seen += len(images)
            self._timed += now - tick
            tick = now
            bar.update(1)
            if self._after_step(bar):
                break
            tick = time.perf_counter()  # images/s counts loading and training, not evaluation or checkpoints
        self._next_epoch_if_done()

    def train_step(self, images: torch.Tensor, targets: torch.Tensor) -> float:
        """One optimisation step on a batch (uint8 images, poses in metres and radians); its loss."""
        config, device, model = self.config, self.device, self.model
        x = model.to_float_images(images)
        y = targets.to(device).float()
        if config.augment or config.hflip:
            x, y = augment_batch(
                x,
                y,
                self.aug_generator,
                color_jitter=config.color_jitter if config.augment else 0.0,
                blur_prob=config.blur_prob if config.augment else 0.0,
                hflip=config.hflip,
            )
        x = model.normalize_images(x)
        if device.type == "cuda":
            x = x.contiguous(memory_format=torch.channels_last)
        with torch.autocast(device.type, dtype=torch.bfloat16, enabled=self.use_amp):
            out = model(x)
        loss = _per_sample_loss(out.float(), model.normalize_targets(y), config.loss).mean()
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        self.scheduler.step()
        return float(loss.detach())

    def _after_step(self, bar: Any) -> bool:
        """Log, evaluate and checkpoint as the config says after a step; True when the run stops here."""
        config, step = self.config, self.step
        if step % max(1, config.log_every) == 0 or step == self.total_steps:
            self.last_train_loss = self._running / max(1, self._running_count)
            bar.set_postfix(loss=f"{self.last_train_loss:.4f}")
            _append_log(
                self.log_path,
                {
                    "step": step,
                    "loss": self.last_train_loss,
                    "lr": self.scheduler.get_last_lr()[0],
                    "images_per_s": self._images_seen / max(self._timed, 1e-9),
                },
            )
            self._running, self._running_count = 0.0, 0
        if step % max(1, config.eval_every) == 0 and step != self.total_steps:
            self.evaluate()
        done = step >= self.total_steps
        self._stopped_early = config.stop_after is not None and step - self.start_step >= config.stop_after and not done
        if step % max(1, config.checkpoint_every) == 0 or done or self._stopped_early:
            # A checkpoint at an epoch's end resumes at the next epoch's start.
            self._next_epoch_if_done()
            self.last_checkpoint = self.save_state()
        return done or self._stopped_early

    def _next_epoch_if_done(self) -> None:
        if self.batch_in_epoch >= self.steps_per_epoch:
            self.epoch, self.batch_in_epoch = self.epoch + 1, 0

    # -- export ----------------------------------------------------------------------------------
    def export(self) -> tuple[Path, int, float]:
        """Write ``out_dir/<export_name>`` for the proposer; returns its path, step and held-out loss."""
        config = self.config
        export_name = config.export_name or f"where2imagine_t{self.T}"
        export_model = self.model
        exported_step, exported_val = self.step, self.last_val
        best_path = self.out_dir / f"{BEST_NAME}.safetensors"
        if config.export_weights == "best" and best_path.is_file() and _best_saved_val(self.out_dir) < self.last_val:
            export_model, best_config = load_checkpoint(best_path, device=self.device)
            exported_step, exported_val = int(best_config["train_steps"]), float(best_config["extra"]["val_loss"])
            log.info(
                "exporting the best held-out weights (step %d, val loss %.4f; last %.4f)",
                exported_step,
                exported_val,
                self.last_val,
            )
        exported = save_checkpoint(
            export_model,
            self.out_dir / export_name,
            fp16=config.export_fp16,
            T=self.T,
            dataset_manifest_sha256=self.manifest_sha,
            train_steps=exported_step,
            extra={
                "dataset_image_size": int(self.manifest["image_size"]),
                "val_loss": exported_val,
                "last_val_loss": self.last_val,
                "total_train_steps": self.step,
                "baseline_val_loss": self.baseline_val,
                "loss": config.loss,
                "train_config": asdict(config),
            },
        )
        return exported, exported_step, exported_val

    def _summary(self, finished: bool, exported: Path | None, exported_step: int, exported_val: float) -> dict[str, Any]:
        config = self.config
        return {
            "finished": finished,
            "steps": self.step,
            "total_steps": self.total_steps,
            "resumed_from_step": self.resumed_from,
            "steps_this_run": self.step - self.start_step,
            "train_pairs": len(self.train_set),
            "val_pairs": len(self.val_set) if self.val_set is not None else 0,
            "T": self.T,
            "backbone": config.backbone,
            "input_size": config.input_size,
            "loss": config.loss,
            "train_loss": self.last_train_loss,
            "baseline_train_loss": self.baseline_train,
            "val_loss": self.last_val,
            "baseline_val_loss": self.baseline_val,
            "best_val_loss": self.best_val if math.isfinite(self.best_val) else float("nan"),
            "exported_weights": config.export_weights if exported else None,
            "exported_step": exported_step if exported else None,
            "exported_val_loss": exported_val if exported else None,
            "checkpoint": str(self.last_checkpoint) if self.last_checkpoint else None,
            "model": str(exported) if exported else None,
            "model_sha256": file_sha256(exported) if exported else None,
            "dataset_manifest_sha256": self.manifest_sha,
            "device": str(self.device),
            "images_per_s": self._images_seen / self._timed if self._timed > 0 else float("nan"),
            "elapsed_s": time.perf_counter() - self._started,
        }


def train(config: TrainConfig) -> dict[str, Any]:
    """Train (or resume) one run; returns a summary dict (also written to ``out_dir/summary.json``)."""
    return Where2ImagineTrainer(config).run()
