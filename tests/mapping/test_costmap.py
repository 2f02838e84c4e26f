"""The incremental cost map and the goal planner agree with a from-scratch rebuild and a fresh search."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imaginenav.mapping.config import PathCostConfig
from imaginenav.mapping.costmap import (
    CostMap,
    GoalPlanner,
    capped_clearance,
    clearance_reach,
    ellipse_window,
    follow_field,
    goal_field,
    goal_graph,
)
from imaginenav.mapping.grid import OccupancyGrid
from imaginenav.mapping.planning import clearance_map, grid_distances, grid_graph, path_cost

RADIUS = 0.18
CELL = 0.05


def random_blobs(rng: np.random.Generator, shape: tuple[int, int], count: int, size: int = 4) -> np.ndarray:
    mask = np.zeros(shape, bool)
    for _ in range(count):
        r, c = rng.integers(0, shape[0]), rng.integers(0, shape[1])
        h, w = rng.integers(1, size + 1, 2)
        mask[r : r + h, c : c + w] = True
    return mask


def from_scratch(occupied: np.ndarray, costs: PathCostConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    clearance = clearance_map(occupied, CELL)
    cost, passable = path_cost(clearance, RADIUS, costs)
    return clearance, cost, passable


def test_capped_clearance_of_a_window_equals_the_whole_grids() -> None:
    rng = np.random.default_rng(0)
    occupied = random_blobs(rng, (60, 50), 12)
    reach = 0.45
    full = np.minimum(clearance_map(occupied, CELL), reach)
    for window in [(slice(0, 60), slice(0, 50)), (slice(10, 30), slice(5, 45)), (slice(55, 60), slice(0, 3))]:
        np.testing.assert_array_equal(capped_clearance(occupied, window, CELL, reach), full[window])
    empty = np.zeros((20, 20), bool)
    assert (capped_clearance(empty, (slice(2, 5), slice(0, 20)), CELL, reach) == reach).all()


def test_cost_map_updates_equal_a_rebuild_and_mark_what_changed() -> None:
    """After each of a sequence of obstacle changes (added, cleared), the window update gives the
    rebuilt clearance (capped at reach), costs and passability; ``changed`` and ``cheaper`` mark
    exactly the cells whose cost or passability changed, and those that got cheaper."""
    costs = PathCostConfig()
    reach = clearance_reach(RADIUS, costs)
    assert reach == pytest.approx(costs.soft_clearance)
    rng = np.random.default_rng(1)
    shape = (80, 70)
    costmap = CostMap(shape, CELL, RADIUS, costs)
    occupied = np.zeros(shape, bool)
    assert costmap.update(occupied) is None
    windowed = 0
    for step in range(25):
        before_cost, before_passable = costmap.cost.copy(), costmap.passable.copy()
        if step % 3 == 2:
            cleared = random_blobs(rng, shape, 2, size=6) & occupied
            occupied = occupied & ~cleared
        else:
            occupied = occupied | random_blobs(rng, shape, 2)
        costmap.clear_changes()
        window = costmap.update(occupied)
        clearance, cost, passable = from_scratch(occupied, costs)
        np.testing.assert_array_equal(costmap.clearance, np.minimum(clearance, reach))
        np.testing.assert_array_equal(costmap.cost, cost)
        np.testing.assert_array_equal(costmap.passable, passable)
        np.testing.assert_array_equal(costmap.changed, (cost != before_cost) | (passable != before_passable))
        np.testing.assert_array_equal(costmap.cheaper, (cost < before_cost) | (passable & ~before_passable))
        if window is not None and costmap.clearance[window].size < costmap.clearance.size:
            windowed += 1
    assert windowed > 10  # most updates recomputed a part of the grid only
    assert costmap.updated_cells < 25 * shape[0] * shape[1]


def test_goal_graph_is_the_reversed_grid_graph() -> None:
    rng = np.random.default_rng(2)
    cost = 1.0 + rng.random((7, 9))
    passable = rng.random((7, 9)) > 0.3
    reversed_graph = goal_graph(cost, passable, 0.1).toarray()
    np.testing.assert_allclose(reversed_graph, grid_graph(cost, passable, 0.1).T.toarray(), rtol=0, atol=1e-12)


def test_goal_field_costs_equal_searches_from_each_cell() -> None:
    """Every cell's field cost equals a Dijkstra from it to its nearest target; following the field
    from it costs that much; a limit leaves the costlier cells unreached."""
    rng = np.random.default_rng(3)
    occupied = random_blobs(rng, (30, 30), 10)
    cost, passable = path_cost(clearance_map(occupied, CELL), RADIUS, PathCostConfig())
    targets = np.zeros((30, 30), bool)
    targets[24:27, 24:27] = True
    targets &= passable
    assert targets.any()
    distances, next_node = goal_field(cost, passable, targets, CELL)
    for start in rng.choice(900, 25, replace=False):
        forward, _ = grid_distances(cost, passable, int(start), CELL)
        best = forward[targets].min()
        field_cost = distances.reshape(-1)[start]
        assert field_cost == pytest.approx(best, rel=1e-9) or (math.isinf(best) and math.isinf(field_cost))
        chain = follow_field(next_node, distances, int(start))
        if math.isinf(best):
            assert chain is None
            continue
        assert chain is not None and chain[0] == start and targets.reshape(-1)[chain[-1]]
        r, c = np.divmod(chain, 30)
        steps = np.hypot(np.diff(r), np.diff(c)) * CELL
        walked = float((steps * 0.5 * (cost[r[:-1], c[:-1]] + cost[r[1:], c[1:]])).sum())
        assert walked == pytest.approx(best, rel=1e-9)
    limited, _ = goal_field(cost, passable, targets, CELL, limit=0.5)
    reached = np.isfinite(limited)
    np.testing.assert_allclose(limited[reached], distances[reached])
    assert (distances[~reached] > 0.5).all()


def test_ellipse_window_holds_every_cell_centre_inside_the_ellipse() -> None:
    grid = OccupancyGrid(6.0, CELL)
    rows, cols = np.indices(grid.shape)
    centres = grid.centre(rows.ravel(), cols.ravel()).reshape(*grid.shape, 2)
    for focus, goal, total in [((-1.0, -1.0), (1.0, 0.5), 3.5), ((0.2, 0.2), (0.2, 0.2), 1.0), ((0.0, -2.0), (0.0, 2.0), 4.3)]:
        focus_xy, goal_xy = np.array(focus), np.array(goal)
        inside = np.hypot(*np.moveaxis(centres - focus_xy, -1, 0)) + np.hypot(*np.moveaxis(centres - goal_xy, -1, 0)) <= total
        window = ellipse_window(grid, focus_xy, goal_xy, total)
        in_window = np.zeros(grid.shape, bool)
        in_window[window] = True
        assert inside.any() and not (inside & ~in_window).any()
        assert in_window.sum() < 2.0 * (total + 4 * CELL) ** 2 / CELL**2  # the box, not the grid
    assert ellipse_window(grid, np.zeros(2), np.ones(2), math.inf) == (slice(0, grid.cells), slice(0, grid.cells))


def fresh_cost(grid: OccupancyGrid, planner: GoalPlanner, position: np.ndarray, costs: PathCostConfig) -> float:
    """A from-scratch plan: today's whole-grid rebuild and forward Dijkstra from the agent's cell."""
    _, cost, passable = from_scratch(grid.occupied(), costs)
    (row,), (col,), _ = grid.index(position[None])
    distances, _ = grid_distances(cost, passable, int(row * grid.cells + col), grid.cell_size)
    targets = planner.near_goal & passable
    return float(distances[targets].min()) if targets.any() else math.inf


def test_goal_planner_paths_cost_what_a_fresh_plan_costs() -> None:
    """An agent walks a planner's paths while obstacles appear on and off them and some are cleared:
    at every step the path's cost equals a fresh whole-grid plan's, most steps reuse the last search,
    and when the goal is walled in the planner says no path, as the fresh plan does."""
    costs = PathCostConfig()
    grid = OccupancyGrid(8.0, CELL)
    costmap = CostMap(grid.shape, CELL, RADIUS, costs)
    goal = np.array([0.3, 2.5])
    planner = GoalPlanner(grid, costmap, goal, 0.25)
    rng = np.random.default_rng(4)
    position = np.array([-0.2, -2.0])
    steps = 0
    for step in range(40):
        if step == 3:  # a wall across the way, open at one end
            grid.mark_collision(np.stack([np.arange(-2.0, 1.0, 0.02), np.zeros(150)], -1), 10)
        elif step == 6:  # part of the wall was spurious: free sightings clear a gap in it, a shorter way
            gap = np.arange(-1.0, 0.4, 0.02)
            gap_rows, gap_cols, _ = grid.index(np.stack([gap, np.zeros_like(gap)], -1))
            grid.frees[gap_rows, gap_cols] += 2 * grid.hits[gap_rows, gap_cols] + 1
        elif step % 4 == 1:  # clutter somewhere
            grid.mark_collision(rng.uniform(-3.5, 3.5, (6, 2)), 10)
        elif step % 7 == 5:  # a spurious obstacle is cleared by free sightings
            hit = np.argwhere(grid.hits > 0)
            r, c = hit[rng.integers(len(hit))]
            grid.frees[r, c] += 2 * grid.hits[r, c] + 1
        costmap.update(grid.occupied())
        cells = planner.path_cells(position)
        expected = fresh_cost(grid, planner, position, costs)
        assert cells is not None and math.isfinite(expected)
        assert planner.cost == pytest.approx(expected, rel=1e-9)
        (row,), (col,), _ = grid.index(position[None])
        assert tuple(cells[0]) == (row, col) and planner.near_goal[tuple(cells[-1])] and costmap.passable[tuple(cells[-1])]
        steps += 1
        if len(cells) <= 6:
            break
        position = grid.centre(cells[5:6, 0], cells[5:6, 1])[0] + rng.uniform(-0.02, 0.02, 2)  # a little off the path
    assert steps > 10 and planner.searches < steps
    # From anywhere (the agent pushed off its path, out of the last search's window or into a part
    # of it that search cannot vouch for): still a fresh plan's cost.
    for position in rng.uniform(-3.5, 3.5, (12, 2)):
        cells = planner.path_cells(position)
        expected = fresh_cost(grid, planner, position, costs)
        assert (cells is None) == math.isinf(expected)
        if cells is not None:
            assert planner.cost == pytest.approx(expected, rel=1e-9)
    # Wall the goal in: no path, on the planner's word and a fresh plan's.
    ring = goal + 0.6 * np.stack([np.cos(np.linspace(0, 2 * math.pi, 400)), np.sin(np.linspace(0, 2 * math.pi, 400))], -1)
    grid.mark_collision(ring, 10)
    costmap.update(grid.occupied())
    position = np.array([-0.2, -2.0])
    assert math.isinf(fresh_cost(grid, planner, position, costs))
    assert planner.path_cells(position) is None and math.isinf(planner.cost)
    assert planner.path_cells(np.array([50.0, 0.0])) is None  # outside the grid


def test_goal_planner_searches_again_where_its_window_cannot_vouch_for_the_cost() -> None:
    """A wall with its near end beside the agent's way and its far end outside the first search's
    window: a cell behind the far half lies in that window, but its cheapest way leaves it (round
    the far end), so the window's cost is too high there; the planner must not trust it."""
    costs = PathCostConfig()
    grid = OccupancyGrid(8.0, CELL)
    costmap = CostMap(grid.shape, CELL, RADIUS, costs)
    grid.mark_collision(np.stack([np.arange(-0.5, 3.0, 0.02), np.zeros(175)], -1), 10)
    costmap.update(grid.occupied())
    planner = GoalPlanner(grid, costmap, np.array([0.0, 1.5]), 0.25)
    start = np.array([0.0, -1.5])
    assert planner.path_cells(start) is not None and planner.searches == 1
    assert planner.cost == pytest.approx(fresh_cost(grid, planner, start, costs), rel=1e-9)
    behind = np.array([2.51, -0.6])
    (row,), (col,), _ = grid.index(behind[None])
    window = planner.window
    assert window is not None and window[0].start <= row < window[0].stop and window[1].start <= col < window[1].stop
    expected = fresh_cost(grid, planner, behind, costs)
    assert planner.distances[row - window[0].start, col - window[1].start] > expected + 0.1  # the window's cost is off
    assert planner.path_cells(behind) is not None and planner.searches > 1
    assert planner.cost == pytest.approx(expected, rel=1e-9)
