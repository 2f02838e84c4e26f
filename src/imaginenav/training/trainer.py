"""Train Where2Imagine on a pairs dataset (``dataset.build_dataset``) and export a checkpoint.

Usage::

    imaginenav train where2imagine --data-dir data/where2imagine_t11 --out-dir runs/w2i_t11 --epochs 30
    imaginenav train where2imagine --data-dir data/where2imagine_t11 --out-dir runs/w2i_t11 --max-steps 2000 \\
        --backbone mobilenet_v3_small --input-size 96 --batch-size 128 --device cuda
    python -m imaginenav.training.trainer --help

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

import argparse
import ast
import dataclasses
import inspect
import json
import logging
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch
from torch import nn

from imaginenav.where2imagine.checkpoint import CheckpointError, load_checkpoint, save_checkpoint, sha256_of
from imaginenav.training.dataset import DatasetError, PairShards, epoch_order, read_manifest
from imaginenav.where2imagine.model import BACKBONES, DEFAULT_INPUT_SIZE, Where2ImagineNet

__all__ = [
    "TrainConfig",
    "train",
    "evaluate_loss",
    "mean_predictor_loss",
    "augment_batch",
    "hflip_batch",
    "latest_checkpoint",
    "main",
]

log = logging.getLogger(__name__)

CHECKPOINT_DIR = "checkpoints"
BEST_NAME = "best_val"
"""out_dir/best_val.safetensors (+ .json): the weights of the lowest held-out loss so far."""


@dataclass
class TrainConfig:
    """Settings of one Where2Imagine training run."""

    data_dir: str = "data/where2imagine_t11"
    """A pairs dataset folder (``manifest.json`` + shards) made by ``dataset.build_dataset``."""
    out_dir: str = "runs/where2imagine"
    """Where checkpoints, the log and the exported model go; rerunning resumes from it."""
    backbone: str = "resnet18"
    """resnet18 (the paper's), resnet34 or mobilenet_v3_small; always from scratch."""
    input_size: int = DEFAULT_INPUT_SIZE
    """Square network input, pixels (images are resized to it); the shipped model uses <= 128."""
    batch_size: int = 64
    """Samples per step."""
    lr: float = 1e-3
    """Peak learning rate."""
    weight_decay: float = 1e-4
    """Weight decay (decoupled for AdamW)."""
    optimizer: str = "adamw"
    """adamw or adam."""
    epochs: int = 30
    """Passes over the training split, when max_steps is not given."""
    max_steps: int | None = None
    """Total optimisation steps; overrides epochs."""
    warmup_steps: int = 200
    """Linear warm-up steps (capped at a tenth of the run)."""
    lr_schedule: str = "cosine"
    """cosine (to zero after warm-up) or constant."""
    loss: str = "mse"
    """mse or smooth_l1, on the normalised targets."""
    seed: int = 0
    """Seeds the weights, the data order and the augmentations."""
    num_workers: int = 2
    """DataLoader worker processes (0: load in the main process)."""
    device: str = "auto"
    """auto (cuda when there is one), cpu, cuda, cuda:1, ..."""
    amp: bool = True
    """bfloat16 autocast on a GPU (ignored on the CPU)."""
    threads: int | None = None
    """torch CPU threads (None: torch's default)."""
    eval_every: int = 500
    """Steps between held-out evaluations (and at the end)."""
    checkpoint_every: int = 500
    """Steps between training checkpoints (and at the end)."""
    keep_checkpoints: int = 3
    """Training checkpoints kept in out_dir/checkpoints (the latest ones)."""
    log_every: int = 50
    """Steps between logged training losses."""
    augment: bool = True
    """Colour jitter and blur (labels unchanged)."""
    color_jitter: float = 0.3
    """Brightness, contrast and saturation factors drawn from [1 - j, 1 + j]."""
    blur_prob: float = 0.2
    """Share of images blurred (Gaussian, sigma 0.1-1.2 px)."""
    hflip: bool = False
    """Mirror half the images left-right, negating dx and theta with them."""
    eval_batch_size: int = 256
    """Batch size for the held-out evaluation."""
    resume: bool = True
    """Resume from the latest checkpoint in out_dir when there is one."""
    stop_after: int | None = None
    """Stop (after a checkpoint) once this run has done this many steps; rerun to go on."""
    export_name: str | None = None
    """Name of the exported model in out_dir (default where2imagine_t{T})."""
    export_fp16: bool = True
    """Export the final weights as float16 (about 22 MB for a ResNet-18)."""
    export_weights: str = "last"
    """Which weights the export holds: last (the final step's) or best (the lowest held-out loss of
    the evaluations, kept in out_dir/best_val.safetensors as training goes; early stopping without
    stopping, for runs that overfit a small dataset)."""
    progress: bool | None = None
    """tqdm progress bar (None: only on a terminal)."""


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
    return (0.299 * x[:, 0:1] + 0.587 * x[:, 1:2] + 0.114 * x[:, 2:3])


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
    # The .pt is written last and atomically: its presence marks a complete checkpoint.
    pt_path = folder / f"{name}.pt"
    tmp = pt_path.with_name(pt_path.name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, pt_path)
    for old in sorted(folder.glob("step_*.pt"))[:-max(1, keep)]:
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


def _lr_lambda(total_steps: int, warmup_steps: int, schedule: str):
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


def train(config: TrainConfig) -> dict[str, Any]:
    """Train (or resume) one run; returns a summary dict (also written to ``out_dir/summary.json``)."""
    from torch.utils.data import DataLoader
    from tqdm.auto import tqdm

    if config.backbone not in BACKBONES:
        raise ValueError(f"unknown backbone {config.backbone!r}; choose one of: {', '.join(BACKBONES)}")
    if config.optimizer not in ("adam", "adamw"):
        raise ValueError(f"optimizer must be 'adam' or 'adamw', got {config.optimizer!r}")
    if config.loss not in ("mse", "smooth_l1"):
        raise ValueError(f"loss must be 'mse' or 'smooth_l1', got {config.loss!r}")
    if config.export_weights not in ("last", "best"):
        raise ValueError(f"export_weights must be 'last' or 'best', got {config.export_weights!r}")
    if config.threads:
        torch.set_num_threads(int(config.threads))
    started = time.perf_counter()
    device = _resolve_device(config.device)
    out_dir = Path(config.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest = read_manifest(config.data_dir)
    manifest_sha = sha256_of(Path(config.data_dir) / "manifest.json")
    T = int(manifest["T"])
    train_set = PairShards(config.data_dir, "train")
    val_set = None
    if manifest["splits"].get("val", {}).get("count", 0) > 0:
        val_set = PairShards(config.data_dir, "val")
    else:
        log.warning("dataset %s has no val split: no held-out loss will be reported", config.data_dir)
    if len(train_set) < 2:
        raise DatasetError(f"the training split of {config.data_dir} has {len(train_set)} pairs; need at least 2")
    batch_size = min(config.batch_size, len(train_set))
    steps_per_epoch = len(train_set) // batch_size
    total_steps = int(config.max_steps) if config.max_steps is not None else int(config.epochs) * steps_per_epoch
    if total_steps < 1:
        raise ValueError("the run has no steps: give epochs >= 1 or max_steps >= 1")

    torch.manual_seed(config.seed)
    mean, std = train_set.target_stats()
    model = Where2ImagineNet(config.backbone, config.input_size, target_mean=mean, target_std=std).to(device)
    optim_cls = torch.optim.AdamW if config.optimizer == "adamw" else torch.optim.Adam
    # foreach=True: torch's per-tensor Adam loop is ~25x slower on the CPU (1.4 s vs 0.05 s a step
    # for a ResNet-18 measured here); the multi-tensor path gives the same numbers.
    optimizer = optim_cls(model.parameters(), lr=config.lr, weight_decay=config.weight_decay, foreach=True)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, _lr_lambda(total_steps, config.warmup_steps, config.lr_schedule))
    aug_generator = torch.Generator().manual_seed(config.seed + 1)
    step = epoch = batch_in_epoch = 0
    best_val = float("inf")
    resumed_from = None

    latest = latest_checkpoint(out_dir) if config.resume else None
    if latest is not None:
        saved = torch.load(latest, map_location="cpu", weights_only=True)
        loaded, loaded_config = load_checkpoint(latest.with_suffix(".safetensors"), device=device)
        if (loaded_config["backbone"], int(loaded_config["input_size"])) != (config.backbone, config.input_size):
            raise CheckpointError(
                f"{out_dir} holds a {loaded_config['backbone']} run at {loaded_config['input_size']} px; "
                f"use another out_dir for {config.backbone} at {config.input_size} px (or resume=False)"
            )
        if saved.get("dataset_manifest_sha256") != manifest_sha:
            log.warning("resuming %s on a dataset whose manifest differs from the one it started on", out_dir)
        model.load_state_dict(loaded.state_dict())
        optimizer.load_state_dict(saved["optimizer"])
        scheduler.load_state_dict(saved["scheduler"])
        aug_generator.set_state(saved["aug_rng"])
        torch.set_rng_state(saved["torch_rng"])
        step, epoch, batch_in_epoch = int(saved["step"]), int(saved["epoch"]), int(saved["batch_in_epoch"])
        best_val = float(saved.get("best_val", best_val))
        # The best weights may have been written after the last checkpoint's state: take their loss.
        best_val = min(best_val, _best_saved_val(out_dir))
        if int(saved.get("total_steps", total_steps)) != total_steps:
            log.warning(
                "the run's total steps changed (%s -> %s): the schedule changes with it", saved.get("total_steps"), total_steps
            )
        resumed_from = step
        log.info("resumed %s from step %d (epoch %d, batch %d)", out_dir, step, epoch, batch_in_epoch)
    else:
        for suffix in (".safetensors", ".json"):  # a fresh run: best weights of an earlier one are not ours
            (out_dir / f"{BEST_NAME}{suffix}").unlink(missing_ok=True)
    model.train()
    if device.type == "cuda":
        model.to(memory_format=torch.channels_last)

    norm_mean, norm_std = model.target_mean.cpu().numpy(), model.target_std.cpu().numpy()
    baseline_val = mean_predictor_loss(val_set.targets, norm_mean, norm_std, config.loss) if val_set is not None else float("nan")
    baseline_train = mean_predictor_loss(train_set.targets, norm_mean, norm_std, config.loss)
    log_path = out_dir / "train_log.jsonl"
    start_step = step
    last_val = float("nan")
    last_checkpoint: Path | None = latest
    running, running_count = 0.0, 0
    last_train_loss = float("nan")
    images_seen, timed = 0, 0.0
    use_amp = config.amp and device.type == "cuda"

    def state_dict() -> dict[str, Any]:
        return {
            "step": step,
            "epoch": epoch,
            "batch_in_epoch": batch_in_epoch,
            "total_steps": total_steps,
            "optimizer": optimizer.state_dict(),
            "scheduler": scheduler.state_dict(),
            "aug_rng": aug_generator.get_state(),
            "torch_rng": torch.get_rng_state(),
            "best_val": best_val,
            "dataset_manifest_sha256": manifest_sha,
            "config": {k: v for k, v in asdict(config).items()},
        }

    def save_state() -> Path:
        return _save_training_checkpoint(
            out_dir, model, state_dict(), T=T, manifest_sha=manifest_sha, keep=config.keep_checkpoints
        )

    def evaluate() -> None:
        nonlocal last_val, best_val
        if val_set is None:
            return
        last_val = evaluate_loss(model, val_set, loss=config.loss, batch_size=config.eval_batch_size, amp=use_amp)
        if last_val < best_val:
            save_checkpoint(
                model, out_dir / BEST_NAME, T=T, dataset_manifest_sha256=manifest_sha, train_steps=step, extra={"val_loss": last_val}
            )
        best_val = min(best_val, last_val)
        log.info("step %d: val loss %.4f (mean-predictor baseline %.4f)", step, last_val, baseline_val)
        _append_log(log_path, {"step": step, "val_loss": last_val, "baseline_val_loss": baseline_val})

    bar = tqdm(
        total=total_steps,
        initial=step,
        desc="where2imagine train",
        unit="step",
        disable=None if config.progress is None else not config.progress,
    )
    stopped_early = False
    while step < total_steps and not stopped_early:
        order = epoch_order(train_set, epoch, config.seed)
        batches = order[: steps_per_epoch * batch_size].reshape(steps_per_epoch, batch_size)[batch_in_epoch:]
        batches = batches[: total_steps - step]
        loader = DataLoader(
            train_set,
            batch_sampler=batches.tolist(),
            num_workers=config.num_workers,
            pin_memory=device.type == "cuda",
        )
        tick = time.perf_counter()
        for images, targets in loader:
            x = model.to_float_images(images)
            y = targets.to(device).float()
            if config.augment or config.hflip:
                x, y = augment_batch(
                    x,
                    y,
                    aug_generator,
                    color_jitter=config.color_jitter if config.augment else 0.0,
                    blur_prob=config.blur_prob if config.augment else 0.0,
                    hflip=config.hflip,
                )
            x = model.normalize_images(x)
            if device.type == "cuda":
                x = x.contiguous(memory_format=torch.channels_last)
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=use_amp):
                out = model(x)
            loss = _per_sample_loss(out.float(), model.normalize_targets(y), config.loss).mean()
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            scheduler.step()
            step += 1
            batch_in_epoch += 1
            value = float(loss.detach())
            running += value
            running_count += 1
            now = time.perf_counter()
            images_seen += len(images)
            timed += now - tick
            tick = now
            bar.update(1)
            if step % max(1, config.log_every) == 0 or step == total_steps:
                last_train_loss = running / max(1, running_count)
                bar.set_postfix(loss=f"{last_train_loss:.4f}")
                _append_log(
                    log_path,
                    {
                        "step": step,
                        "loss": last_train_loss,
                        "lr": scheduler.get_last_lr()[0],
                        "images_per_s": images_seen / max(timed, 1e-9),
                    },
                )
                running, running_count = 0.0, 0
            if step % max(1, config.eval_every) == 0 and step != total_steps:
                evaluate()
            done = step >= total_steps
            stopped_early = config.stop_after is not None and step - start_step >= config.stop_after and not done
            if step % max(1, config.checkpoint_every) == 0 or done or stopped_early:
                if batch_in_epoch >= steps_per_epoch:
                    epoch, batch_in_epoch = epoch + 1, 0
                last_checkpoint = save_state()
            if done or stopped_early:
                break
            tick = time.perf_counter()  # images/s counts loading and training, not evaluation or checkpoints
        if batch_in_epoch >= steps_per_epoch:
            epoch, batch_in_epoch = epoch + 1, 0
    bar.close()
    if running_count:
        last_train_loss = running / running_count

    finished = step >= total_steps
    if finished:
        evaluate()
        if last_checkpoint is None or last_checkpoint.name != f"{_step_name(step)}.pt":
            last_checkpoint = save_state()
    exported = None
    exported_step, exported_val = step, last_val
    if finished:
        export_name = config.export_name or f"where2imagine_t{T}"
        export_model = model
        best_path = out_dir / f"{BEST_NAME}.safetensors"
        if config.export_weights == "best" and best_path.is_file() and _best_saved_val(out_dir) < last_val:
            export_model, best_config = load_checkpoint(best_path, device=device)
            exported_step, exported_val = int(best_config["train_steps"]), float(best_config["extra"]["val_loss"])
            log.info("exporting the best held-out weights (step %d, val loss %.4f; last %.4f)", exported_step, exported_val, last_val)
        exported = save_checkpoint(
            export_model,
            out_dir / export_name,
            fp16=config.export_fp16,
            T=T,
            dataset_manifest_sha256=manifest_sha,
            train_steps=exported_step,
            extra={
                "dataset_image_size": int(manifest["image_size"]),
                "val_loss": exported_val,
                "last_val_loss": last_val,
                "total_train_steps": step,
                "baseline_val_loss": baseline_val,
                "loss": config.loss,
                "train_config": asdict(config),
            },
        )
    summary = {
        "finished": finished,
        "steps": step,
        "total_steps": total_steps,
        "resumed_from_step": resumed_from,
        "steps_this_run": step - start_step,
        "train_pairs": len(train_set),
        "val_pairs": len(val_set) if val_set is not None else 0,
        "T": T,
        "backbone": config.backbone,
        "input_size": config.input_size,
        "loss": config.loss,
        "train_loss": last_train_loss,
        "baseline_train_loss": baseline_train,
        "val_loss": last_val,
        "baseline_val_loss": baseline_val,
        "best_val_loss": best_val if math.isfinite(best_val) else float("nan"),
        "exported_weights": config.export_weights if exported else None,
        "exported_step": exported_step if exported else None,
        "exported_val_loss": exported_val if exported else None,
        "checkpoint": str(last_checkpoint) if last_checkpoint else None,
        "model": str(exported) if exported else None,
        "model_sha256": sha256_of(exported) if exported else None,
        "dataset_manifest_sha256": manifest_sha,
        "device": str(device),
        "images_per_s": images_seen / timed if timed > 0 else float("nan"),
        "elapsed_s": time.perf_counter() - started,
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    if finished:
        log.info(
            "Where2Imagine trained: %d steps, val loss %.4f vs mean-predictor %.4f; model %s",
            step,
            last_val,
            baseline_val,
            exported,
        )
    else:
        log.info("stopped at step %d of %d; run again to resume from %s", step, total_steps, last_checkpoint)
    return summary


# -- command line ---------------------------------------------------------------------------------


def _field_docs(cls: type) -> dict[str, str]:
    """Attribute docstrings of a dataclass (the string literal right under each field)."""
    try:
        tree = ast.parse(inspect.getsource(cls))
    except (OSError, TypeError, SyntaxError):
        return {}
    docs: dict[str, str] = {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    for node, following in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            value = following.value if isinstance(following, ast.Expr) else None
            if isinstance(value, ast.Constant) and isinstance(value.value, str):
                docs[node.target.id] = " ".join(value.value.split())
    return docs


_CHOICES = {
    "backbone": BACKBONES,
    "optimizer": ("adamw", "adam"),
    "lr_schedule": ("cosine", "constant"),
    "loss": ("mse", "smooth_l1"),
    "export_weights": ("last", "best"),
}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="imaginenav train where2imagine",
        description="Train the Where2Imagine waypoint model on a pairs dataset (resumes from out_dir).",
    )
    docs = _field_docs(TrainConfig)
    defaults = TrainConfig()
    aliases = {"data_dir": ["--data"], "out_dir": ["--out"]}
    for f in dataclasses.fields(TrainConfig):
        default = getattr(defaults, f.name)
        flags = ["--" + f.name.replace("_", "-"), *aliases.get(f.name, [])]
        help_text = f"{docs.get(f.name, '')} (default: {default})"
        annotation = str(f.type)
        if annotation.startswith("bool"):
            parser.add_argument(*flags, dest=f.name, action=argparse.BooleanOptionalAction, default=default, help=help_text)
        elif annotation.startswith("int"):
            parser.add_argument(*flags, dest=f.name, type=int, default=default, help=help_text)
        elif annotation.startswith("float"):
            parser.add_argument(*flags, dest=f.name, type=float, default=default, help=help_text)
        else:
            choices = _CHOICES.get(f.name)
            parser.add_argument(*flags, dest=f.name, type=str, default=default, choices=choices, help=help_text)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``imaginenav train where2imagine ...``: train, print the summary as one JSON line."""
    args = _parser().parse_args(argv)
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    config = TrainConfig(**vars(args))
    try:
        summary = train(config)
    except (DatasetError, CheckpointError, ValueError) as exc:
        log.error("%s", exc)
        return 2
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
