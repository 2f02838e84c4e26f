"""Area seen along a trajectory: habitat's fog-of-war rule, on the built-in world's nav grid.

habitat-lab's ``TopDownMap`` measure reveals its fog of war from the agent's pose each step: map
cells within ``visibility_dist`` (5.0 m) and a ``fov`` (90°) cone around the heading, in line of
sight over the navigable map (``FogOfWarConfig`` in habitat-lab's
``habitat/config/default_structured_configs.py``; ``habitat/utils/visualizations/fog_of_war.py``).
:func:`seen_area_m2` applies the same rule, with the same defaults, to the built-in world's nav
grid: the navigable cells of a :data:`COVERAGE_CELL_M` lattice within range and cone, whose centre
a straight line from the agent reaches without crossing a non-navigable fine cell (on Habitat, the
same over habitat's own top-down map). It is a property
of the trajectory (the forward camera's cone, whatever the agent read), so that it compares every
method alike, FBE and random included.

Imports numpy and the world's raster helpers only.
"""

from __future__ import annotations

import math

import numpy as np

from imaginenav.world.raster import rays_clear

__all__ = ["FOG_OF_WAR_FOV_DEG", "FOG_OF_WAR_VISIBILITY_M", "COVERAGE_CELL_M", "seen_area_m2"]

FOG_OF_WAR_FOV_DEG = 90.0
"""Cone of the revealed area, degrees (habitat-lab ``FogOfWarConfig.fov``)."""
FOG_OF_WAR_VISIBILITY_M = 5.0
"""Reach of the revealed area, metres (habitat-lab ``FogOfWarConfig.visibility_dist``)."""
COVERAGE_CELL_M = 0.25
"""Side of the lattice the area is counted on (m): coarse enough to stay cheap, fine next to
rooms of several metres."""


def seen_area_m2(
    navigable: np.ndarray,
    origin: tuple[float, float],
    cell: float,
    positions: np.ndarray,
    yaws: np.ndarray,
    *,
    fov_deg: float = FOG_OF_WAR_FOV_DEG,
    visibility_m: float = FOG_OF_WAR_VISIBILITY_M,
    cell_m: float = COVERAGE_CELL_M,
) -> float:
    """Navigable floor area (m²) revealed from the poses ``positions`` ((N, 3) world) with headings
    ``yaws`` ((N,) radians, habitat's: 0 faces −z, counter-clockwise positive); see the module
    docstring. The floor is ``navigable`` ((H, W), rows along z and columns along x, cell (0, 0)
    starting at world (x, z) ``origin``, cells ``cell`` m wide: a ``NavGrid``'s or an env's
    ``TopDownMap``). Each distinct pose is looked from once, and only cells not yet seen are tested."""
    positions = np.asarray(positions, float).reshape(-1, 3)
    yaws = np.asarray(yaws, float).reshape(-1)
    if len(positions) != len(yaws):
        raise ValueError(f"seen_area_m2: {len(positions)} positions against {len(yaws)} headings")
    navigable = np.asarray(navigable, bool)
    ox, oz = float(origin[0]), float(origin[1])
    stride = max(1, int(round(cell_m / cell)))
    rows = np.arange(stride // 2, navigable.shape[0], stride)
    cols = np.arange(stride // 2, navigable.shape[1], stride)
    lattice = np.stack(np.meshgrid(rows, cols, indexing="ij"), axis=-1).reshape(-1, 2)
    lattice = lattice[navigable[lattice[:, 0], lattice[:, 1]]]
    if len(lattice) == 0 or len(positions) == 0:
        return 0.0
    centres = np.column_stack([ox + (lattice[:, 1] + 0.5) * cell, oz + (lattice[:, 0] + 0.5) * cell])  # world (x, z)
    seen = np.zeros(len(lattice), bool)
    blocked = ~navigable
    half_fov = math.radians(fov_deg) / 2.0
    # Distinct poses only (turning in place and collisions repeat them), to the cm and the degree.
    keys = np.column_stack([np.round(positions[:, [0, 2]] * 100), np.round(np.degrees(yaws))])
    _, first = np.unique(keys, axis=0, return_index=True)
    for k in np.sort(first):
        here = positions[k, [0, 2]]
        offset = centres - here
        distance = np.hypot(offset[:, 0], offset[:, 1])
        # Bearing of each cell against the heading: forward is (-sin yaw, -cos yaw) in (x, z).
        forward = np.array([-math.sin(yaws[k]), -math.cos(yaws[k])])
        right = np.array([math.cos(yaws[k]), -math.sin(yaws[k])])
        bearing = np.arctan2(offset @ right, offset @ forward)
        candidate = ~seen & (distance <= visibility_m) & (np.abs(bearing) <= half_fov)
        if not candidate.any():
            continue
        targets = lattice[candidate] + 0.5
        start = np.array([(here[1] - oz) / cell, (here[0] - ox) / cell])  # continuous (row, col)
        clear = rays_clear(blocked, np.repeat(start[None], len(targets), axis=0), targets, step=0.5)
        seen[np.flatnonzero(candidate)[clear]] = True
    return float(seen.sum()) * (stride * cell) ** 2
