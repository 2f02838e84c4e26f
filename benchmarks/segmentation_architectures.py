"""Which segmentation network: val accuracy per millisecond of the candidate architectures and input sizes.

Usage::

    .venv/bin/python benchmarks/segmentation_architectures.py          # 4 candidates, 6,000 views, 8 epochs each
    .venv/bin/python benchmarks/segmentation_architectures.py --candidates lraspp_mobilenet_v3_small@128,lraspp_mobilenet_v3_large@128

Each candidate (``architecture@input_size``) is trained from scratch with the project's own trainer
(``imaginenav.perception.trainer``: the shipped model's recipe, class weights, augmentation and
schedule) on the same first ``--train-limit`` views of the train view set for the same number of
epochs, and scored on the same first ``--val-limit`` views of the val set (val houses: no test view
is read). So every candidate sees the same data budget; the shipped model itself had 20,000 views
and 12 epochs, so the absolute mIoU here is lower than its own. Training resumes per candidate
(``--work``/<candidate>/), so the script run again after an interruption continues.

Then each exported model is timed as the detector runs it (``perception.evaluate.time_segmenter``,
the figure ``imaginenav perception evaluate`` reports as ``ms_per_view``: batch 1, one thread, a
256² view resized to the input), in ``--rounds`` rounds with the candidates' order flipped between
rounds (the fastest round kept), on a quiet machine if the figures are to be quoted.

Printed: one line per candidate, then the one within ``--budget-ms`` (issue 13's 10 ms) with the
best val mIoU over the goal categories; the last line is one JSON object with, per candidate,
``val_miou_goal``, ``val_miou_all``, ``ms_per_view``, ``miou_per_10ms`` (mIoU / ms x 10),
``params_m``, ``train_minutes``, and ``chosen``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from pathlib import Path
from typing import Any

logger = logging.getLogger("segmentation_architectures")

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CANDIDATES = (
    "lraspp_mobilenet_v3_small@128,lraspp_mobilenet_v3_large@128,lraspp_mobilenet_v3_small@96,lraspp_mobilenet_v3_large@96"
)


def _candidate(text: str) -> tuple[str, int]:
    arch, _, size = text.partition("@")
    if not size.isdigit():
        raise SystemExit(f"a candidate is architecture@input_size, got {text!r}")
    return arch, int(size)


def _train_minutes(minutes: list[float]) -> float:
    """Training minutes from the log's per-epoch clock, which restarts with each (resumed) invocation."""
    total, last = 0.0, 0.0
    for value in minutes:
        if value < last:  # a new invocation: the previous one ended at ``last``
            total += last
        last = value
    return total + last


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--candidates", default=DEFAULT_CANDIDATES, help="architecture@input_size, comma-separated")
    parser.add_argument("--train-views", default="data/perception/views_train")
    parser.add_argument("--val-views", default="data/perception/views_val")
    parser.add_argument("--train-limit", type=int, default=6000, help="the first N train views, the same for every candidate")
    parser.add_argument("--val-limit", type=int, default=1000, help="the first N val views")
    parser.add_argument("--epochs", type=int, default=8)
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--threads", type=int, default=2, help="torch threads while training")
    parser.add_argument("--work", default="data/perception/architectures", help="one training folder per candidate (resumable)")
    parser.add_argument("--rounds", type=int, default=2, help="timing rounds (order flipped between rounds)")
    parser.add_argument("--repeats", type=int, default=30, help="timed forwards per candidate and round")
    parser.add_argument("--budget-ms", type=float, default=10.0, help="ms per view allowed (batch 1, one thread)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    os.chdir(REPO)

    from imaginenav.perception.evaluate import time_segmenter
    from imaginenav.perception.segmenter import Segmenter
    from imaginenav.perception.trainer import PerceptionTrainConfig, train_segmentation

    load_before = os.getloadavg()
    candidates = [_candidate(c) for c in args.candidates.split(",") if c]
    results: dict[str, dict[str, Any]] = {}
    for arch, size in candidates:
        name = f"{arch}@{size}"
        out_dir = Path(args.work) / name.replace("@", "_")
        logger.info("training %s", name)
        summary = train_segmentation(
            PerceptionTrainConfig(
                train_views=args.train_views,
                val_views=args.val_views,
                out_dir=str(out_dir),
                architecture=arch,
                input_size=size,
                epochs=args.epochs,
                batch_size=args.batch_size,
                lr=args.lr,
                max_train_views=args.train_limit,
                max_val_views=args.val_limit,
                threads=args.threads,
                progress=False,
            )
        )
        log_lines = (out_dir / "train_log.jsonl").read_text().splitlines()
        minutes = [float(json.loads(line)["minutes"]) for line in log_lines]
        results[name] = {
            "architecture": arch,
            "input_size": size,
            "val_miou_goal": summary["val_miou_goal"],
            "val_miou_all": summary["val_miou_all"],
            "best_epoch": summary["best_epoch"],
            "train_minutes": _train_minutes(minutes),
            "export": summary["export"],
        }
    segmenters = {name: Segmenter.from_checkpoint(r["export"]) for name, r in results.items()}
    for name, seg in segmenters.items():
        results[name]["params_m"] = sum(p.numel() for p in seg.model.parameters()) / 1e6
    timings: dict[str, list[float]] = {name: [] for name in segmenters}
    order = list(segmenters)
    for round_index in range(args.rounds):
        for name in order if round_index % 2 == 0 else order[::-1]:
            timings[name].append(time_segmenter(segmenters[name], 1, 1, args.repeats))
    load_after = os.getloadavg()
    for name, r in results.items():
        r["ms_per_view"] = min(timings[name])
        r["ms_per_view_rounds"] = timings[name]
        r["miou_per_10ms"] = 10.0 * r["val_miou_goal"] / r["ms_per_view"]
        print(
            f"{name:<34} val mIoU goal {r['val_miou_goal']:.3f} (all {r['val_miou_all']:.3f})  "
            f"{r['ms_per_view']:5.1f} ms/view  {r['miou_per_10ms']:.3f} mIoU per 10 ms  "
            f"{r['params_m']:.2f} M params  {r['train_minutes']:.0f} min training"
        )
    within = [name for name, r in results.items() if r["ms_per_view"] <= args.budget_ms]
    chosen = max(within, key=lambda n: results[n]["val_miou_goal"]) if within else None
    print(f"within {args.budget_ms:g} ms per view: {', '.join(within) or 'none'}; best val mIoU there: {chosen}")
    print(f"load average {load_before[0]:.2f} -> {load_after[0]:.2f} ({os.cpu_count()} cores)")
    print(
        json.dumps(
            {
                "candidates": results,
                "chosen": chosen,
                "budget_ms": args.budget_ms,
                "train_limit": args.train_limit,
                "val_limit": args.val_limit,
                "epochs": args.epochs,
                "load_average": [load_before[0], load_after[0]],
                "cpu_count": os.cpu_count(),
            }
        )
    )


if __name__ == "__main__":
    main()
