"""habitat-lab 3.0 ObjectNav overrides from HabitatEnvConfig, checked without habitat.

When hydra-core/omegaconf are installed, the override strings are also parsed by Hydra's own
grammar and applied to a replica of the habitat-lab 0.3 structured-config types they touch
(``default_structured_configs.py``: ``hfov: int``, ``min_depth: float``, ``allow_sliding: bool``,
``sim_sensors: Dict[str, SimulatorSensorConfig]`` ...), so a wrong type or key fails here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest

from imaginenav.envs.habitat.config import (
    HabitatEnvConfig,
    benchmark_config_path,
    build_overrides,
    extra_sensor_specs,
    flatten_overrides,
    override_dict,
)

S = "habitat.simulator.agents.main_agent"


def test_default_overrides_are_habitats_objectnav_body_on_hm3d_v1():
    """objectnav_hm3d.yaml's body (habitat-lab 0.3.x) on the paper's HM3D v1 episodes."""
    overrides = set(build_overrides(HabitatEnvConfig()))
    expected = {
        f"{S}.sim_sensors.rgb_sensor.width=640",
        f"{S}.sim_sensors.rgb_sensor.height=480",
        f"{S}.sim_sensors.rgb_sensor.hfov=79",
        f"{S}.sim_sensors.rgb_sensor.position=[0.0,0.88,0.0]",
        f"{S}.sim_sensors.depth_sensor.width=640",
        f"{S}.sim_sensors.depth_sensor.hfov=79",
        f"{S}.sim_sensors.depth_sensor.min_depth=0.5",
        f"{S}.sim_sensors.depth_sensor.max_depth=5.0",
        f"{S}.sim_sensors.depth_sensor.normalize_depth=False",
        f"{S}.height=0.88",
        f"{S}.radius=0.18",
        "habitat.simulator.forward_step_size=0.25",
        "habitat.simulator.turn_angle=30",
        "habitat.task.actions.look_up.tilt_angle=30",
        "habitat.task.actions.look_down.tilt_angle=30",
        "habitat.simulator.habitat_sim_v0.allow_sliding=False",
        "habitat.simulator.habitat_sim_v0.gpu_device_id=0",
        "habitat.environment.max_episode_steps=500",
        "habitat.environment.iterator_options.shuffle=False",
        "habitat.dataset.split='val'",
        "habitat.dataset.data_path='data/datasets/objectnav/hm3d/v1/{split}/{split}.json.gz'",
        "habitat.dataset.scenes_dir='data/scene_datasets/'",
        "habitat.dataset.content_scenes=['*']",
        "habitat.seed=100",
    }
    assert expected <= overrides, expected - overrides
    assert not any("semantic_sensor" in o or o.startswith("habitat.simulator.scene_dataset=") for o in overrides)
    assert not any(o.startswith("habitat.simulator.tilt_angle") for o in overrides)  # no such key in habitat-lab 0.3
    assert benchmark_config_path(HabitatEnvConfig()) == "benchmark/nav/objectnav/objectnav_hm3d.yaml"
    assert HabitatEnvConfig().benchmark == "objectnav_hm3d_v1"


@pytest.mark.parametrize(
    ("name", "data_path", "yaml"),
    [
        ("objectnav_hm3d_v1", "data/datasets/objectnav/hm3d/v1/{split}/{split}.json.gz", "objectnav_hm3d.yaml"),
        ("objectnav_hm3d_v2", "data/datasets/objectnav/hm3d/v2/{split}/{split}.json.gz", "objectnav_hm3d.yaml"),
        ("objectnav_hssd-hab", "data/datasets/objectnav/hssd-hab/{split}/{split}.json.gz", "objectnav_hssd-hab.yaml"),
        ("objectnav_mp3d", "data/datasets/objectnav/mp3d/v1/{split}/{split}.json.gz", "objectnav_mp3d.yaml"),
        ("hm3d_v2", "data/datasets/objectnav/hm3d/v2/{split}/{split}.json.gz", "objectnav_hm3d.yaml"),
    ],
)
def test_benchmarks_are_named_by_habitats_datasets(name, data_path, yaml):
    cfg = HabitatEnvConfig(benchmark=name)
    assert f"habitat.dataset.data_path='{data_path}'" in build_overrides(cfg)
    assert benchmark_config_path(cfg) == f"benchmark/nav/objectnav/{yaml}"


def test_hssd_and_semantic_and_user_paths():
    cfg = HabitatEnvConfig(benchmark="hssd", split="val", data_path="/data/hssd/{split}.json.gz", semantic=True)
    overrides = build_overrides(cfg)
    assert "habitat.simulator.scene_dataset='data/scene_datasets/hssd-hab/hssd-hab.scene_dataset_config.json'" in overrides
    assert "habitat.dataset.data_path='/data/hssd/{split}.json.gz'" in overrides
    assert "habitat.dataset.scenes_dir='data/scene_datasets/hssd-hab/scenes'" in overrides
    # habitat-lab 0.3.x's *_with_semantic.yaml agents have no rgb/depth: start from the rgbd one and
    # add the semantic sensor as a structured sensor, never by an override of a key that is not there.
    assert not any("semantic_sensor" in o for o in overrides)
    assert benchmark_config_path(cfg) == "benchmark/nav/objectnav/objectnav_hssd-hab.yaml"
    assert [(s["name"], s["uuid"]) for s in extra_sensor_specs(cfg)] == [("semantic_sensor", "semantic")]
    hm3d_sem = HabitatEnvConfig(semantic=True, scenes_dir="/mnt/scenes", extra_overrides=("habitat.seed=7",))
    o = build_overrides(hm3d_sem)
    assert "habitat.simulator.scene_dataset='data/scene_datasets/hm3d/hm3d_annotated_basis.scene_dataset_config.json'" in o
    v2 = build_overrides(HabitatEnvConfig(benchmark="objectnav_hm3d_v2", semantic=True))
    assert "habitat.simulator.scene_dataset='data/scene_datasets/hm3d_v0.2/hm3d_annotated_basis.scene_dataset_config.json'" in v2
    assert "habitat.dataset.scenes_dir='/mnt/scenes'" in o and o[-1] == "habitat.seed=7"


def test_six_camera_rig_adds_turned_sensors():
    cfg = HabitatEnvConfig(rig_headings_deg=(0, 60, 120, 180, 240, 300))
    specs = extra_sensor_specs(cfg)
    assert [s["uuid"] for s in specs] == [f"{kind}_{k}" for k in range(1, 6) for kind in ("rgb", "depth")]
    assert [s["name"] for s in specs[:2]] == ["rgb_1_sensor", "depth_1_sensor"]
    for s in specs:
        k = int(s["uuid"].split("_")[1])
        assert s["orientation"] == pytest.approx([0.0, math.radians(60 * k), 0.0])
        assert s["position"] == [0.0, 0.88, 0.0] and s["hfov"] == 79 and s["width"] == 640
    depth = specs[1]
    assert depth["type"] == "HabitatSimDepthSensor" and depth["normalize_depth"] is False and depth["max_depth"] == 5.0
    assert extra_sensor_specs(HabitatEnvConfig()) == []
    sem = extra_sensor_specs(HabitatEnvConfig(rig_headings_deg=(0, 180), semantic=True))
    assert [s["uuid"] for s in sem] == ["semantic", "rgb_1", "depth_1", "semantic_1"]


def test_bad_configs_are_refused():
    with pytest.raises(ValueError, match="benchmark must be one of"):
        HabitatEnvConfig(benchmark="gibson")
    with pytest.raises(ValueError, match="start with 0"):
        HabitatEnvConfig(rig_headings_deg=(60, 120))
    with pytest.raises(ValueError, match="whole number"):
        HabitatEnvConfig(hfov_deg=79.5)
    with pytest.raises(ValueError, match="min_depth"):
        HabitatEnvConfig(min_depth=5.0, max_depth=0.5)


def test_flatten_quotes_strings_and_keeps_lists():
    assert flatten_overrides({"a": {"b": "x/{y}", "c": [1, 2.5], "d": True, "e": "it's"}}) == [
        "a.b='x/{y}'",
        "a.c=[1,2.5]",
        "a.d=True",
        "a.e='it\\'s'",
    ]
    tree = override_dict(HabitatEnvConfig())
    assert tree["habitat"]["simulator"]["agents"]["main_agent"]["sim_sensors"]["depth_sensor"]["min_depth"] == 0.5


# ------------------------------------------------------------------ Hydra grammar + habitat's types
# A replica of the habitat-lab 0.3 structured configs these overrides touch (field names and types
# copied from habitat/config/default_structured_configs.py).
@dataclass
class SimulatorSensorConfig:
    type: str = "???"
    height: int = 480
    width: int = 640
    position: list[float] = field(default_factory=lambda: [0.0, 1.25, 0.0])
    orientation: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class SimulatorCameraSensorConfig(SimulatorSensorConfig):
    hfov: int = 90
    sensor_subtype: str = "PINHOLE"


@dataclass
class HabitatSimRGBSensorConfig(SimulatorCameraSensorConfig):
    type: str = "HabitatSimRGBSensor"


@dataclass
class HabitatSimDepthSensorConfig(SimulatorCameraSensorConfig):
    type: str = "HabitatSimDepthSensor"
    min_depth: float = 0.0
    max_depth: float = 10.0
    normalize_depth: bool = True


@dataclass
class HabitatSimSemanticSensorConfig(SimulatorCameraSensorConfig):
    type: str = "HabitatSimSemanticSensor"


@dataclass
class AgentConfig:
    height: float = 1.5
    radius: float = 0.1
    sim_sensors: dict[str, SimulatorSensorConfig] = field(default_factory=dict)


@dataclass
class HabitatSimV0Config:
    gpu_device_id: int = 0
    allow_sliding: bool = True


@dataclass
class SimulatorConfig:
    forward_step_size: float = 0.25
    scene_dataset: str = "default"
    turn_angle: int = 10
    agents: dict[str, AgentConfig] = field(default_factory=dict)
    habitat_sim_v0: HabitatSimV0Config = field(default_factory=HabitatSimV0Config)


@dataclass
class IteratorOptionsConfig:
    shuffle: bool = True


@dataclass
class EnvironmentConfig:
    max_episode_steps: int = 1000
    iterator_options: IteratorOptionsConfig = field(default_factory=IteratorOptionsConfig)


@dataclass
class DatasetConfig:
    type: str = "PointNav-v1"
    split: str = "train"
    scenes_dir: str = "data/scene_datasets"
    content_scenes: list[str] = field(default_factory=lambda: ["*"])
    data_path: str = "data/datasets/pointnav/habitat-test-scenes/v1/{split}/{split}.json.gz"


@dataclass
class TiltActionConfig:
    tilt_angle: int = 15  # habitat-lab 0.3: the look actions' own field, not the simulator's


@dataclass
class TaskConfig:
    actions: dict[str, TiltActionConfig] = field(
        default_factory=lambda: {"look_up": TiltActionConfig(), "look_down": TiltActionConfig()}
    )


@dataclass
class HabitatConfig:
    seed: int = 100
    environment: EnvironmentConfig = field(default_factory=EnvironmentConfig)
    simulator: SimulatorConfig = field(default_factory=SimulatorConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    dataset: DatasetConfig = field(default_factory=DatasetConfig)


@dataclass
class Root:
    habitat: HabitatConfig = field(default_factory=HabitatConfig)


def _benchmark_like_config():
    omegaconf = pytest.importorskip("omegaconf", reason="pip install hydra-core to check overrides against Hydra's grammar")
    cfg = omegaconf.OmegaConf.structured(Root)
    # What objectnav_hm3d.yaml's defaults list puts in place (rgbd_agent: rgb_sensor + depth_sensor).
    cfg.habitat.simulator.agents["main_agent"] = AgentConfig(
        sim_sensors={
            "rgb_sensor": HabitatSimRGBSensorConfig(),
            "depth_sensor": HabitatSimDepthSensorConfig(),
        }
    )
    omegaconf.OmegaConf.set_struct(cfg, True)
    return omegaconf, cfg


@pytest.mark.parametrize("benchmark", ["objectnav_hm3d_v1", "objectnav_hm3d_v2", "objectnav_hssd-hab"])
def test_overrides_parse_with_hydra_and_fit_habitats_types(benchmark):
    omegaconf, cfg = _benchmark_like_config()
    parser_mod = pytest.importorskip("hydra.core.override_parser.overrides_parser", reason="pip install hydra-core")
    parser = parser_mod.OverridesParser.create()
    ours = HabitatEnvConfig(benchmark=benchmark, semantic=True, data_path="/d/{split}/{split}.json.gz")
    for override in parser.parse_overrides(build_overrides(ours)):
        omegaconf.OmegaConf.update(cfg, override.key_or_group, override.value(), merge=True)
    h = cfg.habitat
    assert h.dataset.data_path == "/d/{split}/{split}.json.gz"
    assert h.simulator.agents.main_agent.sim_sensors.rgb_sensor.hfov == 79
    assert h.simulator.agents.main_agent.sim_sensors.depth_sensor.normalize_depth is False
    assert list(h.simulator.agents.main_agent.sim_sensors.rgb_sensor.position) == [0.0, 0.88, 0.0]
    assert h.simulator.habitat_sim_v0.allow_sliding is False and h.simulator.turn_angle == 30
    assert h.task.actions.look_up.tilt_angle == 30 and h.task.actions.look_down.tilt_angle == 30
    assert list(h.dataset.content_scenes) == ["*"]


def test_float_hfov_would_be_refused_by_habitats_int_field():
    omegaconf, cfg = _benchmark_like_config()
    with pytest.raises(omegaconf.errors.ValidationError):
        omegaconf.OmegaConf.update(cfg, f"{S}.sim_sensors.rgb_sensor.hfov", 79.5, merge=True)


def test_rig_sensors_are_accepted_into_sim_sensors_with_their_uuid():
    omegaconf, cfg = _benchmark_like_config()
    from imaginenav.envs.habitat.env import structured_sensor

    classes = {
        "HabitatSimRGBSensor": HabitatSimRGBSensorConfig,
        "HabitatSimDepthSensor": HabitatSimDepthSensorConfig,
        "HabitatSimSemanticSensor": HabitatSimSemanticSensorConfig,
    }
    omegaconf.OmegaConf.set_struct(cfg, False)  # what habitat.config.read_write does
    sensors = cfg.habitat.simulator.agents.main_agent.sim_sensors
    for spec in extra_sensor_specs(HabitatEnvConfig(rig_headings_deg=(0, 60, 120), semantic=True)):
        sensors[spec["name"]] = structured_sensor(spec, classes)
    assert sensors.depth_2_sensor.uuid == "depth_2"
    assert sensors.depth_2_sensor.type == "HabitatSimDepthSensor"
    assert sensors.depth_2_sensor.normalize_depth is False
    assert list(sensors.rgb_1_sensor.orientation) == pytest.approx([0.0, math.radians(60), 0.0])
    assert sensors.semantic_1_sensor.uuid == "semantic_1"
    assert sensors.semantic_sensor.uuid == "semantic" and sensors.semantic_sensor.type == "HabitatSimSemanticSensor"
