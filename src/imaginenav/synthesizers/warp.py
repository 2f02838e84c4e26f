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
        self._index_cache: dict[tuple[int, int, str], np.ndarray] = {}

    # -- public API -----------------------------------------------------------------------------

    def imagine(self, view: View, pose: RelativePose) -> View:
        """The view from ``pose`` (in ``view``'s camera body frame), warped from ``view``."""
        self._validate(view, pose)
        target_pose = target_camera_pose(view.camera_to_world, pose)
        return self._warp(view, pose, target_pose)

    def imagine_batch(self, views: Sequence[View], poses: Sequence[RelativePose]) -> list[View]:
        """``imagine`` for each (view, pose) pair."""
        if len(views) != len(poses):
            raise WarpInputError(f"imagine_batch got {len(views)} views but {len(poses)} poses")
        return [self.imagine(view, pose) for view, pose in zip(views, poses)]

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

    def _warp(self, view: View, pose: RelativePose, target_pose: np.ndarray) -> View:
        cfg = self.config
        intr = view.intrinsics
        h, w = intr.height, intr.width
        n = h * w
        min_depth, max_depth = view.depth_range

        depth = np.asarray(view.depth, dtype=np.float32).ravel()
        far = depth >= np.float32(max_depth - cfg.far_tolerance)
        valid = np.isfinite(depth) & (depth > 0)
        if not cfg.keep_far_pixels:
            valid &= ~far
        z = np.where(valid, np.minimum(depth, np.float32(max_depth)), np.float32(1.0))
        x_over_z, y_over_z = self._rays(intr)

        # Source camera coordinates (OpenGL: looks down -z), then into the target camera. Arrays stay
        # full size (one entry per source pixel); invalid entries go to a dummy pixel ``n``, cheaper than
        # compacting them again and again.
        r = (np.linalg.inv(target_pose) @ np.asarray(view.camera_to_world, dtype=float)).astype(np.float32)
        xs = x_over_z * z
        ys = y_over_z * z
        xt = r[0, 0] * xs + r[0, 1] * ys - r[0, 2] * z + r[0, 3]
        yt = r[1, 0] * xs + r[1, 1] * ys - r[1, 2] * z + r[1, 3]
        zt = r[2, 2] * z - r[2, 0] * xs - r[2, 1] * ys - r[2, 3]  # target z-depth (the camera looks down -z)
        valid &= zt > _NEAR_PLANE
        inv_z = np.float32(1.0) / np.where(valid, zt, np.float32(1.0))
        # Continuous pixel coordinates minus 0.5: pixel i's centre sits at i.
        u = (np.float32(intr.fx) * xt) * inv_z + np.float32(intr.cx - 0.5)
        v = np.float32(intr.cy - 0.5) - (np.float32(intr.fy) * yt) * inv_z
        np.clip(u, -2.0, w + 1.0, out=u)  # far outside: clamped, they fail the bounds test below
        np.clip(v, -2.0, h + 1.0, out=v)

        lin, dist2 = self._splat(u, v, valid, w, h)
        n_offsets = lin.shape[0]
        lin = lin.ravel()

        # Two passes: the nearest depth per pixel, then among the points on that surface (within
        # ``surface_tolerance`` of it) the one nearest the pixel centre, by a packed (distance, index) key.
        zz = np.broadcast_to(zt, (n_offsets, n)).ravel()
        nearest = np.full(n + 1, np.inf, dtype=np.float32)
        np.minimum.at(nearest, lin, zz)
        lin = np.where(zz > nearest[lin] * np.float32(1.0 + cfg.surface_tolerance), n, lin)
        index_bits = max(24, int(n).bit_length())
        key_dtype = np.uint32 if index_bits + 8 <= 32 else np.uint64
        dist_q = np.minimum(dist2.ravel() * np.float32(255.0 / 1.125), np.float32(255.0)).astype(key_dtype)
        key = (dist_q << key_dtype(index_bits)) | self._point_indices(n, n_offsets, key_dtype)
        empty = np.iinfo(key_dtype).max
        zbuffer = np.full(n + 1, empty, dtype=key_dtype)
        np.minimum.at(zbuffer, lin, key)
        zbuffer = zbuffer[:n]
        hit = zbuffer != empty
        # Winner per target pixel as a source index; holes point at a padding entry ``n``.
        winner = np.where(hit, zbuffer & key_dtype((1 << index_bits) - 1), key_dtype(n)).astype(np.intp)
        hole_fraction = 1.0 - float(np.count_nonzero(hit)) / n

        # Gather every channel through the winners (colours packed into one uint32 per pixel).
        depth_src = np.empty(n + 1, dtype=np.float32)
        depth_src[:n] = np.where(far, np.float32(max_depth), zt)
        depth_src[n] = max_depth
        rgba = np.empty((n + 1, 4), dtype=np.uint8)
        rgba[:n, :3] = np.asarray(view.rgb, dtype=np.uint8).reshape(-1, 3)
        rgba[:n, 3] = 0
        rgba[n] = (*cfg.hole_color, 0)
        gathered = {"depth": depth_src[winner], "rgb": rgba.view(np.uint32).ravel()[winner]}
        for name in ("semantic", "category"):
            channel = getattr(view, name)
            if channel is not None:
                padded = np.zeros(n + 1, dtype=np.int32)
                padded[:n] = np.asarray(channel).ravel()
                gathered[name] = padded[winner]

        unfilled_fraction = 0.0
        if hole_fraction > 0.0:
            if not hit.any():
                logger.debug("warp: no source pixel lands in the target view (pose %s)", pose)
            unfilled_fraction = self._fill_holes(hit.reshape(h, w), gathered)

        out_depth = np.clip(gathered["depth"], min_depth, max_depth).reshape(h, w)
        out_rgb = np.ascontiguousarray(gathered["rgb"].view(np.uint8).reshape(h, w, 4)[:, :, :3])
        meta = {
            "synthesizer": self.name,
            "pose": pose.to_dict(),
            "source_camera_to_world": np.asarray(view.camera_to_world, dtype=float).copy(),
            "source_heading_offset": float(view.heading_offset),
            "source_meta": dict(view.meta),
            "hole_fraction": hole_fraction,
            "unfilled_fraction": unfilled_fraction,
            "warped_mask": hit.reshape(h, w),
        }
        semantic = gathered.get("semantic")
        category = gathered.get("category")
        return View(
            rgb=out_rgb,
            depth=out_depth,
            intrinsics=intr,
            camera_to_world=target_pose,
            semantic=None if semantic is None else semantic.reshape(h, w),
            category=None if category is None else category.reshape(h, w),
            depth_range=view.depth_range,
            heading_offset=float(view.heading_offset + pose.theta),
            meta=meta,
        )

    def _splat(self, u: np.ndarray, v: np.ndarray, valid: np.ndarray, w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
        """Target pixel (``h * w`` where none) and squared distance to its centre, per footprint slot."""
        n = u.size
        if self.config.splat_radius <= 0.5:
            pu = np.floor(u + 0.5)
            pv = np.floor(v + 0.5)
            du, dv = u - pu, v - pv
            pu, pv = pu.astype(np.intp), pv.astype(np.intp)
            ok = valid & (pu >= 0) & (pu < w) & (pv >= 0) & (pv < h)
            return np.where(ok, pv * w + pu, n)[None], (du * du + dv * dv)[None]
        radius = np.float32(self.config.splat_radius)
        base_u = np.floor(u)
        base_v = np.floor(v)
        frac_u = u - base_u
        frac_v = v - base_v
        base_u = base_u.astype(np.intp)
        base_v = base_v.astype(np.intp)
        base_lin = base_v * w + base_u
        # Per axis: may the footprint use the base pixel (offset 0) and the next one (offset 1)?
        u_ok = ((base_u >= 0) & (frac_u <= radius), (base_u + 1 < w) & (frac_u >= 1 - radius))
        v_ok = ((base_v >= 0) & (frac_v <= radius), (base_v + 1 < h) & (frac_v >= 1 - radius))
        u_ok = (u_ok[0] & (base_u < w), u_ok[1] & (base_u + 1 >= 0))
        v_ok = (valid & v_ok[0] & (base_v < h), valid & v_ok[1] & (base_v + 1 >= 0))
        off_u = (frac_u * frac_u, (1 - frac_u) ** 2)
        off_v = (frac_v * frac_v, (1 - frac_v) ** 2)
        lin = np.empty((4, n), dtype=np.intp)
        dist2 = np.empty((4, n), dtype=np.float32)
        for k, (du, dv) in enumerate(((0, 0), (1, 0), (0, 1), (1, 1))):
            lin[k] = np.where(u_ok[du] & v_ok[dv], base_lin + (dv * w + du), n)
            dist2[k] = off_u[du] + off_v[dv]
        return lin, dist2

    def _point_indices(self, n: int, repeats: int, dtype: type) -> np.ndarray:
        """``arange(n)`` tiled ``repeats`` times in ``dtype`` (cached: it is the same every call)."""
        cache_key = (n, repeats, np.dtype(dtype).str)
        indices = self._index_cache.get(cache_key)
        if indices is None:
            indices = np.tile(np.arange(n, dtype=dtype), repeats)
            self._index_cache[cache_key] = indices
        return indices

    def _fill_holes(self, hit: np.ndarray, gathered: dict[str, np.ndarray]) -> float:
        """Fill holes in place from the nearest warped pixel; returns the fraction left neutral.

        Nearest in the chessboard metric (``distance_transform_cdt``, about 3x cheaper than the
        Euclidean one); holes farther than ``max_fill_px`` keep the neutral colour and ids 0 but take
        the nearest depth (the edge extended).
        """
        if not hit.any():
            return 1.0
        distance, (near_v, near_u) = ndimage.distance_transform_cdt(~hit, metric="chessboard", return_indices=True)
        nearest = (near_v * hit.shape[1] + near_u).ravel()
        far_hole = (distance > self.config.max_fill_px).ravel()
        for name, channel in gathered.items():
            filled = channel[nearest]
            gathered[name] = filled if name == "depth" else np.where(far_hole, channel, filled)
        return float(np.count_nonzero(far_hole)) / hit.size


# -- building from options (compose registry entry) --
def build_warp_synthesizer(options: Mapping[str, Any], ctx: BuildContext) -> WarpSynthesizer:
    """The ``warp`` synthesizer: ``options`` are :class:`WarpConfig` fields."""
    return WarpSynthesizer(config_of(WarpConfig, options))
