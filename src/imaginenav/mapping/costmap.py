"""A cost map kept current as an occupancy grid changes a view at a time, and cheapest paths to a goal on it.

Rebuilding clearance, path costs, the grid graph and Dijkstra over a whole grid every step costs tens
of milliseconds, while one new view changes the obstacles of a few cells. Three pieces make that cheap:

- :class:`CostMap` holds the clearance, per-cell cost and passability of ``planning.path_cost`` and
  recomputes them only in a window around the cells whose obstacle state changed. Its clearance is
  exact below ``reach`` (``clearance_reach``: where the costs and the step probe stop depending on
  it) and ``reach`` beyond, so an obstacle only changes the cells within ``reach`` of it. It marks
  the cells whose cost or passability changed (``changed``) and those that became cheaper or
  passable (``cheaper``) since the last ``clear_changes``.
- :func:`goal_field`: Dijkstra from every target cell at once over the reversed 8-connected graph of
  ``planning.grid_graph`` (the same edges and weights): each cell's cost to the nearest target and
  its next cell on the way (``follow_field``), so a path from anywhere is a walk along it.
- :class:`GoalPlanner` keeps one such field for a fixed goal region and searches again only when it
  can no longer vouch for the walk from the agent's cell: a cell on the walk changed its cost or
  passability, a cell became cheaper or passable where it could open a shorter way (within the
  ellipse with the agent's cell and the goal as foci and the walk's cost as the sum), or the agent's
  cell is not certified (below). Each search runs over a window with a cost limit ``L``:
  every cell on a path of cost at most ``L`` from the agent lies in the ellipse with the agent and
  the goal as foci (a path is at least as long as its cost divided by the lowest cell cost, 1), so
  Dijkstra on that ellipse's bounding box, stopped at ``L``, finds the exact cheapest cost of every
  cell ``y`` with ``cost(y) + |y - agent| <= L`` (the certificate; it holds all along the path as
  the agent advances). ``L`` starts a little above the straight-line distance and doubles until
  the agent's cell is certified; at the whole grid it is unlimited, so "no path" is the whole grid's
  verdict.

Uses ``planning``'s cost rule and graph convention: node ``row * cols + col``, no edge enters an
impassable cell, edges leave every cell.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from imaginenav.mapping.config import PathCostConfig
from imaginenav.mapping.grid import OccupancyGrid, Window
from imaginenav.mapping.planning import path_cost

__all__ = [
    "CostMap",
    "GoalPlanner",
    "capped_clearance",
    "clearance_reach",
    "ellipse_window",
    "follow_field",
    "goal_field",
    "goal_graph",
]

_NEIGHBOURS = ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))


def clearance_reach(agent_radius: float, costs: PathCostConfig) -> float:
    """The clearance (metres) at and beyond which ``path_cost`` and ``steering.step_is_clear`` give
    the same as for no obstacle at all: the largest of the radius, its costly margin and the soft band."""
    return max(agent_radius, agent_radius + costs.clearance_margin, costs.soft_clearance)


def capped_clearance(occupied: np.ndarray, window: Window, cell_size: float, reach: float) -> np.ndarray:
    """``planning.clearance_map`` of the cells in ``window``, capped at ``reach`` metres: exact below it.

    Only the obstacles within ``reach`` of the window matter, so the distance transform runs on the
    window grown by that many cells, not the whole grid.
    """
    grow = int(math.ceil(reach / cell_size))
    rows, cols = occupied.shape
    r0, r1 = max(window[0].start - grow, 0), min(window[0].stop + grow, rows)
    c0, c1 = max(window[1].start - grow, 0), min(window[1].stop + grow, cols)
    around = occupied[r0:r1, c0:c1]
    inner = slice(window[0].start - r0, window[0].stop - r0), slice(window[1].start - c0, window[1].stop - c0)
    if not around.any():
        return np.full((window[0].stop - window[0].start, window[1].stop - window[1].start), reach)
    return np.minimum(ndimage.distance_transform_edt(~around)[inner] * cell_size, reach)


class CostMap:
    """Clearance (capped at ``reach``), path cost and passability of a grid, updated where obstacles changed.

    Starts with no obstacles. ``update(occupied)`` with the grid's current obstacle mask brings every
    array to what ``planning.path_cost(np.minimum(clearance_map(occupied), reach))`` gives from
    scratch (which is ``path_cost(clearance_map(occupied))`` itself: see ``clearance_reach``).
    """

    def __init__(self, shape: tuple[int, int], cell_size: float, agent_radius: float, costs: PathCostConfig) -> None:
        self.cell_size = float(cell_size)
        self.agent_radius = float(agent_radius)
        self.costs = costs
        self.reach = clearance_reach(agent_radius, costs)
        self.occupied = np.zeros(shape, bool)
        self.clearance = np.full(shape, self.reach)
        """Metres to the nearest obstacle cell, exact below ``reach``, ``reach`` beyond."""
        cost, passable = path_cost(self.clearance, self.agent_radius, self.costs)
        self.cost: np.ndarray = cost
        self.passable: np.ndarray = passable
        self.changed = np.zeros(shape, bool)
        """Cells whose cost or passability changed since the last ``clear_changes``."""
        self.cheaper = np.zeros(shape, bool)
        """Cells that became cheaper or passable since the last ``clear_changes``."""
        self.updated_cells = 0
        """Cells recomputed by ``update`` so far (how much work the windows saved)."""

    def update(self, occupied: np.ndarray) -> Window | None:
        """Take the grid's current obstacle mask; recompute the cells within ``reach`` of those whose
        obstacle state changed. Returns that window (None when nothing changed)."""
        flipped = occupied != self.occupied
        if not flipped.any():
            return None
        rows, cols = np.nonzero(flipped)
        grow = int(math.ceil(self.reach / self.cell_size))
        n_rows, n_cols = occupied.shape
        window = (
            slice(max(int(rows.min()) - grow, 0), min(int(rows.max()) + grow + 1, n_rows)),
            slice(max(int(cols.min()) - grow, 0), min(int(cols.max()) + grow + 1, n_cols)),
        )
        self.occupied = occupied.copy()
        self.clearance[window] = capped_clearance(self.occupied, window, self.cell_size, self.reach)
        cost, passable = path_cost(self.clearance[window], self.agent_radius, self.costs)
        old_cost, old_passable = self.cost[window], self.passable[window]
        self.changed[window] |= (cost != old_cost) | (passable != old_passable)
        self.cheaper[window] |= (cost < old_cost) | (passable & ~old_passable)
        self.cost[window] = cost
        self.passable[window] = passable
        self.updated_cells += cost.size
        return window

    def clear_changes(self) -> None:
        """Forget the changes so far (a plan has just been made on the current costs)."""
        self.changed[:] = False
        self.cheaper[:] = False


def goal_graph(cost: np.ndarray, passable: np.ndarray, cell_size: float) -> csr_matrix:
    """The reverse of ``planning.grid_graph`` (the same edges, each pointing the other way): an edge
    from each passable cell to each of its 8 neighbours, weighted by its length times the mean cost
    of its ends. Built in CSR form directly, from slices (no coordinate list to sort)."""
    rows, cols = cost.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    targets = np.zeros((rows, cols, 8), dtype=np.int32)
    weights = np.zeros((rows, cols, 8))
    keep = np.zeros((rows, cols, 8), bool)
    for k, (dr, dc) in enumerate(_NEIGHBOURS):
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        length = cell_size * (math.sqrt(2.0) if dr and dc else 1.0)
        targets[r0:r1, c0:c1, k] = index[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        weights[r0:r1, c0:c1, k] = length * 0.5 * (cost[r0:r1, c0:c1] + cost[r0 + dr : r1 + dr, c0 + dc : c1 + dc])
        keep[r0:r1, c0:c1, k] = passable[r0:r1, c0:c1]  # an edge leaves a passable cell (enters it, in grid_graph)
    indptr = np.zeros(rows * cols + 1, dtype=np.int32)
    np.cumsum(keep.sum(2).reshape(-1), out=indptr[1:])
    return csr_matrix((weights[keep], targets[keep], indptr), shape=(rows * cols, rows * cols))


def goal_field(
    cost: np.ndarray, passable: np.ndarray, targets: np.ndarray, cell_size: float, limit: float = math.inf
) -> tuple[np.ndarray, np.ndarray]:
    """Dijkstra from every cell of the bool mask ``targets`` over ``goal_graph``: the (rows, cols) cost
    of each cell's best path to its nearest target (as ``planning.grid_distances`` would measure it
    from that cell; inf where none is reachable or the cost exceeds ``limit``, 0 on the targets) and
    the next node on that path (``row * cols + col``; negative on the targets and where unreachable)."""
    sources = np.flatnonzero(targets)
    if sources.size == 0:
        return np.full(cost.shape, np.inf), np.full(cost.size, -9999, dtype=np.int32)
    distances, next_node, _ = dijkstra(
        goal_graph(cost, passable, cell_size), indices=sources, return_predecessors=True, min_only=True, limit=limit
    )
    return distances.reshape(cost.shape), next_node


def follow_field(next_node: np.ndarray, distances: np.ndarray, start: int) -> np.ndarray | None:
    """Node indices from ``start`` along a ``goal_field`` to the target it leads to; None when no
    target is reachable from ``start``."""
    if not np.isfinite(distances.reshape(-1)[start]):
        return None
    chain = [int(start)]
    for _ in range(next_node.size):
        node = int(next_node[chain[-1]])
        if node < 0:
            return np.asarray(chain)
        chain.append(node)
    raise RuntimeError("follow_field: the field has a cycle")  # a Dijkstra tree has none


def ellipse_window(grid: OccupancyGrid, focus: np.ndarray, goal: np.ndarray, total: float) -> Window:
    """The cells of ``grid`` whose centres may lie within the ellipse of points ``x`` with
    ``|x - focus| + |x - goal| <= total`` metres ((right, forward) points): its bounding box, one cell
    wider each way, clipped to the grid (the whole grid when ``total`` is not finite)."""
    n = grid.cells
    if not math.isfinite(total):
        return slice(0, n), slice(0, n)
    half = 0.5 * (np.asarray(goal, float) - np.asarray(focus, float))
    centre = np.asarray(focus, float) + half
    c = float(np.hypot(*half))
    a = max(0.5 * total, c)
    b = math.sqrt(max(a * a - c * c, 0.0))
    u = half / c if c > 1e-9 else np.array([1.0, 0.0])
    extent = np.array([math.hypot(a * u[0], b * u[1]), math.hypot(a * u[1], b * u[0])])
    row, col, _ = grid.index(np.stack([centre - extent, centre + extent]))
    r0, r1 = int(np.clip(row[0] - 1, 0, n)), int(np.clip(row[1] + 2, 0, n))
    c0, c1 = int(np.clip(col[0] - 1, 0, n)), int(np.clip(col[1] + 2, 0, n))
    return slice(r0, r1), slice(c0, c1)


class GoalPlanner:
    """Cheapest paths to a fixed goal region on a :class:`CostMap`, from wherever the agent is; the
    search is made again only when the last one cannot vouch for the path (see the module docstring).

    ``goal``: (right, forward) metres; the targets are the passable cells whose centres lie within
    ``goal_region`` of it.
    """

    first_limit_factor = 1.5
    """The first search's cost limit: this times the straight-line distance to the goal, ..."""
    limit_margin = 1.0
    """... plus this (metres); a later search's: ``first_limit_factor`` times the agent's last cost, plus this."""

    def __init__(self, grid: OccupancyGrid, costmap: CostMap, goal: np.ndarray, goal_region: float) -> None:
        self.grid = grid
        self.costmap = costmap
        self.goal = np.asarray(goal, float)
        self.goal_region = float(goal_region)
        rows, cols = np.indices(grid.shape)
        centres = grid.centre(rows.ravel(), cols.ravel())
        self.near_goal = (np.hypot(*(centres - self.goal).T) <= goal_region).reshape(grid.shape)
        """Cells whose centres lie within ``goal_region`` of the goal (targets while passable)."""
        self.searches = 0
        """Searches made so far (the other calls walked the last one's field)."""
        self.searched_cells = 0
        """Cells of all the searches' windows together."""
        self.cost: float = math.inf
        """The cost of the last path returned (inf before one)."""
        self.window: Window | None = None
        """The part of the grid the last search ran on (None before one)."""
        self.distances = np.zeros((0, 0))
        """The last search's field over ``window``: each cell's cost to the goal region (inf beyond its limit)."""
        self._next_node = np.zeros(0, dtype=np.int32)
        self._focus = np.zeros(2)
        self._limit = 0.0

    def path_cells(self, position: np.ndarray) -> np.ndarray | None:
        """Grid (row, col) of the cells on a cheapest path from the cell at ``position`` to a target,
        (K, 2); None when none is reachable in the whole grid, or ``position`` is outside it."""
        row, col, inside = self.grid.index(np.asarray(position, float)[None])
        if not inside[0]:
            return None
        cell = (int(row[0]), int(col[0]))
        chain = self._walk(cell, position) if self.window is not None else None
        if chain is None:
            chain = self._search(cell, position)
        return chain

    def _walk(self, cell: tuple[int, int], position: np.ndarray) -> np.ndarray | None:
        """The path along the last field when it still vouches for it, else None."""
        window = self.window
        assert window is not None
        costmap = self.costmap
        r, c = cell[0] - window[0].start, cell[1] - window[1].start
        shape = self.distances.shape
        if not (0 <= r < shape[0] and 0 <= c < shape[1]):
            return None
        cost = float(self.distances[r, c])
        centre = self.grid.centre(np.array([cell[0]]), np.array([cell[1]]))[0]
        if not cost + float(np.hypot(*(centre - self._focus))) <= self._limit:
            return None  # not certified (or unreachable on this field)
        chain = self._cells(follow_field(self._next_node, self.distances, r * shape[1] + c))
        if chain is None or costmap.changed[chain[:, 0], chain[:, 1]].any():
            return None
        if self._cheaper_way_possible(window, centre, cost):
            return None
        self.cost = cost
        return chain

    def _cheaper_way_possible(self, window: Window, centre: np.ndarray, cost: float) -> bool:
        """Whether a cell that became cheaper since the search could lie on a path cheaper than ``cost``
        from the cell at ``centre``: only one inside the ellipse with that cell and the goal as foci
        and ``cost + goal_region`` as the sum can (a path is no shorter than its cost)."""
        rows, cols = np.nonzero(self.costmap.cheaper[window])
        if rows.size == 0:
            return False
        cells = self.grid.centre(rows + window[0].start, cols + window[1].start)
        reach = np.hypot(*(cells - centre).T) + np.hypot(*(cells - self.goal).T)
        return bool((reach <= cost + self.goal_region + 1e-9).any())

    def _search(self, cell: tuple[int, int], position: np.ndarray) -> np.ndarray | None:
        costmap, grid = self.costmap, self.grid
        centre = grid.centre(np.array([cell[0]]), np.array([cell[1]]))[0]
        known = float(np.hypot(*(centre - self.goal)))
        if math.isfinite(self.cost):
            known = max(known, self.cost)
        limit = self.first_limit_factor * known + self.limit_margin
        costmap.clear_changes()
        while True:
            window = ellipse_window(grid, centre, self.goal, limit + self.goal_region)
            if window == (slice(0, grid.cells), slice(0, grid.cells)):
                limit = math.inf
            distances, next_node = goal_field(
                costmap.cost[window],
                costmap.passable[window],
                (self.near_goal & costmap.passable)[window],
                grid.cell_size,
                limit,
            )
            self.searches += 1
            self.searched_cells += distances.size
            self.window, self.distances, self._next_node = window, distances, next_node
            self._focus, self._limit = centre, limit
            r, c = cell[0] - window[0].start, cell[1] - window[1].start
            if math.isfinite(distances[r, c]):
                self.cost = float(distances[r, c])
                return self._cells(follow_field(next_node, distances, r * distances.shape[1] + c))
            if math.isinf(limit):
                self.cost = math.inf
                return None
            limit *= 2.0

    def _cells(self, chain: np.ndarray | None) -> np.ndarray | None:
        """Grid (row, col) of a chain of the field's window nodes."""
        if chain is None:
            return None
        assert self.window is not None
        cols = self.distances.shape[1]
        return np.stack([chain // cols + self.window[0].start, chain % cols + self.window[1].start], 1)
