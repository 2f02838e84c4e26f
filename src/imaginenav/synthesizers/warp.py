"""Geometric novel view synthesis by depth-based forward warping (CPU, vectorised numpy).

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
  within ``splat_radius`` (0.75 px) of it (few cracks, foreground edges barely grown). Two
  ``np.minimum.at`` passes decide each pixel: the nearest depth first, then, among the points within
  ``surface_tolerance`` of it (the same surface), the one nearest the pixel centre (a packed integer
  key: quantised squared distance, then point index). So the nearest surface wins, without the
  half-pixel shift toward the nearer row that a plain depth test gives on floors.
* **Holes.** Pixels no point reached are filled from the nearest pixel that one reached
  (``scipy.ndimage.distance_transform_cdt`` indices, chessboard metric) up to ``max_fill_px`` away;
  farther holes (e.g. the strip a turn reveals) get a neutral grey colour and ids 0 (nothing is
  hallucinated there) and the nearest depth (the edge extended, a neutral guess for depth-based
  scores).

Speed: one 256x256 warp takes about 8-10 ms on one core (ray grid and index arrays cached).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import ndimage

from imaginenav.core.build import BuildContext, config_of
from imaginenav.core.errors import InputError
from imaginenav.core.geometry import RelativePose, camera_to_world
from imaginenav.core.protocols import ViewSynthesizer
from imaginenav.core.types import Intrinsics, View

__all__ = ["WarpConfig", "WarpSynthesizer", "WarpInputError", "target_camera_pose", "camera_yaw_pitch"]

logger = logging.getLogger(__name__)

_NEAR_PLANE = 0.05
"""Points nearer than this to the target camera (or behind it) are not projected, metres."""

_IN_PLANE_CHESSBOARD = np.zeros((3, 3, 3), dtype=bool)
_IN_PLANE_CHESSBOARD[1] = True
"""Structuring element of the hole fill over a (views, H, W) stack: 8-neighbours in the image plane only."""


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
        """Warp views that share intrinsics, depth range and channels, all in one set of array passes.

        Every array is flat over (view, source pixel): entry ``k * n + p`` is pixel ``p`` of view ``k``, and
        a target pixel's linear index is offset the same way, so that one z-buffer serves all the views
        (a view's points only ever land in its own block). Invalid entries go to a dummy pixel ``total``,
        cheaper than compacting them.
        """
        cfg = self.config
        intr = views[0].intrinsics
        h, w = intr.height, intr.width
        n = h * w
        count = len(views)
        total = count * n
        min_depth, max_depth = views[0].depth_range
        target_poses = [target_camera_pose(view.camera_to_world, pose) for view, pose in zip(views, poses)]

        depth = np.stack([np.asarray(view.depth, dtype=np.float32).reshape(n) for view in views])  # (count, n)
        far = depth >= np.float32(max_depth - cfg.far_tolerance)
        valid = np.isfinite(depth) & (depth > 0)
        if not cfg.keep_far_pixels:
            valid &= ~far
        z = np.where(valid, np.minimum(depth, np.float32(max_depth)), np.float32(1.0))
        x_over_z, y_over_z = self._rays(intr)

        # Source camera coordinates (OpenGL: looks down -z), then into each target camera; the
        # per-view coefficients are (count, 1) columns broadcast along the pixels.
        r = np.stack(
            [np.linalg.inv(target) @ np.asarray(view.camera_to_world, dtype=float) for view, target in zip(views, target_poses)]
        ).astype(np.float32)[:, :, :, None]
        xs = x_over_z * z
        ys = y_over_z * z
        xt = r[:, 0, 0] * xs + r[:, 0, 1] * ys - r[:, 0, 2] * z + r[:, 0, 3]
        yt = r[:, 1, 0] * xs + r[:, 1, 1] * ys - r[:, 1, 2] * z + r[:, 1, 3]
        zt = r[:, 2, 2] * z - r[:, 2, 0] * xs - r[:, 2, 1] * ys - r[:, 2, 3]  # target z-depth (looking down -z)
        valid &= zt > _NEAR_PLANE
        inv_z = np.float32(1.0) / np.where(valid, zt, np.float32(1.0))
        # Continuous pixel coordinates minus 0.5: pixel i's centre sits at i.
        u = (np.float32(intr.fx) * xt) * inv_z + np.float32(intr.cx - 0.5)
        v = np.float32(intr.cy - 0.5) - (np.float32(intr.fy) * yt) * inv_z
        # Only the points whose 2x2 footprint can touch the image go on (a forward move sends much of
        # the periphery out of the frame); ``points`` are their flat (view, pixel) indices.
        points = np.flatnonzero(valid & (u >= -1.0) & (u < w) & (v >= -1.0) & (v < h))
        lin, dist2 = self._splat(u.reshape(total)[points], v.reshape(total)[points], points - points % n, w, h, total)
        n_offsets = lin.shape[0]

        # Two passes: the nearest depth per pixel, then among the points on that surface (within
        # ``surface_tolerance`` of it) the one nearest the pixel centre, by a packed (distance, index) key.
        zz = np.broadcast_to(zt.reshape(total)[points], (n_offsets, points.size))
        nearest = np.full(total + 1, np.inf, dtype=np.float32)
        np.minimum.at(nearest, lin, zz)
        lin = np.where(zz > nearest[lin] * np.float32(1.0 + cfg.surface_tolerance), total, lin)
        index_bits = max(24, int(total).bit_length())
        key_dtype = np.uint32 if index_bits + 8 <= 32 else np.uint64
        dist_q = np.minimum(dist2 * np.float32(255.0 / 1.125), np.float32(255.0)).astype(key_dtype)
        key = (dist_q << key_dtype(index_bits)) | points.astype(key_dtype)
        empty = np.iinfo(key_dtype).max
        zbuffer = np.full(total + 1, empty, dtype=key_dtype)
        np.minimum.at(zbuffer, lin, key)
        zbuffer = zbuffer[:total]
        hit = zbuffer != empty
        # Winner per target pixel as a flat source index; holes point at a padding entry ``total``.
        winner = np.where(hit, zbuffer & key_dtype((1 << index_bits) - 1), key_dtype(total)).astype(np.intp)
        hits_per_view = np.count_nonzero(hit.reshape(count, n), axis=1)
        hole_fraction = 1.0 - hits_per_view / n

        # Gather every channel through the winners (colours packed into one uint32 per pixel).
        depth_src = np.empty(total + 1, dtype=np.float32)
        depth_src[:total] = np.where(far, np.float32(max_depth), zt).reshape(total)
        depth_src[total] = max_depth
        rgba = np.empty((total + 1, 4), dtype=np.uint8)
        rgba[:total, :3] = np.stack([np.asarray(view.rgb, dtype=np.uint8) for view in views]).reshape(total, 3)
        rgba[:total, 3] = 0
        rgba[total] = (*cfg.hole_color, 0)
        gathered = {"depth": depth_src[winner], "rgb": rgba.view(np.uint32).ravel()[winner]}
        for name in ("semantic", "category"):
            if getattr(views[0], name) is not None:
                padded = np.zeros(total + 1, dtype=np.int32)
                padded[:total] = np.stack([np.asarray(getattr(view, name)).reshape(n) for view in views]).ravel()
                gathered[name] = padded[winner]

        hit = hit.reshape(count, h, w)
        unfilled_fraction = np.zeros(count)
        if np.any(hits_per_view < n):
            for empty in np.flatnonzero(hits_per_view == 0).tolist():
                logger.debug("warp: no source pixel lands in the target view (pose %s)", poses[empty])
            unfilled_fraction = self._fill_holes(hit, gathered)

        out_depth = np.clip(gathered["depth"], min_depth, max_depth).reshape(count, h, w)
        out_rgb = np.ascontiguousarray(gathered["rgb"].view(np.uint8).reshape(count, h, w, 4)[..., :3])
        semantic = gathered.get("semantic")
        category = gathered.get("category")
        semantic = None if semantic is None else semantic.reshape(count, h, w)
        category = None if category is None else category.reshape(count, h, w)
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

    def _splat(
        self, u: np.ndarray, v: np.ndarray, offset: np.ndarray, w: int, h: int, total: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Flat target pixel (``total`` where none) and squared distance to its centre, per footprint slot
        (``(slots, points)`` arrays); ``offset`` is each point's view block start (``view * h * w``)."""
        if self.config.splat_radius <= 0.5:
            pu = np.floor(u + 0.5)
            pv = np.floor(v + 0.5)
            du, dv = u - pu, v - pv
            pu, pv = pu.astype(np.intp), pv.astype(np.intp)
            ok = (pu >= 0) & (pu < w) & (pv >= 0) & (pv < h)
            return np.where(ok, offset + pv * w + pu, total)[None], (du * du + dv * dv)[None]
        radius = np.float32(self.config.splat_radius)
        base_u = np.floor(u)
        base_v = np.floor(v)
        frac_u = u - base_u
        frac_v = v - base_v
        base_u = base_u.astype(np.intp)
        base_v = base_v.astype(np.intp)
        base_lin = offset + base_v * w + base_u
        # Per axis: may the footprint use the base pixel (offset 0) and the next one (offset 1)?
        u_ok = ((base_u >= 0) & (frac_u <= radius), (base_u + 1 < w) & (frac_u >= 1 - radius))
        v_ok = ((base_v >= 0) & (frac_v <= radius), (base_v + 1 < h) & (frac_v >= 1 - radius))
        off_u = (frac_u * frac_u, (1 - frac_u) ** 2)
        off_v = (frac_v * frac_v, (1 - frac_v) ** 2)
        lin = np.empty((4, u.size), dtype=np.intp)
        dist2 = np.empty((4, u.size), dtype=np.float32)
        for slot, (du, dv) in enumerate(((0, 0), (1, 0), (0, 1), (1, 1))):  # the 2x2 footprint's slots
            lin[slot] = np.where(u_ok[du] & v_ok[dv], base_lin + (dv * w + du), total)
            dist2[slot] = off_u[du] + off_v[dv]
        return lin, dist2

    def _fill_holes(self, hit: np.ndarray, gathered: dict[str, np.ndarray]) -> np.ndarray:
        """Fill holes in place from the nearest warped pixel of the same view; the fraction left neutral
        per view.

        ``hit`` is (views, H, W). Nearest in the chessboard metric (``distance_transform_cdt``, about 3x
        cheaper than the Euclidean one), one transform over the stack with a structuring element in the
        image plane only (so no view fills from another); holes farther than ``max_fill_px`` keep the
        neutral colour and ids 0 but take the nearest depth (the edge extended). A view no point reached
        stays as it is (neutral, max depth).
        """
        count, h, w = hit.shape
        empty_views = np.asarray(~hit.reshape(count, -1).any(axis=1))
        unfilled = np.where(empty_views, 1.0, 0.0)
        if empty_views.all():
            return unfilled
        distance, (near_k, near_v, near_u) = ndimage.distance_transform_cdt(
            ~hit, metric=_IN_PLANE_CHESSBOARD, return_indices=True
        )
        nearest = ((near_k * h + near_v) * w + near_u).reshape(-1)
        # Distances of an empty view's pixels are -1 (no feature reached): leave them alone.
        far_hole = (distance > self.config.max_fill_px) | empty_views[:, None, None]
        nearest = np.where(
            empty_views[:, None, None], np.arange(count * h * w).reshape(count, h, w), nearest.reshape(count, h, w)
        )
        nearest = nearest.reshape(-1)
        far_flat = far_hole.reshape(-1)
        for name, channel in gathered.items():
            filled = channel[nearest]
            gathered[name] = filled if name == "depth" else np.where(far_flat, channel, filled)
        unfilled[~empty_views] = np.count_nonzero(far_hole[~empty_views].reshape(-1, h * w), axis=1) / (h * w)
        return unfilled


# -- building from options (compose registry entry) --
def build_warp_synthesizer(options: Mapping[str, Any], ctx: BuildContext) -> WarpSynthesizer:
    """The ``warp`` synthesizer: ``options`` are :class:`WarpConfig` fields."""
    return WarpSynthesizer(config_of(WarpConfig, options))
