"""Rendering the built-in world's houses at arbitrary world poses, without an env or an episode.

:class:`BuiltinPoseRenderer` is ``core.protocols.PoseRenderer`` over one house of an
``imaginenav world make`` root: cameras at camera height above a floor point of the house's
(world) frame, as the demonstrations recorded them. The pairs dataset builder replays
demonstrations through it (``training.dataset.builtin_render_fn``).

It does not go through ``BuiltinNavEnv``: the env renders in the frame of its current episode
(``render_episode_pose``), and a round trip through an episode's start pose would change the views'
floats. Its formula is the env's own ``_render_world`` (``camera_to_world`` at the sensor's camera
height, then the scene's renderer).

Imports: ``core`` and ``world``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from imaginenav.core.geometry import camera_to_world
from imaginenav.core.types import View
from imaginenav.world.config import SensorConfig, SimConfig
from imaginenav.world.episodes import DatasetNotFoundError
from imaginenav.world.world import SceneCache

__all__ = ["BuiltinPoseRenderer"]


class BuiltinPoseRenderer:
    """``core.protocols.PoseRenderer`` over one built-in house (world frame), for replaying demonstrations."""

    def __init__(self, world_root: str | os.PathLike, scene_id: str, sensor_size: int = 256, semantic: bool = False) -> None:
        self.sim = SimConfig(sensor=SensorConfig(width=int(sensor_size), height=int(sensor_size)))
        self._cache = SceneCache(Path(world_root), self.sim, capacity=1)
        try:
            self.scene = self._cache.get(scene_id)
        except FileNotFoundError as exc:
            raise DatasetNotFoundError(f"house {scene_id!r} not found under {world_root}: {exc}") from exc
        self.semantic = semantic

    def render_pose(
        self, position: Sequence[float], yaw: float, heading_offsets: Sequence[float] = (0.0,), pitch: float = 0.0
    ) -> list[View]:
        h = self.sim.sensor.camera_height
        poses = [camera_to_world(np.asarray(position, float), float(yaw) + off, pitch, h) for off in heading_offsets]
        return self.scene.renderer.render(poses, heading_offsets=list(heading_offsets))

    def close(self) -> None:
        self._cache.close()
