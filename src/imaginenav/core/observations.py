"""The observation contract between env adapters (or a robot driver) and agents.

Every step an agent receives a dict with habitat's keys and shapes:

=============  =====================  ===========================================================
key            shape, dtype           meaning
=============  =====================  ===========================================================
``rgb``        (H, W, 3) uint8        main camera
``depth``      (H, W, 1) float32      z-depth in metres, clipped to the sensor range (habitat's
                                      ``normalize_depth: False``)
``semantic``   (H, W, 1) int32        object instance ids, 0 for none (simulators that have them)
``category``   (H, W, 1) int32        category ids in the dataset's table, 0 for none (an oracle
                                      sensor of the built-in world; habitat's semantic sensor plus
                                      the scene's annotations give the same)
``objectgoal`` (1,) int64             goal category id in the dataset's category table
``gps``        (2,) float32           ``[forward, right]`` from the episode start (habitat's
                                      ``EpisodicGPSSensor``)
``compass``    (1,) float32           heading from the start, CCW positive (``EpisodicCompassSensor``)
=============  =====================  ===========================================================

A rig of cameras adds ``rgb_k``, ``depth_k``, ``semantic_k``, ``category_k`` for camera ``k = 1 .. n-1`` at heading
offset ``rig_headings[k]`` from the body. Intrinsics and the rig's headings are fixed per run and
given to the agent at construction (``CameraSpec``), as a robot driver would.

**Sensing contract.** Every method reads the same: the forward camera (camera 0) on every step,
and the whole rig only when it takes a panorama (at a planning cycle, or when it is given a new
sub-goal). ``SENSING_MODES`` names the two ways an agent may read: ``"forward"`` (that contract) and
``"rig"`` (every camera on every step: the frontier-exploration baseline's sensing, kept as a named
configuration). An env may hand out an observation as a :class:`LazyObservation`, whose camera
entries are rendered the first time they are read (the built-in env: camera 0 and the rest of the
rig as two groups), or as a plain dict with everything rendered (Habitat, a robot driver); both
read the same.

Agents work in the *episode frame*: origin at the start position, y up, the start heading facing
``-z`` (so gps ``[f, r]`` is the point ``(r, 0, -f)``). ``views_from_observations`` turns an
observation into ``View`` objects whose ``camera_to_world`` is in that frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from imaginenav.core.geometry import RelativePose, camera_to_world, pose_from_gps_compass
from imaginenav.core.types import Intrinsics, View

__all__ = [
    "SENSING_MODES",
    "check_sensing",
    "LazyObservation",
    "forward_view",
    "CameraSpec",
    "camera_key",
    "episode_position",
    "agent_pose",
    "views_from_observations",
    "heading_of_camera",
]


@dataclass(frozen=True)
class CameraSpec:
    """What an agent must know about its cameras."""

    intrinsics: Intrinsics
    camera_height: float = 0.88
    min_depth: float = 0.5
    max_depth: float = 5.0
    rig_headings: tuple[float, ...] = (0.0,)
    """Heading offset of each camera from the body, radians CCW; camera 0 is the main sensor."""
    pitch: float = 0.0
    """Camera pitch, radians, positive up (look_up / look_down change it)."""
    extra: dict[str, Any] = field(default_factory=dict, compare=False)


SENSING_MODES = ("forward", "rig")
"""How an agent reads its cameras: 'forward' (camera 0 each step, the rig at a panorama) or 'rig'
(every camera every step)."""


def check_sensing(mode: str, who: str) -> str:
    """``mode`` if it is one of ``SENSING_MODES``, else a ValueError naming ``who`` and the choices."""
    if mode not in SENSING_MODES:
        raise ValueError(f"{who}: sensing {mode!r} is not one of {', '.join(SENSING_MODES)}")
    return mode


class LazyObservation(Mapping[str, Any]):
    """An observation dict whose entries come in groups, each rendered the first time one of its
    keys is read (``in``, ``keys()`` and ``len()`` render nothing).

    ``eager``: entries known at once (gps, compass, objectgoal); ``groups``: (keys, render) pairs,
    where ``render()`` returns a mapping with exactly those keys. The pose a group is rendered at
    is fixed when the observation is made, so reading it later gives the same arrays.
    """

    def __init__(
        self,
        eager: Mapping[str, Any],
        groups: Sequence[tuple[Sequence[str], Callable[[], Mapping[str, Any]]]] = (),
    ) -> None:
        self._values: dict[str, Any] = dict(eager)
        self._pending: dict[str, int] = {}
        self._renders: list[Callable[[], Mapping[str, Any]] | None] = []
        self._order: list[str] = list(eager)
        for keys, render in groups:
            for key in keys:
                if key in self._values or key in self._pending:
                    raise ValueError(f"observation key {key!r} given twice")
                self._pending[key] = len(self._renders)
                self._order.append(key)
            self._renders.append(render)
        self.renders = 0
        """How many groups have been rendered so far."""

    def __getitem__(self, key: str) -> Any:
        if key not in self._values:
            group = self._pending.get(key)
            if group is None:
                raise KeyError(key)
            self._render(group)
        return self._values[key]

    def _render(self, group: int) -> None:
        render = self._renders[group]
        assert render is not None
        values = render()
        keys = [k for k, g in self._pending.items() if g == group]
        missing = [k for k in keys if k not in values]
        if missing:
            raise KeyError(f"a lazily rendered observation group did not give {missing}")
        for key in keys:
            self._values[key] = values[key]
            del self._pending[key]
        self._renders[group] = None
        self.renders += 1

    def is_rendered(self, key: str) -> bool:
        """Whether ``key``'s value is already there (reading it costs nothing)."""
        return key in self._values

    def __contains__(self, key: object) -> bool:
        return key in self._values or key in self._pending

    def __iter__(self) -> Iterator[str]:
        return iter(self._order)

    def __len__(self) -> int:
        return len(self._order)


def camera_key(name: str, k: int) -> str:
    """Observation key of sensor ``name`` ('rgb', 'depth', 'semantic') on rig camera ``k``."""
    return name if k == 0 else f"{name}_{k}"


def agent_pose(obs: Mapping[str, Any]) -> RelativePose:
    """The agent's pose in the episode frame as (right, forward, heading), from gps and compass."""
    compass = float(np.asarray(obs["compass"]).reshape(-1)[0])
    return pose_from_gps_compass(np.asarray(obs["gps"]).reshape(-1), compass)


def episode_position(pose: RelativePose) -> np.ndarray:
    """3D position in the episode frame of a pose given as (right, forward)."""
    return np.array([pose.dx, 0.0, -pose.dy])


def views_from_observations(obs: Mapping[str, Any], spec: CameraSpec, cameras: int | None = None) -> list[View]:
    """One ``View`` per rig camera present in ``obs`` (the first ``cameras`` of them, default all),
    posed in the episode frame. Only the cameras asked for are read (a ``LazyObservation`` renders
    no others)."""
    pose = agent_pose(obs)
    position = episode_position(pose)
    views = []
    headings = spec.rig_headings if cameras is None else spec.rig_headings[: max(0, int(cameras))]
    for k, offset in enumerate(headings):
        rgb_key = camera_key("rgb", k)
        if rgb_key not in obs:
            break
        depth = np.asarray(obs[camera_key("depth", k)], dtype=np.float32)
        sem_key = camera_key("semantic", k)
        semantic = np.asarray(obs[sem_key]).reshape(depth.shape[:2]).astype(np.int32) if sem_key in obs else None
        cat_key = camera_key("category", k)
        category = np.asarray(obs[cat_key]).reshape(depth.shape[:2]).astype(np.int32) if cat_key in obs else None
        views.append(
            View(
                rgb=np.asarray(obs[rgb_key]),
                depth=depth.reshape(depth.shape[:2]),
                intrinsics=spec.intrinsics,
                camera_to_world=camera_to_world(position, pose.theta + offset, spec.pitch, spec.camera_height),
                semantic=semantic,
                category=category,
                depth_range=(spec.min_depth, spec.max_depth),
                heading_offset=offset,
            )
        )
    return views


def forward_view(obs: Mapping[str, Any], spec: CameraSpec) -> list[View]:
    """The forward camera's view (camera 0) as a one-element list, as the sensing contract reads it
    on a driving step."""
    return views_from_observations(obs, spec, cameras=1)


def heading_of_camera(view: View) -> float:
    """Heading (CCW about +y) of a view's camera, from its camera-to-world matrix."""
    forward = -view.camera_to_world[:3, 2]
    return math.atan2(-forward[0], -forward[2])
