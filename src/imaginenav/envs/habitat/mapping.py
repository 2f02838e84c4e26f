"""Pure conversions between habitat-lab's observations, metrics, actions and agent states and ours.

Frames (``core.geometry``): habitat's world is ours (y up, an agent at identity faces -z). The
*episode frame* of ``core.observations`` has its origin at the episode's start position, y up, and
the start heading facing -z; habitat's ``gps`` ``[forward, right]`` is the point ``(right, 0, -forward)``
of it and ``compass`` its heading. Quaternions are ``[x, y, z, w]`` lists, as habitat's episode files.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from imaginenav.core.geometry import gps_compass, heading_vectors, quat_from_yaw, wrap_angle, yaw_from_quat
from imaginenav.core.observations import camera_key
from imaginenav.core.types import Action

__all__ = [
    "HABITAT_ACTION_NAMES",
    "HABITAT_METRIC_KEYS",
    "to_habitat_action",
    "habitat_action_id",
    "depth_to_metres",
    "map_observations",
    "map_metrics",
    "quat_to_xyzw",
    "agent_state_to_world",
    "world_to_episode",
    "episode_to_world",
    "episode_gps_compass",
    "instance_category_lut",
    "goal_id_offset",
    "our_category_table",
]

HABITAT_ACTION_NAMES: dict[Action, str] = {
    # habitat-lab's config/habitat/task/objectnav.yaml lists the task actions in this order.
    Action.STOP: "stop",
    Action.MOVE_FORWARD: "move_forward",
    Action.TURN_LEFT: "turn_left",
    Action.TURN_RIGHT: "turn_right",
    Action.LOOK_UP: "look_up",
    Action.LOOK_DOWN: "look_down",
}
_NAME_TO_ACTION = {name: action for action, name in HABITAT_ACTION_NAMES.items()}

HABITAT_METRIC_KEYS = ("distance_to_goal", "success", "spl", "soft_spl")


def _as_action(action: Any) -> Action:
    if isinstance(action, Mapping):
        if "action" not in action:
            raise ValueError(f"action dict needs an 'action' key, got keys {sorted(action)}")
        action = action["action"]
    if isinstance(action, str):
        key = action.strip().lower()
        if key in _NAME_TO_ACTION:
            return _NAME_TO_ACTION[key]
        raise ValueError(f"unknown action name {action!r}; habitat's are {list(_NAME_TO_ACTION)}")
    try:
        return Action(int(action))
    except (TypeError, ValueError):
        raise ValueError(f"unknown action {action!r}; ids are {[int(a) for a in Action]}") from None


def to_habitat_action(action: Any) -> str:
    """Our action (id, ``Action``, name, or ``{"action": ...}``) -> habitat's task action name."""
    return HABITAT_ACTION_NAMES[_as_action(action)]


def habitat_action_id(action: Any) -> int:
    """The index of the action in habitat's ObjectNav task action space (the same as ours)."""
    return int(_as_action(action))


def goal_id_offset(habitat_table: Mapping[str, int]) -> int:
    """1 when habitat's category table uses id 0 (HM3D: chair = 0), else 0.

    Our contract reserves category id 0 for "no object" in ``category`` images, so such a table is
    shifted by one everywhere (``objectgoal``, ``category``, ``category_table``) in one place: here.
    """
    return 1 if any(int(v) == 0 for v in habitat_table.values()) else 0


def our_category_table(habitat_table: Mapping[str, int]) -> dict[str, int]:
    """habitat's ``category_to_task_category_id`` with ``goal_id_offset`` applied."""
    offset = goal_id_offset(habitat_table)
    return {str(name): int(cat) + offset for name, cat in habitat_table.items()}


def depth_to_metres(depth: np.ndarray, min_depth: float, max_depth: float, normalized: bool) -> np.ndarray:
    """habitat's depth ((H, W) or (H, W, 1); in [0, 1] when ``normalized``) -> (H, W, 1) float32 metres."""
    d = np.asarray(depth, dtype=np.float32)
    if d.ndim == 2:
        d = d[:, :, None]
    if d.ndim != 3 or d.shape[2] != 1:
        raise ValueError(f"depth must be (H, W) or (H, W, 1), got shape {d.shape}")
    if normalized:
        d = min_depth + d * (max_depth - min_depth)
    return np.clip(d, min_depth, max_depth).astype(np.float32)


def _rgb(value: Any) -> np.ndarray:
    rgb = np.asarray(value)
    if rgb.ndim != 3 or rgb.shape[2] < 3:
        raise ValueError(f"rgb must be (H, W, 3) or (H, W, 4), got shape {rgb.shape}")
    return np.ascontiguousarray(rgb[:, :, :3]).astype(np.uint8)


def _labels(value: Any) -> np.ndarray:
    labels = np.asarray(value)
    if labels.ndim == 2:
        labels = labels[:, :, None]
    return labels.astype(np.int32)


def map_observations(
    obs: Mapping[str, Any],
    *,
    min_depth: float = 0.5,
    max_depth: float = 5.0,
    depth_normalized: bool = False,
    num_cameras: int = 1,
    category_lut: np.ndarray | None = None,
    goal_offset: int = 0,
) -> dict[str, np.ndarray]:
    """habitat-lab observations -> ours (``core.observations``): dtypes, shapes, depth in metres.

    Rig cameras ``k = 1 .. num_cameras-1`` are read from ``rgb_k`` / ``depth_k`` / ``semantic_k``.
    With ``category_lut`` (instance id -> category id, see ``instance_category_lut``) a semantic
    image also gives ``category``. ``goal_offset`` (see ``goal_id_offset``) is added to ``objectgoal``.
    """
    out: dict[str, np.ndarray] = {}
    for k in range(num_cameras):
        rgb_key, depth_key, sem_key = camera_key("rgb", k), camera_key("depth", k), camera_key("semantic", k)
        if rgb_key in obs:
            out[rgb_key] = _rgb(obs[rgb_key])
        if depth_key in obs:
            out[depth_key] = depth_to_metres(obs[depth_key], min_depth, max_depth, depth_normalized)
        if sem_key in obs:
            sem = _labels(obs[sem_key])
            out[sem_key] = sem
            if category_lut is not None:
                ids = np.clip(sem, 0, len(category_lut) - 1)
                out[camera_key("category", k)] = np.where(sem < len(category_lut), category_lut[ids], 0).astype(np.int32)
    if "objectgoal" in obs:
        out["objectgoal"] = np.asarray(obs["objectgoal"]).reshape(1).astype(np.int64) + int(goal_offset)
    if "gps" in obs:
        out["gps"] = np.asarray(obs["gps"], dtype=np.float32).reshape(-1)[:2]
    if "compass" in obs:
        out["compass"] = np.asarray(obs["compass"], dtype=np.float32).reshape(1)
    return out


def map_metrics(metrics: Mapping[str, Any]) -> dict[str, float]:
    """habitat-lab's ``get_metrics()`` -> our scalar metrics (habitat's names; non-scalars dropped)."""
    out: dict[str, float] = {}
    for key, value in metrics.items():
        if isinstance(value, (bool, int, float, np.integer, np.floating)) or (isinstance(value, np.ndarray) and value.size == 1):
            out[key] = float(np.asarray(value).reshape(-1)[0])
    for key in HABITAT_METRIC_KEYS:
        out.setdefault(key, float("nan"))
    return out


def quat_to_xyzw(rotation: Any) -> list[float]:
    """A rotation as ``[x, y, z, w]``: from numpy-quaternion, magnum, or an ``[x, y, z, w]`` sequence."""
    if all(hasattr(rotation, a) for a in ("w", "x", "y", "z")) and not isinstance(rotation, np.ndarray):
        return [float(rotation.x), float(rotation.y), float(rotation.z), float(rotation.w)]
    if hasattr(rotation, "vector") and hasattr(rotation, "scalar"):  # magnum.Quaternion
        v = rotation.vector
        return [float(v[0]), float(v[1]), float(v[2]), float(rotation.scalar)]
    values = [float(v) for v in np.asarray(rotation, dtype=float).reshape(-1)]
    if len(values) != 4:
        raise ValueError(f"a rotation quaternion needs 4 numbers [x, y, z, w], got {values}")
    return values


def agent_state_to_world(position: Sequence[float], rotation: Any) -> tuple[np.ndarray, float]:
    """habitat agent state (position, quaternion) -> (world position, heading about +y)."""
    return np.asarray(position, dtype=float).reshape(3), yaw_from_quat(quat_to_xyzw(rotation))


def world_to_episode(
    start_position: Sequence[float], start_rotation: Any, position: ArrayLike, yaw: float
) -> tuple[np.ndarray, float]:
    """World (position, heading) -> episode frame (position ``(right, up, -forward)``, heading)."""
    start = np.asarray(start_position, dtype=float)
    start_yaw = yaw_from_quat(quat_to_xyzw(start_rotation))
    forward, right = heading_vectors(start_yaw)
    delta = np.asarray(position, dtype=float) - start
    return np.array([delta @ right, delta[1], -(delta @ forward)]), wrap_angle(yaw - start_yaw)


def episode_to_world(
    start_position: Sequence[float], start_rotation: Any, position: ArrayLike, yaw: float
) -> tuple[np.ndarray, float, list[float]]:
    """Episode frame (position, heading) -> world (position, heading, quaternion ``[x, y, z, w]``)."""
    start = np.asarray(start_position, dtype=float)
    start_yaw = yaw_from_quat(quat_to_xyzw(start_rotation))
    forward, right = heading_vectors(start_yaw)
    p = np.asarray(position, dtype=float).reshape(3)
    world = start + p[0] * right + p[1] * np.array([0.0, 1.0, 0.0]) - p[2] * forward
    world_yaw = wrap_angle(start_yaw + yaw)
    return world, world_yaw, quat_from_yaw(world_yaw)


def episode_gps_compass(
    start_position: Sequence[float], start_rotation: Any, position: Sequence[float], rotation: Any
) -> tuple[np.ndarray, float]:
    """What habitat's ``gps`` and ``compass`` sensors read for an agent state (``core.geometry.gps_compass``)."""
    start_yaw = yaw_from_quat(quat_to_xyzw(start_rotation))
    pos, yaw = agent_state_to_world(position, rotation)
    return gps_compass(start_position, start_yaw, pos, yaw)


def _normalise_name(name: str) -> str:
    return " ".join(name.lower().replace("_", " ").replace("-", " ").split())


# Scene-annotation names that mean one of HM3D's six goal categories (HM3D-Semantics uses raw names).
_CATEGORY_SYNONYMS = {
    "tv monitor": ("tv", "monitor", "television", "tv monitor", "tv screen"),
    "plant": ("plant", "potted plant", "houseplant"),
    "sofa": ("sofa", "couch"),
    "chair": ("chair",),
    "bed": ("bed",),
    "toilet": ("toilet",),
}


def instance_category_lut(objects: Iterable[tuple[int, str]], category_table: Mapping[str, int]) -> np.ndarray:
    """LUT from semantic instance id to the dataset's category id (0: none) from scene annotations.

    ``objects`` are ``(instance_id, category_name)`` pairs (habitat-sim's ``semantic_scene.objects``:
    ``obj.semantic_id``, ``obj.category.name()``). A name matches a category by its normalised name
    or, for HM3D's six goal categories, by a short list of synonyms. ``category_table`` is ours
    (``our_category_table``: no id 0), so 0 in the LUT means "not a goal category".
    """
    names: dict[str, int] = {}
    for cat_name, cat_id in category_table.items():
        key = _normalise_name(cat_name)
        names[key] = int(cat_id)
        for synonym in _CATEGORY_SYNONYMS.get(key, ()):
            names.setdefault(synonym, int(cat_id))
    pairs = [(int(i), names.get(_normalise_name(str(n)), 0)) for i, n in objects]
    size = max([i for i, _ in pairs] + [0]) + 1
    lut = np.zeros(size, np.int32)
    for instance, cat in pairs:
        if instance >= 0:
            lut[instance] = cat
    return lut
