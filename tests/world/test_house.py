"""Procedural houses: determinism, layout sanity, priors of real homes, walkability, mesh ids."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest
from scipy import ndimage

from imaginenav.world.config import SimConfig
from imaginenav.world.dataset import house_seed
from imaginenav.world.furniture import FURNITURE_BUILDERS, MODELS, SIZE_RANGES, build_object, footprint_aabb, sample_size
from imaginenav.world.house import (
    CATEGORIES,
    CATEGORY_ROOMS,
    GOAL_CATEGORIES_HM3D,
    ROOM_TYPES,
    HouseConfig,
    generate_house,
)
from imaginenav.world.house_config import FOOTPRINT_SHAPES
from imaginenav.world.layout import _footprint as plan_footprint
from imaginenav.world.navgrid import NavGrid
from imaginenav.world.scene import STRUCTURE_CATEGORIES, Material, MeshBuilder

SEEDS = list(range(8))
"""Default (HM3D-scale) houses; each takes about a second to make."""
TOL = 1e-4
REACH_SEEDS = 6


@pytest.fixture(scope="module")
def houses():
    return {seed: generate_house(seed) for seed in SEEDS}


def _footprint(obj):
    x, _, z = obj.center
    sx, _, sz = obj.size
    return (x - sx / 2, z - sz / 2, x + sx / 2, z + sz / 2)


def _overlap(a, b, tol=0.0):
    return a[0] < b[2] - tol and b[0] < a[2] - tol and a[1] < b[3] - tol and b[1] < a[3] - tol


def test_category_table_is_fixed_and_complete():
    assert set(GOAL_CATEGORIES_HM3D) == {"chair", "bed", "plant", "toilet", "tv_monitor", "sofa"}
    for name in (
        *GOAL_CATEGORIES_HM3D,
        "table",
        "cabinet",
        "shelf",
        "sink",
        "bathtub",
        "counter",
        "fridge",
        "lamp",
        "rug",
        "desk",
        "nightstand",
        "wardrobe",
        "stove",
        *STRUCTURE_CATEGORIES,
    ):
        assert name in CATEGORIES, name
    ids = list(CATEGORIES.values())
    assert min(ids) == 1 and len(set(ids)) == len(ids)
    assert set(CATEGORY_ROOMS) | set(STRUCTURE_CATEGORIES) == set(CATEGORIES)
    assert set(FURNITURE_BUILDERS) == set(CATEGORY_ROOMS)


def test_same_seed_gives_identical_house():
    a, b = generate_house(123), generate_house(123)
    for f in ("positions", "normals", "colors", "material", "instance", "category"):
        x, y = getattr(a.mesh, f), getattr(b.mesh, f)
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), f
    assert a.objects == b.objects and a.rooms == b.rooms and a.doors == b.doors and a.meta == b.meta
    assert a.scene_id == "house_123" and a.seed == 123


def test_different_seeds_differ(houses):
    a, b = houses[0], houses[1]
    assert a.mesh.positions.shape != b.mesh.positions.shape or not np.array_equal(a.mesh.positions, b.mesh.positions)
    assert [r.to_dict() for r in a.rooms] != [r.to_dict() for r in b.rooms]


def test_scene_id_and_config_are_used():
    s = generate_house(5, HouseConfig(min_rooms=3, max_rooms=3), scene_id="custom")
    assert s.scene_id == "custom" and len(s.rooms) == 3


def _inside(rect, block, tol=1e-6):
    return block[0] - tol <= rect[0] and rect[2] <= block[2] + tol and block[1] - tol <= rect[1] and rect[3] <= block[3] + tol


def test_room_count_extent_and_tiling(houses):
    counts = set()
    cfg = HouseConfig()
    for seed in SEEDS:
        s = houses[seed]
        assert cfg.min_rooms <= len(s.rooms) <= cfg.max_rooms
        counts.add(len(s.rooms))
        x0, z0, x1, z1 = s.meta["footprint"]
        assert x1 - x0 <= cfg.max_extent + 1e-6 and z1 - z0 <= cfg.max_extent + 1e-6
        lo, hi = s.mesh.bounds()
        assert lo[0] >= x0 - 1e-4 and lo[2] >= z0 - 1e-4 and hi[0] <= x1 + 1e-4 and hi[2] <= z1 + 1e-4
        blocks = s.meta["footprint_blocks"]
        assert s.meta["footprint_shape"] in FOOTPRINT_SHAPES
        assert (len(blocks) == 1) == (s.meta["footprint_shape"] == "rect")
        # The rooms tile the blocks: each lies in one block, none overlap, and the areas add up.
        area = sum((r.xmax - r.xmin) * (r.zmax - r.zmin) for r in s.rooms)
        assert area == pytest.approx(sum((b[2] - b[0]) * (b[3] - b[1]) for b in blocks), abs=1e-6)
        for i, a in enumerate(s.rooms):
            assert a.room_type in ROOM_TYPES
            rect = (a.xmin, a.zmin, a.xmax, a.zmax)
            assert any(_inside(rect, b) for b in blocks), (seed, a.room_id)
            least = {"hallway": 1.25, "closet": cfg.closet_depth_range[0] - 1e-6}.get(a.room_type, 2.3)
            assert min(a.xmax - a.xmin, a.zmax - a.zmin) >= least, (seed, a.room_type)
            for b in s.rooms[i + 1 :]:
                assert not _overlap(rect, (b.xmin, b.zmin, b.xmax, b.zmax), 1e-6)
        types = [r.room_type for r in s.rooms]
        assert types.count("living_room") == 1 and "bedroom" in types and "bathroom" in types
        bath = min((r for r in s.rooms if r.room_type == "bathroom"), key=lambda r: (r.xmax - r.xmin) * (r.zmax - r.zmin))
        living = next(r for r in s.rooms if r.room_type == "living_room")
        assert (bath.xmax - bath.xmin) * (bath.zmax - bath.zmin) <= (living.xmax - living.xmin) * (living.zmax - living.zmin)
    assert len(counts) >= 3, "room counts should vary with the seed"


# The layouts the generator made before HM3D-scale houses (commit 710df25), which compact() keeps.
_BEFORE = {
    0: ([-5.25, -4.4, 5.25, 4.4], ["bedroom", "kitchen", "bathroom", "office", "dining_room", "living_room", "hallway"]),
    1: ([-3.25, -2.85, 3.25, 2.85], ["bedroom", "bathroom", "living_room"]),
}


def test_compact_config_gives_small_rectangular_houses():
    for seed in range(2):
        s = generate_house(seed, HouseConfig.compact())
        assert (s.meta["footprint"], [r.room_type for r in s.rooms]) == _BEFORE[seed]
        x0, z0, x1, z1 = s.meta["footprint"]
        assert 3 <= len(s.rooms) <= 8 and x1 - x0 <= 15.0 + 1e-6 and z1 - z0 <= 15.0 + 1e-6
        assert s.meta["footprint_shape"] == "rect" and "closet" not in {r.room_type for r in s.rooms}


def test_footprints_are_not_all_rectangles():
    cfg = HouseConfig()
    shapes = set()
    for seed in range(40):
        blocks, shape, _ = plan_footprint(np.random.default_rng(seed), cfg)
        shapes.add(shape)
        for a in range(len(blocks)):
            for b in range(a + 1, len(blocks)):
                assert not _overlap(blocks[a], blocks[b], 1e-6)
    assert shapes == set(FOOTPRINT_SHAPES)


def test_closets_are_dead_ends_and_open_plan_rooms_join_widely(houses):
    closets = wide = 0
    for seed in SEEDS:
        s = houses[seed]
        types = {r.room_id: r.room_type for r in s.rooms}
        for r in s.rooms:
            if r.room_type == "closet":
                closets += 1
                doors = [d for d in s.doors if r.room_id in d.rooms]
                assert len(doors) == 1, f"seed {seed}: closet {r.room_id} has {len(doors)} doors"
                other = next(x for x in doors[0].rooms if x != r.room_id)
                assert types[other] == "bedroom"
        for d in s.doors:
            if d.width > 1.2 + 1e-6:
                wide += 1
                assert {types[x] for x in d.rooms} <= {"living_room", "dining_room", "kitchen"}, (seed, d.rooms)
    assert closets >= 2 and wide >= 2


def _exterior(scene, axis, line, lo, hi, room_id):
    """Whether the stretch [lo, hi] of room_id's wall on ``line`` has no other room beyond it."""
    for r in scene.rooms:
        if r.room_id == room_id:
            continue
        if axis == "x" and (abs(r.zmin - line) < 1e-6 or abs(r.zmax - line) < 1e-6):
            if r.xmin < hi - 1e-6 and lo + 1e-6 < r.xmax:
                return False
        if axis == "z" and (abs(r.xmin - line) < 1e-6 or abs(r.xmax - line) < 1e-6):
            if r.zmin < hi - 1e-6 and lo + 1e-6 < r.zmax:
                return False
    return True


def test_rooms_connected_through_doors(houses):
    for seed in SEEDS:
        s = houses[seed]
        rooms = {r.room_id: r for r in s.rooms}
        graph = {rid: set() for rid in rooms}
        for door in s.doors:
            a, b = (rooms[r] for r in door.rooms)
            assert HouseConfig().door_width_range[0] - 1e-6 <= door.width <= HouseConfig().open_plan_max_width + 1e-6
            half = door.width / 2
            if door.axis == "x":  # wall along x at z = door.z
                assert abs((a.zmax if abs(a.zmax - door.z) < 1e-6 else a.zmin) - door.z) < 1e-6
                assert abs((b.zmin if abs(b.zmin - door.z) < 1e-6 else b.zmax) - door.z) < 1e-6
                for r in (a, b):
                    assert r.xmin + 0.2 <= door.x - half and door.x + half <= r.xmax - 0.2
            else:
                assert abs((a.xmax if abs(a.xmax - door.x) < 1e-6 else a.xmin) - door.x) < 1e-6
                assert abs((b.xmin if abs(b.xmin - door.x) < 1e-6 else b.xmax) - door.x) < 1e-6
                for r in (a, b):
                    assert r.zmin + 0.2 <= door.z - half and door.z + half <= r.zmax - 0.2
            graph[a.room_id].add(b.room_id)
            graph[b.room_id].add(a.room_id)
        start = s.rooms[0].room_id
        seen, queue = {start}, deque([start])
        while queue:
            for nxt in graph[queue.popleft()]:
                if nxt not in seen:
                    seen.add(nxt)
                    queue.append(nxt)
        assert seen == set(rooms), f"seed {seed}: rooms {set(rooms) - seen} unreachable"
        assert len(s.doors) >= len(s.rooms) - 1


def test_windows_on_exterior_walls(houses):
    non_rect = 0
    for seed in SEEDS:
        s = houses[seed]
        non_rect += s.meta["footprint_shape"] != "rect"
        for w in s.meta["windows"]:
            room = next(r for r in s.rooms if r.room_id == w["room"])
            assert room.room_type != "closet"
            line, c = (w["z"], w["x"]) if w["axis"] == "x" else (w["x"], w["z"])
            on_room = (
                abs(line - (room.zmin if w["axis"] == "x" else room.xmin)) < 1e-6
                or abs(line - (room.zmax if w["axis"] == "x" else room.xmax)) < 1e-6
            )
            assert on_room, (seed, w)
            assert _exterior(s, w["axis"], line, c - w["width"] / 2, c + w["width"] / 2, room.room_id), (seed, w)
            assert w["sill"] < w["top"] <= s.meta["wall_height"]
    assert non_rect >= 2, "the checked houses should include non-rectangular footprints"
    assert sum(len(houses[seed].meta["windows"]) for seed in SEEDS) >= 2 * len(SEEDS)


@pytest.mark.slow
def test_house_scale_on_the_test_split():
    """HM3D's scale: 112.5 m^2 navigable per scene on average; we aim higher, with small flats and big homes."""
    sim = SimConfig()
    areas, rooms = [], []
    for i in range(6):
        s = generate_house(house_seed(0, "test", i))
        grid = NavGrid.from_scene(s, cell=sim.grid_cell, agent_radius=sim.agent_radius, agent_height=sim.agent_height)
        areas.append(float(grid.component_sizes[grid.largest_component]) * sim.grid_cell**2)
        rooms.append(len(s.rooms))
    assert np.mean(areas) >= 112.5 and min(areas) < 90 and max(areas) > 150, areas
    assert np.mean(rooms) >= 8 and max(rooms) <= 20, rooms


def test_objects_follow_room_priors(houses):
    goal_counts = []
    for seed in SEEDS:
        s = houses[seed]
        room_type = {r.room_id: r.room_type for r in s.rooms}
        for o in s.objects:
            assert o.category in CATEGORY_ROOMS, o.category
            assert room_type[o.room] in CATEGORY_ROOMS[o.category], (seed, o.category, room_type[o.room])
        for cat, allowed in (
            ("toilet", {"bathroom"}),
            ("bed", {"bedroom"}),
            ("sofa", {"living_room"}),
            ("bathtub", {"bathroom"}),
            ("stove", {"kitchen"}),
            ("fridge", {"kitchen"}),
        ):
            assert all(room_type[o.room] in allowed for o in s.objects_of(cat))
        goal_counts.append(len(set(s.object_categories()) & set(GOAL_CATEGORIES_HM3D)))
        # Every bathroom has a toilet, every living room a sofa; most bedrooms have a bed.
        for r in s.rooms:
            here = {o.category for o in s.objects if o.room == r.room_id}
            if r.room_type == "bathroom":
                assert "toilet" in here, (seed, r.room_id)
            if r.room_type == "living_room":
                assert "sofa" in here, (seed, r.room_id)
            if r.room_type == "kitchen":
                assert {"stove", "sink"} <= here, (seed, r.room_id)
    assert min(goal_counts) >= 4
    bedrooms = [(seed, r) for seed in SEEDS for r in houses[seed].rooms if r.room_type == "bedroom"]
    with_bed = sum(any(o.room == r.room_id and o.category == "bed" for o in houses[seed].objects) for seed, r in bedrooms)
    assert with_bed >= 0.9 * len(bedrooms)


def test_tv_faces_into_the_room_and_things_stand_on_supports(houses):
    for seed in SEEDS:
        s = houses[seed]
        rooms = {r.room_id: r for r in s.rooms}
        for o in s.objects:
            bottom = o.center[1] - o.size[1] / 2
            if o.model == "wall":
                # A hung television: its footprint touches one of its room's walls (inner face).
                r, fp, t = rooms[o.room], _footprint(o), 0.05 + 1e-3
                gaps = (fp[0] - r.xmin, fp[1] - r.zmin, r.xmax - fp[2], r.zmax - fp[3])
                assert bottom > 0.5 and min(gaps) < t, (seed, gaps)
                continue
            if bottom > 0.05 and o.category != "picture":
                # Stands on something: its footprint lies within a lower object's footprint whose top it touches.
                supports = [p for p in s.objects if p is not o and abs(p.center[1] + p.size[1] / 2 - bottom) < 0.02]
                fp = _footprint(o)
                assert any(
                    _footprint(p)[0] - 1e-3 <= fp[0]
                    and fp[2] <= _footprint(p)[2] + 1e-3
                    and _footprint(p)[1] - 1e-3 <= fp[1]
                    and fp[3] <= _footprint(p)[3] + 1e-3
                    for p in supports
                ), (seed, o.category)
        rooms = {r.room_id: r for r in s.rooms}
        for tv in s.objects_of("tv_monitor"):
            r = rooms[tv.room]
            forward = np.array([-math.sin(tv.yaw), -math.cos(tv.yaw)])
            to_centre = np.array([(r.xmin + r.xmax) / 2 - tv.center[0], (r.zmin + r.zmax) / 2 - tv.center[2]])
            assert forward @ to_centre > 0, f"seed {seed}: a television faces the wall"


def test_objects_do_not_overlap(houses):
    tol = 0.005
    for seed in SEEDS:
        s = houses[seed]
        lo = np.array([np.asarray(o.center) - np.asarray(o.size) / 2 for o in s.objects])
        hi = np.array([np.asarray(o.center) + np.asarray(o.size) / 2 for o in s.objects])
        inter = np.minimum(hi[:, None, :], hi[None, :, :]) - np.maximum(lo[:, None, :], lo[None, :, :])
        overlapping = (inter > tol).all(axis=2)
        np.fill_diagonal(overlapping, False)
        pairs = [(s.objects[i].category, s.objects[j].category) for i, j in zip(*np.nonzero(overlapping)) if i < j]
        assert not pairs, f"seed {seed}: overlapping objects {pairs}"


def test_objects_inside_their_rooms(houses):
    for seed in SEEDS:
        s = houses[seed]
        t = s.meta["wall_thickness"]
        rooms = {r.room_id: r for r in s.rooms}
        for o in s.objects:
            r = rooms[o.room]
            x0, z0, x1, z1 = _footprint(o)
            assert x0 >= r.xmin + t / 2 - TOL and x1 <= r.xmax - t / 2 + TOL, (seed, o.category)
            assert z0 >= r.zmin + t / 2 - TOL and z1 <= r.zmax - t / 2 + TOL, (seed, o.category)
            assert o.center[1] - o.size[1] / 2 >= -TOL and o.center[1] + o.size[1] / 2 <= s.meta["wall_height"]


def test_door_squares_are_clear(houses):
    for seed in SEEDS:
        s = houses[seed]
        rooms = {r.room_id: r for r in s.rooms}
        for door in s.doors:
            half = max(0.5, door.width / 2)
            for rid in door.rooms:
                r = rooms[rid]
                if door.axis == "x":
                    into = 1.0 if abs(r.zmin - door.z) < 1e-6 else -1.0
                    square = (door.x - half, min(door.z, door.z + into), door.x + half, max(door.z, door.z + into))
                else:
                    into = 1.0 if abs(r.xmin - door.x) < 1e-6 else -1.0
                    square = (min(door.x, door.x + into), door.z - half, max(door.x, door.x + into), door.z + half)
                for o in s.objects:
                    if o.center[1] - o.size[1] / 2 < 2.0:
                        assert not _overlap(_footprint(o), square, 1e-6), f"seed {seed}: {o.category} blocks a door"


def _walkable_grid(scene, cell=0.05, radius=0.18, band=(0.05, 0.88)):
    """Independent of the generator: rasterise every triangle in the agent's height band, inflate by radius."""
    x0, z0, x1, z1 = scene.meta["footprint"]
    nx, nz = int(math.ceil((x1 - x0) / cell)), int(math.ceil((z1 - z0) / cell))
    occupied = np.zeros((nz, nx), bool)
    tris = scene.mesh.triangles()
    y = tris[:, :, 1]
    keep = (y.max(axis=1) > band[0]) & (y.min(axis=1) < band[1])
    for tri in tris[keep]:
        j0, j1 = np.floor((tri[:, 0].min() - x0) / cell), np.floor((tri[:, 0].max() - x0) / cell)
        i0, i1 = np.floor((tri[:, 2].min() - z0) / cell), np.floor((tri[:, 2].max() - z0) / cell)
        occupied[max(int(i0), 0) : int(i1) + 1, max(int(j0), 0) : int(j1) + 1] = True
    distance = ndimage.distance_transform_edt(~occupied) * cell
    # Only floor inside the rooms: the empty part of a winged footprint's bounding box is outdoors
    # (and can be larger than the house's walkable area).
    jj, ii = np.meshgrid(x0 + (np.arange(nx) + 0.5) * cell, z0 + (np.arange(nz) + 0.5) * cell)
    indoors = np.zeros_like(occupied)
    for r in scene.rooms:
        indoors |= (jj >= r.xmin) & (jj <= r.xmax) & (ii >= r.zmin) & (ii <= r.zmax)
    free = (distance > radius + cell / 2) & indoors
    return free, (x0, z0)


def test_every_room_and_object_reachable_by_the_agent(houses):
    cell = 0.05
    for seed in SEEDS[:REACH_SEEDS]:
        s = houses[seed]
        free, (gx, gz) = _walkable_grid(s, cell)
        labels, _ = ndimage.label(free)
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0
        main = labels == int(np.argmax(sizes))

        def cells(rect, grow=0.0):
            j0 = max(int(math.floor((rect[0] - grow - gx) / cell)), 0)
            j1 = int(math.ceil((rect[2] + grow - gx) / cell))
            i0 = max(int(math.floor((rect[1] - grow - gz) / cell)), 0)
            i1 = int(math.ceil((rect[3] + grow - gz) / cell))
            return main[i0:i1, j0:j1]

        for r in s.rooms:
            assert cells((r.xmin, r.zmin, r.xmax, r.zmax)).any(), f"seed {seed}: {r.room_type} {r.room_id} unreachable"
        for o in s.objects:
            if o.category == "picture":
                continue  # hung on walls, above sofas and beds; seen from afar, not a goal
            assert cells(_footprint(o), 1.0).any(), f"seed {seed}: {o.category} {o.instance_id} unreachable"


def test_mesh_ids_match_annotations(houses):
    structure_ids = {CATEGORIES[c] for c in STRUCTURE_CATEGORIES}
    for seed in SEEDS[:8]:
        s = houses[seed]
        m = s.mesh
        n = m.num_triangles
        for f in ("positions", "normals", "colors"):
            assert getattr(m, f).shape == (3 * n, 3) and getattr(m, f).dtype == np.float32
        for f in ("material", "instance", "category"):
            arr = getattr(m, f)
            assert arr.shape == (3 * n,) and arr.dtype == np.int32
            assert (arr.reshape(-1, 3) == arr.reshape(-1, 3)[:, :1]).all(), f"{f} varies within a triangle"
        assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-4)
        assert m.colors.min() >= 0.0 and m.colors.max() <= 1.0
        assert set(np.unique(m.material).tolist()) <= set(range(8))
        inst, cat = m.triangle_instance(), m.triangle_category()
        assert set(np.unique(cat[inst == 0]).tolist()) <= structure_ids
        assert sorted(o.instance_id for o in s.objects) == list(range(1, len(s.objects) + 1))
        assert set(np.unique(inst).tolist()) == set(range(len(s.objects) + 1))
        tris = m.triangles()
        for o in s.objects:
            mask = inst == o.instance_id
            assert (cat[mask] == CATEGORIES[o.category]).all()
            pts = tris[mask].reshape(-1, 3)
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            assert np.allclose((lo + hi) / 2, o.center, atol=1e-4) and np.allclose(hi - lo, o.size, atol=1e-4)
        assert s.categories == CATEGORIES


def test_floor_materials_by_room_type(houses):
    expected = {
        "living_room": Material.WOOD,
        "bedroom": Material.WOOD,
        "office": Material.WOOD,
        "dining_room": Material.WOOD,
        "bathroom": Material.TILE,
        "kitchen": Material.TILE,
    }
    for seed in SEEDS[:8]:
        s = houses[seed]
        cat = s.mesh.triangle_category()
        centres = s.mesh.triangles().mean(axis=1)
        floor_mat = s.mesh.material[::3]
        floor = cat == CATEGORIES["floor"]
        for r in s.rooms:
            inside = floor & (centres[:, 0] > r.xmin + 0.01) & (centres[:, 0] < r.xmax - 0.01)
            inside &= (centres[:, 2] > r.zmin + 0.01) & (centres[:, 2] < r.zmax - 0.01)
            assert inside.any()
            if r.room_type in expected:
                assert (floor_mat[inside] == expected[r.room_type]).all(), (seed, r.room_type)


def test_generation_is_sized(houses):
    """(Its speed: ``benchmarks/world_speed.py --only house``.)"""
    triangles = [houses[seed].mesh.num_triangles for seed in SEEDS]
    assert 1500 <= min(triangles) and max(triangles) <= 30000, triangles


def test_config_validation():
    with pytest.raises(ValueError, match="min_rooms"):
        generate_house(0, HouseConfig(min_rooms=5, max_rooms=4))
    with pytest.raises(ValueError, match="narrower than the agent"):
        generate_house(0, HouseConfig(door_width_range=(0.3, 0.4)))


@pytest.mark.parametrize("category", sorted(FURNITURE_BUILDERS))
def test_furniture_stays_in_its_footprint(category):
    rng = np.random.default_rng(0)
    variants = [None] + [k[len(category) + 1 :] for k in SIZE_RANGES if k.startswith(category + "_")]
    # Every size variant with its first model, then every shape model with its own sizes.
    shapes = [(variant, None) for variant in variants] + [(None, model) for model in MODELS.get(category, ())]
    for variant, model in shapes:
        for yaw in (0.0, math.pi / 2, math.pi, -math.pi / 2, 0.7):
            w, d, h = sample_size(category, rng, variant, model)
            builder = MeshBuilder()
            style = {} if model is None else {"model": model}
            centre, size = build_object(
                category, builder, (1.0, -2.0), yaw, 7, CATEGORIES[category], rng, width=w, depth=d, height=h, base=0.3, **style
            )
            mesh = builder.build()
            assert 10 <= mesh.num_triangles <= 400, (category, model, mesh.num_triangles)
            assert (mesh.instance == 7).all() and (mesh.category == CATEGORIES[category]).all()
            pts = mesh.positions
            assert np.allclose(pts.min(axis=0), centre - size / 2, atol=1e-5)
            fx0, fz0, fx1, fz1 = footprint_aabb(1.0, -2.0, yaw, w, d)
            assert pts[:, 0].min() >= fx0 - 1e-4 and pts[:, 0].max() <= fx1 + 1e-4, (category, model, yaw)
            assert pts[:, 2].min() >= fz0 - 1e-4 and pts[:, 2].max() <= fz1 + 1e-4
            assert pts[:, 1].min() >= 0.3 - 1e-4 and pts[:, 1].max() <= 0.3 + h + 1e-4
            if category == "rug":
                assert size[1] < 0.02


def test_builders_vary_colour_with_rng():
    colours = set()
    for k in range(6):
        builder = MeshBuilder()
        build_object("sofa", builder, (0.0, 0.0), 0.0, 1, 1, np.random.default_rng(k), width=2.0, depth=0.9, height=0.85)
        colours.add(tuple(np.round(builder.build().colors.mean(axis=0), 3)))
    assert len(colours) >= 3


def test_goal_categories_come_in_several_models_and_clutter_occludes(houses):
    from imaginenav.world.categories import CLUTTER_CATEGORIES

    models: dict[str, set[str]] = {}
    clutter, in_open = 0, 0
    for seed in SEEDS:
        s = houses[seed]
        rooms = {r.room_id: r for r in s.rooms}
        for o in s.objects:
            models.setdefault(o.category, set()).add(o.model)
            if o.category in CATEGORIES and o.category in MODELS:
                assert o.model in MODELS[o.category], (seed, o.category, o.model)
            if o.category in CLUTTER_CATEGORIES:
                clutter += 1
                r, fp = rooms[o.room], _footprint(o)
                # Away from every wall (inner faces 0.05 inside the room's rectangle).
                in_open += min(fp[0] - r.xmin, fp[1] - r.zmin, r.xmax - fp[2], r.zmax - fp[3]) > 0.3
    for category in GOAL_CATEGORIES_HM3D:
        # A house has about one sofa, so eight houses show at least two of its models; the rest three.
        least = 2 if category == "sofa" else 3
        assert len(models.get(category, set())) >= least, (category, models.get(category))
    assert clutter >= 2 * len(SEEDS) and in_open >= len(SEEDS) // 2, (clutter, in_open)
    assert set(CLUTTER_CATEGORIES) <= set(models)
    # Some chairs stand pulled out and askew (not at a right angle to the walls).
    askew = [o for seed in SEEDS for o in houses[seed].objects_of("chair") if abs(math.remainder(o.yaw, math.pi / 2)) > 0.05]
    assert len(askew) >= 5


def test_lighting_is_drawn_per_house(houses):
    from imaginenav.world.lighting import LIGHTING_META_KEY, Lighting

    lights = [Lighting.from_meta(houses[seed].meta) for seed in SEEDS[:5]]
    assert all(LIGHTING_META_KEY in houses[seed].meta for seed in SEEDS[:5])
    assert len({(light.sun_direction, light.tint, light.ambient) for light in lights}) == 5
    assert all(light != Lighting() for light in lights)
    plain = generate_house(3, HouseConfig(vary_lighting=False))
    assert LIGHTING_META_KEY not in plain.meta and Lighting.from_meta(plain.meta) == Lighting()
    # The light has a stream of its own: the house is the same with or without it.
    assert plain.objects == houses[3].objects and np.array_equal(plain.mesh.positions, houses[3].mesh.positions)
