"""Our habitat path against habitat-lab's real code: its ``ObjectNavDatasetV1`` reading our
``world make`` output, its config schema taking our overrides for every benchmark, its
``Benchmark`` loop driving our agent wrapper.

habitat-lab runs in a venv of its own (``scripts/setup_habitat_lab_env.sh``, which
``scripts/test.sh`` sources: numpy 1.26.4 and gym 0.23, with ``habitat_sim``, ``magnum`` and
``corrade`` stubbed); one subprocess runs ``habitat_lab_checks.py`` there and these tests read
its JSON. Run outside ``scripts/test.sh``, they skip saying how to make that venv.
"""

from __future__ import annotations

import gzip
import json
import os
import subprocess
from pathlib import Path
from types import SimpleNamespace

import pytest

from imaginenav.envs.habitat.config import BENCHMARKS
from imaginenav.envs.habitat.env import episode_key

HERE = Path(__file__).resolve().parent
SRC = HERE.parents[2] / "src"


@pytest.fixture(scope="module")
def habitat_lab(builtin_dataset, habitat_lab_python):
    """What habitat-lab's own code made of our dataset, configs and agent (one subprocess)."""
    python = habitat_lab_python
    env = dict(os.environ, PYTHONPATH=str(SRC))
    done = subprocess.run(
        [python, str(HERE / "habitat_lab_checks.py"), str(builtin_dataset), "val"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def _our_episodes(root: Path) -> list[dict]:
    episodes = []
    for content in sorted((root / "val" / "content").glob("*.json.gz")):
        episodes += json.loads(gzip.open(content).read())["episodes"]
    return episodes


def test_habitat_labs_dataset_reader_reads_world_make_output(habitat_lab, builtin_dataset):
    assert habitat_lab["habitat_lab_version"].startswith("0.3")
    read = habitat_lab["dataset"]["episodes"]
    ours = _our_episodes(Path(builtin_dataset))
    assert len(read) == len(ours) > 0
    assert sorted((Path(e["scene_id"]).name, e["object_category"], e["start_position"]) for e in read) == sorted(
        (Path(e["scene_id"]).name, e["object_category"], e["start_position"]) for e in ours
    )
    # habitat-lab renumbers episode ids from 0 in each scene's file: ids repeat across scenes, so
    # the habitat env names an episode by its scene and id (envs.habitat.env.episode_key).
    by_scene: dict[str, list[str]] = {}
    for e in read:
        by_scene.setdefault(Path(e["scene_id"]).name, []).append(e["episode_id"])
    assert len(by_scene) >= 2 and all(ids == [str(i) for i in range(len(ids))] for ids in by_scene.values())
    keys = [episode_key(SimpleNamespace(**e)) for e in read]
    assert len(set(keys)) == len(read) and keys[0] == f"{Path(read[0]['scene_id']).name.split('.')[0]}:0"
    for episode in read:
        # Every episode with its goals: ObjectGoals of its own category, each with view points.
        assert episode["goal_types"] == ["ObjectGoal"] and episode["goal_categories"] == [episode["object_category"]]
        assert episode["view_points"] > 0 and episode["first_view_point"] is not None
        assert episode["scene_id"].startswith(str(builtin_dataset)), "scenes_dir prefixes the scene path"
        assert episode["geodesic_distance"] > 0
    table = habitat_lab["dataset"]["category_to_task_category_id"]
    assert {"chair", "bed", "plant", "toilet", "tv_monitor", "sofa"} <= set(table)


@pytest.mark.parametrize("name", sorted(BENCHMARKS))
def test_every_benchmarks_overrides_fit_habitat_labs_schema(habitat_lab, name):
    for key in (name, f"{name}+semantic"):
        got = habitat_lab["configs"][key]
        assert "error" not in got, got.get("error")
        # habitat's ObjectNav body, as the paper's (objectnav_hm3d.yaml), on depth in metres.
        assert got["rgb"] == {"width": 640, "height": 480, "hfov": 79, "position": [0.0, 0.88, 0.0]}
        assert got["depth_normalize"] is False and got["depth_range"] == [0.5, 5.0]
        assert got["agent"] == [0.88, 0.18] and got["turn_angle"] == 30 and got["tilt_angles"] == [30, 30]
        assert got["max_episode_steps"] == 500 and got["dataset_type"] == "ObjectNav-v1"
        assert got["data_path"] == BENCHMARKS[name]["data_path"]
        assert {"distance_to_goal", "success", "spl", "soft_spl"} <= set(got["measurements"])
        assert {"objectgoal_sensor", "compass_sensor", "gps_sensor"} <= set(got["lab_sensors"])
        assert {"rgb_1", "depth_1", "rgb_2", "depth_2"} <= set(got["sensor_uuids"])  # the rig's cameras
        assert ("semantic" in got["sensor_uuids"]) == key.endswith("+semantic")


def test_habitat_labs_benchmark_loop_drives_our_agent_wrapper(habitat_lab):
    loop = habitat_lab["benchmark"]
    assert loop["is_habitat_agent"] is True
    assert loop["actions"] == [{"action": 1}, {"action": 1}, {"action": 0}] * 2
    assert loop["goal_ids_seen"] == [[1, 1, 1], [1, 1, 1]], "HM3D's chair (0) shifted to 1"
    assert loop["metrics"] == {"success": 1.0, "spl": 0.5}
