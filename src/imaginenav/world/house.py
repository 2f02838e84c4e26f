"""Procedural one-floor houses: a room layout, walls with doorways and windows, and furnished rooms.

``generate_house(seed)`` is deterministic: the same seed (and config) gives byte-identical mesh arrays
and equal annotations. The house is built in the habitat world frame (y up, metres), its footprint
centred on the origin of the floor plane (x, z).

How a house comes about:

1. Layout: a floor area is drawn (log-uniformly, small flats to large homes) and a footprint shape:
   a rectangle, or a main block with one or two wings (L, T, U), all within ``max_extent``. Each block
   is cut into axis-aligned rooms by recursive splits, the main block maybe along a hallway spine
   first (the rooms either side open off it). Room types follow sizes (the living room is the
   largest, bathrooms the smallest; larger homes get more bedrooms and bathrooms) and adjacency (the
   dining room and kitchen beside the living room). Some bedrooms lose a strip along one wall to a
   walk-in closet (``closet``), which may be narrower than ``min_room_side``.
2. Doors: a random spanning tree over rooms that share enough wall (biased the way homes are: off the
   hallway and the living room, not from a bathroom into the kitchen), plus sometimes one loop. It
   starts from the forced pairs: a closet's only door is to its bedroom (a dead end), and open-plan
   living/dining/kitchen pairs are joined by an opening nearly the shared wall's width.
3. Walls: each room paints its own half of every wall, so shared walls are two half-thickness boxes;
   doorways and windows (exterior stretches only: no room on the other side, whatever the
   footprint's shape) are gaps, with frames, glass and lintels.
4. Furniture: per room type, with the priors of real homes (``CATEGORY_ROOMS``): against walls with
   their backs to the wall, never overlapping, clear of a square in front of every door and of
   windows for tall things, each object one of its category's shape models (``world.furniture``);
   then clutter (boxes, bags, side tables, footstools, plants) along walls and in the open, and
   chairs left pulled out. Every placement is checked on a grid of the room: all door squares stay
   connected for an agent of ``agent_radius`` (plus a margin), and every object stays reachable.
5. Light: a per-house ``world.lighting.Lighting`` drawn from the seed, in ``meta['lighting']``.

The stages live in their own modules, each drawing from its own generator spawned from the seed:
``world.layout`` (steps 1-2 and the windows of 3), ``world.furnishing`` (4), ``world.structure`` (the
meshes of 3); the category tables are ``world.categories``, the settings ``world.house_config``.
This module puts them together and re-exports the names that used to live here.

Instance ids: objects get 1, 2, ... in placement order; the building (floor, wall, ceiling, window,
door_frame) has instance 0 and its category id.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import asdict

import numpy as np

# Re-exported for the old import paths (``from imaginenav.world.house import CATEGORIES``).
from imaginenav.world.categories import CATEGORIES, CATEGORY_ROOMS, GOAL_CATEGORIES_HM3D, ROOM_TYPES
from imaginenav.world.furnishing import RoomFurnisher, goal_top_up
from imaginenav.world.furniture import build_object
from imaginenav.world.house_config import HouseConfig, HouseGenerationError
from imaginenav.world.layout import place_doors, place_windows, plan_layout
from imaginenav.world.lighting import LIGHTING_META_KEY, draw_lighting
from imaginenav.world.scene import MeshBuilder, ObjectAnnotation, Room, Scene
from imaginenav.world.structure import add_structure

__all__ = [
    "CATEGORIES",
    "GOAL_CATEGORIES_HM3D",
    "ROOM_TYPES",
    "CATEGORY_ROOMS",
    "HouseConfig",
    "HouseGenerationError",
    "generate_house",
    "GENERATOR_VERSION",
]

logger = logging.getLogger(__name__)

GENERATOR_VERSION = 4
"""The house generator's version, in every house's ``meta`` and every dataset's manifest: 2 added
shape models, clutter and light; 3 HM3D-scale layouts; 4 home-sized doorways (0.75-1.0 m) and
denser clutter. Raise it whenever the same seed gives
another house."""


def generate_house(seed: int, config: HouseConfig | None = None, scene_id: str | None = None) -> Scene:
    """A furnished one-floor house, the same for the same ``seed`` and ``config``."""
    cfg = config or HouseConfig()
    cfg.validate()
    seed = int(seed)
    # A fourth child for the light: the first three streams stay what they were.
    layout_seq, furnish_seq, look_seq, light_seq = np.random.SeedSequence(seed).spawn(4)
    layout_rng = np.random.default_rng(layout_seq)
    plan = plan_layout(layout_rng, cfg, seed)
    rects, types = plan.rects, plan.types
    room_ids = [f"room_{k}" for k in range(len(rects))]
    doors = place_doors(layout_rng, cfg, plan.connections, room_ids)
    windows = place_windows(layout_rng, cfg, rects, types)

    furnish_rng = np.random.default_rng(furnish_seq)
    furnishers = []
    for k, rect in enumerate(rects):
        room_doors = [d for d in doors if room_ids[k] in d.rooms]
        f = RoomFurnisher(rect, types[k], room_doors, [w for w in windows if w.room == k], cfg, furnish_rng)
        f.furnish()
        furnishers.append(f)
    goal_top_up(furnishers, types, cfg)

    look_rng = np.random.default_rng(look_seq)
    builder = MeshBuilder()
    add_structure(builder, look_rng, cfg, rects, types, doors, windows)
    objects: list[ObjectAnnotation] = []
    for k, f in enumerate(furnishers):
        for item in f.items:
            instance = len(objects) + 1
            center, size = build_object(
                item.category,
                builder,
                (item.x, item.z),
                item.yaw,
                instance,
                CATEGORIES[item.category],
                look_rng,
                width=item.width,
                depth=item.depth,
                height=item.height,
                base=item.base,
                **{key: v for key, v in item.style.items() if key != "side"},
            )
            yaw = math.remainder(item.yaw, 2 * math.pi)
            objects.append(
                ObjectAnnotation(
                    instance,
                    item.category,
                    room_ids[k],
                    [round(float(v), 6) for v in center],
                    [round(float(v), 6) for v in size],
                    math.pi if yaw == -math.pi else float(yaw),
                    str(item.style.get("model") or ""),
                )
            )
    rooms = [Room(room_ids[k], types[k], *rects[k]) for k in range(len(rects))]
    meta = {
        "generator": "imaginenav.world.house",
        "generator_version": GENERATOR_VERSION,
        "footprint": list(plan.bounds),
        "footprint_blocks": [list(b) for b in plan.blocks],
        "footprint_shape": plan.shape,
        "wall_height": cfg.wall_height,
        "wall_thickness": cfg.wall_thickness,
        "door_height": cfg.door_height,
        "windows": [w.to_dict(room_ids) for w in windows],
        # Through JSON so that the meta equals itself after an export and a load (tuples become lists).
        "config": json.loads(json.dumps(asdict(cfg))),
    }
    if cfg.vary_lighting:
        meta[LIGHTING_META_KEY] = draw_lighting(np.random.default_rng(light_seq)).to_dict()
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
    logger.debug(
        "house %s: %d rooms, %d objects, %d triangles", scene.scene_id, len(rooms), len(objects), scene.mesh.num_triangles
    )
    return scene
