"""Frontiers (Yamauchi, CIRA 1997): the boundary between seen free space and unseen space, frontier
goals (passable cells near a frontier, reachable from the agent) and whether a goal still holds.

Exploration works on a *window* of the grid around everything seen (``frontier_window``): its
masks, clearance and labelled frontier clusters, its first cell at grid (row, col) ``offset``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from imaginenav.mapping.grid import OccupancyGrid
from imaginenav.mapping.planning import clearance_map, grid_distances
from imaginenav.mapping.steering import step_is_clear

__all__ = [
    "GOAL_CHECKS",
    "FrontierCandidates",
    "FrontierGoal",
    "MapWindow",
    "away_from",
    "close_seen_gaps",
    "frontier_clusters",
    "frontier_goal_candidates",
    "frontier_goal_cells",
    "frontier_near",
    "frontier_window",
    "goal_invalid",
    "window_path_is_passable",
    "window_probe_is_clear",
]

_EIGHT_CONNECTED = ndimage.generate_binary_structure(2, 2)


@dataclass
class MapWindow:
    """What exploration looks at in one step: a square window of the grid."""

    offset: np.ndarray
    """Grid (row, col) of the window's first cell."""
    occupied: np.ndarray
    seen: np.ndarray
    """Seen cells (with one-cell gaps closed when asked)."""
    free: np.ndarray
    """Seen and not occupied."""
    frontier: np.ndarray
    """Labelled frontier clusters (0: none)."""
    cell_size: float = 0.05
    """Metres per cell."""
    _clearance: np.ndarray | None = field(default=None, repr=False)

    @property
    def clearance(self) -> np.ndarray:
        """Distance to the nearest occupied cell, metres (computed on first use: a step that only
        checks a few cells reads ``clearance_at`` instead)."""
        if self._clearance is None:
            self._clearance = clearance_map(self.occupied, self.cell_size)
        return self._clearance

    def clearance_at(self, row: np.ndarray, col: np.ndarray, up_to: float) -> np.ndarray:
        """``clearance[row, col]`` where it is below ``up_to`` metres; elsewhere some value >= ``up_to``.

        Without the whole clearance at hand, only the cells around the query (``up_to`` beyond
        their bounding box) are transformed: an obstacle nearer than ``up_to`` to a queried cell
        lies in that box, so every comparison with a threshold <= ``up_to`` comes out as on the whole window.
        """
        row, col = np.asarray(row, int), np.asarray(col, int)
        if self._clearance is not None or not len(row):
            return self.clearance[row, col]
        margin = int(math.ceil(up_to / self.cell_size)) + 1
        r0, c0 = max(int(row.min()) - margin, 0), max(int(col.min()) - margin, 0)
        r1 = min(int(row.max()) + margin + 1, self.occupied.shape[0])
        c1 = min(int(col.max()) + margin + 1, self.occupied.shape[1])
        local = clearance_map(self.occupied[r0:r1, c0:c1], self.cell_size)
        return local[row - r0, col - c0]


def frontier_window(
    grid: OccupancyGrid, *, margin: float, close_holes: bool, wall_band: int, min_frontier_size: float
) -> MapWindow:
    """The window around everything seen, ``margin`` metres beyond it, with its frontiers
    (``frontier_clusters`` with ``wall_band`` and ``min_frontier_size``)."""
    rows, cols = grid.window(margin=math.ceil(margin / grid.cell_size))
    occupied = grid.occupied((rows, cols))
    seen = grid.seen((rows, cols))
    if close_holes:
        seen = close_seen_gaps(seen)
    free = seen & ~occupied
    frontier = frontier_clusters(free, seen, occupied, wall_band=wall_band, min_size=min_frontier_size, cell_size=grid.cell_size)
    return MapWindow(
        offset=np.array([rows.start, cols.start]),
        occupied=occupied,
        seen=seen,
        free=free,
        frontier=frontier,
        cell_size=grid.cell_size,
    )


def close_seen_gaps(seen: np.ndarray) -> np.ndarray:
    """The seen mask with one-cell unseen gaps between far rays closed (a 3 x 3 morphological closing)."""
    return seen | _erode(_dilate(seen, 3), 3)


def frontier_clusters(
    free: np.ndarray, seen: np.ndarray, occupied: np.ndarray, *, wall_band: int, min_size: float, cell_size: float
) -> np.ndarray:
    """Labelled frontier clusters (0: none) of a window: free cells 4-adjacent to unseen cells, 8-connected.

    Unseen cells within a ``wall_band`` x ``wall_band`` square of an obstacle do not count: they are the
    unseen backs of walls, not openings. Clusters of fewer cells than ``min_size`` metres are dropped.
    """
    unknown = ~seen & ~_dilate(occupied, wall_band)
    frontier = free & _dilate_four(unknown)
    labels, count = ndimage.label(frontier, structure=_EIGHT_CONNECTED)
    if count == 0:
        return labels
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    small = sizes < max(1, math.ceil(min_size / cell_size))
    small[0] = True
    labels[small[labels]] = 0
    return labels


def frontier_goal_cells(
    distances: np.ndarray, passable: np.ndarray, frontier: np.ndarray, cell_size: float, goal_radius: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Candidate frontier goals: reachable passable cells within ``goal_radius`` (metres) of a frontier.

    Returns their rows and columns, and the (rows, cols) grids of each cell's nearest frontier cell's row
    and column (a candidate belongs to the cluster nearest to it).
    """
    to_frontier, (near_r, near_c) = ndimage.distance_transform_edt(frontier == 0, return_indices=True)
    candidate = passable & np.isfinite(distances) & (to_frontier * cell_size <= goal_radius)
    cand_r, cand_c = np.nonzero(candidate)
    return cand_r, cand_c, near_r, near_c


def away_from(
    centres: np.ndarray, position: np.ndarray, reach_distance: float, blacklist: Sequence[np.ndarray], blacklist_radius: float
) -> np.ndarray:
    """Which (N, 2) goal points are worth driving to: beyond ``reach_distance`` of ``position`` (nearer
    would be "reached" at once) and beyond ``blacklist_radius`` of every blacklisted goal."""
    keep = np.linalg.norm(centres - position, axis=1) > reach_distance
    if blacklist:
        black = np.asarray(blacklist)
        d2 = ((centres[:, None, :] - black[None, :, :]) ** 2).sum(-1)
        keep &= d2.min(axis=1) > blacklist_radius**2
    return keep


def frontier_near(frontier: np.ndarray, cell: tuple[int, int], offset: np.ndarray, radius: float, cell_size: float) -> bool:
    """Whether any frontier cell of the window lies in the square ``radius`` metres around grid ``cell``."""
    n = math.ceil(radius / cell_size)
    r, c = cell[0] - offset[0], cell[1] - offset[1]
    return bool(frontier[max(0, r - n) : r + n + 1, max(0, c - n) : c + n + 1].any())


@dataclass
class FrontierGoal:
    """A frontier goal being driven to."""

    cell: tuple[int, int]
    """Grid (row, col) of the goal cell."""
    point: np.ndarray
    """Its centre, (right, forward) metres."""
    path: np.ndarray
    """(K, 2) (right, forward) metres from the agent to the goal."""
    distance: float
    """Geodesic cost-weighted distance at planning time, metres."""
    budget: int
    """Steps allowed to reach it."""
    steps: int = 0
    """Steps taken toward it."""
    progress: int = 0
    """Index of the path point last passed."""


@dataclass
class FrontierCandidates:
    """Reachable frontier goal cells of a window, with the Dijkstra field they were found by."""

    start: int
    """The agent's window node (``row * n + col``)."""
    distances: np.ndarray
    """(n, n) cost-weighted distances from the agent (inf where unreachable)."""
    predecessors: np.ndarray
    """Dijkstra's predecessor array (for ``planning.grid_path``)."""
    rows: np.ndarray
    """Window rows of the candidate cells."""
    cols: np.ndarray
    """Window columns of the candidate cells."""
    nearest_rows: np.ndarray
    """(n, n) window row of each cell's nearest frontier cell."""
    nearest_cols: np.ndarray
    """(n, n) window column of each cell's nearest frontier cell."""
    centres: np.ndarray
    """(N, 2) (right, forward) centres of the candidate cells."""


def frontier_goal_candidates(
    grid: OccupancyGrid,
    window: MapWindow,
    start_cell: tuple[int, int],
    cost: np.ndarray,
    passable: np.ndarray,
    *,
    goal_radius: float,
    position: np.ndarray,
    reach_distance: float,
    blacklist: Sequence[np.ndarray],
    blacklist_radius: float,
) -> FrontierCandidates:
    """Dijkstra from the agent's window cell ``start_cell`` over ``passable`` cells, and the goal cells
    worth driving to: reachable, passable, within ``goal_radius`` of a frontier, beyond
    ``reach_distance`` of ``position`` and ``blacklist_radius`` of every blacklisted goal."""
    n = passable.shape[1]
    start = int(start_cell[0] * n + start_cell[1])
    distances, predecessors = grid_distances(cost, passable, start, grid.cell_size)
    cand_r, cand_c, near_r, near_c = frontier_goal_cells(distances, passable, window.frontier, grid.cell_size, goal_radius)
    centres = grid.centre(cand_r + window.offset[0], cand_c + window.offset[1])
    keep = away_from(centres, position, reach_distance, blacklist, blacklist_radius)
    return FrontierCandidates(
        start=start,
        distances=distances,
        predecessors=predecessors,
        rows=cand_r[keep],
        cols=cand_c[keep],
        nearest_rows=near_r,
        nearest_cols=near_c,
        centres=centres[keep],
    )


GOAL_CHECKS = ("reached", "vanished", "budget", "blocked")
"""``goal_invalid``'s checks, in FBE's order: the first that fails is the reason."""


def goal_invalid(
    goal: FrontierGoal,
    grid: OccupancyGrid,
    window: MapWindow,
    position: np.ndarray,
    *,
    reach_distance: float,
    frontier_radius: float,
    agent_radius: float,
    checks: Sequence[str] = GOAL_CHECKS,
) -> str | None:
    """Why ``goal`` must be replaced, or None. The checks, in the order of ``checks``:

    - ``reached``: the agent is within ``reach_distance`` of it;
    - ``vanished``: no frontier cell within ``frontier_radius`` (a square) of it;
    - ``budget``: its steps are spent;
    - ``blocked``: the rest of its path is no longer passable (new obstacles seen, a collision).
    """
    for check in checks:
        if check == "reached":
            failed = bool(np.linalg.norm(position - goal.point) <= reach_distance)
        elif check == "vanished":
            failed = not frontier_near(window.frontier, goal.cell, window.offset, frontier_radius, grid.cell_size)
        elif check == "budget":
            failed = goal.steps >= goal.budget
        elif check == "blocked":
            failed = not window_path_is_passable(grid, window, goal.path[goal.progress + 1 :], agent_radius)
        else:
            raise ValueError(f"unknown goal check {check!r}; known: {GOAL_CHECKS}")
        if failed:
            return check
    return None


def window_path_is_passable(grid: OccupancyGrid, window: MapWindow, points: np.ndarray, agent_radius: float) -> bool:
    """``planning.path_is_passable`` in a window, reading its clearance only around the path."""
    if not len(points):
        return True
    row, col, ok = grid.window_index(points, window.offset, window.occupied.shape)
    return bool(ok.all() and not (window.clearance_at(row, col, agent_radius) < agent_radius).any())


def window_probe_is_clear(grid: OccupancyGrid, window: MapWindow, probe: np.ndarray, agent_radius: float) -> bool:
    """``steering.probe_is_clear`` in a window, reading its clearance only around the probe."""
    row, col, ok = grid.window_index(probe, window.offset, window.occupied.shape)
    if not ok.all():
        return True
    return step_is_clear(window.clearance_at(row, col, agent_radius), agent_radius)


def _dilate(mask: np.ndarray, size: int) -> np.ndarray:
    """Binary dilation by a size x size square (separable max filter: faster than binary_dilation)."""
    return ndimage.maximum_filter(mask.view(np.uint8), size=size, mode="constant", cval=0).view(bool)


def _erode(mask: np.ndarray, size: int) -> np.ndarray:
    """Binary erosion by a size x size square; outside the array counts as set (no border loss)."""
    return ndimage.minimum_filter(mask.view(np.uint8), size=size, mode="constant", cval=1).view(bool)


def _dilate_four(mask: np.ndarray) -> np.ndarray:
    """The mask and its 4-neighbours (a binary dilation by the 4-connected cross, without its overhead)."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out
