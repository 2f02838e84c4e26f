"""ObjectNav episodes in habitat-lab's dataset format, and their generator for built-in scenes.

The format is habitat-lab's ``ObjectNav-v1`` (``habitat/datasets/object_nav/object_nav_dataset.py``
and ``habitat/tasks/nav/object_nav_task.py``), field for field and in its order:

* a split lives in ``{root}/{split}/{split}.json.gz`` (``episodes: []`` and the two category maps)
  plus one ``{root}/{split}/content/{scene}.json.gz`` per scene;
* a content file holds ``episodes``, ``category_to_task_category_id``,
  ``category_to_scene_annotation_category_id`` and ``goals_by_category``, keyed
  ``"{basename(scene_id)}_{category}"``; episodes carry ``goals: []`` and find theirs by that key;
* an episode: ``episode_id, scene_id, scene_dataset_config, additional_obj_config_paths,
  start_position [x, y, z], start_rotation [x, y, z, w], info {geodesic_distance,
  euclidean_distance, closest_goal_object_id, ...}, goals, start_room, shortest_paths,
  object_category``;
* a goal (``ObjectGoal``): ``position, radius, object_id, object_name, object_name_id,
  object_category, room_id, room_name, view_points: [{agent_state: {position, rotation}, iou}]``.

Files are gzip with ``mtime=0`` and no file name in the header, JSON in that fixed key order, so the
same dataset always gives the same bytes. Generated numbers are rounded to habitat's 5 decimals
(``DatasetFloatJSONEncoder``) and written exactly, so a written dataset reads back equal.
``view_points[].iou`` is ``null``: view points here come from line of sight, not a rendered overlap.

The generator follows habitat's ObjectNav generator (``is_compatible_episode``): starts on the largest
navigable island with a random heading, geodesic distance to the nearest view point of the category
within ``[min_geodesic, max_geodesic]``, and near-straight episodes (geodesic / euclidean below
``min_geodesic_to_euclid_ratio``) kept only with habitat's probability ``20 (r - 0.98)^2``. Here
the euclidean distance in that ratio is to the nearest view point (habitat divides by the distance to
the object centre, which can make the ratio fall below 1); ``info.euclidean_distance`` is habitat's
(start to the closest goal object's centre). Starts that see a goal object are mostly rejected.
"""

from __future__ import annotations

import gzip
import io
import json
import logging
import math
import os
import tempfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from imaginenav.core.geometry import quat_from_yaw
from imaginenav.world.navgrid import NavGrid
from imaginenav.world.scene import Scene
from imaginenav.world.viewpoints import is_goal_visible_from, object_view_points, yaw_facing

logger = logging.getLogger(__name__)

__all__ = [
    "AgentState",
    "ObjectViewLocation",
    "ObjectGoal",
    "ObjectNavEpisode",
    "ObjectNavDataset",
    "DatasetError",
    "DatasetFormatError",
    "DatasetNotFoundError",
    "DatasetWriteError",
    "UnknownGoalError",
    "EpisodeGenerationError",
    "write_dataset",
    "read_dataset",
    "build_goals_by_category",
    "generate_episodes",
    "generate_scene_dataset",
    "scene_basename",
    "goals_key",
]

DECIMALS = 5
"""Decimals kept in generated numbers (habitat's ``DatasetFloatJSONEncoder`` writes ``.5f``)."""


# ---------------------------------------------------------------------------------------------------
# Errors
# ---------------------------------------------------------------------------------------------------


class DatasetError(Exception):
    """Base of the dataset errors; messages are one line and name the file."""


class DatasetFormatError(DatasetError, ValueError):
    """A dataset file that is not valid gzip / JSON, or lacks a field the format requires."""


class DatasetNotFoundError(DatasetError, FileNotFoundError):
    """No dataset file where one was asked for."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class DatasetWriteError(DatasetError, OSError):
    """The dataset could not be written (folder not creatable or not writable, disk full...)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class UnknownGoalError(DatasetError, LookupError):
    """A goal category the dataset has no goals (or no task id) for."""


class EpisodeGenerationError(RuntimeError):
    """A scene in which no episode can be generated (no goal object with a view point, ...)."""


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


# ---------------------------------------------------------------------------------------------------
# Data classes (habitat's attrs classes, same fields, same order)
# ---------------------------------------------------------------------------------------------------


@dataclass
class AgentState:
    """habitat's ``AgentState`` as stored in datasets."""

    position: list[float]
    rotation: list[float] | None = None

    def to_json(self) -> dict[str, Any]:
        return {"position": list(self.position), "rotation": None if self.rotation is None else list(self.rotation)}


@dataclass
class ObjectViewLocation:
    """A navigable pose from which the goal object is in view (habitat's ``ObjectViewLocation``)."""

    agent_state: AgentState
    iou: float | None = None

    def to_json(self) -> dict[str, Any]:
        return {"agent_state": self.agent_state.to_json(), "iou": self.iou}


@dataclass
class ObjectGoal:
    """One goal object of a category (habitat's ``ObjectGoal``)."""

    position: list[float]
    """Centre of the object's bounding box."""
    radius: float | None = None
    object_id: int | str = 0
    """The object's instance id in the scene (its semantic id)."""
    object_name: str | None = None
    object_name_id: int | None = None
    object_category: str | None = None
    room_id: str | None = None
    room_name: str | None = None
    view_points: list[ObjectViewLocation] = field(default_factory=list)

    def view_point_positions(self) -> np.ndarray:
        """(K, 3) positions of the view points."""
        return np.asarray([vp.agent_state.position for vp in self.view_points], dtype=float).reshape(-1, 3)

    def to_json(self) -> dict[str, Any]:
        return {
            "position": list(self.position),
            "radius": self.radius,
            "object_id": self.object_id,
            "object_name": self.object_name,
            "object_name_id": self.object_name_id,
            "object_category": self.object_category,
            "room_id": self.room_id,
            "room_name": self.room_name,
            "view_points": [vp.to_json() for vp in self.view_points],
        }


def scene_basename(scene_id: str) -> str:
    """The scene's file name without folders and extensions (a content file's name)."""
    return os.path.basename(scene_id).split(".")[0]


def goals_key(scene_id: str, category: str) -> str:
    """habitat's ``ObjectGoalNavEpisode.goals_key``: ``"{basename(scene_id)}_{category}"``."""
    return f"{os.path.basename(scene_id)}_{category}"


@dataclass
class ObjectNavEpisode:
    """habitat's ``ObjectGoalNavEpisode``."""

    episode_id: str
    scene_id: str
    start_position: list[float]
    start_rotation: list[float]
    """Quaternion [x, y, z, w]."""
    object_category: str
    info: dict[str, Any] = field(default_factory=dict)
    """``geodesic_distance`` (m, to the nearest view point), ``euclidean_distance`` (m, to the closest
    goal object's centre), ``closest_goal_object_id``, ``goal_visible_from_start``."""
    goals: list[ObjectGoal] = field(default_factory=list)
    """The category's goals in this scene (filled from ``goals_by_category``; written as ``[]``)."""
    scene_dataset_config: str = "default"
    additional_obj_config_paths: list[str] = field(default_factory=list)
    start_room: str | None = None
    shortest_paths: list | None = None

    @property
    def goals_key(self) -> str:
        return goals_key(self.scene_id, self.object_category)

    def to_json(self) -> dict[str, Any]:
        return {
            "episode_id": self.episode_id,
            "scene_id": self.scene_id,
            "scene_dataset_config": self.scene_dataset_config,
            "additional_obj_config_paths": list(self.additional_obj_config_paths),
            "start_position": list(self.start_position),
            "start_rotation": list(self.start_rotation),
            "info": dict(self.info),
            "goals": [],
            "start_room": self.start_room,
            "shortest_paths": self.shortest_paths,
            "object_category": self.object_category,
        }


@dataclass
class ObjectNavDataset:
    """habitat's ``ObjectNavDatasetV1``: episodes, category maps and goals by ``"{scene}_{category}"``."""

    episodes: list[ObjectNavEpisode] = field(default_factory=list)
    category_to_task_category_id: dict[str, int] = field(default_factory=dict)
    """Category name -> id of the ``objectgoal`` observation."""
    category_to_scene_annotation_category_id: dict[str, int] = field(default_factory=dict)
    """Category name -> id in the scenes' semantic annotation (``Scene.categories``)."""
    goals_by_category: dict[str, list[ObjectGoal]] = field(default_factory=dict)

    def scene_ids(self) -> list[str]:
        return sorted({e.scene_id for e in self.episodes})

    def categories_in_scene(self, scene_id: str) -> list[str]:
        base = os.path.basename(scene_id)
        return sorted(k[len(base) + 1 :] for k in self.goals_by_category if k.startswith(base + "_"))

    def goals_for(self, scene_id: str, category: str) -> list[ObjectGoal]:
        """The goals of ``category`` in the scene ``scene_id`` (a path or its basename)."""
        key = goals_key(scene_id, category)
        goals = self.goals_by_category.get(key)
        if goals is None:
            # Accept the scene's stem too (a scene id written with another folder or extension).
            stem = scene_basename(scene_id)
            matches = [k for k in self.goals_by_category if scene_basename(k[: -len(category) - 1]) == stem and k.endswith("_" + category)]
            if len(matches) == 1:
                goals = self.goals_by_category[matches[0]]
        if goals is None:
            have = self.categories_in_scene(scene_id) or sorted({k for k in self.category_to_task_category_id})
            raise UnknownGoalError(
                _one_line(f"no goals for category {category!r} in scene {scene_id!r}; it has: {', '.join(have) or 'none'}")
            )
        return goals

    def extend(self, other: "ObjectNavDataset") -> None:
        """Add another dataset's episodes and goals (category maps must agree where they overlap)."""
        for name, mine, theirs in (
            ("category_to_task_category_id", self.category_to_task_category_id, other.category_to_task_category_id),
            ("category_to_scene_annotation_category_id", self.category_to_scene_annotation_category_id, other.category_to_scene_annotation_category_id),
        ):
            clash = [c for c in theirs if c in mine and mine[c] != theirs[c]]
            if clash:
                raise DatasetFormatError(_one_line(f"cannot merge datasets: {name} differs for {', '.join(sorted(clash))}"))
            mine.update(theirs)
        self.episodes.extend(other.episodes)
        self.goals_by_category.update(other.goals_by_category)


# ---------------------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------------------


def _plain(value: Any) -> Any:
    """JSON-ready copy: numpy scalars and arrays become Python numbers and lists."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


def _encode(obj: Mapping[str, Any], where: str) -> bytes:
    try:
        text = json.dumps(_plain(obj), allow_nan=False)
    except ValueError as exc:
        raise DatasetFormatError(_one_line(f"{where}: cannot encode as JSON: {exc}")) from exc
    buffer = io.BytesIO()
    # mtime=0 and an empty name keep the bytes a function of the content only.
    with gzip.GzipFile(filename="", mode="wb", fileobj=buffer, mtime=0, compresslevel=6) as gz:
        gz.write(text.encode("utf-8"))
    return buffer.getvalue()


def _write_atomically(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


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
        raise DatasetWriteError(_one_line(f"cannot write dataset to {split_dir}: {reason}")) from exc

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
            raise DatasetFormatError(_one_line(f"goals_by_category key {key!r} does not end in a known category"))
        goals_of_scene.setdefault(base, {})[key] = goals

    stems: dict[str, str] = {}
    for base in sorted(set(by_scene) | set(goals_of_scene)):
        stem = scene_basename(base)
        if stem in stems and stems[stem] != base:
            raise DatasetFormatError(_one_line(f"scenes {stems[stem]!r} and {base!r} would share the content file {stem}.json.gz"))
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
            _write_atomically(path, _encode(content, str(path)))
            written.append(path)
        split_path = split_dir / f"{split}.json.gz"
        _write_atomically(split_path, _encode({"episodes": [], **maps}, str(split_path)))
        written.append(split_path)
    except OSError as exc:
        raise DatasetWriteError(_one_line(f"cannot write dataset to {split_dir}: {exc.strerror or exc}")) from exc
    logger.info("wrote %d episodes in %d scene files to %s", len(dataset.episodes), len(stems), split_dir)
    return written


# ---------------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------------


def _load_json_gz(path: Path) -> dict[str, Any]:
    try:
        with gzip.open(path, "rb") as f:
            raw = f.read()
    except FileNotFoundError as exc:
        raise DatasetNotFoundError(_one_line(f"{path}: no such dataset file")) from exc
    except (PermissionError, IsADirectoryError) as exc:
        raise DatasetFormatError(_one_line(f"{path}: cannot read ({exc.strerror or exc})")) from exc
    except (EOFError, gzip.BadGzipFile, zlib.error, OSError) as exc:
        problem = "truncated gzip" if isinstance(exc, EOFError) else f"not a valid gzip file ({exc})"
        raise DatasetFormatError(_one_line(f"{path}: {problem}")) from exc
    try:
        data = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise DatasetFormatError(_one_line(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})")) from exc
    except json.JSONDecodeError as exc:
        raise DatasetFormatError(_one_line(f"{path}: malformed JSON: {exc.msg} at line {exc.lineno} column {exc.colno}")) from exc
    if not isinstance(data, dict):
        raise DatasetFormatError(_one_line(f"{path}: top level is a {type(data).__name__}, expected an object"))
    return data


def _require(obj: Any, key: str, where: str) -> Any:
    if not isinstance(obj, dict):
        raise DatasetFormatError(_one_line(f"{where}: expected an object, got {type(obj).__name__}"))
    if key not in obj:
        raise DatasetFormatError(_one_line(f"{where}: missing field {key!r}"))
    return obj[key]


def _floats(value: Any, n: int, where: str, name: str) -> list[float]:
    if not isinstance(value, (list, tuple)) or len(value) != n or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise DatasetFormatError(_one_line(f"{where}: {name} must be a list of {n} numbers, got {value!r:.60}"))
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
        raise DatasetFormatError(_one_line(f"{where}: 'episodes' must be a list"))
    maps = {}
    for name in ("category_to_task_category_id", "category_to_scene_annotation_category_id"):
        value = data.get(name)
        if value is None and name == "category_to_scene_annotation_category_id":
            value = data.get("category_to_mp3d_category_id")  # habitat's older name
        if value is None:
            if episodes_raw:
                raise DatasetFormatError(_one_line(f"{where}: missing field {name!r}"))
            value = {}
        if not isinstance(value, dict):
            raise DatasetFormatError(_one_line(f"{where}: {name!r} must be an object"))
        maps[name] = value
    if set(maps["category_to_task_category_id"]) != set(maps["category_to_scene_annotation_category_id"]):
        raise DatasetFormatError(_one_line(f"{where}: category_to_task_category_id and category_to_scene_annotation_category_id have different categories"))
    part = ObjectNavDataset(category_to_task_category_id=dict(maps["category_to_task_category_id"]),
                            category_to_scene_annotation_category_id=dict(maps["category_to_scene_annotation_category_id"]))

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
        raise DatasetFormatError(_one_line(f"{where}: 'goals_by_category' must be an object"))
    for key, goals in goals_raw.items():
        if not isinstance(goals, list):
            raise DatasetFormatError(_one_line(f"{where}: goals_by_category[{key!r}] must be a list"))
        part.goals_by_category[key] = [_parse_goal(g, f"{where}: goal {j} of {key!r}") for j, g in enumerate(goals)]

    task_ids = part.category_to_task_category_id
    for i, raw in enumerate(episodes_raw):
        ewhere = f"{where}: episode {i}"
        scene_id = _require(raw, "scene_id", ewhere)
        category = raw.get("object_category")
        if category is None:
            goals = raw.get("goals") or []
            if not goals:
                raise DatasetFormatError(_one_line(f"{ewhere}: missing field 'object_category'"))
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
            raise UnknownGoalError(_one_line(
                f"{ewhere}: category {category!r} is not in category_to_task_category_id (has: {', '.join(sorted(task_ids)) or 'none'})"
            ))
        goals = part.goals_by_category.get(episode.goals_key)
        if goals is None:
            have = sorted(k[len(os.path.basename(scene_id)) + 1 :] for k in part.goals_by_category if k.startswith(os.path.basename(scene_id) + "_"))
            raise UnknownGoalError(_one_line(
                f"{ewhere}: no goals for category {category!r} in scene {scene_id!r}; the file has goals for: {', '.join(have) or 'none'}"
            ))
        episode.goals = goals
        part.episodes.append(episode)
    try:
        dataset.extend(part)
    except DatasetFormatError as exc:
        raise DatasetFormatError(_one_line(f"{where}: {exc}")) from exc


def read_dataset(root: str | os.PathLike, split: str | None = None) -> ObjectNavDataset:
    """Read a split (``{root}/{split}/{split}.json.gz`` and its ``content/`` files, as habitat does)
    or a single ``.json.gz`` file (``root`` a file path, ``split`` None)."""
    root = Path(root)
    if split is None or root.is_file():
        if not root.is_file():
            raise DatasetNotFoundError(_one_line(f"{root}: no such dataset file (give a .json.gz file, or a root folder and a split)"))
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


# ---------------------------------------------------------------------------------------------------
# Generation
# ---------------------------------------------------------------------------------------------------


def _round(values, decimals: int = DECIMALS) -> list[float]:
    return [float(round(float(v), decimals)) + 0.0 for v in values]


def build_goals_by_category(
    scene: Scene,
    grid: NavGrid,
    *,
    categories: Sequence[str] | None = None,
    scene_path: str | None = None,
    view_point_radius: float = 1.0,
    camera_height: float = 0.88,
) -> dict[str, list[ObjectGoal]]:
    """``goals_by_category`` for one scene: every object of each category (default: all the scene's
    object categories) with its view points; objects with none are left out (logged)."""
    scene_path = scene_path or f"{scene.scene_id}.glb"
    rooms = {r.room_id: r.room_type for r in scene.rooms}
    wanted = sorted(categories) if categories is not None else scene.object_categories()
    out: dict[str, list[ObjectGoal]] = {}
    for category in wanted:
        goals = []
        for obj in sorted(scene.objects_of(category), key=lambda o: o.instance_id):
            points = object_view_points(scene, grid, obj.instance_id, radius=view_point_radius, camera_height=camera_height)
            if len(points) == 0:
                logger.debug("%s: %s %d has no view point; left out", scene.scene_id, category, obj.instance_id)
                continue
            centre = np.asarray(obj.center, float)
            yaws = yaw_facing(points[:, [0, 2]], centre[[0, 2]])
            view_points = [
                ObjectViewLocation(AgentState(_round(p), _round(quat_from_yaw(float(y)))), None) for p, y in zip(points, yaws)
            ]
            goals.append(
                ObjectGoal(
                    position=_round(centre),
                    radius=None,
                    object_id=int(obj.instance_id),
                    object_name=f"{category}_{obj.instance_id}",
                    object_name_id=None,
                    object_category=category,
                    room_id=obj.room or None,
                    room_name=rooms.get(obj.room),
                    view_points=view_points,
                )
            )
        if goals:
            out[goals_key(scene_path, category)] = goals
    return out


def _ratio_sample_rate(ratio: float) -> float:
    """habitat's ``_ratio_sample_rate``: keep probability of a near-straight episode."""
    return 20.0 * (ratio - 0.98) ** 2


def generate_episodes(
    scene: Scene,
    grid: NavGrid,
    *,
    num_episodes: int,
    rng: np.random.Generator,
    categories: Sequence[str] | None = None,
    min_geodesic: float = 1.0,
    max_geodesic: float = 30.0,
    min_geodesic_to_euclid_ratio: float = 1.05,
    goal_visible_from_start_max_fraction: float = 0.3,
    visible_keep_probability: float = 0.05,
    goals_by_category: Mapping[str, list[ObjectGoal]] | None = None,
    scene_path: str | None = None,
    view_point_radius: float = 1.0,
    camera_height: float = 0.88,
    sensor_range: float = 5.0,
    max_attempts: int | None = None,
    first_episode_id: int = 0,
) -> list[ObjectNavEpisode]:
    """ObjectNav episodes in one scene (see the module docstring for the filters).

    ``categories``: goal categories to draw from (default: every object category in the scene that
    has a goal with a view point), each episode's category drawn uniformly among them.
    A start from which a goal object is in line of sight (``is_goal_visible_from`` within
    ``sensor_range``) is kept with probability ``visible_keep_probability`` and only while such
    episodes stay within ``goal_visible_from_start_max_fraction`` of ``num_episodes``.
    Returns fewer episodes (with a warning) when ``max_attempts`` runs out.
    """
    scene_path = scene_path or f"{scene.scene_id}.glb"
    if goals_by_category is None:
        goals_by_category = build_goals_by_category(
            scene, grid, categories=categories, scene_path=scene_path, view_point_radius=view_point_radius, camera_height=camera_height
        )
    available = {g[0].object_category: key for key, g in goals_by_category.items() if g and goals_key(scene_path, g[0].object_category) == key}
    wanted = sorted(categories) if categories is not None else sorted(available)
    usable = [c for c in wanted if c in available]
    if not usable:
        raise EpisodeGenerationError(_one_line(
            f"scene {scene.scene_id!r} has no goal object with a view point for {', '.join(wanted) or 'any category'}"
        ))
    largest = np.argwhere(grid.largest_component_mask)
    if len(largest) == 0:
        raise EpisodeGenerationError(f"scene {scene.scene_id!r} has no navigable cell")

    per_category = {}
    for c in usable:
        goals = goals_by_category[available[c]]
        points = np.concatenate([g.view_point_positions() for g in goals])
        per_category[c] = {
            "goals": goals,
            "points": points,
            "field": grid.distance_field(points),
            "object_fields": [grid.distance_field(g.view_point_positions()) for g in goals],
            "ids": [int(g.object_id) for g in goals],
        }

    max_visible = int(math.floor(goal_visible_from_start_max_fraction * num_episodes + 1e-9))
    max_attempts = max_attempts if max_attempts is not None else 300 * max(num_episodes, 1)
    episodes: list[ObjectNavEpisode] = []
    visible_count = 0
    rejected: dict[str, int] = {"distance": 0, "ratio": 0, "visible": 0}
    attempts = 0
    while len(episodes) < num_episodes and attempts < max_attempts:
        attempts += 1
        category = usable[int(rng.integers(len(usable)))]
        info = per_category[category]
        cell = largest[int(rng.integers(len(largest)))]
        start = np.array(_round(grid.cell_to_world(cell)))
        quick = grid.field_value(info["field"], start)
        # The marching field overestimates slightly; the exact path decides.
        if not np.isfinite(quick) or quick < min_geodesic - 0.5 or quick > max_geodesic * 1.1 + 0.5:
            rejected["distance"] += 1
            continue
        geodesic = grid.geodesic_distance(start, info["points"])
        if not (min_geodesic <= geodesic <= max_geodesic):
            rejected["distance"] += 1
            continue
        euclid_vp = float(np.min(np.linalg.norm(info["points"][:, [0, 2]] - start[[0, 2]], axis=1)))
        ratio = geodesic / max(euclid_vp, 1e-9)
        if ratio < min_geodesic_to_euclid_ratio and rng.random() > _ratio_sample_rate(ratio):
            rejected["ratio"] += 1
            continue
        visible = is_goal_visible_from(scene, grid, start, info["ids"], max_range=sensor_range, camera_height=camera_height)
        if visible:
            if visible_count + 1 > max_visible or rng.random() >= visible_keep_probability:
                rejected["visible"] += 1
                continue
        object_distances = [grid.field_value(f, start) for f in info["object_fields"]]
        closest = int(np.argmin(object_distances))
        goal = info["goals"][closest]
        euclid = float(np.linalg.norm(start - np.asarray(goal.position, float)))
        yaw = float(rng.uniform(0.0, 2.0 * math.pi))
        visible_count += int(visible)
        episodes.append(
            ObjectNavEpisode(
                episode_id=str(first_episode_id + len(episodes)),
                scene_id=scene_path,
                start_position=[float(v) for v in start],
                start_rotation=_round(quat_from_yaw(yaw)),
                object_category=category,
                info={
                    "geodesic_distance": float(round(geodesic, DECIMALS)),
                    "euclidean_distance": float(round(euclid, DECIMALS)),
                    "closest_goal_object_id": int(goal.object_id),
                    "goal_visible_from_start": bool(visible),
                },
                goals=info["goals"],
            )
        )
    if len(episodes) < num_episodes:
        logger.warning(
            "%s: made %d of %d episodes in %d attempts (rejected: %s)", scene.scene_id, len(episodes), num_episodes, attempts, rejected
        )
    else:
        logger.debug("%s: %d episodes in %d attempts (rejected: %s)", scene.scene_id, len(episodes), attempts, rejected)
    return episodes


def generate_scene_dataset(
    scene: Scene,
    grid: NavGrid,
    *,
    num_episodes: int,
    rng: np.random.Generator,
    categories: Sequence[str] | None = None,
    category_to_task_category_id: Mapping[str, int] | None = None,
    scene_path: str | None = None,
    episode_categories: Sequence[str] | None = None,
    **generate_kwargs: Any,
) -> ObjectNavDataset:
    """One scene's episodes with its ``goals_by_category`` and category maps, as a dataset.

    Goals are written for ``categories`` (default: every object category in the scene, so any of
    them can be asked for later); episodes draw their goal from ``episode_categories`` where given
    (those the scene has; e.g. HM3D's six), else from all.

    ``category_to_task_category_id`` defaults to the scene's own category ids; pass one table for all
    scenes of a split (the ``objectgoal`` observation must mean the same in every scene).
    """
    scene_path = scene_path or f"{scene.scene_id}.glb"
    goals = build_goals_by_category(
        scene,
        grid,
        categories=categories,
        scene_path=scene_path,
        view_point_radius=generate_kwargs.get("view_point_radius", 1.0),
        camera_height=generate_kwargs.get("camera_height", 0.88),
    )
    draw_from = categories
    if episode_categories is not None:
        present_goals = {g[0].object_category for g in goals.values() if g}
        draw_from = [c for c in episode_categories if c in present_goals] or None
    episodes = generate_episodes(
        scene, grid, num_episodes=num_episodes, rng=rng, categories=draw_from, goals_by_category=goals, scene_path=scene_path, **generate_kwargs
    )
    present = sorted({g[0].object_category for g in goals.values() if g})
    if category_to_task_category_id is None:
        task_ids = {c: int(scene.categories[c]) for c in present}
    else:
        missing = [c for c in present if c not in category_to_task_category_id]
        if missing:
            raise UnknownGoalError(_one_line(f"category_to_task_category_id lacks {', '.join(missing)}"))
        task_ids = {c: int(category_to_task_category_id[c]) for c in present}
    return ObjectNavDataset(
        episodes=episodes,
        category_to_task_category_id=task_ids,
        category_to_scene_annotation_category_id={c: int(scene.categories.get(c, 0)) for c in present},
        goals_by_category=goals,
    )
