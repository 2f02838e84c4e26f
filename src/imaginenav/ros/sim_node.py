"""``imaginenav ros sim``: the built-in world as a ROS 2 robot.

It publishes what a robot's drivers would (colour, depth, camera_info, odometry; optionally the
oracle's category image), stamped with simulated time that it publishes on ``/clock`` at
``real_time_factor`` times the wall clock (nodes with ``use_sim_time`` follow it), and moves by
habitat's rules: a ``Twist`` is integrated over the time it is commanded, and when the base is
commanded to stop (a zero twist, or none for ``cmd_timeout``) the distance and angle it integrated
are snapped to habitat's discrete steps (``round(distance / 0.25)`` move_forward, ``round(angle /
30°)`` turns, taken through the env: no sliding, collisions count), so the episode's metrics stay
habitat's. While a motion runs, the odometry and the camera show the base part way (the forward
part only as far as the step would get before a wall). When the agent publishes its result, the sim
calls STOP (if the agent stopped) and publishes the episode's metrics.

The odometry frame (REP-105) has its origin at the episode's start, x along the start heading
(REP-103); see :mod:`imaginenav.ros.convert` for the axes.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections import deque
from typing import Any

import numpy as np

from imaginenav.core.geometry import heading_vectors, relative_pose, wrap_angle, yaw_from_quat
from imaginenav.core.types import Action
from imaginenav.ros import require_rclpy
from imaginenav.ros.convert import (
    camera_info_message,
    depth_message,
    labels_message,
    rep103_quaternion_from_yaw,
    rgb_message,
    stamp_parts,
)
from imaginenav.ros.options import RosSimOptions, camera_topics, declare_parameters

logger = logging.getLogger(__name__)

__all__ = ["RosSimNode", "run_sim_node", "snap_to_steps"]

_STILL = 1e-6
"""Twist components below this are zero."""


def snap_to_steps(distance: float, angle: float, forward_step: float, turn_angle_deg: float) -> list[Action]:
    """habitat's actions for an integrated motion: turns first (``round(angle / turn)``, CCW
    positive), then ``round(distance / step)`` move_forward (habitat has no backward step: a
    negative distance takes none)."""
    turns = int(round(angle / math.radians(turn_angle_deg)))
    forwards = max(0, int(round(distance / forward_step)))
    turn = Action.TURN_LEFT if turns > 0 else Action.TURN_RIGHT
    return [turn] * abs(turns) + [Action.MOVE_FORWARD] * forwards


class RosSimNode:
    """The sim node (see the module docstring). ``context``: an rclpy context; ``clock_driven``:
    advance time from a wall timer (False: only :meth:`advance` does, for tests that step it)."""

    def __init__(
        self, options: RosSimOptions, *, context: Any = None, node_name: str = "imaginenav_sim", clock_driven: bool = True
    ):
        require_rclpy()
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from rclpy.clock import Clock, ClockType
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from rosgraph_msgs.msg import Clock as ClockMsg
        from sensor_msgs.msg import CameraInfo, Image
        from std_msgs.msg import String

        from imaginenav.compose.config import sim_for
        from imaginenav.envs.builtin import BuiltinEnvConfig, BuiltinNavEnv

        self.node = Node(node_name, context=context)
        self.options = o = declare_parameters(self.node, options)
        if o.depth_encoding not in ("32FC1", "16UC1"):
            raise ValueError(f"depth_encoding {o.depth_encoding!r} is not 32FC1 or 16UC1")
        sim = sim_for(resolution=o.resolution, panorama="rig" if o.rig_cameras else "turn", max_steps=o.max_steps)
        if o.rig_cameras:
            if len(o.rig_cameras) != len(o.rig_headings_deg):
                raise ValueError(f"{len(o.rig_cameras)} rig cameras but {len(o.rig_headings_deg)} rig headings")
            sim.sensor.rig_headings_deg = tuple(float(h) for h in o.rig_headings_deg)
        self.env = BuiltinNavEnv(
            BuiltinEnvConfig(dataset_root=o.dataset, split=o.split, sim=sim, semantic=bool(o.category_topic))
        )
        episode = o.episode if o.episode is not None else str(self.env.episodes[0].episode_id)
        self.env.reset(episode_id=episode, goal=o.goal)
        spec = self.env.current_episode
        self._start_position = np.asarray(spec.start_position, float)
        self._start_yaw = yaw_from_quat(spec.start_rotation)
        self.goal = spec.object_category
        self._Odometry, self._ClockMsg, self._String = Odometry, ClockMsg, String
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        n = self.node
        self.clock_pub = n.create_publisher(ClockMsg, "/clock", reliable)
        self.camera_pubs = [
            (
                n.create_publisher(Image, rgb, qos_profile_sensor_data),
                n.create_publisher(Image, depth, qos_profile_sensor_data),
                n.create_publisher(CameraInfo, info, qos_profile_sensor_data),
                n.create_publisher(Image, category, qos_profile_sensor_data) if category else None,
            )
            for rgb, depth, info, category in camera_topics(o)
        ]
        """Each camera's (rgb, depth, camera_info, category or None) publishers, camera 0 first."""
        self.odom_pub = n.create_publisher(Odometry, o.odom_topic, qos_profile_sensor_data)
        self.goal_pub = n.create_publisher(String, o.goal_topic, latched)
        self.metrics_pub = n.create_publisher(String, o.metrics_topic, latched)
        n.create_subscription(Twist, o.cmd_vel_topic, self._on_twist, reliable)
        n.create_subscription(String, o.state_topic, self._on_state, reliable)
        n.create_subscription(String, o.result_topic, self._on_result, latched)
        self.time = 0.0
        """Simulated seconds."""
        self._ticks = 0
        self._twist = (0.0, 0.0)
        self._twist_time = 0.0
        self._moving = False
        self._distance = 0.0
        self._angle = 0.0
        self._goal_taken = not o.publish_goal
        self._render_cache: tuple[tuple[float, ...], list[Any]] | None = None
        self.metrics: dict[str, Any] | None = None
        """The episode's metrics, once the agent ended it (or the step limit did)."""
        self.paused: set[str] = set()
        """Streams not published (tests silence the camera: {'camera'}; {'odometry'})."""
        self.done = False
        self.frame_walls: deque[tuple[float, float]] = deque(maxlen=4096)
        """(stamp, wall time) of the camera frames published (the latency benchmark reads them)."""
        if clock_driven:
            wall = Clock(clock_type=ClockType.STEADY_TIME)
            n.create_timer(o.tick / max(o.real_time_factor, 1e-6), self.advance, clock=wall)
        logger.info("sim: episode %s in %s, find %s", spec.episode_id, spec.scene_id, self.goal)

    # ------------------------------------------------------------------ commands
    def _on_twist(self, msg: Any) -> None:
        linear, angular = float(msg.linear.x), float(msg.angular.z)
        self._twist, self._twist_time = (linear, angular), self.time
        if abs(linear) < _STILL and abs(angular) < _STILL:
            self._snap()
        elif not self.env.episode_over:
            self._moving = True

    def _on_state(self, msg: Any) -> None:
        try:
            state = json.loads(msg.data)
        except (TypeError, ValueError):
            return
        if isinstance(state, dict) and state.get("goal") == self.goal:
            self._goal_taken = True

    def _on_result(self, msg: Any) -> None:
        if self.metrics is not None:
            return
        try:
            result = json.loads(msg.data)
        except (TypeError, ValueError):
            result = {"status": str(msg.data)}
        self._snap()
        if result.get("status") == "stopped" and not self.env.episode_over:
            self.env.step(Action.STOP)
        self._publish_metrics(result)

    def _publish_metrics(self, result: dict[str, Any]) -> None:
        metrics: dict[str, Any] = {k: v for k, v in self.env.get_metrics().items() if isinstance(v, (int, float, str, bool))}
        metrics["agent_result"] = result
        self.metrics = metrics
        self.metrics_pub.publish(self._String(data=json.dumps(metrics)))
        logger.info(
            "episode %s: success=%s spl=%.3f steps=%s (%s)",
            metrics.get("episode_id"),
            bool(metrics.get("success")),
            float(metrics.get("spl", 0.0)),
            metrics.get("num_steps"),
            result.get("status"),
        )
        self.done = True

    def _snap(self) -> None:
        """End the running motion: its integrated distance and angle as habitat's steps."""
        if not self._moving:
            return
        actions = snap_to_steps(self._distance, self._angle, self.env.sim_config.forward_step, self.env.sim_config.turn_angle_deg)
        self._moving, self._distance, self._angle = False, 0.0, 0.0
        for action in actions:
            if self.env.episode_over:
                break
            self.env.step(action)
        if self.env.episode_over and self.metrics is None:
            self._publish_metrics({"status": "step_limit", "why": f"the sim's step limit ({self.env.max_steps})"})

    # ------------------------------------------------------------------ time
    def advance(self) -> None:
        """One tick: time, the twist integrated, odometry and camera at their rates, the goal."""
        o = self.options
        self.time += o.tick
        self._ticks += 1
        clock = self._ClockMsg()
        clock.clock.sec, clock.clock.nanosec = stamp_parts(self.time)
        self.clock_pub.publish(clock)
        if self._moving:
            if self.time - self._twist_time > o.cmd_timeout:
                self._snap()
            else:
                self._distance += self._twist[0] * o.tick
                self._angle += self._twist[1] * o.tick
        if self._every(o.odom_rate) and "odometry" not in self.paused:
            self._publish_odometry()
        if self._every(o.camera_rate) and "camera" not in self.paused:
            self._publish_camera()
        if not self._goal_taken and self._every(1.0):
            self.goal_pub.publish(self._String(data=self.goal))

    def _every(self, rate: float) -> bool:
        period = max(1, int(round(1.0 / (max(rate, 1e-6) * self.options.tick))))
        return self._ticks % period == 0

    def shown_pose(self) -> tuple[np.ndarray, float]:
        """World position and heading shown now: the discrete pose, plus a running motion's part
        (its angle; its distance only as far as the forward steps would get)."""
        state = self.env.agent_state
        position, yaw = np.asarray(state.position, float), float(state.yaw)
        if not self._moving:
            return position, yaw
        yaw = wrap_angle(yaw + self._angle)
        distance = max(0.0, self._distance)
        if distance > 0.0:
            step = self.env.sim_config.forward_step
            forward, _ = heading_vectors(yaw)
            reached, left = position, distance
            while left > 1e-9:
                move = min(step, left)
                nxt, _ = self.env.scene.grid.try_step(reached, reached + move * forward, allow_sliding=False)
                nxt = np.asarray(nxt, float)
                if np.linalg.norm(nxt - reached) < move - 1e-6:  # a wall: no further
                    reached = nxt
                    break
                reached, left = nxt, left - move
            position = reached
        return position, yaw

    def odometry_pose(self) -> tuple[float, float, float]:
        """``(x, y, yaw)`` in the odometry frame (REP-103, origin at the episode start)."""
        position, yaw = self.shown_pose()
        rel = relative_pose(self._start_position, self._start_yaw, position, yaw)
        return rel.dy, -rel.dx, rel.theta

    def _publish_odometry(self) -> None:
        x, y, yaw = self.odometry_pose()
        msg = self._Odometry()
        msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_parts(self.time)
        msg.header.frame_id = "odom"
        msg.child_frame_id = "base_link"
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
        q = rep103_quaternion_from_yaw(yaw)
        msg.pose.pose.orientation.x, msg.pose.pose.orientation.y, msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = q
        if self._moving:
            msg.twist.twist.linear.x, msg.twist.twist.angular.z = self._twist
        self.odom_pub.publish(msg)

    def _publish_camera(self) -> None:
        from imaginenav.core.geometry import camera_to_world

        position, yaw = self.shown_pose()
        key = (*np.round(position, 5).tolist(), round(yaw, 6))
        if self._render_cache is None or self._render_cache[0] != key:
            sensor = self.env.sim_config.sensor
            headings = list(self.env.camera_spec.rig_headings)
            poses = [camera_to_world(position, yaw + h, self.env.agent_state.pitch, sensor.camera_height) for h in headings]
            self._render_cache = (key, self.env.scene.renderer.render(poses, heading_offsets=headings))
        views = self._render_cache[1]
        o, stamp = self.options, self.time
        self.frame_walls.append((stamp, time.time()))
        for k, (view, (rgb_pub, depth_pub, info_pub, category_pub)) in enumerate(zip(views, self.camera_pubs)):
            frame = f"camera_{k}_color_optical_frame"
            rgb_pub.publish(rgb_message(view.rgb, stamp, frame))
            depth_pub.publish(depth_message(view.depth, stamp, frame, o.depth_encoding))
            info_pub.publish(camera_info_message(self.env.camera_spec.intrinsics, stamp, frame))
            if category_pub is not None and view.category is not None:
                category_pub.publish(labels_message(view.category, stamp, frame))

    def destroy(self) -> None:
        self.node.destroy_node()
        self.env.close()


def run_sim_node(options: RosSimOptions, ros_args: list[str]) -> int:
    """``imaginenav ros sim``: spin until ctrl-C (or the episode's end with ``exit_after_episode``)."""
    rclpy = require_rclpy()
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    rclpy.init(args=["imaginenav", "--ros-args", *ros_args] if ros_args else None)
    node = RosSimNode(options)
    executor = SingleThreadedExecutor()
    executor.add_node(node.node)
    try:
        while rclpy.ok() and not (node.done and node.options.exit_after_episode):
            executor.spin_once(timeout_sec=0.1)
        if node.metrics is not None:
            print(json.dumps(node.metrics))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy()
        rclpy.try_shutdown()
    return 0
