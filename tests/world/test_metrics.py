"""habitat's ObjectNav metrics on worked cases."""

import math

import numpy as np
import pytest

from imaginenav.world import metrics
from imaginenav.world.navgrid import NavGrid


def test_spl_worked_cases():
    assert metrics.spl(1.0, 5.0, 5.0) == 1.0  # success along the shortest path
    assert metrics.spl(1.0, 5.0, 10.0) == 0.5  # success after twice the shortest path
    assert metrics.spl(0.0, 5.0, 5.0) == 0.0  # failure
    assert metrics.spl(1.0, 5.0, 4.0) == 1.0  # a path shorter than l (grid rounding) does not exceed 1


def test_soft_spl_worked_case():
    # Failed, ended at half the start distance, travelled exactly the shortest path length.
    assert metrics.soft_spl(distance_to_goal=2.0, start_distance=4.0, shortest_path_length=4.0, path_length=4.0) == 0.5
    assert metrics.soft_spl(6.0, 4.0, 4.0, 8.0) == 0.0  # ended farther than it started
    assert metrics.soft_spl(0.0, 4.0, 4.0, 8.0) == 0.5


def test_success_needs_stop_and_distance():
    assert metrics.success(True, 0.05) == 1.0
    assert metrics.success(True, 0.1) == 1.0
    assert metrics.success(True, 0.11) == 0.0
    assert metrics.success(False, 0.0) == 0.0


def test_episode_metrics_from_a_record():
    positions = [[0, 0, 0], [0, 0, -1], [0, 0, -2], [1, 0, -2]]
    record = {
        "positions": positions,
        "called_stop": True,
        "start_distance": 3.0,
        "final_distance": 0.05,
        "shortest_path_length": 1.5,
    }
    out = metrics.episode_metrics(record)
    assert out["path_length"] == pytest.approx(3.0)
    assert out["success"] == 1.0 and out["spl"] == pytest.approx(0.5)
    assert out["soft_spl"] == pytest.approx((1 - 0.05 / 3.0) * 0.5)
    out = metrics.episode_metrics({**record, "called_stop": False})
    assert out["success"] == 0.0 and out["spl"] == 0.0
    with pytest.raises(KeyError, match="positions"):
        metrics.episode_metrics({"called_stop": True})


def test_distance_to_goal_on_a_grid():
    floor = np.ones((40, 40), bool)
    obstacle = np.zeros((40, 40), bool)
    grid = NavGrid(floor, obstacle, cell=0.05, origin=(0.0, 0.0), agent_radius=0.1)
    view_points = np.array([[1.525, 0, 1.525], [0.325, 0, 0.325]])
    d = metrics.distance_to_goal([1.525, 0, 0.525], grid, view_points)
    assert d == pytest.approx(1.0, abs=0.02)
    field = grid.distance_field(view_points)
    assert metrics.distance_to_goal([1.525, 0, 0.525], grid, field=field) == d
    assert math.isinf(metrics.distance_to_goal([1, 0, 1], grid, np.zeros((0, 3))))
