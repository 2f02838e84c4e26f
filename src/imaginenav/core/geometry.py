"""Frames and pose conversions, stated once.

World frame (habitat's): y is up, positions in metres, rotations as ``[x, y, z, w]`` quaternions.
An agent at identity rotation faces ``-z``; its right is ``+x``. Its *heading* (yaw) is the rotation
about ``+y``, counter-clockwise seen from above (turning left) positive.

Relative pose ``(dx, dy, theta)`` in the agent's frame at the time of a view: ``dx`` to the right,
``dy`` forward, ``theta`` the change of heading, counter-clockwise (left) positive, as habitat's
compass.

Habitat sensors (habitat-lab ``tasks/nav/nav.py``):

* ``EpisodicGPSSensor`` (dimensionality 2) returns ``[-z, x]`` of the agent's position expressed in
  the episode start frame, that is ``[forward, right]`` from the start.
* ``EpisodicCompassSensor`` returns the heading relative to the start heading, counter-clockwise
  positive, in ``(-pi, pi]``.
* ``PointGoalWithGPSCompassSensor`` (polar) returns ``(rho, theta)`` with
  ``theta = -atan2(right, forward)``, counter-clockwise positive.

Camera frame (OpenGL's): the camera looks down ``-z``, ``+y`` up and ``+x`` right in the image.
A camera pose is a 4x4 camera-to-world matrix.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

Vector = Sequence[float] | np.ndarray
"""A point or quaternion as a list, tuple or numpy array."""

__all__ = [
    "RelativePose",
    "wrap_angle",
    "quat_from_yaw",
    "yaw_from_quat",
    "heading_vectors",
    "relative_pose",
    "apply_relative_pose",
    "gps_compass",
    "pose_from_gps_compass",
    "relative_pose_to_goal",
    "compose",
    "polar_from_relative",
    "camera_to_world",
]


def wrap_angle(angle: float) -> float:
    """Wrap an angle in radians to ``(-pi, pi]``."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


@dataclass(frozen=True)
class RelativePose:
    """A pose in the agent's frame at the time of a view (see the module docstring)."""

    dx: float
    """Metres to the right."""
    dy: float
    """Metres forward."""
    theta: float = 0.0
    """Change of heading in radians, counter-clockwise (left) positive."""

    @property
    def distance(self) -> float:
        return math.hypot(self.dx, self.dy)

    @property
    def bearing(self) -> float:
        """Direction of the displacement, counter-clockwise positive from straight ahead."""
        return math.atan2(-self.dx, self.dy)

    def as_tuple(self) -> tuple[float, float, float]:
        return (float(self.dx), float(self.dy), float(self.theta))

    def to_dict(self) -> dict[str, float]:
        return {"dx": float(self.dx), "dy": float(self.dy), "theta": float(self.theta)}

    @staticmethod
    def along(bearing: float, distance: float, theta: float | None = None) -> RelativePose:
        """The pose ``distance`` metres along ``bearing`` (CCW from ahead), facing that way by default."""
        return RelativePose(
            dx=-distance * math.sin(bearing),
            dy=distance * math.cos(bearing),
            theta=bearing if theta is None else theta,
        )


def quat_from_yaw(yaw: float) -> list[float]:
    """Quaternion ``[x, y, z, w]`` of a rotation by ``yaw`` about ``+y``."""
    return [0.0, math.sin(yaw / 2.0), 0.0, math.cos(yaw / 2.0)]


def yaw_from_quat(quat: Vector) -> float:
    """Heading about ``+y`` of a quaternion ``[x, y, z, w]``, from where it sends the ``-z`` axis."""
    x, y, z, w = (float(v) for v in quat)
    # Third column of the rotation matrix, negated: the image of (0, 0, -1).
    fx = -(2.0 * (x * z + w * y))
    fz = -(1.0 - 2.0 * (x * x + y * y))
    return wrap_angle(math.atan2(-fx, -fz))


def heading_vectors(yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """World ``(forward, right)`` unit vectors of an agent with heading ``yaw``."""
    forward = np.array([-math.sin(yaw), 0.0, -math.cos(yaw)])
    right = np.array([math.cos(yaw), 0.0, -math.sin(yaw)])
    return forward, right


def relative_pose(from_position: Vector, from_yaw: float, to_position: Vector, to_yaw: float) -> RelativePose:
    """Pose of ``to`` in the agent frame of ``from`` (both world positions and headings)."""
    delta = np.asarray(to_position, dtype=float) - np.asarray(from_position, dtype=float)
    forward, right = heading_vectors(from_yaw)
    return RelativePose(dx=float(delta @ right), dy=float(delta @ forward), theta=wrap_angle(to_yaw - from_yaw))


def apply_relative_pose(position: Vector, yaw: float, rel: RelativePose) -> tuple[np.ndarray, float]:
    """World position and heading reached by moving ``rel`` from ``(position, yaw)``."""
    forward, right = heading_vectors(yaw)
    new_position = np.asarray(position, dtype=float) + rel.dx * right + rel.dy * forward
    return new_position, wrap_angle(yaw + rel.theta)


def gps_compass(start_position: Vector, start_yaw: float, position: Vector, yaw: float) -> tuple[np.ndarray, float]:
    """Habitat's ``gps`` (``[forward, right]`` from the start) and ``compass`` observations."""
    rel = relative_pose(start_position, start_yaw, position, yaw)
    return np.array([rel.dy, rel.dx], dtype=np.float32), rel.theta


def pose_from_gps_compass(gps: Vector, compass: float) -> RelativePose:
    """The agent's pose in the start frame, from habitat's gps and compass."""
    return RelativePose(dx=float(gps[1]), dy=float(gps[0]), theta=float(compass))


def relative_pose_to_goal(agent_in_start: RelativePose, goal_in_start: RelativePose) -> RelativePose:
    """A goal known in the start frame, expressed in the agent's current frame (odometry)."""
    c, s = math.cos(agent_in_start.theta), math.sin(agent_in_start.theta)
    ddx = goal_in_start.dx - agent_in_start.dx
    ddy = goal_in_start.dy - agent_in_start.dy
    # The agent's right and forward axes in the start frame, turned by theta (CCW).
    right = (c, s)  # (dx, dy) components
    forward = (-s, c)
    return RelativePose(
        dx=ddx * right[0] + ddy * right[1],
        dy=ddx * forward[0] + ddy * forward[1],
        theta=wrap_angle(goal_in_start.theta - agent_in_start.theta),
    )


def compose(a: RelativePose, b: RelativePose) -> RelativePose:
    """Pose ``b`` (given in the frame reached by ``a``) expressed in ``a``'s parent frame."""
    c, s = math.cos(a.theta), math.sin(a.theta)
    return RelativePose(
        dx=a.dx + c * b.dx - s * b.dy,
        dy=a.dy + s * b.dx + c * b.dy,
        theta=wrap_angle(a.theta + b.theta),
    )


def polar_from_relative(rel: RelativePose) -> tuple[float, float]:
    """``(rho, theta)`` as habitat's ``pointgoal_with_gps_compass`` gives it (theta CCW positive)."""
    return rel.distance, math.atan2(-rel.dx, rel.dy)


def camera_to_world(position: Vector, yaw: float, pitch: float = 0.0, height: float = 0.0) -> np.ndarray:
    """4x4 camera-to-world matrix of a camera at ``position`` (+ ``height`` up) with yaw and pitch.

    Pitch is a rotation about the camera's ``+x`` axis, positive looking up.
    """
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    rot_yaw = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rot_pitch = np.array([[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]])
    pose = np.eye(4)
    pose[:3, :3] = rot_yaw @ rot_pitch
    pose[:3, 3] = np.asarray(position, dtype=float) + np.array([0.0, height, 0.0])
    return pose
