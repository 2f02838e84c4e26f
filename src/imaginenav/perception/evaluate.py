"""How good the segmentation model is: ``imaginenav perception evaluate`` (docs/perception.md).

* ``miou_test``: mean over the goal categories of IoU, from one confusion matrix accumulated over
  all pixels of a fixed view set (``make-views --split test --poses path=1``: along shortest paths
  at camera height), at the model's input size; per-category IoU, precision and recall beside it,
  and the mean over all categories;
* ``miou_imagined_warp``: the same on imagined views (the warp synthesizer's view of a target pose
  from a source view 1–2.5 m away, up to 30° off its heading and turned by up to 30°) against the
  labels of the true render at the target pose; ``miou_imagined_oracle`` on the true render at the
  same poses, so the cost of imagination is a number;
* ``ms_per_view``: the model on views of the agent's size (256², resized to its input), batch 1 on
  1 thread (an eval worker) and batch 6 (a panorama) on 2 threads.

Along agent trajectories (``trajectories``: the ``results.jsonl`` of an evaluation on test episodes,
whose rows carry the detection audit of :mod:`imaginenav.detectors.audit`), per method: the
precision and recall of the episode's first "target found" (true when the ground-truth target
covers at least 20 in-range pixels of that view) and false stops per 100 episodes, scored by
:func:`imaginenav.eval.perception.trajectory_detection` and passed in by the command line.
"""

from __future__ import annotations

import logging
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from imaginenav.core.errors import InputError
from imaginenav.core.files import atomic_write_text
from imaginenav.perception.metrics import class_scores, confusion_matrix, mean_iou

__all__ = ["PerceptionEvalOptions", "evaluate_perception", "time_segmenter", "imagined_pairs"]

log = logging.getLogger(__name__)


class PerceptionEvalError(InputError, ValueError):
    """An evaluation that cannot run (no view set, no dataset for the imagined views)."""


@dataclass
class PerceptionEvalOptions:
    """What ``imaginenav perception evaluate`` measures."""

    test_views: str | None = None
    """View-set folder of test houses made with ``make-views --split test --poses path=1`` (required)."""
    checkpoint: str | None = None
    """Segmentation checkpoint (None: the packaged one)."""
    dataset: str | None = None
    """Dataset folder whose ``split`` houses the imagined views are made in (None: the test view
    set's dataset)."""
    split: str = "test"
    """Split of the imagined views' houses."""
    imagined: int = 300
    """Number of imagined (warped) views, spread over the split's houses (0: none)."""
    houses: int | None = None
    """Imagined views in the split's first this many houses only (None: all)."""
    seed: int = 0
    """Seed of the imagined views' poses."""
    timing_repeats: int = 30
    """Timed forwards per setting for ms_per_view (after 3 warm-up ones)."""
    trajectories: str | None = None
    """results.jsonl of an ``imaginenav eval`` on test episodes: its rows' detection audit gives the
    per-episode figures (None: not reported)."""
    out: str = "docs/perception.md"
    """Markdown file written."""
    progress: bool | None = None
    """tqdm progress bar (None: only on a terminal)."""


def time_segmenter(segmenter: Any, batch: int, threads: int, repeats: int = 30, size: int = 256) -> float:
    """Median milliseconds per view of ``segmenter`` on ``batch`` random ``size``² views with torch on ``threads``."""
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        rng = np.random.default_rng(0)
        images = [rng.integers(0, 256, (size, size, 3), dtype=np.uint8) for _ in range(batch)]
        depths = [rng.uniform(0.5, 5.0, (size, size)).astype(np.float32) for _ in range(batch)]
        depth = depths if segmenter.model.use_depth else None
        for _ in range(3):
            segmenter.segment_arrays(images, depth)
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            segmenter.segment_arrays(images, depth)
            times.append(time.perf_counter() - start)
    finally:
        torch.set_num_threads(previous)
    return float(np.median(times) * 1000.0 / batch)


def imagined_pairs(
    dataset: str | os.PathLike,
    split: str,
    count: int,
    *,
    resolution: int = 128,
    houses: int | None = None,
    seed: int = 0,
    progress: bool | None = None,
) -> dict[str, np.ndarray]:
    """``count`` (warped, true) view pairs in a split's houses: ``warp_rgb``, ``true_rgb``,
    ``true_category`` (N, R, R[, 3]) and ``distance`` (m, source to target)."""
    from tqdm.auto import tqdm

    from imaginenav.core.geometry import RelativePose
    from imaginenav.perception.views import _PoseSampler, house_scene_ids
    from imaginenav.synthesizers.warp import WarpSynthesizer, target_camera_pose
    from imaginenav.world.config import SensorConfig, SimConfig
    from imaginenav.world.io import load_scene
    from imaginenav.world.lighting import Lighting
    from imaginenav.world.navgrid import NavGrid
    from imaginenav.world.render import Renderer

    scene_ids = house_scene_ids(dataset, split)[: houses if houses is not None else None]
    per_house = [count // len(scene_ids) + (1 if h < count % len(scene_ids) else 0) for h in range(len(scene_ids))]
    sim = SimConfig(sensor=SensorConfig(width=resolution, height=resolution))
    warp = WarpSynthesizer()
    out: dict[str, list[Any]] = {"warp_rgb": [], "true_rgb": [], "true_category": [], "distance": []}
    with tqdm(
        total=count, desc=f"imagined views {split}", unit="view", disable=None if progress is None else not progress
    ) as bar:
        for h, scene_id in enumerate(scene_ids):
            if per_house[h] == 0:
                continue
            scene = load_scene(Path(dataset) / "scenes" / f"{scene_id}.glb")
            grid = NavGrid.from_scene(scene, cell=sim.grid_cell, agent_radius=sim.agent_radius, agent_height=sim.agent_height)
            rng = np.random.default_rng([seed, h])
            sampler = _PoseSampler(scene, grid, sim.sensor.camera_height, rng)
            with Renderer(scene.mesh, sim.sensor, lighting=Lighting.from_meta(scene.meta)) as renderer:
                made = 0
                while made < per_house[h]:
                    source = sampler.sample("path")
                    r, bearing = rng.uniform(1.0, 2.5), rng.uniform(-math.pi / 6, math.pi / 6)
                    pose = RelativePose(r * math.sin(bearing), r * math.cos(bearing), rng.uniform(-math.pi / 6, math.pi / 6))
                    target = target_camera_pose(source, pose)
                    if not grid.is_navigable(target[:3, 3]):
                        continue
                    source_view, true_view = renderer.render([source, target])
                    imagined = warp.imagine(source_view.with_(semantic=None, category=None), pose)
                    assert true_view.category is not None  # the built-in renderer always labels
                    out["warp_rgb"].append(imagined.rgb)
                    out["true_rgb"].append(true_view.rgb)
                    out["true_category"].append(true_view.category.astype(np.uint8))
                    out["distance"].append(r)
                    made += 1
                    bar.update(1)
    return {k: np.asarray(v) for k, v in out.items()}


def _score_block(segmenter: Any, rgb: np.ndarray, labels: np.ndarray, depth: np.ndarray | None) -> np.ndarray:
    """Confusion matrix of the model on these views against ``labels`` (class indices, at the views' size)."""
    from imaginenav.perception.trainer import predict_classes

    model = segmenter.model
    predicted = predict_classes(model, rgb, depth)
    size = model.input_size
    if labels.shape[-2:] != (size, size):
        import torch
        import torch.nn.functional as F

        labels = F.interpolate(torch.from_numpy(labels)[:, None].float(), size=(size, size), mode="nearest")[:, 0].long().numpy()
    return confusion_matrix(labels, predicted, model.num_classes)


def _fmt(value: float | None) -> str:
    return "–" if value is None else f"{value:.3f}"


def _markdown(result: dict[str, Any], class_names: list[str], goal: list[str], command: str) -> str:
    lines = [
        "# Perception: the learned segmentation model",
        "",
        "Made by `" + command + "` (do not edit by hand). The model is closed-set: trained on the built-in",
        "world's categories and houses only; other categories go to the `vlm` detector.",
        "",
        f"Checkpoint: `{result['checkpoint']}` ({result['checkpoint_config'].get('architecture')}, input "
        f"{result['checkpoint_config'].get('input_size')}², depth input: {result['checkpoint_config'].get('use_depth')}, "
        f"{result['checkpoint_mb']} MB).",
        "",
        "| figure | value |",
        "|---|---|",
        f"| miou_test (goal categories, {result['test_views']} test views along shortest paths) | {_fmt(result['miou_test'])} |",
        f"| mIoU over all categories (same views) | {_fmt(result['miou_test_all'])} |",
        f"| miou_imagined_warp ({result['imagined_views']} warped views, 1–2.5 m) | {_fmt(result['miou_imagined_warp'])} |",
        f"| miou_imagined_oracle (the true render at the same poses) | {_fmt(result['miou_imagined_oracle'])} |",
        f"| ms_per_view, batch 1, 1 thread | {result['ms_per_view']['batch1_threads1']:.1f} |",
        f"| ms_per_view, batch 6, 2 threads | {result['ms_per_view']['batch6_threads2']:.1f} |",
        "",
        f"Timing load average: {result['loadavg']}.",
        "",
        "## Per category (test views)",
        "",
        "| category | goal | IoU | precision | recall | pixels |",
        "|---|---|---|---|---|---|",
    ]
    for name in class_names[1:]:
        s = result["per_category"][name]
        lines.append(
            f"| {name} | {'yes' if name in goal else ''} | {_fmt(s['iou'])} | {_fmt(s['precision'])} | {_fmt(s['recall'])} | {s['pixels']} |"
        )
    lines += ["", "## Along agent trajectories (test episodes)", ""]
    scores = result.get("trajectory_detection")
    if not scores:
        lines += ["Not measured: pass `--trajectories RESULTS.jsonl` of an evaluation on test episodes.", ""]
        return "\n".join(lines)
    lines += [
        f'From `{result["trajectories"]}`. Per episode, the first "target found" of the run\'s detector is a true',
        "positive when the ground-truth target covers at least 20 in-range pixels of that view (one blob, the",
        "oracle's rule); precision is over the episodes where the detector fired, recall over those where the",
        "target was truly seen; a false stop is a STOP called away from every view point. Intervals: 95 %",
        "bootstrap over episodes.",
        "",
        "| method | precision (%) | recall (%) | false stops / 100 episodes | fired | truly seen | episodes |",
        "|---|---|---|---|---|---|---|",
    ]

    def cell(row: dict[str, Any], key: str) -> str:
        if row.get(key) is None:
            return "—"
        return f"{row[key]:.1f} [{row[key + '_lo']:.1f}, {row[key + '_hi']:.1f}]"

    for row in scores:
        lines.append(
            f"| {row['method']} | {cell(row, 'DetP')} | {cell(row, 'DetR')} | {cell(row, 'FalseStops')} | "
            f"{row['Fired']} | {row['TrulySeen']} | {row['N']} |"
        )
    lines.append("")
    return "\n".join(lines)


def evaluate_perception(
    options: PerceptionEvalOptions,
    command: str = "imaginenav perception evaluate",
    trajectory_scores: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Measure, write ``options.out``; returns the result (the CLI prints it as its last line).
    ``trajectory_scores``: :func:`imaginenav.eval.perception.trajectory_detection` of
    ``options.trajectories`` (the evaluation's results are read a layer above this one)."""
    from imaginenav.perception.checkpoint import checkpoint_paths, default_checkpoint_path
    from imaginenav.perception.segmenter import Segmenter
    from imaginenav.perception.trainer import category_lut
    from imaginenav.perception.views import load_view_set
    from imaginenav.world.categories import GOAL_CATEGORIES_HM3D

    if not options.test_views:
        raise PerceptionEvalError(
            "perception evaluate needs --test-views FOLDER (made by `imaginenav perception make-views --split test --poses path=1`)"
        )
    checkpoint = options.checkpoint or str(default_checkpoint_path())
    segmenter = Segmenter.from_checkpoint(checkpoint)
    class_names = segmenter.class_names
    goal = [c for c in GOAL_CATEGORIES_HM3D if c in class_names]
    test = load_view_set(options.test_views)
    categories = {str(k): int(v) for k, v in test["manifest"]["categories"].items()}
    lut = category_lut(categories, class_names)
    confusion = _score_block(segmenter, test["rgb"], lut[test["category"]], test["depth"] if segmenter.model.use_depth else None)
    scores = class_scores(confusion, class_names)
    result: dict[str, Any] = {
        "miou_test": mean_iou(confusion, class_names, goal),
        "miou_test_all": mean_iou(confusion, class_names, class_names[1:]),
        "per_category": {name: scores[name] for name in class_names[1:]},
        "test_views": int(len(test["rgb"])),
        "test_houses": test["manifest"]["scene_ids"],
        "miou_imagined_warp": None,
        "miou_imagined_oracle": None,
        "imagined_views": 0,
    }
    if options.imagined > 0:
        if segmenter.model.use_depth:
            log.warning("imagined views are scored from RGB only; this model takes depth: skipped")
        else:
            dataset = options.dataset or test["manifest"]["dataset"]
            pairs = imagined_pairs(
                dataset, options.split, options.imagined, resolution=int(test["rgb"].shape[1]), houses=options.houses,
                seed=options.seed, progress=options.progress,
            )  # fmt: skip
            truth = lut[pairs["true_category"]]
            warp_confusion = _score_block(segmenter, pairs["warp_rgb"], truth, None)
            true_confusion = _score_block(segmenter, pairs["true_rgb"], truth, None)
            result["miou_imagined_warp"] = mean_iou(warp_confusion, class_names, goal)
            result["miou_imagined_oracle"] = mean_iou(true_confusion, class_names, goal)
            result["imagined_views"] = int(len(truth))
            result["imagined_per_goal_iou"] = {
                c: {
                    "warp": class_scores(warp_confusion, class_names)[c]["iou"],
                    "oracle": class_scores(true_confusion, class_names)[c]["iou"],
                }
                for c in goal
            }
    result["ms_per_view"] = {
        "batch1_threads1": time_segmenter(segmenter, 1, 1, options.timing_repeats),
        "batch6_threads2": time_segmenter(segmenter, 6, 2, options.timing_repeats),
    }
    if options.trajectories:
        if trajectory_scores is None:
            raise PerceptionEvalError(
                "trajectories given without their scores: pass imaginenav.eval.perception.trajectory_detection(path)"
            )
        result.update(trajectory_scores)
    result["loadavg"] = " ".join(Path("/proc/loadavg").read_text().split()[:3]) if Path("/proc/loadavg").is_file() else None
    weights, _ = checkpoint_paths(checkpoint)
    result["checkpoint"] = str(weights)
    result["checkpoint_mb"] = round(weights.stat().st_size / 1e6, 2)
    result["checkpoint_config"] = {k: segmenter.config.get(k) for k in ("architecture", "input_size", "use_depth", "dtype")}
    out = Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, _markdown(result, class_names, goal, command))
    result["report"] = str(out)
    return result
