"""The ImagineNav agent in the real built-in world: a two-room house whose target is out of sight.

The house (``two_room_dataset`` in tests/conftest.py) is built by hand with ``MeshBuilder`` and
``world.furniture``: two 4 x 4 m rooms joined by a doorway, a bed in the far corner of the second.
Its one episode (``generate_scene_dataset``, ``write_dataset``) starts deep in room 1 with
``goal_visible_from_start`` False, which the first test checks again with ``is_goal_visible_from``.
The agent (semantic planner, oracle synthesizer, geometric controller, a six-camera rig at 128x128)
must find the bed, STOP at a view point, and leave the whole run folder.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

RESOLUTION = 128


def test_two_room_house_is_what_the_test_needs(two_room_dataset):
    """The start is in room 1, the bed in room 2, out of sight, reachable only through the doorway."""
    from imaginenav.world.viewpoints import is_goal_visible_from

    scene, grid, episode = two_room_dataset["scene"], two_room_dataset["grid"], two_room_dataset["episode"]
    layout = two_room_dataset["layout"]
    start = np.asarray(episode.start_position, float)
    assert layout["room_1_x"][0] < start[0] < layout["room_1_x"][1]
    assert not is_goal_visible_from(scene, grid, start, [layout["bed_instance"]], max_range=5.0, camera_height=0.88)
    assert [g.object_id for g in episode.goals] == [layout["bed_instance"]]
    # The only way between the rooms is the doorway: the geodesic path crosses x = 4 inside it.
    view_points = np.concatenate([g.view_point_positions() for g in episode.goals])
    path = grid.shortest_path(start, view_points)
    assert len(path) >= 2 and path[-1][0] > layout["room_2_x"][0]
    crossing = [(a, b) for a, b in zip(path[:-1], path[1:]) if (a[0] - 4.0) * (b[0] - 4.0) <= 0 and a[0] != b[0]]
    assert crossing
    a, b = crossing[0]
    z_at_wall = a[2] + (b[2] - a[2]) * (4.0 - a[0]) / (b[0] - a[0])
    assert layout["door_z"][0] < z_at_wall < layout["door_z"][1]
    assert episode.info["geodesic_distance"] > 4.0


def _run_config(root: Path, proposer: str):
    from imaginenav.compose.config import ComponentSpec, RunConfig, default_sim

    sim = default_sim()
    sim.sensor.width = sim.sensor.height = RESOLUTION
    return RunConfig(
        dataset_root=str(root),
        split="val",
        sim=sim,
        proposer=ComponentSpec(proposer),
        synthesizer=ComponentSpec("oracle"),
        planner=ComponentSpec("semantic"),
        detector=ComponentSpec("semantic"),
        controller=ComponentSpec("geometric"),
        seed=0,
        runs_dir=str(root / "runs"),
    )


def _check_run_folder(folder: Path, episode_id: str, proposer: str) -> None:
    """Every file of the run folder is there and says what it should."""
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["episode_id"] == episode_id and metrics["object_category"] == "bed"
    assert metrics["success"] == 1.0, f"the agent did not find the bed: {metrics}"
    assert 0.0 < metrics["spl"] <= 1.0
    assert metrics["num_steps"] < 500

    record = json.loads((folder / "run.json").read_text())
    assert record["config"]["proposer"]["name"] == proposer
    assert record["config"]["synthesizer"]["name"] == "oracle"
    assert record["config"]["planner"]["name"] == "semantic"
    assert record["config"]["sim"]["sensor"]["width"] == RESOLUTION
    assert record["seeds"] == {"run": 0}
    assert "git_revision" in record
    import imaginenav

    # An editable install in a checkout records the checkout's commit (None outside one).
    package_checkout = Path(imaginenav.__file__).resolve().parents[2]
    if (package_checkout / ".git").exists():
        assert re.fullmatch(r"[0-9a-f]{40}(-dirty)?", record["git_revision"] or ""), record["git_revision"]

    lines = [json.loads(line) for line in (folder / "events.jsonl").read_text().splitlines() if line.strip()]
    cycles = [r for r in lines if r["type"] == "cycle"]
    events = [r for r in lines if r["type"] == "event"]
    # The bed is out of sight at the start, so at least one planning cycle chose where to go.
    assert cycles and cycles[0]["step"] == 0
    assert all(len(c["proposals"]) == 6 and c["decision"]["choice"] in range(6) for c in cycles)
    assert [e["event"] for e in events][0] == "target_seen" and events[-1]["event"] == "stop"

    with Image.open(folder / "topdown.png") as img:
        assert img.size[0] > 100 and img.size[1] > 100
    cycle_images = sorted((folder / "cycles").glob("cycle_*.png"))
    view_images = sorted((folder / "cycles").glob("views_*.png"))
    assert [p.name for p in cycle_images] == [f"cycle_{c['index']:03d}.png" for c in cycles]
    assert len(view_images) == len(cycles)
    for path in cycle_images[:1] + view_images[:1]:
        with Image.open(path) as img:
            assert min(img.size) >= RESOLUTION
    page = (folder / "index.html").read_text()
    assert "topdown.png" in page
    for path in cycle_images:
        assert f"cycles/{path.name}" in page


def _run_and_check(two_room_dataset, proposer: str, tmp_path: Path) -> None:
    from imaginenav.compose.episode import run_episode_to_folder

    episode_id = str(two_room_dataset["episode"].episode_id)
    config = _run_config(two_room_dataset["root"], proposer)
    folder = tmp_path / "run"
    result = run_episode_to_folder(config, episode_id=episode_id, out_dir=folder)
    assert result.folder == folder
    assert result.metrics["success"] == 1.0
    _check_run_folder(folder, episode_id, proposer)


@pytest.mark.gl
def test_agent_finds_the_bed_in_the_other_room_uniform(two_room_dataset, tmp_path):
    _run_and_check(two_room_dataset, "uniform", tmp_path)


@pytest.mark.gl
def test_agent_finds_the_bed_in_the_other_room_where2imagine(two_room_dataset, tmp_path):
    from imaginenav.proposers.where2imagine import default_checkpoint_path

    path = default_checkpoint_path()
    if not path.exists():
        pytest.skip(
            f"no Where2Imagine checkpoint at {path}: train one with `imaginenav where2imagine train --data-dir DATA "
            f"--out-dir OUT` (DATA: pairs from `imaginenav where2imagine build`) and copy "
            f"OUT/where2imagine_t11.safetensors and OUT/where2imagine_t11.json into {path.parent}"
        )
    _run_and_check(two_room_dataset, "where2imagine", tmp_path)


def test_run_folder_survives_a_cycle_that_turned_around(tmp_path):
    """A cycle with no option worth driving to records choice None; its run folder must still be written."""
    from imaginenav.core.types import CycleRecord, Intrinsics, View
    from imaginenav.runs.episode_report import write_episode_folder

    view = View(
        rgb=np.zeros((32, 32, 3), np.uint8),
        depth=np.full((32, 32), 0.5, np.float32),
        intrinsics=Intrinsics.from_hfov(32, 32, 79.0),
        camera_to_world=np.eye(4),
    )
    # As ImagineNavAgent._behaviour records it when _offered() is empty.
    record = CycleRecord(
        index=0,
        step=0,
        pose={"dx": 0.0, "dy": 0.0, "theta": 0.0},
        proposals=[
            {
                "view": i,
                "camera_frame": {"dx": 0.0, "dy": 0.2, "theta": 0.0},
                "body_frame": {"dx": 0.0, "dy": 0.2, "theta": 0.0},
                "pulled_back": True,
            }
            for i in range(6)
        ],
        decision={"choice": None, "reason": "no option leads anywhere: turning around", "fallback": True, "usage": {}},
        controller={"status": "turned_around", "steps": 6},
        views=[view] * 6,
        imagined=[view] * 6,
    )
    folder = write_episode_folder(tmp_path / "run", metrics={"success": 0.0, "spl": 0.0}, history=[record], events=[])
    assert (folder / "index.html").exists() and (folder / "cycles" / "cycle_000.png").exists()
    assert "turning around" in (folder / "index.html").read_text()

    # A choice among offered views: the page says which view it was and which of the planner's options.
    record.decision = {
        "choice": 3,
        "offered": [2, 3, 4],
        "reason": "option 2 looks the most open",
        "fallback": False,
        "usage": {},
    }
    page = (write_episode_folder(tmp_path / "run2", metrics={}, history=[record], events=[]) / "index.html").read_text()
    assert "chose view 4 of the offered views [3, 4, 5] (the planner's option 2)" in page


def test_target_surface_points_back_project_the_detection_through_its_view() -> None:
    """A 5 x 5 patch around a pixel (or a mask) at 2 m depth lands 2 m along the camera's view, in episode (x, z)."""
    from imaginenav.agents.imaginenav import target_surface_points
    from imaginenav.core.geometry import camera_to_world
    from imaginenav.core.protocols import Detection
    from imaginenav.core.types import Intrinsics, View

    intrinsics = Intrinsics.from_hfov(64, 48, 79.0)
    depth = np.full((48, 64), 2.0, np.float32)
    turned = camera_to_world(np.array([1.0, 0.0, -3.0]), np.pi / 2, 0.0, 0.88)  # at (1, -3), facing -x (left)
    views = [
        View(rgb=np.zeros((48, 64, 3), np.uint8), depth=depth, intrinsics=intrinsics, camera_to_world=np.eye(4)),
        View(rgb=np.zeros((48, 64, 3), np.uint8), depth=depth, intrinsics=intrinsics, camera_to_world=turned),
    ]
    centre = (32, 24)
    right = (32 + 0.5 - intrinsics.cx) / intrinsics.fx * 2.0  # the pixel centre's offset right of the axis at 2 m
    points = target_surface_points([Detection(view_index=0, pixel=centre)], views)
    assert points.shape == (25, 2)
    assert np.allclose(points.mean(axis=0), [right, -2.0])  # 2 m ahead (-z) of the origin
    mask = np.zeros((48, 64), bool)
    mask[24, 32] = True
    (point,) = target_surface_points([Detection(view_index=1, pixel=(0, 0), mask=mask)], views)
    assert np.allclose(point, [1.0 - 2.0, -3.0 - right])  # 2 m along -x from (1, -3); its right is -z
    both = target_surface_points([Detection(0, centre), Detection(1, (0, 0), mask=mask)], views)
    assert both.shape == (26, 2)
    # Depth outside the view's valid range (no return) gives no points.
    views[0].depth = np.full((48, 64), 5.0, np.float32)
    assert target_surface_points([Detection(0, centre)], views).shape == (0, 2)


def test_a_waypoint_the_controller_cannot_step_toward_is_not_offered_again():
    """Without this, a cycle that sees the same views chooses the same unreachable waypoint forever."""
    import math as _math

    import numpy as _np

    from imaginenav.agents.imaginenav import ImagineNavAgent, ImagineNavAgentConfig
    from imaginenav.core.geometry import RelativePose
    from imaginenav.core.observations import CameraSpec, camera_key
    from imaginenav.core.protocols import Proposal
    from imaginenav.core.types import Action, Decision, Intrinsics

    headings = tuple(_math.radians(h) for h in (0, 60, 120, 180, 240, 300))
    spec = CameraSpec(Intrinsics.from_hfov(16, 16, 79.0), rig_headings=headings)

    class TwoMetres:
        uses_imagination = False

        def propose(self, views):
            return [Proposal(RelativePose(0.0, 2.0, 0.0)) for _ in views]

    class FirstOption:
        def choose(self, target, options):
            return Decision(choice=0, reason="first")

    class NoDetection:
        def detect(self, target, views):
            return []

    class GivesUpAtOnce:
        status = "gave_up"

        def reset(self, goal, obs=None):
            pass

        def act(self, obs):
            return None

    agent = ImagineNavAgent(
        ImagineNavAgentConfig(imagine=False),
        spec,
        proposer=TwoMetres(),
        synthesizer=None,
        planner=FirstOption(),
        detector=NoDetection(),
        controller=GivesUpAtOnce(),
        target_name="bed",
    )
    obs = {"gps": _np.zeros(2, _np.float32), "compass": _np.zeros(1, _np.float32), "objectgoal": _np.array([1])}
    for k in range(6):
        obs[camera_key("rgb", k)] = _np.zeros((16, 16, 3), _np.uint8)
        obs[camera_key("depth", k)] = _np.full((16, 16, 1), 5.0, _np.float32)
    agent.reset()
    action = agent.act(obs)
    chosen = [rec.decision["choice"] for rec in agent.history]
    assert action in (Action.TURN_LEFT, Action.TURN_RIGHT)  # all six failed: it turns around
    assert chosen[:6] == [0, 1, 2, 3, 4, 5] and chosen[6] is None


def _rig_obs(size: int = 16, depth: float = 5.0) -> dict:
    from imaginenav.core.observations import camera_key

    obs = {"gps": np.zeros(2, np.float32), "compass": np.zeros(1, np.float32), "objectgoal": np.array([1])}
    for k in range(6):
        obs[camera_key("rgb", k)] = np.zeros((size, size, 3), np.uint8)
        obs[camera_key("depth", k)] = np.full((size, size, 1), depth, np.float32)
    return obs


def test_agent_uses_the_declared_capabilities_of_its_components(caplog):
    """Proposals say which were pulled back (the cycle record copies it), imagination goes through
    ``imagine_batch`` (the Protocol's default for a synthesizer that only has ``imagine``), and the
    controller's ``status`` is what the cycle records; the agent keeps ``history`` and ``events``."""
    import math as _math

    from imaginenav.agents.imaginenav import ImagineNavAgent, ImagineNavAgentConfig
    from imaginenav.core.geometry import RelativePose
    from imaginenav.core.observations import CameraSpec
    from imaginenav.core.protocols import (
        Proposal,
        RecordsHistory,
        ViewSynthesizer,
        WaypointProposer,
    )
    from imaginenav.core.types import Decision, Intrinsics

    headings = tuple(_math.radians(h) for h in (0, 60, 120, 180, 240, 300))
    spec = CameraSpec(Intrinsics.from_hfov(16, 16, 79.0), rig_headings=headings)

    class EveryOtherPulledBack(WaypointProposer):
        def propose(self, views):
            return [Proposal(RelativePose(0.0, 1.0 if k % 2 else 2.0, 0.0), pulled_back=bool(k % 2)) for k in range(len(views))]

    class Tinting(ViewSynthesizer):
        has_semantics = False

        def __init__(self):
            self.calls = 0

        def imagine(self, view, pose):
            self.calls += 1
            return view.with_(rgb=np.full_like(view.rgb, int(10 * pose.dy)))

    class Last:
        def choose(self, target, options):
            self.seen = [int(o.view.rgb[0, 0, 0]) for o in options]
            return Decision(choice=len(options) - 1, reason="last")

    class NoDetection:
        def detect(self, target, views):
            return []

    class OneStepThenReached:
        status = "idle"

        def reset(self, goal, obs=None):
            self.status, self.steps = "running", 0

        def act(self, obs):
            if self.steps:
                self.status = "reached"
                return None
            self.steps += 1
            return 1

    synthesizer, planner = Tinting(), Last()
    agent = ImagineNavAgent(
        ImagineNavAgentConfig(),
        spec,
        proposer=EveryOtherPulledBack(),
        synthesizer=synthesizer,
        planner=planner,
        detector=NoDetection(),
        controller=OneStepThenReached(),
        target_name="bed",
    )
    assert isinstance(agent, RecordsHistory) and isinstance(synthesizer, ViewSynthesizer)
    agent.reset()
    assert agent.act(_rig_obs()) == 1
    with caplog.at_level("INFO", logger="imaginenav.agents.imaginenav"):
        agent.act(_rig_obs())  # the controller is done: the next cycle starts
    assert "the controller ended the sub-goal reached after 1 steps" in caplog.text
    first = agent.history[0]
    assert synthesizer.calls >= 6 and planner.seen == [20, 10, 20, 10, 20, 10]
    assert [p["pulled_back"] for p in first.proposals] == [False, True] * 3
    assert first.controller == {"status": "reached", "steps": 1}
    assert first.to_dict()["decision"]["choice"] == 5
    agent.reset()
    assert agent.history == [] and agent.events == []


def test_agent_that_imagines_needs_a_synthesizer():
    from imaginenav.agents.imaginenav import ImagineNavAgent, ImagineNavAgentConfig
    from imaginenav.core.observations import CameraSpec
    from imaginenav.core.types import Intrinsics

    with pytest.raises(ValueError, match="no synthesizer"):
        ImagineNavAgent(
            ImagineNavAgentConfig(imagine=True),
            CameraSpec(Intrinsics.from_hfov(16, 16, 79.0)),
            proposer=None,
            synthesizer=None,
            planner=None,
            detector=None,
            controller=None,
        )


def test_approach_keeps_the_panorama_views_its_detections_index_when_a_later_look_sees_nothing() -> None:
    """Seen by rig camera 3 in the panorama, then lost on the forward camera: the next attempt still
    back-projects the detection through camera 3 (it indexed past the one forward view before)."""
    import math

    from imaginenav.agents.imaginenav import ImagineNavAgentConfig, approach_target
    from imaginenav.core.observations import CameraSpec, camera_key
    from imaginenav.core.protocols import Detection
    from imaginenav.core.types import Action, Intrinsics

    headings = tuple(math.radians(h) for h in (0, 60, 120, 180, 240, 300))
    spec = CameraSpec(Intrinsics.from_hfov(16, 16, 79.0), rig_headings=headings)
    obs = {"gps": np.zeros(2), "compass": np.zeros(1)}
    for k in range(6):
        obs[camera_key("rgb", k)] = np.zeros((16, 16, 3), np.uint8)
        obs[camera_key("depth", k)] = np.full((16, 16, 1), 3.0, np.float32)
    from imaginenav.core.observations import views_from_observations

    panorama = views_from_observations(obs, spec)

    class LosesIt:
        def detect(self, target, views):
            return []

    class ReachesAtOnce:
        status = "reached"

        def reset(self, goal, obs=None):
            pass

        def act(self, obs):
            return None

    config = ImagineNavAgentConfig(sensing="forward", max_approach_attempts=2)
    actions = approach_target(
        obs, "bed", [Detection(view_index=3, pixel=(8, 8))], panorama, config=config, camera_spec=spec,
        detector=LosesIt(), controller=ReachesAtOnce(), log=lambda kind, **data: None,
    )  # fmt: skip
    taken = [next(actions)]
    try:
        while True:
            taken.append(actions.send(obs))
    except StopIteration:
        pass
    assert taken[-1] == Action.STOP and len(taken) > 1
