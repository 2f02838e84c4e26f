"""Steering: bearings, lookahead, the turn-or-forward decision, the step probe and the collision test."""

from __future__ import annotations

import math

import numpy as np

from imaginenav.core.geometry import RelativePose
from imaginenav.core.types import Action
from imaginenav.mapping.config import SteeringConfig
from imaginenav.mapping.grid import OccupancyGrid
from imaginenav.mapping.planning import clearance_map
from imaginenav.mapping.steering import (
    advance_on_path,
    bearing_to,
    collision_points,
    forward_probe,
    forward_step_blocked,
    lookahead_point,
    probe_is_clear,
    steer_on_path,
    steering_action,
    step_is_clear,
    turn_toward,
    undoes_turn,
)

RADIUS = 0.18


def test_bearing_is_counter_clockwise_positive() -> None:
    here = RelativePose(0.0, 0.0, 0.0)
    assert bearing_to(here, np.array([0.0, 1.0])) == 0.0
    assert math.isclose(bearing_to(here, np.array([-1.0, 0.0])), math.pi / 2)  # to the left
    assert math.isclose(bearing_to(here, np.array([1.0, 1.0])), -math.pi / 4)
    turned = RelativePose(0.0, 0.0, math.pi / 2)  # facing left: the point on the left is ahead
    assert math.isclose(bearing_to(turned, np.array([-1.0, 0.0])), 0.0, abs_tol=1e-12)
    assert turn_toward(0.1) == Action.TURN_LEFT and turn_toward(-0.1) == Action.TURN_RIGHT


def test_lookahead_and_progress_along_a_path() -> None:
    path = np.array([[0.0, 0.0], [0.0, 0.5], [0.0, 1.0], [0.5, 1.0]])
    np.testing.assert_array_equal(lookahead_point(path, 0.7), [0.0, 1.0])
    np.testing.assert_array_equal(lookahead_point(path, 5.0), [0.5, 1.0])
    progress, rest = advance_on_path(path, 0, np.array([0.05, 0.55]))
    assert progress == 1
    np.testing.assert_array_equal(rest, [[0.05, 0.55], [0.0, 1.0], [0.5, 1.0]])
    progress, _ = advance_on_path(path, 2, np.array([0.0, 0.0]))  # never back along the path
    assert progress == 2
    progress, rest = advance_on_path(path, 3, np.array([0.4, 1.0]))
    np.testing.assert_array_equal(rest, [[0.4, 1.0], [0.5, 1.0]])


def test_steering_action_turns_moves_and_does_not_dither() -> None:
    config = SteeringConfig()
    clear, blocked = (lambda: True), (lambda: False)
    assert steering_action(math.radians(20), None, config, clear) == Action.TURN_LEFT
    assert steering_action(math.radians(-20), None, config, clear) == Action.TURN_RIGHT
    assert steering_action(math.radians(10), None, config, clear) == Action.MOVE_FORWARD
    # Undoing the last turn needs 15 + 10 degrees.
    assert steering_action(math.radians(-20), Action.TURN_LEFT, config, clear) == Action.MOVE_FORWARD
    assert steering_action(math.radians(-30), Action.TURN_LEFT, config, clear) == Action.TURN_RIGHT
    assert undoes_turn(Action.TURN_RIGHT, Action.TURN_LEFT) and not undoes_turn(Action.TURN_LEFT, Action.TURN_LEFT)
    # On course but blocked: turn toward the path's side.
    assert steering_action(math.radians(5), None, config, blocked) == Action.TURN_LEFT
    assert steering_action(math.radians(-5), None, config, blocked) == Action.TURN_RIGHT
    path = np.array([[0.0, 0.0], [-1.0, 0.2]])  # sharply left
    assert steer_on_path(RelativePose(0.0, 0.0, 0.0), path, None, config, clear) == Action.TURN_LEFT


def test_step_probe_on_a_grid() -> None:
    probe = forward_probe(np.zeros(2), 0.0, cell_size=0.05, step=0.25)
    assert probe.shape == (7, 2)
    np.testing.assert_allclose(probe[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(probe[:, 1], [0.0, 0.05, 0.09, 0.13, 0.17, 0.21, 0.25])
    left = forward_probe(np.zeros(2), math.pi / 2, cell_size=0.05, step=0.25, samples=4)
    assert left.shape == (5, 2) and math.isclose(left[-1, 0], -0.25)

    grid = OccupancyGrid(2.0, 0.05)
    grid.mark_collision(np.array([[0.0, 0.5]]), 10)  # an obstacle 0.5 m ahead
    clearance = clearance_map(grid.occupied(), grid.cell_size)
    offset = np.zeros(2, dtype=np.int64)
    assert probe_is_clear(grid, probe, clearance, offset, RADIUS)  # ends 0.25 m short of it: still 0.18 clear
    near = forward_probe(np.array([0.0, 0.1]), 0.0, cell_size=0.05, step=0.25)
    assert not probe_is_clear(grid, near, clearance, offset, RADIUS)
    away = forward_probe(np.array([0.0, 0.35]), math.pi, cell_size=0.05, step=0.25)  # wedged, backing off
    assert probe_is_clear(grid, away, clearance, offset, RADIUS)
    outside = forward_probe(np.array([0.0, 0.9]), 0.0, cell_size=0.05, step=0.25)
    assert probe_is_clear(grid, outside, clearance, offset, RADIUS)  # off the grid: unknown, free
    assert step_is_clear(np.array([0.1, 0.12, 0.15]), RADIUS) and not step_is_clear(np.array([0.1, 0.09]), RADIUS)


def test_forward_step_blocked_and_collision_points() -> None:
    here = np.array([1.0, 2.0])
    assert forward_step_blocked(None, None, here, 0.05) is None
    assert forward_step_blocked(Action.TURN_LEFT, here, here, 0.05) is None
    assert forward_step_blocked(Action.MOVE_FORWARD, here + [0.0, 0.01], here, 0.05) is True
    assert forward_step_blocked(Action.MOVE_FORWARD, here - [0.0, 0.25], here, 0.05) is False

    points = collision_points(np.zeros(2), 0.0, agent_radius=RADIUS, cell_size=0.05)
    assert points.shape == (9, 2)
    np.testing.assert_allclose(points[:, 1], RADIUS + 0.05)
    np.testing.assert_allclose(points[[0, -1], 0], [-RADIUS, RADIUS])
    narrow = collision_points(
        np.zeros(2), math.pi / 2, agent_radius=RADIUS, cell_size=0.05, gap_cells=0.5, width_fraction=0.5, count=3
    )
    np.testing.assert_allclose(narrow[:, 0], -(RADIUS + 0.025))  # facing left: ahead is -right
    np.testing.assert_allclose(np.sort(narrow[:, 1]), [-RADIUS / 2, 0.0, RADIUS / 2], atol=1e-12)
