"""House layout: a footprint cut into typed rooms, the doors that join them, windows on exterior walls.

The first stage of ``generate_house``; it draws from the layout generator only, in this order:
rooms (recursive splits, maybe a hallway first), room types by size, a spanning tree of doors
(biased the way homes are), door positions, then windows. Imports ``world.house_config`` and
``world.scene`` (``Door``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from imaginenav.world.house_config import JAMB, HouseConfig, HouseGenerationError, Rect, snap
from imaginenav.world.scene import Door

__all__ = ["SharedWall", "Window", "plan_layout", "place_doors", "place_windows"]

# Size order of room types: the largest rectangle gets the type with the highest rank.
_SIZE_RANK = {"living_room": 6.0, "dining_room": 5.0, "bedroom": 4.2, "kitchen": 3.8, "office": 2.8, "bathroom": 1.0}


def _split_rect(rect: Rect, axis: int, at: float) -> tuple[Rect, Rect]:
    x0, z0, x1, z1 = rect
    if axis == 0:
        return (x0, z0, at, z1), (at, z0, x1, z1)
    return (x0, z0, x1, at), (x0, at, x1, z1)


def _layout(rng: np.random.Generator, cfg: HouseConfig, n_rooms: int) -> tuple[list[Rect], int | None, Rect]:
    """Cut a footprint into ``n_rooms`` rectangles (fewer when they would get too small)."""
    area = n_rooms * float(rng.uniform(*cfg.room_area_range))
    aspect = float(rng.uniform(0.75, 1.35))
    width = min(max(math.sqrt(area * aspect), cfg.min_extent), cfg.max_extent)
    depth = min(max(area / width, cfg.min_extent), cfg.max_extent)
    width, depth = snap(width, 0.1), snap(depth, 0.1)
    x0, z0 = snap(-width / 2), snap(-depth / 2)
    footprint = (x0, z0, round(x0 + width, 4), round(z0 + depth, 4))
    side = cfg.min_room_side
    pieces: list[Rect] = [footprint]
    hallway: int | None = None

    if n_rooms >= cfg.hallway_min_rooms and rng.random() < cfg.hallway_probability:
        # The hallway runs along the longer side, roughly through the middle.
        axis = 0 if width >= depth else 1  # 0: runs along x
        long_lo, long_hi = (footprint[0], footprint[2]) if axis == 0 else (footprint[1], footprint[3])
        short_lo, short_hi = (footprint[1], footprint[3]) if axis == 0 else (footprint[0], footprint[2])
        hall_w = snap(float(rng.uniform(*cfg.hallway_width_range)))
        centre = snap(short_lo + (short_hi - short_lo) * float(rng.uniform(0.4, 0.6)))
        a, b = round(centre - hall_w / 2, 4), round(centre + hall_w / 2, 4)
        if a - short_lo >= side and short_hi - b >= side:
            start = long_lo
            end_piece: Rect | None = None
            if rng.random() < 0.5:
                # A full-depth room at one end; the hallway serves the rest.
                cut = snap(long_lo + (long_hi - long_lo) * float(rng.uniform(0.28, 0.4)))
                if cut - long_lo >= side and long_hi - cut >= 2 * side:
                    start = cut
                    end_piece = (long_lo, short_lo, cut, short_hi) if axis == 0 else (short_lo, long_lo, short_hi, cut)
            if axis == 0:
                pieces = [(start, short_lo, long_hi, a), (start, b, long_hi, short_hi)]
                hall_rect = (start, a, long_hi, b)
            else:
                pieces = [(short_lo, start, a, long_hi), (b, start, short_hi, long_hi)]
                hall_rect = (a, start, b, long_hi)
            if end_piece is not None:
                pieces.append(end_piece)
            pieces.append(hall_rect)
            hallway = len(pieces) - 1

    while len(pieces) < n_rooms:
        best, best_score = None, -1.0
        for k, (px0, pz0, px1, pz1) in enumerate(pieces):
            if k == hallway or max(px1 - px0, pz1 - pz0) < 2 * side + 0.1:
                continue
            score = (px1 - px0) * (pz1 - pz0) * float(rng.uniform(0.7, 1.3))
            if score > best_score:
                best, best_score = k, score
        if best is None:
            break
        px0, pz0, px1, pz1 = pieces[best]
        w, d = px1 - px0, pz1 - pz0
        if max(w, d) / min(w, d) > 1.3:
            axis = 0 if w > d else 1
        else:
            axis = int(rng.integers(2))
        if (w if axis == 0 else d) < 2 * side + 0.1:
            axis = 1 - axis
        lo, hi = (px0, px1) if axis == 0 else (pz0, pz1)
        at = snap(lo + (hi - lo) * float(rng.uniform(0.35, 0.65)))
        at = min(max(at, snap(lo + side + 0.025)), snap(hi - side - 0.025))
        a_rect, b_rect = _split_rect(pieces[best], axis, at)
        pieces[best] = a_rect
        pieces.insert(best + 1, b_rect)
        if hallway is not None and hallway > best:
            hallway += 1
    return pieces, hallway, footprint


def _assign_types(rng: np.random.Generator, rects: list[Rect], hallway: int | None) -> list[str]:
    others = [k for k in range(len(rects)) if k != hallway]
    extras = [
        "kitchen",
        *(str(t) for t in rng.permutation(["bedroom", "dining_room", "office"])),
        "bathroom",
        "bedroom",
        "office",
    ]
    wanted = (["living_room", "bedroom", "bathroom"] + extras)[: len(others)]
    ranked = sorted(
        wanted,
        key=lambda t: -(_SIZE_RANK[t] + (0.0 if t in ("bathroom", "living_room") else float(rng.uniform(-0.7, 0.7)))),
    )
    by_area = sorted(others, key=lambda k: -((rects[k][2] - rects[k][0]) * (rects[k][3] - rects[k][1])))
    types = ["hallway"] * len(rects)
    for k, t in zip(by_area, ranked):
        types[k] = t
    return types


@dataclass
class SharedWall:
    """The stretch ``[lo, hi]`` of wall that rooms ``a`` and ``b`` share, on the line ``line``."""

    a: int
    b: int
    axis: str
    """'x': the wall runs along x (line is a z value); 'z': along z."""
    line: float
    lo: float
    hi: float


def _shared_walls(rects: list[Rect], min_length: float) -> list[SharedWall]:
    eps = 1e-6
    walls = []
    for i in range(len(rects)):
        for j in range(i + 1, len(rects)):
            a, b = rects[i], rects[j]
            for line_a, line_b in ((a[3], b[1]), (a[1], b[3])):
                if abs(line_a - line_b) < eps:
                    lo, hi = max(a[0], b[0]), min(a[2], b[2])
                    if hi - lo >= min_length:
                        walls.append(SharedWall(i, j, "x", line_a, lo, hi))
            for line_a, line_b in ((a[2], b[0]), (a[0], b[2])):
                if abs(line_a - line_b) < eps:
                    lo, hi = max(a[1], b[1]), min(a[3], b[3])
                    if hi - lo >= min_length:
                        walls.append(SharedWall(i, j, "z", line_a, lo, hi))
    return walls


def _edge_bias(ta: str, tb: str) -> float:
    pair = {ta, tb}
    if "hallway" in pair:
        return -1.0
    if pair == {"bathroom"}:
        return 5.0
    if "bathroom" in pair and pair & {"kitchen", "dining_room", "office"}:
        return 1.2
    if pair == {"kitchen", "dining_room"}:
        return -0.7
    if "living_room" in pair:
        return -0.6
    if pair == {"bedroom"}:
        return 0.6
    return 0.0


def _connect(rng: np.random.Generator, cfg: HouseConfig, walls: list[SharedWall], types: list[str]) -> list[SharedWall] | None:
    """A spanning tree of doors (Kruskal on biased random weights), maybe one loop; None if disconnected."""
    n = len(types)
    weights = [float(rng.random()) + _edge_bias(types[w.a], types[w.b]) for w in walls]
    parent = list(range(n))

    def find(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    chosen: list[int] = []
    for e in sorted(range(len(walls)), key=lambda e: weights[e]):
        ra, rb = find(walls[e].a), find(walls[e].b)
        if ra != rb:
            parent[ra] = rb
            chosen.append(e)
    if len(chosen) != n - 1:
        return None
    if rng.random() < cfg.extra_door_probability:
        pairs = {(walls[e].a, walls[e].b) for e in chosen}
        loops = [
            e
            for e in range(len(walls))
            if e not in chosen
            and (walls[e].a, walls[e].b) not in pairs
            and "bathroom" not in (types[walls[e].a], types[walls[e].b])
        ]
        if loops:
            chosen.append(loops[int(rng.integers(len(loops)))])
    return [walls[e] for e in sorted(chosen)]


@dataclass
class Window:
    """A window in room ``room``'s exterior wall: centre (x, z) on the wall line, ``axis`` the
    wall's direction, glass from ``sill`` to ``top``."""

    x: float
    z: float
    width: float
    axis: str
    sill: float
    top: float
    room: int

    def to_dict(self, room_ids: list[str]) -> dict:
        return {
            "x": self.x,
            "z": self.z,
            "width": self.width,
            "axis": self.axis,
            "sill": self.sill,
            "top": self.top,
            "room": room_ids[self.room],
        }


def place_windows(
    rng: np.random.Generator, cfg: HouseConfig, rects: list[Rect], types: list[str], footprint: Rect
) -> list[Window]:
    eps = 1e-6
    windows = []
    for k, (x0, z0, x1, z1) in enumerate(rects):
        sill = {"bathroom": 1.4, "kitchen": 1.15}.get(types[k], 0.9)
        top = min(cfg.window_top, cfg.wall_height - 0.2)
        prob = cfg.window_probability * (0.5 if types[k] == "hallway" else 1.0)
        edges = []
        if abs(z0 - footprint[1]) < eps:
            edges.append(("x", z0, x0, x1))
        if abs(z1 - footprint[3]) < eps:
            edges.append(("x", z1, x0, x1))
        if abs(x0 - footprint[0]) < eps:
            edges.append(("z", x0, z0, z1))
        if abs(x1 - footprint[2]) < eps:
            edges.append(("z", x1, z0, z1))
        for axis, line, lo, hi in edges:
            if hi - lo < 1.6 or rng.random() >= prob:
                continue
            spans = [(lo, hi)]
            if hi - lo > 4.6 and rng.random() < 0.5:
                spans = [(lo, (lo + hi) / 2), ((lo + hi) / 2, hi)]
            for a, b in spans:
                width = min(float(rng.uniform(*cfg.window_width_range)), (b - a) - 0.8)
                if types[k] == "bathroom":
                    width = min(width, 0.8)
                if width < 0.5:
                    continue
                width = math.floor(width / 0.05 + 1e-6) * 0.05
                lo_c, hi_c = a + 0.4 + width / 2, b - 0.4 - width / 2
                c = round(float(rng.uniform(lo_c, max(lo_c, hi_c))), 3)
                x, z = (c, line) if axis == "x" else (line, c)
                windows.append(Window(x, z, width, axis, sill, top, k))
    return windows


def plan_layout(rng: np.random.Generator, cfg: HouseConfig, seed: int) -> tuple[list[Rect], Rect, list[str], list[SharedWall]]:
    """Rooms, their types and the walls that get a door: ``(rects, footprint, types, connections)``.

    Tries up to ``cfg.max_layout_attempts`` layouts; raises ``HouseGenerationError`` (naming
    ``seed``) when none is connected.
    """
    min_wall = cfg.door_width_range[0] + 2 * (cfg.door_corner_margin + JAMB)
    for _ in range(cfg.max_layout_attempts):
        n_rooms = int(rng.integers(cfg.min_rooms, cfg.max_rooms + 1))
        rects, hallway, footprint = _layout(rng, cfg, n_rooms)
        if len(rects) < cfg.min_rooms:
            continue
        types = _assign_types(rng, rects, hallway)
        connections = _connect(rng, cfg, _shared_walls(rects, min_wall), types)
        if connections is not None:
            break
    else:
        raise HouseGenerationError(
            f"seed {seed}: no connected layout of {cfg.min_rooms}-{cfg.max_rooms} rooms at least {cfg.min_room_side} m wide "
            f"within {cfg.max_extent} m in {cfg.max_layout_attempts} attempts"
        )
    return rects, footprint, types, connections


def place_doors(rng: np.random.Generator, cfg: HouseConfig, connections: list[SharedWall], room_ids: list[str]) -> list[Door]:
    """One doorway on each connecting wall: a random width and position, clear of the wall's ends."""
    doors: list[Door] = []
    for wall in connections:
        room_margin = cfg.door_corner_margin + JAMB
        width = min(float(rng.uniform(*cfg.door_width_range)), wall.hi - wall.lo - 2 * room_margin)
        width = max(snap(width, 0.01), cfg.door_width_range[0])
        c = float(rng.uniform(wall.lo + room_margin + width / 2, wall.hi - room_margin - width / 2))
        c = round(c, 3)
        x, z = (c, wall.line) if wall.axis == "x" else (wall.line, c)
        doors.append(Door(x, z, width, wall.axis, (room_ids[wall.a], room_ids[wall.b])))
    return doors
