"""The component contracts: what each Protocol declares, and the defaults an explicit subclass inherits."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from imaginenav.core.geometry import RelativePose
from imaginenav.core.observations import CameraSpec
from imaginenav.core.protocols import (
    EnvBound,
    EpisodePoseRenderer,
    Planner,
    PointGoalController,
    Proposal,
    RecordsHistory,
    ViewSynthesizer,
    WaypointProposer,
)
from imaginenav.core.types import CycleRecord, Decision, Intrinsics, View


def _view(value: int = 0) -> View:
    return View(
        rgb=np.full((4, 4, 3), value, np.uint8),
        depth=np.ones((4, 4), np.float32),
        intrinsics=Intrinsics.from_hfov(4, 4, 79.0),
        camera_to_world=np.eye(4),
    )


def test_proposal_is_a_pose_and_whether_it_was_pulled_back():
    proposal = Proposal(RelativePose(0.0, 2.0, 0.1))
    assert proposal.pulled_back is False and proposal.pose.dy == 2.0
    assert Proposal(RelativePose(0.0, 1.0), pulled_back=True).pulled_back
    with pytest.raises(dataclasses.FrozenInstanceError):
        proposal.pulled_back = True  # type: ignore[misc]


def test_explicit_subclasses_inherit_the_declared_defaults():
    class Fixed(WaypointProposer):
        def propose(self, views):
            return [Proposal(RelativePose(0.0, 1.0)) for _ in views]

    class Greedy(Planner):
        def choose(self, target, options):
            return Decision(choice=0)

    assert Fixed().uses_imagination is True and isinstance(Fixed(), WaypointProposer)
    assert Greedy().needs_semantics is False and isinstance(Greedy(), Planner)


def test_default_imagine_batch_imagines_each_pair_in_order_and_checks_lengths():
    class Brighten(ViewSynthesizer):
        has_semantics = False

        def imagine(self, view, pose):
            return view.with_(rgb=view.rgb + np.uint8(pose.dy))

    synth = Brighten()
    out = synth.imagine_batch([_view(1), _view(2)], [RelativePose(0.0, 10.0), RelativePose(0.0, 20.0)])
    assert [int(v.rgb[0, 0, 0]) for v in out] == [11, 22]
    assert synth.imagine_batch([], []) == []
    with pytest.raises(ValueError, match="2 views but 1 poses"):
        synth.imagine_batch([_view(), _view()], [RelativePose(0.0, 1.0)])


def test_a_class_without_a_declared_member_does_not_conform():
    class ImagineOnly:
        def imagine(self, view, pose):
            return view

    class NoStatus:
        def reset(self, goal, obs=None):
            pass

        def act(self, obs):
            return None

    class Renders:
        def render_episode_pose(self, position, yaw, heading_offsets=(0.0,), pitch=0.0):
            return []

    assert not isinstance(ImagineOnly(), ViewSynthesizer)  # no has_semantics, no imagine_batch
    assert not isinstance(NoStatus(), PointGoalController)
    assert not isinstance(Renders(), EpisodePoseRenderer)  # no camera_spec: the oracle cannot know the height
    renders = Renders()
    renders.camera_spec = CameraSpec(Intrinsics.from_hfov(4, 4, 79.0))
    assert isinstance(renders, EpisodePoseRenderer)


def test_env_bound_and_records_history():
    class Bound:
        def bind(self, env) -> None:
            self.env = env

    class Recorder:
        def __init__(self) -> None:
            self.history = [CycleRecord(index=0, step=0, pose={"dx": 0.0, "dy": 0.0, "theta": 0.0})]
            self.events = [{"step": 3, "event": "stop"}]

    assert isinstance(Bound(), EnvBound) and not isinstance(Recorder(), EnvBound)
    recorder = Recorder()
    assert isinstance(recorder, RecordsHistory) and not isinstance(Bound(), RecordsHistory)
    assert recorder.history[0].to_dict() == {
        "index": 0,
        "step": 0,
        "pose": {"dx": 0.0, "dy": 0.0, "theta": 0.0},
        "proposals": [],
        "decision": {},
        "controller": {},
    }
