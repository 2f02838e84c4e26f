"""ObjectNav datasets on disk, in habitat-lab's layout: writing and reading.

* a split lives in ``{root}/{split}/{split}.json.gz`` (``episodes: []`` and the two category maps)
  plus one ``{root}/{split}/content/{scene}.json.gz`` per scene;
* a content file holds ``episodes``, ``category_to_task_category_id``,
  ``category_to_scene_annotation_category_id`` and ``goals_by_category``.

Files are gzip with ``mtime=0`` and no file name in the header, JSON in that fixed key order, so the
same dataset always gives the same bytes; numbers are written exactly, so a written dataset reads
back equal. Every problem is a ``DatasetError`` subclass with one line naming the file. Imports
``core.files`` and ``world.episode_schema``.
"""

from __future__ import annotations

import gzip
import json
import logging
import os
import zlib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from imaginenav.core.files import atomic_write_bytes, gzip_bytes, read_json_gz, to_jsonable
from imaginenav.world.episode_schema import (
    AgentState,
    DatasetFormatError,
    DatasetNotFoundError,
    DatasetWriteError,
    ObjectGoal,
    ObjectNavDataset,
    ObjectNavEpisode,
    ObjectViewLocation,
    UnknownGoalError,
    goals_key,
    one_line,
    scene_basename,
)

logger = logging.getLogger(__name__)

__all__ = ["write_dataset", "read_dataset"]


# ---------------------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------------------


def _encode(obj: Mapping[str, Any], where: str) -> bytes:
    """gzip of ``obj`` as JSON (numpy values made plain); the bytes depend on the content only."""
    try:
        text = json.dumps(to_jsonable(obj), allow_nan=False)
    except ValueError as exc:
        raise DatasetFormatError(one_line(f"{where}: cannot encode as JSON: {exc}")) from exc
    return gzip_bytes(text.encode("utf-8"), compresslevel=6)


def _scene_of_key(key: str, categories: Iterable[str]) -> str | None:
    best = None
    for c in categories:
        if key.endswith("_" + c) and (best is None or len(c) > len(best)):
            best = c
    return None if best is None else key[: -len(best) - 1]


def write_dataset(dataset: ObjectNavDataset, root: str | os.PathLike, split: str) -> list[Path]:
    """Write ``dataset`` as ``{root}/{split}/{split}.json.gz`` plus one content file per scene.

    Returns the files written. Raises ``DatasetWriteError`` (one line, naming the folder) when the
    folder cannot be made or written; files are replaced atomically, so a failure leaves the old ones.
    """
    split_dir = Path(root) / split
    content_dir = split_dir / "content"
    try:
        content_dir.mkdir(parents=True, exist_ok=True)
        if not os.access(content_dir, os.W_OK):
            raise PermissionError("permission denied")
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise DatasetWriteError(one_line(f"cannot write dataset to {split_dir}: {reason}")) from exc

    maps = {
        "category_to_task_category_id": dict(dataset.category_to_task_category_id),
        "category_to_scene_annotation_category_id": dict(dataset.category_to_scene_annotation_category_id),
    }
    categories = set(maps["category_to_task_category_id"]) | {
        g.object_category for goals in dataset.goals_by_category.values() for g in goals if g.object_category
    }
    by_scene: dict[str, list[ObjectNavEpisode]] = {}
    for ep in dataset.episodes:
        by_scene.setdefault(os.path.basename(ep.scene_id), []).append(ep)
    goals_of_scene: dict[str, dict[str, list[ObjectGoal]]] = {}
    for key, goals in dataset.goals_by_category.items():
        base = _scene_of_key(key, categories)
        if base is None:
            raise DatasetFormatError(one_line(f"goals_by_category key {key!r} does not end in a known category"))
        goals_of_scene.setdefault(base, {})[key] = goals

    stems: dict[str, str] = {}
    for base in sorted(set(by_scene) | set(goals_of_scene)):
        stem = scene_basename(base)
        if stem in stems and stems[stem] != base:
            raise DatasetFormatError(one_line(f"scenes {stems[stem]!r} and {base!r} would share the content file {stem}.json.gz"))
        stems[stem] = base

    written: list[Path] = []
    try:
        for stem, base in sorted(stems.items()):
            episodes = by_scene.get(base, [])
            content = {
                "episodes": [e.to_json() for e in episodes],
                **maps,
                "goals_by_category": {k: [g.to_json() for g in v] for k, v in sorted(goals_of_scene.get(base, {}).items())},
            }
            path = content_dir / f"{stem}.json.gz"
            atomic_write_bytes(path, _encode(content, str(path)))
            written.append(path)
        split_path = split_dir / f"{split}.json.gz"
        atomic_write_bytes(split_path, _encode({"episodes": [], **maps}, str(split_path)))
        written.append(split_path)
    except OSError as exc:
        raise DatasetWriteError(one_line(f"cannot write dataset to {split_dir}: {exc.strerror or exc}")) from exc
    logger.info("wrote %d episodes in %d scene files to %s", len(dataset.episodes), len(stems), split_dir)
    return written


# ---------------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------------


def _load_json_gz(path: Path) -> dict[str, Any]:
    """The JSON object in a dataset file, or a one-line ``DatasetError`` naming the file."""
    try:
        data = read_json_gz(path)
    except FileNotFoundError as exc:
        raise DatasetNotFoundError(one_line(f"{path}: no such dataset file")) from exc
    except (PermissionError, IsADirectoryError) as exc:
        raise DatasetFormatError(one_line(f"{path}: cannot read ({exc.strerror or exc})")) from exc
    except (EOFError, gzip.BadGzipFile, zlib.error, OSError) as exc:
        problem = "truncated gzip" if isinstance(exc, EOFError) else f"not a valid gzip file ({exc})"
        raise DatasetFormatError(one_line(f"{path}: {problem}")) from exc
    except UnicodeDecodeError as exc:
        raise DatasetFormatError(one_line(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})")) from exc
    except json.JSONDecodeError as exc:
        raise DatasetFormatError(one_line(f"{path}: malformed JSON: {exc.msg} at line {exc.lineno} column {exc.colno}")) from exc
    if not isinstance(data, dict):
        raise DatasetFormatError(one_line(f"{path}: top level is a {type(data).__name__}, expected an object"))
    return data


def _require(obj: Any, key: str, where: str) -> Any:
    if not isinstance(obj, dict):
        raise DatasetFormatError(one_line(f"{where}: expected an object, got {type(obj).__name__}"))
    if key not in obj:
        raise DatasetFormatError(one_line(f"{where}: missing field {key!r}"))
    return obj[key]


def _floats(value: Any, n: int, where: str, name: str) -> list[float]:
    if (
        not isinstance(value, (list, tuple))
        or len(value) != n
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    ):
        raise DatasetFormatError(one_line(f"{where}: {name} must be a list of {n} numbers, got {value!r:.60}"))
    return [float(v) if isinstance(v, float) else v for v in value]


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _parse_view_points_fast(raws: list) -> list[ObjectViewLocation] | None:
    """The common, well-formed case in one pass (a house has tens of thousands of view points);
    None when anything is off, so that the careful parser names the problem."""
    out = []
    try:
        for vraw in raws:
            state = vraw["agent_state"]
            pos, rot = state["position"], state.get("rotation")
            if len(pos) != 3 or not all(map(_is_number, pos)):
                return None
            if rot is not None and (len(rot) != 4 or not all(map(_is_number, rot))):
                return None
            out.append(ObjectViewLocation(AgentState(list(pos), None if rot is None else list(rot)), vraw.get("iou")))
    except (KeyError, TypeError, AttributeError):
        return None
    return out


def _parse_goal(raw: Any, where: str) -> ObjectGoal:
    position = _floats(_require(raw, "position", where), 3, where, "position")
    object_id = _require(raw, "object_id", where)
    view_points = _parse_view_points_fast(raw.get("view_points") or [])
    for k, vraw in enumerate(raw.get("view_points") or [] if view_points is None else []):
        vwhere = f"{where} view point {k}"
        state = _require(vraw, "agent_state", vwhere)
        pos = _floats(_require(state, "position", vwhere), 3, vwhere, "agent_state.position")
        rot = state.get("rotation")
        if rot is not None:
            rot = _floats(rot, 4, vwhere, "agent_state.rotation")
        view_points = view_points or []
        view_points.append(ObjectViewLocation(AgentState(pos, rot), vraw.get("iou")))
    return ObjectGoal(
        position=position,
        radius=raw.get("radius"),
        object_id=object_id,
        object_name=raw.get("object_name"),
        object_name_id=raw.get("object_name_id"),
        object_category=raw.get("object_category"),
        room_id=raw.get("room_id"),
        room_name=raw.get("room_name"),
        view_points=view_points,
    )


def _parse_file(path: Path, data: dict[str, Any], dataset: ObjectNavDataset) -> None:
    where = str(path)
    episodes_raw = _require(data, "episodes", where)
    if not isinstance(episodes_raw, list):
        raise DatasetFormatError(one_line(f"{where}: 'episodes' must be a list"))
    maps = {}
    for name in ("category_to_task_category_id", "category_to_scene_annotation_category_id"):
        value = data.get(name)
        if value is None and name == "category_to_scene_annotation_category_id":
            value = data.get("category_to_mp3d_category_id")  # habitat's older name
        if value is None:
            if episodes_raw:
                raise DatasetFormatError(one_line(f"{where}: missing field {name!r}"))
            value = {}
        if not isinstance(value, dict):
            raise DatasetFormatError(one_line(f"{where}: {name!r} must be an object"))
        maps[name] = value
    if set(maps["category_to_task_category_id"]) != set(maps["category_to_scene_annotation_category_id"]):
        raise DatasetFormatError(
            one_line(
                f"{where}: category_to_task_category_id and category_to_scene_annotation_category_id have different categories"
            )
        )
    part = ObjectNavDataset(
        category_to_task_category_id=dict(maps["category_to_task_category_id"]),
        category_to_scene_annotation_category_id=dict(maps["category_to_scene_annotation_category_id"]),
    )

    goals_raw = data.get("goals_by_category")
    if goals_raw is None:
        # habitat's dedup_goals: old files keep the goals inside each episode.
        goals_raw = {}
        for i, ep in enumerate(episodes_raw):
            ewhere = f"{where}: episode {i}"
            goals = ep.get("goals") if isinstance(ep, dict) else None
            if goals:
                category = ep.get("object_category") or _require(goals[0], "object_category", ewhere)
                goals_raw.setdefault(goals_key(_require(ep, "scene_id", ewhere), category), goals)
    if not isinstance(goals_raw, dict):
        raise DatasetFormatError(one_line(f"{where}: 'goals_by_category' must be an object"))
    for key, goals in goals_raw.items():
        if not isinstance(goals, list):
            raise DatasetFormatError(one_line(f"{where}: goals_by_category[{key!r}] must be a list"))
        part.goals_by_category[key] = [_parse_goal(g, f"{where}: goal {j} of {key!r}") for j, g in enumerate(goals)]

    task_ids = part.category_to_task_category_id
    for i, raw in enumerate(episodes_raw):
        ewhere = f"{where}: episode {i}"
        scene_id = _require(raw, "scene_id", ewhere)
        category = raw.get("object_category")
        if category is None:
            goals = raw.get("goals") or []
            if not goals:
                raise DatasetFormatError(one_line(f"{ewhere}: missing field 'object_category'"))
            category = _require(goals[0], "object_category", ewhere)
        episode = ObjectNavEpisode(
            episode_id=str(raw.get("episode_id", i)),
            scene_id=str(scene_id),
            start_position=_floats(_require(raw, "start_position", ewhere), 3, ewhere, "start_position"),
            start_rotation=_floats(_require(raw, "start_rotation", ewhere), 4, ewhere, "start_rotation"),
            object_category=str(category),
            info=dict(raw.get("info") or {}),
            scene_dataset_config=raw.get("scene_dataset_config", "default"),
            additional_obj_config_paths=list(raw.get("additional_obj_config_paths") or []),
            start_room=raw.get("start_room"),
            shortest_paths=raw.get("shortest_paths"),
        )
        if category not in task_ids:
            raise UnknownGoalError(
                one_line(
                    f"{ewhere}: category {category!r} is not in category_to_task_category_id (has: {', '.join(sorted(task_ids)) or 'none'})"
                )
            )
        goals = part.goals_by_category.get(episode.goals_key)
        if goals is None:
            have = sorted(
                k[len(os.path.basename(scene_id)) + 1 :]
                for k in part.goals_by_category
                if k.startswith(os.path.basename(scene_id) + "_")
            )
            raise UnknownGoalError(
                one_line(
                    f"{ewhere}: no goals for category {category!r} in scene {scene_id!r}; the file has goals for: {', '.join(have) or 'none'}"
                )
            )
        episode.goals = goals
        part.episodes.append(episode)
    try:
        dataset.extend(part)
    except DatasetFormatError as exc:
        raise DatasetFormatError(one_line(f"{where}: {exc}")) from exc


def read_dataset(root: str | os.PathLike, split: str | None = None) -> ObjectNavDataset:
    """Read a split (``{root}/{split}/{split}.json.gz`` and its ``content/`` files, as habitat does)
    or a single ``.json.gz`` file (``root`` a file path, ``split`` None)."""
    root = Path(root)
    if split is None or root.is_file():
        if not root.is_file():
            raise DatasetNotFoundError(
                one_line(f"{root}: no such dataset file (give a .json.gz file, or a root folder and a split)")
            )
        split_path = root
    else:
        split_path = root / split / f"{split}.json.gz"
    top = _load_json_gz(split_path)
    dataset = ObjectNavDataset()
    content_dir = split_path.parent / "content"
    if content_dir.is_dir() and not top.get("episodes"):
        # habitat reads only the per-scene files when they exist.
        files = sorted(content_dir.glob("*.json.gz"))
        for path in files:
            _parse_file(path, _load_json_gz(path), dataset)
        for name in ("category_to_task_category_id", "category_to_scene_annotation_category_id"):
            for c, v in (top.get(name) or {}).items():
                getattr(dataset, name).setdefault(c, v)
        logger.info("read %d episodes from %d scene files in %s", len(dataset.episodes), len(files), content_dir)
    else:
        _parse_file(split_path, top, dataset)
    return dataset
