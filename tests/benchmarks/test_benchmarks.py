"""The benchmark scripts' moving parts (not their timings): the random walk, the jobs, the step cap."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def _load(name: str):
    """A benchmark script as a module (benchmarks/ is not a package)."""
    spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_random_walk_is_mostly_forward_and_turns_away_when_blocked():
    sim_speed = _load("sim_speed")
    walk = sim_speed.RandomWalk(seed=3)
    free = [walk.next(blocked=False) for _ in range(2000)]
    assert 0.75 < free.count("forward") / len(free) < 0.95
    assert free.count("left") > 0 and free.count("right") > 0
    # A blocked forward step is followed by 1-3 turns the same way, never by a forward step.
    for _ in range(50):
        first = walk.next(blocked=True)
        assert first in ("left", "right")
        run = [first]
        while True:
            move = walk.next(blocked=False)
            if move != first:
                break
            run.append(move)
        assert 1 <= len(run) <= 6  # the queued turns, plus at most a few random ones the same way


def test_random_walk_is_seeded():
    sim_speed = _load("sim_speed")
    a, b = sim_speed.RandomWalk(seed=7), sim_speed.RandomWalk(seed=7)
    blocked = [i % 9 == 0 for i in range(300)]
    assert [a.next(x) for x in blocked] == [b.next(x) for x in blocked]


@pytest.mark.slow  # CI time: the benchmark scripts' real jobs are exercised when their figures are taken
def test_real_jobs_carry_the_method_the_dataset_and_the_step_cap(builtin_dataset):
    eval_scaling = _load("eval_scaling")
    jobs = eval_scaling.make_jobs(
        3, real=True, work=0, run_seed=0, dataset_root=builtin_dataset, split="val", method="uniform-warp", max_steps=7
    )
    assert [j.episode_id for j in jobs] == ["0", "1", "2"]
    assert {j.method for j in jobs} == {"uniform-warp"}
    assert all(j.config["max_steps"] == 7 and j.config["dataset_root"] == str(builtin_dataset) for j in jobs)
    assert all(j.config["method"]["proposer"] == "uniform" for j in jobs)
    assert len({j.seed for j in jobs}) == 3
    uncapped = eval_scaling.make_jobs(2, real=True, work=0, run_seed=0, dataset_root=builtin_dataset, max_steps=0)
    assert all("max_steps" not in j.config for j in uncapped)
    with pytest.raises(SystemExit, match="has 8 episodes, 9 asked for"):
        eval_scaling.make_jobs(9, real=True, work=0, run_seed=0, dataset_root=builtin_dataset)


@pytest.mark.gl
@pytest.mark.slow
def test_real_episode_stops_at_the_step_cap(builtin_dataset):
    from imaginenav.eval import episode

    eval_scaling = _load("eval_scaling")
    job = eval_scaling.make_jobs(1, real=True, work=0, run_seed=0, dataset_root=builtin_dataset, max_steps=4)[0]
    try:
        row = eval_scaling.real_episode(job)
        assert row["num_steps"] <= 4
        assert row["cpu_time_s"] > 0.0
    finally:
        for env in episode._ENV_CACHE.values():
            env.close()
        episode._ENV_CACHE.clear()


@pytest.mark.gl
def test_world_speed_measures_a_frame_rate():
    from imaginenav.world.config import SensorConfig

    world_speed = _load("world_speed")
    mesh = world_speed.box_house_mesh(rooms=(1, 1), objects_per_room=4)
    fps = world_speed.measure_fps(mesh, SensorConfig(width=64, height=64), n=10)
    assert math.isfinite(fps) and fps > 1.0


def test_world_speed_scenes_are_what_they_say():
    world_speed = _load("world_speed")
    assert 12_000 < world_speed.box_house_mesh().num_triangles < 15_000
    scene = world_speed.walled_floor_15m()
    lo, hi = scene.mesh.bounds()
    assert np.allclose(lo[[0, 2]], -0.05, atol=0.06) and np.allclose(hi[[0, 2]], 15.05, atol=0.06)
