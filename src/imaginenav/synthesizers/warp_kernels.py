"""Compiled loops of the depth-warp synthesizer (numba, ``cache=True``).

Why hand-written kernels: the vectorised numpy warp spends most of its time in per-pass overhead, not
arithmetic. A 2x2 splat of six 256x256 views is ~1.6M footprint entries, and every numpy pass over them
(projection terms, footprint masks, two ``np.minimum.at`` z-buffer passes, the gathers) allocates and
walks a full temporary; ``np.minimum.at`` is slow per element besides. Here each stage is one loop over
the source (or target) pixels with no big temporaries.

The results are bit-identical to the numpy formulation the warp used before (and which
``tests/synthesizers/test_warp.py`` keeps as its reference): the float32 arithmetic is written in the same
operation order and dtypes (every scalar is passed in as float32, so nothing is promoted to float64), and
the hole fill reproduces ``scipy.ndimage.distance_transform_cdt``'s chessboard two-pass chamfer,
including which nearest pixel wins a tie.

The first call of each kernel compiles it (a few seconds) and caches the machine code on disk next to
this module (``__pycache__``); later processes load it in well under a second.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["splat_zbuffer", "chessboard_nearest", "gather_channels"]

NO_WINNER = -1
"""``winner`` of a target pixel no source point reached."""


@numba.njit(cache=True)
def _project(
    depth: np.float32,
    ray_x: np.float32,
    ray_y: np.float32,
    r: np.ndarray,
    keep_far: bool,
    far_threshold: np.float32,
    max_depth: np.float32,
    near_plane: np.float32,
    fx: np.float32,
    fy: np.float32,
    cx_px: np.float32,
    cy_px: np.float32,
) -> tuple[bool, np.float32, np.float32, np.float32]:
    """(valid, target z-depth, u, v) of one source pixel; the numpy warp's float32 expressions, in order."""
    one = np.float32(1.0)
    valid = bool(math.isfinite(depth) and depth > 0)
    if not keep_far and depth >= far_threshold:
        valid = False
    z = (depth if depth < max_depth else max_depth) if valid else one
    xs = ray_x * z
    ys = ray_y * z
    xt = r[0, 0] * xs + r[0, 1] * ys - r[0, 2] * z + r[0, 3]
    yt = r[1, 0] * xs + r[1, 1] * ys - r[1, 2] * z + r[1, 3]
    zt = r[2, 2] * z - r[2, 0] * xs - r[2, 1] * ys - r[2, 3]
    valid = bool(valid and zt > near_plane)
    inv_z = one / (zt if valid else one)
    u = (fx * xt) * inv_z + cx_px
    v = cy_px - (fy * yt) * inv_z
    return valid, zt, u, v


@numba.njit(cache=True)
def _footprint(
    u: np.float32,
    v: np.float32,
    w: int,
    h: int,
    radius: np.float32,
    single: bool,
    dist_scale: np.float32,
    dist_q: np.ndarray,
    point: int,
) -> tuple[int, int]:
    """(pixel ``v * w + u`` of the footprint's top-left slot, mask of the slots it covers) of one point.

    Slots 0..3 are (0,0), (1,0), (0,1), (1,1) of the 2x2 around the point (slot 0 alone, the nearest
    pixel, when ``single``: ``splat_radius <= 0.5``); ``dist_q[point, slot]`` gets the quantised squared
    distance of the slot's pixel centre to the point (row ``point``).
    """
    one = np.float32(1.0)
    cap = np.float32(255.0)
    if single:
        pu = np.floor(u + np.float32(0.5))
        pv = np.floor(v + np.float32(0.5))
        du = u - pu
        dv = v - pv
        q = (du * du + dv * dv) * dist_scale
        dist_q[point, 0] = np.uint8(int(cap if q > cap else q))
        iu, iv = int(pu), int(pv)
        return iv * w + iu, 1 if (iu >= 0 and iu < w and iv >= 0 and iv < h) else 0
    base_u = np.floor(u)
    base_v = np.floor(v)
    frac_u = u - base_u
    frac_v = v - base_v
    iu, iv = int(base_u), int(base_v)
    rest_u = one - frac_u
    rest_v = one - frac_v
    off_u0 = frac_u * frac_u
    off_u1 = rest_u * rest_u
    off_v0 = frac_v * frac_v
    off_v1 = rest_v * rest_v
    u0 = iu >= 0 and frac_u <= radius
    u1 = iu + 1 < w and frac_u >= one - radius
    v0 = iv >= 0 and frac_v <= radius
    v1 = iv + 1 < h and frac_v >= one - radius
    mask = 0
    for slot in range(4):
        ok_u = u1 if slot & 1 else u0
        ok_v = v1 if slot >> 1 else v0
        if ok_u and ok_v:
            mask |= 1 << slot
            q = ((off_u1 if slot & 1 else off_u0) + (off_v1 if slot >> 1 else off_v0)) * dist_scale
            dist_q[point, slot] = np.uint8(int(cap if q > cap else q))
    return iv * w + iu, mask


@numba.njit(cache=True)
def splat_zbuffer(
    depth: np.ndarray,
    ray_x: np.ndarray,
    ray_y: np.ndarray,
    rotations: np.ndarray,
    w: int,
    h: int,
    keep_far: bool,
    far_threshold: np.float32,
    max_depth: np.float32,
    near_plane: np.float32,
    fx: np.float32,
    fy: np.float32,
    cx_px: np.float32,
    cy_px: np.float32,
    radius: np.float32,
    single: bool,
    surface_factor: np.float32,
    dist_scale: np.float32,
) -> tuple[np.ndarray, np.ndarray]:
    """Project, splat and z-buffer ``(views, h*w)`` float32 depths; (winner, source depth), both flat.

    ``winner[t]`` is the flat (view, pixel) source index that target pixel ``t`` shows (``NO_WINNER``
    where none): among the points within ``surface_factor`` times the pixel's nearest depth, the smallest
    (quantised squared distance to the pixel centre, source index). ``source depth`` is each source
    point's depth in its target camera (max range for far pixels). All scalars are float32.
    """
    count, n = depth.shape
    total = count * n
    target_z = np.empty(total, dtype=np.float32)
    point_z = np.empty(total, dtype=np.float32)
    base = np.empty(total, dtype=np.int64)
    masks = np.zeros(total, dtype=np.uint8)
    dist_q = np.empty((total, 4), dtype=np.uint8)
    nearest = np.full(total, np.inf, dtype=np.float32)
    w_f = np.float32(w)
    h_f = np.float32(h)
    minus_one = np.float32(-1.0)
    steps = (0, 1, w, w + 1)
    for k in range(count):
        r = rotations[k]
        block = k * n
        for p in range(n):
            d = depth[k, p]
            valid, zt, u, v = _project(
                d, ray_x[p], ray_y[p], r, keep_far, far_threshold, max_depth, near_plane, fx, fy, cx_px, cy_px
            )
            i = block + p
            target_z[i] = max_depth if d >= far_threshold else zt
            if not (valid and u >= minus_one and u < w_f and v >= minus_one and v < h_f):
                continue
            pixel, mask = _footprint(u, v, w, h, radius, single, dist_scale, dist_q, i)
            masks[i] = mask
            base[i] = block + pixel
            point_z[i] = zt
            for slot in range(4):
                if mask & (1 << slot):
                    t = block + pixel + steps[slot]
                    if zt < nearest[t]:
                        nearest[t] = zt
    # Second pass: the key (quantised distance, then index) of the points on each pixel's nearest surface.
    empty = np.uint64(0xFFFFFFFFFFFFFFFF)
    zbuffer = np.full(total, empty, dtype=np.uint64)
    for i in range(total):
        mask = masks[i]
        if mask == 0:
            continue
        zt = point_z[i]
        for slot in range(4):
            if mask & (1 << slot):
                t = base[i] + steps[slot]
                if zt > nearest[t] * surface_factor:
                    continue
                key = (np.uint64(dist_q[i, slot]) << np.uint64(32)) | np.uint64(i)
                if key < zbuffer[t]:
                    zbuffer[t] = key
    winner = np.empty(total, dtype=np.int64)
    low = np.uint64(0xFFFFFFFF)
    for t in range(total):
        winner[t] = NO_WINNER if zbuffer[t] == empty else np.int64(zbuffer[t] & low)
    return winner, target_z


@numba.njit(cache=True)
def chessboard_nearest(hit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chessboard distance and flat index of the nearest ``hit`` pixel, per view of ``(views, h, w)``.

    The two raster passes of ``scipy.ndimage.distance_transform_cdt`` (chessboard, image-plane
    neighbours only, ``return_indices``), with its tie order: forward over the neighbours up-left, up,
    up-right, left; backward over down-right, down, down-left, right; a neighbour wins only if strictly
    nearer. A view with no hit keeps distance -1 and each pixel its own index.
    """
    count, h, w = hit.shape
    n = h * w
    dist = np.empty(count * n, dtype=np.int32)
    near = np.empty(count * n, dtype=np.int64)
    flat_hit = hit.reshape(count * n)
    for i in range(count * n):
        dist[i] = 0 if flat_hit[i] else -1
        near[i] = i
    for k in range(count):
        block = k * n
        for y in range(h):
            for x in range(w):
                i = block + y * w + x
                if dist[i] != 0:
                    best, src = dist[i], i
                    if y > 0:
                        if x > 0:
                            best, src = _closer(dist, i - w - 1, best, src)
                        best, src = _closer(dist, i - w, best, src)
                        if x < w - 1:
                            best, src = _closer(dist, i - w + 1, best, src)
                    if x > 0:
                        best, src = _closer(dist, i - 1, best, src)
                    dist[i] = best
                    near[i] = near[src]
        for y in range(h - 1, -1, -1):
            for x in range(w - 1, -1, -1):
                i = block + y * w + x
                if dist[i] != 0:
                    best, src = dist[i], i
                    if y < h - 1:
                        if x < w - 1:
                            best, src = _closer(dist, i + w + 1, best, src)
                        best, src = _closer(dist, i + w, best, src)
                        if x > 0:
                            best, src = _closer(dist, i + w - 1, best, src)
                    if x < w - 1:
                        best, src = _closer(dist, i + 1, best, src)
                    dist[i] = best
                    near[i] = near[src]
    return dist.reshape(count, h, w), near.reshape(count, h, w)


@numba.njit(cache=True)
def _closer(dist: np.ndarray, j: int, best: int, src: int) -> tuple[int, int]:
    """scipy's chamfer step: neighbour ``j`` wins if it has a distance and is strictly nearer."""
    tt = dist[j]
    if tt >= 0 and (best < 0 or tt + 1 < best):
        return tt + 1, j
    return best, src


@numba.njit(cache=True)
def gather_channels(
    winner: np.ndarray,
    target_z: np.ndarray,
    distance: np.ndarray,
    nearest: np.ndarray,
    max_fill: float,
    rgb: np.ndarray,
    hole_rgb: np.ndarray,
    labels: np.ndarray,
    min_depth: np.float32,
    max_depth: np.float32,
    out_depth: np.ndarray,
    out_rgb: np.ndarray,
    out_labels: np.ndarray,
) -> None:
    """Fill every target pixel from its winner, or (a hole) from its nearest hit pixel's winner.

    Holes farther than ``max_fill`` (chessboard px) take only the depth (the edge extended) and keep
    ``hole_rgb`` and label 0; a view no point reached (distance -1) is neutral at ``max_depth``. The
    depth is clipped to ``[min_depth, max_depth]`` (float32). ``labels`` is ``(channels, total)`` int32.
    """
    total = winner.shape[0]
    channels = labels.shape[0]
    for t in range(total):
        src = winner[t]
        full = True
        if src < 0:
            gap = distance[t]
            if gap < 0:
                src = -1
            else:
                src = winner[nearest[t]]
                full = gap <= max_fill
        z = max_depth if src < 0 else target_z[src]
        z = min_depth if z < min_depth else z
        out_depth[t] = max_depth if z > max_depth else z
        if src >= 0 and full:
            for c in range(3):
                out_rgb[t, c] = rgb[src, c]
            for c in range(channels):
                out_labels[c, t] = labels[c, src]
        else:
            for c in range(3):
                out_rgb[t, c] = hole_rgb[c]
            for c in range(channels):
                out_labels[c, t] = 0
