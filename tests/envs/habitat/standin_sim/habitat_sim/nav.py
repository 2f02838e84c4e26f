"""``habitat_sim.nav``: the stand-in's navmesh classes (defined in the package's ``__init__``)."""

from habitat_sim import MultiGoalShortestPath, NavMeshSettings, PathFinder, ShortestPath

__all__ = ["MultiGoalShortestPath", "NavMeshSettings", "PathFinder", "ShortestPath"]
