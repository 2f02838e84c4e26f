"""Occupancy-grid navigation: the one home of mapping from depth, planning and driving on a grid.

The geometric point-goal controller (``controllers.geometric``), the frontier-exploration baseline
(``agents.fbe``) and the human-like demonstrator (``training.demonstrator``) all map and drive
with these pieces; where they differ on purpose (a collision's weight, the depth pixel stride, the
path costs, the order of a goal's checks) the difference is a parameter, not a copy.

- :mod:`~imaginenav.mapping.config`: ``MapGridConfig`` (cells, body radius, obstacle band, stride,
  collision weight), ``PathCostConfig`` and ``SteeringConfig``, composed into the callers' configs.
- :mod:`~imaginenav.mapping.grid`: ``OccupancyGrid``, hit and free-sighting counts on square cells
  of the episode frame, with its one point-to-cell index, windows and footprint/collision marking.
- :mod:`~imaginenav.mapping.evidence`: obstacle and seen-free points from depth, one camera or a rig.
- :mod:`~imaginenav.mapping.planning`: clearance, path costs, the 8-connected grid graph, Dijkstra
  and the paths it traces.
- :mod:`~imaginenav.mapping.costmap`: the same costs kept current a view at a time (recomputed around
  changed obstacles) and cheapest paths to a fixed goal region, searched again only when needed.
- :mod:`~imaginenav.mapping.steering`: bearing, lookahead, progress along a path, the turn-or-forward
  decision, the step probe (is the step ahead clear?) and the collision test (did it move me?).
- :mod:`~imaginenav.mapping.frontiers`: frontier clusters, frontier goals and their validity.

Conventions: points are (right, forward) metres in the episode frame (y up, floor at 0); a cell
``[row, col]`` has row along forward and column along right.

It may import ``imaginenav.core``, numpy and scipy only; never controllers, agents, world, envs or
anything above them.
"""

from __future__ import annotations

from imaginenav.mapping.config import (
    MapGridConfig,
    PathCostConfig,
    SteeringConfig,
    config_from,
)
from imaginenav.mapping.grid import OccupancyGrid, disk_points, occupied_cells

__all__ = [
    "MapGridConfig",
    "OccupancyGrid",
    "PathCostConfig",
    "SteeringConfig",
    "config_from",
    "disk_points",
    "occupied_cells",
]
