"""Depth evidence: obstacle points and seen-free points on the floor plane, from any set of cameras.

Depth is back-projected into the episode frame. Points in a height band above the floor
(``MapGridConfig.obstacle_min_height`` .. ``obstacle_max_height``) are obstacle hits; each image
column's ray is seen free up to its nearest obstacle (or its farthest point; max-range pixels count
as free to max range).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from imaginenav.core.errors import InputError
from imaginenav.core.geometry import RelativePose, camera_to_world
from imaginenav.core.observations import CameraSpec, camera_key, episode_position
from imaginenav.core.types import Intrinsics
from imaginenav.mapping.config import MapGridConfig

__all__ = ["DepthInputError", "camera_rays", "depth_column_evidence", "rig_depth_evidence"]


class DepthInputError(InputError, ValueError):
    """Depth observations that cannot be mapped (none at all, or not the CameraSpec's size)."""


def camera_rays(intrinsics: Intrinsics, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(x/z, y/z) of the OpenGL camera ray through every ``stride``-th pixel centre, each (rows, cols)."""
    u = (np.arange(0, intrinsics.width, stride) + 0.5 - intrinsics.cx) / intrinsics.fx
    v = (np.arange(0, intrinsics.height, stride) + 0.5 - intrinsics.cy) / intrinsics.fy
    return np.broadcast_to(u[None, :], (v.size, u.size)), np.broadcast_to(-v[:, None], (v.size, u.size))


def depth_column_evidence(
    depth: np.ndarray, camera_to_world_matrix: np.ndarray, camera_spec: CameraSpec, config: MapGridConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Obstacle points and seen-free sample points of one camera's depth image.

    ``depth``: (H, W) metres at the CameraSpec's resolution (every ``config.pixel_stride``-th pixel is
    used); ``camera_to_world_matrix``: the camera's 4x4 pose in the episode frame (y up, floor at 0).
    Returns ((M, 2), (K, 2)) episode-frame (right, forward) metres: points in the obstacle height band,
    and samples along each image column's ray up to its nearest obstacle (or its farthest point;
    max-range pixels count as free to max range).
    """
    depth = depth[:: config.pixel_stride, :: config.pixel_stride]
    x_over_z, y_over_z = camera_rays(camera_spec.intrinsics, config.pixel_stride)
    far = depth >= camera_spec.max_depth - 1e-4
    z = np.where(np.isfinite(depth), np.minimum(depth, camera_spec.max_depth), camera_spec.max_depth)
    rot, origin = camera_to_world_matrix[:3, :3], camera_to_world_matrix[:3, 3]
    cam = np.stack([x_over_z * z, y_over_z * z, -z], -1)
    world = cam @ rot.T + origin  # (rows, cols, 3) episode frame, y up, floor at 0
    height = world[..., 1]
    obstacle = ~far & (height >= config.obstacle_min_height) & (height <= config.obstacle_max_height)
    right, forward = world[..., 0], -world[..., 2]  # (right, forward) of every pixel
    cam_xy = np.array([origin[0], -origin[2]])
    to_right, to_forward = right - cam_xy[0], forward - cam_xy[1]
    horizontal = np.sqrt(to_right * to_right + to_forward * to_forward)

    big = np.float64(1e9)
    nearest_obstacle = np.where(obstacle, horizontal, big).min(axis=0)
    farthest = np.where(obstacle, 0.0, horizontal).max(axis=0)
    has_obstacle = nearest_obstacle < big
    free_length = np.where(has_obstacle, nearest_obstacle - config.cell_size, farthest)
    free_length = np.clip(free_length, 0.0, camera_spec.max_depth)
    # Each column's horizontal direction, from its centre row's ray.
    mid = x_over_z.shape[0] // 2
    direction = np.stack([x_over_z[mid], y_over_z[mid], -np.ones(x_over_z.shape[1])], -1) @ rot.T
    direction = np.stack([direction[:, 0], -direction[:, 2]], -1)
    direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-9)
    steps = np.arange(0.0, camera_spec.max_depth, config.cell_size * 0.7)
    # The steps short of each column's free length, column by column (only those are made).
    counts = np.searchsorted(steps, free_length, side="left")
    column = np.repeat(np.arange(counts.size), counts)
    step = np.arange(column.size) - np.repeat(np.cumsum(counts) - counts, counts)
    samples = cam_xy + direction[column] * steps[step][:, None]
    return np.stack([right[obstacle], forward[obstacle]], -1), samples


def rig_depth_evidence(
    obs: Mapping[str, Any],
    pose: RelativePose,
    camera_spec: CameraSpec,
    config: MapGridConfig,
    cameras: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``depth_column_evidence`` of every rig camera present in ``obs`` (``depth``, ``depth_k``) at the
    agent's episode-frame ``pose``, concatenated: (obstacle points, seen-free points).

    ``cameras``: only the first this many rig cameras (1: the forward camera alone), default all.
    No other camera's key is read, so a ``LazyObservation`` renders none of them.

    Raises DepthInputError when ``obs`` has no ``depth`` or a depth image is not the CameraSpec's size.
    """
    if cameras is not None and cameras < 1:
        raise ValueError(f"rig_depth_evidence: cameras must be at least 1, not {cameras}")
    position = episode_position(pose)
    hits_xy, free_xy = [], []
    headings = camera_spec.rig_headings if cameras is None else camera_spec.rig_headings[:cameras]
    for k, offset in enumerate(headings):
        key = camera_key("depth", k)
        if key not in obs:
            if k == 0:
                raise DepthInputError("observation has no 'depth': the obstacle grid is built from depth")
            break
        depth = np.asarray(obs[key], dtype=np.float32)
        depth = depth.reshape(depth.shape[:2])
        size: tuple[int, ...] = tuple(depth.shape)
        if size != (camera_spec.intrinsics.height, camera_spec.intrinsics.width):
            raise DepthInputError(
                f"{key} is {size[1]}x{size[0]} but the CameraSpec says "
                f"{camera_spec.intrinsics.width}x{camera_spec.intrinsics.height}"
            )
        pose_matrix = camera_to_world(position, pose.theta + offset, camera_spec.pitch, camera_spec.camera_height)
        hit, free = depth_column_evidence(depth, pose_matrix, camera_spec, config)
        hits_xy.append(hit)
        free_xy.append(free)
    return np.concatenate(hits_xy), np.concatenate(free_xy)
