"""Clearance and path planning on a grid: costs near obstacles, the 8-connected graph, Dijkstra, paths.

Nodes of a (rows, cols) grid are ``row * cols + col``. Paths are (K, 2) (right, forward) metres,
the first point moved to the agent's own position.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from imaginenav.mapping.config import PathCostConfig
from imaginenav.mapping.grid import OccupancyGrid

__all__ = [
    "clearance_map",
    "grid_distances",
    "grid_graph",
    "grid_path",
    "path_cost",
    "path_is_passable",
    "trace_path",
]

_NEIGHBOURS = ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))


def clearance_map(occupied: np.ndarray, cell_size: float) -> np.ndarray:
    """Distance from each cell centre to the nearest occupied cell, metres (inf when none is)."""
    if not occupied.any():
        return np.full(occupied.shape, np.inf)
    return ndimage.distance_transform_edt(~occupied) * cell_size


def path_cost(clearance: np.ndarray, agent_radius: float, costs: PathCostConfig) -> tuple[np.ndarray, np.ndarray]:
    """Per-cell cost factor and passability from the clearance (metres) to obstacles.

    Impassable nearer than ``agent_radius``; cost ``1 + inflation_cost`` within ``agent_radius +
    clearance_margin``; beyond it a soft cost falling from ``soft_cost`` to 0 at ``soft_clearance``.
    """
    passable = clearance >= agent_radius
    inner = agent_radius + costs.clearance_margin
    soft = np.clip((costs.soft_clearance - clearance) / max(costs.soft_clearance - inner, 1e-6), 0.0, 1.0)
    cost = 1.0 + np.where(clearance < inner, costs.inflation_cost, costs.soft_cost * soft)
    return cost, passable


def grid_graph(cost: np.ndarray, passable: np.ndarray, cell_size: float) -> csr_matrix:
    """8-connected graph of a (rows, cols) grid; node ``r * cols + c``; an edge's weight is its length
    (metres) times the mean cost of its ends.

    No edge enters an impassable cell; edges leave every cell (so a start wedged too near an
    obstacle can still get out).
    """
    rows, cols = cost.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    sources, targets, weights = [], [], []
    for dr, dc in _NEIGHBOURS:
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        src = index[r0:r1, c0:c1]
        dst = index[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        ok = passable[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        length = cell_size * (math.sqrt(2.0) if dr and dc else 1.0)
        w = length * 0.5 * (cost[r0:r1, c0:c1] + cost[r0 + dr : r1 + dr, c0 + dc : c1 + dc])
        sources.append(src[ok])
        targets.append(dst[ok])
        weights.append(w[ok])
    nodes = rows * cols
    return csr_matrix((np.concatenate(weights), (np.concatenate(sources), np.concatenate(targets))), shape=(nodes, nodes))


def trace_path(predecessors: np.ndarray, start: int, target: int) -> np.ndarray | None:
    """Node indices from ``start`` to ``target`` along a Dijkstra predecessor array; None if unconnected."""
    chain = [int(target)]
    while chain[-1] != start:
        node = int(predecessors[chain[-1]])
        if node < 0:
            return None
        chain.append(node)
    return np.asarray(chain[::-1])


def grid_distances(cost: np.ndarray, passable: np.ndarray, start: int, cell_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Dijkstra over ``grid_graph`` from node ``start`` (``row * cols + col``): the (rows, cols) distances
    (metres times cost; inf where unreachable) and the predecessor array for ``trace_path``."""
    distances, predecessors = dijkstra(grid_graph(cost, passable, cell_size), indices=start, return_predecessors=True)
    return distances.reshape(passable.shape), predecessors


def grid_path(
    grid: OccupancyGrid,
    predecessors: np.ndarray,
    start: int,
    target: int,
    offset: np.ndarray,
    cols: int,
    position: np.ndarray,
) -> np.ndarray | None:
    """(K, 2) (right, forward) centres of the cells on the Dijkstra path from window node ``start`` to
    ``target`` (``row * cols + col`` of a window whose first cell is grid (row, col) ``offset``), the
    first moved to ``position``; None when unconnected."""
    chain = trace_path(predecessors, start, target)
    if chain is None:
        return None
    path = grid.centre(chain // cols + offset[0], chain % cols + offset[1])
    path[0] = position
    return path


def path_is_passable(
    grid: OccupancyGrid, points: np.ndarray, clearance: np.ndarray, offset: np.ndarray, agent_radius: float
) -> bool:
    """Whether (N, 2) path points all lie in the window (``clearance``, first cell ``offset``) at least
    ``agent_radius`` from obstacles (new obstacles seen or a collision may block a planned path)."""
    if not len(points):
        return True
    row, col, ok = grid.window_index(points, offset, clearance.shape)
    return bool(ok.all() and not (clearance[row, col] < agent_radius).any())
