"""Where an object can be seen from: its view points, and goal visibility from a start position.

An object's *view points* are the navigable grid cells whose horizontal distance to the object's
footprint (the x/z projection of its triangles) is at most ``radius`` and from which it is in view
at camera height: a straight line at ``camera_height`` from the cell to at least one cell of the
footprint crosses nothing that stands at that height (walls, tall furniture; the object itself does
not hide itself). An object lower than the camera counts as in view when no wall hides it. Success in
ObjectNav is STOP within 0.1 m (geodesic) of one of them.

Everything is vectorised over candidate cells; the occupancy at camera height is rasterised once per
grid and height and kept, per instance, so that an object can be left out of its own occlusion.
"""

from __future__ import annotations

import logging
import math
import weakref
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from imaginenav.core.body import CAMERA_HEIGHT, MAX_DEPTH
from imaginenav.world.navgrid import NavGrid, NavGridError
from imaginenav.world.raster import rays_clear, triangle_cell_hits
from imaginenav.world.scene import Scene

logger = logging.getLogger(__name__)

__all__ = ["object_view_points", "is_goal_visible_from", "object_footprint", "camera_occupancy", "yaw_facing"]


@dataclass
class _CameraHits:
    """Cells touched at camera height, with the instance id of the triangle that touched them."""

    flat: np.ndarray
    instance: np.ndarray


class _GridCache:
    def __init__(self) -> None:
        self.camera: dict[float, _CameraHits] = {}
        self.footprints: dict[int, tuple[np.ndarray, np.ndarray]] = {}


_CACHES: weakref.WeakKeyDictionary[NavGrid, _GridCache] = weakref.WeakKeyDictionary()


def _cache(grid: NavGrid) -> _GridCache:
    cache = _CACHES.get(grid)
    if cache is None:
        cache = _GridCache()
        _CACHES[grid] = cache
    return cache


def _object_triangles(scene: Scene, instance_id: int) -> np.ndarray:
    mask = scene.mesh.triangle_instance() == int(instance_id)
    if not mask.any():
        raise NavGridError(f"scene {scene.scene_id!r} has no triangles with instance id {instance_id}")
    return scene.mesh.triangles()[mask].astype(np.float64)


def object_footprint(scene: Scene, grid: NavGrid, instance_id: int) -> tuple[np.ndarray, np.ndarray]:
    """``(cells (N, 2), triangles (T, 3, 3))`` of an object: the cells its x/z projection touches
    (conservatively), and its triangles. Cached per grid."""
    cache = _cache(grid)
    key = int(instance_id)
    if key not in cache.footprints:
        tris = _object_triangles(scene, key)
        _, flat = triangle_cell_hits(tris, grid.origin, grid.cell, grid.shape, -1e9, 1e9)
        flat = np.unique(flat)
        cells = np.stack(np.divmod(flat, grid.shape[1]), axis=1)
        cache.footprints[key] = (cells, tris)
    return cache.footprints[key]


def _camera_hits(scene: Scene, grid: NavGrid, camera_height: float) -> _CameraHits:
    cache = _cache(grid)
    key = round(float(camera_height), 6)
    if key not in cache.camera:
        y = grid.floor_y + camera_height
        tris = scene.mesh.triangles()
        floor_id = scene.categories.get("floor", -1)
        keep = scene.mesh.triangle_category() != floor_id
        index = np.nonzero(keep)[0]
        t_idx, flat = triangle_cell_hits(tris[index], grid.origin, grid.cell, grid.shape, y - 1e-3, y + 1e-3)
        cache.camera[key] = _CameraHits(flat, scene.mesh.triangle_instance()[index][t_idx])
    return cache.camera[key]


def camera_occupancy(scene: Scene, grid: NavGrid, camera_height: float = CAMERA_HEIGHT, exclude_instances=()) -> np.ndarray:
    """(H, W) cells that something crosses at camera height, leaving out ``exclude_instances``."""
    hits = _camera_hits(scene, grid, camera_height)
    keep = ~np.isin(hits.instance, np.asarray(list(exclude_instances), dtype=np.int64))
    occupied = np.zeros(grid.shape[0] * grid.shape[1], bool)
    occupied[hits.flat[keep]] = True
    return occupied.reshape(grid.shape)


def _point_triangle_distance_2d(points: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Distance from each (K, 2) point to the union of (T, 3, 2) triangles (degenerate ones are segments)."""
    p = points[:, None, None, :]  # K, 1, 1, 2
    a = tris[None, :, :, :]  # 1, T, 3, 2
    b = np.roll(tris, -1, axis=1)[None]
    ab = b - a
    denom = np.maximum((ab**2).sum(-1), 1e-18)
    t = np.clip(((p - a) * ab).sum(-1) / denom, 0.0, 1.0)
    closest = a + t[..., None] * ab
    edge_d = np.sqrt(((p - closest) ** 2).sum(-1)).min(axis=2)  # K, T
    # Inside test by edge signs (only for triangles with area).
    cross = ab[..., 0] * (p[..., 1] - a[..., 1]) - ab[..., 1] * (p[..., 0] - a[..., 0])  # K, T, 3
    area = (tris[:, 1, 0] - tris[:, 0, 0]) * (tris[:, 2, 1] - tris[:, 0, 1]) - (tris[:, 1, 1] - tris[:, 0, 1]) * (
        tris[:, 2, 0] - tris[:, 0, 0]
    )
    inside = ((cross >= 0).all(-1) | (cross <= 0).all(-1)) & (np.abs(area)[None] > 1e-12)
    edge_d[inside] = 0.0
    return edge_d.min(axis=1)


def _free_space_reachable(occupied: np.ndarray, footprint: np.ndarray, cand: np.ndarray, fp_cells: np.ndarray) -> np.ndarray:
    """Candidates whose free-space distance to the footprint (at camera height) does not exceed
    their straight distance to its farthest corner: only those can have a sight line to it."""
    import skfmm

    phi = np.ones(footprint.shape)
    phi[footprint] = -1.0
    free = ~occupied | footprint
    try:
        solved = skfmm.distance(np.ma.MaskedArray(phi, mask=~free), dx=1.0, order=1)
    except ValueError:  # no free cell around the footprint: nothing to rule out
        return np.ones(len(cand), bool)
    around = np.ma.filled(solved, np.inf) + 0.5
    corners = np.array(
        [
            [fp_cells[:, 0].min(), fp_cells[:, 1].min()],
            [fp_cells[:, 0].min(), fp_cells[:, 1].max() + 1],
            [fp_cells[:, 0].max() + 1, fp_cells[:, 1].min()],
            [fp_cells[:, 0].max() + 1, fp_cells[:, 1].max() + 1],
        ],
        float,
    )
    centres = cand + 0.5
    farthest = np.linalg.norm(centres[:, None, :] - corners[None], axis=2).max(axis=1)
    # Slack for the marching method's overestimate around corners.
    return around[cand[:, 0], cand[:, 1]] <= farthest + 3.0


def _seen_from_any(blockers: np.ndarray, sources: np.ndarray, points: np.ndarray, resolution: float = 0.5) -> np.ndarray:
    """Whether each point (continuous cell coordinates) is in sight of at least one source.

    Shadow casting in polar coordinates around each source: every blocking cell (taken as its
    circumscribed disc, so conservatively) shadows the angular sector it covers beyond its nearest
    distance; a point is hidden from a source when it lies beyond the shadow of its sector.
    """
    block = np.argwhere(blockers) + 0.5
    seen = np.zeros(len(points), bool)
    if len(block) == 0:
        seen[:] = True
        return seen
    half_diag = math.sqrt(0.5)
    for src in sources:
        todo = np.nonzero(~seen)[0]
        if len(todo) == 0:
            break
        rel_b = block - src
        r_b = np.hypot(rel_b[:, 0], rel_b[:, 1])
        rel_p = points[todo] - src
        r_p = np.hypot(rel_p[:, 0], rel_p[:, 1])
        far = max(float(r_p.max()), 1.0)
        bins = max(64, int(math.ceil(2.0 * math.pi * far / resolution)))
        width = 2.0 * math.pi / bins
        near = r_b - half_diag
        inside = near <= 0.0
        if inside.any():
            # A blocker touching the source's own cell shadows nothing useful: skip it (the source is
            # a footprint cell, which may sit on the wall the object hangs on).
            rel_b, r_b, near = rel_b[~inside], r_b[~inside], near[~inside]
        shadow = np.full(bins, np.inf)
        if len(r_b):
            theta = np.arctan2(rel_b[:, 1], rel_b[:, 0])
            spread = np.arcsin(np.minimum(half_diag / r_b, 1.0))
            first = np.floor((theta - spread) / width).astype(np.int64)
            last = np.floor((theta + spread) / width).astype(np.int64)
            span = last - first + 1
            owner = np.repeat(np.arange(len(r_b)), span)
            offs = np.arange(owner.size) - np.repeat(np.cumsum(span) - span, span)
            np.minimum.at(shadow, (first[owner] + offs) % bins, near[owner])
        theta_p = np.arctan2(rel_p[:, 1], rel_p[:, 0])
        k = np.floor(theta_p / width).astype(np.int64) % bins
        seen[todo] = r_p < shadow[k]
    return seen


def yaw_facing(from_xz: np.ndarray, to_xz: np.ndarray) -> np.ndarray:
    """Headings (CCW about +y, habitat's convention: yaw 0 faces -z) that look from points to points."""
    d = np.asarray(to_xz, float) - np.asarray(from_xz, float)
    return np.arctan2(-d[..., 0], -d[..., 1])


def _spread(cells: np.ndarray, count: int) -> np.ndarray:
    if len(cells) <= count:
        return cells
    return cells[np.linspace(0, len(cells) - 1, count).round().astype(int)]


def object_view_points(
    scene: Scene,
    grid: NavGrid,
    instance_id: int,
    radius: float = 1.0,
    camera_height: float = CAMERA_HEIGHT,
    max_targets: int = 24,
) -> np.ndarray:
    """World positions (K, 3) of an object's view points (see the module docstring), at floor height.

    ``max_targets`` footprint cells (spread over its outline) are tried for cells that do not see the
    nearest footprint cell.
    """
    fp_cells, tris = object_footprint(scene, grid, instance_id)
    if len(fp_cells) == 0:
        return np.zeros((0, 3))
    reach = int(math.ceil(radius / grid.cell)) + 2
    lo = np.maximum(fp_cells.min(axis=0) - reach, 0)
    hi = np.minimum(fp_cells.max(axis=0) + reach + 1, np.array(grid.shape))
    window = (slice(lo[0], hi[0]), slice(lo[1], hi[1]))
    footprint = np.zeros(tuple(hi - lo), bool)
    footprint[fp_cells[:, 0] - lo[0], fp_cells[:, 1] - lo[1]] = True
    centre_distance, nearest = ndimage.distance_transform_edt(~footprint, return_indices=True)
    centre_distance = centre_distance * grid.cell
    candidates = grid.navigable[window] & (centre_distance <= radius + grid.cell)
    cand = np.argwhere(candidates)
    if len(cand) == 0:
        return np.zeros((0, 3))
    # Exact horizontal distance from each candidate centre to the object's projected triangles.
    centres = grid.cell_to_world(cand + lo)[:, [0, 2]]
    dist = np.full(len(cand), np.inf)
    tri2 = tris[:, :, [0, 2]]
    for k in range(0, len(cand), 512):
        dist[k : k + 512] = _point_triangle_distance_2d(centres[k : k + 512], tri2)
    cand = cand[dist <= radius + 1e-9]
    if len(cand) == 0:
        return np.zeros((0, 3))

    occupied = camera_occupancy(scene, grid, camera_height, exclude_instances=(instance_id,))[window]
    # A sight line is a path through free space at camera height, so a cell whose free-space
    # distance to the footprint exceeds its straight distance to the farthest footprint corner (the
    # next room, reached only through a door) cannot see the object and needs no rays.
    cand = cand[_free_space_reachable(occupied, footprint, cand, fp_cells - lo)]
    if len(cand) == 0:
        return np.zeros((0, 3))
    starts = cand + 0.5
    first = np.stack([nearest[0][cand[:, 0], cand[:, 1]], nearest[1][cand[:, 0], cand[:, 1]]], axis=1) + 0.5
    visible = rays_clear(occupied, starts, first, stop=footprint)
    unresolved = np.nonzero(~visible)[0]
    if len(unresolved):
        # The outline of the footprint is where sight lines arrive; try a spread of its cells.
        outline = footprint & ~ndimage.binary_erosion(footprint)
        targets = _spread(np.argwhere(outline), max_targets) + 0.5
        visible[unresolved] = _seen_from_any(occupied & ~footprint, targets, starts[unresolved])
    cells = cand[visible] + lo
    return grid.cell_to_world(cells)


def is_goal_visible_from(
    scene: Scene,
    grid: NavGrid,
    position,
    instance_ids,
    max_range: float = MAX_DEPTH,
    camera_height: float = CAMERA_HEIGHT,
    max_targets: int = 4096,
) -> bool:
    """Whether any of the objects ``instance_ids`` is in line of sight at camera height from
    ``position`` within ``max_range`` metres (the depth sensor's range), looking in any direction
    (the agent can turn)."""
    ids = [int(i) for i in instance_ids]
    if not ids:
        return False
    origin = grid.world_to_grid(np.asarray(position, float).reshape(3))
    occupied = camera_occupancy(scene, grid, camera_height, exclude_instances=ids)
    target_mask = np.zeros(grid.shape, bool)
    all_targets = []
    for iid in ids:
        cells, _ = object_footprint(scene, grid, iid)
        if len(cells) == 0:
            continue
        target_mask[cells[:, 0], cells[:, 1]] = True
        d = np.linalg.norm(cells + 0.5 - origin, axis=1) * grid.cell
        close = cells[d <= max_range]
        all_targets.append(_spread(close, max_targets))
    if not all_targets:
        return False
    targets = np.concatenate(all_targets) + 0.5
    if len(targets) == 0:
        return False
    return bool(_seen_from_any(occupied & ~target_mask, origin[None], targets).any())
