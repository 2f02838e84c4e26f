"""Run folders: written for any env; the top-down picture only for an env that is a SceneIntrospection."""

from __future__ import annotations

import json

import numpy as np
from PIL import Image

from imaginenav.core.types import CycleRecord, Intrinsics, View
from imaginenav.envs.base import EpisodeSpec, SceneIntrospection, TopDownMap
from imaginenav.runs.episode_report import write_episode_folder

EPISODE = EpisodeSpec("12", "scene_a", "bed", [1.0, 0.0, 2.0], [0.0, 0.0, 0.0, 1.0])


class PlainEnv:
    """A NavEnv that cannot show its scene (a robot driver, say): only what run code needs."""

    current_episode = EPISODE


class GridOnlyEnv(PlainEnv):
    """A SceneIntrospection whose top-down map is a navigable grid without a house plan (as habitat's).

    Its world frame is the episode frame shifted by the start position (heading 0)."""

    def __init__(self) -> None:
        self.converted: list[tuple[float, ...]] = []

    def top_down_map(self) -> TopDownMap:
        return TopDownMap(navigable=np.ones((40, 30), bool), origin=(-1.0, -1.0), cell=0.1)

    @property
    def trajectory(self) -> np.ndarray:
        return np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -0.25], [0.25, 0.0, -0.5]])

    def episode_to_world_pose(self, position, yaw):
        self.converted.append(tuple(float(v) for v in position))
        return np.asarray(position, dtype=float) + np.array(EPISODE.start_position), float(yaw)

    def goal_view_points(self, category: str) -> np.ndarray:
        assert category == "bed"
        return np.array([[1.5, 0.0, 0.5]])


def _record() -> CycleRecord:
    view = View(
        rgb=np.zeros((16, 16, 3), np.uint8),
        depth=np.ones((16, 16), np.float32),
        intrinsics=Intrinsics.from_hfov(16, 16, 79.0),
        camera_to_world=np.eye(4),
    )
    body = {"dx": 0.0, "dy": 1.0, "theta": 0.0}
    return CycleRecord(
        index=0,
        step=0,
        pose={"dx": 0.0, "dy": 0.0, "theta": 0.0},
        proposals=[{"view": 0, "camera_frame": body, "body_frame": body, "pulled_back": np.bool_(True)}],
        decision={"choice": 0, "offered": [0], "reason": "the only one", "fallback": False, "usage": {}},
        controller={"status": "reached", "steps": np.int64(4)},
        views=[view],
        imagined=[view],
    )


def test_folder_without_scene_introspection_has_no_topdown_picture(tmp_path):
    assert not isinstance(PlainEnv(), SceneIntrospection)
    metrics = {"success": np.float32(1.0), "spl": 0.5, "episode_id": "12", "object_category": "bed"}
    folder = write_episode_folder(
        tmp_path / "run", metrics=metrics, history=[_record()], events=[{"step": 4, "event": "stop"}],
        env=PlainEnv(), run_record={"seeds": {"run": np.int64(0)}}, target="bed",
    )
    assert not (folder / "topdown.png").exists()
    assert "topdown.png" not in (folder / "index.html").read_text()
    assert (folder / "cycles" / "cycle_000.png").exists()
    # numpy values become plain JSON (core.files.to_jsonable).
    assert json.loads((folder / "metrics.json").read_text())["success"] == 1.0
    assert json.loads((folder / "run.json").read_text()) == {"seeds": {"run": 0}}
    lines = [json.loads(line) for line in (folder / "events.jsonl").read_text().splitlines()]
    assert lines[0]["type"] == "cycle" and lines[0]["proposals"][0]["pulled_back"] is True
    assert lines[0]["controller"] == {"status": "reached", "steps": 4}
    assert lines[1] == {"type": "event", "step": 4, "event": "stop"}


def test_folder_of_an_env_with_a_grid_only_map_draws_the_trajectory_in_the_world(tmp_path):
    env = GridOnlyEnv()
    assert isinstance(env, SceneIntrospection)
    folder = write_episode_folder(
        tmp_path / "run", metrics={"success": 0.0, "spl": 0.0}, history=[_record()], events=[], env=env, target="bed"
    )
    with Image.open(folder / "topdown.png") as img:
        assert img.size[0] > 100 and img.size[1] > 100
    assert "topdown.png" in (folder / "index.html").read_text()
    # Every trajectory point, then the chosen waypoint (1 m ahead of the cycle's start), went through the env's frames.
    assert env.converted[:3] == [(0.0, 0.0, 0.0), (0.0, 0.0, -0.25), (0.25, 0.0, -0.5)]
    assert np.allclose(env.converted[3], (0.0, 0.0, -1.0))


def test_a_reused_folder_keeps_no_pictures_of_an_earlier_run(tmp_path):
    folder = tmp_path / "run"
    (folder / "cycles").mkdir(parents=True)
    for name in ("cycle_007.png", "views_007.png"):
        (folder / "cycles" / name).write_bytes(b"old")
    metrics = {"success": 1.0, "spl": 0.5, "episode_id": "1", "object_category": "bed"}
    write_episode_folder(folder, metrics=metrics, history=[_record()], events=[], env=PlainEnv(), target="bed")
    assert sorted(p.name for p in (folder / "cycles").iterdir()) == ["cycle_000.png", "views_000.png"]
