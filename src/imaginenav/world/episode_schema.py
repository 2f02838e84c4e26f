"""ObjectNav episodes, goals and datasets as habitat-lab holds them, and the errors of reading them.

The format is habitat-lab's ``ObjectNav-v1`` (``habitat/datasets/object_nav/object_nav_dataset.py``
and ``habitat/tasks/nav/object_nav_task.py``), field for field and in its order:

* an episode: ``episode_id, scene_id, scene_dataset_config, additional_obj_config_paths,
  start_position [x, y, z], start_rotation [x, y, z, w], info {geodesic_distance,
  euclidean_distance, closest_goal_object_id, ...}, goals, start_room, shortest_paths,
  object_category``;
* a goal (``ObjectGoal``): ``position, radius, object_id, object_name, object_name_id,
  object_category, room_id, room_name, view_points: [{agent_state: {position, rotation}, iou}]``;
* a dataset's ``goals_by_category`` is keyed ``"{basename(scene_id)}_{category}"``; episodes
  carry ``goals: []`` and find theirs by that key.

``view_points[].iou`` is ``null``: view points here come from line of sight, not a rendered overlap.
Files on disk: ``world.episode_io``. Imports ``core.errors`` and numpy.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from imaginenav.core.errors import DatasetError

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
    "UnknownEpisodeError",
    "scene_basename",
    "goals_key",
    "one_line",
]


# ---------------------------------------------------------------------------------------------------
# Errors
# ---------------------------------------------------------------------------------------------------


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


class UnknownEpisodeError(DatasetError, KeyError):
    """An episode id the split does not hold (``--episode``, ``episode_ids``)."""


def one_line(text: str) -> str:
    """``text`` with every run of whitespace (newlines included) made one space."""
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
    """The scene's file name without folders and extensions: ``"scenes/house_3.glb"`` -> ``"house_3"``.

    A content file's name and the stem ``goals_by_category`` keys are matched by (habitat's
    ``os.path.basename``, so a path ending in a separator has an empty basename).
    """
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
            matches = [
                k
                for k in self.goals_by_category
                if scene_basename(k[: -len(category) - 1]) == stem and k.endswith("_" + category)
            ]
            if len(matches) == 1:
                goals = self.goals_by_category[matches[0]]
        if goals is None:
            have = self.categories_in_scene(scene_id) or sorted({k for k in self.category_to_task_category_id})
            raise UnknownGoalError(
                one_line(f"no goals for category {category!r} in scene {scene_id!r}; it has: {', '.join(have) or 'none'}")
            )
        return goals

    def extend(self, other: ObjectNavDataset) -> None:
        """Add another dataset's episodes and goals (category maps must agree where they overlap)."""
        for name, mine, theirs in (
            ("category_to_task_category_id", self.category_to_task_category_id, other.category_to_task_category_id),
            (
                "category_to_scene_annotation_category_id",
                self.category_to_scene_annotation_category_id,
                other.category_to_scene_annotation_category_id,
            ),
        ):
            clash = [c for c in theirs if c in mine and mine[c] != theirs[c]]
            if clash:
                raise DatasetFormatError(one_line(f"cannot merge datasets: {name} differs for {', '.join(sorted(clash))}"))
            mine.update(theirs)
        self.episodes.extend(other.episodes)
        self.goals_by_category.update(other.goals_by_category)
