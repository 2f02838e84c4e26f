"""How good are Where2Imagine's proposals? The held-out loss, and the paper's appendix A.2 comparison.

* :func:`held_out_loss`: a checkpoint's loss on a pairs dataset's held-out split (houses it was not
  trained on), through ``trainer.evaluate_loss``, next to the loss of always predicting the training
  mean (``trainer.mean_predictor_loss``; 1.0 in normalised MSE when val looks like train), and the
  mean distance it proposes from those views next to the mean distance the people walked.
* :func:`compare_proposers`: appendix A.2 / figure 7. From ``num_poses`` random navigable poses in
  the split's houses (held-out houses: use a split the model was not trained on), the six-view
  panorama (60 degree steps) is rendered, and each proposer gives one pose per view:

  - ``where2imagine``: the checkpoint's raw predictions;
  - ``uniform 2 m``: 2 m straight along each view (the paper's r = 2.0 m sampling);
  - both again with the proposers' depth pull-back (``+ pull-back``), as the agent uses them.

  For each: the fraction of proposals on navigable ground (``NavGrid.is_navigable`` at the proposed
  world position: the evaluation may use the layout), the mean proposal distance (over all views,
  and over the *open* views: those the paper's depth filter keeps, mean normalised depth >= 0.3; a
  view of a wall a metre away has no 1.5 m step to propose, and the training data has no such
  views), and the area
  newly seen from them. *Seen* cells are navigable grid cells visible in a view: each cell centre
  (on the floor) is projected into the camera and counts when it lies in the image, within the depth
  sensor's range, and not behind the surface the depth image shows at that pixel (depth >= the
  cell's depth less a small tolerance) -- the depth image back-projected onto the grid, without the
  holes that splatting pixels leaves far away. *New area* of a proposal is the area of cells seen
  from the view rendered at the proposal (heading = view heading + theta) that none of the current
  six views saw; a proposal off the navigable ground counts 0 (the agent cannot stand there, and a
  camera inside a wall sees through it). It is reported per proposal (mean) and per pose (union of
  the six).

  The table comes back as markdown; :func:`draw_figure7` draws figure 7: proposals over the
  top-down map (current pose: star; Where2Imagine: red crosses, numbered by view; uniform: blue)
  with a strip of the first-person views at the proposals below.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from imaginenav.core.errors import InputError
from imaginenav.core.files import atomic_write_text
from imaginenav.core.geometry import RelativePose, apply_relative_pose, camera_to_world
from imaginenav.core.types import View

__all__ = [
    "EvaluationError",
    "held_out_loss",
    "visible_cells",
    "compare_proposers",
    "proposers_table",
    "draw_figure7",
    "PROPOSER_NAMES",
]

log = logging.getLogger(__name__)

PROPOSER_NAMES = ("where2imagine", "uniform 2 m", "where2imagine + pull-back", "uniform 2 m + pull-back")


class EvaluationError(InputError, RuntimeError):
    """Inputs the evaluation cannot use (no checkpoint, no houses, an empty split)."""


# ---------------------------------------------------------------------------------------------------
# Held-out loss
# ---------------------------------------------------------------------------------------------------


def held_out_loss(
    checkpoint: str | os.PathLike,
    data_dir: str | os.PathLike,
    split: str = "val",
    *,
    batch_size: int = 256,
    loss: str | None = None,
) -> dict[str, Any]:
    """The checkpoint's loss on ``split`` of a pairs dataset, and the mean predictor's (normalised units)."""
    from imaginenav.training.dataset import PairShards
    from imaginenav.training.trainer import evaluate_loss, mean_predictor_loss
    from imaginenav.where2imagine.checkpoint import load_checkpoint

    model, config = load_checkpoint(checkpoint)
    kind = loss or (config.get("extra") or {}).get("loss") or "mse"
    data = PairShards(data_dir, split)
    if len(data) == 0:
        raise EvaluationError(f"split {split!r} of {data_dir} has no pairs")
    value, predicted = evaluate_loss(model, data, loss=kind, batch_size=batch_size, return_predictions=True)
    baseline = mean_predictor_loss(data.targets, model.target_mean.numpy(), model.target_std.numpy(), kind)
    # How far the model sends the agent from the people's own views, next to how far they went.
    targets = np.asarray(data.targets)
    return {
        "loss": float(value),
        "mean_predictor_loss": float(baseline),
        "mean_predicted_distance": float(np.hypot(predicted[:, 0], predicted[:, 1]).mean()),
        "mean_target_distance": float(np.hypot(targets[:, 0], targets[:, 1]).mean()),
        "loss_kind": kind,
        "pairs": len(data),
        "split": split,
        "checkpoint_T": config.get("T"),
        "data_T": data.T,
    }


# ---------------------------------------------------------------------------------------------------
# Visibility on the grid
# ---------------------------------------------------------------------------------------------------


def visible_cells(
    view: View, cell_points: np.ndarray, *, tolerance: float = 0.05, relative_tolerance: float = 0.02
) -> np.ndarray:
    """Which of the (N, 3) world floor points ``view`` sees (in the image, in range, not occluded)."""
    c2w = np.asarray(view.camera_to_world, dtype=np.float64)
    w2c = np.linalg.inv(c2w)
    pts = np.asarray(cell_points, dtype=np.float64).reshape(-1, 3)
    cam = pts @ w2c[:3, :3].T + w2c[:3, 3]
    z = -cam[:, 2]  # the camera looks down -z; z-depth as habitat's depth sensor
    intr = view.intrinsics
    depth = np.asarray(view.depth, dtype=np.float32)
    depth = depth.reshape(depth.shape[:2])
    rows, cols = depth.shape
    out = np.zeros(len(pts), dtype=bool)
    front = z > 1e-3
    if not front.any():
        return out
    u = intr.fx * cam[front, 0] / z[front] + intr.cx
    v = -intr.fy * cam[front, 1] / z[front] + intr.cy
    # The depth map may be at another resolution than the intrinsics.
    col = np.floor(u * cols / intr.width).astype(np.int64)
    row = np.floor(v * rows / intr.height).astype(np.int64)
    inside = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
    zf = z[front]
    max_depth = float(view.depth_range[1])
    ok = inside & (zf <= max_depth)
    idx = np.flatnonzero(front)[ok]
    surface = depth[row[ok], col[ok]]
    out[idx] = surface >= zf[ok] - (tolerance + relative_tolerance * zf[ok])
    return out


# ---------------------------------------------------------------------------------------------------
# The comparison
# ---------------------------------------------------------------------------------------------------


@dataclass
class _Tally:
    """Running sums of one proposer."""

    proposals: int = 0
    navigable: int = 0
    distance: float = 0.0
    open_proposals: int = 0
    open_distance: float = 0.0
    new_area: float = 0.0
    new_area_navigable: float = 0.0
    union_area: float = 0.0
    poses: int = 0
    pulled_back: int = 0

    def row(self, name: str) -> dict[str, Any]:
        n = max(self.proposals, 1)
        return {
            "proposer": name,
            "poses": self.poses,
            "proposals": self.proposals,
            "navigable_fraction": self.navigable / n,
            "mean_distance": self.distance / n,
            "mean_distance_open_views": self.open_distance / max(self.open_proposals, 1),
            "open_view_fraction": self.open_proposals / n,
            "new_area_per_proposal": self.new_area / n,
            "new_area_per_navigable_proposal": self.new_area_navigable / max(self.navigable, 1),
            "new_area_per_pose": self.union_area / max(self.poses, 1),
            "pulled_back_fraction": self.pulled_back / n,
        }


@dataclass
class _PoseRecord:
    """What the figure needs of one pose."""

    scene_id: str
    scene: Any
    """The house (``world.scene.Scene``), for the top-down map."""
    position: np.ndarray
    yaw: float
    proposals: dict[str, list[tuple[np.ndarray, float, bool]]] = field(default_factory=dict)
    """proposer -> [(world position, world heading, navigable)] per view."""
    views: dict[str, list[View]] = field(default_factory=dict)
    """proposer -> the views rendered at its proposals."""


def _make_proposers(checkpoint: str | os.PathLike, threads: int | None) -> dict[str, Any]:
    from imaginenav.proposers.uniform import UniformProposer
    from imaginenav.proposers.where2imagine import Where2ImagineProposer

    weights = Path(checkpoint)
    if not weights.suffix:
        weights = weights.with_name(weights.name + ".safetensors")
    if not weights.is_file():
        raise EvaluationError(f"Where2Imagine checkpoint not found: {weights}")
    return {
        "where2imagine": Where2ImagineProposer(weights, threads=threads, pull_back=False),
        "uniform 2 m": UniformProposer(2.0, pull_back=False),
        "where2imagine + pull-back": Where2ImagineProposer(weights, threads=threads, pull_back=True),
        "uniform 2 m + pull-back": UniformProposer(2.0, pull_back=True),
    }


def compare_proposers(
    dataset_root: str | os.PathLike,
    split: str,
    checkpoint: str | os.PathLike,
    *,
    num_poses: int = 50,
    seed: int = 0,
    out_dir: str | os.PathLike | None = None,
    num_figures: int = 3,
    sensor_size: int = 256,
    threads: int | None = None,
    progress: bool = False,
    open_view_depth: float = 0.3,
) -> dict[str, Any]:
    """Where2Imagine vs uniform 2 m proposals from random poses of ``split``'s houses (module docstring).

    ``open_view_depth``: views whose mean normalised depth is at least this are *open* (the ones the
    paper's depth filter keeps for training, ``dataset.PairFilters``); the mean proposal distance is
    reported over all views and over the open ones.

    Returns ``{"rows": [...], "table": markdown, "figures": [...], ...}``; with ``out_dir`` also
    writes ``proposers.md``, ``proposers.json`` and ``figure7_<k>.png`` for the first ``num_figures``
    poses.
    """
    from tqdm.auto import tqdm

    from imaginenav.proposers.common import to_body_frame
    from imaginenav.training.dataset import depth_score
    from imaginenav.world.config import SensorConfig, SimConfig
    from imaginenav.world.episodes import read_dataset
    from imaginenav.world.world import SceneCache

    if num_poses < 1:
        raise EvaluationError(f"num_poses must be at least 1, got {num_poses}")
    proposers = _make_proposers(checkpoint, threads)
    dataset = read_dataset(dataset_root, split)
    scene_ids = dataset.scene_ids()
    if not scene_ids:
        raise EvaluationError(f"split {split!r} of {dataset_root} has no houses")
    sensor = SensorConfig(width=int(sensor_size), height=int(sensor_size), rig_headings_deg=SensorConfig.panorama_headings(6))
    sim = SimConfig(sensor=sensor)
    headings = list(sensor.rig_headings)
    camera_height = sensor.camera_height
    cache = SceneCache(Path(dataset_root), sim, capacity=1)
    rng = np.random.default_rng(seed)
    tallies = {name: _Tally() for name in proposers}
    records: list[_PoseRecord] = []
    # Poses go house by house (each house loaded once), the houses taking turns in the count.
    per_scene = [num_poses // len(scene_ids) + (1 if i < num_poses % len(scene_ids) else 0) for i in range(len(scene_ids))]
    bar = tqdm(total=num_poses, desc="proposals", unit="pose", disable=not progress)
    # The pull-back logs every waypoint it moves at INFO; hundreds here say nothing the table does not.
    pull_back_log = logging.getLogger("imaginenav.proposers.common")
    pull_back_level = pull_back_log.level
    pull_back_log.setLevel(max(pull_back_level, logging.WARNING))
    try:
        for scene_id, count in zip(scene_ids, per_scene):
            if count == 0:
                continue
            scene = cache.get(scene_id)
            grid = scene.grid
            cells = np.argwhere(grid.navigable)
            cell_points = grid.cell_to_world(cells)
            cell_area = grid.cell**2
            for _ in range(count):
                position = grid.sample_navigable_point(rng)
                yaw = float(rng.uniform(-math.pi, math.pi))
                poses = [camera_to_world(position, yaw + h, 0.0, camera_height) for h in headings]
                views = scene.renderer.render(poses, heading_offsets=headings)
                seen_now = np.zeros(len(cells), dtype=bool)
                for view in views:
                    seen_now |= visible_cells(view, cell_points)
                # The same views go to every proposer: which are open is decided once.
                open_views = [depth_score(view.depth, view.depth_range) >= open_view_depth for view in views]
                record = _PoseRecord(scene_id=scene_id, scene=scene.scene, position=position, yaw=yaw)
                for name, proposer in proposers.items():
                    proposals = proposer.propose(views)
                    relative = [p.pose for p in proposals]
                    pulled = [p.pulled_back for p in proposals]
                    tally = tallies[name]
                    tally.poses += 1
                    union = np.zeros(len(cells), dtype=bool)
                    targets, target_views = [], []
                    camera_poses = []
                    for view, rel, is_open in zip(views, relative, open_views):
                        body = to_body_frame(view, rel)
                        world, heading = apply_relative_pose(position, yaw, body)
                        world = np.array([world[0], grid.floor_y, world[2]])
                        navigable = bool(grid.is_navigable(world))
                        targets.append((world, float(heading), navigable))
                        camera_poses.append(camera_to_world(world, heading, 0.0, camera_height))
                        tally.proposals += 1
                        tally.navigable += int(navigable)
                        distance = float(RelativePose(rel.dx, rel.dy).distance)
                        tally.distance += distance
                        if is_open:
                            tally.open_proposals += 1
                            tally.open_distance += distance
                    tally.pulled_back += int(sum(bool(p) for p in pulled))
                    target_views = scene.renderer.render(camera_poses)
                    for (_world, _heading, navigable), target_view in zip(targets, target_views):
                        if not navigable:
                            continue
                        new = visible_cells(target_view, cell_points) & ~seen_now
                        area = float(new.sum()) * cell_area
                        tally.new_area += area
                        tally.new_area_navigable += area
                        union |= new
                    tally.union_area += float(union.sum()) * cell_area
                    record.proposals[name] = targets
                    if len(records) < num_figures:
                        record.views[name] = target_views
                if len(records) < num_figures:
                    records.append(record)
                bar.update(1)
    finally:
        pull_back_log.setLevel(pull_back_level)
        bar.close()
        cache.close()

    rows = [tallies[name].row(name) for name in proposers]
    table = proposers_table(rows)
    result: dict[str, Any] = {
        "split": split,
        "dataset_root": str(dataset_root),
        "checkpoint": str(checkpoint),
        "num_poses": int(num_poses),
        "seed": int(seed),
        "sensor_size": int(sensor_size),
        "rows": rows,
        "table": table,
        "figures": [],
    }
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        for k, record in enumerate(records):
            path = draw_figure7(record.scene, record, out / f"figure7_{k}.png")
            result["figures"].append(str(path))
        atomic_write_text(out / "proposers.md", table + "\n")
        atomic_write_text(out / "proposers.json", json.dumps({k: v for k, v in result.items() if k != "table"}, indent=2) + "\n")
    log.info(
        "proposals compared over %d poses of %s: navigable %s",
        num_poses,
        split,
        ", ".join(f"{r['proposer']} {r['navigable_fraction']:.2f}" for r in rows),
    )
    return result


def proposers_table(rows: Sequence[dict[str, Any]]) -> str:
    """The comparison as a markdown table."""
    lines = [
        "| proposer | proposals | navigable | mean distance (m) | mean distance, open views (m) | new area / proposal (m²) | new area / navigable proposal (m²) | new area / pose (m², 6 views) | pulled back |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['proposer']} | {r['proposals']} | {r['navigable_fraction']:.2f} | {r['mean_distance']:.2f} | "
            f"{r['mean_distance_open_views']:.2f} | "
            f"{r['new_area_per_proposal']:.2f} | {r['new_area_per_navigable_proposal']:.2f} | {r['new_area_per_pose']:.2f} | "
            f"{r['pulled_back_fraction']:.2f} |"
        )
    return "\n".join(lines)


def draw_figure7(
    scene: Any, record: _PoseRecord, path: str | os.PathLike, *, learned: str = "where2imagine", uniform: str = "uniform 2 m"
) -> Path:
    """The paper's figure 7 for one pose: proposals over the top-down map and their first-person views.

    The map is ``world.topdown.draw_topdown``'s: the current pose is its start star, the learned
    proposals its (numbered, red) waypoints, the uniform ones a (blue) point set.
    """
    import tempfile

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.image import imread

    from imaginenav.world.topdown import draw_topdown

    path = Path(path)
    learned_xz = np.array([[p[0], p[2]] for p, _, _ in record.proposals.get(learned, [])]).reshape(-1, 2)
    uniform_xz = np.array([[p[0], p[2]] for p, _, _ in record.proposals.get(uniform, [])]).reshape(-1, 2)
    with tempfile.TemporaryDirectory() as tmp:
        map_path = draw_topdown(
            scene,
            Path(tmp) / "map.png",
            start=record.position,
            waypoints=learned_xz,
            view_points={"uniform 2 m (blue)": uniform_xz},
            title=f"{record.scene_id}: Where2Imagine (red, numbered by view) vs uniform 2 m (blue)",
        )
        top = imread(str(map_path))
    strips = [(name, record.views.get(name, [])) for name in (learned, uniform)]
    columns = max(1, max(len(v) for _, v in strips))
    fig_w = 12.0
    map_h = fig_w * top.shape[0] / top.shape[1]
    strip_h = fig_w / columns * 1.15
    fig = Figure(figsize=(fig_w, map_h + 2 * strip_h))
    FigureCanvasAgg(fig)
    total = map_h + 2 * strip_h
    ax = fig.add_axes((0.0, 2 * strip_h / total, 1.0, map_h / total))
    ax.imshow(top)
    ax.axis("off")
    for r, (name, views) in enumerate(strips):
        targets = record.proposals.get(name, [])
        for c, view in enumerate(views):
            sub = fig.add_axes((c / columns, (1 - r) * strip_h / total, 1.0 / columns, strip_h / total * 0.87))
            sub.imshow(view.rgb)
            sub.set_xticks([])
            sub.set_yticks([])
            ok = targets[c][2] if c < len(targets) else True
            color = "#d62728" if name == learned else "#1f77b4"
            for spine in sub.spines.values():
                spine.set_edgecolor(color)
                spine.set_linewidth(2.0)
            sub.set_title(f"{name} {c}" + ("" if ok else " (off the floor)"), fontsize=7, color=color, pad=2)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path
