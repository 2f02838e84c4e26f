"""Message conversions against hand-computed values: both depth encodings, REP-103 axes to
habitat's, odometry to habitat's gps and compass, stamp pairing, goal text, and the motion rules.
The message fields are plain namespaces (these need no ROS); the builders' round trip needs the extra."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from imaginenav.core.types import Action
from imaginenav.ros.agent_node import goal_category
from imaginenav.ros.convert import (
    ImageFormatError,
    PlanarPose,
    StampPairer,
    gps_compass_from_odometry,
    habitat_from_rep103,
    image_to_depth,
    image_to_rgb,
    intrinsics_from_camera_info,
    rep103_from_habitat,
    rep103_quaternion_from_yaw,
    yaw_from_rep103_quaternion,
)
from imaginenav.ros.motion import Motion, MotionLimits, odometry_jump, stale_reason
from imaginenav.ros.sim_node import snap_to_steps


def image(array: np.ndarray, encoding: str, *, bigendian: bool = False, pad: int = 0) -> SimpleNamespace:
    """An Image message's fields over ``array`` (H, W[, C]); ``pad`` bytes at the end of each row."""
    raw = array.astype(array.dtype.newbyteorder(">" if bigendian else "<"))
    rows = raw.reshape(array.shape[0], -1).view(np.uint8)
    if pad:
        rows = np.concatenate([rows, np.full((rows.shape[0], pad), 7, np.uint8)], axis=1)
    return SimpleNamespace(
        height=array.shape[0],
        width=array.shape[1],
        encoding=encoding,
        is_bigendian=int(bigendian),
        step=rows.shape[1],
        data=rows.tobytes(),
    )


def test_depth_32fc1_is_metres_with_no_return_at_max_and_clipped() -> None:
    raw = np.array([[0.0, 1.5, np.nan], [7.0, 0.2, np.inf]], np.float32)
    depth = image_to_depth(image(raw, "32FC1"), min_depth=0.5, max_depth=5.0)
    assert depth.dtype == np.float32 and depth.shape == (2, 3)
    np.testing.assert_allclose(depth, [[5.0, 1.5, 5.0], [5.0, 0.5, 5.0]])


@pytest.mark.parametrize("bigendian", [False, True])
def test_depth_16uc1_is_millimetres(bigendian: bool) -> None:
    raw = np.array([[0, 1500, 250], [65535, 4999, 800]], np.uint16)
    depth = image_to_depth(image(raw, "16UC1", bigendian=bigendian, pad=2), min_depth=0.5, max_depth=5.0)
    np.testing.assert_allclose(depth, [[5.0, 1.5, 0.5], [5.0, 4.999, 0.8]], atol=1e-6)


def test_depth_of_another_encoding_is_refused_by_name() -> None:
    with pytest.raises(ImageFormatError, match="mono16"):
        image_to_depth(image(np.zeros((2, 2), np.uint16), "mono16"), 0.5, 5.0)


def test_colour_encodings_and_row_padding() -> None:
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    np.testing.assert_array_equal(image_to_rgb(image(rgb, "rgb8", pad=3)), rgb)
    np.testing.assert_array_equal(image_to_rgb(image(rgb[..., ::-1].copy(), "bgr8")), rgb)
    rgba = np.concatenate([rgb, np.full((2, 3, 1), 255, np.uint8)], axis=2)
    np.testing.assert_array_equal(image_to_rgb(image(rgba, "rgba8")), rgb)


def test_camera_info_k_gives_the_intrinsics() -> None:
    info = SimpleNamespace(width=640, height=480, k=[600.0, 0, 320.5, 0, 601.0, 240.5, 0, 0, 1])
    intr = intrinsics_from_camera_info(info)
    assert (intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy) == (640, 480, 600.0, 601.0, 320.5, 240.5)


def test_rep103_axes_in_habitat() -> None:
    # REP-103 forward (+x) is habitat's -z (an agent at identity faces -z), left (+y) is -x, up (+z) is +y.
    np.testing.assert_allclose(habitat_from_rep103((1, 0, 0)), (0, 0, -1))
    np.testing.assert_allclose(habitat_from_rep103((0, 1, 0)), (-1, 0, 0))
    np.testing.assert_allclose(habitat_from_rep103((0, 0, 1)), (0, 1, 0))
    np.testing.assert_allclose(rep103_from_habitat(habitat_from_rep103((0.3, -1.2, 2.0))), (0.3, -1.2, 2.0))
    # A proper rotation (no mirror): the axes' images are right-handed.
    m = np.stack([habitat_from_rep103(e) for e in np.eye(3)], axis=1)
    assert np.linalg.det(m) == pytest.approx(1.0)


def test_yaw_of_a_rotation_about_z() -> None:
    x, y, z, w = rep103_quaternion_from_yaw(math.radians(30))
    assert (x, y, z, w) == pytest.approx((0.0, 0.0, 0.258819, 0.965926), abs=1e-6)
    assert yaw_from_rep103_quaternion(SimpleNamespace(x=x, y=y, z=z, w=w)) == pytest.approx(math.radians(30))
    # A rotation by 200° reads as -160° (habitat's compass range).
    q = rep103_quaternion_from_yaw(math.radians(200))
    assert yaw_from_rep103_quaternion(SimpleNamespace(x=q[0], y=q[1], z=q[2], w=q[3])) == pytest.approx(math.radians(-160))


@pytest.mark.parametrize(
    "now, gps, compass_deg",
    [
        # The start faces +y in the odometry frame (yaw 90°); its right is +x.
        (PlanarPose(1.0, 4.0, math.pi / 2), (2.0, 0.0), 0.0),  # 2 m forward
        (PlanarPose(2.0, 2.0, math.pi / 2), (0.0, 1.0), 0.0),  # 1 m to the right
        (PlanarPose(0.0, 1.0, math.pi), (-1.0, -1.0), 90.0),  # back-left, turned left 90°
        (PlanarPose(1.0, 2.0, 0.0), (0.0, 0.0), -90.0),  # turned right 90° in place
    ],
)
def test_odometry_to_habitat_gps_and_compass(now: PlanarPose, gps: tuple[float, float], compass_deg: float) -> None:
    start = PlanarPose(1.0, 2.0, math.pi / 2)
    got_gps, got_compass = gps_compass_from_odometry(start, now)
    assert got_gps.dtype == np.float32
    np.testing.assert_allclose(got_gps, gps, atol=1e-6)  # habitat's [forward, right]
    assert math.degrees(got_compass) == pytest.approx(compass_deg, abs=1e-6)  # CCW positive


def test_rgb_and_depth_are_paired_by_stamp_within_the_tolerance() -> None:
    def msg(t: float) -> SimpleNamespace:
        return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=int(t), nanosec=int(round((t % 1) * 1e9)))))

    pairer = StampPairer(tolerance=0.02)
    assert pairer.newest() is None
    for t in (1.0, 1.1, 1.2):
        pairer.add_rgb(msg(t))
    pairer.add_depth(msg(1.01))
    pairer.add_depth(msg(1.15))  # 0.05 from either: no pair
    stamp, _, depth = pairer.newest()
    assert stamp == pytest.approx(1.0) and depth.header.stamp.nanosec == 10_000_000
    pairer.add_depth(msg(1.195))
    assert pairer.newest()[0] == pytest.approx(1.2)


def test_goal_text() -> None:
    table = {"toilet": 1, "tv_monitor": 2}
    assert goal_category("toilet", table) == "toilet"
    assert goal_category("Find a toilet.", table) == "toilet"
    assert goal_category("find the TV monitor", table) == "tv_monitor"
    assert goal_category("look for a red mug", table) == "red mug"  # open vocabulary


def test_integrated_motion_snaps_to_habitat_steps() -> None:
    turn = math.radians(30)
    assert snap_to_steps(0.25, 0.0, 0.25, 30) == [Action.MOVE_FORWARD]
    assert snap_to_steps(0.30, turn * 1.02, 0.25, 30) == [Action.TURN_LEFT, Action.MOVE_FORWARD]
    assert snap_to_steps(0.0, -turn * 2.1, 0.25, 30) == [Action.TURN_RIGHT, Action.TURN_RIGHT]
    assert snap_to_steps(0.12, 0.2, 0.25, 30) == []  # less than half a step
    assert snap_to_steps(-0.5, 0.0, 0.25, 30) == []  # habitat has no backward step


def drive(motion: Motion, pose: PlanarPose, *, moves: bool = True, dt: float = 0.05) -> tuple[PlanarPose, list[float]]:
    """Run ``motion`` against a base that does what it was told one tick late; its commanded speeds."""
    t, speeds, command = motion.start_time, [], (0.0, 0.0)
    for _ in range(2000):
        if moves:  # the last command, applied over the tick
            yaw = pose.yaw + command[1] * dt
            pose = PlanarPose(pose.x + command[0] * dt * math.cos(pose.yaw), pose.y + command[0] * dt * math.sin(pose.yaw), yaw)
        t += dt
        command = motion.command(pose, t)
        if motion.status != "running":
            break
        speeds.append(command[0] if motion.linear else command[1])
    return pose, speeds


def test_forward_motion_reaches_the_step_within_the_limits() -> None:
    limits = MotionLimits(max_linear_speed=0.3, max_linear_accel=0.6)
    start = PlanarPose(0.0, 0.0, math.pi / 4)
    motion = Motion(Action.MOVE_FORWARD, start, 10.0, limits, 0.25, 30.0)
    end, speeds = drive(motion, start)
    assert motion.status == "reached"
    assert math.hypot(end.x, end.y) == pytest.approx(0.25, abs=limits.distance_tolerance + 0.3 * 0.05)
    assert max(speeds) <= limits.max_linear_speed + 1e-9
    assert max(np.diff([0.0, *speeds])) <= limits.max_linear_accel * 0.05 + limits.min_linear_speed + 1e-9


def test_turn_right_is_clockwise() -> None:
    start = PlanarPose(0.0, 0.0, 0.0)
    motion = Motion(Action.TURN_RIGHT, start, 0.0, MotionLimits(), 0.25, 30.0)
    end, speeds = drive(motion, start)
    assert motion.status == "reached" and all(s < 0 for s in speeds)
    assert math.degrees(end.yaw) == pytest.approx(-30.0, abs=2.5)


def test_a_blocked_base_gives_up_after_commanding_a_little_more_than_the_step() -> None:
    start = PlanarPose(0.0, 0.0, 0.0)
    limits = MotionLimits()
    motion = Motion(Action.MOVE_FORWARD, start, 0.0, limits, 0.25, 30.0)
    drive(motion, start, moves=False)
    assert motion.status == "blocked"
    # The sim snaps what was commanded: round(1.2 steps) is one step, as habitat counts a collided step.
    assert round(motion.commanded / 0.25) == 1


def test_odometry_jumps_and_stale_data() -> None:
    a = PlanarPose(0.0, 0.0, 0.0)
    assert odometry_jump(a, PlanarPose(0.05, 0.0, 0.1), 0.5, 45) is None
    assert "0.80 m" in odometry_jump(a, PlanarPose(0.8, 0.0, 0.0), 0.5, 45)
    assert "90°" in odometry_jump(a, PlanarPose(0.0, 0.0, math.pi / 2), 0.5, 45)
    assert stale_reason(10.0, {"camera": 9.5, "odometry": 9.9}, 1.0) is None
    assert stale_reason(10.0, {"camera": 8.0, "odometry": 9.9}, 1.0) == "camera is 2.00 s old (timeout 1.00 s)"
    assert stale_reason(10.0, {"camera": None}, 1.0) == "no camera received yet"


def test_without_rclpy_the_commands_name_the_install(monkeypatch, capsys) -> None:
    import sys

    from imaginenav.cli import main
    from imaginenav.ros import RosMissingError, require_rclpy

    monkeypatch.setitem(sys.modules, "rclpy", None)  # import rclpy fails as when the extra is missing
    with pytest.raises(RosMissingError, match=r"pip install imaginenav\[ros\]"):
        require_rclpy()
    assert main(["ros", "sim", "--dataset", "nowhere"]) == 2
    assert "pip install imaginenav[ros]" in capsys.readouterr().err
