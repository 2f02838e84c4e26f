"""Settings of the built-in world's sensors and rules (defaults: habitat's ObjectNav HM3D config,
read from ``core.body``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from imaginenav.core.body import (
    AGENT_HEIGHT,
    AGENT_RADIUS,
    CAMERA_HEIGHT,
    FORWARD_STEP,
    HFOV_DEG,
    MAX_DEPTH,
    MAX_EPISODE_STEPS,
    MIN_DEPTH,
    SUCCESS_DISTANCE,
    TILT_ANGLE_DEG,
    TURN_ANGLE_DEG,
)


@dataclass
class SensorConfig:
    """The agent's cameras."""

    width: int = 256
    """Image width in pixels (habitat's HM3D config uses 640)."""
    height: int = 256
    """Image height in pixels (habitat's HM3D config uses 480)."""
    hfov_deg: float = HFOV_DEG
    """Horizontal field of view, degrees."""
    camera_height: float = CAMERA_HEIGHT
    """Camera height above the floor, metres."""
    min_depth: float = MIN_DEPTH
    """Depth sensor's near limit, metres; nearer values are clipped to it (as habitat)."""
    max_depth: float = MAX_DEPTH
    """Depth sensor's far limit, metres; farther values are clipped to it (as habitat)."""
    rig_headings_deg: tuple[float, ...] = (0.0,)
    """Heading of each camera of the rig relative to the body, CCW degrees; (0, 60, ..., 300) for the
    paper's six-view panorama. The first camera is the agent's main ``rgb``/``depth`` sensor."""

    @staticmethod
    def panorama_headings(n: int = 6) -> tuple[float, ...]:
        return tuple(360.0 * i / n for i in range(n))

    @property
    def rig_headings(self) -> tuple[float, ...]:
        return tuple(math.radians(h) for h in self.rig_headings_deg)


@dataclass
class SimConfig:
    """The agent's body and actions."""

    sensor: SensorConfig = field(default_factory=SensorConfig)
    forward_step: float = FORWARD_STEP
    """move_forward distance, metres."""
    turn_angle_deg: float = TURN_ANGLE_DEG
    """turn_left / turn_right angle, degrees."""
    tilt_angle_deg: float = TILT_ANGLE_DEG
    """look_up / look_down angle, degrees."""
    max_tilt_deg: float = 30.0
    """Largest camera pitch magnitude that look_up/look_down reach, degrees."""
    agent_radius: float = AGENT_RADIUS
    """Agent's cylinder radius, metres; the navigable grid is inflated by it."""
    agent_height: float = AGENT_HEIGHT
    """Agent's height for collisions, metres (habitat's ObjectNav agent is 0.88 m tall)."""
    allow_sliding: bool = False
    """habitat's ``sim.habitat_sim_v0.allow_sliding``; ObjectNav configs set it False."""
    max_steps: int = MAX_EPISODE_STEPS
    """Episode step limit (habitat's ``environment.max_episode_steps``)."""
    grid_cell: float = 0.05
    """Navigable grid cell size, metres."""
    success_distance: float = SUCCESS_DISTANCE
    """Success when STOP is called within this geodesic distance of a view point, metres."""
    view_point_radius: float = 1.0
    """View points lie within this horizontal distance of an object's footprint, metres."""
