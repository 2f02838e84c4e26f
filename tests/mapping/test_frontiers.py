"""Frontiers on a known map, frontier goals, and when a goal must be replaced."""

from __future__ import annotations

import numpy as np
import pytest

from imaginenav.mapping.config import PathCostConfig
from imaginenav.mapping.frontiers import (
    GOAL_CHECKS,
    FrontierGoal,
    away_from,
    close_seen_gaps,
    frontier_clusters,
    frontier_goal_candidates,
    frontier_near,
    frontier_window,
    goal_invalid,
)
from imaginenav.mapping.grid import OccupancyGrid
from imaginenav.mapping.planning import path_cost

RADIUS = 0.18


def known_map() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """20 x 20 cells: columns 0..9 seen free, 10.. unseen; an obstacle column at 9 in rows 0..4."""
    seen = np.zeros((20, 20), bool)
    seen[:, :10] = True
    occupied = np.zeros_like(seen)
    occupied[:5, 9] = True
    return seen & ~occupied, seen, occupied


def fill(grid: OccupancyGrid, seen: np.ndarray, occupied: np.ndarray) -> None:
    """Free sightings in every seen cell, five hits in every occupied one."""
    grid.add(grid.frees, grid.centre(*np.nonzero(seen)))
    grid.add(grid.hits, grid.centre(*np.nonzero(occupied)), amount=5)


def test_frontier_cells_of_a_known_map() -> None:
    free, seen, occupied = known_map()
    labels = frontier_clusters(free, seen, occupied, wall_band=1, min_size=0.0, cell_size=0.05)
    rows, cols = np.nonzero(labels)
    assert set(cols.tolist()) == {9} and set(rows.tolist()) == set(range(5, 20))  # free cells next to the unseen
    assert len(np.unique(labels[labels > 0])) == 1
    # The unseen cells just behind the obstacle are the back of a wall: with a band, the frontier shrinks.
    banded = frontier_clusters(free, seen, occupied, wall_band=5, min_size=0.0, cell_size=0.05)
    assert set(np.nonzero(banded)[0].tolist()) == set(range(7, 20))
    # Clusters shorter than min_size are dropped.
    assert not frontier_clusters(free, seen, occupied, wall_band=1, min_size=1.0, cell_size=0.05).any()


def test_close_seen_gaps_fills_one_cell_holes_only() -> None:
    seen = np.ones((9, 9), bool)
    seen[4, 4] = False
    seen[0:3, 6:9] = False
    closed = close_seen_gaps(seen)
    assert closed[4, 4] and not closed[1, 7]


def test_frontier_goals_are_reachable_and_not_blacklisted() -> None:
    grid = OccupancyGrid(1.0, 0.05)  # 20 x 20, origin (-0.5, -0.5)
    _, seen, occupied = known_map()
    fill(grid, seen, occupied)
    window = frontier_window(grid, margin=0.0, close_holes=False, wall_band=1, min_frontier_size=0.0)
    assert window.offset.tolist() == [0, 0] and window.free.shape == (20, 20)
    cost, passable = path_cost(window.clearance, 0.1, PathCostConfig())
    passable &= window.free
    position = grid.centre(np.array([10]), np.array([2]))[0]
    candidates = frontier_goal_candidates(
        grid,
        window,
        (10, 2),
        cost,
        passable,
        goal_radius=0.15,
        position=position,
        reach_distance=0.1,
        blacklist=[],
        blacklist_radius=0.2,
    )
    assert candidates.start == 10 * 20 + 2 and len(candidates.rows) > 0
    assert np.isfinite(candidates.distances[candidates.rows, candidates.cols]).all()
    assert (candidates.cols >= 9 - 3).all()  # within 0.15 m (3 cells) of the frontier column
    assert window.frontier[
        candidates.nearest_rows[candidates.rows, candidates.cols], candidates.nearest_cols[candidates.rows, candidates.cols]
    ].all()
    np.testing.assert_allclose(candidates.centres, grid.centre(candidates.rows, candidates.cols))
    black = candidates.centres[0]
    fewer = frontier_goal_candidates(
        grid,
        window,
        (10, 2),
        cost,
        passable,
        goal_radius=0.15,
        position=position,
        reach_distance=0.1,
        blacklist=[black],
        blacklist_radius=0.2,
    )
    assert len(fewer.rows) < len(candidates.rows)
    assert (np.linalg.norm(fewer.centres - black, axis=1) > 0.2).all()


def test_away_from() -> None:
    centres = np.array([[0.0, 0.1], [0.0, 1.0], [2.0, 0.0]])
    keep = away_from(centres, np.zeros(2), 0.3, [np.array([2.0, 0.1])], 0.5)
    assert keep.tolist() == [False, True, False]
    assert away_from(centres, np.zeros(2), 0.3, [], 0.5).tolist() == [False, True, True]


def test_goal_invalid_reasons_and_their_order() -> None:
    grid = OccupancyGrid(1.0, 0.05)
    _, seen, occupied = known_map()
    fill(grid, seen, occupied)
    window = frontier_window(grid, margin=0.0, close_holes=False, wall_band=1, min_frontier_size=0.0)
    cell = (12, 8)
    point = grid.centre(np.array([cell[0]]), np.array([cell[1]]))[0]
    start = grid.centre(np.array([12]), np.array([2]))[0]
    path = np.stack([np.linspace(start[0], point[0], 7), np.full(7, point[1])], -1)
    goal = FrontierGoal(cell=cell, point=point, path=path, distance=0.3, budget=10)
    kwargs = {"reach_distance": 0.1, "frontier_radius": 0.1, "agent_radius": 0.0}
    assert goal_invalid(goal, grid, window, start, **kwargs) is None
    assert goal_invalid(goal, grid, window, point, **kwargs) == "reached"
    assert frontier_near(window.frontier, cell, window.offset, 0.1, 0.05)
    assert not frontier_near(window.frontier, (12, 2), window.offset, 0.1, 0.05)
    far_goal = FrontierGoal(cell=(12, 2), point=start, path=path[:1], distance=0.0, budget=10)
    assert goal_invalid(far_goal, grid, window, point, **kwargs) == "vanished"
    far_goal.steps = 10
    assert goal_invalid(far_goal, grid, window, point, **kwargs) == "vanished"  # FBE's order
    assert goal_invalid(far_goal, grid, window, point, **kwargs, checks=("reached", "budget", "vanished", "blocked")) == "budget"
    wall = grid.centre(np.array([12]), np.array([5]))
    grid.add(grid.hits, wall, amount=10)
    blocked_window = frontier_window(grid, margin=0.0, close_holes=False, wall_band=1, min_frontier_size=0.0)
    assert goal_invalid(goal, grid, blocked_window, start, **{**kwargs, "agent_radius": 0.1}) == "blocked"
    assert np.isclose(blocked_window.clearance[12, 5], 0.0) and wall.shape == (1, 2)
    assert GOAL_CHECKS == ("reached", "vanished", "budget", "blocked")
    with pytest.raises(ValueError, match="unknown goal check"):
        goal_invalid(goal, grid, window, start, **kwargs, checks=("nope",))
