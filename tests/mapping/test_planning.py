"""Planning on a grid: the graph, costs near obstacles, and a path around an obstacle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from imaginenav.mapping.config import PathCostConfig
from imaginenav.mapping.grid import OccupancyGrid
from imaginenav.mapping.planning import (
    clearance_map,
    grid_distances,
    grid_graph,
    grid_path,
    path_cost,
    path_is_passable,
    trace_path,
)

RADIUS = 0.18


def test_grid_graph_on_a_rectangular_grid() -> None:
    """Nodes are r * cols + c; edges are cell-length (diagonals sqrt 2) times the mean cost; none enters a blocked cell."""
    cost = np.ones((3, 5))
    passable = np.ones((3, 5), bool)
    graph = grid_graph(cost, passable, 0.1)
    assert graph.shape == (15, 15)
    distances = dijkstra(graph, indices=0)
    assert distances[2 * 5 + 4] == pytest.approx(2 * 0.1 * math.sqrt(2) + 2 * 0.1)
    assert (
        graph[0, 1] == pytest.approx(0.1)
        and graph[0, 5] == pytest.approx(0.1)
        and graph[0, 6] == pytest.approx(0.1 * math.sqrt(2))
    )
    cost[0, 1] = 3.0
    passable[1, :4] = False  # a wall across all but the last column
    graph = grid_graph(cost, passable, 0.1)
    assert graph[0, 1] == pytest.approx(0.1 * 2.0)  # mean of the two ends' costs
    assert graph[0, 5] == 0 and graph[5, 0] > 0  # into a blocked cell: no edge; out of it: yes
    _, predecessors = dijkstra(graph, indices=0, return_predecessors=True)
    chain = trace_path(predecessors, 0, 2 * 5)
    assert chain[0] == 0 and chain[-1] == 10 and 9 in chain  # around the wall's open end (row 1, column 4)
    assert trace_path(predecessors, 0, 0).tolist() == [0]
    isolated = passable.copy()
    isolated[:, 3:] = False
    _, predecessors = dijkstra(grid_graph(cost, isolated, 0.1), indices=0, return_predecessors=True)
    assert trace_path(predecessors, 0, 10) is None


def test_clearance_and_path_cost() -> None:
    occupied = np.zeros((1, 20), bool)
    assert np.isinf(clearance_map(occupied, 0.05)).all()
    occupied[0, 0] = True
    clearance = clearance_map(occupied, 0.05)
    np.testing.assert_allclose(clearance[0, :4], [0.0, 0.05, 0.1, 0.15])
    costs = PathCostConfig()
    cost, passable = path_cost(clearance, RADIUS, costs)
    assert passable.tolist()[0] == [bool(c >= RADIUS) for c in clearance[0]]
    inner = RADIUS + costs.clearance_margin
    assert (cost[clearance < inner] == 1.0 + costs.inflation_cost).all()
    assert (cost[clearance >= costs.soft_clearance] == 1.0).all()
    middle = (clearance >= inner) & (clearance < costs.soft_clearance)
    assert middle.any() and ((cost[middle] > 1.0) & (cost[middle] <= 1.0 + costs.soft_cost)).all()
    assert (np.diff(cost[0][clearance[0] >= inner]) <= 0).all()  # falls off away from the wall


def test_path_around_an_obstacle() -> None:
    """A wall between the agent and the goal, open at one end: the path goes round it, clear of it."""
    grid = OccupancyGrid(4.0, 0.05)
    # A 2.4 m wall across forward = 0 from right = -2 m to 0.4 m: open beyond 0.4 m to the right.
    wall = np.stack([np.arange(-2.0, 0.4, 0.025), np.zeros(96)], -1)
    grid.mark_collision(wall, 10)
    clearance = clearance_map(grid.occupied(), grid.cell_size)
    cost, passable = path_cost(clearance, RADIUS, PathCostConfig())
    start_xy, goal_xy = np.array([-0.5, -1.0]), np.array([-0.5, 1.0])
    (start_r,), (start_c,), _ = grid.index(start_xy[None])
    (goal_r,), (goal_c,), _ = grid.index(goal_xy[None])
    n = grid.cells
    distances, predecessors = grid_distances(cost, passable, int(start_r * n + start_c), grid.cell_size)
    assert distances.shape == (n, n) and np.isfinite(distances[goal_r, goal_c])
    offset = np.zeros(2, dtype=np.int64)
    path = grid_path(grid, predecessors, int(start_r * n + start_c), int(goal_r * n + goal_c), offset, n, start_xy)
    assert path is not None
    np.testing.assert_array_equal(path[0], start_xy)
    np.testing.assert_allclose(path[-1], goal_xy, atol=grid.cell_size)
    crossing = path[np.argmin(np.abs(path[:, 1]))]
    assert crossing[0] > 0.4 + RADIUS  # round the open end, not through the wall
    assert path_is_passable(grid, path[1:], clearance, offset, RADIUS)
    # Close the gap: now the path is blocked, and there is no way round.
    grid.mark_collision(np.stack([np.arange(0.4, 2.0, 0.025), np.zeros(64)], -1), 10)
    clearance = clearance_map(grid.occupied(), grid.cell_size)
    assert not path_is_passable(grid, path[1:], clearance, offset, RADIUS)
    cost, passable = path_cost(clearance, RADIUS, PathCostConfig())
    distances, _ = grid_distances(cost, passable, int(start_r * n + start_c), grid.cell_size)
    assert np.isinf(distances[goal_r, goal_c])
