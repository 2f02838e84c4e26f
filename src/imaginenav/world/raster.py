"""Rasterisation and line of sight on a top-down cell grid: which cells a triangle touches inside a
height slab (exact triangle/box overlap, vectorised), boolean masks of them, and whether straight
rays between cells cross a blocked one.

The grid's conventions are ``NavGrid``'s: cell ``(i, j)`` is row ``i`` along +z and column ``j``
along +x, with its centre at ``origin + ((j + 0.5) * cell, (i + 0.5) * cell)`` in (x, z). Used by
``world.navgrid`` and ``world.viewpoints``; imports numpy only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["triangle_cell_hits", "rasterize_triangles", "rays_clear"]


# ---------------------------------------------------------------------------------------------------
# Rasterisation
# ---------------------------------------------------------------------------------------------------


def _slab_bounds(tris: np.ndarray, y_lo: float, y_hi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x/z bounds of each triangle's part inside ``y_lo <= y <= y_hi`` and whether it has one.

    The part is a convex polygon whose corners are the triangle's corners inside the slab and the
    points where its edges cross the slab's two planes.
    """
    ys = tris[:, :, 1]
    points = [tris[:, k, :] for k in range(3)]
    valid = [(ys[:, k] >= y_lo) & (ys[:, k] <= y_hi) for k in range(3)]
    for k in range(3):
        a, b = tris[:, k, :], tris[:, (k + 1) % 3, :]
        for plane in (y_lo, y_hi):
            da, db = a[:, 1] - plane, b[:, 1] - plane
            crosses = da * db < 0
            t = np.where(crosses, da / np.where(crosses, da - db, 1.0), 0.0)
            points.append(a + t[:, None] * (b - a))
            valid.append(crosses)
    pts = np.stack(points, axis=1)  # (T, 9, 3)
    ok = np.stack(valid, axis=1)
    lo = np.where(ok[..., None], pts, np.inf).min(axis=1)[:, [0, 2]]
    hi = np.where(ok[..., None], pts, -np.inf).max(axis=1)[:, [0, 2]]
    return lo, hi, ok.any(axis=1)


def triangle_cell_hits(
    tris: np.ndarray,
    origin: Sequence[float],
    cell: float,
    shape: tuple[int, int],
    y_lo: float,
    y_hi: float,
    half_xz: float | None = None,
    max_pairs: int = 1_500_000,
) -> tuple[np.ndarray, np.ndarray]:
    """Which grid cells each triangle touches inside the slab ``y_lo <= y <= y_hi``.

    A cell is hit when the triangle overlaps the box ``[cx ± half_xz] x [y_lo, y_hi] x [cz ± half_xz]``
    (the separating-axis test of Akenine-Möller, exact and so conservative). ``half_xz`` defaults to
    half a cell (the whole cell); ``0`` samples the vertical line through the cell centre.
    Returns ``(triangle_index, flat_cell_index)`` pairs.
    """
    tris = np.asarray(tris, dtype=np.float64).reshape(-1, 3, 3)
    height, width = int(shape[0]), int(shape[1])
    h = cell / 2.0 if half_xz is None else float(half_xz)
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64))
    if len(tris) == 0:
        return empty
    x0, z0 = float(origin[0]), float(origin[1])
    lo, hi, keep = _slab_bounds(tris, y_lo, y_hi)
    with np.errstate(invalid="ignore"):
        j_lo = np.ceil((lo[:, 0] - h - x0) / cell - 0.5)
        j_hi = np.floor((hi[:, 0] + h - x0) / cell - 0.5)
        i_lo = np.ceil((lo[:, 1] - h - z0) / cell - 0.5)
        i_hi = np.floor((hi[:, 1] + h - z0) / cell - 0.5)
    keep &= np.isfinite(j_lo) & np.isfinite(i_lo)
    index = np.nonzero(keep)[0]
    if len(index) == 0:
        return empty
    tris = tris[index]
    j_lo = np.maximum(j_lo[index], 0).astype(np.int64)
    i_lo = np.maximum(i_lo[index], 0).astype(np.int64)
    j_hi = np.minimum(j_hi[index], width - 1).astype(np.int64)
    i_hi = np.minimum(i_hi[index], height - 1).astype(np.int64)
    inside = (j_hi >= j_lo) & (i_hi >= i_lo)
    tris, index = tris[inside], index[inside]
    j_lo, j_hi, i_lo, i_hi = j_lo[inside], j_hi[inside], i_lo[inside], i_hi[inside]
    if len(index) == 0:
        return empty
    nj = j_hi - j_lo + 1
    counts = (i_hi - i_lo + 1) * nj

    # Candidate separating axes that the cell enumeration does not already settle: the triangle's
    # normal and the nine cross products of its edges with the box axes.
    edges = np.stack([tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 1], tris[:, 0] - tris[:, 2]], axis=1)
    normal = np.cross(edges[:, 0], edges[:, 1])
    zeros = np.zeros_like(edges[..., 0])
    ex = np.stack([zeros, -edges[..., 2], edges[..., 1]], axis=-1)  # x-axis cross edge
    ey = np.stack([edges[..., 2], zeros, -edges[..., 0]], axis=-1)
    ez = np.stack([-edges[..., 1], edges[..., 0], zeros], axis=-1)
    axes = np.concatenate([normal[:, None, :], ex, ey, ez], axis=1)  # (T, 10, 3)
    cy, hy = 0.5 * (y_lo + y_hi), 0.5 * (y_hi - y_lo)
    proj = np.einsum("tak,tvk->tav", axes, tris)
    shift = axes[..., 1] * cy
    pmin = proj.min(axis=2) - shift
    pmax = proj.max(axis=2) - shift
    # Relative slack keeps touching contacts (a face exactly on a cell edge) as hits.
    radius = h * np.abs(axes[..., 0]) + hy * np.abs(axes[..., 1]) + h * np.abs(axes[..., 2])
    radius = radius + 1e-9 * (np.abs(axes).sum(axis=2) + 1.0)

    # Which axes can still separate: none for an axis-aligned vertical face (its slab part projects
    # onto the bounds just enumerated), the three in-plane edge normals for a horizontal one, all
    # ten otherwise.
    n_len = np.linalg.norm(normal, axis=1) + 1e-300
    nx, ny, nz = (np.abs(normal[:, k]) / n_len for k in range(3))
    vertical_aligned = (ny < 1e-9) & ((nx < 1e-9) | (nz < 1e-9))
    horizontal = (nx < 1e-9) & (nz < 1e-9)
    classes = [
        (np.nonzero(vertical_aligned)[0], np.zeros(0, np.int64)),
        (np.nonzero(horizontal & ~vertical_aligned)[0], np.array([4, 5, 6])),
        (np.nonzero(~horizontal & ~vertical_aligned)[0], np.arange(10)),
    ]

    out_t: list[np.ndarray] = []
    out_c: list[np.ndarray] = []
    for members, axis_ids in classes:
        if len(members) == 0:
            continue
        bounds = np.cumsum(counts[members])
        start = 0
        while start < len(members):
            base = bounds[start - 1] if start else 0
            stop = max(int(np.searchsorted(bounds, base + max_pairs, side="right")), start + 1)
            sel = members[start:stop]
            c = counts[sel]
            t_rep = np.repeat(sel, c)
            offsets = np.repeat(np.cumsum(c) - c, c)
            k = np.arange(t_rep.size, dtype=np.int64) - offsets
            di, dj = np.divmod(k, nj[t_rep])
            ii = i_lo[t_rep] + di
            jj = j_lo[t_rep] + dj
            if len(axis_ids):
                cx = x0 + (jj + 0.5) * cell
                cz = z0 + (ii + 0.5) * cell
                hit = np.ones(t_rep.size, bool)
                for a in axis_ids:
                    s_proj = axes[t_rep, a, 0] * cx + axes[t_rep, a, 2] * cz
                    r = radius[t_rep, a]
                    hit &= ((pmin[t_rep, a] - s_proj) <= r) & ((pmax[t_rep, a] - s_proj) >= -r)
                t_rep, ii, jj = t_rep[hit], ii[hit], jj[hit]
            out_t.append(index[t_rep])
            out_c.append(ii * width + jj)
            start = stop
    if not out_t:
        return empty
    return np.concatenate(out_t), np.concatenate(out_c)


def rasterize_triangles(
    tris: np.ndarray,
    origin: Sequence[float],
    cell: float,
    shape: tuple[int, int],
    y_lo: float,
    y_hi: float,
    half_xz: float | None = None,
) -> np.ndarray:
    """Boolean ``shape`` mask of the cells ``triangle_cell_hits`` finds."""
    _, flat = triangle_cell_hits(tris, origin, cell, shape, y_lo, y_hi, half_xz)
    mask = np.zeros(int(shape[0]) * int(shape[1]), bool)
    mask[flat] = True
    return mask.reshape(shape)


# ---------------------------------------------------------------------------------------------------
# Line of sight
# ---------------------------------------------------------------------------------------------------


def rays_clear(
    blocked: np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    stop: np.ndarray | None = None,
    step: float = 1.0 / 3.0,
    max_samples: int = 2_000_000,
) -> np.ndarray:
    """For each ray from ``starts[k]`` to ``ends[k]`` (continuous cell coordinates ``(row, col)``,
    cell ``(i, j)`` spanning ``[i, i + 1) x [j, j + 1)``), whether no ``blocked`` cell lies on it.

    The ray is sampled every ``step`` cells; samples in the start cell are ignored. With ``stop``, the
    ray ends at the first sample inside a ``stop`` cell (the target object's footprint, which may
    overlap a wall it hangs on); it is clear when no blocked sample comes before that.
    """
    starts = np.asarray(starts, float).reshape(-1, 2)
    ends = np.asarray(ends, float).reshape(-1, 2)
    n = len(starts)
    result = np.zeros(n, bool)
    if n == 0:
        return result
    height, width = blocked.shape
    lengths = np.linalg.norm(ends - starts, axis=1)
    # Rays sorted by length and cut in chunks, so that each chunk samples only as far as it needs.
    order = np.argsort(lengths, kind="stable")
    start_cell = np.floor(starts).astype(np.int64)
    pos = 0
    while pos < n:
        longest = lengths[order[min(n, pos + 256) - 1]]
        samples = int(np.ceil(longest / step)) + 1
        count = max(256, max_samples // samples)
        sel = order[pos : pos + count]
        samples = int(np.ceil(lengths[sel].max() / step)) + 1
        pos += len(sel)
        t = np.linspace(0.0, 1.0, samples)
        a, b = starts[sel], ends[sel]
        pts = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
        cells = np.floor(pts).astype(np.int64)
        rows = np.clip(cells[..., 0], 0, height - 1)
        cols = np.clip(cells[..., 1], 0, width - 1)
        in_start = (cells[..., 0] == start_cell[sel, None, 0]) & (cells[..., 1] == start_cell[sel, None, 1])
        hit_block = blocked[rows, cols] & ~in_start
        if stop is None:
            result[sel] = ~hit_block.any(axis=1)
        else:
            hit_stop = stop[rows, cols]
            hit_block &= ~hit_stop
            first_stop = np.where(hit_stop.any(axis=1), hit_stop.argmax(axis=1), samples)
            first_block = np.where(hit_block.any(axis=1), hit_block.argmax(axis=1), samples + 1)
            result[sel] = first_block > first_stop
    return result
