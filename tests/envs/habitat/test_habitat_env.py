"""HabitatNavEnv: its wiring against a stand-in for habitat-lab's API, and for real where habitat is installed.

The real-habitat test needs habitat-sim/habitat-lab 0.3.x (conda, Python 3.9/3.10) and ObjectNav data:
set IMAGINENAV_HABITAT_DATA to a folder holding ``data/datasets/objectnav/hm3d/v1/val`` and
``data/scene_datasets/hm3d`` (the paper's HM3D v1; see docs/backends.md).
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
import os
import sys
import types
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from imaginenav.core.geometry import gps_compass, heading_vectors, quat_from_yaw, yaw_from_quat
from imaginenav.core.observations import views_from_observations
from imaginenav.envs.base import GoalChangeError, NavEnv, SceneIntrospection, TopDownMap
from imaginenav.envs.conformance import check_nav_env
from imaginenav.envs.habitat.config import HabitatEnvConfig
from imaginenav.envs.habitat.env import HABITAT_INSTALL_HINT, HabitatNavEnv, HabitatNotInstalledError

HABITAT_PRESENT = importlib.util.find_spec("habitat") is not None and importlib.util.find_spec("habitat_sim") is not None


@pytest.mark.skipif(HABITAT_PRESENT, reason="habitat is installed here, so the missing-habitat error cannot occur")
def test_missing_habitat_says_what_to_install():
    with pytest.raises(HabitatNotInstalledError) as err:
        HabitatNavEnv(HabitatEnvConfig())
    text = str(err.value)
    assert "conda install habitat-sim -c conda-forge -c aihabitat" in text and "pip install habitat-lab==0.3" in text
    assert "Python 3.9 or 3.10" in HABITAT_INSTALL_HINT


# ------------------------------------------------------------------------------ a stand-in habitat
class FakeQuat:
    """numpy-quaternion's ``quaternion(w, x, y, z)`` and its product (habitat-sim's rotations)."""

    def __init__(self, w, x, y, z):
        self.w, self.x, self.y, self.z = float(w), float(x), float(y), float(z)

    def __mul__(self, o):
        return FakeQuat(
            self.w * o.w - self.x * o.x - self.y * o.y - self.z * o.z,
            self.w * o.x + self.x * o.w + self.y * o.z - self.z * o.y,
            self.w * o.y - self.x * o.z + self.y * o.w + self.z * o.x,
            self.w * o.z + self.x * o.y - self.y * o.x + self.z * o.w,
        )


class AgentState:
    """habitat-sim's ``AgentState(position, rotation)`` with ``sensor_states`` (habitat_sim/agent/agent.py)."""

    def __init__(self, position=None, rotation=None):
        self.position = np.asarray(position, dtype=np.float32)
        self.rotation = rotation
        self.sensor_states = {}


class SixDOFPose:
    """habitat-sim's ``SixDOFPose(position, rotation)`` (habitat_sim/agent/agent.py)."""

    def __init__(self, position=None, rotation=None):
        self.position, self.rotation = np.asarray(position), rotation


class FakeAgent:
    def __init__(self, state):
        self.state = state
        self.set_calls = []

    def get_state(self):
        """habitat-sim ``Agent.get_state() -> AgentState``."""
        return self.state

    def set_state(self, state, reset_sensors=True, infer_sensor_states=True):
        """habitat-sim ``Agent.set_state(state, reset_sensors=True, infer_sensor_states=True, is_initial=False)``."""
        self.set_calls.append((reset_sensors, infer_sensor_states))
        self.state = state


class FakeSim:
    """Stands in for habitat-sim's ``Simulator`` as habitat-lab's ``HabitatSim`` exposes it (``env.sim``).

    With ``semantic`` it has a semantic sensor: instance 1 (a bed) fills the left eighth of every
    image, instance 2 (a chair) nothing."""

    def __init__(self, start, yaw, semantic=False):
        self.semantic = semantic
        self.agent = FakeAgent(None)
        self.place(start, yaw)
        self.previous_step_collided = False
        # habitat-sim ``PathFinder.get_bounds() -> (lower, upper)`` of the navmesh.
        self.pathfinder = types.SimpleNamespace(get_bounds=lambda: (np.array([-1.0, 0, -2]), np.array([3.0, 1, 4])))

    def place(self, position, yaw):
        """Stand the agent (and its cameras, 0.88 m up) at a world position and heading."""
        x, y, z, w = quat_from_yaw(yaw)
        rotation = FakeQuat(w, x, y, z)
        state = AgentState(position, rotation)
        uuids = ("rgb", "depth", "semantic") if self.semantic else ("rgb", "depth")
        state.sensor_states = {u: SixDOFPose(np.asarray(position, dtype=float) + [0, 0.88, 0], rotation) for u in uuids}
        self.agent.state = state

    def get_agent(self, i):
        """habitat-sim ``Simulator.get_agent(agent_id) -> Agent``."""
        assert i == 0
        return self.agent

    def get_sensor_observations(self):
        """habitat-sim ``Simulator.get_sensor_observations(agent_ids=0) -> {uuid: image}`` (raw: rgba, depth in metres)."""
        # Encodes the rgb camera's world pose in the image, so the test can read what was set.
        pose = self.agent.state.sensor_states["rgb"]
        q = pose.rotation
        yaw = yaw_from_quat([q.x, q.y, q.z, q.w])
        rgb = np.zeros((48, 64, 4), np.uint8)
        rgb[..., 0] = int(round(math.degrees(yaw))) % 256
        depth = np.full((48, 64), float(pose.position[1]) + 7.0, np.float32)  # 7.88 -> clipped to 5
        depth[0, 0] = 0.1
        raw = {"rgb": rgb, "depth": depth}
        if "semantic" in self.agent.state.sensor_states:
            raw["semantic"] = np.where(np.arange(64)[None, :] < 8, 1, 0).repeat(48, 0).astype(np.uint32)
        return raw

    def semantic_annotations(self):
        """habitat-sim ``Simulator.semantic_annotations() -> SemanticScene``: ``objects`` with
        ``semantic_id`` and ``category.name()``; none without a semantic sensor."""
        if not self.semantic:
            raise RuntimeError("no annotations in this stand-in")
        objects = [(1, "bed"), (2, "chair")]
        return types.SimpleNamespace(
            objects=[
                types.SimpleNamespace(semantic_id=i, category=types.SimpleNamespace(name=lambda n=name: n)) for i, name in objects
            ]
        )


def _goal(position):
    """habitat's ObjectGoal with one ObjectViewLocation."""
    view_point = types.SimpleNamespace(agent_state=types.SimpleNamespace(position=list(position), rotation=None))
    return types.SimpleNamespace(view_points=[view_point])


class FakeEnv:
    """habitat.Env on a flat floor: turns and 0.25 m forward steps (the second step collides and
    stays), gps/compass as habitat's sensors, rgb rendered by the sim (so it encodes the heading)."""

    TABLE = {"chair": 0, "bed": 1, "tv_monitor": 4}
    MAX_STEPS = 500

    def __init__(self, config=None):
        self.config = config
        self._dataset = types.SimpleNamespace(category_to_task_category_id=dict(self.TABLE))
        self.current_episode = types.SimpleNamespace(
            # habitat-lab's ObjectNavDatasetV1 numbers episodes from 0 in each scene's content file:
            # both stand-in episodes are 0, in two scenes (our ids: "x:0", "y:0").
            episode_id=0,
            scene_id="hm3d/val/x.basis.glb",
            object_category="bed",
            start_position=[1.0, 0.2, 3.0],
            start_rotation=quat_from_yaw(math.pi / 2),
            info={"geodesic_distance": 4.2},
            goals=[_goal([0.0, 0.2, 1.0]), _goal([0.5, 0.2, 1.0])],
        )
        other = types.SimpleNamespace(**vars(self.current_episode))
        other.episode_id, other.object_category, other.goals = 0, "chair", [_goal([2.0, 0.2, 0.0])]
        other.scene_id = "hm3d/val/y.basis.glb"
        self.episodes = [self.current_episode, other]
        sensors = config.habitat.simulator.agents.main_agent.sim_sensors if config is not None else {}
        self.sim = FakeSim(self.current_episode.start_position, math.pi / 2, semantic="semantic_sensor" in sensors)
        self.episode_over = False
        self.actions = []
        self.closed = False
        self._place_at_start()

    def _place_at_start(self):
        self.position = np.asarray(self.current_episode.start_position, dtype=float)
        self.yaw = yaw_from_quat(self.current_episode.start_rotation)
        self.sim.place(self.position, self.yaw)

    def _obs(self):
        ep = self.current_episode
        gps, compass = gps_compass(ep.start_position, yaw_from_quat(ep.start_rotation), self.position, self.yaw)
        return {
            "rgb": self.sim.get_sensor_observations()["rgb"][:, :, :3],
            "depth": np.full((48, 64, 1), 0.5, np.float32),  # normalised (the configs say so below)
            "objectgoal": np.array([self.TABLE[ep.object_category]]),
            **({"semantic": self.sim.get_sensor_observations()["semantic"][:, :, None]} if self.sim.semantic else {}),
            "gps": np.asarray(gps, np.float32),
            "compass": np.array([compass], np.float32),
        }

    def reset(self):
        self.actions.clear()
        self.episode_over = False
        self._place_at_start()
        return self._obs()

    def step(self, action):
        # habitat's Env ends an episode at environment.max_episode_steps (habitat/core/env.py)
        self.actions.append(action)
        if len(self.actions) >= self.MAX_STEPS:
            self.episode_over = True
        self.sim.previous_step_collided = len(self.actions) == 2
        if action == "stop":
            self.episode_over = True
        elif action in ("turn_left", "turn_right"):
            self.yaw += math.radians(30) * (1 if action == "turn_left" else -1)
        elif action == "move_forward" and not self.sim.previous_step_collided:
            forward, _ = heading_vectors(self.yaw)
            self.position = self.position + 0.25 * forward
        self.sim.place(self.position, self.yaw)
        return self._obs()

    def get_metrics(self):
        return {"distance_to_goal": 2.0, "success": 0.0, "spl": 0.0, "soft_spl": 0.3, "top_down_map": None}

    def close(self):
        self.closed = True


@dataclass
class _SensorBase:
    type: str = "?"
    height: int = 480
    width: int = 640
    hfov: int = 90
    position: list[float] = field(default_factory=list)
    orientation: list[float] = field(default_factory=list)
    min_depth: float = 0.0
    max_depth: float = 10.0
    normalize_depth: bool = True


@pytest.fixture
def fake_habitat(monkeypatch):
    calls = {}

    def get_config(path, overrides=None):
        calls["config"] = (path, list(overrides or []))
        sensors: dict[str, object] = {}
        agent = types.SimpleNamespace(sim_sensors=sensors)
        return types.SimpleNamespace(
            habitat=types.SimpleNamespace(simulator=types.SimpleNamespace(agents=types.SimpleNamespace(main_agent=agent)))
        )

    habitat = types.ModuleType("habitat")
    habitat.get_config = get_config
    habitat.Env = FakeEnv
    config_mod = types.ModuleType("habitat.config")
    config_mod.read_write = lambda cfg: contextlib.nullcontext(cfg)
    dsc = types.ModuleType("habitat.config.default_structured_configs")
    for name in ("HabitatSimRGBSensorConfig", "HabitatSimDepthSensorConfig", "HabitatSimSemanticSensorConfig"):
        setattr(dsc, name, dataclass(type(name, (_SensorBase,), {})))
    maps = types.ModuleType("habitat.utils.visualizations.maps")
    maps.MAP_INVALID_POINT, maps.MAP_VALID_POINT, maps.MAP_BORDER_INDICATOR = 0, 1, 2

    def get_topdown_map_from_sim(sim, map_resolution=1024, draw_border=True, meters_per_pixel=None):
        # As habitat's: rows along z and columns along x from the navmesh's lower bound; a border of 2s.
        lower, upper = sim.pathfinder.get_bounds()
        rows = int((upper[2] - lower[2]) / meters_per_pixel)
        cols = int((upper[0] - lower[0]) / meters_per_pixel)
        grid = np.ones((rows, cols), np.uint8)
        grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = maps.MAP_BORDER_INDICATOR
        return grid

    maps.get_topdown_map_from_sim = get_topdown_map_from_sim
    habitat_sim = types.ModuleType("habitat_sim")
    habitat_sim.AgentState = AgentState
    habitat_sim.SixDOFPose = SixDOFPose
    npq = types.ModuleType("quaternion")
    npq.quaternion = FakeQuat
    for name, mod in {
        "habitat": habitat,
        "habitat.config": config_mod,
        "habitat.config.default_structured_configs": dsc,
        "habitat.utils": types.ModuleType("habitat.utils"),
        "habitat.utils.visualizations": types.ModuleType("habitat.utils.visualizations"),
        "habitat.utils.visualizations.maps": maps,
        "habitat_sim": habitat_sim,
        "quaternion": npq,
    }.items():
        monkeypatch.setitem(sys.modules, name, mod)
    config_mod.default_structured_configs = dsc
    habitat.config = config_mod
    return calls


def test_env_wiring_against_habitats_api(fake_habitat):
    cfg = HabitatEnvConfig(rig_headings_deg=(0, 120, 240), normalize_depth=True)
    env = HabitatNavEnv(cfg)
    assert isinstance(env, NavEnv)
    path, overrides = fake_habitat["config"]
    assert path == "benchmark/nav/objectnav/objectnav_hm3d.yaml" and "habitat.environment.max_episode_steps=500" in overrides
    sensors = env.habitat_config.habitat.simulator.agents.main_agent.sim_sensors
    assert sorted(sensors) == ["depth_1_sensor", "depth_2_sensor", "rgb_1_sensor", "rgb_2_sensor"]
    assert sensors["depth_2_sensor"].uuid == "depth_2" and sensors["rgb_1_sensor"].orientation == pytest.approx(
        [0, math.radians(120), 0]
    )
    # HM3D's table has chair = 0: shifted by one so that 0 means "no object".
    assert env.category_table == {"chair": 1, "bed": 2, "tv_monitor": 5}
    assert env.camera_spec.rig_headings == pytest.approx((0.0, math.radians(120), math.radians(240)))
    assert env.camera_spec.intrinsics.width == 640 and env.camera_spec.intrinsics.hfov_deg == pytest.approx(79.0)

    obs = env.reset()
    assert obs["objectgoal"].tolist() == [2] and obs["depth"][0, 0, 0] == pytest.approx(2.75)
    env.step(1)
    env.step({"action": 1})
    env.step(2)
    assert env._env.actions == ["move_forward", "move_forward", "turn_left"]
    m = env.get_metrics()
    assert m["num_steps"] == 3 and m["collisions"] == 1 and m["soft_spl"] == 0.3 and "top_down_map" not in m
    ep = env.current_episode
    assert ep.episode_id == "x:0" and ep.object_category == "bed" and ep.info["geodesic_distance"] == 4.2
    assert ep.start_rotation == pytest.approx(quat_from_yaw(math.pi / 2))
    env.step(0)
    assert env.episode_over
    with pytest.raises(RuntimeError, match="episode is over"):
        env.step(1)
    assert [e.episode_id for e in env.episodes] == ["x:0", "y:0"]
    env.reset(episode_id="y:0")
    assert env.current_episode.object_category == "chair" and not env.episode_over
    with pytest.raises(KeyError, match=r"episode 'x:99' is not in .*ids are <scene>:<habitat id>, e.g. x:0, y:0"):
        env.reset(episode_id="x:99")
    with pytest.raises(KeyError, match="episode '0' is not in"):
        env.reset(episode_id="0")  # a bare habitat id names one episode in every scene: refused
    top = env.top_down_map(0.1)
    assert isinstance(top, TopDownMap) and top.plan is None
    assert top.navigable.shape == (60, 40) and top.origin == (-1.0, -2.0) and top.cell == 0.1
    assert top.navigable[1:-1, 1:-1].all() and not top.navigable[0].any()  # the border is not navigable
    # The area seen is habitat's fog of war over that map, from the poses the sim reported.
    assert len(env._positions) == len(env._yaws) == 1
    assert 0.0 < env.seen_area_m2() <= 4.0 * 6.0
    env.close()


def test_stand_in_habitat_env_passes_the_conformance_check(fake_habitat):
    env = HabitatNavEnv(HabitatEnvConfig(width=64, height=48, normalize_depth=True))
    assert env.max_steps == 500 and env.has_semantics is False
    check_nav_env(env)
    env.close()


def test_habitat_scene_introspection_and_goal_override(fake_habitat):
    env = HabitatNavEnv(HabitatEnvConfig(width=64, height=48, normalize_depth=True, max_episode_steps=300))
    assert env.max_steps == 300
    env.reset(episode_id="x:0")
    assert isinstance(env, SceneIntrospection)
    for action in (2, 1, 1, 1):  # a left turn, then three forward steps (the stand-in's first one collides)
        env.step(action)
    traj = env.trajectory
    # Episode frame: the start at the origin; after a left turn, forward is (-sin 30°, 0, -cos 30°).
    forward = np.array([-math.sin(math.radians(30)), 0.0, -math.cos(math.radians(30))])
    np.testing.assert_allclose(traj, [np.zeros(3), np.zeros(3), np.zeros(3), 0.25 * forward, 0.5 * forward], atol=1e-6)
    # The episode frame's origin and heading are the start's in the world.
    world, yaw = env.episode_to_world_pose([0.0, 0.0, -1.0], 0.0)  # 1 m ahead of the start, which faces world -x
    np.testing.assert_allclose(world, [0.0, 0.2, 3.0], atol=1e-9)
    assert yaw == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(env.goal_view_points("bed"), [[0.0, 0.2, 1.0], [0.5, 0.2, 1.0]])
    with pytest.raises(KeyError, match="'bed' only"):
        env.goal_view_points("chair")
    # habitat's task reads the goal from the dataset: only the episode's own goal is accepted.
    env.reset(episode_id="y:0", goal="chair")
    assert env.current_episode.object_category == "chair" and len(env.trajectory) == 1
    with pytest.raises(GoalChangeError, match="cannot give an episode another goal"):
        env.reset(episode_id="y:0", goal="bed")
    with pytest.raises(GoalChangeError, match="no episode_id"):
        env.reset(goal="bed")
    env.close()


def test_render_episode_pose_sets_and_restores_the_agent(fake_habitat):
    env = HabitatNavEnv(HabitatEnvConfig())
    env.reset()
    agent = env._env.sim.agent
    saved = agent.state
    views = env.render_episode_pose([0.0, 0.0, -2.0], 0.0, heading_offsets=(0.0, math.radians(90)), pitch=0.0)
    assert agent.state is saved, "the agent's state is restored"
    assert all(call == (False, False) for call in agent.set_calls)
    # World heading = start heading (90°) + episode heading + offset, read back from the image.
    assert [int(v.rgb[0, 0, 0]) for v in views] == [90, 180]
    assert views[0].depth.shape == (48, 64) and views[0].depth.max() == 5.0 and views[0].depth.min() == 0.5
    assert views[1].heading_offset == pytest.approx(math.radians(90))
    # Views are posed in the episode frame: 2 m ahead of the start, at camera height.
    np.testing.assert_allclose(views[0].camera_to_world[:3, 3], [0.0, 0.88, -2.0], atol=1e-9)
    # And they agree with views_from_observations of an agent standing there.
    gps, compass = gps_compass([0, 0, 0], 0.0, [0.0, 0.0, -2.0], 0.0)
    obs = {"rgb": views[0].rgb, "depth": views[0].depth[..., None], "gps": gps, "compass": np.array([compass])}
    np.testing.assert_allclose(
        views_from_observations(obs, env.camera_spec)[0].camera_to_world, views[0].camera_to_world, atol=1e-6
    )


def test_the_runs_split_is_habitats_unless_the_options_name_one(fake_habitat):
    from imaginenav.envs.habitat.env import build_habitat_env

    assert build_habitat_env({}, dataset_root="unused", split="train", sim=None).config.split == "train"
    assert build_habitat_env({"split": "val"}, dataset_root="unused", split="train", sim=None).config.split == "val"


def test_render_world_pose_and_load_scene(fake_habitat):
    env = HabitatNavEnv(HabitatEnvConfig(width=64, height=48, normalize_depth=True))
    env.reset(episode_id="x:0")
    agent = env._env.sim.agent
    saved = agent.state
    # A world pose, as a Habitat-Web demonstration's agent state: heading 45 degrees in the world.
    view = env.render_world_pose([2.0, 0.2, -1.0], math.radians(45))[0]
    assert agent.state is saved and int(view.rgb[0, 0, 0]) == 45  # not the episode frame's 90 + 45
    np.testing.assert_allclose(view.camera_to_world[:3, 3], [2.0, 0.2 + 0.88, -1.0], atol=1e-6)
    assert view.meta["source"] == "habitat render_world_pose"
    env.load_scene("data/scene_datasets/hm3d/val/y.basis.glb")  # by base name: habitat prefixes scenes_dir
    assert env.current_episode.episode_id == "y:0"
    with pytest.raises(KeyError, match="no loaded habitat episode is in scene"):
        env.load_scene("z.glb")
    env.close()


def test_where2imagine_render_fn_switches_habitat_scenes(fake_habitat):
    from imaginenav.training.dataset import habitat_render_fn

    env = HabitatNavEnv(HabitatEnvConfig(width=64, height=48, normalize_depth=True))
    render = habitat_render_fn([env])
    view = render("mp3d/y/y.basis.glb", np.array([0.0, 0.2, 0.0]), math.radians(-30))
    assert env.current_episode.episode_id == "y:0" and int(view.rgb[0, 0, 0]) == -30 % 256
    render("x.basis.glb", np.array([0.0, 0.2, 0.0]), 0.0)
    assert env.current_episode.episode_id == "x:0"


def test_cli_run_and_eval_on_habitat(fake_habitat, tmp_path, monkeypatch):
    """``run`` and ``eval`` (run folders, report) with ``--env habitat`` on the stand-in habitat."""
    import json

    from imaginenav.cli import main

    monkeypatch.setattr(FakeEnv, "MAX_STEPS", 40)
    opts = ["--env", "habitat", "--env-opt", "width=64", "--env-opt", "height=48", "--env-opt", "normalize_depth=true"]
    opts += ["--env-opt", "max_episode_steps=40"]
    run_dir = tmp_path / "run"
    assert main(["run", *opts, "--agent", "random", "--episode", "y:0", "--out", str(run_dir)]) == 0
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["episode_id"] == "y:0" and metrics["num_steps"] == 40
    assert (run_dir / "topdown.png").is_file(), "the habitat env's own top-down map draws the picture"
    out = tmp_path / "eval"
    rc = main(["eval", *opts, "--methods", "random", "--run-folders", "--out", str(out), "--no-progress"])
    assert rc == 0
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert sorted(r["episode_id"] for r in rows) == ["x:0", "y:0"]
    # The habitat env's step limit (40), not the built-in sim's 500: the random agent's STOP is the budget.
    assert all(r["num_steps"] == 40 and r["failure_kind"] != "wrong_stop" for r in rows)
    assert all((Path(r["run_folder"]) / "topdown.png").is_file() for r in rows)
    assert (out / "report.html").is_file()


@pytest.mark.slow
def test_cli_eval_of_every_named_method_on_habitat(fake_habitat, tmp_path, monkeypatch):
    """``eval --table all`` with run folders and the report on the stand-in habitat with its
    semantic sensor (the named methods' semantic detector reads habitat's semantic annotations)."""
    import json

    from imaginenav.cli import main
    from imaginenav.eval.methods import TABLE1_METHODS, TABLE2_METHODS

    monkeypatch.setattr(FakeEnv, "MAX_STEPS", 30)
    opts = ["--env", "habitat", "--env-opt", "width=64", "--env-opt", "height=48", "--env-opt", "normalize_depth=true"]
    opts += ["--env-opt", "max_episode_steps=30", "--env-opt", "semantic=true"]
    out = tmp_path / "eval"
    assert main(["eval", *opts, "--table", "all", "--run-folders", "--out", str(out), "--no-progress"]) == 0
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    methods = set(TABLE1_METHODS + TABLE2_METHODS)
    assert {r["method"] for r in rows} == methods and len(rows) == 2 * len(methods)
    assert not [r for r in rows if r.get("error")], [r["error"] for r in rows if r.get("error")][:2]
    assert all((Path(r["run_folder"]) / "topdown.png").is_file() for r in rows)
    assert (out / "report.html").is_file()


# ------------------------------------------------------------------------------ real habitat
def _habitat_data_root() -> str:
    root = os.environ.get("IMAGINENAV_HABITAT_DATA")
    if not root or not os.path.isdir(os.path.join(root, "data", "datasets", "objectnav", "hm3d", "v1", "val")):
        pytest.skip(
            "set IMAGINENAV_HABITAT_DATA to a folder with data/datasets/objectnav/hm3d/v1/val and data/scene_datasets/hm3d"
        )
    return root


def test_real_habitat_episode_and_render():
    pytest.importorskip("habitat_sim", reason=f"needs {HABITAT_INSTALL_HINT}")
    pytest.importorskip("habitat", reason=f"needs {HABITAT_INSTALL_HINT}")
    root = _habitat_data_root()
    cwd = os.getcwd()
    os.chdir(root)
    try:
        env = HabitatNavEnv(HabitatEnvConfig(split="val"))
        obs = env.reset()
        assert obs["rgb"].shape == (480, 640, 3) and obs["depth"].shape == (480, 640, 1)
        assert obs["depth"].min() >= 0.5 and obs["depth"].max() <= 5.0
        np.testing.assert_allclose(obs["gps"], [0.0, 0.0], atol=1e-5)
        view = env.render_episode_pose([0.0, 0.0, 0.0], 0.0)[0]
        assert np.mean(np.abs(view.rgb.astype(int) - obs["rgb"].astype(int))) < 2.0
        after = env.step(2)  # turn left: the render did not move the agent
        assert float(after["compass"][0]) == pytest.approx(math.radians(30), abs=1e-3)
        assert {"distance_to_goal", "success", "spl", "soft_spl", "num_steps"} <= set(env.get_metrics())
        from imaginenav.envs.conformance import check_nav_env

        check_nav_env(env)
        env.close()
    finally:
        os.chdir(cwd)
