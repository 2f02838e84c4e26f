"""Procedural one-floor houses: a room layout, walls with doorways and windows, and furnished rooms.

``generate_house(seed)`` is deterministic: the same seed (and config) gives byte-identical mesh arrays
and equal annotations. The house is built in the habitat world frame (y up, metres), its footprint
centred on the origin of the floor plane (x, z).

How a house comes about:

1. Layout: a footprint (at most ``max_extent`` a side) is cut into axis-aligned rectangles by
   recursive splits, optionally with a long narrow hallway carved first. Room types follow sizes
   (the living room is the largest, bathrooms the smallest).
2. Doors: a random spanning tree over rooms that share enough wall (biased the way homes are: off the
   hallway and the living room, not from a bathroom into the kitchen), plus sometimes one loop.
3. Walls: each room paints its own half of every wall, so shared walls are two half-thickness boxes;
   doorways and windows (exterior walls only) are gaps, with frames, glass and lintels.
4. Furniture: per room type, with the priors of real homes (``CATEGORY_ROOMS``): against walls with
   their backs to the wall, never overlapping, clear of a square in front of every door and of
   windows for tall things. Every placement is checked on a grid of the room: all door squares stay
   connected for an agent of ``agent_radius`` (plus a margin), and every object stays reachable.

Instance ids: objects get 1, 2, ... in placement order; the building (floor, wall, ceiling, window,
door_frame) has instance 0 and its category id.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import ndimage

from imaginenav.world.furniture import build_object, footprint_aabb, sample_size
from imaginenav.world.scene import Door, Material, MeshBuilder, ObjectAnnotation, Room, Scene

__all__ = [
    "CATEGORIES",
    "GOAL_CATEGORIES_HM3D",
    "ROOM_TYPES",
    "CATEGORY_ROOMS",
    "HouseConfig",
    "HouseGenerationError",
    "generate_house",
]

logger = logging.getLogger(__name__)

CATEGORIES: dict[str, int] = {
    # HM3D ObjectNav goals.
    "chair": 1,
    "bed": 2,
    "plant": 3,
    "toilet": 4,
    "tv_monitor": 5,
    "sofa": 6,
    # Other furniture.
    "table": 7,
    "cabinet": 8,
    "shelf": 9,
    "sink": 10,
    "bathtub": 11,
    "counter": 12,
    "fridge": 13,
    "lamp": 14,
    "rug": 15,
    "desk": 16,
    "nightstand": 17,
    "wardrobe": 18,
    "stove": 19,
    "picture": 20,
    # The building.
    "floor": 21,
    "wall": 22,
    "ceiling": 23,
    "window": 24,
    "door_frame": 25,
}
"""The fixed category table of every generated house: name -> id (0 means none)."""

GOAL_CATEGORIES_HM3D: tuple[str, ...] = ("chair", "bed", "plant", "toilet", "tv_monitor", "sofa")
"""HM3D's six ObjectNav goal categories."""

ROOM_TYPES: tuple[str, ...] = ("living_room", "kitchen", "bedroom", "bathroom", "dining_room", "office", "hallway")

_ALL_ROOMS = ROOM_TYPES
CATEGORY_ROOMS: dict[str, tuple[str, ...]] = {
    "chair": ("dining_room", "kitchen", "office", "living_room", "bedroom"),
    "bed": ("bedroom",),
    "plant": _ALL_ROOMS,
    "toilet": ("bathroom",),
    "tv_monitor": ("living_room", "office", "bedroom"),
    "sofa": ("living_room",),
    "table": ("dining_room", "kitchen"),
    "cabinet": ("living_room", "dining_room", "office", "bedroom", "bathroom", "hallway", "kitchen"),
    "shelf": ("living_room", "dining_room", "office", "bedroom", "hallway"),
    "sink": ("bathroom", "kitchen"),
    "bathtub": ("bathroom",),
    "counter": ("kitchen",),
    "fridge": ("kitchen",),
    "lamp": ("living_room", "bedroom", "office", "dining_room", "hallway"),
    "rug": ("living_room", "bedroom"),
    "desk": ("office", "bedroom"),
    "nightstand": ("bedroom",),
    "wardrobe": ("bedroom",),
    "stove": ("kitchen",),
    "picture": ("living_room", "dining_room", "office", "bedroom", "hallway"),
}
"""Where each furniture category may stand (the generator's priors; tests hold it to them)."""

_FLOOR_MATERIAL = {
    "living_room": Material.WOOD,
    "bedroom": Material.WOOD,
    "office": Material.WOOD,
    "dining_room": Material.WOOD,
    "hallway": Material.WOOD,
    "bathroom": Material.TILE,
    "kitchen": Material.TILE,
}
_FLOOR_COLORS = {
    Material.WOOD: ((0.62, 0.45, 0.30), (0.52, 0.36, 0.22), (0.72, 0.58, 0.42), (0.45, 0.32, 0.22)),
    Material.TILE: ((0.80, 0.80, 0.78), (0.70, 0.68, 0.64), (0.55, 0.56, 0.58), (0.85, 0.82, 0.74)),
}
_WALL_COLORS = (
    (0.92, 0.91, 0.87), (0.86, 0.86, 0.84), (0.90, 0.85, 0.74), (0.78, 0.85, 0.88), (0.80, 0.87, 0.78),
    (0.93, 0.88, 0.72), (0.88, 0.80, 0.78), (0.75, 0.76, 0.80),
)
_BATH_WALL_COLORS = ((0.90, 0.93, 0.95), (0.82, 0.90, 0.92), (0.94, 0.94, 0.92))
_CEILING_COLOR = (0.95, 0.95, 0.94)
_TRIM_COLORS = ((0.95, 0.95, 0.93), (0.55, 0.40, 0.26), (0.35, 0.25, 0.17))

# Size order of room types: the largest rectangle gets the type with the highest rank.
_SIZE_RANK = {"living_room": 6.0, "dining_room": 5.0, "bedroom": 4.2, "kitchen": 3.8, "office": 2.8, "bathroom": 1.0}

Rect = tuple[float, float, float, float]
"""(xmin, zmin, xmax, zmax) on the floor plane."""


class HouseGenerationError(RuntimeError):
    """No valid house could be made with this seed and config."""


@dataclass
class HouseConfig:
    """Settings of the procedural house generator."""

    min_rooms: int = 3
    """Fewest rooms (a hallway counts as a room)."""
    max_rooms: int = 8
    """Most rooms."""
    max_extent: float = 15.0
    """Longest side of the house's footprint, metres."""
    min_extent: float = 5.0
    """Shortest side of the footprint, metres."""
    room_area_range: tuple[float, float] = (11.0, 18.0)
    """Mean floor area per room, metres^2; the footprint is sized from it and the room count."""
    min_room_side: float = 2.4
    """No room (but a hallway) is narrower than this, metres (wall centre to wall centre)."""
    hallway_probability: float = 0.5
    """Chance of carving a hallway first, in houses of at least ``hallway_min_rooms`` rooms."""
    hallway_min_rooms: int = 5
    """Houses with fewer rooms have no hallway."""
    hallway_width_range: tuple[float, float] = (1.3, 1.6)
    """Hallway width, metres (wall centre to wall centre)."""
    wall_height: float = 2.6
    """Floor to ceiling, metres."""
    wall_thickness: float = 0.1
    """Thickness of a wall between two rooms, metres (exterior walls are half as thick)."""
    door_width_range: tuple[float, float] = (0.9, 1.2)
    """Clear width of a doorway, metres."""
    door_height: float = 2.05
    """Height of a doorway, metres."""
    door_corner_margin: float = 0.3
    """Least distance from a doorway's edge to the end of the shared wall, metres."""
    door_clearance: float = 1.0
    """Depth of the square kept free in front of each doorway, on both sides, metres."""
    extra_door_probability: float = 0.35
    """Chance of one more door than the spanning tree needs (a loop through the house)."""
    window_probability: float = 0.75
    """Chance of a window on each exterior wall of a room that is long enough."""
    window_width_range: tuple[float, float] = (0.8, 1.6)
    """Window width, metres."""
    window_top: float = 2.1
    """Height of a window's top edge, metres."""
    agent_radius: float = 0.18
    """Radius of the agent that must be able to reach every room and object, metres."""
    walk_margin: float = 0.05
    """Extra clearance over ``agent_radius`` kept when checking walkability, metres."""
    object_reach: float = 0.8
    """Every object has a reachable spot within this distance of its footprint, metres."""
    nav_cell: float = 0.05
    """Cell size of the walkability check, metres."""
    min_goal_categories: int = 4
    """Add plants and chairs until at least this many HM3D goal categories are present."""
    max_layout_attempts: int = 50
    """Layouts tried before giving up on a seed."""

    def validate(self) -> None:
        if not 1 <= self.min_rooms <= self.max_rooms:
            raise ValueError(f"HouseConfig: need 1 <= min_rooms <= max_rooms, got {self.min_rooms}, {self.max_rooms}")
        if not 0 < self.min_extent <= self.max_extent:
            raise ValueError(f"HouseConfig: need 0 < min_extent <= max_extent, got {self.min_extent}, {self.max_extent}")
        if self.door_width_range[0] <= 2 * (self.agent_radius + self.walk_margin):
            raise ValueError(f"HouseConfig: doors narrower than the agent ({self.door_width_range[0]} m)")
        if self.min_room_side < 2 * (self.door_corner_margin + _JAMB) + self.door_width_range[0]:
            raise ValueError("HouseConfig: min_room_side leaves no room for a doorway")
        if self.door_height >= self.wall_height:
            raise ValueError("HouseConfig: door_height must be below wall_height")


def _snap(value: float, step: float = 0.05) -> float:
    return round(round(value / step) * step, 4)


# --------------------------------------------------------------------------------------------------
# Layout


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
    width, depth = _snap(width, 0.1), _snap(depth, 0.1)
    x0, z0 = _snap(-width / 2), _snap(-depth / 2)
    footprint = (x0, z0, round(x0 + width, 4), round(z0 + depth, 4))
    side = cfg.min_room_side
    pieces: list[Rect] = [footprint]
    hallway: int | None = None

    if n_rooms >= cfg.hallway_min_rooms and rng.random() < cfg.hallway_probability:
        # The hallway runs along the longer side, roughly through the middle.
        axis = 0 if width >= depth else 1  # 0: runs along x
        long_lo, long_hi = (footprint[0], footprint[2]) if axis == 0 else (footprint[1], footprint[3])
        short_lo, short_hi = (footprint[1], footprint[3]) if axis == 0 else (footprint[0], footprint[2])
        hall_w = _snap(float(rng.uniform(*cfg.hallway_width_range)))
        centre = _snap(short_lo + (short_hi - short_lo) * float(rng.uniform(0.4, 0.6)))
        a, b = round(centre - hall_w / 2, 4), round(centre + hall_w / 2, 4)
        if a - short_lo >= side and short_hi - b >= side:
            start = long_lo
            end_piece: Rect | None = None
            if rng.random() < 0.5:
                # A full-depth room at one end; the hallway serves the rest.
                cut = _snap(long_lo + (long_hi - long_lo) * float(rng.uniform(0.28, 0.4)))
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
        at = _snap(lo + (hi - lo) * float(rng.uniform(0.35, 0.65)))
        at = min(max(at, _snap(lo + side + 0.025)), _snap(hi - side - 0.025))
        a_rect, b_rect = _split_rect(pieces[best], axis, at)
        pieces[best] = a_rect
        pieces.insert(best + 1, b_rect)
        if hallway is not None and hallway > best:
            hallway += 1
    return pieces, hallway, footprint


def _assign_types(rng: np.random.Generator, rects: list[Rect], hallway: int | None) -> list[str]:
    others = [k for k in range(len(rects)) if k != hallway]
    extras = ["kitchen", *(str(t) for t in rng.permutation(["bedroom", "dining_room", "office"])), "bathroom", "bedroom", "office"]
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
class _SharedWall:
    a: int
    b: int
    axis: str
    """'x': the wall runs along x (line is a z value); 'z': along z."""
    line: float
    lo: float
    hi: float


def _shared_walls(rects: list[Rect], min_length: float) -> list[_SharedWall]:
    eps = 1e-6
    walls = []
    for i in range(len(rects)):
        for j in range(i + 1, len(rects)):
            a, b = rects[i], rects[j]
            for line_a, line_b in ((a[3], b[1]), (a[1], b[3])):
                if abs(line_a - line_b) < eps:
                    lo, hi = max(a[0], b[0]), min(a[2], b[2])
                    if hi - lo >= min_length:
                        walls.append(_SharedWall(i, j, "x", line_a, lo, hi))
            for line_a, line_b in ((a[2], b[0]), (a[0], b[2])):
                if abs(line_a - line_b) < eps:
                    lo, hi = max(a[1], b[1]), min(a[3], b[3])
                    if hi - lo >= min_length:
                        walls.append(_SharedWall(i, j, "z", line_a, lo, hi))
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


def _connect(rng: np.random.Generator, cfg: HouseConfig, walls: list[_SharedWall], types: list[str]) -> list[_SharedWall] | None:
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
            e for e in range(len(walls))
            if e not in chosen and (walls[e].a, walls[e].b) not in pairs and "bathroom" not in (types[walls[e].a], types[walls[e].b])
        ]
        if loops:
            chosen.append(loops[int(rng.integers(len(loops)))])
    return [walls[e] for e in sorted(chosen)]


@dataclass
class _Window:
    x: float
    z: float
    width: float
    axis: str
    sill: float
    top: float
    room: int

    def to_dict(self, room_ids: list[str]) -> dict:
        return {"x": self.x, "z": self.z, "width": self.width, "axis": self.axis, "sill": self.sill, "top": self.top,
                "room": room_ids[self.room]}


def _place_windows(rng: np.random.Generator, cfg: HouseConfig, rects: list[Rect], types: list[str], footprint: Rect) -> list[_Window]:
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
                windows.append(_Window(x, z, width, axis, sill, top, k))
    return windows


# --------------------------------------------------------------------------------------------------
# Walls, floors, ceilings, frames


@dataclass
class _Opening:
    lo: float
    hi: float
    solid: tuple[tuple[float, float], ...]
    """Vertical ranges that stay wall inside the opening."""


_JAMB = 0.06


def _room_edges(rect: Rect, t: float) -> list[tuple[str, str, float, float, float]]:
    """(side, axis, line, lo, hi) of a room's four half-walls; N/S span the full room to close corners."""
    x0, z0, x1, z1 = rect
    return [
        ("N", "x", z0, x0, x1),
        ("S", "x", z1, x0, x1),
        ("W", "z", x0, z0 + t / 2, z1 - t / 2),
        ("E", "z", x1, z0 + t / 2, z1 - t / 2),
    ]


def _add_structure(
    builder: MeshBuilder,
    rng: np.random.Generator,
    cfg: HouseConfig,
    rects: list[Rect],
    types: list[str],
    doors: list[Door],
    windows: list[_Window],
) -> None:
    cat = CATEGORIES
    t, height = cfg.wall_thickness, cfg.wall_height
    trim = _TRIM_COLORS[int(rng.integers(len(_TRIM_COLORS)))]
    eps = 1e-6
    for k, rect in enumerate(rects):
        x0, z0, x1, z1 = rect
        floor_material = _FLOOR_MATERIAL[types[k]]
        palette = _FLOOR_COLORS[floor_material]
        floor_color = palette[int(rng.integers(len(palette)))]
        builder.add_box(((x0 + x1) / 2, -0.025, (z0 + z1) / 2), (x1 - x0, 0.05, z1 - z0), floor_color, floor_material,
                        0, cat["floor"])
        builder.add_box(((x0 + x1) / 2, height + 0.025, (z0 + z1) / 2), (x1 - x0, 0.05, z1 - z0), _CEILING_COLOR,
                        Material.PAINT, 0, cat["ceiling"])
        bathroom = types[k] == "bathroom"
        wall_palette = _BATH_WALL_COLORS if bathroom else _WALL_COLORS
        wall_color = wall_palette[int(rng.integers(len(wall_palette)))]
        wall_material = Material.TILE if bathroom else Material.PAINT
        for side, axis, line, lo, hi in _room_edges(rect, t):
            openings: list[_Opening] = []
            for door in doors:
                d_line, d_c = (door.z, door.x) if door.axis == "x" else (door.x, door.z)
                if door.axis == axis and abs(d_line - line) < eps and lo < d_c < hi:
                    half = door.width / 2 + _JAMB
                    openings.append(_Opening(d_c - half, d_c + half, ((cfg.door_height + _JAMB, height),)))
            for win in windows:
                w_line, w_c = (win.z, win.x) if win.axis == "x" else (win.x, win.z)
                if win.room == k and win.axis == axis and abs(w_line - line) < eps:
                    openings.append(_Opening(w_c - win.width / 2, w_c + win.width / 2, ((0.0, win.sill), (win.top, height))))
            cuts = sorted({lo, hi, *(o.lo for o in openings), *(o.hi for o in openings)})
            inward = 1.0 if side in ("N", "W") else -1.0
            across_c = line + inward * t / 4
            for a, b in zip(cuts[:-1], cuts[1:]):
                if b - a < 1e-6:
                    continue
                mid = (a + b) / 2
                solid = ((0.0, height),)
                for o in openings:
                    if o.lo < mid < o.hi:
                        solid = o.solid
                for y0, y1 in solid:
                    if y1 - y0 < 1e-6:
                        continue
                    if axis == "x":
                        centre, size = (mid, (y0 + y1) / 2, across_c), (b - a, y1 - y0, t / 2)
                    else:
                        centre, size = (across_c, (y0 + y1) / 2, mid), (t / 2, y1 - y0, b - a)
                    builder.add_box(centre, size, wall_color, wall_material, 0, cat["wall"])
        for win in windows:
            if win.room != k:
                continue
            _add_window(builder, win, rect, t, trim)
    for door in doors:
        _add_door_frame(builder, door, cfg, trim)


def _box_on_line(builder: MeshBuilder, axis: str, along: tuple[float, float], across: tuple[float, float],
                 ys: tuple[float, float], color, material: int, category: int) -> None:
    a, b = along
    c0, c1 = across
    size_y = ys[1] - ys[0]
    if axis == "x":
        builder.add_box(((a + b) / 2, (ys[0] + ys[1]) / 2, (c0 + c1) / 2), (b - a, size_y, c1 - c0), color, material, 0, category)
    else:
        builder.add_box(((c0 + c1) / 2, (ys[0] + ys[1]) / 2, (a + b) / 2), (c1 - c0, size_y, b - a), color, material, 0, category)


def _add_window(builder: MeshBuilder, win: _Window, rect: Rect, t: float, trim) -> None:
    cat = CATEGORIES["window"]
    line, c = (win.z, win.x) if win.axis == "x" else (win.x, win.z)
    inward = 1.0 if abs(line - (rect[1] if win.axis == "x" else rect[0])) < 1e-6 else -1.0
    mid = line + inward * t / 4
    half = win.width / 2
    _box_on_line(builder, win.axis, (c - half, c + half), (mid - 0.01, mid + 0.01), (win.sill, win.top),
                 (0.72, 0.82, 0.90), Material.GLASS, cat)
    bar_across = tuple(sorted((mid - inward * 0.02, mid + inward * 0.03)))  # flush outside, proud inside
    bar = 0.05
    _box_on_line(builder, win.axis, (c - half, c - half + bar), bar_across, (win.sill, win.top), trim, Material.PAINT, cat)
    _box_on_line(builder, win.axis, (c + half - bar, c + half), bar_across, (win.sill, win.top), trim, Material.PAINT, cat)
    _box_on_line(builder, win.axis, (c - half + bar, c + half - bar), bar_across, (win.top - bar, win.top), trim,
                 Material.PAINT, cat)
    if win.width > 1.0:
        _box_on_line(builder, win.axis, (c - 0.025, c + 0.025), bar_across, (win.sill, win.top - bar), trim,
                     Material.PAINT, cat)
    # A sill board, proud of the wall on the room's side.
    inner_face = line + inward * t / 2
    sill_across = tuple(sorted((mid, inner_face + inward * 0.05)))
    _box_on_line(builder, win.axis, (c - half - 0.04, c + half + 0.04), sill_across, (win.sill - 0.02, win.sill + 0.02),
                 trim, Material.PAINT, cat)


def _add_door_frame(builder: MeshBuilder, door: Door, cfg: HouseConfig, trim) -> None:
    cat = CATEGORIES["door_frame"]
    line, c = (door.z, door.x) if door.axis == "x" else (door.x, door.z)
    half = door.width / 2
    across = (line - cfg.wall_thickness / 2 - 0.02, line + cfg.wall_thickness / 2 + 0.02)
    _box_on_line(builder, door.axis, (c - half - _JAMB, c - half), across, (0.0, cfg.door_height), trim, Material.WOOD, cat)
    _box_on_line(builder, door.axis, (c + half, c + half + _JAMB), across, (0.0, cfg.door_height), trim, Material.WOOD, cat)
    _box_on_line(builder, door.axis, (c - half - _JAMB, c + half + _JAMB), across,
                 (cfg.door_height, cfg.door_height + _JAMB), trim, Material.WOOD, cat)


# --------------------------------------------------------------------------------------------------
# Furniture placement


@dataclass
class _Item:
    category: str
    x: float
    z: float
    yaw: float
    width: float
    depth: float
    height: float
    base: float = 0.0
    blocks: bool = True
    """An obstacle to walking (rugs and things on walls or on other things are not)."""
    round: bool = False
    """Fits in the circle inscribed in its footprint whatever its yaw (plants, lamps)."""
    reach: bool = True
    """Must stay reachable (things on walls above furniture need not)."""
    style: dict = field(default_factory=dict)

    @property
    def rect(self) -> Rect:
        if self.round:
            return (self.x - self.width / 2, self.z - self.depth / 2, self.x + self.width / 2, self.z + self.depth / 2)
        return footprint_aabb(self.x, self.z, self.yaw, self.width, self.depth)

    @property
    def top(self) -> float:
        return self.base + self.height


def _rects_overlap(a: Rect, b: Rect, gap: float = 0.0) -> bool:
    return a[0] < b[2] + gap and b[0] < a[2] + gap and a[1] < b[3] + gap and b[1] < a[3] + gap


_OPPOSITE = {"N": "S", "S": "N", "W": "E", "E": "W"}
_SIDE_YAW = {"N": math.pi, "S": 0.0, "W": -math.pi / 2, "E": math.pi / 2}
"""Yaw of a thing with its back to each wall: N is the wall at the room's zmin, facing +z into it."""


class _RoomFurnisher:
    """Places furniture in one room, keeping it walkable."""

    def __init__(self, rect: Rect, room_type: str, doors: list[Door], windows: list[_Window], cfg: HouseConfig,
                 rng: np.random.Generator) -> None:
        t = cfg.wall_thickness
        self.cfg, self.rng, self.room_type = cfg, rng, room_type
        self.x0, self.z0, self.x1, self.z1 = rect[0] + t / 2, rect[1] + t / 2, rect[2] - t / 2, rect[3] - t / 2
        self.items: list[_Item] = []
        self.door_zones: list[Rect] = []
        self.door_sides: set[str] = set()
        eps = 1e-6
        depth = cfg.door_clearance
        for door in doors:
            half = max(door.width / 2 + _JAMB + 0.05, 0.5)
            if door.axis == "x":
                if abs(door.z - rect[1]) < eps:
                    self.door_zones.append((door.x - half, self.z0, door.x + half, self.z0 + depth))
                    self.door_sides.add("N")
                elif abs(door.z - rect[3]) < eps:
                    self.door_zones.append((door.x - half, self.z1 - depth, door.x + half, self.z1))
                    self.door_sides.add("S")
            else:
                if abs(door.x - rect[0]) < eps:
                    self.door_zones.append((self.x0, door.z - half, self.x0 + depth, door.z + half))
                    self.door_sides.add("W")
                elif abs(door.x - rect[2]) < eps:
                    self.door_zones.append((self.x1 - depth, door.z - half, self.x1, door.z + half))
                    self.door_sides.add("E")
        self.window_zones: list[tuple[Rect, float]] = []
        self.window_sides: set[str] = set()
        for win in windows:
            half = win.width / 2 + 0.05
            if win.axis == "x":
                near = abs(win.z - rect[1]) < eps
                zone = (win.x - half, self.z0, win.x + half, self.z0 + 0.5) if near else (win.x - half, self.z1 - 0.5, win.x + half, self.z1)
                self.window_sides.add("N" if near else "S")
            else:
                near = abs(win.x - rect[0]) < eps
                zone = (self.x0, win.z - half, self.x0 + 0.5, win.z + half) if near else (self.x1 - 0.5, win.z - half, self.x1, win.z + half)
                self.window_sides.add("W" if near else "E")
            self.window_zones.append((zone, win.sill))
        # Walkability grid: rows along z, columns along x; True where the agent's centre may not be.
        cell = cfg.nav_cell
        self.cell = cell
        self.clearance = cfg.agent_radius + cfg.walk_margin
        nx = max(1, int(math.ceil((self.x1 - self.x0) / cell)))
        nz = max(1, int(math.ceil((self.z1 - self.z0) / cell)))
        self.xs = self.x0 + (np.arange(nx) + 0.5) * cell
        self.zs = self.z0 + (np.arange(nz) + 0.5) * cell
        c = self.clearance
        self.blocked = (
            (self.xs[None, :] < self.x0 + c) | (self.xs[None, :] > self.x1 - c)
            | (self.zs[:, None] < self.z0 + c) | (self.zs[:, None] > self.z1 - c)
        )
        self.door_cells = [self._cells(zone, 0.0) for zone in self.door_zones]

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def depth(self) -> float:
        return self.z1 - self.z0

    def _cells(self, rect: Rect, grow: float) -> tuple[slice, slice]:
        """Grid slices (rows, cols) of the cells whose centres lie in ``rect`` grown by ``grow``."""
        j0 = int(math.ceil((rect[0] - grow - self.x0) / self.cell - 0.5))
        j1 = int(math.floor((rect[2] + grow - self.x0) / self.cell - 0.5))
        i0 = int(math.ceil((rect[1] - grow - self.z0) / self.cell - 0.5))
        i1 = int(math.floor((rect[3] + grow - self.z0) / self.cell - 0.5))
        return slice(max(i0, 0), max(i1 + 1, 0)), slice(max(j0, 0), max(j1 + 1, 0))

    # -- checks

    def _fits(self, item: _Item) -> bool:
        r = item.rect
        eps = 1e-6
        if r[0] < self.x0 - eps or r[1] < self.z0 - eps or r[2] > self.x1 + eps or r[3] > self.z1 + eps:
            return False
        for other in self.items:
            if item.base < other.top - 1e-4 and other.base < item.top - 1e-4 and _rects_overlap(r, other.rect, 0.02):
                return False
        if item.base < self.cfg.door_height + 0.1:
            for zone in self.door_zones:
                if _rects_overlap(r, zone):
                    return False
        for zone, sill in self.window_zones:
            # Headboards and sofa backs may rise a little above a sill; wardrobes and pictures may not.
            if item.top > sill + 0.3 and _rects_overlap(r, zone):
                return False
        return True

    def _walkable(self, blocked: np.ndarray) -> bool:
        labels, _ = ndimage.label(~blocked)
        door_labels = set()
        for rows, cols in self.door_cells:
            found = labels[rows, cols]
            found = found[found > 0]
            if found.size == 0:
                return False
            door_labels.update(np.unique(found).tolist())
        if len(door_labels) > 1:
            return False
        if door_labels:
            reachable = labels == door_labels.pop()
        else:
            sizes = np.bincount(labels.ravel())
            sizes[0] = 0
            reachable = labels == int(np.argmax(sizes))
        for other in self.items:
            if other.reach and not reachable[self._cells(other.rect, self.cfg.object_reach)].any():
                return False
        return True

    def add(self, item: _Item) -> bool:
        if not self._fits(item):
            return False
        if item.blocks:
            blocked = self.blocked.copy()
            blocked[self._cells(item.rect, self.clearance)] = True
        else:
            blocked = self.blocked
        self.items.append(item)
        if not self._walkable(blocked):
            self.items.pop()
            return False
        self.blocked = blocked
        return True

    def snapshot(self) -> tuple[int, np.ndarray]:
        return len(self.items), self.blocked.copy()

    def restore(self, state: tuple[int, np.ndarray]) -> None:
        del self.items[state[0]:]
        self.blocked = state[1]

    # -- poses

    def wall_span(self, side: str) -> tuple[float, float]:
        return (self.x0, self.x1) if side in ("N", "S") else (self.z0, self.z1)

    def wall_pose(self, side: str, along: float, depth: float, gap: float = 0.01) -> tuple[float, float, float]:
        if side == "N":
            return along, self.z0 + gap + depth / 2, _SIDE_YAW[side]
        if side == "S":
            return along, self.z1 - gap - depth / 2, _SIDE_YAW[side]
        if side == "W":
            return self.x0 + gap + depth / 2, along, _SIDE_YAW[side]
        return self.x1 - gap - depth / 2, along, _SIDE_YAW[side]

    def sides_by_length(self, avoid_doors: bool = True) -> list[str]:
        sides = [str(s) for s in self.rng.permutation(["N", "S", "W", "E"])]
        def key(s: str) -> float:
            lo, hi = self.wall_span(s)
            return -(hi - lo) + (2.0 if avoid_doors and s in self.door_sides else 0.0)
        return sorted(sides, key=key)

    def _along_candidates(self, side: str, w: float, d: float, h: float, base: float, corner: bool, centred: bool,
                          limit: int) -> list[float]:
        """Positions along a wall to try: the preferred ones first, then those just clear of what is there."""
        lo, hi = self.wall_span(side)
        a_min, a_max = lo + w / 2 + 0.01, hi - w / 2 - 0.01
        if a_min > a_max + 1e-9:
            return []
        rng = self.rng
        preferred: list[float] = []
        if corner:
            preferred = [a_min, a_max] if rng.random() < 0.5 else [a_max, a_min]
        elif centred:
            mid, slack = (a_min + a_max) / 2, (a_max - a_min) / 2
            preferred = [mid + float(rng.uniform(-0.3, 0.3)) * slack]
        else:
            preferred = [float(rng.uniform(a_min, a_max))]
        # Edges of door and window zones and of things already by this wall.
        band = d + 0.05
        rects = [z for z in self.door_zones] + [z for z, _ in self.window_zones]
        rects += [o.rect for o in self.items if o.base < base + h and base < o.top]
        structured = [a_min, a_max, (a_min + a_max) / 2]
        for r in rects:
            near = {"N": r[1] < self.z0 + band, "S": r[3] > self.z1 - band, "W": r[0] < self.x0 + band,
                    "E": r[2] > self.x1 - band}[side]
            if near:
                p, q = (r[0], r[2]) if side in ("N", "S") else (r[1], r[3])
                structured += [p - 0.03 - w / 2, q + 0.03 + w / 2]
        out: list[float] = []
        for a in preferred + structured + [float(rng.uniform(a_min, a_max)) for _ in range(2)]:
            if a_min - 1e-9 <= a <= a_max + 1e-9 and all(abs(a - b) > 0.02 for b in out):
                out.append(a)
        return out[:limit]

    def try_wall(
        self,
        category: str,
        size: tuple[float, float, float],
        sides: list[str] | None = None,
        tries: int = 12,
        along: float | None = None,
        corner: bool = False,
        centred: bool = False,
        gap: float = 0.01,
        **fields,
    ) -> _Item | None:
        """Put a thing with its back to a wall, trying up to ``tries`` positions per wall.

        ``along`` fixes its position along the wall; ``corner`` prefers the wall's ends, ``centred``
        its middle.
        """
        w, d, h = size
        base = float(fields.get("base", 0.0))
        if sides is None:
            sides = [str(s) for s in self.rng.permutation(["N", "S", "W", "E"])]
        for side in sides:
            if along is not None:
                candidates = [along]
            else:
                candidates = self._along_candidates(side, w, d, h, base, corner, centred, tries)
            for a in candidates:
                x, z, yaw = self.wall_pose(side, a, d, gap=gap)
                item = _Item(category, x, z, yaw, w, d, h, **fields)
                if self.add(item):
                    item.style.setdefault("side", side)
                    return item
        return None

    def tv_on_stand(self, sides: list[str] | None, along: float | None = None) -> tuple[_Item, _Item] | None:
        """A low cabinet with a television on it, its screen facing into the room."""
        rng = self.rng
        cab_size = sample_size("cabinet", rng, "tv")
        tv_w, tv_d, tv_h = sample_size("tv_monitor", rng)
        tv_w = min(tv_w, cab_size[0] - 0.05)
        for side in sides if sides is not None else [str(s) for s in rng.permutation(["N", "S", "W", "E"])]:
            if along is not None:
                lo, hi = self.wall_span(side)
                candidates = [min(max(along, lo + cab_size[0] / 2 + 0.01), hi - cab_size[0] / 2 - 0.01)]
            else:
                candidates = []
            candidates += self._along_candidates(side, cab_size[0], cab_size[1], cab_size[2] + tv_h, 0.0, False, True, 8)
            for a in candidates:
                state = self.snapshot()
                stand = self.try_wall("cabinet", cab_size, sides=[side], along=a)
                if stand is None:
                    continue
                tv = self.try_on(stand, "tv_monitor", (tv_w, tv_d, tv_h), offset=(0.0, (stand.depth - tv_d) / 2 - 0.03))
                if tv is not None:
                    return stand, tv
                self.restore(state)
        return None

    def try_corner(self, category: str, size: tuple[float, float, float], tries: int = 4, **fields) -> _Item | None:
        w, d, h = size
        corners = [(0, 0), (0, 1), (1, 0), (1, 1)]
        order = self.rng.permutation(4)
        for attempt in range(min(tries, 4)):
            cx, cz = corners[int(order[attempt])]
            x = self.x0 + 0.03 + w / 2 if cx == 0 else self.x1 - 0.03 - w / 2
            z = self.z0 + 0.03 + d / 2 if cz == 0 else self.z1 - 0.03 - d / 2
            # Face the room's centre.
            yaw = math.atan2(-((self.x0 + self.x1) / 2 - x), -((self.z0 + self.z1) / 2 - z))
            item = _Item(category, x, z, yaw, w, d, h, **fields)
            if self.add(item):
                return item
        return None

    def try_on(self, support: _Item, category: str, size: tuple[float, float, float], offset: tuple[float, float] = (0.0, 0.0),
               yaw: float | None = None, **fields) -> _Item | None:
        """Stand a thing on top of ``support``, ``offset`` in the support's local (x, z)."""
        c, s = math.cos(support.yaw), math.sin(support.yaw)
        x = support.x + c * offset[0] + s * offset[1]
        z = support.z - s * offset[0] + c * offset[1]
        item = _Item(category, x, z, support.yaw if yaw is None else yaw, *size, base=support.top, blocks=False, reach=False,
                     **fields)
        sr, ir = support.rect, item.rect
        if ir[0] < sr[0] - 1e-6 or ir[1] < sr[1] - 1e-6 or ir[2] > sr[2] + 1e-6 or ir[3] > sr[3] + 1e-6:
            return None
        return item if self.add(item) else None

    def try_in_front(self, anchor: _Item, category: str, size: tuple[float, float, float], distance: float,
                     lateral: float = 0.0, turn: float = 0.0, **fields) -> _Item | None:
        """Put a thing ``distance`` in front of ``anchor``'s front face (centre to face), turned by ``turn``."""
        fx, fz = -math.sin(anchor.yaw), -math.cos(anchor.yaw)
        rx, rz = math.cos(anchor.yaw), -math.sin(anchor.yaw)
        reach = anchor.depth / 2 + distance
        item = _Item(category, anchor.x + fx * reach + rx * lateral, anchor.z + fz * reach + rz * lateral,
                     anchor.yaw + turn, *size, **fields)
        return item if self.add(item) else None

    # -- rooms

    def picture(self, count: int, sides: list[str] | None = None) -> None:
        for _ in range(count):
            w, d, h = sample_size("picture", self.rng)
            base = float(self.rng.uniform(1.3, 1.5))
            base = min(base, self.cfg.wall_height - 0.25 - h)
            self.try_wall("picture", (w, d, h), sides=sides, tries=4, base=base, blocks=False, reach=False, gap=0.0)

    def plants(self, count: int) -> None:
        for _ in range(count):
            size = sample_size("plant", self.rng)
            if self.try_corner("plant", size, round=True) is None:
                self.try_wall("plant", size, tries=4, round=True)

    def chair_alone(self) -> _Item | None:
        return self.try_wall("chair", sample_size("chair", self.rng), tries=6, corner=self.rng.random() < 0.5)

    def dining_set(self, small: bool) -> bool:
        """A table with at least two chairs around it, as near the room's centre as it fits."""
        rng = self.rng
        w, d, h = sample_size("table", rng, "small" if small else None)
        round_top = small and rng.random() < 0.4
        if round_top:
            d = w
        chair_size = sample_size("chair", rng)
        cw, cd, ch = chair_size
        gap = 0.06
        reach = max(w, d) / 2 + gap + cd
        xs = np.linspace(self.x0 + reach, self.x1 - reach, 7) if self.x1 - self.x0 > 2 * reach else np.array([(self.x0 + self.x1) / 2])
        zs = np.linspace(self.z0 + reach, self.z1 - reach, 7) if self.z1 - self.z0 > 2 * reach else np.array([(self.z0 + self.z1) / 2])
        cx, cz = (self.x0 + self.x1) / 2, (self.z0 + self.z1) / 2
        spots = [(float(x), float(z)) for x in xs for z in zs]
        jitter = rng.uniform(0.0, 0.3, len(spots))
        spots = [p for _, p in sorted(zip([math.hypot(x - cx, z - cz) + j for (x, z), j in zip(spots, jitter)], spots))]
        preferred = 0.0 if self.width >= self.depth else math.pi / 2
        seats_side: list[tuple[float, float, float]] = []  # local x, local z, yaw relative to the table
        per_side = 2 if w >= 1.4 else 1
        for k in range(per_side):
            lx = -w / 2 + (k + 0.5) * w / per_side
            seats_side.append((lx, -(d / 2 + gap + cd / 2), math.pi))
            seats_side.append((lx, d / 2 + gap + cd / 2, 0.0))
        seats_end = [(w / 2 + gap + cd / 2, 0.0, math.pi / 2), (-(w / 2 + gap + cd / 2), 0.0, -math.pi / 2)]
        ends_first = not small and w >= 1.6 and rng.random() < 0.6
        tables_tried = 0
        for x, z in spots:
            for yaw in (preferred, preferred + math.pi / 2):
                state = self.snapshot()
                table = _Item("table", x, z, yaw, w, d, h, round=round_top, style={"round_top": round_top})
                if not self.add(table):
                    continue
                tables_tried += 1
                c, s = math.cos(yaw), math.sin(yaw)
                placed = 0
                for lx, lz, turn in (seats_side + seats_end) if ends_first else seats_side:
                    chair = _Item("chair", x + c * lx + s * lz, z - s * lx + c * lz, yaw + turn, cw, cd, ch)
                    placed += self.add(chair)
                if placed < 2 and not ends_first:
                    for lx, lz, turn in seats_end:
                        chair = _Item("chair", x + c * lx + s * lz, z - s * lx + c * lz, yaw + turn, cw, cd, ch)
                        placed += self.add(chair)
                if placed >= 2:
                    return True
                self.restore(state)
                if tables_tried >= 12:
                    return False
        return False

    def furnish(self) -> None:
        getattr(self, f"_furnish_{self.room_type}")()

    def _furnish_living_room(self) -> None:
        rng = self.rng
        sofa_size = sample_size("sofa", rng)
        sofa = self.try_wall("sofa", sofa_size, sides=self.sides_by_length(), centred=True)
        if sofa is None:
            sofa = self.try_wall("sofa", (1.5, sofa_size[1], sofa_size[2]), sides=self.sides_by_length())
        if sofa is not None:
            side = sofa.style["side"]
            opposite = _OPPOSITE[side]
            along = sofa.x if side in ("N", "S") else sofa.z
            # The television faces the sofa from the opposite wall when it can.
            placed = self.tv_on_stand([opposite], along=along) or self.tv_on_stand(None)
            if placed is not None and placed[0].style.get("side") == opposite:
                stand = placed[0]
                # A rug between the sofa and the television.
                gap = abs((sofa.z - stand.z) if side in ("N", "S") else (sofa.x - stand.x)) - (sofa.depth + stand.depth) / 2
                rug_w, rug_d, rug_h = sample_size("rug", rng)
                rug_d = min(rug_d, gap - 0.9)
                rug_w = min(rug_w, sofa.width + 0.2)
                if rug_d >= 0.8 and rng.random() < 0.8:
                    mid = ((sofa.z + stand.z) / 2) if side in ("N", "S") else ((sofa.x + stand.x) / 2)
                    x, z = (along, mid) if side in ("N", "S") else (mid, along)
                    self.add(_Item("rug", x, z, sofa.yaw, rug_w, rug_d, rug_h, blocks=False, reach=False))
            if rng.random() < 0.6:
                self.picture(1, sides=[side])
        else:
            self.tv_on_stand(None)
        if rng.random() < 0.6:
            self.chair_alone()
        self.plants(int(rng.integers(1, 3)))
        if rng.random() < 0.6:
            self.try_corner("lamp", sample_size("lamp", rng), round=True)
        if rng.random() < 0.5:
            self.try_wall("shelf", sample_size("shelf", rng), tries=6)
        if rng.random() < 0.3:
            self.try_wall("cabinet", sample_size("cabinet", rng), tries=6)
        self.picture(int(rng.integers(0, 2)))

    def _furnish_bedroom(self) -> None:
        rng = self.rng
        single = min(self.width, self.depth) < 2.8 or rng.random() < 0.25
        bed_size = sample_size("bed", rng, "single" if single else None)
        bed = self.try_wall("bed", bed_size, sides=self.sides_by_length(), tries=12, centred=True)
        if bed is None and not single:
            bed = self.try_wall("bed", sample_size("bed", rng, "single"), tries=12)
        if bed is not None:
            side = bed.style["side"]
            along = bed.x if side in ("N", "S") else bed.z
            for sign in (-1.0, 1.0):
                if rng.random() < 0.85:
                    ns_size = sample_size("nightstand", rng)
                    # Along the wall, +along is the bed's local -x when its back is to N or E.
                    stand = self.try_wall("nightstand", ns_size, sides=[side], tries=1,
                                          along=along + sign * (bed.width / 2 + 0.05 + ns_size[0] / 2))
                    if stand is not None and rng.random() < 0.6:
                        self.try_on(stand, "lamp", sample_size("lamp", rng, "table"), round=True)
            if rng.random() < 0.6:
                w, d, h = sample_size("picture", rng)
                self.try_wall("picture", (w, d, h), sides=[side], tries=1, along=along, base=bed.height + 0.2,
                              blocks=False, reach=False, gap=0.0)
        if rng.random() < 0.9:
            self.try_wall("wardrobe", sample_size("wardrobe", rng), tries=10)
        if self.width * self.depth > 11.0 and rng.random() < 0.35:
            self._desk_corner(monitor_probability=0.3)
        elif rng.random() < 0.3:
            self.chair_alone()
        if rng.random() < 0.45:
            self.plants(1)
        if rng.random() < 0.2:
            self.try_wall("shelf", sample_size("shelf", rng), tries=5)
        if rng.random() < 0.2:
            self.try_corner("lamp", sample_size("lamp", rng), round=True)

    def _desk_corner(self, monitor_probability: float) -> _Item | None:
        rng = self.rng
        desk = self.try_wall("desk", sample_size("desk", rng), sides=self.sides_by_length(), tries=10)
        if desk is None:
            return None
        chair_size = sample_size("chair", rng)
        for lateral in (0.0, -0.25, 0.25):
            if self.try_in_front(desk, "chair", chair_size, distance=chair_size[1] / 2 + 0.04, lateral=lateral, turn=math.pi):
                break
        if rng.random() < monitor_probability:
            mon = sample_size("tv_monitor", rng, "computer")
            self.try_on(desk, "tv_monitor", mon, offset=(float(rng.uniform(-0.1, 0.1)), (desk.depth - mon[1]) / 2 - 0.06))
        return desk

    def _furnish_office(self) -> None:
        rng = self.rng
        self._desk_corner(monitor_probability=0.85)
        if rng.random() < 0.7:
            self.try_wall("shelf", sample_size("shelf", rng), tries=8)
        if rng.random() < 0.4:
            self.try_wall("cabinet", sample_size("cabinet", rng, "low"), tries=6)
        if rng.random() < 0.6:
            self.plants(1)
        if rng.random() < 0.4:
            self.try_corner("lamp", sample_size("lamp", rng), round=True)
        if rng.random() < 0.3:
            self.chair_alone()
        self.picture(int(rng.integers(0, 2)))

    def _furnish_bathroom(self) -> None:
        rng = self.rng
        if min(self.width, self.depth) >= 1.9 and rng.random() < 0.75:
            self.try_wall("bathtub", sample_size("bathtub", rng), sides=self.sides_by_length(), tries=8, corner=True)
        self.try_wall("toilet", sample_size("toilet", rng), tries=12)
        sink = self.try_wall("sink", sample_size("sink", rng), tries=12)
        if sink is None:
            self.try_wall("sink", (0.5, 0.42, 1.05), tries=12)
        if rng.random() < 0.3:
            self.try_wall("cabinet", sample_size("cabinet", rng, "low"), tries=5)
        if rng.random() < 0.3:
            self.plants(1)

    def _furnish_kitchen(self) -> None:
        rng = self.rng
        run = ["fridge", "counter", "sink", "counter", "stove", "counter"]
        if rng.random() < 0.5:
            run.reverse()
        sides = self.sides_by_length()
        placed: list[_Item] = []
        piece = 0
        for side in sides[:3]:
            if piece >= len(run):
                break
            lo, hi = self.wall_span(side)
            cursor = lo + 0.01
            while piece < len(run):
                category = run[piece]
                size = sample_size(category, rng, "kitchen" if category == "sink" else None)
                w = size[0]
                item = None
                a = cursor + w / 2
                while a + w / 2 <= hi - 0.01 + 1e-9:
                    x, z, yaw = self.wall_pose(side, a, size[1])
                    candidate = _Item(category, x, z, yaw, *size, style={"kitchen": True} if category == "sink" else {})
                    if self.add(candidate):
                        item = candidate
                        break
                    a += 0.1
                if item is None:
                    break  # next wall
                placed.append(item)
                cursor = a + w / 2 + 0.03
                piece += 1
        have = {item.category for item in placed}
        for category in ("fridge", "stove", "sink"):
            if category not in have:
                size = sample_size(category, rng, "kitchen" if category == "sink" else None)
                self.try_wall(category, size, tries=12, style={"kitchen": True} if category == "sink" else {})
        counters = [item for item in self.items if item.category == "counter"]
        if counters and rng.random() < 0.35:
            self.try_on(counters[int(rng.integers(len(counters)))], "plant", sample_size("plant", rng, "small"), round=True)
        if self.width * self.depth > 9.0 and rng.random() < 0.5:
            self.dining_set(small=True)
        if rng.random() < 0.25:
            self.plants(1)

    def _furnish_dining_room(self) -> None:
        rng = self.rng
        self.dining_set(small=False)
        if rng.random() < 0.7:
            self.try_wall("cabinet", sample_size("cabinet", rng), tries=8)
        if rng.random() < 0.3:
            self.try_wall("shelf", sample_size("shelf", rng), tries=6)
        self.plants(int(rng.integers(0, 3)))
        if rng.random() < 0.3:
            self.try_corner("lamp", sample_size("lamp", rng), round=True)
        self.picture(int(rng.integers(0, 3)))

    def _furnish_hallway(self) -> None:
        rng = self.rng
        if rng.random() < 0.4:
            self.try_wall("cabinet", sample_size("cabinet", rng, "low"), tries=6)
        if rng.random() < 0.2:
            self.try_wall("shelf", (float(rng.uniform(0.6, 0.9)), 0.3, float(rng.uniform(1.6, 1.9))), tries=6)
        if rng.random() < 0.5:
            self.plants(1)
        if rng.random() < 0.2:
            self.try_corner("lamp", sample_size("lamp", rng), round=True)
        self.picture(int(rng.integers(0, 3)))


# --------------------------------------------------------------------------------------------------


def _goal_top_up(furnishers: list[_RoomFurnisher], types: list[str], cfg: HouseConfig) -> None:
    """Add plants and chairs until enough goal categories are present."""
    def present() -> set[str]:
        return {item.category for f in furnishers for item in f.items} & set(GOAL_CATEGORIES_HM3D)

    for candidate in ("plant", "chair"):
        if len(present()) >= cfg.min_goal_categories:
            return
        if candidate in present():
            continue
        for f, room_type in zip(furnishers, types):
            if room_type not in CATEGORY_ROOMS[candidate]:
                continue
            if candidate == "plant":
                f.plants(1)
            else:
                f.chair_alone()
            if candidate in present():
                break


def generate_house(seed: int, config: HouseConfig | None = None, scene_id: str | None = None) -> Scene:
    """A furnished one-floor house, the same for the same ``seed`` and ``config``."""
    cfg = config or HouseConfig()
    cfg.validate()
    seed = int(seed)
    layout_seq, furnish_seq, look_seq = np.random.SeedSequence(seed).spawn(3)
    layout_rng = np.random.default_rng(layout_seq)
    min_wall = cfg.door_width_range[0] + 2 * (cfg.door_corner_margin + _JAMB)

    for attempt in range(cfg.max_layout_attempts):
        n_rooms = int(layout_rng.integers(cfg.min_rooms, cfg.max_rooms + 1))
        rects, hallway, footprint = _layout(layout_rng, cfg, n_rooms)
        if len(rects) < cfg.min_rooms:
            continue
        types = _assign_types(layout_rng, rects, hallway)
        connections = _connect(layout_rng, cfg, _shared_walls(rects, min_wall), types)
        if connections is not None:
            break
    else:
        raise HouseGenerationError(
            f"seed {seed}: no connected layout of {cfg.min_rooms}-{cfg.max_rooms} rooms at least {cfg.min_room_side} m wide "
            f"within {cfg.max_extent} m in {cfg.max_layout_attempts} attempts"
        )

    room_ids = [f"room_{k}" for k in range(len(rects))]
    doors: list[Door] = []
    for wall in connections:
        room_margin = cfg.door_corner_margin + _JAMB
        width = min(float(layout_rng.uniform(*cfg.door_width_range)), wall.hi - wall.lo - 2 * room_margin)
        width = max(_snap(width, 0.01), cfg.door_width_range[0])
        c = float(layout_rng.uniform(wall.lo + room_margin + width / 2, wall.hi - room_margin - width / 2))
        c = round(c, 3)
        x, z = (c, wall.line) if wall.axis == "x" else (wall.line, c)
        doors.append(Door(x, z, width, wall.axis, (room_ids[wall.a], room_ids[wall.b])))
    windows = _place_windows(layout_rng, cfg, rects, types, footprint)

    furnish_rng = np.random.default_rng(furnish_seq)
    furnishers = []
    for k, rect in enumerate(rects):
        room_doors = [d for d in doors if room_ids[k] in d.rooms]
        f = _RoomFurnisher(rect, types[k], room_doors, [w for w in windows if w.room == k], cfg, furnish_rng)
        f.furnish()
        furnishers.append(f)
    _goal_top_up(furnishers, types, cfg)

    look_rng = np.random.default_rng(look_seq)
    builder = MeshBuilder()
    _add_structure(builder, look_rng, cfg, rects, types, doors, windows)
    objects: list[ObjectAnnotation] = []
    for k, f in enumerate(furnishers):
        for item in f.items:
            instance = len(objects) + 1
            center, size = build_object(
                item.category, builder, (item.x, item.z), item.yaw, instance, CATEGORIES[item.category], look_rng,
                width=item.width, depth=item.depth, height=item.height, base=item.base,
                **{key: v for key, v in item.style.items() if key != "side"},
            )
            yaw = math.remainder(item.yaw, 2 * math.pi)
            objects.append(ObjectAnnotation(
                instance, item.category, room_ids[k], [round(float(v), 6) for v in center], [round(float(v), 6) for v in size],
                math.pi if yaw == -math.pi else float(yaw),
            ))
    rooms = [Room(room_ids[k], types[k], *rects[k]) for k in range(len(rects))]
    meta = {
        "generator": "imaginenav.world.house",
        "generator_version": 1,
        "footprint": list(footprint),
        "wall_height": cfg.wall_height,
        "wall_thickness": cfg.wall_thickness,
        "door_height": cfg.door_height,
        "windows": [w.to_dict(room_ids) for w in windows],
        # Through JSON so that the meta equals itself after an export and a load (tuples become lists).
        "config": json.loads(json.dumps(asdict(cfg))),
    }
    scene = Scene(
        scene_id=scene_id if scene_id is not None else f"house_{seed}",
        mesh=builder.build(),
        objects=objects,
        rooms=rooms,
        doors=doors,
        categories=dict(CATEGORIES),
        seed=seed,
        meta=meta,
    )
    logger.debug("house %s: %d rooms, %d objects, %d triangles", scene.scene_id, len(rooms), len(objects),
                 scene.mesh.num_triangles)
    return scene
