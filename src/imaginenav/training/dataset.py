"""Training pairs ``(I_t, P_{t+T})`` from demonstration trajectories, stored as npz shards.

Paper (section 3.2, appendix A.3): for every frame ``t`` of a human demonstration with ``t + T`` in
range, the image seen at ``t`` is labelled with the relative pose of frame ``t + T`` in the agent's
frame at ``t`` (``core.geometry.relative_pose``: ``dx`` right, ``dy`` forward, ``theta`` CCW).
``T = 11`` by default (the paper's best, table 3).

Filters (:class:`PairFilters`), applied in this order and each counted in the manifest:

1. ``pitched``: frame ``t`` was seen with the camera tilted (a LOOK_UP/LOOK_DOWN in the demo);
   the proposer always looks level, and the renderer renders level, so these frames are dropped.
2. ``theta``: ``|theta| <= max_abs_theta_deg`` (30 degrees): the paper keeps only pairs whose
   change of view the NVS model can follow.
3. ``static`` (optional, OFF by default to follow the paper's recipe): drop pairs where the agent
   moved less than ``min_distance`` metres (0.1 m is a good value). The number of such pairs is
   recorded either way (``static_pairs`` in the manifest counts).
4. ``depth``: the paper drops "images with a depth threshold of less than 0.3" (plain walls right
   in front) without naming a unit or statistic. Read here as: the view's depth normalised over the
   sensor's range, ``(d - min_depth) / (max_depth - min_depth)`` in ``[0, 1]``, summarised by its
   MEAN (``depth_statistic = "mean"`` or ``"median"``), below ``depth_threshold = 0.3`` drops the view.
   With habitat's 0.5-5.0 m sensor that is a mean depth under 1.85 m.

Images are rendered through ``render_fn(scene_id, position, yaw) -> View`` (any env adapter's
``PoseRenderer`` at one heading; :func:`render_fn_from_pose_renderers` adapts a per-scene factory,
:func:`builtin_render_fn` the built-in world's ``envs.builtin_render.BuiltinPoseRenderer``,
:func:`habitat_render_fn` a habitat env's world-frame renderer, switching scenes) and
resized with :func:`imaginenav.where2imagine.model.resize_rgb`. The split into train / val is BY
HOUSE (``world.episodes.scene_basename``), never by frame.

Layout of ``out_dir``::

    manifest.json                     how it was made: T, filters, sizes, source, seeds, counts
    build_state.json                  progress of an unfinished build (resume)
    train/shard_00000.npz ...         images uint8 (N,S,S,3), targets float32 (N,3), scene_ids,
    val/shard_00000.npz ...           episode_ids, frame_idx, depth_score, candidate_end

A build that stops part way keeps every finished shard; running it again with the same inputs
skips them and goes on from the next candidate.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import io
import json
import logging
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from torch.utils.data import Dataset

from imaginenav.core.errors import DatasetError
from imaginenav.core.files import atomic_write_bytes
from imaginenav.core.geometry import relative_pose
from imaginenav.core.provenance import git_revision
from imaginenav.core.types import View
from imaginenav.training.demos import Trajectory
from imaginenav.where2imagine.model import resize_rgb
from imaginenav.world.episode_schema import scene_basename

__all__ = [
    "DATASET_FORMAT",
    "PairsDatasetError",
    "PairFilters",
    "RenderFn",
    "pair_targets",
    "depth_score",
    "select_pairs",
    "assign_splits",
    "build_dataset",
    "write_shard",
    "write_pairs_dataset",
    "read_manifest",
    "render_fn_from_pose_renderers",
    "builtin_render_fn",
    "habitat_render_fn",
    "PairShards",
    "epoch_order",
]

log = logging.getLogger(__name__)

DATASET_FORMAT = "imaginenav.where2imagine.pairs/v1"
MANIFEST_NAME = "manifest.json"
STATE_NAME = "build_state.json"

RenderFn = Callable[[str, np.ndarray, float], View]
"""``render(scene_id, position, yaw) -> View``: the level camera at ``position`` (floor point) facing ``yaw``."""


class PairsDatasetError(DatasetError, RuntimeError):
    """A pairs dataset that is missing, inconsistent, or built from other inputs."""


@dataclass(frozen=True)
class PairFilters:
    """Which ``(I_t, P_{t+T})`` pairs to keep (see the module docstring for the reading of each)."""

    depth_statistic: str = "mean"
    """Statistic of the view's normalised depth: ``"mean"`` or ``"median"``."""
    depth_threshold: float | None = 0.3
    """Drop a view whose normalised depth statistic is below this; None: no depth filter."""
    max_abs_theta_deg: float | None = 30.0
    """Keep pairs with ``|theta| <=`` this many degrees; None: no heading filter."""
    min_distance: float | None = None
    """Drop pairs where the agent moved less than this (metres); None (default, as the paper): keep them."""
    max_abs_pitch_deg: float = 1.0
    """Frame ``t`` must have been seen with ``|pitch| <=`` this (degrees)."""

    def __post_init__(self) -> None:
        if self.depth_statistic not in ("mean", "median"):
            raise ValueError(f"depth_statistic must be 'mean' or 'median', got {self.depth_statistic!r}")


def pair_targets(trajectory: Trajectory, T: int) -> tuple[np.ndarray, np.ndarray]:
    """Frame indices ``t`` (with ``t + T`` in range) and the ``(dx, dy, theta)`` of frame ``t + T`` at ``t``."""
    if T < 1:
        raise ValueError(f"T must be at least 1, got {T}")
    n = len(trajectory) - T
    if n <= 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3), dtype=np.float32)
    frames = np.arange(n, dtype=np.int64)
    targets = np.empty((n, 3), dtype=np.float64)
    for t in frames:
        rel = relative_pose(trajectory.positions[t], trajectory.yaws[t], trajectory.positions[t + T], trajectory.yaws[t + T])
        targets[t] = rel.as_tuple()
    return frames, targets.astype(np.float32)


def depth_score(depth: np.ndarray, depth_range: tuple[float, float], statistic: str = "mean") -> float:
    """The view's depth normalised to ``[0, 1]`` over the sensor range, summarised by ``statistic``."""
    lo, hi = float(depth_range[0]), float(depth_range[1])
    if hi <= lo:
        raise ValueError(f"bad depth range {depth_range}")
    normalised = np.clip((np.asarray(depth, dtype=np.float64) - lo) / (hi - lo), 0.0, 1.0)
    if statistic == "mean":
        return float(np.nanmean(normalised))
    if statistic == "median":
        return float(np.nanmedian(normalised))
    raise ValueError(f"depth statistic must be 'mean' or 'median', got {statistic!r}")


def select_pairs(trajectory: Trajectory, T: int, filters: PairFilters) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
    """The pose-only filters (pitch, theta, optional static): kept frames, their targets, counts."""
    frames, targets = pair_targets(trajectory, T)
    counts = {"pairs": int(len(frames))}
    keep = np.abs(trajectory.pitches[frames]) <= math.radians(filters.max_abs_pitch_deg)
    counts["after_pitch"] = int(keep.sum())
    if filters.max_abs_theta_deg is not None:
        keep &= np.abs(targets[:, 2]) <= math.radians(filters.max_abs_theta_deg) + 1e-9
    counts["after_theta"] = int(keep.sum())
    distance = np.hypot(targets[:, 0], targets[:, 1])
    static = distance < (filters.min_distance if filters.min_distance is not None else 0.1)
    counts["static_pairs"] = int((keep & static).sum())
    if filters.min_distance is not None:
        keep &= distance >= filters.min_distance
    counts["after_static"] = int(keep.sum())
    return frames[keep], targets[keep], counts


def assign_splits(
    houses: Iterable[str], *, split_by_scene: Mapping[str, str] | None = None, val_fraction: float = 0.1, seed: int = 0
) -> dict[str, str]:
    """House -> split name: given explicitly, or ``val_fraction`` of the houses drawn with ``seed``."""
    houses = sorted(set(houses))
    if split_by_scene is not None:
        by_house = {scene_basename(k): v for k, v in split_by_scene.items()}
        missing = [h for h in houses if h not in by_house]
        if missing:
            raise PairsDatasetError(f"split_by_scene has no split for {len(missing)} houses, e.g. {missing[:3]}")
        return {h: str(by_house[h]) for h in houses}
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in [0, 1), got {val_fraction}")
    n_val = int(round(val_fraction * len(houses)))
    if val_fraction > 0 and len(houses) >= 2:
        n_val = min(max(n_val, 1), len(houses) - 1)
    elif val_fraction > 0:
        log.warning("only one house: no validation split (a val split must hold other houses)")
        n_val = 0
    order = np.random.default_rng(seed).permutation(len(houses))
    val = {houses[i] for i in order[:n_val]}
    return {h: ("val" if h in val else "train") for h in houses}


# -- shards ---------------------------------------------------------------------------------------


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, data)


def _write_json(path: Path, data: Any) -> None:
    _atomic_write(path, (json.dumps(data, indent=2, sort_keys=True) + "\n").encode("utf-8"))


def write_shard(
    path: str | os.PathLike,
    *,
    images: np.ndarray,
    targets: np.ndarray,
    scene_ids: Sequence[str],
    episode_ids: Sequence[str],
    frame_idx: Sequence[int],
    depth_scores: Sequence[float] | None = None,
    candidate_end: int = -1,
) -> Path:
    """Write one npz shard atomically (uncompressed, no pickled objects)."""
    images = np.asarray(images, dtype=np.uint8)
    targets = np.asarray(targets, dtype=np.float32).reshape(-1, 3)
    n = len(images)
    if images.ndim != 4 or images.shape[3] != 3 or images.shape[1] != images.shape[2]:
        raise ValueError(f"shard images must be (N, S, S, 3) uint8, got {images.shape}")
    if not (len(targets) == len(scene_ids) == len(episode_ids) == len(frame_idx) == n):
        raise ValueError("shard arrays differ in length")
    buffer = io.BytesIO()
    np.savez(
        buffer,
        images=images,
        targets=targets,
        scene_ids=np.asarray(list(scene_ids), dtype=str) if n else np.zeros(0, dtype="<U1"),
        episode_ids=np.asarray(list(episode_ids), dtype=str) if n else np.zeros(0, dtype="<U1"),
        frame_idx=np.asarray(frame_idx, dtype=np.int32),
        depth_score=np.asarray(depth_scores if depth_scores is not None else np.full(n, np.nan), dtype=np.float32),
        candidate_end=np.int64(candidate_end),
    )
    path = Path(path)
    _atomic_write(path, buffer.getvalue())
    return path


def _shard_name(index: int) -> str:
    return f"shard_{index:05d}.npz"


def _code_version() -> dict[str, Any]:
    from imaginenav import __version__

    return {"imaginenav": __version__, "git_revision": git_revision()}


def _target_stats(targets: np.ndarray) -> dict[str, list[float]]:
    if len(targets) == 0:
        return {"mean": [0.0, 0.0, 0.0], "std": [1.0, 1.0, 1.0]}
    return {"mean": targets.mean(axis=0).astype(float).tolist(), "std": targets.std(axis=0).astype(float).tolist()}


def write_pairs_dataset(
    out_dir: str | os.PathLike,
    splits: Mapping[str, Mapping[str, np.ndarray]],
    *,
    T: int,
    image_size: int,
    shard_size: int = 2048,
    source: str = "arrays",
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Write already-made pairs (per split: ``images``, ``targets``, optional ids) with a manifest."""
    out = Path(out_dir)
    manifest_splits: dict[str, Any] = {}
    for split, arrays in splits.items():
        images = np.asarray(arrays["images"], dtype=np.uint8)
        targets = np.asarray(arrays["targets"], dtype=np.float32).reshape(-1, 3)
        n = len(images)
        scene_ids = list(arrays.get("scene_ids", [f"{split}_scene"] * n))
        episode_ids = list(arrays.get("episode_ids", [f"{split}_{i}" for i in range(n)]))
        frame_idx = list(arrays.get("frame_idx", range(n)))
        shards = []
        for k, start in enumerate(range(0, max(n, 1), shard_size)):
            stop = min(start + shard_size, n)
            name = _shard_name(k)
            write_shard(
                out / split / name,
                images=images[start:stop],
                targets=targets[start:stop],
                scene_ids=scene_ids[start:stop],
                episode_ids=episode_ids[start:stop],
                frame_idx=frame_idx[start:stop],
                candidate_end=stop,
            )
            shards.append({"file": f"{split}/{name}", "count": stop - start})
        manifest_splits[split] = {"count": n, "shards": shards, "targets": _target_stats(targets)}
    manifest = {
        "format": DATASET_FORMAT,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "T": int(T),
        "image_size": int(image_size),
        "source": source,
        "splits": manifest_splits,
        "code_version": _code_version(),
        **(dict(extra) if extra else {}),
    }
    _write_json(out / MANIFEST_NAME, manifest)
    return manifest


def read_manifest(data_dir: str | os.PathLike) -> dict[str, Any]:
    """The manifest of a pairs dataset (raises PairsDatasetError with the path when missing or unreadable)."""
    path = Path(data_dir) / MANIFEST_NAME
    if not path.is_file():
        unfinished = (Path(data_dir) / STATE_NAME).is_file()
        hint = " (an unfinished build: run build_dataset again to finish it)" if unfinished else ""
        raise PairsDatasetError(f"no Where2Imagine dataset manifest at {path}{hint}")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise PairsDatasetError(f"cannot read dataset manifest {path}: {exc}") from exc
    if manifest.get("format") != DATASET_FORMAT:
        raise PairsDatasetError(f"{path} is not a Where2Imagine pairs manifest (format {manifest.get('format')!r})")
    return manifest


# -- building -------------------------------------------------------------------------------------


def render_fn_from_pose_renderers(factory: Callable[[str], Any]) -> RenderFn:
    """A ``render_fn`` over a per-scene ``PoseRenderer`` factory, keeping the current scene's renderer.

    ``factory(scene_id)`` returns an object with ``render_pose(position, yaw, heading_offsets) ->
    list[View]`` (``core.protocols.PoseRenderer``); an object with ``close()`` is closed when the
    scene changes. Trajectories are processed house by house, so each scene is loaded once.
    """
    current: dict[str, Any] = {}

    def render(scene_id: str, position: np.ndarray, yaw: float) -> View:
        if current.get("scene_id") != scene_id:
            old = current.get("renderer")
            if old is not None and hasattr(old, "close"):
                old.close()
            current["renderer"] = factory(scene_id)
            current["scene_id"] = scene_id
        return current["renderer"].render_pose(position, yaw, (0.0,))[0]

    return render


def builtin_render_fn(world_root: str | os.PathLike, sensor_size: int = 256) -> RenderFn:
    """``render(scene_id, position, yaw) -> View`` over the houses of a ``world make`` root (one house loaded at a time)."""
    from imaginenav.envs.builtin_render import BuiltinPoseRenderer

    return render_fn_from_pose_renderers(lambda scene_id: BuiltinPoseRenderer(world_root, scene_id, sensor_size))


def habitat_render_fn(envs: Sequence[Any]) -> RenderFn:
    """``render(scene_id, position, yaw) -> View`` over ``envs.habitat.HabitatNavEnv`` s whose splits
    hold the demonstrations' episodes (Habitat-Web's ObjectNav files on MP3D, one env per split): the
    scene is switched by starting an episode in it (``HabitatNavEnv.load_scene``, in the first env
    that has it) and the frame rendered at the demonstration's *world* pose (``render_world_pose``)
    with the env's camera."""
    from imaginenav.world.episodes import scene_basename

    scenes = [{scene_basename(str(ep.scene_id)) for ep in env.episodes} for env in envs]

    def render(scene_id: str, position: np.ndarray, yaw: float) -> View:
        name = scene_basename(scene_id)
        for env, have in zip(envs, scenes):
            if name in have:
                env.load_scene(scene_id)
                return env.render_world_pose(position, yaw, (0.0,))[0]
        raise DatasetError(f"no habitat env given has an episode in scene {scene_id!r}")

    return render


def _inputs_hash(trajectories: Sequence[Trajectory], config: Mapping[str, Any]) -> str:
    digest = hashlib.sha256(json.dumps(config, sort_keys=True).encode("utf-8"))
    for traj in trajectories:
        digest.update(f"{traj.scene_id}|{traj.episode_id}|{len(traj)}|".encode())
        digest.update(np.ascontiguousarray(traj.positions, dtype=np.float64).tobytes())
        digest.update(np.ascontiguousarray(traj.yaws, dtype=np.float64).tobytes())
        digest.update(np.ascontiguousarray(traj.pitches, dtype=np.float64).tobytes())
    return digest.hexdigest()


def _group_by_house(indices: Sequence[int], trajectories: Sequence[Trajectory]) -> list[int]:
    order: dict[str, list[int]] = {}
    for i in indices:
        order.setdefault(trajectories[i].house, []).append(i)
    return [i for group in order.values() for i in group]


def _check_view(view: Any, where: str) -> View:
    if not hasattr(view, "rgb") or not hasattr(view, "depth"):
        raise PairsDatasetError(f"render_fn returned {type(view).__name__} for {where}; expected a View with rgb and depth")
    return view


def build_dataset(
    trajectories: Iterable[Trajectory],
    render_fn: RenderFn,
    out_dir: str | os.PathLike,
    *,
    T: int = 11,
    image_size: int = 128,
    split_by_scene: Mapping[str, str] | None = None,
    val_fraction: float = 0.1,
    seed: int = 0,
    shard_size: int = 2048,
    filters: PairFilters | None = None,
    source: str = "",
    overwrite: bool = False,
    progress: bool | None = None,
) -> dict[str, Any]:
    """Render, filter and store the pairs of ``trajectories``; returns (and writes) the manifest.

    ``split_by_scene`` maps houses (scene ids or their ``scene_basename``) to split names; without it
    ``val_fraction`` of the houses, drawn with ``seed``, go to ``"val"``. ``source`` says where the
    trajectories came from (recorded). ``progress``: tqdm bars (None: only on a terminal).
    """
    from tqdm.auto import tqdm

    filters = filters or PairFilters()
    trajectories = list(trajectories)
    if not trajectories:
        raise PairsDatasetError("build_dataset got no trajectories")
    if shard_size < 1:
        raise ValueError("shard_size must be at least 1")
    out = Path(out_dir)
    assignment = assign_splits(
        (t.house for t in trajectories), split_by_scene=split_by_scene, val_fraction=val_fraction, seed=seed
    )
    config = {
        "T": int(T),
        "image_size": int(image_size),
        "filters": asdict(filters),
        "shard_size": int(shard_size),
        "houses": assignment,
        "resize": "PIL bilinear, whole view squashed to a square (model.resize_rgb)",
    }
    inputs_hash = _inputs_hash(trajectories, config)
    state_path = out / STATE_NAME
    state: dict[str, Any] = {"inputs_hash": inputs_hash, "splits": {}}
    if (out / MANIFEST_NAME).is_file() or state_path.is_file():
        previous = json.loads(state_path.read_text(encoding="utf-8")) if state_path.is_file() else {}
        if not previous and (out / MANIFEST_NAME).is_file():
            previous = {"inputs_hash": read_manifest(out).get("inputs_hash")}
        if previous.get("inputs_hash") == inputs_hash and not overwrite:
            if (out / MANIFEST_NAME).is_file() and not state_path.is_file():
                log.info("dataset in %s is already complete", out)
                return read_manifest(out)
            state = previous
            log.info("resuming the dataset build in %s", out)
        elif not overwrite:
            raise PairsDatasetError(
                f"{out} holds a dataset built from other inputs or settings; choose another out_dir or pass overwrite=True"
            )
        else:
            for old in list(out.glob("*/shard_*.npz")) + [out / MANIFEST_NAME]:
                old.unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)

    # Pose-only filtering first: it is cheap and decides what needs rendering.
    split_names = sorted(set(assignment.values()))
    candidates: dict[str, list[tuple[int, int, np.ndarray]]] = {s: [] for s in split_names}
    count_keys = ("trajectories", "frames", "pairs", "after_pitch", "after_theta", "static_pairs", "after_static")
    pose_counts: dict[str, dict[str, int]] = {s: dict.fromkeys(count_keys, 0) for s in split_names}
    for split in split_names:
        members = [i for i, t in enumerate(trajectories) if assignment[t.house] == split]
        for i in _group_by_house(members, trajectories):
            frames, targets, counts = select_pairs(trajectories[i], T, filters)
            pose_counts[split]["trajectories"] += 1
            pose_counts[split]["frames"] += len(trajectories[i])
            for key, value in counts.items():
                pose_counts[split][key] += value
            candidates[split].extend((i, int(t), target) for t, target in zip(frames, targets))

    render_info: dict[str, Any] = dict(state.get("render", {}))
    for split in split_names:
        split_state = state["splits"].setdefault(split, {"shards": [], "done": False})
        if split_state["done"]:
            continue
        split_candidates = candidates[split]
        start = split_state["shards"][-1]["candidate_end"] if split_state["shards"] else 0
        buffer: dict[str, list] = {k: [] for k in ("images", "targets", "scene_ids", "episode_ids", "frame_idx", "depth")}
        rendered = dropped_depth = 0
        bar = tqdm(
            total=len(split_candidates),
            initial=start,
            desc=f"where2imagine {split}",
            unit="pair",
            disable=None if progress is None else not progress,
        )

        def flush(candidate_end: int) -> None:
            nonlocal rendered, dropped_depth
            index = len(split_state["shards"])
            name = _shard_name(index)
            write_shard(
                out / split / name,
                images=(np.stack(buffer["images"]) if buffer["images"] else np.zeros((0, image_size, image_size, 3), np.uint8)),
                targets=np.stack(buffer["targets"]) if buffer["targets"] else np.zeros((0, 3), np.float32),
                scene_ids=buffer["scene_ids"],
                episode_ids=buffer["episode_ids"],
                frame_idx=buffer["frame_idx"],
                depth_scores=buffer["depth"],
                candidate_end=candidate_end,
            )
            split_state["shards"].append(
                {
                    "file": f"{split}/{name}",
                    "count": len(buffer["images"]),
                    "candidate_end": candidate_end,
                    "rendered": rendered,
                    "dropped_depth": dropped_depth,
                }
            )
            state["render"] = render_info
            _write_json(state_path, state)
            for values in buffer.values():
                values.clear()
            rendered = dropped_depth = 0

        for c in range(start, len(split_candidates)):
            i, t, target = split_candidates[c]
            traj = trajectories[i]
            where = f"scene {traj.scene_id} episode {traj.episode_id} frame {t}"
            try:
                view = _check_view(render_fn(traj.scene_id, traj.positions[t], float(traj.yaws[t])), where)
            except PairsDatasetError:
                raise
            except Exception as exc:
                raise PairsDatasetError(f"rendering {where} failed: {exc}") from exc
            rendered += 1
            if not render_info:
                render_info = {
                    "rgb_shape": list(np.asarray(view.rgb).shape),
                    "depth_range": list(view.depth_range),
                    "intrinsics": view.intrinsics.to_dict() if hasattr(view.intrinsics, "to_dict") else None,
                }
            score = depth_score(view.depth, view.depth_range, filters.depth_statistic)
            bar.update(1)
            if filters.depth_threshold is not None and score < filters.depth_threshold:
                dropped_depth += 1
                continue
            buffer["images"].append(resize_rgb(view.rgb, image_size))
            buffer["targets"].append(np.asarray(target, dtype=np.float32))
            buffer["scene_ids"].append(traj.scene_id)
            buffer["episode_ids"].append(traj.episode_id)
            buffer["frame_idx"].append(t)
            buffer["depth"].append(score)
            if len(buffer["images"]) >= shard_size:
                flush(c + 1)
        if buffer["images"] or not split_state["shards"] or rendered:
            flush(len(split_candidates))
        bar.close()
        split_state["done"] = True
        _write_json(state_path, state)

    manifest = _finish_manifest(out, state, pose_counts, config, inputs_hash, source, seed, val_fraction, split_by_scene)
    state_path.unlink(missing_ok=True)
    return manifest


def _finish_manifest(
    out: Path,
    state: Mapping[str, Any],
    pose_counts: Mapping[str, Mapping[str, int]],
    config: Mapping[str, Any],
    inputs_hash: str,
    source: str,
    seed: int,
    val_fraction: float,
    split_by_scene: Mapping[str, str] | None,
) -> dict[str, Any]:
    splits: dict[str, Any] = {}
    for split, split_state in state["splits"].items():
        shards = [s for s in split_state["shards"] if s["count"] > 0] or split_state["shards"][:1]
        targets = [np.load(out / s["file"])["targets"] for s in shards]
        all_targets = np.concatenate(targets) if targets else np.zeros((0, 3), np.float32)
        counts = dict(pose_counts[split])
        counts["rendered"] = int(sum(s["rendered"] for s in split_state["shards"]))
        counts["dropped_depth"] = int(sum(s["dropped_depth"] for s in split_state["shards"]))
        counts["after_depth"] = counts["rendered"] - counts["dropped_depth"]
        counts["written"] = int(len(all_targets))
        splits[split] = {
            "count": int(len(all_targets)),
            "houses": sorted(h for h, s in config["houses"].items() if s == split),
            "shards": [{"file": s["file"], "count": s["count"]} for s in shards],
            "counts": counts,
            "targets": _target_stats(all_targets),
        }
    manifest = {
        "format": DATASET_FORMAT,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "T": config["T"],
        "image_size": config["image_size"],
        "resize": config["resize"],
        "filters": config["filters"],
        "shard_size": config["shard_size"],
        "source": source,
        "split_rule": (
            "given split_by_scene" if split_by_scene is not None else f"val_fraction={val_fraction} of houses, seed={seed}"
        ),
        "seed": seed,
        "render": state.get("render", {}),
        "splits": splits,
        "inputs_hash": inputs_hash,
        "code_version": _code_version(),
    }
    _write_json(out / MANIFEST_NAME, manifest)
    log.info(
        "Where2Imagine dataset in %s: %s",
        out,
        ", ".join(f"{s} {v['count']} pairs from {len(v['houses'])} houses" for s, v in splits.items()),
    )
    return manifest


# -- reading for training -------------------------------------------------------------------------


class PairShards(Dataset):
    """A map-style torch Dataset over one split's shards: ``(image uint8 (S,S,3), target float32 (3,))``.

    Targets and ids of all shards are read at construction (small). Images are held in memory when
    they fit ``in_memory_limit_bytes`` (or ``in_memory=True``); otherwise shards are read on demand,
    one cached per process, and :func:`epoch_order` visits them shard by shard.
    """

    def __init__(
        self,
        data_dir: str | os.PathLike,
        split: str = "train",
        *,
        in_memory: bool | None = None,
        in_memory_limit_bytes: int = 4 << 30,
    ) -> None:
        self.data_dir = Path(data_dir)
        self.split = split
        self.manifest = read_manifest(self.data_dir)
        if split not in self.manifest["splits"]:
            raise PairsDatasetError(
                f"dataset {self.data_dir} has no split {split!r} (it has {', '.join(self.manifest['splits'])})"
            )
        self.image_size = int(self.manifest["image_size"])
        self.T = int(self.manifest["T"])
        self.shard_files = [self.data_dir / s["file"] for s in self.manifest["splits"][split]["shards"]]
        targets, scenes, episodes, frames, shard_of, offsets = [], [], [], [], [], []
        for k, path in enumerate(self.shard_files):
            if not path.is_file():
                raise PairsDatasetError(f"shard {path} listed in the manifest is missing")
            with np.load(path) as shard:
                t = shard["targets"]
                targets.append(t)
                scenes.append(shard["scene_ids"])
                episodes.append(shard["episode_ids"])
                frames.append(shard["frame_idx"])
            shard_of.append(np.full(len(t), k, dtype=np.int32))
            offsets.append(np.arange(len(t), dtype=np.int64))
        self.targets = np.concatenate(targets).astype(np.float32) if targets else np.zeros((0, 3), np.float32)
        self.scene_ids = np.concatenate(scenes) if scenes else np.zeros(0, dtype=str)
        self.episode_ids = np.concatenate(episodes) if episodes else np.zeros(0, dtype=str)
        self.frame_idx = np.concatenate(frames) if frames else np.zeros(0, np.int32)
        self.shard_of = np.concatenate(shard_of) if shard_of else np.zeros(0, np.int32)
        self.index_in_shard = np.concatenate(offsets) if offsets else np.zeros(0, np.int64)
        image_bytes = len(self.targets) * self.image_size * self.image_size * 3
        self.in_memory = bool(image_bytes <= in_memory_limit_bytes) if in_memory is None else bool(in_memory)
        self._images: np.ndarray | None = None
        self._cache: tuple[int, np.ndarray] | None = None
        if self.in_memory:
            parts = []
            for path in self.shard_files:
                with np.load(path) as shard:
                    parts.append(shard["images"])
            self._images = np.concatenate(parts) if parts else np.zeros((0, self.image_size, self.image_size, 3), np.uint8)

    def __len__(self) -> int:
        return int(len(self.targets))

    def image(self, index: int) -> np.ndarray:
        if self._images is not None:
            return self._images[index]
        k = int(self.shard_of[index])
        if self._cache is None or self._cache[0] != k:
            with np.load(self.shard_files[k]) as shard:
                self._cache = (k, shard["images"])
        return self._cache[1][int(self.index_in_shard[index])]

    def __getitem__(self, index: int):
        import torch

        index = int(index)
        if not 0 <= index < len(self):
            raise IndexError(index)
        return torch.from_numpy(np.array(self.image(index))), torch.from_numpy(self.targets[index].copy())

    def target_stats(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and std of the targets (std floored at 1e-3 so constant targets still normalise)."""
        if len(self) == 0:
            return np.zeros(3, np.float32), np.ones(3, np.float32)
        return self.targets.mean(axis=0), np.maximum(self.targets.std(axis=0), 1e-3)


def epoch_order(dataset: PairShards, epoch: int, seed: int) -> np.ndarray:
    """The sample order of one epoch: a seeded permutation (shard by shard when reading from disk)."""
    rng = np.random.default_rng([int(seed), int(epoch)])
    n = len(dataset)
    if dataset.in_memory or len(dataset.shard_files) <= 1:
        return rng.permutation(n)
    order = []
    for k in rng.permutation(len(dataset.shard_files)):
        members = np.flatnonzero(dataset.shard_of == k)
        order.append(members[rng.permutation(len(members))])
    return np.concatenate(order) if order else np.zeros(0, np.int64)
