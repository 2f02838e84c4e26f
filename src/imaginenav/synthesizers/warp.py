"""Geometric novel view synthesis by depth-based forward warping (CPU; numba kernels in ``warp_kernels``).

The source RGB-D view is back-projected with its intrinsics (z-depth), moved into the target camera
(the source camera moved by a ``RelativePose`` in its body frame, same pitch and height), projected,
z-buffered and hole-filled. The semantic and category channels are warped with the same winners
(nearest, never blended) and so is the depth, re-measured in the target camera. ``meta`` records the
pose, the source camera, ``hole_fraction`` (pixels no source point reached, before filling),
``unfilled_fraction`` (holes left neutral) and ``warped_mask`` (H, W bool: pixels a point reached).

Choices, stated once:

* **Far pixels.** Pixels at the sensor's max range carry no geometry; they are kept as far background
  *at* max range (so the sky-like "too far" regions shift with the parallax of a surface at max range,
  and stay at max depth in the output) rather than dropped. ``WarpConfig.keep_far_pixels = False``
  drops them instead (they become holes). Pixels at min range are kept at min range.
* **Z-buffer.** Each point splats to those of the 2x2 pixels around its projection whose centres lie
  within ``splat_radius`` (0.75 px) of it (few cracks, foreground edges barely grown). Two passes
  decide each pixel: the nearest depth first, then, among the points within
  ``surface_tolerance`` of it (the same surface), the one nearest the pixel centre (a packed integer
  key: quantised squared distance, then point index). So the nearest surface wins, without the
  half-pixel shift toward the nearer row that a plain depth test gives on floors.
* **Holes.** Pixels no point reached are filled from the nearest pixel that one reached
  (chessboard metric, the nearest pixel ``scipy.ndimage.distance_transform_cdt`` would pick) up to ``max_fill_px`` away;
  farther holes (e.g. the strip a turn reveals) get a neutral grey colour and ids 0 (nothing is
  hallucinated there) and the nearest depth (the edge extended, a neutral guess for depth-based
  scores).

Speed: six 256x256 views take about 30-45 ms on 2 loaded cores (the numpy version: 110-150 ms), with
the same output bit for bit; numba compiles the kernels on the first warp of a fresh install (a few
seconds) and caches them on disk.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from imaginenav.core.build import BuildContext, config_of
from imaginenav.core.errors import InputError
from imaginenav.core.geometry import RelativePose, camera_to_world
from imaginenav.core.protocols import ViewSynthesizer
from imaginenav.core.types import Intrinsics, View

__all__ = ["WarpConfig", "WarpSynthesizer", "WarpInputError", "target_camera_pose", "camera_yaw_pitch"]

logger = logging.getLogger(__name__)

_NEAR_PLANE = 0.05
"""Points nearer than this to the target camera (or behind it) are not projected, metres."""


class WarpInputError(InputError, ValueError):
    """A view or pose given to the warp synthesizer is malformed."""


@dataclass
class WarpConfig:
    """Settings of the depth-warp synthesizer."""

    keep_far_pixels: bool = True
    """Keep pixels at the sensor's max range as background at max range (True) or drop them (False)."""
    splat_radius: float = 0.75
    """A point covers the pixels whose centre is within this many pixels of its projection along each
    axis: 0.5 is its nearest pixel only, 1.0 the whole 2x2 around it. 0.75 leaves no cracks on a surface
    magnified up to 1.5x and grows foreground edges by at most a quarter pixel."""
    max_fill_px: float = 10.0
    """Holes up to this many pixels (chessboard distance) from a warped pixel take its colour and ids."""
    hole_color: tuple[int, int, int] = (128, 128, 128)
    """Colour of holes farther than ``max_fill_px`` from any warped pixel."""
    far_tolerance: float = 1e-5
    """Depth within this of the max range (metres) counts as 'at max range'."""
    surface_tolerance: float = 0.06
    """Points within this fraction of a pixel's nearest depth count as the same surface (a floor seen at
    5 m changes depth by under 4% a pixel); among them the one nearest the pixel centre wins."""
    carry_labels: bool = True
    """Warp the source views' label channels (semantic, category) too. False: imagined views carry
    RGB-D only (``has_semantics`` False), as a robot's would: for learned perception, which reads
    the pixels."""


def camera_yaw_pitch(matrix: np.ndarray) -> tuple[float, float]:
    """Heading (CCW about +y) and pitch (positive up) of a camera-to-world matrix."""
    forward = -np.asarray(matrix, dtype=float)[:3, 2]
    yaw = math.atan2(-forward[0], -forward[2])
    pitch = math.asin(max(-1.0, min(1.0, forward[1])))
    return yaw, pitch


def target_camera_pose(source_camera_to_world: np.ndarray, pose: RelativePose) -> np.ndarray:
    """The source camera moved by ``pose`` in its body frame (the camera's yaw only), same pitch/height.

    With ``B`` the body frame (the camera's position, turned by its yaw) and ``D`` the move in that frame,
    the target is ``B D B^-1 S``: any pitch (or roll) of the camera in its body is kept exactly.
    """
    source = np.asarray(source_camera_to_world, dtype=float)
    yaw, _ = camera_yaw_pitch(source)
    body = camera_to_world(source[:3, 3], yaw)
    # The move in body coordinates: right is +x, forward is -z, a CCW turn about +y.
    move = camera_to_world([pose.dx, 0.0, -pose.dy], pose.theta)
    return body @ move @ np.linalg.inv(body) @ source


class WarpSynthesizer(ViewSynthesizer):
    """Imagines a view by warping the source RGB-D (and its ids) into the target camera."""

    has_semantics = True
    name = "warp"

    def __init__(self, config: WarpConfig | None = None) -> None:
        self.config = config or WarpConfig()
        self.has_semantics = bool(self.config.carry_labels)
        self._ray_cache: dict[Intrinsics, tuple[np.ndarray, np.ndarray]] = {}

    # -- public API -----------------------------------------------------------------------------

    def imagine(self, view: View, pose: RelativePose) -> View:
        """The view from ``pose`` (in ``view``'s camera body frame), warped from ``view``."""
        return self.imagine_batch([view], [pose])[0]

    def imagine_batch(self, views: Sequence[View], poses: Sequence[RelativePose]) -> list[View]:
        """``imagine`` for each (view, pose) pair, the views warped together (one pass per group of views
        with the same intrinsics, depth range and label channels: a rig's panorama is one group)."""
        if len(views) != len(poses):
            raise WarpInputError(f"imagine_batch got {len(views)} views but {len(poses)} poses")
        if not self.config.carry_labels:
            views = [view.with_(semantic=None, category=None) for view in views]
        groups: dict[tuple[Any, ...], list[int]] = {}
        for i, (view, pose) in enumerate(zip(views, poses)):
            self._validate(view, pose)
            key = (view.intrinsics, tuple(view.depth_range), view.semantic is not None, view.category is not None)
            groups.setdefault(key, []).append(i)
        imagined: list[View | None] = [None] * len(views)
        for members in groups.values():
            for i, image in zip(members, self._warp([views[i] for i in members], [poses[i] for i in members])):
                imagined[i] = image
        return [image for image in imagined if image is not None]

    # -- internals ------------------------------------------------------------------------------

    def _validate(self, view: View, pose: RelativePose) -> None:
        h, w = view.depth.shape[:2] if view.depth.ndim >= 2 else (-1, -1)
        if view.rgb.ndim != 3 or view.rgb.shape[2] != 3:
            raise WarpInputError(f"view.rgb must be (H, W, 3), got shape {view.rgb.shape}")
        if view.depth.shape != view.rgb.shape[:2]:
            raise WarpInputError(f"view.depth shape {view.depth.shape} does not match rgb {view.rgb.shape[:2]}")
        if (view.intrinsics.width, view.intrinsics.height) != (w, h):
            raise WarpInputError(f"intrinsics are {view.intrinsics.width}x{view.intrinsics.height} but the view is {w}x{h}")
        for name in ("semantic", "category"):
            channel = getattr(view, name)
            if channel is not None and channel.shape[:2] != (h, w):
                raise WarpInputError(f"view.{name} shape {channel.shape} does not match the view's {h}x{w}")
        if np.asarray(view.camera_to_world).shape != (4, 4):
            raise WarpInputError(f"camera_to_world must be 4x4, got {np.asarray(view.camera_to_world).shape}")
        if not all(math.isfinite(v) for v in pose.as_tuple()):
            raise WarpInputError(f"pose has non-finite values: {pose}")

    def _rays(self, intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
        """Per-pixel (x/z, y/z) of the OpenGL camera ray, flat float32 (cached per intrinsics)."""
        rays = self._ray_cache.get(intrinsics)
        if rays is None:
            u = (np.arange(intrinsics.width, dtype=np.float32) + 0.5 - intrinsics.cx) / intrinsics.fx
            v = (np.arange(intrinsics.height, dtype=np.float32) + 0.5 - intrinsics.cy) / intrinsics.fy
            x_over_z = np.broadcast_to(u[None, :], (intrinsics.height, intrinsics.width)).ravel().copy()
            y_over_z = np.broadcast_to(-v[:, None], (intrinsics.height, intrinsics.width)).ravel().copy()
            rays = (x_over_z, y_over_z)
            self._ray_cache[intrinsics] = rays
        return rays

    def _warp(self, views: Sequence[View], poses: Sequence[RelativePose]) -> list[View]:
        """Warp views that share intrinsics, depth range and channels, all in one set of compiled passes.

        Every array is flat over (view, source pixel): entry ``k * n + p`` is pixel ``p`` of view ``k``, and
        a target pixel's linear index is offset the same way (a view's points only ever land in its own
        block). The loops are in :mod:`imaginenav.synthesizers.warp_kernels`; every scalar goes in as
        float32, as the arithmetic is float32 throughout.
        """
        from imaginenav.synthesizers import warp_kernels  # numba, imported on the first warp

        cfg = self.config
        intr = views[0].intrinsics
        h, w = intr.height, intr.width
        n = h * w
        count = len(views)
        total = count * n
        min_depth, max_depth = views[0].depth_range
        target_poses = [target_camera_pose(view.camera_to_world, pose) for view, pose in zip(views, poses)]

        depth = np.stack([np.asarray(view.depth, dtype=np.float32).reshape(n) for view in views])  # (count, n)
        x_over_z, y_over_z = self._rays(intr)
        # Source camera coordinates (OpenGL: looks down -z) into each target camera.
        rotations = np.stack(
            [np.linalg.inv(target) @ np.asarray(view.camera_to_world, dtype=float) for view, target in zip(views, target_poses)]
        ).astype(np.float32)
        f32 = np.float32
        winner, target_z = warp_kernels.splat_zbuffer(
            depth, x_over_z, y_over_z, rotations, w, h,
            bool(cfg.keep_far_pixels), f32(max_depth - cfg.far_tolerance), f32(max_depth), f32(_NEAR_PLANE),
            f32(intr.fx), f32(intr.fy), f32(intr.cx - 0.5), f32(intr.cy - 0.5),
            f32(cfg.splat_radius), bool(cfg.splat_radius <= 0.5), f32(1.0 + cfg.surface_tolerance), f32(255.0 / 1.125),
        )  # fmt: skip
        hit = (winner >= 0).reshape(count, h, w)
        hits_per_view = np.count_nonzero(hit.reshape(count, n), axis=1)
        hole_fraction = 1.0 - hits_per_view / n
        for empty in np.flatnonzero(hits_per_view == 0).tolist():
            logger.debug("warp: no source pixel lands in the target view (pose %s)", poses[empty])
        # Holes take the nearest hit pixel's winner (chessboard metric, up to ``max_fill_px``).
        distance, nearest = warp_kernels.chessboard_nearest(hit)
        empty_views = hits_per_view == 0
        unfilled_fraction = np.where(empty_views, 1.0, np.count_nonzero(distance.reshape(count, n) > cfg.max_fill_px, axis=1) / n)

        rgb = np.stack([np.asarray(view.rgb, dtype=np.uint8) for view in views]).reshape(total, 3)
        names = [name for name in ("semantic", "category") if getattr(views[0], name) is not None]
        labels = np.empty((len(names), total), dtype=np.int32)
        for row, name in enumerate(names):
            labels[row] = np.stack([np.asarray(getattr(view, name)).reshape(n) for view in views]).ravel()
        out_depth = np.empty((count, h, w), dtype=np.float32)
        out_rgb = np.empty((count, h, w, 3), dtype=np.uint8)
        out_labels = np.empty((len(names), count, h, w), dtype=np.int32)
        warp_kernels.gather_channels(
            winner, target_z, distance.reshape(total), nearest.reshape(total), float(cfg.max_fill_px),
            rgb, np.asarray(cfg.hole_color, dtype=np.uint8), labels, f32(min_depth), f32(max_depth),
            out_depth.reshape(total), out_rgb.reshape(total, 3), out_labels.reshape(len(names), total),
        )  # fmt: skip
        channels = dict(zip(names, out_labels))
        semantic = channels.get("semantic")
        category = channels.get("category")
        imagined = []
        for k, (view, pose) in enumerate(zip(views, poses)):
            meta = {
                "synthesizer": self.name,
                "pose": pose.to_dict(),
                "source_camera_to_world": np.asarray(view.camera_to_world, dtype=float).copy(),
                "source_heading_offset": float(view.heading_offset),
                "source_meta": dict(view.meta),
                "hole_fraction": float(hole_fraction[k]),
                "unfilled_fraction": float(unfilled_fraction[k]),
                "warped_mask": hit[k],
            }
            imagined.append(
                View(
                    rgb=out_rgb[k],
                    depth=out_depth[k],
                    intrinsics=intr,
                    camera_to_world=target_poses[k],
                    semantic=None if semantic is None else semantic[k],
                    category=None if category is None else category[k],
                    depth_range=view.depth_range,
                    heading_offset=float(view.heading_offset + pose.theta),
                    meta=meta,
                )
            )
        return imagined


# -- building from options (compose registry entry) --
def build_warp_synthesizer(options: Mapping[str, Any], ctx: BuildContext) -> WarpSynthesizer:
    """The ``warp`` synthesizer: ``options`` are :class:`WarpConfig` fields."""
    return WarpSynthesizer(config_of(WarpConfig, options))
