"""One discrete action as an odometry-checked motion, and the checks that stop the base.

habitat's actions are steps (``move_forward`` 0.25 m, turns of 30°); a robot moves continuously. A
:class:`Motion` drives one action: it reads the odometry each control tick, measures the progress
along the action (the displacement along the heading it started with, or the heading change), and
commands a velocity under the limits (a trapezoidal profile: accelerate, cruise, brake so as to stop
at the goal), until the progress is within the tolerance of the step, or a time limit passes (a
blocked base). No rclpy: the nodes give it poses and times (seconds of the node's clock, which is
simulated time under ``use_sim_time``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from imaginenav.core.geometry import wrap_angle
from imaginenav.core.types import Action
from imaginenav.ros.convert import PlanarPose

__all__ = ["MotionLimits", "Motion", "odometry_jump", "stale_reason"]


@dataclass
class MotionLimits:
    """Velocity and acceleration limits and tolerances of the discrete motions."""

    max_linear_speed: float = 0.25
    """m/s."""
    max_angular_speed: float = 0.8
    """rad/s."""
    max_linear_accel: float = 0.5
    """m/s²."""
    max_angular_accel: float = 2.0
    """rad/s²."""
    min_linear_speed: float = 0.03
    """m/s commanded near the goal, so that the base does not creep forever."""
    min_angular_speed: float = 0.1
    """rad/s commanded near the goal."""
    distance_tolerance: float = 0.01
    """A forward step is done within this many metres of its length."""
    angle_tolerance_deg: float = 1.0
    """A turn is done within this many degrees of its angle."""
    blocked_ratio: float = 1.2
    """A motion that has commanded this many times its step (speed × time) without odometry showing the step is given up (a blocked base)."""
    timeout_factor: float = 2.0
    """A motion taking longer than this many times its nominal duration (plus 1 s) is given up (a blocked base)."""


class Motion:
    """Drives one discrete action (``MOVE_FORWARD`` or a turn) from odometry; see the module docstring."""

    def __init__(
        self, action: int, start: PlanarPose, start_time: float, limits: MotionLimits, forward_step: float, turn_angle_deg: float
    ) -> None:
        self.action = Action(int(action))
        if self.action not in (Action.MOVE_FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT):
            raise ValueError(f"{self.action.name} is not a base motion")
        self.start = start
        self.start_time = float(start_time)
        self.limits = limits
        self.linear = self.action == Action.MOVE_FORWARD
        sign = -1.0 if self.action == Action.TURN_RIGHT else 1.0
        self.goal = float(forward_step) if self.linear else sign * math.radians(turn_angle_deg)
        self.status = "running"
        """'running', 'reached', 'blocked' or 'timed_out'."""
        self.commanded = 0.0
        """Metres or radians commanded so far (speed × time)."""
        self._speed = 0.0
        self._last_time = self.start_time
        vmax = limits.max_linear_speed if self.linear else limits.max_angular_speed
        amax = limits.max_linear_accel if self.linear else limits.max_angular_accel
        nominal = abs(self.goal) / vmax + vmax / amax
        self.deadline = self.start_time + limits.timeout_factor * nominal + 1.0

    def progress(self, pose: PlanarPose) -> float:
        """Metres along the start heading (forward), or radians turned (signed, CCW positive)."""
        if self.linear:
            dx, dy = pose.x - self.start.x, pose.y - self.start.y
            return dx * math.cos(self.start.yaw) + dy * math.sin(self.start.yaw)
        return wrap_angle(pose.yaw - self.start.yaw)

    def command(self, pose: PlanarPose, now: float) -> tuple[float, float]:
        """``(linear m/s, angular rad/s)`` to command now; ``(0, 0)`` once done (see :attr:`status`)."""
        if self.status != "running":
            return 0.0, 0.0
        lim = self.limits
        sign = 1.0 if self.goal >= 0 else -1.0
        remaining = abs(self.goal) - sign * self.progress(pose)
        tolerance = lim.distance_tolerance if self.linear else math.radians(lim.angle_tolerance_deg)
        if remaining <= tolerance:
            self.status = "reached"
            return 0.0, 0.0
        if now > self.deadline:
            self.status = "timed_out"
            return 0.0, 0.0
        vmax, amax, vmin = (
            (lim.max_linear_speed, lim.max_linear_accel, lim.min_linear_speed)
            if self.linear
            else (lim.max_angular_speed, lim.max_angular_accel, lim.min_angular_speed)
        )
        dt = max(0.0, now - self._last_time)
        self._last_time = now
        self.commanded += self._speed * dt  # what the last command asked for since then
        if self.commanded >= lim.blocked_ratio * abs(self.goal):
            self.status = "blocked"
            return 0.0, 0.0
        braking = math.sqrt(2.0 * amax * max(0.0, remaining))  # the speed from which the base stops at the goal
        speed = min(vmax, braking, self._speed + amax * dt if dt > 0 else max(self._speed, vmin))
        speed = max(speed, min(vmin, vmax))
        self._speed = speed
        return (sign * speed, 0.0) if self.linear else (0.0, sign * speed)


def odometry_jump(before: PlanarPose, after: PlanarPose, max_distance: float, max_angle_deg: float) -> str | None:
    """Why two consecutive odometry poses are a jump (farther apart than a base moves between two
    messages), or None."""
    distance = math.hypot(after.x - before.x, after.y - before.y)
    angle = abs(math.degrees(wrap_angle(after.yaw - before.yaw)))
    if distance > max_distance:
        return f"odometry jumped {distance:.2f} m between two messages (limit {max_distance:.2f} m)"
    if angle > max_angle_deg:
        return f"odometry jumped {angle:.0f}° between two messages (limit {max_angle_deg:.0f}°)"
    return None


def stale_reason(now: float, last_seen: dict[str, float | None], timeout: float) -> str | None:
    """Why the sensor data are too old to command on (the first source silent for more than
    ``timeout`` seconds, or never heard), or None. ``last_seen``: source name -> when its last
    message arrived (node clock seconds), None if never."""
    for name, seen in last_seen.items():
        if seen is None:
            return f"no {name} received yet"
        age = now - seen
        if age > timeout:
            return f"{name} is {age:.2f} s old (timeout {timeout:.2f} s)"
    return None
