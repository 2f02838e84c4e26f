"""The habitat ObjectNav agent's body and sensors, stated once.

Values of habitat-lab's ``config/benchmark/nav/objectnav/objectnav_hm3d.yaml`` (habitat 3.0): every
config default in the package that means one of these reads it from here.
"""

from __future__ import annotations

__all__ = [
    "AGENT_RADIUS",
    "AGENT_HEIGHT",
    "CAMERA_HEIGHT",
    "HFOV_DEG",
    "MIN_DEPTH",
    "MAX_DEPTH",
    "FORWARD_STEP",
    "TURN_ANGLE_DEG",
    "TILT_ANGLE_DEG",
    "MAX_EPISODE_STEPS",
    "SUCCESS_DISTANCE",
]

AGENT_RADIUS = 0.18
"""The agent's cylinder radius, metres."""
AGENT_HEIGHT = 0.88
"""The agent's height for collisions, metres."""
CAMERA_HEIGHT = 0.88
"""Camera height above the floor, metres."""
HFOV_DEG = 79.0
"""Horizontal field of view of the RGB-D cameras, degrees."""
MIN_DEPTH = 0.5
"""Depth sensor's near limit, metres."""
MAX_DEPTH = 5.0
"""Depth sensor's far limit, metres."""
FORWARD_STEP = 0.25
"""``move_forward`` distance, metres."""
TURN_ANGLE_DEG = 30.0
"""``turn_left`` / ``turn_right`` angle, degrees."""
TILT_ANGLE_DEG = 30.0
"""``look_up`` / ``look_down`` angle, degrees."""
MAX_EPISODE_STEPS = 500
"""``environment.max_episode_steps``."""
SUCCESS_DISTANCE = 0.1
"""Success: STOP within this geodesic distance of a goal view point, metres."""
