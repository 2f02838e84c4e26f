"""Pull-back of waypoints against a view's depth, and the camera-to-body frame change, on built views."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from imaginenav.core.geometry import RelativePose, camera_to_world
from imaginenav.core.types import Intrinsics, View
from imaginenav.proposers.common import (
    free_distance,
    free_distances,
    pull_back_all_to_free,
    pull_back_to_free,
    to_body_frame,
    to_camera_frame,
)

INTR = Intrinsics.from_hfov(64, 64, 79.0)
CAMERA_HEIGHT = 0.88


def _view(depth, yaw=0.0, heading_offset=0.0, pitch=0.0):
    return View(
        rgb=np.zeros((64, 64, 3), dtype=np.uint8),
        depth=np.asarray(depth, dtype=np.float32),
        intrinsics=INTR,
        camera_to_world=camera_to_world([1.0, 0.0, 2.0], yaw + heading_offset, pitch, CAMERA_HEIGHT),
        heading_offset=heading_offset,
    )


def _wall(distance):
    """A wall facing the camera: constant z-depth."""
    return _view(np.full((64, 64), distance))


def _floor_only():
    """An empty room: the floor below the horizon (its z-depth), max range above it."""
    rows = (np.arange(64) + 0.5 - INTR.cy) / INTR.fy  # tangent of the angle below the optical axis
    depth = np.full((64, 64), 5.0)
    below = rows > 1e-6
    depth[below] = np.minimum(CAMERA_HEIGHT / rows[below], 5.0)[:, None]
    return _view(depth)


def test_a_wall_at_1_2_m_pulls_a_2_m_proposal_back(caplog):
    view = _wall(1.2)
    with caplog.at_level(logging.DEBUG, logger="imaginenav.proposers.common"):
        pose, pulled = pull_back_to_free(view, RelativePose(0.0, 2.0, 0.1), margin=0.3)
    assert pulled
    assert pose.dx == pytest.approx(0.0, abs=1e-9)
    assert pose.dy == pytest.approx(1.2 - 0.3, abs=0.02)
    assert pose.theta == 0.1  # the heading change is kept
    assert "pulled back" in caplog.text


def test_a_free_waypoint_is_left_alone():
    pose, pulled = pull_back_to_free(_wall(1.2), RelativePose(0.0, 0.8, 0.0), margin=0.3)
    assert not pulled and pose == RelativePose(0.0, 0.8, 0.0)
    # Max-range depth carries no geometry: free up to the range.
    pose, pulled = pull_back_to_free(_view(np.full((64, 64), 5.0)), RelativePose(0.0, 2.0, 0.0))
    assert not pulled and pose.dy == 2.0
    # The floor is below the obstacle band: not an obstacle.
    assert free_distance(_floor_only(), 0.0) == pytest.approx(5.0)
    pose, pulled = pull_back_to_free(_floor_only(), RelativePose(0.0, 2.0, 0.0))
    assert not pulled


def test_an_oblique_proposal_is_pulled_back_along_its_own_ray():
    bearing = math.radians(20.0)
    proposal = RelativePose.along(bearing, 2.0, theta=0.2)
    pose, pulled = pull_back_to_free(_wall(1.2), proposal, margin=0.3, agent_radius=0.18)
    assert pulled
    assert pose.bearing == pytest.approx(bearing, abs=1e-9) and pose.theta == 0.2
    # The ray meets the wall at 1.2 / cos(20 deg) = 1.277 m; the agent's body touches it a little before.
    hit = 1.2 / math.cos(bearing)
    assert hit - 0.18 * math.tan(bearing) - 0.3 - 0.03 < pose.distance < hit - 0.3 + 1e-6


def test_too_near_readings_and_out_of_view_bearings():
    # Habitat clips nearer surfaces to the minimum range: blocked at 0.5 m, so nowhere to go.
    pose, pulled = pull_back_to_free(_view(np.full((64, 64), 0.5)), RelativePose(0.0, 2.0, 0.0), margin=0.3)
    assert pulled and pose.distance == pytest.approx(0.2, abs=0.02)
    # 60 degrees off the optical axis is outside a 79-degree view: not checked.
    assert free_distance(_wall(1.2), math.radians(60.0)) is None
    behind = RelativePose.along(math.radians(60.0), 2.0)
    assert pull_back_to_free(_wall(1.2), behind) == (behind, False)


def test_pitched_camera_still_finds_the_wall():
    # Looking 30 deg down at a vertical wall 1.2 m ahead (horizontally), over a floor: rebuild the z-depth.
    pitch = -math.radians(30.0)
    v = -(np.arange(64) + 0.5 - INTR.cy) / INTR.fy  # ray slope up, per unit of z-depth, camera axes
    # Per unit z-depth, a camera ray goes cos(p) - v sin(p) ahead and sin(p) + v cos(p) up (level axes).
    ahead = math.cos(pitch) - v * math.sin(pitch)
    up = math.sin(pitch) + v * math.cos(pitch)
    to_wall = 1.2 / ahead
    to_floor = np.where(up < 0, CAMERA_HEIGHT / np.maximum(-up, 1e-9), np.inf)
    depth = np.minimum(to_wall, to_floor)[:, None].repeat(64, axis=1)
    view = _view(np.clip(depth, 0.5, 5.0), pitch=pitch)
    assert free_distance(view, 0.0) == pytest.approx(1.2, abs=0.03)
    assert free_distance(view, 0.0, obstacle_band=(1.5, 2.0)) == pytest.approx(5.0)  # nothing that high in view


def test_camera_and_body_frames():
    # A rig camera turned 90 deg left: 2 m ahead of it is 2 m to the body's left.
    view = _view(np.full((64, 64), 5.0), heading_offset=math.pi / 2)
    body = to_body_frame(view, RelativePose(0.0, 2.0, 0.1))
    assert (body.dx, body.dy, body.theta) == pytest.approx((-2.0, 0.0, math.pi / 2 + 0.1))
    back = to_camera_frame(view, body)
    assert (back.dx, back.dy, back.theta) == pytest.approx((0.0, 2.0, 0.1))
    # Pull-back works in the camera's own frame whatever its heading on the rig.
    wall = _view(np.full((64, 64), 1.2), heading_offset=math.radians(120.0))
    pose, pulled = pull_back_to_free(wall, RelativePose(0.0, 2.0, 0.0))
    assert pulled and pose.dy == pytest.approx(0.9, abs=0.02)


def test_free_distances_of_a_panorama_match_one_view_at_a_time():
    """The batched free distances (one pass over the views, float32) agree with each view alone, and
    keep the per-view answers: out of the field of view None, an empty room the range, a wall its distance."""
    views = [_wall(1.2), _floor_only(), _view(np.full((64, 64), 2.0), yaw=0.4, pitch=-0.2), _wall(3.0)]
    bearings = [0.1, -0.3, 0.2, 1.2]  # the last one outside the 79 degree field of view
    batched = free_distances(views, bearings)
    alone = [free_distance(view, bearing) for view, bearing in zip(views, bearings)]
    assert batched[3] is None and alone[3] is None
    assert batched[1] == pytest.approx(5.0)
    assert batched[0] == pytest.approx(1.2 / math.cos(0.1), rel=0.05)
    for got, want in zip(batched[:3], alone[:3]):
        assert got == pytest.approx(want, abs=1e-5)
    pulled = pull_back_all_to_free(views, [RelativePose(0.0, 2.0, 0.1), RelativePose(0.0, 0.0, 0.3)] * 2, margin=0.3)
    assert pulled[0][1] and pulled[0][0].distance == pytest.approx(free_distance(views[0], 0.0) - 0.3, abs=1e-5)
    assert pulled[1] == (RelativePose(0.0, 0.0, 0.3), False)  # no move: nothing to check
