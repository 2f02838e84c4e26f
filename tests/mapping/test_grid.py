"""The occupancy grid: one point-to-cell index, counting sightings, footprints, collisions, windows."""

from __future__ import annotations

import numpy as np

from imaginenav.mapping.grid import OccupancyGrid, disk_points, occupied_cells


def test_index_and_centre_round_trip() -> None:
    grid = OccupancyGrid(4.0, 0.05, centre=(1.0, -2.0))
    assert grid.cells == 80 and grid.shape == (80, 80)
    np.testing.assert_allclose(grid.origin, [-1.0, -4.0])
    rng = np.random.default_rng(0)
    rows, cols = rng.integers(0, 80, 50), rng.integers(0, 80, 50)
    row, col, inside = grid.index(grid.centre(rows, cols))
    assert inside.all() and (row == rows).all() and (col == cols).all()
    # Row runs along forward (the second coordinate), column along right.
    row, col, inside = grid.index(np.array([[-1.0 + 0.051, -4.0 + 0.149], [10.0, 0.0], [-1.01, -2.0]]))
    assert (row[0], col[0]) == (2, 1) and inside.tolist() == [True, False, False]


def test_sightings_count_once_per_cell_per_call() -> None:
    grid = OccupancyGrid(1.0, 0.1)
    cell_point = grid.centre(np.array([3]), np.array([4]))
    grid.add(grid.hits, np.repeat(cell_point, 5, axis=0))
    grid.add(grid.hits, np.array([[50.0, 50.0]]))
    assert grid.hits[3, 4] == 1 and grid.hits.sum() == 1 and grid.dropped_points == 1
    assert grid.lo.tolist() == [3, 4] and grid.hi.tolist() == [3, 4]
    grid.add_sightings(cell_point, np.repeat(cell_point, 3, axis=0))
    assert (grid.hits[3, 4], grid.frees[3, 4]) == (2, 1)
    assert grid.occupied()[3, 4] and grid.seen()[3, 4] and not grid.free()[3, 4]


def test_occupied_when_hits_outweigh_half_the_free_sightings() -> None:
    hits = np.array([0, 1, 1, 2, 3])
    frees = np.array([0, 2, 3, 4, 10])
    assert occupied_cells(hits, frees).tolist() == [False, True, False, True, False]


def test_footprint_is_cleared_and_seen_free() -> None:
    grid = OccupancyGrid(2.0, 0.05)
    here = np.zeros(2)
    grid.hits[:] = 3
    grid.clear_footprint(here, 0.18)
    row, col, _ = grid.index(here[None])
    assert grid.hits[row[0], col[0]] == 0
    # Cleared one cell inside the body, not beyond it.
    ring_row, ring_col, _ = grid.index(np.array([[0.0, 0.3]]))
    assert grid.hits[ring_row[0], ring_col[0]] == 3

    fresh = OccupancyGrid(2.0, 0.05)
    fresh.add_step_evidence(np.array([[0.0, 0.05]]), np.zeros((0, 2)), here, 0.18)
    body = disk_points(here, 0.18, 0.05)
    assert fresh.lookup(fresh.free(), body).all()  # the hit under the body is gone


def test_collision_weight_outlasts_free_sightings() -> None:
    grid = OccupancyGrid(1.0, 0.1)
    point = np.array([[0.05, 0.25]])
    grid.mark_collision(point, 10_000)
    for _ in range(100):
        grid.add(grid.frees, point)
    assert grid.lookup(grid.occupied(), point)[0]


def test_window_covers_everything_touched_and_stays_square() -> None:
    grid = OccupancyGrid(10.0, 0.1)
    rows, cols = grid.window(margin=5)
    assert rows.stop - rows.start == cols.stop - cols.start == 11  # nothing touched: around the centre
    grid.add(grid.frees, np.array([[1.0, 0.0], [1.0, 2.0]]))
    rows, cols = grid.window(margin=5)
    assert rows.stop - rows.start == cols.stop - cols.start
    assert rows.start <= grid.lo[0] - 5 and rows.stop >= grid.hi[0] + 6
    assert cols.start <= grid.lo[1] - 5 and cols.stop >= grid.hi[1] + 6
    offset = np.array([rows.start, cols.start])
    row, col, ok = grid.window_index(np.array([[1.0, 2.0], [-4.9, -4.9]]), offset, (rows.stop - rows.start,) * 2)
    assert ok.tolist() == [True, False]
    assert (row[0] + offset[0], col[0] + offset[1]) == tuple(grid.hi)
