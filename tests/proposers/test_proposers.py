"""Uniform and Where2Imagine proposers: one pose per view, in that view's camera frame."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from imaginenav.core.geometry import camera_to_world
from imaginenav.core.protocols import Proposal, WaypointProposer
from imaginenav.core.types import Intrinsics, View
from imaginenav.proposers.common import to_body_frame
from imaginenav.proposers.uniform import NoImaginationProposer, UniformProposer
from imaginenav.proposers.where2imagine import MissingCheckpointError, Where2ImagineProposer, default_checkpoint_path
from imaginenav.where2imagine.checkpoint import save_checkpoint
from imaginenav.where2imagine.model import Where2ImagineNet

torch.set_num_threads(2)

INTR = Intrinsics.from_hfov(48, 48, 79.0)


def _panorama(wall_at=(1,)):
    """Six rig views 60 deg apart; those in ``wall_at`` face a wall 1.2 m away, the rest are open."""
    views = []
    for k in range(6):
        offset = math.radians(60.0 * k)
        depth = np.full((48, 48), 1.2 if k in wall_at else 5.0, dtype=np.float32)
        rgb = np.full((48, 64, 3), 40 * k, dtype=np.uint8)  # not square: the proposer resizes
        views.append(
            View(
                rgb=rgb,
                depth=depth,
                intrinsics=INTR,
                camera_to_world=camera_to_world([0, 0, 0], offset, 0.0, 0.88),
                heading_offset=offset,
            )
        )
    return views


def test_uniform_proposer_two_metres_ahead_of_each_view_with_pull_back():
    proposer = UniformProposer(distance=2.0)
    assert isinstance(proposer, WaypointProposer) and proposer.uses_imagination
    proposals = proposer.propose(_panorama(wall_at=(1, 4)))
    assert all(isinstance(p, Proposal) for p in proposals)
    assert [p.pulled_back for p in proposals] == [False, True, False, False, True, False]
    poses = [p.pose for p in proposals]
    for k, pose in enumerate(poses):
        assert pose.dx == pytest.approx(0.0) and pose.theta == 0.0
        assert pose.dy == pytest.approx(0.9 if k in (1, 4) else 2.0, abs=0.02)
    # In the body frame the six waypoints fan out 60 deg apart.
    bearings = [math.degrees(to_body_frame(v, p).bearing) % 360 for v, p in zip(_panorama(), poses)]
    assert bearings == pytest.approx([0, 60, 120, 180, 240, 300], abs=1e-6)
    assert not NoImaginationProposer().uses_imagination
    # Without the pull-back nothing moves, and no proposal says it was pulled back.
    unpulled = UniformProposer(pull_back=False).propose(_panorama(wall_at=(1, 4)))
    assert unpulled[1].pose.dy == 2.0 and not any(p.pulled_back for p in unpulled)


@pytest.fixture()
def constant_checkpoint(tmp_path):
    """A 32-px model whose head is zero: it predicts exactly the stored target mean."""
    model = Where2ImagineNet("resnet18", 32, target_mean=[0.4, 1.8, 0.2], target_std=[0.5, 0.5, 0.2])
    torch.nn.init.zeros_(model.net.fc.weight)
    return save_checkpoint(model, tmp_path / "w2i_const", fp16=True, T=11)


def test_where2imagine_proposer_batches_views_and_pulls_back(constant_checkpoint):
    proposer = Where2ImagineProposer(constant_checkpoint, device="cpu", threads=2)
    assert isinstance(proposer, WaypointProposer) and proposer.input_size == 32
    views = _panorama(wall_at=(3,))
    calls = []
    forward = proposer.inference_net.forward
    proposer.inference_net.forward = lambda x: calls.append(x.shape) or forward(x)
    proposals = proposer.propose(views)
    assert calls == [(6, 3, 32, 32)]  # one forward pass over the six views
    assert [p.pulled_back for p in proposals] == [False, False, False, True, False, False]
    poses = [p.pose for p in proposals]
    for k, (raw, pose) in enumerate(zip(proposer.last_raw, poses)):
        assert raw.as_tuple() == pytest.approx((0.4, 1.8, 0.2), abs=1e-5)
        if k == 3:
            # Pulled back along its own ray: same bearing, shorter, heading change kept.
            assert pose.bearing == pytest.approx(raw.bearing) and pose.distance < 1.0 and pose.theta == pytest.approx(0.2)
        else:
            assert pose.as_tuple() == pytest.approx(raw.as_tuple())
    assert proposer.describe()["T"] == 11 and len(proposer.describe()["sha256"]) == 64


def test_where2imagine_inference_network_predicts_what_the_model_predicts(tmp_path):
    """The folded, channels-last network with numpy normalisation gives the loaded model's poses."""
    torch.manual_seed(3)
    model = Where2ImagineNet("resnet18", 32, target_mean=[0.1, 1.5, 0.0], target_std=[0.4, 0.6, 0.3])
    with torch.no_grad():
        model.net.fc.weight.normal_(std=0.5)  # a head that passes differences between images on
        for module in model.net.modules():  # batch norms with statistics, so that folding them matters
            if isinstance(module, torch.nn.BatchNorm2d):
                module.running_mean.uniform_(-0.2, 0.2)
                module.running_var.uniform_(0.5, 2.0)
    proposer = Where2ImagineProposer(save_checkpoint(model, tmp_path / "w2i_random"), device="cpu")
    views = _panorama(wall_at=(2,))
    from imaginenav.where2imagine.model import resize_rgb

    batch = np.stack([resize_rgb(v.rgb, proposer.image_size) for v in views])
    want = proposer.model.predict(batch).numpy()
    got = np.array([pose.as_tuple() for pose in proposer.predict(views)])
    assert np.abs(want - got).max() < 1e-4
    assert np.ptp(want, axis=0).max() > 1e-3  # the views do give different poses


def test_proposers_of_one_checkpoint_share_its_network_until_the_file_changes(tmp_path):
    model = Where2ImagineNet("resnet18", 32, target_mean=[0.4, 1.8, 0.2], target_std=[0.5, 0.5, 0.2])
    path = save_checkpoint(model, tmp_path / "w2i_shared", fp16=True, T=11)
    first, second = Where2ImagineProposer(path), Where2ImagineProposer(path, pull_back=False)
    assert second.inference_net is first.inference_net and second.model is first.model
    assert not second.pull_back_enabled and first.pull_back_enabled  # the proposers themselves stay apart
    model.target_mean.fill_(0.9)  # the file rewritten (another size): read again
    save_checkpoint(model, tmp_path / "w2i_shared", fp16=False, T=11)
    third = Where2ImagineProposer(path)
    assert third.inference_net is not first.inference_net
    assert float(third.model.target_mean[0]) == pytest.approx(0.9)


def test_missing_checkpoint_says_how_to_train_one(tmp_path):
    with pytest.raises(MissingCheckpointError, match="imaginenav where2imagine train") as err:
        Where2ImagineProposer(tmp_path / "none.safetensors")
    assert "\n" not in str(err.value) and str(tmp_path / "none.safetensors") in str(err.value)
    assert default_checkpoint_path().name == "where2imagine_t11.safetensors"
    if not default_checkpoint_path().is_file():
        with pytest.raises(MissingCheckpointError, match=str(default_checkpoint_path())):
            Where2ImagineProposer()
