"""world.coverage: the area a trajectory reveals, by habitat's fog-of-war rule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imaginenav.world import coverage
from imaginenav.world.navgrid import NavGrid


def seen_area_m2(grid: NavGrid, positions: np.ndarray, yaws: np.ndarray) -> float:
    return coverage.seen_area_m2(grid.navigable, (grid.origin[0], grid.origin[1]), grid.cell, positions, yaws)


def open_room(size_m: float = 14.0, cell: float = 0.05, wall_at_z: float | None = None) -> NavGrid:
    """A square floor from (0, 0) to (size, size) in (x, z); optionally a wall across it at ``wall_at_z``."""
    n = int(round(size_m / cell))
    floor = np.ones((n, n), bool)
    obstacle = np.zeros((n, n), bool)
    if wall_at_z is not None:
        row = int(round(wall_at_z / cell))
        obstacle[row : row + 2, :] = True
    return NavGrid(floor, obstacle, cell=cell, origin=(0.0, 0.0), agent_radius=0.1)


def test_one_look_in_the_open_reveals_a_quarter_disc_of_five_metres() -> None:
    grid = open_room()
    # Yaw 0 faces -z: from the middle of the room, the cone of 90 degrees and 5 m lies inside the floor.
    area = seen_area_m2(grid, np.array([[7.0, 0.0, 7.0]]), np.array([0.0]))
    assert area == pytest.approx(math.pi * 25.0 / 4.0, rel=0.06)  # to the 0.25 m lattice


def test_a_wall_hides_what_lies_behind_it() -> None:
    # A wall 2 m in front: only the floor before it is revealed (the cone's part within 2 m, less the wall).
    open_area = seen_area_m2(open_room(), np.array([[7.0, 0.0, 7.0]]), np.array([0.0]))
    walled = seen_area_m2(open_room(wall_at_z=5.0), np.array([[7.0, 0.0, 7.0]]), np.array([0.0]))
    assert walled < 0.25 * open_area
    assert walled == pytest.approx(2.0 * 2.0, rel=0.25)  # the triangle of a 90-degree cone 2 m deep


def test_turning_in_place_reveals_the_disc_and_repeating_poses_adds_nothing() -> None:
    grid = open_room()
    yaws = np.radians(np.arange(0, 360, 30))
    here = np.repeat([[7.0, 0.0, 7.0]], len(yaws), axis=0)
    full = seen_area_m2(grid, here, yaws)
    assert full == pytest.approx(math.pi * 25.0, rel=0.03)
    again = seen_area_m2(grid, np.concatenate([here, here]), np.concatenate([yaws, yaws]))
    assert again == full


def test_the_heading_sets_which_way_it_looks() -> None:
    # Near the +x wall: facing +x (yaw -90 degrees) sees 1 m of floor ahead, facing -x sees 5 m.
    grid = open_room()
    at_edge = np.array([[13.0, 0.0, 7.0]])
    toward_wall = seen_area_m2(grid, at_edge, np.array([-math.pi / 2]))
    away = seen_area_m2(grid, at_edge, np.array([math.pi / 2]))
    assert toward_wall < 0.1 * away


def test_positions_and_headings_must_pair() -> None:
    with pytest.raises(ValueError, match="2 positions against 1 headings"):
        seen_area_m2(open_room(), np.zeros((2, 3)), np.zeros(1))
