"""The occupancy grid: hit and free-sighting counts on square cells of the episode frame's floor.

Cell ``[row, col]`` spans ``origin + (col, row) * cell_size`` (right, forward) and one cell on. A
cell is occupied when its hits outweigh half its free sightings (``occupied_cells``), so one
spurious hit is cleared by later views; seen once it has any evidence at all.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["OccupancyGrid", "disk_points", "occupied_cells"]

Window = tuple[slice, slice]
"""A (rows, cols) part of a grid's arrays."""


def occupied_cells(hits: np.ndarray, frees: np.ndarray) -> np.ndarray:
    """Bool grid: a cell's obstacle hits outweigh half its free sightings (one spurious hit is cleared)."""
    return (hits > 0) & (2 * hits >= frees)


def disk_points(centre: np.ndarray, radius: float, cell_size: float) -> np.ndarray:
    """(N, 2) points on a ``cell_size`` lattice within ``radius`` of ``centre`` (to mark a footprint)."""
    n = math.ceil(radius / cell_size) + 1
    offsets = np.arange(-n, n + 1) * cell_size
    ox, oy = np.meshgrid(offsets, offsets)
    disk = np.stack([ox.ravel(), oy.ravel()], -1)
    return centre + disk[np.hypot(disk[:, 0], disk[:, 1]) <= radius]


class OccupancyGrid:
    """Hit and free-sighting counts on a square grid of the episode frame, (right, forward) metres.

    ``size`` metres a side (rounded up to whole cells), centred on ``centre``. Each ``add`` counts
    once per cell per call, whatever the number of points in it: one sighting per step.
    """

    def __init__(self, size: float, cell_size: float, centre: Sequence[float] | np.ndarray = (0.0, 0.0)) -> None:
        self.cell_size = float(cell_size)
        self.cells = math.ceil(size / cell_size)
        self.origin = np.asarray(centre, float) - self.cells * self.cell_size / 2.0
        """(right, forward) corner of cell [0, 0], metres."""
        self.hits = np.zeros((self.cells, self.cells), dtype=np.int32)
        self.frees = np.zeros_like(self.hits)
        self.lo = np.array([self.cells, self.cells])
        """Smallest (row, col) touched so far; with ``hi`` bounds the part of the grid in use."""
        self.hi = np.array([-1, -1])
        self.dropped_points = 0
        """Points added that fell outside the grid."""

    @property
    def shape(self) -> tuple[int, int]:
        return (self.cells, self.cells)

    # -- points and cells ---------------------------------------------------------------------

    def index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row (forward), column (right) of (N, 2) (right, forward) points, and which lie inside the grid."""
        ij = np.floor((np.asarray(xy, float).reshape(-1, 2) - self.origin) / self.cell_size).astype(np.int64)
        col, row = ij[:, 0], ij[:, 1]
        inside = (row >= 0) & (row < self.cells) & (col >= 0) & (col < self.cells)
        return row, col, inside

    def centre(self, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        """(N, 2) (right, forward) centres of cells."""
        c = self.cell_size
        return np.stack([self.origin[0] + (np.asarray(col) + 0.5) * c, self.origin[1] + (np.asarray(row) + 0.5) * c], -1)

    def window_index(
        self, xy: np.ndarray, offset: np.ndarray, shape: tuple[int, ...]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row, column of (N, 2) (right, forward) points in a window of the grid (its first cell at grid
        (row, col) ``offset``, ``shape`` cells) and which lie inside both the grid and the window."""
        row, col, inside = self.index(xy)
        row, col = row - offset[0], col - offset[1]
        ok = inside & (row >= 0) & (row < shape[0]) & (col >= 0) & (col < shape[1])
        return row, col, ok

    def lookup(self, mask: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """``mask`` (grid-sized) at (N, 2) (right, forward) points; False outside the grid."""
        row, col, inside = self.index(xy)
        out = np.zeros(len(row), bool)
        out[inside] = mask[row[inside], col[inside]]
        return out

    # -- evidence -----------------------------------------------------------------------------

    def add(self, grid: np.ndarray, xy: np.ndarray, amount: int = 1) -> None:
        """Add ``amount`` to ``grid`` (``hits`` or ``frees``) once per cell that any of the points fall in."""
        row, col, inside = self.index(xy)
        self.dropped_points += int(np.count_nonzero(~inside))
        if not inside.any():
            return
        row, col = row[inside], col[inside]
        grid[row, col] += amount
        self.lo = np.minimum(self.lo, [row.min(), col.min()])
        self.hi = np.maximum(self.hi, [row.max(), col.max()])

    def add_sightings(self, hits_xy: np.ndarray, free_xy: np.ndarray) -> None:
        """One step's depth evidence: seen-free points, then obstacle points."""
        self.add(self.frees, free_xy)
        self.add(self.hits, hits_xy)

    def clear_footprint(self, position: np.ndarray, agent_radius: float) -> None:
        """The agent stands at ``position``, so no obstacle can: clear the hits under its body (one cell in)."""
        footprint = disk_points(position, max(agent_radius - self.cell_size, 0.0), self.cell_size)
        row, col, inside = self.index(footprint)
        self.hits[row[inside], col[inside]] = 0

    def add_step_evidence(self, hits_xy: np.ndarray, free_xy: np.ndarray, position: np.ndarray, agent_radius: float) -> None:
        """One step's depth evidence with the agent's footprint at ``position`` seen free (in the same
        sighting) and cleared of hits afterwards: it stands there, so nothing else does."""
        self.add_sightings(hits_xy, np.concatenate([free_xy, disk_points(position, agent_radius, self.cell_size)]))
        self.clear_footprint(position, agent_radius)

    def mark_collision(self, points: np.ndarray, weight: int) -> None:
        """Obstacles the cameras missed (where a blocked forward move hit): ``weight`` hits each."""
        self.add(self.hits, points, amount=weight)

    # -- masks --------------------------------------------------------------------------------

    def occupied(self, window: Window | None = None) -> np.ndarray:
        """Bool grid (or window of it): hits outweigh half the free sightings."""
        hits, frees = (self.hits, self.frees) if window is None else (self.hits[window], self.frees[window])
        return occupied_cells(hits, frees)

    def seen(self, window: Window | None = None) -> np.ndarray:
        """Bool grid (or window of it): any evidence at all."""
        hits, frees = (self.hits, self.frees) if window is None else (self.hits[window], self.frees[window])
        return (hits > 0) | (frees > 0)

    def free(self, window: Window | None = None) -> np.ndarray:
        """Bool grid (or window of it): seen and not occupied."""
        return self.seen(window) & ~self.occupied(window)

    def window(self, margin: int) -> Window:
        """A square part of the grid around everything touched, ``margin`` cells beyond it.

        Square: the planners index it as n x n cells.
        """
        if (self.hi < 0).any():
            c = self.cells // 2
            lo, hi = np.array([c, c]), np.array([c, c])
        else:
            lo, hi = self.lo, self.hi
        side = min(self.cells, int((hi - lo).max()) + 1 + 2 * margin)
        centre = (lo + hi + 1) // 2
        start = np.clip(centre - side // 2, 0, self.cells - side)
        return slice(int(start[0]), int(start[0]) + side), slice(int(start[1]), int(start[1]) + side)
