"""World speed: house generation, nav-grid builds, view points, top-down pictures, renderer frames/s.

Usage::

    .venv/bin/python benchmarks/world_speed.py                       # everything, about a minute
    .venv/bin/python benchmarks/world_speed.py --only render --frames 200 --size 256
    .venv/bin/python benchmarks/world_speed.py --only house navgrid --houses 10

What it measures, one process, one thread (``LP_NUM_THREADS``, ``OMP_NUM_THREADS``, ... default to 1,
set before numpy or a GL library loads; set them yourself to measure with more):

* ``house``: ``generate_house(seed)`` for seeds ``0 .. --houses - 1`` (seconds per house, and the
  triangle counts). Budget: 0.3 s a house on average.
* ``navgrid``: ``NavGrid.from_scene`` on a synthetic 15 x 15 m floor with 8 x 8 rooms' walls and
  300 boxes (median of ``--repeats`` builds; budget 0.5 s, measured about 0.1 s on an idle core),
  and on the first three generated houses.
* ``viewpoints``: ``object_view_points`` for every HM3D goal object of the first three houses, on a
  fresh grid per house (so the first object of a house pays the grid's camera-height occupancy);
  milliseconds per object. Budget: 250 ms an object.
* ``topdown``: ``draw_topdown`` of house 4 with every overlay (nav grid, view points, trajectory,
  waypoints, start), after one warm-up call that pays matplotlib's import; median of ``--repeats``.
  Budget: 1 s.
* ``render``: frames per second of ``Renderer.render`` (rgb + depth + ids read back, one camera a
  frame) on ``box_house_mesh()``, a house of boxes (about 13.5k triangles), the camera at its centre
  turning through a full circle over ``--frames`` frames at ``--size`` pixels square. Needs EGL.

These figures used to be wall-clock assertions in ``tests/world``; a test now fails on a bug, not
on a loaded machine, and the budgets above are what to compare these figures with. The last line of
output is one JSON object with every figure.
"""

from __future__ import annotations

import os

# One thread for every library that reads these, before numpy or a GL library is imported.
from imaginenav.core.threads import THREAD_ENV_VARS  # noqa: E402

for _name in THREAD_ENV_VARS:
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from imaginenav.world.config import SensorConfig  # noqa: E402
from imaginenav.world.scene import Material, MeshBuilder, Scene, SceneMesh  # noqa: E402

PARTS = ("house", "navgrid", "viewpoints", "topdown", "render")
BUDGETS = {"house_mean_s": 0.3, "navgrid_15m_s": 0.5, "view_points_ms_per_object": 250.0, "topdown_s": 1.0}
"""What each figure should stay below on an idle core (the bounds the tests used to assert, or the
budget their docstrings stated)."""


# ---------------------------------------------------------------------------------------------------
# Scenes
# ---------------------------------------------------------------------------------------------------


def box_house_mesh(
    rooms: tuple[int, int] = (3, 3), room_size: float = 4.0, objects_per_room: int = 24, seed: int = 0
) -> SceneMesh:
    """A benchmark house made of boxes: a grid of rooms with doorways, and table-like objects of
    five boxes each along the walls (about 13.5k triangles with the defaults)."""
    rng = np.random.default_rng(seed)
    builder = MeshBuilder()
    width, depth, height, thickness, door = rooms[0] * room_size, rooms[1] * room_size, 2.6, 0.1, 1.0
    builder.add_box([width / 2, -0.05, depth / 2], [width, 0.1, depth], (0.55, 0.42, 0.3), Material.WOOD)
    builder.add_box([width / 2, height + 0.05, depth / 2], [width, 0.1, depth], (0.92, 0.92, 0.9), Material.PAINT)
    for axis in (0, 1):  # axis 0: walls at x = const running along z; axis 1: the other way
        count_across, count_along = (rooms[0], rooms[1]) if axis == 0 else (rooms[1], rooms[0])
        for i in range(count_across + 1):
            for j in range(count_along):
                lo, hi = j * room_size, (j + 1) * room_size
                inner = 0 < i < count_across
                pieces = (
                    [(lo, (lo + hi - door) / 2, height / 2, height), ((lo + hi + door) / 2, hi, height / 2, height)]
                    if inner
                    else [(lo, hi, height / 2, height)]
                )
                if inner:
                    pieces.append(((lo + hi - door) / 2, (lo + hi + door) / 2, height - 0.3, 0.6))  # lintel
                material = Material.TILE if axis == 1 and inner else Material.PAINT
                for a, b, y, h in pieces:
                    along, across = (a + b) / 2, i * room_size
                    center = [across, y, along] if axis == 0 else [along, y, across]
                    size = [thickness, h, b - a] if axis == 0 else [b - a, h, thickness]
                    builder.add_box(center, size, (0.82, 0.82, 0.78), material)
    instance = 0
    for i in range(rooms[0]):
        for j in range(rooms[1]):
            for _ in range(objects_per_room):
                instance += 1
                side = int(rng.integers(4))
                along, off = rng.uniform(0.5, room_size - 0.5), rng.uniform(0.35, 1.0)
                cx = i * room_size + (along if side < 2 else (off if side == 2 else room_size - off))
                cz = j * room_size + (along if side >= 2 else (off if side == 0 else room_size - off))
                sx, sz, sy = rng.uniform(0.3, 0.8), rng.uniform(0.3, 0.8), rng.uniform(0.4, 1.0)
                color = rng.uniform(0.2, 0.9, 3)
                material, category = int(rng.integers(8)), int(rng.integers(1, 20))
                builder.add_box([cx, sy, cz], [sx, 0.05, sz], color, material, instance, category)
                for dx in (-1, 1):
                    for dz in (-1, 1):
                        leg = [cx + dx * (sx / 2 - 0.03), sy / 2, cz + dz * (sz / 2 - 0.03)]
                        builder.add_box(leg, [0.04, sy, 0.04], color, material, instance, category)
    return builder.build()


def walled_floor_15m() -> Scene:
    """A 15 x 15 m floor with the walls of 8 x 8 rooms (doorways at both ends of each) and 300
    randomly turned boxes up to 0.8 m: a large house's worth of rasterisation."""
    cats = {"floor": 1, "wall": 2, "box": 3}
    t, wall_height = 0.1, 2.5

    def box(lo: Sequence[float], hi: Sequence[float], category: int) -> None:
        lo_a, hi_a = np.asarray(lo, float), np.asarray(hi, float)
        b.add_box((lo_a + hi_a) / 2, hi_a - lo_a, (0.6, 0.6, 0.6), category=category)

    b = MeshBuilder()
    box((0, -0.05, 0), (15, 0.0, 15), cats["floor"])
    for k in range(9):
        p = k * 15 / 8
        for q in range(8):
            lo, hi = q * 15 / 8 + 0.45, (q + 1) * 15 / 8 - 0.45
            box((p - t / 2, 0.0, lo), (p + t / 2, wall_height, hi), cats["wall"])
            box((lo, 0.0, p - t / 2), (hi, wall_height, p + t / 2), cats["wall"])
    rng = np.random.default_rng(0)
    for k in range(300):
        x, z = rng.uniform(0.5, 14.5, 2)
        w, d, h = rng.uniform(0.2, 0.8, 3)
        b.add_box(
            (x, h / 2, z), (w, h, d), (0.5, 0.5, 0.5), category=cats["box"], instance=k + 1, yaw=float(rng.uniform(0, math.pi))
        )
    return Scene("walled_floor_15m", b.build(), [], [], [], dict(cats))


# ---------------------------------------------------------------------------------------------------
# Measurements
# ---------------------------------------------------------------------------------------------------


def measure_fps(mesh: SceneMesh, sensor: SensorConfig, n: int = 200) -> float:
    """Frames per second of ``Renderer.render`` (rgb + depth + ids, read back), one camera per frame.

    The camera stands at the mesh's bounding-box centre at camera height above its lowest point
    and turns through a full circle over the ``n`` frames (after a few warm-up frames).
    """
    from imaginenav.core.geometry import camera_to_world
    from imaginenav.world.render import Renderer, RendererInputError

    if n <= 0:
        raise RendererInputError(f"n must be positive, got {n}")
    lo, hi = mesh.bounds()
    position = [(lo[0] + hi[0]) / 2.0, float(lo[1]) + sensor.camera_height, (lo[2] + hi[2]) / 2.0]
    poses = [camera_to_world(position, 2.0 * np.pi * k / n) for k in range(n)]
    with Renderer(mesh, sensor) as renderer:
        renderer.render(poses[:5])
        start = time.perf_counter()
        for pose in poses:
            renderer.render([pose])
        elapsed = time.perf_counter() - start
    return n / elapsed


def _timed(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def bench_house(houses: int) -> dict[str, Any]:
    from imaginenav.world.house import generate_house

    seconds, triangles = [], []
    for seed in range(houses):
        scene, dt = _timed(generate_house, seed)
        seconds.append(dt)
        triangles.append(scene.mesh.num_triangles)
    return {
        "house_mean_s": round(statistics.fmean(seconds), 4),
        "house_max_s": round(max(seconds), 4),
        "house_triangles_mean": round(statistics.fmean(triangles), 1),
        "houses": houses,
    }


def bench_navgrid(repeats: int) -> dict[str, Any]:
    from imaginenav.world.house import generate_house
    from imaginenav.world.navgrid import NavGrid

    scene = walled_floor_15m()
    builds = [_timed(NavGrid.from_scene, scene)[1] for _ in range(repeats)]
    houses = [_timed(NavGrid.from_scene, generate_house(seed))[1] for seed in range(3)]
    return {"navgrid_15m_s": round(statistics.median(builds), 4), "navgrid_house_s": [round(s, 4) for s in houses]}


def bench_viewpoints() -> dict[str, Any]:
    from imaginenav.world.categories import GOAL_CATEGORIES_HM3D
    from imaginenav.world.house import generate_house
    from imaginenav.world.navgrid import NavGrid
    from imaginenav.world.viewpoints import object_view_points

    per_object, first_of_house = [], []
    for seed in range(3):
        scene = generate_house(seed)
        grid = NavGrid.from_scene(scene)
        goals = [o for o in scene.objects if o.category in GOAL_CATEGORIES_HM3D]
        for k, obj in enumerate(goals):
            dt = _timed(object_view_points, scene, grid, obj.instance_id)[1] * 1000.0
            (first_of_house if k == 0 else per_object).append(dt)
    return {
        "view_points_ms_per_object": round(statistics.fmean(per_object), 2),
        "view_points_ms_first_of_house": [round(v, 2) for v in first_of_house],
        "view_point_objects": len(per_object) + len(first_of_house),
    }


def bench_topdown(repeats: int) -> dict[str, Any]:
    from imaginenav.world.house import generate_house
    from imaginenav.world.topdown import draw_topdown

    house = generate_house(4)
    x0, z0, x1, z1 = house.meta["footprint"]
    cell = 0.1
    nav = np.zeros((int((z1 - z0) / cell), int((x1 - x0) / cell)), bool)
    nav[5:-5, 5:-5] = True
    room = house.rooms[0]
    centre = np.array([(room.xmin + room.xmax) / 2, (room.zmin + room.zmax) / 2])
    seconds = []
    with tempfile.TemporaryDirectory(prefix="world_speed_") as tmp:
        draw_topdown(house, Path(tmp) / "warm.png")
        for k in range(repeats):
            seconds.append(
                _timed(
                    draw_topdown,
                    house,
                    Path(tmp) / f"full_{k}.png",
                    navigable=nav,
                    grid_origin=(x0, z0),
                    grid_cell=cell,
                    view_points={"bed": np.array([[centre[0], 0.0, centre[1]], [centre[0] + 0.3, 0.0, centre[1]]])},
                    trajectory=np.array([centre, centre + 1.0, centre + [2.0, 0.5]]),
                    waypoints=[(*(centre + [0.5, -0.5]), False), (*(centre + [1.0, 1.0]), True)],
                    start=centre,
                    goal_category="bed",
                    title="episode 3",
                )[1]
            )
    return {"topdown_s": round(statistics.median(seconds), 4)}


def bench_render(frames: int, size: int, seed: int) -> dict[str, Any]:
    mesh = box_house_mesh(seed=seed)
    fps = measure_fps(mesh, SensorConfig(width=size, height=size), n=frames)
    return {"render_fps": round(fps, 1), "render_triangles": mesh.num_triangles, "render_size": size, "render_frames": frames}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=PARTS, default=list(PARTS), help="which parts to measure")
    parser.add_argument("--houses", type=int, default=20, help="houses generated for 'house'")
    parser.add_argument("--repeats", type=int, default=3, help="repeats of the navgrid and topdown measurements")
    parser.add_argument("--frames", type=int, default=200, help="rendered frames for 'render'")
    parser.add_argument("--size", type=int, default=256, help="square image side for 'render', pixels")
    parser.add_argument("--seed", type=int, default=0, help="seed of the box house for 'render'")
    args = parser.parse_args(argv)

    load_before = os.getloadavg()
    result: dict[str, Any] = {}
    if "house" in args.only:
        result.update(bench_house(args.houses))
        print(
            f"house generation: {result['house_mean_s'] * 1000:.0f} ms a house on average over {args.houses} "
            f"(max {result['house_max_s'] * 1000:.0f} ms), {result['house_triangles_mean']:.0f} triangles on average"
        )
    if "navgrid" in args.only:
        result.update(bench_navgrid(args.repeats))
        print(
            f"nav grid: {result['navgrid_15m_s'] * 1000:.0f} ms on the 15 m walled floor; houses 0-2: "
            f"{', '.join(f'{s * 1000:.0f}' for s in result['navgrid_house_s'])} ms"
        )
    if "viewpoints" in args.only:
        result.update(bench_viewpoints())
        print(
            f"view points: {result['view_points_ms_per_object']:.1f} ms an object "
            f"({result['view_point_objects']} goal objects; first of each house "
            f"{', '.join(f'{v:.0f}' for v in result['view_points_ms_first_of_house'])} ms)"
        )
    if "topdown" in args.only:
        result.update(bench_topdown(args.repeats))
        print(f"top-down picture with overlays: {result['topdown_s'] * 1000:.0f} ms")
    if "render" in args.only:
        result.update(bench_render(args.frames, args.size, args.seed))
        print(
            f"renderer: {result['render_triangles']} triangles, {args.size}x{args.size} rgb+depth+ids: "
            f"{result['render_fps']:.0f} frames/s"
        )
    load_after = os.getloadavg()
    over = [k for k, budget in BUDGETS.items() if k in result and result[k] > budget]
    if over:
        print(f"over budget: {', '.join(f'{k} {result[k]} > {BUDGETS[k]}' for k in over)} (check the load average)")
    result.update(
        {
            "budgets": {k: v for k, v in BUDGETS.items() if k in result},
            "over_budget": over,
            "threads": os.environ.get("LP_NUM_THREADS"),
            "cpu_count": os.cpu_count(),
            "load_average_before": [round(v, 2) for v in load_before],
            "load_average_after": [round(v, 2) for v in load_after],
        }
    )
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
