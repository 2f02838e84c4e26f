"""Where2Imagine speed: training images/s and six-view inference latency at several input sizes.

Usage::

    .venv/bin/python benchmarks/where2imagine_speed.py                     # CPU (and the GPU if there is one)
    .venv/bin/python benchmarks/where2imagine_speed.py --threads 2 --repeats 20 --sizes 64 96 128 224
    .venv/bin/python benchmarks/where2imagine_speed.py --backbone mobilenet_v3_small --devices cpu

Training: ``--train-steps`` optimisation steps (after one warm-up step) of the real training step
(augmentations, normalised MSE, AdamW) on random images at the default input size (128) and batch
(64). Inference: the median of ``--repeats`` timings of one batched forward over six views, from
uint8 images to poses, at each input size (after warm-up runs). On a GPU, timings synchronise.
The last line of output is one JSON object with every figure.
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import statistics
import time

import torch

from imaginenav.training.config import TrainConfig
from imaginenav.training.trainer import augment_batch
from imaginenav.where2imagine.model import BACKBONES, DEFAULT_INPUT_SIZE, Where2ImagineNet, parameter_count

log = logging.getLogger("where2imagine_speed")


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def training_images_per_s(backbone: str, size: int, batch: int, steps: int, device: torch.device) -> float:
    torch.manual_seed(0)
    model = Where2ImagineNet(backbone, size).to(device).train()
    defaults = TrainConfig()
    optimizer = torch.optim.AdamW(model.parameters(), lr=defaults.lr, weight_decay=defaults.weight_decay, foreach=True)
    generator = torch.Generator().manual_seed(0)
    images = torch.randint(0, 256, (batch, size, size, 3), dtype=torch.uint8)
    targets = torch.randn(batch, 3)
    use_amp = device.type == "cuda"

    def one_step() -> None:
        x = model.to_float_images(images)
        y = targets.to(device)
        x, y = augment_batch(x, y, generator, color_jitter=defaults.color_jitter, blur_prob=defaults.blur_prob)
        with torch.autocast(device.type, dtype=torch.bfloat16, enabled=use_amp):
            out = model(model.normalize_images(x))
        loss = (out.float() - y).pow(2).mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    one_step()  # warm-up: allocations, kernel selection
    _sync(device)
    start = time.perf_counter()
    for _ in range(steps):
        one_step()
    _sync(device)
    return batch * steps / (time.perf_counter() - start)


@torch.inference_mode()
def six_view_latency_ms(backbone: str, size: int, repeats: int, device: torch.device) -> float:
    torch.manual_seed(0)
    model = Where2ImagineNet(backbone, size).to(device).eval()
    # Images at the size the proposer hands the model (already resized with PIL).
    images = torch.randint(0, 256, (6, size, size, 3), dtype=torch.uint8)
    for _ in range(3):
        model.predict(images)
    timings = []
    for _ in range(repeats):
        _sync(device)
        start = time.perf_counter()
        model.predict(images).cpu()
        _sync(device)
        timings.append((time.perf_counter() - start) * 1000.0)
    return statistics.median(timings)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backbone", default="resnet18", choices=BACKBONES)
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 96, 128, 224], help="inference input sizes")
    parser.add_argument("--train-size", type=int, default=DEFAULT_INPUT_SIZE)
    parser.add_argument("--batch-size", type=int, default=TrainConfig().batch_size)
    parser.add_argument("--train-steps", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=10, help="inference timings per size (median taken)")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    parser.add_argument("--devices", nargs="+", default=None, help="cpu and/or cuda (default: cpu, plus cuda if present)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.threads:
        torch.set_num_threads(args.threads)
    devices = args.devices or (["cpu", "cuda"] if torch.cuda.is_available() else ["cpu"])

    result: dict = {
        "backbone": args.backbone,
        "parameters": parameter_count(Where2ImagineNet(args.backbone, args.train_size)),
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "cpu": platform.processor() or platform.machine(),
        "train_input_size": args.train_size,
        "train_batch_size": args.batch_size,
    }
    for name in devices:
        device = torch.device(name)
        label = "cpu" if device.type == "cpu" else "gpu"
        if device.type == "cuda":
            result["gpu"] = torch.cuda.get_device_name(device)
        ips = training_images_per_s(args.backbone, args.train_size, args.batch_size, args.train_steps, device)
        result[f"train_images_per_s_{label}"] = round(ips, 1)
        log.info("%s: training %.1f images/s (%d px, batch %d)", name, ips, args.train_size, args.batch_size)
        latency = {}
        for size in args.sizes:
            latency[str(size)] = round(six_view_latency_ms(args.backbone, size, args.repeats, device), 2)
            log.info("%s: six views at %d px: %.2f ms (median of %d)", name, size, latency[str(size)], args.repeats)
        result[f"six_view_latency_ms_{label}"] = latency
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
