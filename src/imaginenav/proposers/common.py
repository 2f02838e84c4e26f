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

__all__ = ["free_distance", "pull_back_to_free", "to_body_frame", "to_camera_frame", "PullBackProposer"]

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
    intr = view.intrinsics
    half_fov = math.atan((intr.width / 2.0) / intr.fx)
    if abs(bearing) > half_fov + 1e-9:
        return None
    depth = np.asarray(view.depth, dtype=np.float64)
    if depth.ndim == 3:
        depth = depth[:, :, 0]
    lo, hi = float(view.depth_range[0]), float(view.depth_range[1])
    # Pixel centres in the intrinsics' pixel units (the depth map may be another resolution).
    full_rows, full_cols = depth.shape
    scale_v, scale_u = intr.height / full_rows, intr.width / full_cols
    # Subsample large images: the corridor test needs geometry, not every pixel.
    stride = max(1, int(math.ceil(math.sqrt(depth.size / max_pixels))))
    depth = depth[::stride, ::stride]
    v = (np.arange(0, full_rows, stride) + 0.5) * scale_v
    u = (np.arange(0, full_cols, stride) + 0.5) * scale_u
    uu, vv = np.meshgrid(u, v)
    valid = np.isfinite(depth) & (depth > 0) & (depth < hi - 1e-3)
    # Habitat clips nearer surfaces to min_depth: something is at most that far.
    d = np.where(depth <= lo + 1e-3, lo, depth)
    # OpenGL camera frame: x right, y up, z backward (the camera looks down -z).
    x_cam = (uu - intr.cx) / intr.fx * d
    y_cam = -(vv - intr.cy) / intr.fy * d
    z_cam = -d
    points = np.stack([x_cam[valid], y_cam[valid], z_cam[valid]], axis=1)
    if len(points) == 0:
        return hi
    rotation = np.asarray(view.camera_to_world, dtype=np.float64)[:3, :3]
    world = points @ rotation.T  # offsets from the camera, world axes
    height = _camera_height(view, camera_height) + world[:, 1]
    forward = -rotation[:, 2].copy()
    forward[1] = 0.0
    norm = np.linalg.norm(forward)
    if norm < 1e-6:  # looking straight up or down: no heading
        return None
    forward /= norm
    right = np.array([-forward[2], 0.0, forward[0]])
    ahead = world @ forward
    lateral = world @ right
    ray_right, ray_ahead = -math.sin(bearing), math.cos(bearing)
    along = lateral * ray_right + ahead * ray_ahead
    off_ray = np.abs(lateral * ray_ahead - ahead * ray_right)
    blocking = (height >= obstacle_band[0]) & (height <= obstacle_band[1]) & (along > 0) & (off_ray <= agent_radius)
    if not np.any(blocking):
        return hi
    return float(np.min(along[blocking]))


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
    distance = pose.distance
    if distance < 1e-6:
        return pose, False
    bearing = pose.bearing
    free = free_distance(view, bearing, agent_radius=agent_radius, camera_height=camera_height, obstacle_band=obstacle_band)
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
        proposals = []
        for view, pose in zip(views, poses):
            pose, moved = self.pull_back(view, pose)
            proposals.append(Proposal(pose, moved))
        return proposals
