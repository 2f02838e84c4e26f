"""ROS messages <-> the observation contract, stated once and tested.

Plain numpy over the messages' fields (``msg.encoding``, ``msg.data``, ...): importing this module
imports no rclpy; only the ``*_message`` builders import the message packages, when called.

Frames. ROS (REP-103): x forward, y left, z up, yaw counter-clockwise about +z; an ``odom`` frame
(REP-105) is world-fixed, continuous, and drifts. Habitat: y up, an agent at identity faces -z,
its right is +x, yaw counter-clockwise about +y. So a point (x, y, z) in REP-103 is (-y, z, -x) in
habitat's axes, and the two yaws are the same angle (both counter-clockwise seen from above).
The gps and compass the agent reads are habitat's (``core.geometry.gps_compass``: ``[forward,
right]`` from the episode start, heading change CCW positive), computed from two odometry poses:
the start (when the goal arrived) and now.

Depth: ``32FC1`` in metres, ``16UC1`` in millimetres (REP-118). A reading of 0, NaN or inf means no
return and becomes ``max_depth`` (as habitat reads empty space); the rest is clipped to the sensor
range, as habitat's depth sensor with ``normalize_depth: False``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from imaginenav.core.errors import InputError
from imaginenav.core.geometry import gps_compass, wrap_angle
from imaginenav.core.types import Intrinsics

__all__ = [
    "ImageFormatError",
    "PlanarPose",
    "stamp_seconds",
    "stamp_parts",
    "image_to_rgb",
    "image_to_depth",
    "image_to_labels",
    "resize_nearest",
    "intrinsics_from_camera_info",
    "habitat_from_rep103",
    "rep103_from_habitat",
    "yaw_from_rep103_quaternion",
    "rep103_quaternion_from_yaw",
    "planar_pose_from_odometry",
    "gps_compass_from_odometry",
    "StampPairer",
    "rgb_message",
    "depth_message",
    "labels_message",
    "camera_info_message",
    "DEPTH_ENCODINGS",
]

DEPTH_ENCODINGS = ("32FC1", "16UC1")
"""Depth encodings read and written: metres as float32, millimetres as uint16."""


class ImageFormatError(InputError, ValueError):
    """An image message this module cannot read (encoding, size); the message says which."""


@dataclass(frozen=True)
class PlanarPose:
    """A base pose in the odometry frame (REP-103): metres, radians CCW about +z."""

    x: float
    y: float
    yaw: float


def stamp_seconds(stamp: Any) -> float:
    """A ``builtin_interfaces/Time`` as seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def stamp_parts(seconds: float) -> tuple[int, int]:
    """Seconds as ``(sec, nanosec)`` of a ``builtin_interfaces/Time``."""
    nanos = int(round(float(seconds) * 1e9))
    return nanos // 1_000_000_000, nanos % 1_000_000_000


def _pixels(msg: Any, dtype: Any, channels: int) -> np.ndarray:
    """The message's pixels as (H, W, channels) of ``dtype``, honouring its row ``step`` and byte order."""
    dtype = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    height, width = int(msg.height), int(msg.width)
    row = width * channels * dtype.itemsize
    step = int(msg.step) or row
    data = np.asarray(msg.data, np.uint8) if isinstance(msg.data, list) else np.frombuffer(msg.data, np.uint8)
    if step < row or data.size < step * height:
        raise ImageFormatError(f"{msg.encoding} image {width}x{height}: {data.size} bytes with step {step}, need {row} per row")
    rows = data[: step * height].reshape(height, step)[:, :row]
    return np.ascontiguousarray(rows).view(dtype).reshape(height, width, channels).astype(dtype.newbyteorder("="))


def image_to_rgb(msg: Any) -> np.ndarray:
    """(H, W, 3) uint8 RGB from an ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8`` or ``mono8`` image."""
    encoding = str(msg.encoding).lower()
    if encoding in ("rgb8", "bgr8"):
        px = _pixels(msg, np.uint8, 3)
        return px if encoding == "rgb8" else np.ascontiguousarray(px[..., ::-1])
    if encoding in ("rgba8", "bgra8"):
        px = _pixels(msg, np.uint8, 4)[..., :3]
        return np.ascontiguousarray(px if encoding == "rgba8" else px[..., ::-1])
    if encoding == "mono8":
        return np.repeat(_pixels(msg, np.uint8, 1), 3, axis=2)
    raise ImageFormatError(f"colour image encoding {msg.encoding!r} is not one of rgb8, bgr8, rgba8, bgra8, mono8")


def image_to_depth(msg: Any, min_depth: float, max_depth: float) -> np.ndarray:
    """(H, W) float32 metres from a ``32FC1`` (metres) or ``16UC1`` (millimetres) depth image;
    no return (0, NaN, inf) reads ``max_depth``, the rest is clipped to ``[min_depth, max_depth]``."""
    if msg.encoding == "32FC1":
        depth = _pixels(msg, np.float32, 1)[..., 0].astype(np.float32)
    elif msg.encoding == "16UC1":
        depth = _pixels(msg, np.uint16, 1)[..., 0].astype(np.float32) / 1000.0
    else:
        raise ImageFormatError(f"depth image encoding {msg.encoding!r} is not one of {', '.join(DEPTH_ENCODINGS)}")
    missing = ~np.isfinite(depth) | (depth <= 0.0)
    depth = np.clip(np.where(missing, max_depth, depth), min_depth, max_depth)
    return depth.astype(np.float32)


def image_to_labels(msg: Any) -> np.ndarray:
    """(H, W) int32 category ids from a ``32SC1`` or ``16UC1`` label image (the sim's oracle channel)."""
    if msg.encoding == "32SC1":
        return _pixels(msg, np.int32, 1)[..., 0]
    if msg.encoding == "16UC1":
        return _pixels(msg, np.uint16, 1)[..., 0].astype(np.int32)
    raise ImageFormatError(f"label image encoding {msg.encoding!r} is not 32SC1 or 16UC1")


def resize_nearest(image: np.ndarray, height: int, width: int) -> np.ndarray:
    """``image`` (H, W, ...) resampled to (height, width) by nearest neighbour (depth and labels stay exact values)."""
    if image.shape[:2] == (height, width):
        return image
    rows = (np.arange(height) * image.shape[0] / height).astype(int)
    cols = (np.arange(width) * image.shape[1] / width).astype(int)
    return image[rows][:, cols]


def intrinsics_from_camera_info(msg: Any) -> Intrinsics:
    """Pinhole intrinsics from a ``sensor_msgs/CameraInfo`` (its K matrix, row-major)."""
    k = [float(v) for v in msg.k]
    if len(k) != 9 or k[0] <= 0.0 or k[4] <= 0.0 or int(msg.width) <= 0 or int(msg.height) <= 0:
        raise ImageFormatError(f"camera_info without a usable K ({k}) or size ({msg.width}x{msg.height})")
    return Intrinsics(int(msg.width), int(msg.height), k[0], k[4], k[2], k[5])


def habitat_from_rep103(point: Sequence[float]) -> np.ndarray:
    """A point in REP-103 axes (x forward, y left, z up) in habitat's axes (x right, y up, -z forward)."""
    x, y, z = (float(v) for v in point)
    return np.array([-y, z, -x])


def rep103_from_habitat(point: Sequence[float]) -> np.ndarray:
    """Inverse of :func:`habitat_from_rep103`."""
    hx, hy, hz = (float(v) for v in point)
    return np.array([-hz, -hx, hy])


def yaw_from_rep103_quaternion(q: Any) -> float:
    """Yaw about +z (CCW) of a quaternion with fields ``x, y, z, w`` (a ``geometry_msgs/Quaternion``)."""
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    return wrap_angle(math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def rep103_quaternion_from_yaw(yaw: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation by ``yaw`` about +z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def planar_pose_from_odometry(msg: Any) -> PlanarPose:
    """The base's planar pose from a ``nav_msgs/Odometry`` (its ``pose.pose``)."""
    pose = msg.pose.pose
    return PlanarPose(float(pose.position.x), float(pose.position.y), yaw_from_rep103_quaternion(pose.orientation))


def gps_compass_from_odometry(start: PlanarPose, now: PlanarPose) -> tuple[np.ndarray, float]:
    """Habitat's ``gps`` ([forward, right] from the start, float32) and ``compass`` (CCW) from two odometry poses."""
    return gps_compass(habitat_from_rep103((start.x, start.y, 0.0)), start.yaw, habitat_from_rep103((now.x, now.y, 0.0)), now.yaw)


class StampPairer:
    """RGB and depth messages paired by header stamp: the newest pair whose stamps differ by at
    most ``tolerance`` seconds (cameras of one device stamp both at once; a robot's drivers may not)."""

    def __init__(self, tolerance: float, keep: int = 8) -> None:
        self.tolerance = float(tolerance)
        self._rgb: deque[tuple[float, Any]] = deque(maxlen=keep)
        self._depth: deque[tuple[float, Any]] = deque(maxlen=keep)

    def add_rgb(self, msg: Any) -> None:
        self._rgb.append((stamp_seconds(msg.header.stamp), msg))

    def add_depth(self, msg: Any) -> None:
        self._depth.append((stamp_seconds(msg.header.stamp), msg))

    def newest(self) -> tuple[float, Any, Any] | None:
        """``(stamp, rgb, depth)`` of the newest pair within the tolerance (the RGB's stamp), or None."""
        best = None
        for t_rgb, rgb in reversed(self._rgb):
            for t_depth, depth in reversed(self._depth):
                if abs(t_rgb - t_depth) <= self.tolerance:
                    if best is None or t_rgb > best[0]:
                        best = (t_rgb, rgb, depth)
                    break
        return best


# ------------------------------------------------------------------ builders (import the message packages)
def _image(array: np.ndarray, encoding: str, stamp: float, frame_id: str) -> Any:
    from sensor_msgs.msg import Image

    msg = Image()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_parts(stamp)
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(array.shape[0]), int(array.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0
    contiguous = np.ascontiguousarray(array)
    msg.step = int(contiguous.strides[0])
    msg.data = contiguous.tobytes()
    return msg


def rgb_message(rgb: np.ndarray, stamp: float, frame_id: str) -> Any:
    """An ``rgb8`` ``sensor_msgs/Image`` of (H, W, 3) uint8 pixels."""
    return _image(np.asarray(rgb, np.uint8).reshape(rgb.shape[0], rgb.shape[1], 3), "rgb8", stamp, frame_id)


def depth_message(depth: np.ndarray, stamp: float, frame_id: str, encoding: str = "32FC1") -> Any:
    """A depth ``sensor_msgs/Image`` of (H, W) metres, as ``32FC1`` metres or ``16UC1`` millimetres."""
    depth = np.asarray(depth, np.float32).reshape(depth.shape[0], depth.shape[1])
    if encoding == "32FC1":
        return _image(depth, encoding, stamp, frame_id)
    if encoding == "16UC1":
        return _image(np.clip(np.round(depth * 1000.0), 0, 65535).astype(np.uint16), encoding, stamp, frame_id)
    raise ImageFormatError(f"depth encoding {encoding!r} is not one of {', '.join(DEPTH_ENCODINGS)}")


def labels_message(labels: np.ndarray, stamp: float, frame_id: str) -> Any:
    """A ``32SC1`` ``sensor_msgs/Image`` of (H, W) category ids."""
    return _image(np.asarray(labels, np.int32).reshape(labels.shape[0], labels.shape[1]), "32SC1", stamp, frame_id)


def camera_info_message(intrinsics: Intrinsics, stamp: float, frame_id: str) -> Any:
    """A ``sensor_msgs/CameraInfo`` of pinhole ``intrinsics`` (no distortion)."""
    from sensor_msgs.msg import CameraInfo

    msg = CameraInfo()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_parts(stamp)
    msg.header.frame_id = frame_id
    msg.width, msg.height = int(intrinsics.width), int(intrinsics.height)
    msg.distortion_model = "plumb_bob"
    msg.d = [0.0] * 5
    fx, fy, cx, cy = (float(intrinsics.fx), float(intrinsics.fy), float(intrinsics.cx), float(intrinsics.cy))
    msg.k = [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg
