"""What every waypoint proposer shares: pulling a waypoint back to free space, and frame changes.

A proposal is a ``RelativePose`` in the frame of the view's camera: ``dy`` along the camera's
(level) viewing direction, ``dx`` to its right, ``theta`` the change of heading (CCW). A rig camera
sits at ``View.heading_offset`` from the body; :func:`to_body_frame` turns a proposal into the body
frame the controller drives in.

:func:`pull_back_to_free` checks a proposal against the view's own depth: every pixel is lifted to a
3D point (z-depth and intrinsics, the camera's pose for its pitch), those at obstacle heights
(``obstacle_band`` above the floor, the floor lying ``camera_height`` below the camera) that fall in
the agent's corridor (within ``agent_radius`` of the ray from the camera to the waypoint) block
the ray at their distance along it; max-range pixels carry no geometry and count as free (up to
the sensor's range), min-range pixels count as an obstacle at the minimum range. A waypoint farther
than the first blocker less ``margin`` is moved back along its ray to that distance (its heading
change is kept). Waypoints outside the camera's horizontal field of view cannot be checked and are
left as they are. :class:`PullBackProposer` holds a proposer's pull-back settings and applies them,
giving ``core.protocols.Proposal`` s that say which poses it moved.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Sequence

import numpy as np

from imaginenav.core.geometry import RelativePose, compose
from imaginenav.core.protocols import Proposal, WaypointProposer
from imaginenav.core.types import View

__all__ = [
    "free_distance",
    "free_distances",
    "pull_back_to_free",
    "pull_back_all_to_free",
    "to_body_frame",
    "to_camera_frame",
    "PullBackProposer",
]

log = logging.getLogger(__name__)

DEFAULT_CAMERA_HEIGHT = 0.88
DEFAULT_OBSTACLE_BAND = (0.1, 1.0)


def to_body_frame(view: View, pose: RelativePose) -> RelativePose:
    """A proposal in ``view``'s camera frame, expressed in the agent's body frame."""
    return compose(RelativePose(0.0, 0.0, float(view.heading_offset)), pose)


def to_camera_frame(view: View, pose: RelativePose) -> RelativePose:
    """A body-frame pose expressed in ``view``'s camera frame (the inverse of :func:`to_body_frame`)."""
    return compose(RelativePose(0.0, 0.0, -float(view.heading_offset)), pose)


def _camera_height(view: View, default: float | None) -> float:
    if default is not None:
        return float(default)
    return float(view.meta.get("camera_height", DEFAULT_CAMERA_HEIGHT))


def free_distance(
    view: View,
    bearing: float,
    *,
    agent_radius: float = 0.18,
    camera_height: float | None = None,
    obstacle_band: tuple[float, float] = DEFAULT_OBSTACLE_BAND,
    max_pixels: int = 160 * 160,
) -> float | None:
    """Free distance (metres) from the camera along ``bearing`` (CCW from its view direction), or None.

    None when the bearing is outside the camera's horizontal field of view (nothing to check it
    against). ``camera_height`` defaults to ``view.meta["camera_height"]`` or 0.88 m.
    """
    return free_distances(
        [view],
        [bearing],
        agent_radius=agent_radius,
        camera_height=camera_height,
        obstacle_band=obstacle_band,
        max_pixels=max_pixels,
    )[0]


def free_distances(
    views: Sequence[View],
    bearings: Sequence[float],
    *,
    agent_radius: float = 0.18,
    camera_height: float | None = None,
    obstacle_band: tuple[float, float] = DEFAULT_OBSTACLE_BAND,
    max_pixels: int = 160 * 160,
) -> list[float | None]:
    """:func:`free_distance` for each (view, bearing) pair, the views of one size and range at once."""
    if len(views) != len(bearings):
        raise ValueError(f"free_distances got {len(views)} views but {len(bearings)} bearings")
    groups: dict[tuple[object, ...], list[int]] = {}
    for i, view in enumerate(views):
        key = (np.shape(view.depth)[:2], view.intrinsics, tuple(view.depth_range), _camera_height(view, camera_height))
        groups.setdefault(key, []).append(i)
    free: list[float | None] = [None] * len(views)
    for members in groups.values():
        for i, distance in zip(
            members,
            _free_distances_alike(
                [views[i] for i in members],
                np.array([bearings[i] for i in members], dtype=np.float64),
                agent_radius=agent_radius,
                camera_height=_camera_height(views[members[0]], camera_height),
                obstacle_band=obstacle_band,
                max_pixels=max_pixels,
            ),
        ):
            free[i] = distance
    return free


def _free_distances_alike(
    views: Sequence[View],
    bearings: np.ndarray,
    *,
    agent_radius: float,
    camera_height: float,
    obstacle_band: tuple[float, float],
    max_pixels: int,
) -> list[float | None]:
    """Free distances for views of one depth shape, intrinsics, range and camera height, as (views, rows,
    columns) arrays: every pixel is kept (masks instead of compaction) so that the views stay aligned."""
    intr = views[0].intrinsics
    half_fov = math.atan((intr.width / 2.0) / intr.fx)
    in_fov = np.abs(bearings) <= half_fov + 1e-9
    depth = np.stack([np.asarray(view.depth, dtype=np.float32) for view in views])
    if depth.ndim == 4:
        depth = depth[..., 0]
    lo, hi = float(views[0].depth_range[0]), float(views[0].depth_range[1])
    # Pixel centres in the intrinsics' pixel units (the depth map may be another resolution).
    full_rows, full_cols = depth.shape[1:]
    scale_v, scale_u = intr.height / full_rows, intr.width / full_cols
    # Subsample large images: the corridor test needs geometry, not every pixel.
    stride = max(1, int(math.ceil(math.sqrt(full_rows * full_cols / max_pixels))))
    depth = depth[:, ::stride, ::stride]
    v = (np.arange(0, full_rows, stride) + 0.5) * scale_v
    u = (np.arange(0, full_cols, stride) + 0.5) * scale_u
    valid = np.isfinite(depth) & (depth > 0) & (depth < hi - 1e-3)
    # Habitat clips nearer surfaces to min_depth: something is at most that far.
    d = np.where(depth <= lo + 1e-3, np.float32(lo), depth)
    # A pixel's point is ``d * ray`` with the OpenGL camera ray ``(x/z, y/z, -1)`` (looking down -z), so
    # each quantity below, linear in the point, is ``d`` times that quantity for the ray: per view three
    # vectors (height, distance along the waypoint's ray, offset from it), dotted with the ray grid.
    ray_x = ((u - intr.cx) / intr.fx).astype(np.float32)[None, None, :]
    ray_y = (-(v - intr.cy) / intr.fy).astype(np.float32)[None, :, None]
    rotation = np.stack([np.asarray(view.camera_to_world, dtype=np.float64)[:3, :3] for view in views])
    forward = -rotation[:, :, 2].copy()  # the viewing direction in world axes, levelled below
    forward[:, 1] = 0.0
    norm = np.linalg.norm(forward, axis=1)
    headed = norm >= 1e-6  # looking straight up or down: no heading
    forward /= np.where(headed, norm, 1.0)[:, None]
    right = np.stack([-forward[:, 2], np.zeros(len(views)), forward[:, 0]], axis=1)
    ray_right, ray_ahead = -np.sin(bearings)[:, None], np.cos(bearings)[:, None]
    along_axis = right * ray_right + forward * ray_ahead
    off_axis = right * ray_ahead - forward * ray_right
    up_axis = np.broadcast_to(np.array([0.0, 1.0, 0.0]), forward.shape)
    # World axis ``a`` seen from the camera: ``rotation.T @ a``, as (views, 3) rows.
    coefficients = [np.einsum("kji,kj->ki", rotation, axis).astype(np.float32) for axis in (up_axis, along_axis, off_axis)]

    def dotted(c: np.ndarray) -> np.ndarray:
        return d * (c[:, 0, None, None] * ray_x + c[:, 1, None, None] * ray_y - c[:, 2, None, None])

    height = camera_height + dotted(coefficients[0])
    along = dotted(coefficients[1])
    off_ray = np.abs(dotted(coefficients[2]))
    blocking = valid & (height >= obstacle_band[0]) & (height <= obstacle_band[1]) & (along > 0) & (off_ray <= agent_radius)
    nearest = np.where(blocking, along, np.inf).min(axis=(1, 2))
    nearest = np.where(np.isfinite(nearest), nearest, hi)
    any_valid = np.asarray(valid.any(axis=(1, 2)))  # no geometry at all: free up to the range, heading or not
    return [
        None if not in_fov[k] else hi if not any_valid[k] else float(nearest[k]) if headed[k] else None for k in range(len(views))
    ]


def _pulled_back(pose: RelativePose, free: float | None, margin: float) -> tuple[RelativePose, bool]:
    """``pose`` moved back along its ray to ``free - margin`` if it is farther (``free`` None: unchecked)."""
    distance = pose.distance
    bearing = pose.bearing
    if free is None:
        log.debug("proposal %s is outside the view's field of view; not checked", pose.as_tuple())
        return pose, False
    allowed = max(0.0, free - margin)
    if distance <= allowed:
        return pose, False
    scale = allowed / distance
    pulled = RelativePose(dx=pose.dx * scale, dy=pose.dy * scale, theta=pose.theta)
    # DEBUG: six per cycle would drown the log; the agent's cycle line and events.jsonl say it too.
    log.debug(
        "waypoint pulled back from %.2f m to %.2f m (free %.2f m along bearing %.0f deg, margin %.2f m)",
        distance,
        allowed,
        free,
        math.degrees(bearing),
        margin,
    )
    return pulled, True


def pull_back_to_free(
    view: View,
    pose: RelativePose,
    *,
    margin: float = 0.3,
    agent_radius: float = 0.18,
    camera_height: float | None = None,
    obstacle_band: tuple[float, float] = DEFAULT_OBSTACLE_BAND,
) -> tuple[RelativePose, bool]:
    """``(pose, pulled_back)``: the proposal moved back along its ray to the free space the depth shows."""
    if pose.distance < 1e-6:
        return pose, False
    free = free_distance(view, pose.bearing, agent_radius=agent_radius, camera_height=camera_height, obstacle_band=obstacle_band)
    return _pulled_back(pose, free, margin)


def pull_back_all_to_free(
    views: Sequence[View],
    poses: Sequence[RelativePose],
    *,
    margin: float = 0.3,
    agent_radius: float = 0.18,
    camera_height: float | None = None,
    obstacle_band: tuple[float, float] = DEFAULT_OBSTACLE_BAND,
) -> list[tuple[RelativePose, bool]]:
    """:func:`pull_back_to_free` for each (view, pose) pair, with one :func:`free_distances` call."""
    moving = [i for i, pose in enumerate(poses) if pose.distance >= 1e-6]
    free = free_distances(
        [views[i] for i in moving],
        [poses[i].bearing for i in moving],
        agent_radius=agent_radius,
        camera_height=camera_height,
        obstacle_band=obstacle_band,
    )
    results = [(pose, False) for pose in poses]
    for i, distance in zip(moving, free):
        results[i] = _pulled_back(poses[i], distance, margin)
    return results


class PullBackProposer(WaypointProposer):
    """Base of the proposers: their pull-back settings, and :meth:`pull_back` with them; a subclass's
    ``propose`` hands its raw poses to :meth:`_pull_back_all` for the proposals."""

    def __init__(
        self, *, pull_back: bool = True, margin: float = 0.3, agent_radius: float = 0.18, camera_height: float | None = None
    ) -> None:
        self.pull_back_enabled = bool(pull_back)
        self.margin = float(margin)
        self.agent_radius = float(agent_radius)
        self.camera_height = camera_height

    def pull_back(self, view: View, pose: RelativePose) -> tuple[RelativePose, bool]:
        """The proposer's pull-back (a no-op when disabled)."""
        if not self.pull_back_enabled:
            return pose, False
        return pull_back_to_free(view, pose, margin=self.margin, agent_radius=self.agent_radius, camera_height=self.camera_height)

    def _pull_back_all(self, views: Sequence[View], poses: Iterable[RelativePose]) -> list[Proposal]:
        """Each view's pose pulled back, as proposals that say whether it moved."""
        poses = list(poses)
        if not self.pull_back_enabled:
            return [Proposal(pose, False) for pose in poses]
        pulled = pull_back_all_to_free(
            views, poses, margin=self.margin, agent_radius=self.agent_radius, camera_height=self.camera_height
        )
        return [Proposal(pose, moved) for pose, moved in pulled]
