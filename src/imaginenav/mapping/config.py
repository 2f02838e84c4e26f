"""The settings of occupancy-grid navigation, composed into the configs of those who map with it.

``MapGridConfig`` is the one grid config (the controller's, FBE's and the demonstrator's map);
``PathCostConfig`` how clearance to obstacles weighs on a path; ``SteeringConfig`` how a path is
driven with discrete actions. Callers give their own defaults where theirs differ (a field whose
default factory builds e.g. ``MapGridConfig(pixel_stride=4)``), and ``config_from`` lets a nested
config be given as a mapping of the fields to change (options from the command line or a file).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

from imaginenav.core.body import AGENT_RADIUS, FORWARD_STEP

__all__ = ["MapGridConfig", "PathCostConfig", "SteeringConfig", "config_from"]

T = TypeVar("T")


@dataclass
class MapGridConfig:
    """An occupancy grid built from depth: its cells, the body it plans for, what counts as an obstacle."""

    cell_size: float = 0.05
    """Grid cell side, metres."""
    agent_radius: float = AGENT_RADIUS
    """The agent's radius, metres; cells nearer an obstacle are impassable, its footprint is free."""
    obstacle_min_height: float = 0.10
    """Depth points higher than this above the floor are obstacles, metres."""
    obstacle_max_height: float = 1.0
    """Depth points higher than this (overhangs the 0.88 m agent passes under) are not obstacles, metres."""
    pixel_stride: int = 2
    """Use every n-th depth pixel along each axis (speed)."""
    collision_weight: int = 10_000
    """Hit sightings a collision adds to the cells it revealed (10,000: no number of free sightings
    outweighs them; a small number lets later views clear a misjudged bump)."""


@dataclass
class PathCostConfig:
    """How clearance to obstacles weighs on a path (see ``planning.path_cost``)."""

    clearance_margin: float = 0.07
    """Cells within agent_radius + this of an obstacle are passable at ``inflation_cost`` (squeeze only if needed)."""
    soft_clearance: float = 0.45
    """Below this distance to an obstacle (metres) a small extra cost keeps the path off walls."""
    inflation_cost: float = 30.0
    """Extra cost per metre inside the clearance margin."""
    soft_cost: float = 2.0
    """Largest extra cost per metre of the soft clearance (at its inner edge)."""


@dataclass
class SteeringConfig:
    """Driving along a path with discrete actions (see ``steering.steering_action``)."""

    reach_distance: float = 0.3
    """A goal counts as reached within this distance, metres."""
    lookahead: float = 0.5
    """The path point this far along the path is steered to, metres."""
    turn_threshold_deg: float = 15.0
    """Turn when the heading error to the lookahead point exceeds this, degrees (half the 30 degree turn)."""
    turn_hysteresis_deg: float = 10.0
    """Extra heading error needed to undo the previous turn, degrees (stops left-right dithering)."""
    forward_step: float = FORWARD_STEP
    """The env's move_forward distance, metres (to check the step ahead is clear)."""
    collision_min_motion: float = 0.05
    """A forward move that moved the agent less than this (metres) counts as a collision."""


def config_from(value: T | Mapping[str, Any], default: Callable[[], T]) -> T:
    """``value`` itself when it is a config; a mapping of field names: ``default()`` with those
    fields replaced (so a caller's own defaults stay for the fields not named)."""
    if isinstance(value, Mapping):
        return dataclasses.replace(default(), **value)  # type: ignore[type-var]
    return value
