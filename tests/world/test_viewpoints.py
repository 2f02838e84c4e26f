"""View points and goal visibility on a hand-built two-room scene."""

import numpy as np
import pytest

from imaginenav.world.navgrid import NavGrid, NavGridError
from imaginenav.world.scene import MeshBuilder, ObjectAnnotation, Room, Scene
from imaginenav.world.viewpoints import is_goal_visible_from, object_view_points

CATS = {"floor": 1, "wall": 2, "chair": 3, "wardrobe": 4, "tv_monitor": 5}
T = 0.1
CHAIR = (2.3, 0.9, 2.8, 1.4)  # x0, z0, x1, z1: against the dividing wall x = 3
WARDROBE = (0.2, 2.8, 0.8, 3.4)


def _box(b, lo, hi, category, instance=0):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    b.add_box((lo + hi) / 2, hi - lo, (0.6, 0.6, 0.6), category=category, instance=instance)


def two_rooms() -> Scene:
    """Rooms [0, 3] and [3.1, 6] x [0, 4] split by a wall with a doorway at z in [3.0, 3.9].

    A low chair (0.8 m, under the camera) stands against the wall on the left; a tall wardrobe
    (2 m) stands in the left room; a TV hangs on the right side of the dividing wall at 1.2-1.6 m.
    """
    b = MeshBuilder()
    _box(b, (0, -0.05, 0), (6.1, 0, 4), CATS["floor"])
    for lo, hi in [
        ((-T, 0, -T), (6.1 + T, 2.5, 0)),
        ((-T, 0, 4), (6.1 + T, 2.5, 4 + T)),
        ((-T, 0, 0), (0, 2.5, 4)),
        ((6.1, 0, 0), (6.1 + T, 2.5, 4)),
    ]:
        _box(b, lo, hi, CATS["wall"])
    _box(b, (3.0, 0, 0), (3.1, 2.5, 3.0), CATS["wall"])
    _box(b, (3.0, 2.0, 3.0), (3.1, 2.5, 3.9), CATS["wall"])  # lintel above the doorway
    _box(b, (3.0, 0, 3.9), (3.1, 2.5, 4.0), CATS["wall"])
    _box(b, (CHAIR[0], 0, CHAIR[1]), (CHAIR[2], 0.8, CHAIR[3]), CATS["chair"], instance=1)
    _box(b, (WARDROBE[0], 0, WARDROBE[1]), (WARDROBE[2], 2.0, WARDROBE[3]), CATS["wardrobe"], instance=2)
    _box(b, (3.1, 1.2, 1.5), (3.14, 1.6, 2.3), CATS["tv_monitor"], instance=3)
    objects = [
        ObjectAnnotation(1, "chair", "left", [2.55, 0.4, 1.15], [0.5, 0.8, 0.5]),
        ObjectAnnotation(2, "wardrobe", "left", [0.5, 1.0, 3.1], [0.6, 2.0, 0.6]),
        ObjectAnnotation(3, "tv_monitor", "right", [3.12, 1.4, 1.9], [0.04, 0.4, 0.8]),
    ]
    rooms = [Room("left", "bedroom", 0, 0, 3, 4), Room("right", "living_room", 3.1, 0, 6.1, 4)]
    return Scene("two_rooms", b.build(), objects, rooms, [], dict(CATS))


def _rect_distance(points, rect):
    x0, z0, x1, z1 = rect
    dx = np.maximum(np.maximum(x0 - points[:, 0], points[:, 0] - x1), 0)
    dz = np.maximum(np.maximum(z0 - points[:, 2], points[:, 2] - z1), 0)
    return np.hypot(dx, dz)


@pytest.fixture(scope="module")
def scene_grid():
    scene = two_rooms()
    return scene, NavGrid.from_scene(scene)


def test_view_points_are_within_a_metre_and_not_behind_the_wall(scene_grid):
    scene, grid = scene_grid
    points = object_view_points(scene, grid, 1, radius=1.0)
    assert len(points) > 100
    assert _rect_distance(points, CHAIR).max() <= 1.0 + 1e-9
    assert all(grid.is_navigable(p) for p in points)
    # Everything on the far side of the dividing wall (x > 3.1) is hidden, though within 1 m.
    assert (points[:, 0] < 3.0).all()
    right_side = grid.cell_to_world(np.argwhere(grid.navigable))
    near_right = right_side[(right_side[:, 0] > 3.1) & (_rect_distance(right_side, CHAIR) <= 1.0)]
    assert len(near_right) > 20  # the test would be empty otherwise
    # On this side, every navigable cell within 0.9 m is a view point (nothing hides the chair).
    left = right_side[(right_side[:, 0] < 3.0) & (_rect_distance(right_side, CHAIR) <= 0.9)]
    got = {tuple(c) for c in grid.world_to_cell(points)}
    assert all(tuple(c) in got for c in grid.world_to_cell(left))


def test_tall_furniture_hides_and_own_triangles_do_not(scene_grid):
    scene, grid = scene_grid
    wardrobe = object_view_points(scene, grid, 2, radius=1.0)
    assert len(wardrobe) > 50  # its own 2 m box does not hide it
    # The TV on the right face of the wall: seen from the right room only, although above the camera.
    tv = object_view_points(scene, grid, 3, radius=1.0)
    assert len(tv) > 50 and (tv[:, 0] > 3.1).all()


def test_goal_visibility_from_a_start(scene_grid):
    scene, grid = scene_grid
    assert is_goal_visible_from(scene, grid, [1.0, 0, 1.0], [1])
    assert not is_goal_visible_from(scene, grid, [4.5, 0, 1.0], [1])  # behind the wall
    assert not is_goal_visible_from(scene, grid, [1.0, 0, 1.0], [1], max_range=1.0)  # beyond range
    # Through the doorway the line to the chair still meets the wall.
    assert not is_goal_visible_from(scene, grid, [5.5, 0, 3.45], [1])
    # The wardrobe (2 m, so at camera height) hides the chair's corner of the room from behind it.
    assert not is_goal_visible_from(scene, grid, [0.3, 0, 3.75], [1])
    assert is_goal_visible_from(scene, grid, [1.5, 0, 3.75], [1])
    assert is_goal_visible_from(scene, grid, [4.5, 0, 1.0], [3])


def test_unknown_ids_fail(scene_grid):
    """(The speed of view points: ``benchmarks/world_speed.py --only viewpoints``.)"""
    scene, grid = scene_grid
    with pytest.raises(NavGridError, match="no triangles with instance id 99"):
        object_view_points(scene, grid, 99)
