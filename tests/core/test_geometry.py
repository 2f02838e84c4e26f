"""Frames and conversions, on cases worked by hand."""

import math

import numpy as np
import pytest

from imaginenav.core.geometry import (
    RelativePose,
    apply_relative_pose,
    camera_to_world,
    compose,
    gps_compass,
    polar_from_relative,
    pose_from_gps_compass,
    quat_from_yaw,
    relative_pose,
    relative_pose_to_goal,
    wrap_angle,
    yaw_from_quat,
)


def test_identity_faces_minus_z_and_left_turn_faces_minus_x():
    # Habitat: an agent at identity faces -z; turning left (CCW, +yaw) by 90 degrees faces -x.
    pose = camera_to_world([0, 0, 0], 0.0)
    assert np.allclose(-pose[:3, 2], [0, 0, -1])
    pose = camera_to_world([0, 0, 0], math.pi / 2)
    assert np.allclose(-pose[:3, 2], [-1, 0, 0])


def test_quaternion_yaw_roundtrip():
    for yaw in np.linspace(-3.1, 3.1, 13):
        assert yaw_from_quat(quat_from_yaw(yaw)) == pytest.approx(yaw, abs=1e-9)


def test_relative_pose_turn_then_move():
    # Start at the origin facing -z. Turn left 90 degrees (now facing -x), move 1 m: at (-1, 0, 0).
    # Seen from the start: 1 m to the left (dx = -1), 0 forward, heading +90 degrees.
    rel = relative_pose([0, 0, 0], 0.0, [-1, 0, 0], math.pi / 2)
    assert (rel.dx, rel.dy, rel.theta) == pytest.approx((-1.0, 0.0, math.pi / 2))
    pos, yaw = apply_relative_pose([0, 0, 0], 0.0, rel)
    assert np.allclose(pos, [-1, 0, 0]) and yaw == pytest.approx(math.pi / 2)


def test_gps_compass_match_habitat_axes():
    # Start facing -z at the origin; agent 2 m ahead and 1 m to the right, turned right by 30 degrees.
    gps, compass = gps_compass([0, 0, 0], 0.0, [1.0, 0.0, -2.0], -math.pi / 6)
    assert np.allclose(gps, [2.0, 1.0])  # habitat: [-z, x] in the start frame = [forward, right]
    assert compass == pytest.approx(-math.pi / 6)  # CCW positive: a right turn is negative
    rel = pose_from_gps_compass(gps, compass)
    assert (rel.dx, rel.dy) == pytest.approx((1.0, 2.0))


def test_goal_tracked_by_odometry_equals_world_relative_pose():
    rng = np.random.default_rng(0)
    for _ in range(20):
        start = rng.uniform(-5, 5, 3) * [1, 0, 1]
        syaw, ayaw, gyaw = rng.uniform(-math.pi, math.pi, 3)
        agent = start + rng.uniform(-3, 3, 3) * [1, 0, 1]
        goal = start + rng.uniform(-3, 3, 3) * [1, 0, 1]
        expected = relative_pose(agent, ayaw, goal, gyaw)
        got = relative_pose_to_goal(relative_pose(start, syaw, agent, ayaw), relative_pose(start, syaw, goal, gyaw))
        assert got.as_tuple() == pytest.approx(expected.as_tuple(), abs=1e-9)
        composed = compose(relative_pose(start, syaw, agent, ayaw), expected)
        assert composed.as_tuple() == pytest.approx(relative_pose(start, syaw, goal, gyaw).as_tuple(), abs=1e-9)


def test_polar_goal_is_ccw_positive():
    # A goal 1 m ahead and 1 m to the left: rho sqrt(2), theta +45 degrees (habitat's pointgoal).
    rho, theta = polar_from_relative(RelativePose(dx=-1.0, dy=1.0))
    assert rho == pytest.approx(math.sqrt(2)) and theta == pytest.approx(math.pi / 4)
    assert RelativePose.along(math.pi / 4, math.sqrt(2)).as_tuple() == pytest.approx((-1.0, 1.0, math.pi / 4))


def test_wrap_angle():
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(2 * math.pi + 0.1) == pytest.approx(0.1)
