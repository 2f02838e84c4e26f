"""habitat-lab 3.0 ObjectNav configuration from our ``HabitatEnvConfig``, built without habitat.

``build_overrides(cfg)`` gives the Hydra override strings for
``habitat.get_config(benchmark_config_path(cfg), overrides=...)`` (habitat-lab 0.3.x key names:
``habitat.simulator.agents.main_agent.sim_sensors.rgb_sensor.width``, ``habitat.dataset.data_path``,
``habitat.environment.max_episode_steps``, ``habitat.simulator.habitat_sim_v0.allow_sliding``,
``habitat.task.actions.look_up.tilt_angle``, ...; checked against habitat-lab's real schema by
``tests/envs/habitat/test_habitat_lab_real.py``),
and ``extra_sensor_specs(cfg)`` the extra simulator sensors of a camera rig (``rgb_k`` / ``depth_k``
turned by the rig's heading offsets, and the ``semantic`` sensors) that ``envs.habitat.env`` adds to
``sim_sensors`` as structured configs (a plain override cannot add a new typed sensor node).
Everything here is pure Python and tested without habitat.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "HabitatEnvConfig",
    "BENCHMARKS",
    "BENCHMARK_ALIASES",
    "benchmark_config_path",
    "override_dict",
    "flatten_overrides",
    "build_overrides",
    "extra_sensor_specs",
]

_HM3D_ROBOT = "benchmark/nav/objectnav/objectnav_hm3d.yaml"
"""habitat-lab 0.3.x ``habitat-lab/habitat/config/benchmark/nav/objectnav/objectnav_hm3d.yaml``: the
ObjectNav body (rgbd_agent: rgb + depth 640x480, HFOV 79, camera at 0.88 m, depth 0.5-5 m; agent
height 0.88 m, radius 0.18 m; 30 degree turns; 500 steps; no sliding) and
``dataset/objectnav/hm3d.yaml`` (``ObjectNav-v1``, ``data/datasets/objectnav/hm3d/v1/{split}/{split}.json.gz``)."""

BENCHMARKS: dict[str, dict[str, str | None]] = {
    # Named by habitat's dataset names (DATASETS.md: objectnav_hm3d_v1.zip, objectnav_hm3d_v2.zip, ...).
    # Every entry starts from the benchmark yaml with the rgbd agent; the semantic sensor, where asked
    # for, is added as a structured sensor (envs.habitat.env), since habitat-lab 0.3.x's
    # *_with_semantic.yaml benchmarks replace the rgbd agent by a semantic-only one.
    "objectnav_hm3d_v1": {
        # The paper's: HM3D-Semantics v0.1, "80 training and 20 validation scenes", 2,000 val episodes
        # (the ObjectNav challenge 2022 dataset).
        "config": _HM3D_ROBOT,
        "data_path": "data/datasets/objectnav/hm3d/v1/{split}/{split}.json.gz",
        "scenes_dir": "data/scene_datasets/",
        "scene_dataset": None,
        "semantic_scene_dataset": "data/scene_datasets/hm3d/hm3d_annotated_basis.scene_dataset_config.json",
        "about": "HM3D-Semantics v0.1 ObjectNav (the paper's): 80 train / 20 val scenes, 2,000 val episodes",
    },
    "objectnav_hm3d_v2": {
        # HM3D-Semantics v0.2 (36 val scenes); the same yaml, its episodes under hm3d/v2.
        "config": _HM3D_ROBOT,
        "data_path": "data/datasets/objectnav/hm3d/v2/{split}/{split}.json.gz",
        "scenes_dir": "data/scene_datasets/",
        "scene_dataset": None,
        "semantic_scene_dataset": "data/scene_datasets/hm3d_v0.2/hm3d_annotated_basis.scene_dataset_config.json",
        "about": "HM3D-Semantics v0.2 ObjectNav: 36 val scenes (not the paper's split)",
    },
    "objectnav_hssd-hab": {
        # habitat-lab 0.3.x benchmark/nav/objectnav/objectnav_hssd-hab.yaml and dataset/objectnav/hssd-hab.yaml.
        "config": "benchmark/nav/objectnav/objectnav_hssd-hab.yaml",
        "data_path": "data/datasets/objectnav/hssd-hab/{split}/{split}.json.gz",
        "scenes_dir": "data/scene_datasets/hssd-hab/scenes",
        "scene_dataset": "data/scene_datasets/hssd-hab/hssd-hab.scene_dataset_config.json",
        "semantic_scene_dataset": "data/scene_datasets/hssd-hab/hssd-hab.scene_dataset_config.json",
        "about": "HSSD-hab ObjectNav (synthetic scenes), the same body",
    },
    "objectnav_mp3d": {
        # habitat-lab 0.3.x benchmark/nav/objectnav/objectnav_mp3d.yaml (the same body) and
        # dataset/objectnav/mp3d.yaml; Habitat-Web's human demonstrations are ObjectNav-v1 files on
        # these scenes (give their episode files as data_path), which Where2Imagine learns from.
        "config": "benchmark/nav/objectnav/objectnav_mp3d.yaml",
        "data_path": "data/datasets/objectnav/mp3d/v1/{split}/{split}.json.gz",
        "scenes_dir": "data/scene_datasets/",
        "scene_dataset": None,
        "semantic_scene_dataset": None,
        "about": "MP3D ObjectNav, and Habitat-Web's demonstrations on it (the Where2Imagine training data)",
    },
}

BENCHMARK_ALIASES = {
    "hm3d_v1": "objectnav_hm3d_v1",
    "hm3d_v2": "objectnav_hm3d_v2",
    "hssd": "objectnav_hssd-hab",
    "mp3d": "objectnav_mp3d",
}
"""Earlier and shorter names of the benchmarks."""


_AGENT = "habitat.simulator.agents.main_agent"


@dataclass
class HabitatEnvConfig:
    """An ObjectNav evaluation in habitat-lab 3.0. Defaults: habitat-lab's ObjectNav body
    (``config/benchmark/nav/objectnav/objectnav_hm3d.yaml``: camera 0.88 m, HFOV 79 deg, 640x480,
    depth 0.5-5 m, 30 deg turns, radius 0.18 m, 500 steps) on HM3D v1, the paper's benchmark. That is
    the ObjectNav challenge 2022's agent; the 2023 challenge used the Stretch body (HFOV 42 deg,
    camera 1.31 m), which the paper does not."""

    benchmark: str = "objectnav_hm3d_v1"
    """A key of ``BENCHMARKS``: 'objectnav_hm3d_v1' (the paper's), 'objectnav_hm3d_v2',
    'objectnav_hssd-hab' or 'objectnav_mp3d' (or an alias of ``BENCHMARK_ALIASES``)."""
    config_path: str | None = None
    """habitat-lab benchmark yaml to start from; None: the benchmark's (see ``BENCHMARKS``)."""
    data_path: str | None = None
    """Episode file pattern with ``{split}``; None: habitat-lab's default for the benchmark."""
    scenes_dir: str | None = None
    """Folder the episodes' ``scene_id`` paths are relative to; None: the benchmark's default."""
    scene_dataset: str | None = None
    """``*.scene_dataset_config.json`` (needed for HSSD and for HM3D semantics); None: default."""
    split: str = "val"
    """Dataset split, substituted for ``{split}``."""
    content_scenes: tuple[str, ...] = ("*",)
    """Scenes to load (``habitat.dataset.content_scenes``); ('*',) for all."""
    width: int = 640
    """Camera image width, pixels."""
    height: int = 480
    """Camera image height, pixels."""
    hfov_deg: int = 79
    """Horizontal field of view, whole degrees (habitat's sensor config types ``hfov`` as an int)."""
    camera_height: float = 0.88
    """Camera height above the agent's base, metres."""
    min_depth: float = 0.5
    """Depth sensor's near limit, metres."""
    max_depth: float = 5.0
    """Depth sensor's far limit, metres."""
    normalize_depth: bool = False
    """habitat's depth normalisation; False gives metres, as ``core.observations`` wants."""
    forward_step: float = 0.25
    """move_forward distance, metres."""
    turn_angle_deg: int = 30
    """turn_left / turn_right angle, degrees (habitat wants an int)."""
    tilt_angle_deg: int = 30
    """look_up / look_down angle, degrees."""
    agent_radius: float = 0.18
    """Agent cylinder radius, metres."""
    agent_height: float = 0.88
    """Agent cylinder height, metres."""
    max_episode_steps: int = 500
    """Episode step limit."""
    allow_sliding: bool = False
    """Whether the agent slides along obstacles (ObjectNav: no)."""
    rig_headings_deg: tuple[float, ...] = (0.0,)
    """Heading offsets of the cameras, CCW degrees; (0, 60, ..., 300) for the six-camera panorama rig.
    Camera 0 is the main ``rgb``/``depth`` sensor; camera k adds ``rgb_k``/``depth_k``."""
    semantic: bool = False
    """Add a ``semantic`` sensor on camera 0 (needs the benchmark's semantic scene annotations)."""
    gpu_device_id: int = 0
    """CUDA device habitat-sim renders on."""
    seed: int = 100
    """habitat's seed."""
    shuffle_episodes: bool = False
    """Whether habitat's episode iterator shuffles (False: the file's order, reproducible)."""
    extra_overrides: tuple[str, ...] = field(default_factory=tuple)
    """More Hydra overrides, appended last (``"habitat.simulator.habitat_sim_v0.enable_physics=True"``)."""

    def __post_init__(self) -> None:
        self.benchmark = BENCHMARK_ALIASES.get(self.benchmark, self.benchmark)
        if self.benchmark not in BENCHMARKS:
            raise ValueError(f"benchmark must be one of {sorted(BENCHMARKS)}, got {self.benchmark!r}")
        if not self.rig_headings_deg or abs(float(self.rig_headings_deg[0])) > 1e-9:
            raise ValueError(f"rig_headings_deg must start with 0 (the main camera), got {self.rig_headings_deg!r}")
        if float(self.hfov_deg) != int(self.hfov_deg):
            raise ValueError(
                f"hfov_deg must be a whole number of degrees (habitat's config field is an int), got {self.hfov_deg}"
            )
        if not 0 < self.min_depth < self.max_depth:
            raise ValueError(f"need 0 < min_depth < max_depth, got {self.min_depth}, {self.max_depth}")

    @property
    def rig_headings(self) -> tuple[float, ...]:
        return tuple(math.radians(h) for h in self.rig_headings_deg)


def benchmark_config_path(cfg: HabitatEnvConfig) -> str:
    """The habitat-lab benchmark yaml the config starts from."""
    if cfg.config_path:
        return cfg.config_path
    return str(BENCHMARKS[cfg.benchmark]["config"])


def override_dict(cfg: HabitatEnvConfig) -> dict[str, Any]:
    """The settings as a nested dict mirroring habitat-lab's config tree (``habitat: {...}``)."""
    bench = BENCHMARKS[cfg.benchmark]
    camera = {
        "width": cfg.width,
        "height": cfg.height,
        "hfov": int(cfg.hfov_deg),
        "position": [0.0, cfg.camera_height, 0.0],
    }
    depth = dict(camera, min_depth=float(cfg.min_depth), max_depth=float(cfg.max_depth), normalize_depth=cfg.normalize_depth)
    # The benchmark yaml's rgbd agent has these two; a semantic sensor is added by extra_sensor_specs.
    sensors: dict[str, Any] = {"rgb_sensor": dict(camera), "depth_sensor": depth}
    scene_dataset = cfg.scene_dataset or bench["semantic_scene_dataset" if cfg.semantic else "scene_dataset"]
    simulator: dict[str, Any] = {
        "forward_step_size": float(cfg.forward_step),
        "turn_angle": int(cfg.turn_angle_deg),
        "agents": {"main_agent": {"height": float(cfg.agent_height), "radius": float(cfg.agent_radius), "sim_sensors": sensors}},
        "habitat_sim_v0": {"allow_sliding": cfg.allow_sliding, "gpu_device_id": int(cfg.gpu_device_id)},
    }
    if scene_dataset:
        simulator["scene_dataset"] = scene_dataset
    return {
        "habitat": {
            "seed": int(cfg.seed),
            "environment": {
                "max_episode_steps": int(cfg.max_episode_steps),
                "iterator_options": {"shuffle": cfg.shuffle_episodes},
            },
            "simulator": simulator,
            # The tilt is the look actions' own field in habitat-lab 0.3 (TiltActionConfig.tilt_angle;
            # config/habitat/task/objectnav.yaml sets both to 30), not the simulator's.
            "task": {
                "actions": {
                    "look_up": {"tilt_angle": int(cfg.tilt_angle_deg)},
                    "look_down": {"tilt_angle": int(cfg.tilt_angle_deg)},
                }
            },
            "dataset": {
                "split": cfg.split,
                "data_path": cfg.data_path or bench["data_path"],
                "scenes_dir": cfg.scenes_dir or bench["scenes_dir"],
                "content_scenes": list(cfg.content_scenes),
            },
        }
    }


def _format_value(value: Any) -> str:
    """A Hydra override value: bools as True/False, lists in brackets, strings quoted."""
    if isinstance(value, bool):
        return "True" if value else "False"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_format_value(v) for v in value) + "]"
    if isinstance(value, str):
        # Quoted, so '/', '{split}' and ',' are taken literally by Hydra's override grammar.
        escaped = value.replace("\\", "\\\\").replace("'", "\\'")
        return f"'{escaped}'"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} as a Hydra override")


def flatten_overrides(tree: dict[str, Any], prefix: str = "") -> list[str]:
    """``{"a": {"b": 1}}`` -> ``["a.b=1"]`` (lists are values, not subtrees)."""
    out: list[str] = []
    for key, value in tree.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, dict):
            out.extend(flatten_overrides(value, path))
        else:
            out.append(f"{path}={_format_value(value)}")
    return out


def build_overrides(cfg: HabitatEnvConfig) -> list[str]:
    """Hydra overrides for ``habitat.get_config(benchmark_config_path(cfg), overrides=...)``."""
    return flatten_overrides(override_dict(cfg)) + list(cfg.extra_overrides)


def extra_sensor_specs(cfg: HabitatEnvConfig) -> list[dict[str, Any]]:
    """Simulator sensors a rig adds to ``main_agent.sim_sensors``: name, type, uuid and fields.

    Camera k's sensors are turned by the rig heading about +y: habitat's sensor ``orientation`` is
    Euler ``[pitch, yaw, roll]`` in radians, and a positive yaw turns the camera left (CCW), as our
    headings.
    """
    specs: list[dict[str, Any]] = []
    for k, heading in enumerate(cfg.rig_headings):
        common = {
            "width": cfg.width,
            "height": cfg.height,
            "hfov": int(cfg.hfov_deg),
            "position": [0.0, cfg.camera_height, 0.0],
            "orientation": [0.0, float(heading), 0.0],
        }
        if k == 0:
            # Camera 0's rgb and depth are the benchmark's own sensors (set by overrides); its
            # semantic sensor is not in the rgbd agent, so it is added here (uuid 'semantic').
            if cfg.semantic:
                specs.append(dict(common, name="semantic_sensor", type="HabitatSimSemanticSensor", uuid="semantic"))
            continue
        specs.append(dict(common, name=f"rgb_{k}_sensor", type="HabitatSimRGBSensor", uuid=f"rgb_{k}"))
        specs.append(
            dict(
                common,
                name=f"depth_{k}_sensor",
                type="HabitatSimDepthSensor",
                uuid=f"depth_{k}",
                min_depth=float(cfg.min_depth),
                max_depth=float(cfg.max_depth),
                normalize_depth=cfg.normalize_depth,
            )
        )
        if cfg.semantic:
            specs.append(dict(common, name=f"semantic_{k}_sensor", type="HabitatSimSemanticSensor", uuid=f"semantic_{k}"))
    return specs
