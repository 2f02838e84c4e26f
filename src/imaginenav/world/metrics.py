"""ObjectNav metrics, as habitat-lab computes them (``habitat/tasks/nav/nav.py``).

* ``distance_to_goal``: habitat's ``DistanceToGoal`` with ``distance_to: VIEW_POINTS`` — the geodesic
  distance from the agent to the nearest view point of any goal object.
* ``success``: habitat's ``Success`` — STOP called with that distance within ``success_distance``
  (0.1 m in the ObjectNav configs). habitat tests ``distance < success_distance``; this project's
  convention (DESIGN.md) is ``<=``; the two differ only exactly on the boundary.
* ``spl``: Success weighted by Path Length, ``S * l / max(p, l)`` with ``l`` the shortest path length
  at the start and ``p`` the length of the path taken (Anderson et al. 2018, "On Evaluation of
  Embodied Navigation Agents", arXiv:1807.06757; habitat's ``SPL``).
* ``soft_spl``: habitat's ``SoftSPL``: ``max(0, 1 - d / d0) * l / max(p, l)`` with ``d`` the final and
  ``d0`` the starting distance to the goal (success replaced by progress).

The path length ``p`` is, as in habitat, the sum of the euclidean distances between the agent's
successive positions.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from imaginenav.core.body import SUCCESS_DISTANCE

__all__ = ["distance_to_goal", "success", "spl", "soft_spl", "path_length", "episode_metrics"]


def distance_to_goal(position, grid, view_points=None, *, field: np.ndarray | None = None) -> float:
    """Geodesic distance (m) from ``position`` to the nearest of ``view_points`` ((K, 3) positions) on
    ``grid`` (a ``NavGrid``); pass ``field`` (``grid.distance_field(view_points)``) to reuse one.
    ``inf`` when no view point is reachable."""
    if field is None:
        if view_points is None:
            raise ValueError("distance_to_goal needs view_points or a precomputed field")
        points = np.asarray(view_points, dtype=float).reshape(-1, 3)
        if len(points) == 0:
            return math.inf
        field = grid.distance_field(points)
    return float(grid.field_value(field, position))


def success(called_stop: bool, distance_to_goal: float, success_distance: float = SUCCESS_DISTANCE) -> float:
    """1.0 when STOP was called within ``success_distance`` (m) of the goal, else 0.0."""
    return 1.0 if bool(called_stop) and float(distance_to_goal) <= success_distance else 0.0


def _path_ratio(shortest_path_length: float, path_length: float) -> float:
    shortest, taken = float(shortest_path_length), float(path_length)
    if shortest < 0 or taken < 0 or not math.isfinite(shortest):
        raise ValueError(f"path lengths must be finite and non-negative, got shortest={shortest}, taken={taken}")
    denom = max(taken, shortest)
    return 1.0 if denom == 0.0 else shortest / denom


def spl(success: float, shortest_path_length: float, path_length: float) -> float:
    """Success weighted by (normalised inverse) Path Length, ``S * l / max(p, l)`` (Anderson et al. 2018)."""
    return float(success) * _path_ratio(shortest_path_length, path_length)


def soft_spl(distance_to_goal: float, start_distance: float, shortest_path_length: float, path_length: float) -> float:
    """habitat's SoftSPL, ``max(0, 1 - d / d0) * l / max(p, l)``."""
    d, d0 = float(distance_to_goal), float(start_distance)
    if d0 > 0.0:
        soft_success = max(0.0, 1.0 - d / d0)
    else:
        soft_success = 1.0 if d <= 0.0 else 0.0
    return soft_success * _path_ratio(shortest_path_length, path_length)


def path_length(positions: Sequence[Sequence[float]]) -> float:
    """Sum of the euclidean distances between successive positions (habitat's agent episode distance)."""
    p = np.asarray(positions, dtype=float).reshape(-1, 3)
    if len(p) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def episode_metrics(record: Mapping[str, Any]) -> dict[str, float]:
    """All metrics of one episode from a plain record:

    ``positions`` ((T, 3) agent positions, the start first), ``called_stop``, ``start_distance``
    (geodesic distance to the goal at the start, ``d0``), ``final_distance`` (at the end, ``d``),
    optionally ``shortest_path_length`` (``l``; default ``start_distance``, as habitat's SPL takes the
    start distance) and ``success_distance`` (default 0.1).
    Returns ``distance_to_goal, success, spl, soft_spl, path_length, shortest_path_length``.
    """
    for key in ("positions", "called_stop", "start_distance", "final_distance"):
        if key not in record:
            raise KeyError(f"episode record lacks {key!r} (has: {', '.join(sorted(record))})")
    d0 = float(record["start_distance"])
    d = float(record["final_distance"])
    shortest = float(record.get("shortest_path_length", record.get("geodesic_distance", d0)))
    taken = path_length(record["positions"])
    s = success(record["called_stop"], d, float(record.get("success_distance", 0.1)))
    return {
        "distance_to_goal": d,
        "success": s,
        "spl": spl(s, shortest, taken),
        "soft_spl": soft_spl(d, d0, shortest, taken),
        "path_length": taken,
        "shortest_path_length": shortest,
    }
