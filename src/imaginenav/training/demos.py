"""Habitat-Web ObjectNav demonstrations (``objectnav_mp3d_70k``): read and write.

The files are habitat-lab ObjectNav datasets (``ObjectNavDatasetV2`` in the Habitat-Web baselines,
habitat-lab's ``ObjectNavDatasetV1`` layout) whose episodes carry a ``reference_replay``:

``{split}/{split}.json.gz``
    ``{"episodes": [], "category_to_task_category_id": {...},
    "category_to_scene_annotation_category_id": {...}}`` (older files name the second table
    ``category_to_mp3d_category_id``); it may hold the episodes itself instead of ``content/``.
``{split}/content/{scene}.json.gz``
    ``{"episodes": [...], "goals_by_category": {"{scene}.glb_{category}": [goal, ...]}, ...}``
    (the path pattern can be overridden by the split file's ``content_scenes_path``).

One episode (``ObjectGoalNavEpisode``): ``episode_id``, ``scene_id`` (e.g.
``"mp3d/17DRP5sb8fy/17DRP5sb8fy.glb"``), ``start_position`` ``[x, y, z]``, ``start_rotation``
``[x, y, z, w]``, ``object_category``, ``info``, ``goals`` (``[]``: they live in
``goals_by_category``), ``reference_replay``, plus ``is_thda``, ``scene_dataset``, ``attempts``...

``reference_replay`` is a list of ``ReplayActionSpec`` ``{"action": str, "agent_state":
AgentStateSpec | None}`` with ``AgentStateSpec`` ``{"position": [x, y, z], "rotation": [x, y, z, w],
"sensor_data": {uuid: {"position"|"translation": [...], "rotation": [x, y, z, w]}}}``. Entry 0 is a
placeholder ``"STOP"`` holding the start state; entry ``i >= 1`` is the action taken at step ``i``
and the agent's state *after* it (habitat-web's replay script steps ``reference_replay[1:]``), so
state ``i`` is where frame ``i`` was seen. Actions are habitat's task action names (``"STOP"``,
``"MOVE_FORWARD"``, ``"TURN_LEFT"``, ``"TURN_RIGHT"``, ``"LOOK_UP"``, ``"LOOK_DOWN"``); the raw
camel-case names of the collection logs (``"moveForward"``...) are accepted too. Rotations are
habitat's ``[x, y, z, w]`` coefficients; ``sensor_data`` poses are relative to the agent's body
(habitat-sim sensor nodes), and only their pitch is used here.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from imaginenav.core.errors import DatasetError
from imaginenav.core.files import atomic_write_bytes, gzip_bytes, read_json_gz
from imaginenav.core.geometry import yaw_from_quat
from imaginenav.core.types import Action
from imaginenav.world.episode_schema import goals_key, scene_basename

__all__ = [
    "DemoFormatError",
    "ReplayStep",
    "DemoEpisode",
    "DemoDataset",
    "Trajectory",
    "action_id",
    "action_name",
    "read_demonstrations",
    "read_episode_file",
    "write_demonstrations",
    "demo_episode",
    "trajectory_from_episode",
    "iter_trajectories",
    "pitch_from_quat",
]

log = logging.getLogger(__name__)

CONTENT_SCENES_PATH_FIELD = "content_scenes_path"
DEFAULT_CONTENT_SCENES_PATH = "{data_path}/content/{scene}.json.gz"

# Fields of habitat's ObjectGoalNavEpisode that this module reads into attributes; any other key
# of an episode is kept in DemoEpisode.extra and written back unchanged.
_EPISODE_FIELDS = (
    "episode_id",
    "scene_id",
    "start_position",
    "start_rotation",
    "object_category",
    "info",
    "goals",
    "reference_replay",
)

_CAMEL_ACTIONS = {
    "stop": Action.STOP,
    "moveforward": Action.MOVE_FORWARD,
    "turnleft": Action.TURN_LEFT,
    "turnright": Action.TURN_RIGHT,
    "lookup": Action.LOOK_UP,
    "lookdown": Action.LOOK_DOWN,
}


class DemoFormatError(DatasetError, ValueError):
    """A demonstration file or episode that does not follow the Habitat-Web layout."""


def action_id(name: str | int) -> int:
    """Habitat's action id of an action name (``"MOVE_FORWARD"``, ``"moveForward"``) or id."""
    if isinstance(name, (int, np.integer)):
        return int(Action(int(name)))
    key = str(name).replace("_", "").lower()
    if key not in _CAMEL_ACTIONS:
        raise DemoFormatError(f"unknown ObjectNav action {name!r}; expected one of {[a.name for a in Action]}")
    return int(_CAMEL_ACTIONS[key])


def action_name(action: int) -> str:
    """The task action name habitat's datasets store (``"MOVE_FORWARD"``)."""
    return Action(int(action)).name


def pitch_from_quat(quat: Sequence[float]) -> float:
    """Pitch (radians, positive up) of a camera rotation ``[x, y, z, w]``, from where it sends ``-z``.

    The vertical part of the viewing direction does not depend on a yaw before or after, so this
    is the same whether the rotation is the sensor's local one or its world one.
    """
    x, y, z, w = (float(v) for v in quat)
    forward_y = -(2.0 * (y * z - w * x))
    return math.asin(max(-1.0, min(1.0, forward_y)))


@dataclass
class ReplayStep:
    """One ``ReplayActionSpec``: the action and the agent state after it."""

    action: str
    """Habitat task action name; entry 0 of a replay is the placeholder ``"STOP"``."""
    position: list[float] | None = None
    """Agent position ``[x, y, z]`` (world, metres), or None where the file has no agent_state."""
    rotation: list[float] | None = None
    """Agent rotation ``[x, y, z, w]``."""
    sensor_data: dict[str, Any] | None = None
    """Per-sensor poses relative to the body: ``{uuid: {"position", "rotation"}}``."""

    @staticmethod
    def from_json(entry: Mapping[str, Any], where: str) -> ReplayStep:
        if not isinstance(entry, Mapping) or "action" not in entry:
            raise DemoFormatError(f"{where}: a reference_replay entry needs an 'action', got {entry!r:.80}")
        state = entry.get("agent_state")
        if state is None:
            return ReplayStep(action=str(entry["action"]))
        if not isinstance(state, Mapping):
            raise DemoFormatError(f"{where}: agent_state must be an object or null")
        return ReplayStep(
            action=str(entry["action"]),
            position=None if state.get("position") is None else [float(v) for v in state["position"]],
            rotation=None if state.get("rotation") is None else [float(v) for v in state["rotation"]],
            sensor_data=state.get("sensor_data"),
        )

    def to_json(self) -> dict[str, Any]:
        if self.position is None and self.rotation is None and self.sensor_data is None:
            return {"action": self.action, "agent_state": None}
        return {
            "action": self.action,
            "agent_state": {"position": self.position, "rotation": self.rotation, "sensor_data": self.sensor_data},
        }


@dataclass
class DemoEpisode:
    """An ObjectNav episode with its human demonstration."""

    episode_id: str
    scene_id: str
    start_position: list[float]
    start_rotation: list[float]
    object_category: str
    reference_replay: list[ReplayStep]
    info: dict[str, Any] = field(default_factory=dict)
    goals: list[Any] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    """Other episode fields of the file (``is_thda``, ``scene_dataset``, ``attempts``...), kept as read."""

    @staticmethod
    def from_json(raw: Mapping[str, Any], where: str) -> DemoEpisode:
        missing = [k for k in ("episode_id", "scene_id", "start_position", "start_rotation") if k not in raw]
        if missing:
            raise DemoFormatError(f"{where}: episode lacks {', '.join(missing)}")
        where = f"{where} episode {raw['episode_id']}"
        replay_raw = raw.get("reference_replay")
        if replay_raw is None:
            raise DemoFormatError(f"{where}: no reference_replay (not a demonstration dataset?)")
        replay = [ReplayStep.from_json(entry, f"{where} step {i}") for i, entry in enumerate(replay_raw)]
        object_category = raw.get("object_category")
        if object_category is None and raw.get("goals"):
            object_category = raw["goals"][0].get("object_category")
        return DemoEpisode(
            episode_id=str(raw["episode_id"]),
            scene_id=str(raw["scene_id"]),
            start_position=[float(v) for v in raw["start_position"]],
            start_rotation=[float(v) for v in raw["start_rotation"]],
            object_category=str(object_category) if object_category is not None else "",
            reference_replay=replay,
            info=dict(raw.get("info") or {}),
            goals=list(raw.get("goals") or []),
            extra={k: v for k, v in raw.items() if k not in _EPISODE_FIELDS},
        )

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "episode_id": self.episode_id,
            "scene_id": self.scene_id,
            "start_position": [float(v) for v in self.start_position],
            "start_rotation": [float(v) for v in self.start_rotation],
            "info": self.info,
            "goals": self.goals,
            "start_room": None,
            "shortest_paths": None,
            "object_category": self.object_category,
            "reference_replay": [step.to_json() for step in self.reference_replay],
            "is_thda": False,
            "scene_dataset": "mp3d",
        }
        out.update(self.extra)
        return out

    @property
    def goals_key(self) -> str:
        """habitat's key into ``goals_by_category``: ``"{basename(scene_id)}_{category}"``."""
        return goals_key(self.scene_id, self.object_category)


@dataclass
class DemoDataset:
    """The episodes of one split, with the category tables and goals of its files."""

    episodes: list[DemoEpisode]
    category_to_task_category_id: dict[str, int] = field(default_factory=dict)
    category_to_scene_annotation_category_id: dict[str, int] = field(default_factory=dict)
    goals_by_category: dict[str, list[Any]] = field(default_factory=dict)
    """Raw goal dicts as in the files (habitat's ObjectGoal layout)."""
    files: list[str] = field(default_factory=list)
    """The json.gz files read, in order."""


@dataclass
class Trajectory:
    """The poses of one demonstration, frame by frame (frame 0: the start)."""

    episode_id: str
    scene_id: str
    positions: np.ndarray
    """(N, 3) float64 world positions, metres."""
    yaws: np.ndarray
    """(N,) float64 headings about +y, radians CCW (``core.geometry.yaw_from_quat``)."""
    actions: np.ndarray
    """(N,) int64 habitat action ids; ``actions[i]`` led to frame ``i`` (``actions[0]``: the placeholder STOP)."""
    pitches: np.ndarray | None = None
    """(N,) camera pitch, radians positive up, from the rgb sensor's rotation (0 where unknown)."""
    object_category: str = ""

    def __post_init__(self) -> None:
        self.positions = np.asarray(self.positions, dtype=np.float64).reshape(-1, 3)
        self.yaws = np.asarray(self.yaws, dtype=np.float64).reshape(-1)
        self.actions = np.asarray(self.actions, dtype=np.int64).reshape(-1)
        n = len(self.positions)
        self.pitches = np.zeros(n) if self.pitches is None else np.asarray(self.pitches, dtype=np.float64).reshape(-1)
        if not (len(self.yaws) == len(self.actions) == len(self.pitches) == n):
            raise DemoFormatError(
                f"trajectory {self.episode_id}: positions, yaws, actions and pitches differ in length "
                f"({n}, {len(self.yaws)}, {len(self.actions)}, {len(self.pitches)})"
            )

    def __len__(self) -> int:
        return len(self.positions)

    @property
    def house(self) -> str:
        return scene_basename(self.scene_id)


# -- reading --------------------------------------------------------------------------------------


def _load_json_gz(path: Path) -> dict[str, Any]:
    try:
        data = read_json_gz(path)
    except FileNotFoundError:
        raise DemoFormatError(f"demonstration file not found: {path}") from None
    except (OSError, EOFError, ValueError) as exc:
        raise DemoFormatError(f"cannot read demonstration file {path}: {exc}") from exc
    if not isinstance(data, dict) or "episodes" not in data:
        raise DemoFormatError(f"{path} is not an ObjectNav dataset file (no 'episodes' list)")
    return data


def read_episode_file(path: str | os.PathLike) -> tuple[list[DemoEpisode], dict[str, Any]]:
    """The episodes of one json.gz file and the file's other top-level fields."""
    path = Path(path)
    data = _load_json_gz(path)
    episodes = [DemoEpisode.from_json(raw, str(path)) for raw in data["episodes"]]
    return episodes, {k: v for k, v in data.items() if k != "episodes"}


def _split_file(path: Path, split: str | None) -> Path:
    if path.is_file():
        return path
    if path.is_dir():
        if split is None:
            candidates = sorted(p for p in path.iterdir() if p.is_dir() and (p / f"{p.name}.json.gz").is_file())
            if (path / f"{path.name}.json.gz").is_file():
                return path / f"{path.name}.json.gz"
            names = ", ".join(p.name for p in candidates) or "none found"
            raise DemoFormatError(f"{path} is a dataset root: name a split ({names})")
        for candidate in (path / split / f"{split}.json.gz", path / f"{split}.json.gz"):
            if candidate.is_file():
                return candidate
        raise DemoFormatError(f"no split file {split}/{split}.json.gz under {path}")
    raise DemoFormatError(f"demonstration path not found: {path}")


def read_demonstrations(path: str | os.PathLike, split: str | None = None, *, scenes: Iterable[str] | None = None) -> DemoDataset:
    """Read a split: ``path`` is the split's json.gz, its folder, or the dataset root with ``split``.

    The episodes come from the split file itself and from every ``content/{scene}.json.gz`` beside
    it (sorted by name), as habitat's ``ObjectNavDatasetV1`` loads them. ``scenes`` limits the
    content files read to those houses (``world.episodes.scene_basename`` names).
    """
    split_path = _split_file(Path(path), split)
    top = _load_json_gz(split_path)
    dataset = DemoDataset(episodes=[], files=[str(split_path)])
    _merge_top_level(dataset, top)
    dataset.episodes.extend(DemoEpisode.from_json(raw, str(split_path)) for raw in top["episodes"])

    wanted = None if scenes is None else {scene_basename(s) for s in scenes}
    pattern = top.get(CONTENT_SCENES_PATH_FIELD, DEFAULT_CONTENT_SCENES_PATH)
    data_path = split_path.parent
    content_dir = Path(pattern.format(data_path=str(data_path), scene="__scene__")).parent
    if content_dir.is_dir():
        suffix = pattern.rsplit("{scene}", 1)[-1]
        for content_file in sorted(content_dir.glob(f"*{suffix}")):
            scene = content_file.name[: -len(suffix)] if suffix else content_file.stem
            if wanted is not None and scene_basename(scene) not in wanted:
                continue
            episodes, rest = read_episode_file(content_file)
            _merge_top_level(dataset, rest)
            dataset.episodes.extend(episodes)
            dataset.files.append(str(content_file))
    if wanted is not None:
        dataset.episodes = [ep for ep in dataset.episodes if scene_basename(ep.scene_id) in wanted]
    log.info("read %d demonstration episodes from %d files under %s", len(dataset.episodes), len(dataset.files), data_path)
    return dataset


def _merge_top_level(dataset: DemoDataset, top: Mapping[str, Any]) -> None:
    if "category_to_task_category_id" in top:
        dataset.category_to_task_category_id.update(top["category_to_task_category_id"])
    for key in ("category_to_scene_annotation_category_id", "category_to_mp3d_category_id"):
        if key in top:
            dataset.category_to_scene_annotation_category_id.update(top[key])
    for key, goals in (top.get("goals_by_category") or {}).items():
        dataset.goals_by_category.setdefault(key, goals)


# -- writing --------------------------------------------------------------------------------------


def _write_json_gz(path: Path, data: Mapping[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    # compresslevel 9 as gzip.open's default, which wrote these files before.
    atomic_write_bytes(path, gzip_bytes(json.dumps(data).encode("utf-8"), compresslevel=9))


def write_demonstrations(
    root: str | os.PathLike,
    split: str,
    episodes: Sequence[DemoEpisode],
    *,
    category_to_task_category_id: Mapping[str, int],
    category_to_scene_annotation_category_id: Mapping[str, int] | None = None,
    goals_by_category: Mapping[str, Sequence[Any]] | None = None,
) -> Path:
    """Write a split as Habitat-Web does: ``root/{split}/{split}.json.gz`` + ``content/{scene}.json.gz``.

    ``goals_by_category`` (habitat's ObjectGoal dicts keyed ``"{basename(scene_id)}_{category}"``)
    is needed for habitat-lab itself to load the files; this module's reader does not need it.
    Returns the split file's path.
    """
    split_dir = Path(root) / split
    tables = {
        "category_to_task_category_id": dict(category_to_task_category_id),
        "category_to_scene_annotation_category_id": dict(
            category_to_scene_annotation_category_id
            if category_to_scene_annotation_category_id is not None
            else category_to_task_category_id
        ),
    }
    if set(tables["category_to_task_category_id"]) != set(tables["category_to_scene_annotation_category_id"]):
        raise DemoFormatError("the two category tables must have the same keys (habitat asserts it)")
    by_scene: dict[str, list[DemoEpisode]] = {}
    for episode in episodes:
        by_scene.setdefault(scene_basename(episode.scene_id), []).append(episode)
    goals = dict(goals_by_category or {})
    for scene, scene_episodes in by_scene.items():
        keys = {ep.goals_key for ep in scene_episodes}
        _write_json_gz(
            split_dir / "content" / f"{scene}.json.gz",
            {
                "episodes": [ep.to_json() for ep in scene_episodes],
                "goals_by_category": {k: list(goals[k]) for k in sorted(keys) if k in goals},
                **tables,
            },
        )
    split_path = split_dir / f"{split}.json.gz"
    _write_json_gz(split_path, {"episodes": [], **tables})
    log.info("wrote %d demonstrations in %d scenes to %s", len(episodes), len(by_scene), split_dir)
    return split_path


def demo_episode(
    episode_id: str,
    scene_id: str,
    object_category: str,
    positions: Sequence[Sequence[float]],
    yaws: Sequence[float],
    actions: Sequence[int | str],
    *,
    pitches: Sequence[float] | None = None,
    camera_height: float = 0.88,
    sensor_uuids: Sequence[str] = ("rgb", "depth"),
    info: Mapping[str, Any] | None = None,
) -> DemoEpisode:
    """A demonstration in Habitat-Web's form from per-frame poses (frame 0: the start).

    ``actions[i]`` is the action that led to frame ``i``; ``actions[0]`` is ignored and written as
    the placeholder ``"STOP"``. Each step's ``sensor_data`` holds the cameras' poses relative to the
    body (``camera_height`` up, pitched by ``pitches[i]``), as habitat-sim's sensor nodes give them.
    """
    from imaginenav.core.geometry import quat_from_yaw

    n = len(positions)
    if not (len(yaws) == len(actions) == n) or (pitches is not None and len(pitches) != n):
        raise DemoFormatError(f"episode {episode_id}: positions, yaws, actions (and pitches) must have one entry per frame")
    if n == 0:
        raise DemoFormatError(f"episode {episode_id}: no frames")
    replay = []
    for i in range(n):
        pitch = float(pitches[i]) if pitches is not None else 0.0
        sensor_rotation = [math.sin(pitch / 2.0), 0.0, 0.0, math.cos(pitch / 2.0)]
        replay.append(
            ReplayStep(
                action="STOP" if i == 0 else action_name(action_id(actions[i])),
                position=[float(v) for v in positions[i]],
                rotation=[float(v) for v in quat_from_yaw(float(yaws[i]))],
                sensor_data={
                    uuid: {"position": [0.0, float(camera_height), 0.0], "rotation": sensor_rotation} for uuid in sensor_uuids
                },
            )
        )
    return DemoEpisode(
        episode_id=str(episode_id),
        scene_id=str(scene_id),
        start_position=list(replay[0].position or []),
        start_rotation=list(replay[0].rotation or []),
        object_category=str(object_category),
        reference_replay=replay,
        info=dict(info or {}),
    )


# -- trajectories ---------------------------------------------------------------------------------


def _sensor_pitch(sensor_data: Mapping[str, Any] | None, sensor_uuid: str) -> float:
    if not sensor_data:
        return 0.0
    pose = sensor_data.get(sensor_uuid)
    if pose is None:
        # Some recordings name the colour camera differently; take the first with a rotation.
        pose = next((v for v in sensor_data.values() if isinstance(v, Mapping) and v.get("rotation")), None)
    if not isinstance(pose, Mapping) or pose.get("rotation") is None:
        return 0.0
    return pitch_from_quat(pose["rotation"])


def trajectory_from_episode(episode: DemoEpisode, *, sensor_uuid: str = "rgb") -> Trajectory:
    """The frame-by-frame poses of a demonstration (needs every step's agent_state)."""
    replay = episode.reference_replay
    if not replay:
        raise DemoFormatError(f"episode {episode.episode_id}: empty reference_replay")
    positions, yaws, pitches, actions = [], [], [], []
    for i, step in enumerate(replay):
        position, rotation = step.position, step.rotation
        if i == 0 and position is None:
            position, rotation = episode.start_position, episode.start_rotation
        if position is None or rotation is None:
            raise DemoFormatError(
                f"episode {episode.episode_id}: step {i} has no agent_state (a replay without poses, "
                f"e.g. PIRLNav's HM3D files, must be replayed in a simulator first)"
            )
        if len(position) != 3 or len(rotation) != 4:
            raise DemoFormatError(f"episode {episode.episode_id}: step {i} position/rotation has the wrong length")
        positions.append(position)
        yaws.append(yaw_from_quat(rotation))
        pitches.append(_sensor_pitch(step.sensor_data, sensor_uuid))
        actions.append(action_id(step.action))
    return Trajectory(
        episode_id=episode.episode_id,
        scene_id=episode.scene_id,
        positions=np.array(positions),
        yaws=np.array(yaws),
        actions=np.array(actions),
        pitches=np.array(pitches),
        object_category=episode.object_category,
    )


def iter_trajectories(episodes: Iterable[DemoEpisode], *, skip_invalid: bool = True) -> Iterator[Trajectory]:
    """Trajectories of the episodes; those without poses are skipped with one warning (or raise)."""
    skipped = 0
    first_reason = ""
    for episode in episodes:
        try:
            yield trajectory_from_episode(episode)
        except DemoFormatError as exc:
            if not skip_invalid:
                raise
            skipped += 1
            first_reason = first_reason or str(exc)
    if skipped:
        log.warning("skipped %d demonstrations without usable poses (first: %s)", skipped, first_reason)
