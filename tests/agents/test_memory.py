"""agents.memory: the place memory (trail, keyframes, options left behind, routes back), and the
ImagineNav agent using it: backtracking when every option leads to explored space, and the stop check."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imaginenav.agents.memory import PlaceMemory, view_descriptor
from imaginenav.core.geometry import RelativePose
from imaginenav.core.types import Intrinsics, View


def _view(seed: int, size: int = 16) -> View:
    rng = np.random.default_rng(seed)
    return View(
        rgb=rng.integers(0, 256, size=(size, size, 3), dtype=np.uint8),
        depth=np.full((size, size), 3.0, np.float32),
        intrinsics=Intrinsics.from_hfov(size, size, 79.0),
        camera_to_world=np.eye(4),
    )


def _at(x: float, y: float) -> RelativePose:
    return RelativePose(x, y, 0.0)


def test_the_trail_says_what_is_explored_and_since_when():
    memory = PlaceMemory(explored_radius=1.0)
    for step, y in enumerate(np.arange(0.0, 3.01, 0.25)):
        memory.note_position(_at(0.0, float(y)), step)
    assert memory.recall((0.0, 0.5), step=20).explored
    assert memory.recall((0.0, 0.5), step=20).steps_since_seen == 20 - 5  # last within 1 m: y = 1.25, step 5
    assert not memory.recall((3.0, 0.0), step=20).explored and memory.recall((3.0, 0.0), step=20).steps_since_seen is None


def test_keyframes_are_kept_where_the_place_or_the_view_is_new():
    memory = PlaceMemory(keyframe_spacing=1.5)
    a, b = [_view(1)] * 6, [_view(2)] * 6
    memory.observe_cycle(step=0, pose=_at(0, 0), views=a, offered=[], taken=None)
    memory.observe_cycle(step=5, pose=_at(0, 1.0), views=a, offered=[], taken=None)  # near, alike: the same keyframe
    assert len(memory.keyframes) == 1
    memory.observe_cycle(step=9, pose=_at(0, 1.0), views=b, offered=[], taken=None)  # near, looks different: new
    memory.observe_cycle(step=14, pose=_at(0, 3.0), views=a, offered=[], taken=None)  # far: new
    assert [k.step for k in memory.keyframes] == [0, 9, 14]
    assert float(view_descriptor(a) @ view_descriptor(a)) == pytest.approx(1.0)
    assert float(view_descriptor(a) @ view_descriptor(b)) < 0.9


def test_options_not_taken_are_left_behind_until_the_agent_gets_there():
    memory = PlaceMemory(explored_radius=1.0)
    memory.note_position(_at(0, 0), 0)
    offered = [("1", (0.0, 2.0), _view(1)), ("2", (2.0, 0.0), _view(2)), ("3", (0.0, 0.5), _view(3))]
    memory.observe_cycle(step=0, pose=_at(0, 0), views=[_view(0)], offered=offered, taken="1")
    # "1" was taken; "3" leads where the agent stands (explored): only "2" is left behind.
    assert [c.label for c in memory.candidates] == ["2"]
    memory.note_position(_at(1.5, 0.0), 8)
    assert memory.candidates == []


def test_the_memory_stays_bounded_and_keeps_the_keyframes_options_were_left_at():
    memory = PlaceMemory(keyframe_spacing=1.0, max_keyframes=5, max_candidates=3)
    for k in range(12):
        offered = [("a", (10.0 + k, 50.0), _view(100 + k))] if k == 2 else []
        memory.observe_cycle(step=k, pose=_at(0, 2.0 * k), views=[_view(k)], offered=offered, taken=None)
    assert len(memory.keyframes) == 5
    assert memory.keyframes[0].step == 0 and memory.keyframes[-1].step == 11  # the chain's ends stay
    (candidate,) = memory.candidates
    assert candidate.keyframe in {k.index for k in memory.keyframes}


def test_a_route_back_goes_keyframe_to_keyframe_and_ends_at_the_option():
    memory = PlaceMemory(keyframe_spacing=1.5, explored_radius=1.0)
    # An L-shaped walk: (0,0) -> (0,4) -> (4,4); an option was left at the start, pointing to (-2, 0).
    path = [(0, 0), (0, 2), (0, 4), (2, 4), (4, 4)]
    for k, (x, y) in enumerate(path):
        offered = [("west", (-2.0, 0.0), _view(50))] if k == 0 else []
        memory.observe_cycle(step=10 * k, pose=_at(x, y), views=[_view(k)], offered=offered, taken=None)
    (candidate,) = memory.candidates
    route = memory.route_to(candidate, _at(4.0, 4.0))
    assert route == [(2.0, 4.0), (0.0, 4.0), (0.0, 2.0), (0.0, 0.0), (-2.0, 0.0)]  # not across the corner


class _Pose:
    """A stand-in world for the agent: episode-frame pose, teleported by the stub controller."""

    def __init__(self) -> None:
        self.x, self.y, self.theta = 0.0, 0.0, 0.0
        self.goal: tuple[float, float] | None = None

    def obs(self) -> dict:
        # habitat's gps is (x, -z) of the episode frame: (right, forward) here -> gps = (-forward?, ...);
        # built from the project's own conversion so that the agent reads back exactly (x, y, theta).
        from imaginenav.core.geometry import gps_compass
        from imaginenav.core.observations import camera_key

        position = np.array([self.x, 0.0, -self.y])
        gps, compass = gps_compass(np.zeros(3), 0.0, position, self.theta)
        out = {"gps": gps.astype(np.float32), "compass": np.array([compass], np.float32), "objectgoal": np.array([1])}
        for k in range(6):
            out[camera_key("rgb", k)] = np.full((16, 16, 3), 10 * k + int(self.x * 7 + self.y * 3) % 200, np.uint8)
            out[camera_key("depth", k)] = np.full((16, 16, 1), 5.0, np.float32)
        return out


def _agent(memory: str, world: _Pose, proposals):
    from imaginenav.agents.imaginenav import ImagineNavAgent, ImagineNavAgentConfig
    from imaginenav.core.geometry import compose, relative_pose_to_goal
    from imaginenav.core.observations import CameraSpec, agent_pose
    from imaginenav.core.protocols import Proposal
    from imaginenav.core.types import Decision

    headings = tuple(math.radians(h) for h in (0, 60, 120, 180, 240, 300))
    spec = CameraSpec(Intrinsics.from_hfov(16, 16, 79.0), rig_headings=headings)

    class Scripted:
        """Proposes, per cycle, the episode-frame points ``proposals(cycle)`` (one per view)."""

        uses_imagination = False
        cycle = 0

        def propose(self, views):
            here = RelativePose(world.x, world.y, world.theta)
            points = proposals(self.cycle)
            self.cycle += 1
            out = []
            for view, (px, py) in zip(views, points):
                camera = compose(here, RelativePose(0.0, 0.0, view.heading_offset))
                out.append(Proposal(relative_pose_to_goal(camera, RelativePose(px, py, 0.0))))
            return out

    class First:
        def choose(self, target, options):
            return Decision(choice=0, reason="first")

    class Blind:
        def detect(self, target, views):
            return []

    class Teleport:
        """Reaches any goal in one forward step (the stand-in world moves the agent there)."""

        status = "reached"

        def reset(self, goal, obs=None):
            me = agent_pose(obs)
            target = compose(me, goal)
            world.goal = (target.dx, target.dy)
            self.sent = False

        def act(self, obs):
            if self.sent:
                return None
            self.sent = True
            return 1

    return ImagineNavAgent(
        ImagineNavAgentConfig(imagine=False, memory=memory),
        spec,
        proposer=Scripted(),
        synthesizer=None,
        planner=First(),
        detector=Blind(),
        controller=Teleport(),
        target_name="bed",
    )


def _drive(agent, world: _Pose, steps: int) -> list[tuple[float, float]]:
    visited = []
    obs = world.obs()
    for _ in range(steps):
        action = agent.act(obs)
        if action == 1 and world.goal is not None:
            world.x, world.y = world.goal
            visited.append((round(world.x, 3), round(world.y, 3)))
        elif action in (2, 3):
            world.theta += math.radians(30.0) * (1 if action == 2 else -1)
        obs = world.obs()
    return visited


def test_with_keyframes_the_agent_backtracks_when_every_option_leads_back():
    """Cycle 0 offers six ways out of the start and takes the first (2 m ahead); from there every
    option leads back to the start (explored). The keyframe memory goes back, through the start's
    keyframe, to an option it left behind; the revisit filter (today's default) just walks back."""

    def proposals(cycle):
        if cycle == 0:
            return [(0.0, 2.0), (2.0, 0.0), (-2.0, 0.0), (1.5, -1.5), (-1.5, -1.5), (0.0, -2.0)]
        return [(0.0, 0.2)] * 6  # all lead back to the start

    world = _Pose()
    agent = _agent("keyframes", world, proposals)
    visited = _drive(agent, world, 4)
    backtracks = [e for e in agent.events if e["event"] == "backtrack"]
    assert backtracks and backtracks[0]["to"] == [2.0, 0.0] and backtracks[0]["legs"] == 2
    assert visited[:3] == [(0.0, 2.0), (0.0, 0.0), (2.0, 0.0)]  # ahead, back to the start's keyframe, the option left
    assert agent.history[1].memory["explored"] == [True] * 6 and agent.history[1].decision["backtrack"]

    world = _Pose()
    agent = _agent("revisit", world, proposals)
    visited = _drive(agent, world, 3)
    assert not [e for e in agent.events if e["event"] == "backtrack"]
    assert visited[:2] == [(0.0, 2.0), (0.0, 0.2)] and agent.history[1].memory is None


def test_the_stop_check_asks_the_detector_or_looks_again_near_the_place():
    from imaginenav.agents.imaginenav import confirm_target
    from imaginenav.core.protocols import Detection

    class Says:
        def __init__(self, answer):
            self.answer = answer

        def detect(self, target, views):
            raise AssertionError("a detector that confirms is asked its own question")

        def confirm(self, target, views):
            return self.answer

    class Sees:
        def __init__(self, found):
            self.found = found

        def detect(self, target, views):
            return [Detection(view_index=0, pixel=(8, 8))] if self.found else []

    view = _view(0)  # depth 3 m straight ahead of a camera at the origin facing -z: the point (0, -3)
    assert confirm_target(Says(True), "bed", [view], np.array([0.0, 0.0]), radius=1.0) is True
    assert confirm_target(Says(False), "bed", [view], np.array([0.0, 0.0]), radius=1.0) is False
    assert confirm_target(Sees(False), "bed", [view], np.array([0.0, -3.0]), radius=1.0) is False
    assert confirm_target(Sees(True), "bed", [view], np.array([0.0, -3.0]), radius=1.0) is True
    assert confirm_target(Sees(True), "bed", [view], np.array([5.0, 5.0]), radius=1.0) is False  # something else
