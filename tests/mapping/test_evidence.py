"""Depth evidence: a synthetic depth image of a wall marks the wall's cells, and the floor short of it free."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imaginenav.core.geometry import RelativePose, camera_to_world
from imaginenav.core.observations import CameraSpec
from imaginenav.core.types import Intrinsics
from imaginenav.mapping.config import MapGridConfig
from imaginenav.mapping.evidence import (
    DepthInputError,
    camera_rays,
    depth_column_evidence,
    rig_depth_evidence,
)
from imaginenav.mapping.grid import OccupancyGrid

CAMERA_HEIGHT = 0.88


def make_spec(rig: int = 1) -> CameraSpec:
    return CameraSpec(
        intrinsics=Intrinsics.from_hfov(96, 72, 79.0),
        camera_height=CAMERA_HEIGHT,
        rig_headings=tuple(2 * math.pi * k / rig for k in range(rig)),
    )


def wall_depth(spec: CameraSpec, distance: float) -> np.ndarray:
    """z-depth of a wall ``distance`` metres ahead, facing the camera (constant over the image)."""
    return np.full((spec.intrinsics.height, spec.intrinsics.width), distance, np.float32)


def test_camera_rays_of_the_centre_and_corner() -> None:
    intr = Intrinsics.from_hfov(4, 4, 90.0)
    x, y = camera_rays(intr)
    assert x.shape == y.shape == (4, 4)
    assert x[0, 0] < 0 < x[0, -1] and y[0, 0] > 0 > y[-1, 0]  # left is -x, top is +y (OpenGL)
    np.testing.assert_allclose(x[0, -1], (3.5 - intr.cx) / intr.fx)


def test_depth_column_evidence_of_a_wall_ahead() -> None:
    """A camera at the origin facing forward sees a wall 2 m ahead (constant z-depth): hits on it, free short of it."""
    spec = make_spec()
    config = MapGridConfig(pixel_stride=4, cell_size=0.05)
    intr = spec.intrinsics
    depth = wall_depth(spec, 2.0)
    pose = camera_to_world(np.zeros(3), 0.0, 0.0, CAMERA_HEIGHT)
    hits, frees = depth_column_evidence(depth, pose, spec, config)
    assert hits.shape[1] == 2 and len(hits) > 0
    assert np.allclose(hits[:, 1], 2.0)  # (right, forward): all on the wall plane
    assert np.abs(hits[:, 0]).max() <= 2.0 * intr.width / 2 / intr.fx + 1e-6
    assert frees[:, 1].max() < 2.0 and np.hypot(*frees.T).max() > 2.0 - 0.1
    # Every 4th column gives one ray of free samples; every 4th row in the height band a hit per column.
    columns = len(range(0, intr.width, 4))
    assert len(np.unique(np.round(hits[:, 0], 6))) == columns
    # Nothing in the band (a wall beyond max range): no hits, free out to max range.
    far = np.full_like(depth, np.inf)
    hits, frees = depth_column_evidence(far, pose, spec, config)
    assert len(hits) == 0 and np.hypot(*frees.T).max() > spec.max_depth - 0.1


def test_wall_evidence_marks_the_right_cells() -> None:
    """Integrated into a grid: the cells on the wall's line (2 m ahead, within the field of view) are
    occupied, the floor between the camera and the wall is seen free, and nothing beyond the wall is seen."""
    spec = make_spec()
    config = MapGridConfig(pixel_stride=2, cell_size=0.05)
    grid = OccupancyGrid(8.0, config.cell_size)
    pose = camera_to_world(np.zeros(3), 0.0, 0.0, CAMERA_HEIGHT)
    hits, frees = depth_column_evidence(wall_depth(spec, 2.0), pose, spec, config)
    grid.add_sightings(hits, frees)

    occupied_rows, occupied_cols = np.nonzero(grid.occupied())
    wall_row = grid.index(np.array([[0.0, 2.0]]))[0][0]
    assert set(occupied_rows.tolist()) <= {wall_row - 1, wall_row}  # on the wall plane (2.0 m is a cell edge)
    half_width = 2.0 * math.tan(math.radians(79.0) / 2)
    centres = grid.centre(occupied_rows, occupied_cols)
    assert np.abs(centres[:, 0]).max() <= half_width + config.cell_size
    assert np.abs(centres[:, 0]).max() >= half_width - 0.1  # the wall spans the whole view
    # Straight ahead: free from the camera to a cell short of the wall, unseen beyond it.
    ahead = np.stack([np.zeros(30), np.linspace(0.05, 1.85, 30)], -1)
    assert grid.lookup(grid.free(), ahead).all()
    beyond = np.stack([np.zeros(10), np.linspace(2.15, 3.0, 10)], -1)
    assert not grid.lookup(grid.seen(), beyond).any()
    # Outside the field of view (to the side, behind): unseen.
    assert not grid.lookup(grid.seen(), np.array([[-1.0, -1.0], [3.0, 0.5]])).any()


def test_obstacle_band_ignores_floor_and_overhangs() -> None:
    """A camera pitched down sees only floor at this range: free, no hits; raising the band's floor to
    the camera removes a wall's hits below it."""
    spec = make_spec()
    config = MapGridConfig(pixel_stride=2)
    down = camera_to_world(np.zeros(3), 0.0, -math.radians(60.0), CAMERA_HEIGHT)
    # Every pixel's ray meets the floor: z-depth along the optical axis for a pitched camera.
    x_over_z, y_over_z = camera_rays(spec.intrinsics)
    rot = down[:3, :3]
    direction = np.stack([x_over_z, y_over_z, -np.ones_like(x_over_z)], -1) @ rot.T
    z = CAMERA_HEIGHT / -direction[..., 1]
    hits, frees = depth_column_evidence(z.astype(np.float32), down, spec, config)
    assert len(hits) == 0 and len(frees) > 0
    level = camera_to_world(np.zeros(3), 0.0, 0.0, CAMERA_HEIGHT)
    high = MapGridConfig(pixel_stride=2, obstacle_min_height=CAMERA_HEIGHT)
    hits_low, _ = depth_column_evidence(wall_depth(spec, 2.0), level, spec, config)
    hits_high, _ = depth_column_evidence(wall_depth(spec, 2.0), level, spec, high)
    assert 0 < len(hits_high) < len(hits_low)


def test_rig_evidence_of_two_cameras_and_its_errors() -> None:
    """A back camera's wall lands behind the agent; the agent's pose turns and moves everything."""
    spec = make_spec(rig=2)
    config = MapGridConfig(pixel_stride=4)
    obs = {"depth": wall_depth(spec, 2.0), "depth_1": wall_depth(spec, 1.0)}
    hits, _ = rig_depth_evidence(obs, RelativePose(0.0, 0.0, 0.0), spec, config)
    forward = np.round(hits[:, 1], 6)
    assert set(np.unique(forward).tolist()) == {2.0, -1.0}
    # Turned 90 degrees left and moved 1 m right: the front wall is 2 m to the left of (1, 0).
    hits, _ = rig_depth_evidence({"depth": obs["depth"]}, RelativePose(1.0, 0.0, math.pi / 2), spec, config)
    np.testing.assert_allclose(hits[:, 0], -1.0, atol=1e-9)

    with pytest.raises(DepthInputError, match="no 'depth'"):
        rig_depth_evidence({}, RelativePose(0.0, 0.0, 0.0), spec, config)
    with pytest.raises(DepthInputError, match="CameraSpec says"):
        rig_depth_evidence({"depth": obs["depth"][:10]}, RelativePose(0.0, 0.0, 0.0), spec, config)


def test_rig_evidence_of_the_first_cameras_reads_no_other() -> None:
    """``cameras=1`` maps the forward camera alone and never reads another camera's key (a lazily
    rendered observation renders none of them); ``cameras=None`` reads every one present."""
    from imaginenav.core.observations import LazyObservation

    spec = make_spec(rig=3)
    config = MapGridConfig(pixel_stride=4)
    depths = {"depth": wall_depth(spec, 2.0), "depth_1": wall_depth(spec, 1.0), "depth_2": wall_depth(spec, 1.5)}

    def lazy() -> LazyObservation:
        return LazyObservation(
            {},
            [
                (["depth"], lambda: {"depth": depths["depth"]}),
                (["depth_1", "depth_2"], lambda: {k: depths[k] for k in ("depth_1", "depth_2")}),
            ],
        )

    pose = RelativePose(0.0, 0.0, 0.0)
    obs = lazy()
    hits, frees = rig_depth_evidence(obs, pose, spec, config, cameras=1)
    assert obs.renders == 1 and obs.is_rendered("depth") and not obs.is_rendered("depth_1")
    only_front = depth_column_evidence(depths["depth"], camera_to_world(np.zeros(3), 0.0, 0.0, CAMERA_HEIGHT), spec, config)
    np.testing.assert_array_equal(hits, only_front[0])
    np.testing.assert_array_equal(frees, only_front[1])

    obs = lazy()
    all_hits, _ = rig_depth_evidence(obs, pose, spec, config)
    assert obs.renders == 2 and len(all_hits) > len(hits)
    two_hits, _ = rig_depth_evidence(depths, pose, spec, config, cameras=2)
    assert len(hits) < len(two_hits) < len(all_hits)
    with pytest.raises(ValueError, match="at least 1"):
        rig_depth_evidence(depths, pose, spec, config, cameras=0)


def test_free_samples_are_every_step_short_of_each_columns_free_length() -> None:
    """The seen-free samples: for each image column, in order, the points at multiples of 0.7 cells
    along its ray short of its nearest obstacle (here a wall 2 m ahead, less one cell)."""
    spec = make_spec()
    config = MapGridConfig(pixel_stride=4)
    pose = camera_to_world(np.array([0.3, 0.0, -0.2]), 0.0, 0.0, CAMERA_HEIGHT)
    _, frees = depth_column_evidence(wall_depth(spec, 2.0), pose, spec, config)
    steps = np.arange(0.0, spec.max_depth, config.cell_size * 0.7)
    x_over_z, _ = camera_rays(spec.intrinsics, config.pixel_stride)
    columns = []
    for ratio in x_over_z[0]:
        direction = np.array([ratio, 1.0]) / math.hypot(ratio, 1.0)  # (right, forward) facing forward
        free_length = 2.0 * math.hypot(ratio, 1.0) - config.cell_size  # the wall's horizontal distance
        ahead = steps[steps < free_length - 1e-9]
        columns.append(np.array([0.3, 0.2]) + direction * ahead[:, None])
    expected = np.concatenate(columns)
    assert frees.shape == expected.shape
    np.testing.assert_allclose(frees, expected, atol=1e-6)
