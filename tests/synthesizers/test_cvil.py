"""CVIL diffusion adapter: camera conversions, and the sampling-spec contract against fake checkouts."""

from __future__ import annotations

import json
import math
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from imaginenav.core.geometry import RelativePose, camera_to_world
from imaginenav.core.protocols import ViewSynthesizer
from imaginenav.core.types import Intrinsics, View
from imaginenav.synthesizers.cvil import (
    CVILCheckoutError,
    CVILDiffusionSynthesizer,
    CVILSamplingError,
    calibrate_pose_scale,
    calibration_pairs,
    camera_pitch,
    center_crop_box,
    center_crop_resize,
    letterbox_box,
    letterbox_resize,
    normalized_focal,
    paste_center,
    relative_camera_matrix,
    unletterbox,
)


def test_relative_camera_matrix_hand_worked():
    ahead = relative_camera_matrix(RelativePose(0.0, 2.0, 0.0))
    np.testing.assert_allclose(ahead, [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -2], [0, 0, 0, 1]], atol=1e-12)
    right = relative_camera_matrix(RelativePose(1.5, 0.0, 0.0))
    np.testing.assert_allclose(right[:3, 3], [1.5, 0.0, 0.0], atol=1e-12)
    left_turn = relative_camera_matrix(RelativePose(0.0, 0.0, math.pi / 2))
    # The target camera's viewing axis (-z) points along the source camera's -x: it looks left.
    np.testing.assert_allclose(left_turn[:3, :3] @ [0, 0, -1], [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(left_turn[:3, :3] @ [0, 1, 0], [0, 1, 0], atol=1e-12)  # +y stays up
    assert np.linalg.det(left_turn[:3, :3]) == pytest.approx(1.0)


def test_relative_camera_matrix_with_pitch_keeps_the_motion_horizontal():
    p = 0.3
    rel = relative_camera_matrix(RelativePose(0.0, 2.0, 0.0), pitch=p)
    np.testing.assert_allclose(rel[:3, :3], np.eye(3), atol=1e-12)
    # Horizontal forward seen from a camera pitched up by p: down and ahead in its frame.
    np.testing.assert_allclose(rel[:3, 3], [0.0, -2.0 * math.sin(p), -2.0 * math.cos(p)], atol=1e-12)
    assert camera_pitch(camera_to_world([1, 0, 2], 0.7, p, 0.88)) == pytest.approx(p)


def test_normalized_focal_and_crop():
    habitat = Intrinsics.from_hfov(640, 480, 79.0)
    assert normalized_focal(habitat, "crop") == pytest.approx((320 / math.tan(math.radians(39.5))) / 480)
    assert normalized_focal(Intrinsics.from_hfov(256, 256, 90.0), "crop") == pytest.approx(0.5)
    assert center_crop_box(640, 480) == (80, 0, 560, 480)
    assert center_crop_box(480, 640) == (0, 80, 480, 560)
    rgb = np.zeros((480, 640, 3), np.uint8)
    rgb[:, :80] = 255  # left margin, cropped away
    rgb[:, 80:320] = 100  # left half of the square
    crop, box = center_crop_resize(rgb, 256)
    assert crop.shape == (256, 256, 3) and box == (80, 0, 560, 480)
    assert crop[:, :120].max() == 100 and crop[:, 136:].max() == 0
    frame = paste_center(crop, box, 640, 480)
    assert frame.shape == (480, 640, 3)
    assert frame[:, :80].max() == 0 and frame[:, 560:].max() == 0
    assert abs(int(frame[240, 200, 0]) - 100) <= 2


_FAKE_PHOTOCONSISTENT = """
import argparse, json, os, sys
import numpy as np
from PIL import Image
p = argparse.ArgumentParser()
p.add_argument("-o"); p.add_argument("-s", type=int); p.add_argument("-e", type=int); p.add_argument("-g", type=int)
a = p.parse_args()
root = os.path.join("..", "instance-data", a.o)
assert os.path.isdir(os.path.join(root, "samples"))
spec = json.load(open(os.path.join(root, "sampling-spec.json")))
out = os.path.join(root, "samples", "00000000", "images")
os.makedirs(out, exist_ok=True)
json.dump(spec, open(os.path.join("..", "last-spec.json"), "w"))
for idx in spec["generation_order"]:
    (dep,) = spec["dependencies"][idx]
    im = np.asarray(Image.open(os.path.join(root, "init-ims", f"{dep:04d}.png")))
    assert im.shape == (256, 256, 3), im.shape
    rel = np.asarray(spec["poses"][idx])
    im = 255 - im if rel[2, 3] < -1.5 else im  # "imagines" by inverting for far moves
    Image.fromarray(im.astype(np.uint8)).save(os.path.join(out, f"{idx:04d}.png"))
"""

_FAKE_POLY_ENCODE = """
import argparse, os
p = argparse.ArgumentParser(); p.add_argument("-c"); p.add_argument("-o"); a = p.parse_args()
scenes = os.path.join("..", "instance_data-fake", a.o, "scenes")
for s in os.listdir(scenes):
    os.makedirs(os.path.join(scenes, s, "observed", "latents"), exist_ok=True)
    for f in os.listdir(os.path.join(scenes, s, "observed", "images")):
        open(os.path.join(scenes, s, "observed", "latents", f[:-4] + ".npy"), "w").close()
"""

_FAKE_POLY_SAMPLE = """
import argparse, json, os
import numpy as np
from PIL import Image
p = argparse.ArgumentParser(); p.add_argument("-c"); p.add_argument("-o"); p.add_argument("-s", type=int); a = p.parse_args()
scene = os.path.join("..", "instance_data-fake", a.o, "scenes", sorted(os.listdir(os.path.join("..", "instance_data-fake", a.o, "scenes")))[a.s])
spec = json.load(open(os.path.join(scene, "sampling-spec.json")))
out = os.path.join(scene, "samples", "0000", "images"); os.makedirs(out, exist_ok=True)
for gen, cond in zip(spec["generation_sets"], spec["generation_sets_conditioning"]):
    assert os.path.exists(os.path.join(scene, "observed", "latents", f"{cond[0]:04d}.npy"))
    im = np.asarray(Image.open(os.path.join(scene, "observed", "images", f"{cond[0]:04d}.png")))
    Image.fromarray(im[:, ::-1].copy()).save(os.path.join(out, f"{gen[0]:04d}.png"))
"""


def _fake_checkout(tmp_path: Path, model: str) -> Path:
    root = tmp_path / model
    (root / "src" / "scripts").mkdir(parents=True)
    if model == "photoconsistent":
        (root / "src" / "scripts" / "sample-trajectory.py").write_text(textwrap.dedent(_FAKE_PHOTOCONSISTENT))
        (root / "instance-data" / "checkpoints").mkdir(parents=True)
        (root / "instance-data" / "taming-32-4-realestate-256.ckpt").write_bytes(b"")
        (root / "instance-data" / "checkpoints" / "2000-00000000.pth").write_bytes(b"")
    else:
        (root / "src" / "scripts" / "encode-latent.py").write_text(textwrap.dedent(_FAKE_POLY_ENCODE))
        (root / "src" / "scripts" / "sample-from-spec.py").write_text(textwrap.dedent(_FAKE_POLY_SAMPLE))
        (root / "src" / "configs").mkdir()
        (root / "src" / "configs" / "realestate-multiview_ldm.yaml").write_text(
            "instance_data_dir: '../instance_data-fake'\nmodel: {}\n"
        )
    return root


def _view(seed: int) -> View:
    rng = np.random.default_rng(seed)
    return View(
        rgb=rng.integers(0, 255, (480, 640, 3), dtype=np.uint8),
        depth=np.full((480, 640), 2.0, np.float32),
        intrinsics=Intrinsics.from_hfov(640, 480, 79.0),
        camera_to_world=camera_to_world([0.0, 0.0, 0.0], 0.2 * seed, 0.0, 0.88),
    )


def test_letterbox_keeps_the_whole_frame():
    habitat = Intrinsics.from_hfov(640, 480, 79.0)
    # The letterbox square's side is the frame's width: its focal over 640, the full 79° across.
    assert normalized_focal(habitat) == pytest.approx(0.5 / math.tan(math.radians(39.5)))
    assert letterbox_box(640, 480) == (0, 80, 640, 560) and letterbox_box(640, 480, 256) == (0, 32, 256, 224)
    rgb = np.zeros((480, 640, 3), np.uint8)
    rgb[:, :80] = 200  # the left eighth a centre crop would drop
    rgb[:, 80:] = 100
    square, box = letterbox_resize(rgb, 256)
    assert square.shape == (256, 256, 3) and box == (0, 32, 256, 224)
    assert square[:30].max() == 0 and square[226:].max() == 0  # the bars
    assert abs(int(square[128, 10, 0]) - 200) <= 2 and abs(int(square[128, 128, 0]) - 100) <= 2
    back = unletterbox(square, box, 640, 480)
    assert back.shape == (480, 640, 3) and abs(int(back[240, 20, 0]) - 200) <= 3 and abs(int(back[240, 400, 0]) - 100) <= 3


def test_photoconsistent_letterboxed_scaled_and_without_depth(tmp_path):
    root = _fake_checkout(tmp_path, "photoconsistent")
    synth = CVILDiffusionSynthesizer(root, python=sys.executable, steps=10)
    view = _view(0)
    (got,) = synth.imagine_batch([view], [RelativePose(0.0, 2.0, 0.0)])
    spec = json.loads((root / "last-spec.json").read_text())
    assert spec["focal_y"] == pytest.approx(normalized_focal(view.intrinsics, "letterbox"))
    assert got.meta["valid_box"] == [0, 0, 640, 480] and got.meta["framing"] == "letterbox"
    assert got.rgb[:, :80].max() > 0, "the whole frame is imagined, no black margin"
    src = letterbox_resize(view.rgb)[0][128, 128].astype(int)
    assert np.abs(got.rgb[240, 320].astype(int) - (255 - src)).max() <= 40  # the fake inverts a 2-unit move
    assert np.isnan(got.depth).all() and got.meta["has_depth"] is False  # no depth, not zeros
    # pose_scale: model units per metre. At 0.5 the 2 m move is 1 unit: the fake does not invert.
    half = CVILDiffusionSynthesizer(root, python=sys.executable, steps=10, pose_scale=0.5)
    (near,) = half.imagine_batch([view], [RelativePose(0.0, 2.0, 0.0)])
    spec = json.loads((root / "last-spec.json").read_text())
    np.testing.assert_allclose(spec["poses"][1], relative_camera_matrix(RelativePose(0.0, 1.0, 0.0)), atol=1e-9)
    assert np.abs(near.rgb[240, 320].astype(int) - src).max() <= 40 and near.meta["pose_scale"] == 0.5
    with pytest.raises(ValueError, match="pose_scale must be positive"):
        CVILDiffusionSynthesizer(root, pose_scale=0.0)


def test_calibrate_pose_scale_finds_the_models_units():
    """Pairs at known distances from a renderer; a "model" that moves half a metre per unit is
    matched best at 2 units per metre."""
    intrinsics = Intrinsics.from_hfov(32, 24, 79.0)

    def pattern(forward: float) -> np.ndarray:
        cols = np.arange(32, dtype=float)[None, :, None]
        return np.broadcast_to((cols * 7 + 40.0 * forward) % 256, (24, 32, 3)).astype(np.uint8)

    def render_pose(position, yaw, heading_offsets=(0.0,), pitch=0.0):
        forward = -float(np.asarray(position, dtype=float)[2])  # yaw 0 faces -z
        view = View(pattern(forward), np.full((24, 32), 2.0, np.float32), intrinsics, np.eye(4), meta={"forward": forward})
        return [view]

    class HalfMetreUnits:
        def __init__(self):
            self.config = type("Config", (), {"pose_scale": 1.0})()

        def imagine_batch(self, views, poses):
            moved = [v.meta["forward"] + p.dy * self.config.pose_scale / 2.0 for v, p in zip(views, poses)]
            return [v.with_(rgb=pattern(f)) for v, f in zip(views, moved)]

    pairs = calibration_pairs(render_pose, [([0.0, 0.0, 0.0], 0.0), ([0.0, 0.0, -1.0], 0.0)], distances=(0.5, 1.0, 2.0))
    assert len(pairs) == 6 and pairs[2][1] == RelativePose(0.0, 2.0, 0.0)
    assert pairs[2][2].meta["forward"] == pytest.approx(2.0)  # the true view 2 m ahead
    synth = HalfMetreUnits()
    result = calibrate_pose_scale(synth, pairs, scales=(0.5, 1.0, 2.0, 4.0))
    assert result["pose_scale"] == 2.0 and result["curve"][2.0] == 100.0 and result["curve"][1.0] < 100.0
    assert synth.config.pose_scale == 1.0, "the synthesizer's scale is restored"


def test_photoconsistent_adapter_runs_the_documented_script(tmp_path):
    root = _fake_checkout(tmp_path, "photoconsistent")
    synth = CVILDiffusionSynthesizer(root, python=sys.executable, steps=10, framing="crop")
    assert isinstance(synth, ViewSynthesizer) and synth.has_semantics is False
    views = [_view(0), _view(1)]
    poses = [RelativePose(0.0, 2.0, 0.0), RelativePose(0.5, 1.0, 0.3)]
    out = synth.imagine_batch(views, poses)
    spec = json.loads((root / "last-spec.json").read_text())
    assert spec["generation_order"] == [1, 3] and spec["dependencies"] == [None, [0], None, [2]]
    assert spec["focal_y"] == pytest.approx(normalized_focal(views[0].intrinsics, "crop"))
    np.testing.assert_allclose(spec["poses"][1], relative_camera_matrix(poses[0]), atol=1e-9)
    np.testing.assert_allclose(spec["poses"][0], np.eye(4))
    for view, got, inverted in zip(views, out, (True, False)):
        assert got.rgb.shape == view.rgb.shape and got.intrinsics == view.intrinsics
        assert got.meta["valid_box"] == [80, 0, 560, 480]
        assert got.rgb[:, :80].max() == 0
        src = center_crop_resize(view.rgb)[0][128, 128].astype(int)
        want = 255 - src if inverted else src
        assert np.abs(got.rgb[240, 320].astype(int) - want).max() <= 40  # after two resizes
    assert not list((root / "instance-data").glob("imaginenav-*")), "the spec folder is cleaned up"


def test_polyoculus_adapter_runs_encode_then_sample(tmp_path):
    root = _fake_checkout(tmp_path, "polyoculus")
    synth = CVILDiffusionSynthesizer(root, model="polyoculus", python=sys.executable)
    view = _view(2)
    got = synth.imagine(view, RelativePose(0.0, 2.0, 0.0))
    square, box = letterbox_resize(view.rgb)
    np.testing.assert_array_equal(unletterbox(square[:, ::-1], box, 640, 480), got.rgb)
    assert not list((root / "instance_data-fake").glob("imaginenav-*"))


def test_missing_checkout_names_what_to_install(tmp_path):
    with pytest.raises(CVILCheckoutError, match="git clone https://github.com/YorkUCVIL/Photoconsistent-NVS"):
        CVILDiffusionSynthesizer(tmp_path / "nowhere")
    root = _fake_checkout(tmp_path, "photoconsistent")
    (root / "instance-data" / "checkpoints" / "2000-00000000.pth").unlink()
    with pytest.raises(CVILCheckoutError, match="2000-00000000.pth not found"):
        CVILDiffusionSynthesizer(root)
    with pytest.raises(ValueError, match="model must be one of"):
        CVILDiffusionSynthesizer(root, model="zero123")


def test_failing_script_is_one_clear_error(tmp_path):
    root = _fake_checkout(tmp_path, "photoconsistent")
    (root / "src" / "scripts" / "sample-trajectory.py").write_text("import sys\nprint('boom', file=sys.stderr)\nsys.exit(3)\n")
    synth = CVILDiffusionSynthesizer(root, python=sys.executable)
    with pytest.raises(CVILSamplingError, match=r"failed \(exit 3\): boom"):
        synth.imagine(_view(0), RelativePose(0.0, 1.0))
    with pytest.raises(CVILCheckoutError, match="interpreter"):
        CVILDiffusionSynthesizer(root, python=str(tmp_path / "no-python")).imagine(_view(0), RelativePose(0.0, 1.0))
