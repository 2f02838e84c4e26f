"""Settings of the procedural house generator, its error, and the small shared pieces of its stages.

Imports ``core.body`` only.
"""

from __future__ import annotations

from dataclasses import dataclass

from imaginenav.core.body import AGENT_RADIUS

__all__ = ["FOOTPRINT_SHAPES", "HouseConfig", "HouseGenerationError", "Rect", "JAMB", "snap"]

FOOTPRINT_SHAPES: tuple[str, ...] = ("rect", "L", "T", "U")
"""Footprint shapes: one block; a main block with a wing at one end of a side (L), in the middle of a
side (T), or at both ends of a side (U)."""

JAMB = 0.06
"""Width of a door frame's jamb (and of the wall kept either side of a doorway), metres."""

Rect = tuple[float, float, float, float]
"""(xmin, zmin, xmax, zmax) on the floor plane."""


class HouseGenerationError(RuntimeError):
    """No valid house could be made with this seed and config."""


@dataclass
class HouseConfig:
    """Settings of the procedural house generator."""

    min_rooms: int = 3
    """Fewest rooms (hallways and closets count as rooms)."""
    max_rooms: int = 20
    """Most rooms."""
    max_extent: float = 24.0
    """Longest side of the house's footprint (its bounding box), metres."""
    min_extent: float = 5.0
    """Shortest side of the main block of the footprint, metres."""
    house_area_range: tuple[float, float] = (85.0, 480.0)
    """Floor area aimed at, metres^2, drawn log-uniformly (so small flats are as common as big homes
    per factor of size); the footprint's blocks are sized from it."""
    footprint_shape_weights: tuple[float, ...] = (0.25, 0.35, 0.15, 0.25)
    """Relative chances of the ``FOOTPRINT_SHAPES`` (rect, L, T, U), in that order; a house too
    small for its wings falls back to a rectangle."""
    size_from_room_count: bool = False
    """Size the house the way the generator did before HM3D-scale homes: a room count drawn from
    ``[min_rooms, max_rooms]`` times a draw from ``room_area_range`` gives one rectangle (no wings,
    ``house_area_range`` and ``footprint_shape_weights`` unused); with no open plan and no closets it
    makes the very houses of before, seed for seed."""
    room_area_range: tuple[float, float] = (13.0, 21.0)
    """Mean floor area per room, metres^2: the room count is the house's area over a draw from it."""
    min_room_side: float = 2.4
    """No room (but a hallway) is narrower than this, metres (wall centre to wall centre)."""
    hallway_probability: float = 0.8
    """Chance of carving a hallway spine through the main block first, in houses of at least
    ``hallway_min_rooms`` rooms (counted in that block)."""
    hallway_min_rooms: int = 5
    """Houses with fewer rooms have no hallway."""
    hallway_width_range: tuple[float, float] = (1.3, 1.6)
    """Hallway width, metres (wall centre to wall centre)."""
    open_plan_probability: float = 0.6
    """Chance that the living room, dining room and kitchen that share walls are joined by wide
    openings (open plan) rather than doorways; they stay separate rooms with their own types. Above
    0, the dining room and kitchen are also put beside the living room where they fit."""
    open_plan_max_width: float = 4.0
    """Widest open-plan opening, metres; below it an opening takes the shared wall less the corner
    margins."""
    closet_probability: float = 0.5
    """Chance of a walk-in closet cut off each bedroom (a strip along a wall with no hallway beyond
    it); a closet's only door is to its bedroom (a dead end), and it may be narrower than
    ``min_room_side``."""
    closet_depth_range: tuple[float, float] = (1.0, 1.4)
    """Depth of a closet, metres (wall centre to wall centre)."""
    wall_height: float = 2.6
    """Floor to ceiling, metres."""
    wall_thickness: float = 0.1
    """Thickness of a wall between two rooms, metres (exterior walls are half as thick)."""
    door_width_range: tuple[float, float] = (0.75, 1.0)
    """Clear width of a doorway, metres: a home's interior doors are mostly 0.7-0.8 m leaves (30-32 in),
    a few wider; the agent (0.36 m across) passes with little to spare and sees a room through a
    narrow gap, as in scanned homes."""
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
    agent_radius: float = AGENT_RADIUS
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
    clutter_range: tuple[int, int] = (2, 6)
    """Clutter (boxes, bags, side tables, footstools, plants) tried per room after its furniture, a
    count drawn uniformly from this inclusive range; what does not fit walkably is left out."""
    chair_pulled_out_probability: float = 0.4
    """Chance that a chair at a table or desk stands pulled out and turned rather than tucked in."""
    wall_tv_probability: float = 0.35
    """Chance that a living room's television hangs on the wall rather than standing on a cabinet."""
    vary_lighting: bool = True
    """Draw a lighting record per house (``world.lighting``: sun direction, strengths, colour tint),
    kept in ``Scene.meta['lighting']``; False keeps the renderer's default light."""

    @classmethod
    def compact(cls) -> HouseConfig:
        """Small houses: the generator's houses before HM3D-scale homes, seed for seed (3-8 rooms on
        one rectangle within 15 m, no closets, no open plan): for tests and demos where size does not
        matter."""
        return cls(
            size_from_room_count=True,
            max_rooms=8,
            max_extent=15.0,
            house_area_range=(35.0, 130.0),
            room_area_range=(11.0, 18.0),
            footprint_shape_weights=(1.0, 0.0, 0.0, 0.0),
            hallway_probability=0.5,
            open_plan_probability=0.0,
            closet_probability=0.0,
            door_width_range=(0.9, 1.2),
            clutter_range=(1, 4),
        )

    def validate(self) -> None:
        """Raise ``ValueError`` for settings the generator cannot honour."""
        if not 1 <= self.min_rooms <= self.max_rooms:
            raise ValueError(f"HouseConfig: need 1 <= min_rooms <= max_rooms, got {self.min_rooms}, {self.max_rooms}")
        if not 0 < self.min_extent <= self.max_extent:
            raise ValueError(f"HouseConfig: need 0 < min_extent <= max_extent, got {self.min_extent}, {self.max_extent}")
        if self.door_width_range[0] <= 2 * (self.agent_radius + self.walk_margin):
            raise ValueError(f"HouseConfig: doors narrower than the agent ({self.door_width_range[0]} m)")
        if self.min_room_side < 2 * (self.door_corner_margin + JAMB) + self.door_width_range[0]:
            raise ValueError("HouseConfig: min_room_side leaves no room for a doorway")
        if self.door_height >= self.wall_height:
            raise ValueError("HouseConfig: door_height must be below wall_height")
        if not 0 <= self.clutter_range[0] <= self.clutter_range[1]:
            raise ValueError(f"HouseConfig: need 0 <= clutter_range[0] <= clutter_range[1], got {self.clutter_range}")
        if not 0 < self.house_area_range[0] <= self.house_area_range[1]:
            raise ValueError(f"HouseConfig: need 0 < house_area_range[0] <= [1], got {self.house_area_range}")
        weights = self.footprint_shape_weights
        if len(weights) != len(FOOTPRINT_SHAPES) or min(weights) < 0 or sum(weights) <= 0:
            raise ValueError(f"HouseConfig: footprint_shape_weights needs {len(FOOTPRINT_SHAPES)} weights >= 0, some > 0")
        for name in ("hallway_probability", "open_plan_probability", "closet_probability", "extra_door_probability"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"HouseConfig: {name} must be within [0, 1]")
        if self.open_plan_max_width < self.door_width_range[1]:
            raise ValueError("HouseConfig: open_plan_max_width is narrower than a doorway")
        if self.closet_depth_range[0] - self.wall_thickness <= 2 * (self.agent_radius + self.walk_margin):
            raise ValueError(f"HouseConfig: closets shallower than the agent ({self.closet_depth_range[0]} m)")


def snap(value: float, step: float = 0.05) -> float:
    """``value`` rounded to a multiple of ``step`` (and to 4 decimals, so sums stay exact)."""
    return round(round(value / step) * step, 4)
