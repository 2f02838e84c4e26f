"""The paper's table 3 at a reduced size: build, train and evaluate Where2Imagine for each sampling step T.

For every ``T`` (8, 10, 11, 12, 15 by default) it builds the pairs dataset from the same
demonstrations (``dataset.build_dataset``: frames rendered at ``render_size`` and stored at
``image_size`` pixels), trains a ResNet-18 on it (``trainer.train``, ``max_steps`` steps), and
evaluates the exported model: the held-out loss and the mean predictor's (the val houses' pairs),
and the proposals from ``num_poses`` random poses of the held-out houses
(``evaluate.compare_proposers``: navigable fraction, new area per proposal, mean distance over all
views and over the open ones). Datasets and training follow the shipped model's recipe
(``scripts/train_where2imagine.sh``): pairs that barely moved dropped, mirrored images, the best
held-out weights exported.

The paper measures each T by navigation success; here the measurement is the model's own
(loss, and where its proposals land), which needs no planner and runs on a CPU. Everything under
``out_dir`` resumes: a finished T is read back from its ``result.json``, an unfinished build or
training run goes on from where it stopped.

Layout of ``out_dir``::

    t08/pairs/ ...        the pairs dataset of T = 8
    t08/run/ ...          its training run and exported model (where2imagine_t8.safetensors)
    t08/eval/ ...         its proposer comparison (table, figure 7)
    t08/result.json       its row of the table
    sweep.md, sweep.csv   the table
"""

from __future__ import annotations

import csv
import io
import json
import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

from imaginenav.core.files import atomic_write_text

__all__ = ["SweepConfig", "run_sweep", "sweep_table", "DEFAULT_TS", "COLUMNS"]

log = logging.getLogger(__name__)

DEFAULT_TS = (8, 10, 11, 12, 15)
"""The paper's table 3."""

COLUMNS = (
    "T",
    "train_pairs",
    "val_pairs",
    "held_out_loss",
    "mean_predictor_loss",
    "navigable_fraction",
    "new_area_per_proposal",
    "mean_distance",
    "mean_distance_open_views",
    "uniform_navigable_fraction",
    "uniform_new_area_per_proposal",
    "train_steps",
    "seconds",
)


@dataclass
class SweepConfig:
    """Settings of one T sweep (the defaults take about 8 minutes per T on 2 cores with 40 houses of demonstrations)."""

    demos_root: str = "data/where2imagine/demos"
    """Root of the recorded demonstrations (``imaginenav where2imagine demos``)."""
    world_root: str = "data/where2imagine/world"
    """The ``imaginenav world make`` root the demonstrations were recorded in (renders the frames)."""
    out_dir: str = "runs/where2imagine_sweep"
    """Where the datasets, runs and the table go."""
    ts: tuple[int, ...] = DEFAULT_TS
    """The sampling steps to compare."""
    train_split: str = "train"
    """Demonstration split whose houses train."""
    val_split: str | None = "val"
    """Demonstration split whose houses are held out (None or '': a tenth of the training houses)."""
    eval_split: str | None = None
    """World split whose houses the proposals are compared in (default: val_split)."""
    image_size: int = 64
    """Stored image side and network input, pixels."""
    render_size: int = 128
    """Side of the rendered frames before the resize, pixels."""
    max_steps: int = 800
    """Training steps per T (~6 minutes at 64 px on 2 cores: ~135 images/s)."""
    batch_size: int = 64
    """Samples per step."""
    lr: float = 1e-3
    """Peak learning rate."""
    min_distance: float | None = 1.0
    """Pairs that moved less than this at T = 11 are dropped, metres (scaled by T / 11 for the other
    T, so each T drops the same look-arounds and pauses; None or < 0: keep them, as the paper)."""
    hflip: bool = True
    """Train on mirrored images with mirrored labels too (``TrainConfig.hflip``)."""
    export_weights: Literal["best", "last"] = "best"
    """The weights each T's model holds: best (lowest held-out loss) or last (``TrainConfig.export_weights``)."""
    num_poses: int = 30
    """Random held-out poses for the proposer comparison."""
    seed: int = 0
    """Seeds the training and the evaluation poses."""
    threads: int | None = None
    """torch CPU threads (None: torch's default)."""
    progress: bool = False
    """tqdm bars."""


def _load_trajectories(demos_root: str, split: str):
    from imaginenav.training.demos import iter_trajectories, read_demonstrations

    return list(iter_trajectories(read_demonstrations(demos_root, split).episodes))


def run_sweep(config: SweepConfig) -> dict[str, Any]:
    """Build, train and evaluate each T of ``config.ts``; returns the rows (and writes the table)."""
    from imaginenav.training.config import TrainConfig
    from imaginenav.training.dataset import PairFilters, build_dataset, builtin_render_fn
    from imaginenav.training.evaluate import compare_proposers
    from imaginenav.training.trainer import train

    # '' and a negative distance are how the command line says None.
    config = replace(
        config,
        val_split=config.val_split or None,
        min_distance=None if config.min_distance is None or config.min_distance < 0 else config.min_distance,
    )
    out = Path(config.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trajectories = _load_trajectories(config.demos_root, config.train_split)
    split_by_scene = None
    if config.val_split:
        val_trajectories = _load_trajectories(config.demos_root, config.val_split)
        split_by_scene = {t.house: "train" for t in trajectories}
        split_by_scene.update({t.house: "val" for t in val_trajectories})
        trajectories = trajectories + val_trajectories
    eval_split = config.eval_split or config.val_split or config.train_split
    rows = []
    for T in config.ts:
        folder = out / f"t{int(T):02d}"
        result_path = folder / "result.json"
        if result_path.is_file():
            row = json.loads(result_path.read_text(encoding="utf-8"))
            log.info("T=%d already done: %s", T, row)
            rows.append(row)
            continue
        started = time.perf_counter()
        manifest = build_dataset(
            trajectories,
            builtin_render_fn(config.world_root, config.render_size),
            folder / "pairs",
            T=int(T),
            image_size=config.image_size,
            split_by_scene=split_by_scene,
            filters=PairFilters(min_distance=None if config.min_distance is None else config.min_distance * T / 11.0),
            seed=config.seed,
            source=f"{config.demos_root} ({config.train_split}, {config.val_split})",
            progress=config.progress,
        )
        summary = train(
            TrainConfig(
                data_dir=str(folder / "pairs"),
                out_dir=str(folder / "run"),
                input_size=config.image_size,
                batch_size=config.batch_size,
                lr=config.lr,
                max_steps=config.max_steps,
                seed=config.seed,
                num_workers=0,
                threads=config.threads,
                hflip=config.hflip,
                export_weights=config.export_weights,
                eval_every=max(config.max_steps // 4, 1),
                checkpoint_every=max(config.max_steps // 3, 1),
                progress=config.progress,
            )
        )
        if not summary.get("model"):
            raise RuntimeError(f"training T={T} did not finish (see {folder / 'run'})")
        comparison = compare_proposers(
            config.world_root,
            eval_split,
            summary["model"],
            num_poses=config.num_poses,
            seed=config.seed,
            out_dir=folder / "eval",
            num_figures=1,
            sensor_size=config.render_size,
            threads=config.threads,
        )
        by_name = {r["proposer"]: r for r in comparison["rows"]}
        learned, uniform = by_name["where2imagine"], by_name["uniform 2 m"]
        row = {
            "T": int(T),
            "train_pairs": int(manifest["splits"].get("train", {}).get("count", 0)),
            "val_pairs": int(manifest["splits"].get("val", {}).get("count", 0)),
            # The exported model's (with export_weights="best", the lowest of the evaluations).
            "held_out_loss": float(summary.get("exported_val_loss") or summary["val_loss"]),
            "mean_predictor_loss": float(summary["baseline_val_loss"]),
            "navigable_fraction": float(learned["navigable_fraction"]),
            "new_area_per_proposal": float(learned["new_area_per_proposal"]),
            "mean_distance": float(learned["mean_distance"]),
            "mean_distance_open_views": float(learned["mean_distance_open_views"]),
            "uniform_navigable_fraction": float(uniform["navigable_fraction"]),
            "uniform_new_area_per_proposal": float(uniform["new_area_per_proposal"]),
            "train_steps": int(summary["steps"]),
            "seconds": round(time.perf_counter() - started, 1),
        }
        atomic_write_text(result_path, json.dumps(row, indent=2) + "\n")
        log.info("T=%d: %s", T, row)
        rows.append(row)
    table = sweep_table(rows)
    atomic_write_text(out / "sweep.md", table + "\n")
    buffer = io.StringIO(newline="")
    writer = csv.DictWriter(buffer, fieldnames=list(COLUMNS))
    writer.writeheader()
    for row in rows:
        writer.writerow({k: row.get(k) for k in COLUMNS})
    atomic_write_text(out / "sweep.csv", buffer.getvalue())
    return {"rows": rows, "table": table, "markdown": str(out / "sweep.md"), "csv": str(out / "sweep.csv")}


def sweep_table(rows: Sequence[dict[str, Any]]) -> str:
    """The sweep as a markdown table (losses in normalised units, areas in m², distances in m)."""
    lines = [
        "| T | train pairs | val pairs | held-out loss | mean-predictor loss | navigable | new area / proposal (m²) | mean distance (m) | mean distance, open views (m) | uniform navigable | uniform new area (m²) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['T']} | {r['train_pairs']} | {r['val_pairs']} | {r['held_out_loss']:.3f} | {r['mean_predictor_loss']:.3f} | "
            f"{r['navigable_fraction']:.2f} | {r['new_area_per_proposal']:.2f} | {r['mean_distance']:.2f} | "
            f"{r.get('mean_distance_open_views', float('nan')):.2f} | "
            f"{r['uniform_navigable_fraction']:.2f} | {r['uniform_new_area_per_proposal']:.2f} |"
        )
    return "\n".join(lines)
