"""Train the segmentation model on view sets and export it: :func:`train_segmentation`.

Cross-entropy over all pixels (class weights ``frequency ** -class_weight_power`` of the training
pixels, over their median, clipped to [0.2, 10], so the goal objects, a few percent of the pixels,
are not drowned by walls and floors), AdamW with a cosine schedule, label-preserving augmentation (a horizontal flip; brightness,
contrast and saturation jitter). After each epoch the val view set's confusion matrix gives the
mean IoU over the goal categories, the selection score, and a checkpoint
(``<out_dir>/checkpoints/epoch_0003.pt``: model, optimizer, schedule, RNG, history) is written;
running the same command again resumes after the last one. ``init_from`` starts a second stage
from an exported model (an RGB model's weights into an RGB-D network: the depth input starts at
zero weight, so the first step predicts as the RGB model did). The best epoch's weights are kept as
``<out_dir>/best_val.safetensors``; at the end they are exported, fp16, to ``export`` (default
``<out_dir>/perception_seg.safetensors`` + ``.json``).
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from imaginenav.core.errors import InputError
from imaginenav.core.files import atomic_write_text
from imaginenav.perception.checkpoint import DEFAULT_CHECKPOINT_NAME, save_segmentation_checkpoint
from imaginenav.perception.metrics import class_scores, confusion_matrix, mean_iou
from imaginenav.perception.views import load_view_set

__all__ = ["PerceptionTrainConfig", "train_segmentation", "class_names_of", "category_lut", "predict_classes"]

log = logging.getLogger(__name__)


class PerceptionTrainError(InputError, ValueError):
    """A training config that cannot run (no view sets, an unknown architecture)."""


@dataclass
class PerceptionTrainConfig:
    """What ``imaginenav perception train`` does."""

    train_views: str | None = None
    """View-set folder of train houses (``make-views --split train``; required)."""
    val_views: str | None = None
    """View-set folder of val houses (``make-views --split val``; required): the epoch is selected on it."""
    out_dir: str | None = None
    """Training folder: checkpoints, log, best weights (required)."""
    export: str | None = None
    """Where the selected model is exported (None: <out_dir>/perception_seg.safetensors)."""
    architecture: str = "lraspp_mobilenet_v3_small"
    """lraspp_mobilenet_v3_small | lraspp_mobilenet_v3_large."""
    input_size: int = 128
    """Network input width and height (views are resized to it)."""
    use_depth: bool = False
    """Feed depth as a fourth input channel (RGB-D)."""
    depth_dropout: float = 0.0
    """Share of training views whose depth is blanked to zeros (a sensor with no reading), so an
    RGB-D model still reads a view that has no depth (RGB-D only)."""
    init_from: str | None = None
    """Start from this exported checkpoint's weights instead of from scratch (same architecture and
    classes; an RGB model may start an RGB-D one). Ignored when resuming."""
    class_weight_power: float = 0.5
    """Class weights are ``pixel frequency ** -class_weight_power`` (0: unweighted)."""
    epochs: int = 30
    """Passes over the train views."""
    batch_size: int = 32
    """Views per step."""
    lr: float = 2e-3
    """Peak learning rate (AdamW, cosine decay after a 1-epoch linear warm-up)."""
    weight_decay: float = 1e-4
    """AdamW weight decay."""
    max_train_views: int | None = None
    """Use only the first this many train views (None: all)."""
    max_val_views: int | None = None
    """Use only the first this many val views (None: all)."""
    max_minutes: float | None = None
    """Stop after the epoch that ends past this many minutes of this invocation (the run stays
    resumable; the model is exported from the best epoch so far)."""
    threads: int | None = None
    """torch threads (None: torch's default)."""
    device: str = "cpu"
    """cpu | cuda | cuda:N."""
    seed: int = 0
    """Seed of the initial weights, data order and augmentation."""
    progress: bool | None = None
    """tqdm progress bar (None: only on a terminal)."""


def class_names_of(categories: dict[str, int]) -> list[str]:
    """The model's classes: ``"none"`` then the category table's names in id order."""
    return ["none", *sorted(categories, key=lambda name: categories[name])]


def category_lut(categories: dict[str, int], class_names: list[str]) -> np.ndarray:
    """Category id -> class index (ids not in the table -> 0), as a lookup array."""
    lut = np.zeros(max(categories.values(), default=0) + 1, dtype=np.int64)
    for name, cid in categories.items():
        if name in class_names:
            lut[cid] = class_names.index(name)
    return lut


def _inputs(model: Any, rgb: np.ndarray, depth: np.ndarray | None, device: Any) -> Any:
    """(B, 3|4, S, S) float tensor of uint8 images (and depths) at the model's input size."""
    import torch
    import torch.nn.functional as F

    x = torch.from_numpy(rgb).to(device).permute(0, 3, 1, 2).float().div_(255.0)
    size = model.input_size
    if x.shape[-2:] != (size, size):
        x = F.interpolate(x, size=(size, size), mode="bilinear", align_corners=False, antialias=True)
    if model.use_depth:
        assert depth is not None
        d = torch.from_numpy(depth).to(device)[:, None].float().clamp(0.0, model.max_depth) / model.max_depth
        if d.shape[-2:] != (size, size):
            d = F.interpolate(d, size=(size, size), mode="nearest")
        x = torch.cat([x, d], dim=1)
    return x


def _targets(labels: np.ndarray, size: int, device: Any) -> Any:
    import torch
    import torch.nn.functional as F

    y = torch.from_numpy(labels).to(device)
    if y.shape[-2:] != (size, size):
        y = F.interpolate(y[:, None].float(), size=(size, size), mode="nearest")[:, 0].long()
    return y.long()


def predict_classes(
    model: Any, rgb: np.ndarray, depth: np.ndarray | None, batch_size: int = 64, device: str = "cpu"
) -> np.ndarray:
    """(N, S, S) class maps at the model's input size, batch by batch."""
    import torch

    out = []
    model.eval()
    with torch.inference_mode():
        for start in range(0, len(rgb), batch_size):
            x = _inputs(
                model, rgb[start : start + batch_size], None if depth is None else depth[start : start + batch_size], device
            )
            out.append(model(x).argmax(dim=1).cpu().numpy())
    return np.concatenate(out) if out else np.zeros((0, model.input_size, model.input_size), dtype=np.int64)


def _evaluate(model: Any, data: dict[str, Any], labels: np.ndarray, device: str) -> np.ndarray:
    predicted = predict_classes(model, data["rgb"], data["depth"] if model.use_depth else None, device=device)
    truth = _targets(labels, model.input_size, "cpu").numpy()
    return confusion_matrix(truth, predicted, model.num_classes)


def _augment(x: Any, y: Any, generator: Any) -> tuple[Any, Any]:
    import torch

    b = x.shape[0]
    flip = torch.rand(b, generator=generator) < 0.5
    x = torch.where(flip[:, None, None, None], x.flip(-1), x)
    y = torch.where(flip[:, None, None], y.flip(-1), y)
    rgb = x[:, :3]
    brightness = 1.0 + (torch.rand(b, 1, 1, 1, generator=generator) - 0.5) * 0.5
    contrast = 1.0 + (torch.rand(b, 1, 1, 1, generator=generator) - 0.5) * 0.5
    saturation = 1.0 + (torch.rand(b, 1, 1, 1, generator=generator) - 0.5) * 0.6
    mean = rgb.mean(dim=(1, 2, 3), keepdim=True)
    rgb = (rgb - mean) * contrast + mean
    gray = rgb.mean(dim=1, keepdim=True)
    rgb = ((rgb - gray) * saturation + gray) * brightness
    return torch.cat([rgb.clamp(0.0, 1.0), x[:, 3:]], dim=1), y


def _init_from(model: Any, path: str, class_names: list[str]) -> None:
    """Copy an exported model's weights into ``model``; a 3-channel stem into a 4-channel one gets
    zero depth weights."""
    from imaginenav.perception.checkpoint import load_segmentation_checkpoint

    source, config = load_segmentation_checkpoint(path)
    if config["architecture"] != model.architecture or list(config["class_names"]) != class_names:
        raise PerceptionTrainError(f"--init-from {path}: another architecture or class list than this run's")
    state = source.state_dict()
    own = model.state_dict()
    for name, tensor in state.items():
        if name in own and own[name].shape != tensor.shape:
            if name.startswith("input_"):  # normalisation buffers: RGB part copied, depth keeps its own
                own[name][:, : tensor.shape[1]] = tensor
            elif tensor.ndim == 4 and own[name].shape[1] == tensor.shape[1] + 1:
                own[name].zero_()
                own[name][:, : tensor.shape[1]] = tensor
            else:
                raise PerceptionTrainError(f"--init-from {path}: tensor {name} {tuple(tensor.shape)} does not fit")
        elif name in own:
            own[name] = tensor
    model.load_state_dict(own)
    log.info("initialised from %s", path)


def _latest(out_dir: Path) -> Path | None:
    found = sorted((out_dir / "checkpoints").glob("epoch_*.pt"))
    return found[-1] if found else None


def train_segmentation(config: PerceptionTrainConfig) -> dict[str, Any]:
    """Train (or resume) and export; returns a summary (the last line the CLI prints)."""
    import torch
    from tqdm.auto import tqdm

    from imaginenav.perception.model import ARCHITECTURES, SegmentationNet
    from imaginenav.world.categories import GOAL_CATEGORIES_HM3D

    if not (config.train_views and config.val_views and config.out_dir):
        raise PerceptionTrainError("perception train needs --train-views, --val-views and --out-dir")
    if config.architecture not in ARCHITECTURES:
        raise PerceptionTrainError(f"unknown architecture {config.architecture!r}; choose from {', '.join(ARCHITECTURES)}")
    if config.epochs < 1 or config.batch_size < 1:
        raise PerceptionTrainError("epochs and batch_size must be >= 1")
    if config.threads:
        torch.set_num_threads(int(config.threads))
    out_dir = Path(config.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()

    train = load_view_set(config.train_views, limit=config.max_train_views)
    val = load_view_set(config.val_views, limit=config.max_val_views)
    categories = {str(k): int(v) for k, v in train["manifest"]["categories"].items()}
    if {str(k): int(v) for k, v in val["manifest"]["categories"].items()} != categories:
        raise PerceptionTrainError("the train and val view sets have different category tables")
    class_names = class_names_of(categories)
    lut = category_lut(categories, class_names)
    train_labels = lut[train["category"]]
    val_labels = lut[val["category"]]
    goal = [c for c in GOAL_CATEGORIES_HM3D if c in class_names]

    torch.manual_seed(config.seed)
    device = torch.device(config.device)
    model = SegmentationNet(class_names, config.architecture, config.input_size, config.use_depth).to(device)
    frequency = np.bincount(train_labels.ravel(), minlength=len(class_names)).astype(np.float64)
    frequency = np.maximum(frequency / frequency.sum(), 1e-6)
    weights = frequency ** -float(config.class_weight_power)
    weights = np.clip(weights / np.median(weights), 0.2, 10.0)
    criterion = torch.nn.CrossEntropyLoss(weight=torch.tensor(weights, dtype=torch.float32, device=device))
    optimizer = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    steps_per_epoch = max(1, math.ceil(len(train_labels) / config.batch_size))
    total = steps_per_epoch * config.epochs

    def factor(step: int) -> float:
        if step < steps_per_epoch:
            return (step + 1) / steps_per_epoch
        return 0.5 * (1.0 + math.cos(math.pi * min(1.0, (step - steps_per_epoch) / max(1, total - steps_per_epoch))))

    schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, factor)
    epoch, best_miou, best_epoch, history = 0, -1.0, -1, []
    latest = _latest(out_dir)
    if latest is not None:
        state = torch.load(latest, map_location=device, weights_only=False)
        if state["config"]["architecture"] != config.architecture or state["class_names"] != class_names:
            raise PerceptionTrainError(f"{latest} was trained with another architecture or classes; use another --out-dir")
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        schedule.load_state_dict(state["schedule"])
        torch.set_rng_state(state["torch_rng"])
        epoch, best_miou, best_epoch, history = state["epoch"], state["best_miou"], state["best_epoch"], state["history"]
        log.info("resumed from %s (epoch %d done, best val mIoU %.3f)", latest, epoch, best_miou)
    elif config.init_from:
        _init_from(model, config.init_from, class_names)

    generator = torch.Generator().manual_seed(config.seed)
    log_path = out_dir / "train_log.jsonl"
    stopped_early = False
    with tqdm(
        total=total,
        initial=epoch * steps_per_epoch,
        desc="perception train",
        unit="step",
        disable=None if config.progress is None else not config.progress,
    ) as bar:
        while epoch < config.epochs:
            model.train()
            order = np.random.default_rng([config.seed, epoch]).permutation(len(train_labels))
            generator.manual_seed(config.seed * 1000003 + epoch)
            losses = []
            for start in range(0, len(order), config.batch_size):
                index = np.sort(order[start : start + config.batch_size])
                x = _inputs(model, train["rgb"][index], train["depth"][index] if model.use_depth else None, device)
                y = _targets(train_labels[index], model.input_size, device)
                x, y = _augment(x.cpu(), y.cpu(), generator)
                if model.use_depth and config.depth_dropout > 0:
                    blank = torch.rand(x.shape[0], generator=generator) < config.depth_dropout
                    x[blank, 3:] = 0.0
                loss = criterion(model(x.to(device)), y.to(device))
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
                schedule.step()
                losses.append(float(loss.detach()))
                bar.update(1)
                bar.set_postfix(loss=f"{losses[-1]:.3f}", best=f"{best_miou:.3f}")
            epoch += 1
            confusion = _evaluate(model, val, val_labels, str(device))
            miou_goal = mean_iou(confusion, class_names, goal)
            miou_all = mean_iou(confusion, class_names, class_names[1:])
            record = {
                "epoch": epoch,
                "train_loss": float(np.mean(losses)) if losses else None,
                "val_miou_goal": miou_goal,
                "val_miou_all": miou_all,
                "minutes": (time.monotonic() - started) / 60.0,
            }
            history.append(record)
            with log_path.open("a", encoding="utf-8") as handle:
                handle.write(json.dumps(record) + "\n")
            # A val set without goal pixels scores every epoch alike: the first is kept, so one is exported.
            score = miou_goal if miou_goal is not None else 0.0
            if score > best_miou:
                best_miou, best_epoch = score, epoch
                save_segmentation_checkpoint(
                    model, out_dir / "best_val", fp16=False, extra={"epoch": epoch, "val_miou_goal": miou_goal}
                )
            (out_dir / "checkpoints").mkdir(exist_ok=True)
            state = {
                "model": model.state_dict(),
                "optimizer": optimizer.state_dict(),
                "schedule": schedule.state_dict(),
                "torch_rng": torch.get_rng_state(),
                "epoch": epoch,
                "best_miou": best_miou,
                "best_epoch": best_epoch,
                "history": history,
                "config": asdict(config),
                "class_names": class_names,
            }
            tmp = out_dir / "checkpoints" / f".epoch_{epoch:04d}.pt.tmp"
            torch.save(state, tmp)
            tmp.replace(out_dir / "checkpoints" / f"epoch_{epoch:04d}.pt")
            for old in sorted((out_dir / "checkpoints").glob("epoch_*.pt"))[:-2]:
                old.unlink()  # keep the last two: enough to resume
            log.info(
                "epoch %d: loss %.4f, val mIoU goal %.3f (best %.3f at %d)",
                epoch,
                record["train_loss"] or 0.0,
                miou_goal or 0.0,
                best_miou,
                best_epoch,
            )
            if (
                config.max_minutes is not None
                and (time.monotonic() - started) / 60.0 >= config.max_minutes
                and epoch < config.epochs
            ):
                stopped_early = True
                log.warning("stopping after epoch %d: past max_minutes=%s (run again to resume)", epoch, config.max_minutes)
                break

    from imaginenav.perception.checkpoint import load_segmentation_checkpoint

    best, _ = load_segmentation_checkpoint(out_dir / "best_val")
    export = Path(config.export) if config.export else out_dir / f"{DEFAULT_CHECKPOINT_NAME}.safetensors"
    confusion = _evaluate(best, val, val_labels, "cpu")
    scores = class_scores(confusion, class_names)
    summary: dict[str, Any] = {
        "epochs_done": epoch,
        "epochs": config.epochs,
        "finished": epoch >= config.epochs,
        "stopped_early": stopped_early,
        "best_epoch": best_epoch,
        "val_miou_goal": mean_iou(confusion, class_names, goal),
        "val_miou_all": mean_iou(confusion, class_names, class_names[1:]),
        "val_iou_goal": {c: scores[c]["iou"] for c in goal},
        "train_views": int(len(train_labels)),
        "val_views": int(len(val_labels)),
    }
    weights_path = save_segmentation_checkpoint(
        best,
        export,
        fp16=True,
        extra={
            "training": {k: v for k, v in asdict(config).items() if k not in ("progress",)},
            "train_view_set": train["manifest"]["config"],
            "train_houses": train["manifest"]["scene_ids"],
            "val_houses": val["manifest"]["scene_ids"],
            **{k: summary[k] for k in ("best_epoch", "val_miou_goal", "val_miou_all", "val_iou_goal")},
        },
    )
    summary["export"] = str(weights_path)
    summary["export_mb"] = round(weights_path.stat().st_size / 1e6, 2)
    atomic_write_text(out_dir / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary
