"""Driving on a grid with discrete actions: bearing, lookahead, progress along a path, the turn-or-
forward decision, the step probe (is the step ahead clear?) and the collision test (did it move me?).

Headings are radians, counter-clockwise (left) positive, 0 facing forward (habitat's compass).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from imaginenav.core.geometry import RelativePose, relative_pose_to_goal
from imaginenav.core.types import Action
from imaginenav.mapping.config import SteeringConfig
from imaginenav.mapping.grid import OccupancyGrid

__all__ = [
    "advance_on_path",
    "bearing_to",
    "collision_points",
    "forward_probe",
    "forward_step_blocked",
    "lookahead_point",
    "probe_is_clear",
    "steer_on_path",
    "steering_action",
    "step_is_clear",
    "turn_toward",
    "undoes_turn",
]


def bearing_to(pose: RelativePose, point_xy: np.ndarray) -> float:
    """Direction of an episode-frame (right, forward) point from the agent, radians CCW positive."""
    rel = relative_pose_to_goal(pose, RelativePose(float(point_xy[0]), float(point_xy[1]), 0.0))
    return math.atan2(-rel.dx, rel.dy)


def lookahead_point(path: np.ndarray, lookahead: float) -> np.ndarray:
    """The point of a (K, 2) path ``lookahead`` metres along it (its last point when shorter)."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    return path[min(int(np.searchsorted(arc, lookahead)), len(path) - 1)]


def advance_on_path(path: np.ndarray, progress: int, position: np.ndarray) -> tuple[int, np.ndarray]:
    """The new progress along a (K, 2) path (the index of its point nearest ``position`` from ``progress``
    on, never going back) and the path still ahead, starting at ``position``."""
    progress += int(np.argmin(np.linalg.norm(path[progress:] - position, axis=1)))
    rest = np.vstack([position, path[progress + 1 :]]) if progress + 1 < len(path) else np.vstack([position, path[-1]])
    return progress, rest


def turn_toward(bearing: float) -> Action:
    """The turn toward a point at ``bearing``: left when it is to the left, else right."""
    return Action.TURN_LEFT if bearing > 0 else Action.TURN_RIGHT


def undoes_turn(turn: int, last_action: int | None) -> bool:
    """Whether ``turn`` reverses the last action (a left after a right or a right after a left)."""
    return {turn, last_action} == {Action.TURN_LEFT, Action.TURN_RIGHT}


def steering_action(
    bearing: float, last_action: int | None, config: SteeringConfig, forward_is_clear: Callable[[], bool]
) -> Action:
    """The action toward a point at ``bearing`` (radians, CCW positive): turn toward it when off by more
    than ``turn_threshold_deg`` (plus ``turn_hysteresis_deg`` to undo the last turn), else move forward
    if ``forward_is_clear()``, else turn toward the path's side."""
    turn = turn_toward(bearing)
    threshold = config.turn_threshold_deg
    if undoes_turn(turn, last_action):
        # Undoing the last turn needs a clearer case: no dithering on the 15 degree boundary.
        threshold += config.turn_hysteresis_deg
    if abs(bearing) > math.radians(threshold):
        return turn
    if forward_is_clear():
        return Action.MOVE_FORWARD
    # The step ahead is blocked although the path points there: turn toward the path's side.
    return Action.TURN_LEFT if bearing >= 0 else Action.TURN_RIGHT


def steer_on_path(
    pose: RelativePose,
    path: np.ndarray,
    last_action: int | None,
    config: SteeringConfig,
    forward_is_clear: Callable[[], bool],
) -> Action:
    """``steering_action`` toward the point ``config.lookahead`` along a (K, 2) path that starts at the agent."""
    bearing = bearing_to(pose, lookahead_point(path, config.lookahead))
    return steering_action(bearing, last_action, config, forward_is_clear)


# -- the step probe and collisions -------------------------------------------------------------


def forward_probe(position: np.ndarray, heading: float, *, cell_size: float, step: float, samples: int = 6) -> np.ndarray:
    """(samples + 1, 2) points: the agent's position, then ``samples`` from one cell to ``step``
    metres along its heading (the next forward step; see ``step_is_clear``)."""
    forward = np.array([-math.sin(heading), math.cos(heading)])
    points = position + forward * np.linspace(cell_size, step, samples)[:, None]
    return np.vstack([position, points])


def step_is_clear(probe_clearance: np.ndarray, agent_radius: float) -> bool:
    """Whether a forward step is safe, from the clearance at the ``forward_probe`` points: clear of
    obstacles, or (wedged near one already) not getting any nearer to it."""
    here, ahead = probe_clearance[0], probe_clearance[1:]
    return bool((ahead >= min(agent_radius, here - 1e-6)).all())


def probe_is_clear(
    grid: OccupancyGrid, probe: np.ndarray, clearance: np.ndarray, offset: np.ndarray, agent_radius: float
) -> bool:
    """``step_is_clear`` at the probe points in a window of ``grid`` (``clearance``, first cell
    ``offset``); True when a point lies outside it (unknown there, treated as free)."""
    row, col, ok = grid.window_index(probe, offset, clearance.shape)
    if not ok.all():
        return True
    return step_is_clear(clearance[row, col], agent_radius)


def forward_step_blocked(
    last_action: int | None, last_position: np.ndarray | None, position: np.ndarray, min_motion: float
) -> bool | None:
    """Whether the last action, a forward move, left the agent less than ``min_motion`` metres from
    where it was (a collision: habitat does not slide); None when there is no forward move to judge."""
    if last_action != Action.MOVE_FORWARD or last_position is None:
        return None
    return bool(np.linalg.norm(position - last_position) < min_motion)


def collision_points(
    position: np.ndarray,
    heading: float,
    *,
    agent_radius: float,
    cell_size: float,
    gap_cells: float = 1.0,
    width_fraction: float = 1.0,
    count: int = 9,
) -> np.ndarray:
    """(count, 2) points on a line across the agent's heading, ``gap_cells`` cells ahead of its front
    and ``width_fraction`` of its width wide: where a blocked forward move hit."""
    forward = np.array([-math.sin(heading), math.cos(heading)])  # (right, forward) components
    right = np.array([math.cos(heading), math.sin(heading)])
    ahead = position + forward * (agent_radius + cell_size * gap_cells)
    half = width_fraction * agent_radius
    lateral = np.linspace(-half, half, count)[:, None] * right
    return ahead + lateral
