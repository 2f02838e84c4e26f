"""View sets for the segmentation model: views rendered in a dataset's houses, in resumable shards.

``build_view_set(ViewSetConfig(dataset=..., split="train", views=20000, out=...))`` renders
``views`` views spread evenly over the split's houses (read from the folder ``imaginenav world
make`` wrote), in shards of ``shard_size`` views of one house each
(``<out>/shard_00000.npz``: ``rgb`` (N, R, R, 3) uint8, ``depth`` (N, R, R) float16 metres,
``category`` (N, R, R) uint8 ids of the houses' category table, ``camera_to_world`` (N, 4, 4),
``kind`` (N,) the pose kind's index in :data:`POSE_KINDS`), each written atomically: running the
same command again renders only the shards not yet written. ``<out>/manifest.json`` records the
config, the category table and the shard plan; a folder made with another config is refused.

Pose kinds (``ViewSetConfig.poses`` gives their mix; each is at camera height unless tilted):

* ``path``: a point along the shortest path between two random navigable points, looking along
  it (heading noise 15°), level: the views an agent sees driving (the evaluation's set is all
  ``path``);
* ``random``: a random navigable point and heading, the camera tilted by up to ±30°;
* ``closeup``: 0.6–1.6 m from an object, looking at its centre (tilted toward it);
* ``far``: looking at an object 3–8 m away, level.
"""

from __future__ import annotations

import io
import json
import logging
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from imaginenav.core.errors import InputError
from imaginenav.core.files import atomic_write_bytes, atomic_write_text
from imaginenav.core.geometry import camera_to_world

__all__ = [
    "POSE_KINDS",
    "ViewSetConfig",
    "ViewSetError",
    "build_view_set",
    "load_view_set",
    "parse_pose_mix",
    "house_scene_ids",
]

log = logging.getLogger(__name__)

POSE_KINDS: tuple[str, ...] = ("path", "random", "closeup", "far")
VIEW_SET_FORMAT = "imaginenav.perception.views/v1"
_MAX_TILT = math.radians(30.0)


class ViewSetError(InputError, ValueError):
    """A view-set folder or config that cannot be used (another config's shards, no houses)."""


@dataclass
class ViewSetConfig:
    """What ``imaginenav perception make-views`` renders."""

    dataset: str | None = None
    """Dataset folder made by ``imaginenav world make`` (required)."""
    split: str = "train"
    """The split whose houses are rendered (train for training, val for selection, test to report)."""
    out: str | None = None
    """Output folder of the shards (required)."""
    views: int = 2000
    """Number of views, spread evenly over the houses."""
    houses: int | None = None
    """Use only the split's first this many houses (None: all)."""
    resolution: int = 128
    """Image width and height, pixels."""
    shard_size: int = 200
    """Views per shard file (one house each)."""
    poses: str = "path=0.4,random=0.2,closeup=0.25,far=0.15"
    """Mix of pose kinds (path, random, closeup, far), comma-separated name=weight; 'path=1' for an
    evaluation set along shortest paths at camera height."""
    seed: int = 0
    """Seed of the poses (each shard's generator is seeded by (seed, shard index))."""
    progress: bool | None = None
    """tqdm progress bar (None: only on a terminal)."""
    workers: int = 1
    """Processes rendering shards in parallel (each shard's views are the same whatever the count)."""

    def fingerprint(self) -> dict[str, Any]:
        """The fields that decide the views (not where they go, the bar or the worker count)."""
        data = asdict(self)
        for key in ("out", "progress", "dataset", "workers"):
            data.pop(key)
        return data


def parse_pose_mix(text: str) -> dict[str, float]:
    """``"path=0.4,random=0.6"`` -> normalised weights per pose kind (unknown kinds refused)."""
    weights: dict[str, float] = {}
    for part in (p.strip() for p in text.split(",") if p.strip()):
        name, _, value = part.partition("=")
        name = name.strip()
        if name not in POSE_KINDS:
            raise ViewSetError(f"unknown pose kind {name!r} in poses={text!r}; kinds: {', '.join(POSE_KINDS)}")
        try:
            weights[name] = float(value) if value else 1.0
        except ValueError:
            raise ViewSetError(f"pose weight of {name!r} is not a number in poses={text!r}") from None
        if weights[name] < 0:
            raise ViewSetError(f"pose weight of {name!r} is negative in poses={text!r}")
    total = sum(weights.values())
    if total <= 0:
        raise ViewSetError(f"poses={text!r} gives no pose kind a positive weight")
    return {k: w / total for k, w in weights.items()}


def house_scene_ids(dataset: str | os.PathLike, split: str) -> list[str]:
    """The scene ids of a split's houses, from its manifest (in the order ``world make`` made them)."""
    from imaginenav.world.dataset import read_manifest

    manifest = read_manifest(dataset, split)
    if manifest is None or not manifest.get("per_house"):
        raise ViewSetError(
            f"{Path(dataset) / split / 'manifest.json'} is missing or lists no houses (make it with `imaginenav world make`)"
        )
    return [str(h["scene_id"]) for h in manifest["per_house"]]


def _shard_plan(config: ViewSetConfig, num_houses: int) -> list[tuple[int, int]]:
    """(house index, views) of each shard, in order."""
    per_house = [config.views // num_houses + (1 if h < config.views % num_houses else 0) for h in range(num_houses)]
    plan = []
    for house, count in enumerate(per_house):
        while count > 0:
            take = min(config.shard_size, count)
            plan.append((house, take))
            count -= take
    return plan


def _check_config(config: ViewSetConfig) -> tuple[Path, Path]:
    if not config.dataset:
        raise ViewSetError("make-views needs --dataset DIR (a folder made by `imaginenav world make`)")
    if not config.out:
        raise ViewSetError("make-views needs --out FOLDER")
    if config.views < 1 or config.shard_size < 1:
        raise ViewSetError(f"views and shard_size must be >= 1, got {config.views} and {config.shard_size}")
    if config.resolution < 16:
        raise ViewSetError(f"resolution must be >= 16, got {config.resolution}")
    if config.houses is not None and config.houses < 1:
        raise ViewSetError(f"houses must be >= 1 or None, got {config.houses}")
    if config.workers < 1:
        raise ViewSetError(f"workers must be >= 1, got {config.workers}")
    parse_pose_mix(config.poses)
    return Path(config.dataset), Path(config.out)


def _yaw_towards(dx: float, dz: float) -> float:
    """The camera yaw looking along the world direction (dx, dz) (yaw 0 looks down -z)."""
    return math.atan2(-dx, -dz)


class _PoseSampler:
    """Camera-to-world matrices of one house, by pose kind."""

    def __init__(self, scene: Any, grid: Any, camera_height: float, rng: np.random.Generator) -> None:
        self.scene, self.grid, self.camera_height, self.rng = scene, grid, camera_height, rng
        self.objects = [o for o in scene.objects if o.category in scene.categories]
        self._paths: list[np.ndarray] = []

    _VIEWS_PER_PATH = 8
    """A shortest path in a large house takes seconds to find: each gives about this many views."""

    def sample(self, kind: str) -> np.ndarray:
        for _ in range(20):
            pose = getattr(self, f"_{kind}")()
            if pose is not None:
                return pose
        return self._random()

    def _level(self, position: np.ndarray, yaw: float, pitch: float = 0.0) -> np.ndarray:
        return camera_to_world(position, yaw, pitch, self.camera_height)

    def _random(self) -> np.ndarray:
        point = self.grid.sample_navigable_point(self.rng)
        return self._level(point, self.rng.uniform(-math.pi, math.pi), self.rng.uniform(-_MAX_TILT, _MAX_TILT))

    def _path(self) -> np.ndarray | None:
        if not self._paths or self.rng.random() < 1.0 / self._VIEWS_PER_PATH:
            a, b = self.grid.sample_navigable_point(self.rng), self.grid.sample_navigable_point(self.rng)
            found = self.grid.shortest_path(a, b)
            if len(found) < 2 or np.hypot(*np.diff(found[:, [0, 2]], axis=0).T).sum() < 0.5:
                return None
            self._paths.append(found)
        path = self._paths[int(self.rng.integers(len(self._paths)))]
        steps = np.diff(path, axis=0)
        lengths = np.hypot(steps[:, 0], steps[:, 2])
        at = self.rng.uniform(0.0, lengths.sum())
        k = int(min(np.searchsorted(np.cumsum(lengths), at), len(lengths) - 1))
        before = at - (np.cumsum(lengths)[k] - lengths[k])
        point = path[k] + steps[k] * (before / max(lengths[k], 1e-9))
        yaw = _yaw_towards(steps[k, 0], steps[k, 2]) + self.rng.normal(0.0, math.radians(15.0))
        return self._level(point, yaw)

    def _towards_object(self, near: float, far: float, tilt: bool) -> np.ndarray | None:
        if not self.objects:
            return None
        obj = self.objects[int(self.rng.integers(len(self.objects)))]
        centre = np.asarray(obj.center, float)
        reach = 0.5 * math.hypot(obj.size[0], obj.size[2])
        distance = reach + self.rng.uniform(near, far)
        angle = self.rng.uniform(-math.pi, math.pi)
        point = np.array([centre[0] + distance * math.cos(angle), 0.0, centre[2] + distance * math.sin(angle)])
        if not self.grid.is_navigable(point):
            return None
        point = self.grid.snap(point)
        dx, dz = centre[0] - point[0], centre[2] - point[2]
        pitch = 0.0
        if tilt:
            drop = centre[1] - (point[1] + self.camera_height)
            pitch = float(np.clip(math.atan2(drop, math.hypot(dx, dz)), -_MAX_TILT, _MAX_TILT))
        yaw = _yaw_towards(dx, dz) + self.rng.normal(0.0, math.radians(8.0))
        return self._level(point, yaw, pitch)

    def _closeup(self) -> np.ndarray | None:
        return self._towards_object(0.6, 1.6, tilt=True)

    def _far(self) -> np.ndarray | None:
        return self._towards_object(3.0, 8.0, tilt=False)


def _render_shard(
    config: ViewSetConfig, dataset: Path, scene_id: str, index: int, count: int, cache: dict[str, Any]
) -> dict[str, np.ndarray]:
    from imaginenav.world.config import SensorConfig, SimConfig
    from imaginenav.world.io import load_scene
    from imaginenav.world.lighting import Lighting
    from imaginenav.world.navgrid import NavGrid
    from imaginenav.world.render import Renderer

    if cache.get("scene_id") != scene_id:
        if cache.get("renderer") is not None:
            cache["renderer"].close()
        scene = load_scene(dataset / "scenes" / f"{scene_id}.glb")
        sim = SimConfig(sensor=SensorConfig(width=config.resolution, height=config.resolution))
        grid = NavGrid.from_scene(scene, cell=sim.grid_cell, agent_radius=sim.agent_radius, agent_height=sim.agent_height)
        renderer = Renderer(scene.mesh, sim.sensor, lighting=Lighting.from_meta(scene.meta))
        cache.update(scene_id=scene_id, scene=scene, grid=grid, renderer=renderer, sim=sim)
    rng = np.random.default_rng([config.seed, index])
    mix = parse_pose_mix(config.poses)
    names = list(mix)
    kinds = rng.choice(len(names), size=count, p=[mix[n] for n in names])
    sampler = _PoseSampler(cache["scene"], cache["grid"], cache["sim"].sensor.camera_height, rng)
    poses = [sampler.sample(names[k]) for k in kinds]
    views = cache["renderer"].render(poses)
    return {
        "rgb": np.stack([v.rgb for v in views]).astype(np.uint8),
        "depth": np.stack([v.depth for v in views]).astype(np.float16),
        "category": np.stack([v.category for v in views]).astype(np.uint8),
        "camera_to_world": np.stack(poses).astype(np.float32),
        "kind": np.array([POSE_KINDS.index(names[k]) for k in kinds], dtype=np.int8),
        "scene_id": np.array(scene_id),
    }


def _shard_path(out: Path, index: int) -> Path:
    return out / f"shard_{index:05d}.npz"


_WORKER_CACHE: dict[str, Any] = {}
"""This process's open house and renderer (kept between the shards of one house)."""


def _close_cache(cache: dict[str, Any]) -> None:
    if cache.get("renderer") is not None:
        cache["renderer"].close()
    cache.clear()


def _init_worker() -> None:
    import atexit

    atexit.register(_close_cache, _WORKER_CACHE)


def _write_shard(config: ViewSetConfig, dataset: Path, out: Path, task: tuple[int, str, int], cache: dict[str, Any]) -> int:
    """Render shard ``task`` = (index, scene id, views) and write it atomically; returns its view count."""
    index, scene_id, count = task
    arrays = _render_shard(config, dataset, scene_id, index, count, cache)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)  # type: ignore[arg-type]  # numpy's stub types allow_pickle among the kwargs
    atomic_write_bytes(_shard_path(out, index), buffer.getvalue())
    return count


def _write_shard_job(job: tuple[ViewSetConfig, Path, Path, tuple[int, str, int]]) -> int:
    config, dataset, out, task = job
    return _write_shard(config, dataset, out, task, _WORKER_CACHE)


def build_view_set(config: ViewSetConfig) -> dict[str, Any]:
    """Render the shards of ``config`` not yet in its folder; returns the folder's manifest."""
    from tqdm.auto import tqdm

    from imaginenav.world.categories import CATEGORIES

    dataset, out = _check_config(config)
    scene_ids = house_scene_ids(dataset, config.split)
    if config.houses is not None:
        scene_ids = scene_ids[: config.houses]
    plan = _shard_plan(config, len(scene_ids))
    manifest = {
        "format": VIEW_SET_FORMAT,
        "config": config.fingerprint(),
        "dataset": str(dataset),
        "categories": dict(CATEGORIES),
        "scene_ids": scene_ids,
        "shards": [{"file": _shard_path(out, i).name, "scene_id": scene_ids[h], "views": n} for i, (h, n) in enumerate(plan)],
    }
    manifest_path = out / "manifest.json"
    if manifest_path.is_file():
        old = json.loads(manifest_path.read_text(encoding="utf-8"))
        if old.get("config") != manifest["config"] or old.get("scene_ids") != scene_ids:
            raise ViewSetError(
                f"{out} holds a view set made with another config ({old.get('config')}); use another --out or delete it"
            )
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(manifest_path, json.dumps(manifest, indent=2) + "\n")
    done = sum(n for i, (_, n) in enumerate(plan) if _shard_path(out, i).is_file())
    todo = [(i, scene_ids[house], count) for i, (house, count) in enumerate(plan) if not _shard_path(out, i).is_file()]
    with tqdm(
        total=config.views,
        initial=done,
        desc=f"views {config.split}",
        unit="view",
        disable=None if config.progress is None else not config.progress,
    ) as bar:
        if config.workers == 1 or len(todo) <= 1:
            try:
                for task in todo:
                    bar.update(_write_shard(config, dataset, out, task, _WORKER_CACHE))
            finally:
                _close_cache(_WORKER_CACHE)
        else:
            import multiprocessing

            # Shards come in house order; a chunk of them goes to one worker, so a house loads once
            # per chunk. Spawned workers: each makes its own GL context.
            per_house = max(1, len(todo) // max(1, len({t[1] for t in todo})))
            ctx = multiprocessing.get_context("spawn")
            with ctx.Pool(min(config.workers, len(todo)), initializer=_init_worker) as pool:
                jobs = [(config, dataset, out, task) for task in todo]
                for count in pool.imap_unordered(_write_shard_job, jobs, chunksize=per_house):
                    bar.update(count)
    log.info("view set %s: %d views in %d shards", out, config.views, len(plan))
    return manifest


def load_view_set(folder: str | os.PathLike, limit: int | None = None) -> dict[str, Any]:
    """All shards of a complete view set, concatenated (``rgb``, ``depth`` float32, ``category``,
    ``camera_to_world``, ``kind``, ``scene_id`` per view), with its ``manifest``; ``limit``: the
    first this many views only."""
    folder = Path(folder)
    manifest_path = folder / "manifest.json"
    if not manifest_path.is_file():
        raise ViewSetError(f"{folder} is not a view set (no manifest.json; make it with `imaginenav perception make-views`)")
    try:
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ViewSetError(f"cannot read {manifest_path}: {exc}") from exc
    if manifest.get("format") != VIEW_SET_FORMAT:
        raise ViewSetError(f"{manifest_path} is not a view-set manifest (format {manifest.get('format')!r})")
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("rgb", "depth", "category", "camera_to_world", "kind", "scene_id")}
    total = 0
    for shard in manifest["shards"]:
        path = folder / shard["file"]
        if not path.is_file():
            raise ViewSetError(f"view set {folder} is incomplete: {shard['file']} is missing (run make-views again to finish it)")
        try:
            with np.load(path) as data:
                n = int(shard["views"])
                for key in ("rgb", "depth", "category", "camera_to_world", "kind"):
                    parts[key].append(data[key])
                parts["scene_id"].append(np.array([str(data["scene_id"])] * n))
        except (OSError, ValueError, KeyError) as exc:
            raise ViewSetError(f"cannot read view-set shard {path}: {exc}") from exc
        total += n
        if limit is not None and total >= limit:
            break
    out: dict[str, Any] = {k: np.concatenate(v) if v else np.zeros((0,)) for k, v in parts.items()}
    if limit is not None:
        out = {k: v[:limit] for k, v in out.items()}
    out["depth"] = out["depth"].astype(np.float32)
    out["manifest"] = manifest
    return out
