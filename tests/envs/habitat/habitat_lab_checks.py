"""Checks run inside the habitat-lab test environment (``scripts/setup_habitat_lab_env.sh``): real
habitat-lab 0.3.x, with ``habitat_sim``, ``magnum`` and ``corrade`` stubbed (no wheel for them here).

Run as ``<that env's python> habitat_lab_checks.py WORLD_ROOT SPLIT`` with ``PYTHONPATH`` holding
this repository's ``src``; prints one JSON object that ``test_habitat_lab_real.py`` asserts on:

* ``dataset``: habitat-lab's own ``ObjectNavDatasetV1`` reading our ``imaginenav world make`` output;
* ``configs``: ``habitat.get_config(<benchmark yaml>, overrides=build_overrides(cfg))`` for every
  benchmark of ``envs.habitat.config.BENCHMARKS`` (habitat-lab's real yamls and structured-config
  schema), with the rig's and the semantic sensors added as ``envs.habitat.env`` adds them;
* ``benchmark``: habitat-lab's ``Benchmark.local_evaluate`` loop driving ``HabitatAgentWrapper``
  (its ``habitat.Agent`` base class the real one) on a minimal env.

Run as ``<that env's python> habitat_lab_checks.py cli ARGS...`` it runs ``imaginenav ARGS...``
(our CLI) there instead, on habitat-lab's real ``habitat.Env``, task, sensors, measures and
``HabitatSim`` wrapper, with ``standin_sim/habitat_sim`` (the built-in world behind habitat-sim's
API) standing in for habitat-sim alone; ``magnum``, ``corrade`` and habitat-sim's submodules stay
stubbed. Our own dependencies the habitat-lab venv does not hold (torch, moderngl, ...) come from
the project venv's site-packages, *appended* to ``sys.path`` (``IMAGINENAV_PROJECT_SITE``), so
habitat-lab's pins (numpy 1.26.4, gym 0.23, opencv < 4.10) win wherever both have a package.

Not a test module itself (its name does not start with ``test_``): pytest never imports it.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import json
import os
import sys
import types
import warnings
from pathlib import Path

STUBBED = ("habitat_sim", "magnum", "corrade")
"""Compiled packages habitat-lab imports at module level; none has a wheel for this Python."""

STAND_IN = Path(__file__).resolve().parent / "standin_sim"
"""The folder holding the stand-in ``habitat_sim`` package (``cli`` mode)."""


class _AnyAttribute(type):
    """A stub class whose every attribute is another stub class (``habitat_sim.physics.X.Y``)."""

    def __getattr__(cls, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        return _stub_class(name)


def _stub_class(name: str) -> type:
    return _AnyAttribute(name, (), {"__init__": lambda self, *a, **k: None})


class _StubModule(types.ModuleType):
    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        value = _stub_class(name)
        setattr(self, name, value)
        return value


class _StubFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Makes every ``habitat_sim.*`` / ``magnum.*`` / ``corrade.*`` import a stub package; with
    ``stand_in`` (``cli`` mode) the modules that folder holds (``habitat_sim``, ``habitat_sim.nav``)
    are left to it, the rest of habitat-sim's submodules stubbed."""

    def __init__(self, stand_in: Path | None = None):
        self.stand_in = stand_in

    def _in_stand_in(self, fullname: str) -> bool:
        if self.stand_in is None:
            return False
        base = self.stand_in.joinpath(*fullname.split("."))
        return (base / "__init__.py").is_file() or base.with_suffix(".py").is_file()

    def find_spec(self, fullname, path, target=None):
        if self._in_stand_in(fullname):
            return None
        if fullname.split(".")[0] in STUBBED:
            return importlib.machinery.ModuleSpec(fullname, self, is_package=True)
        return None

    def create_module(self, spec):
        module = _StubModule(spec.name)
        module.__path__ = []
        return module

    def exec_module(self, module):
        pass


def _dataset(world_root: str, split: str) -> dict:
    from habitat.config.default_structured_configs import DatasetConfig
    from habitat.datasets.object_nav.object_nav_dataset import ObjectNavDatasetV1
    from omegaconf import OmegaConf

    config = OmegaConf.structured(
        DatasetConfig(
            type="ObjectNav-v1", split=split, data_path=f"{world_root}/{{split}}/{{split}}.json.gz", scenes_dir=world_root
        )
    )
    dataset = ObjectNavDatasetV1(config)
    return {
        "category_to_task_category_id": dict(dataset.category_to_task_category_id),
        "episodes": [
            {
                "episode_id": str(ep.episode_id),
                "scene_id": ep.scene_id,
                "object_category": ep.object_category,
                "start_position": [float(v) for v in ep.start_position],
                "goal_types": sorted({type(g).__name__ for g in ep.goals}),
                "goal_categories": sorted({g.object_category for g in ep.goals}),
                "view_points": sum(len(g.view_points or []) for g in ep.goals),
                "first_view_point": [float(v) for v in ep.goals[0].view_points[0].agent_state.position]
                if ep.goals and ep.goals[0].view_points
                else None,
                "geodesic_distance": (ep.info or {}).get("geodesic_distance"),
            }
            for ep in dataset.episodes
        ],
    }


def _configs() -> dict:
    import habitat
    from habitat.config import read_write

    from imaginenav.envs.habitat.config import (
        BENCHMARKS,
        HabitatEnvConfig,
        benchmark_config_path,
        build_overrides,
        extra_sensor_specs,
    )
    from imaginenav.envs.habitat.env import structured_sensor

    out: dict = {}
    for name in BENCHMARKS:
        for semantic in (False, True):
            cfg = HabitatEnvConfig(benchmark=name, semantic=semantic, rig_headings_deg=(0.0, 120.0, 240.0))
            key = f"{name}{'+semantic' if semantic else ''}"
            try:
                config = habitat.get_config(benchmark_config_path(cfg), overrides=build_overrides(cfg))
                with read_write(config):
                    sensors = config.habitat.simulator.agents.main_agent.sim_sensors
                    for spec in extra_sensor_specs(cfg):
                        sensors[spec["name"]] = structured_sensor(spec)
                h = config.habitat
                sensors = h.simulator.agents.main_agent.sim_sensors
                out[key] = {
                    "rgb": {k: sensors.rgb_sensor[k] for k in ("width", "height", "hfov")}
                    | {"position": list(sensors.rgb_sensor.position)},
                    "depth_normalize": bool(sensors.depth_sensor.normalize_depth),
                    "depth_range": [sensors.depth_sensor.min_depth, sensors.depth_sensor.max_depth],
                    "sensor_uuids": sorted(getattr(s, "uuid", n) for n, s in sensors.items()),
                    "agent": [h.simulator.agents.main_agent.height, h.simulator.agents.main_agent.radius],
                    "turn_angle": h.simulator.turn_angle,
                    "tilt_angles": [h.task.actions.look_up.tilt_angle, h.task.actions.look_down.tilt_angle],
                    "max_episode_steps": h.environment.max_episode_steps,
                    "data_path": h.dataset.data_path,
                    "dataset_type": h.dataset.type,
                    "scene_dataset": h.simulator.scene_dataset,
                    "measurements": sorted(h.task.measurements),
                    "lab_sensors": sorted(h.task.lab_sensors),
                }
            except Exception as exc:  # reported, asserted on by the test
                out[key] = {"error": f"{type(exc).__name__}: {exc}"}
    return out


def _benchmark_loop() -> dict:
    import numpy as np
    from habitat.core.agent import Agent as HabitatAgent
    from habitat.core.benchmark import Benchmark

    from imaginenav.envs.habitat.agent import HabitatAgentWrapper

    class TwoStepsThenStop:
        def __init__(self):
            self.seen: list[list[int]] = []

        def reset(self):
            self.seen.append([])

        def act(self, obs):
            self.seen[-1].append(int(obs["objectgoal"][0]))
            return 1 if len(self.seen[-1]) < 3 else 0

    class MinimalEnv:
        """What Benchmark.local_evaluate reads of habitat.Env."""

        episodes = [object(), object()]

        def __init__(self):
            self.actions: list = []
            self.episode_over = False

        def _obs(self):
            return {
                "rgb": np.zeros((4, 4, 3), np.uint8),
                "depth": np.full((4, 4, 1), 0.5, np.float32),
                "objectgoal": np.array([0]),
                "gps": np.zeros(2, np.float32),
                "compass": np.zeros(1, np.float32),
            }

        def reset(self):
            self.episode_over = False
            return self._obs()

        def step(self, action):
            self.actions.append(action)
            self.episode_over = action["action"] == 0
            return self._obs()

        def get_metrics(self):
            return {"success": 1.0, "spl": 0.5}

    inner = TwoStepsThenStop()
    wrapper = HabitatAgentWrapper(inner, habitat_category_table={"chair": 0, "bed": 1})
    benchmark = Benchmark.__new__(Benchmark)  # its __init__ builds a habitat.Env (needs habitat-sim)
    env = MinimalEnv()
    benchmark._env = env
    metrics = benchmark.local_evaluate(wrapper, num_episodes=2)
    return {
        "is_habitat_agent": isinstance(wrapper, HabitatAgent),
        "metrics": metrics,
        "actions": env.actions,
        "goal_ids_seen": inner.seen,
    }


def _cli(args: list[str]) -> int:
    """Our CLI on habitat-lab's real code and the stand-in habitat-sim."""
    sys.path.insert(0, str(STAND_IN))
    site = os.environ.get("IMAGINENAV_PROJECT_SITE")
    if site:
        sys.path.append(site)  # after the habitat-lab venv's own packages: its pins win
    sys.meta_path.insert(0, _StubFinder(stand_in=STAND_IN))
    import habitat_sim

    assert Path(habitat_sim.__file__).is_relative_to(STAND_IN), habitat_sim.__file__
    from imaginenav.cli import main as imaginenav_main

    return int(imaginenav_main(args) or 0)


def main(argv: list[str]) -> int:
    warnings.filterwarnings("ignore")
    if argv[1:2] == ["cli"]:
        return _cli(argv[2:])
    sys.meta_path.insert(0, _StubFinder())
    world_root, split = argv[1], argv[2]
    import habitat

    result = {
        "habitat_lab_version": habitat.__version__,
        "dataset": _dataset(world_root, split),
        "configs": _configs(),
        "benchmark": _benchmark_loop(),
    }
    print(json.dumps(result, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
