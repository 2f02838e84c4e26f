"""The remote view-synthesis protocol: reference server + client against an in-process synthesizer."""

from __future__ import annotations

import base64
import json
import math
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

from imaginenav.core.geometry import RelativePose, camera_to_world
from imaginenav.core.protocols import ViewSynthesizer
from imaginenav.core.types import Intrinsics, View
from imaginenav.synthesizers.cvil import target_camera_to_world
from imaginenav.synthesizers.remote import RemoteViewSynthesizer, SynthesizerServerError, decode_npy, encode_png
from imaginenav.synthesizers.server import serve_synthesizer


class ShiftSynthesizer(ViewSynthesizer):
    """Deterministic stand-in: shifts the image right by 10 px per metre of dx, tints by theta."""

    has_semantics = True
    name = "shift"

    def imagine(self, view: View, pose: RelativePose) -> View:
        rgb = np.roll(view.rgb, int(round(10 * pose.dx)), axis=1).copy()
        rgb[..., 2] = np.uint8(int(round(100 * abs(pose.theta))) % 256)
        sem = np.full(view.depth.shape, int(round(10 * pose.dy)), np.int32)
        return view.with_(rgb=rgb, semantic=sem, category=sem + 1, meta={"pose": pose.to_dict()})


class SmallOutputSynthesizer(ViewSynthesizer):
    """Returns a 32x32 image of the source's top-left colour (as a 256x256 model would)."""

    has_semantics = False

    def imagine(self, view: View, pose: RelativePose) -> View:
        rgb = np.zeros((32, 32, 3), np.uint8)
        rgb[:] = view.rgb[0, 0]
        return view.with_(rgb=rgb, depth=np.zeros((32, 32), np.float32), meta={"valid_box": [0, 0, 16, 32]})


class SlowSynthesizer(ViewSynthesizer):
    has_semantics = False

    def __init__(self, delay_s: float):
        self.delay_s = delay_s

    def imagine(self, view: View, pose: RelativePose) -> View:
        time.sleep(self.delay_s)
        return view


class FailingSynthesizer(ViewSynthesizer):
    has_semantics = False

    def imagine(self, view: View, pose: RelativePose) -> View:
        raise RuntimeError("CUDA out of memory\nsecond line")


def _view(seed: int = 0, w: int = 64, h: int = 48, pitch: float = 0.0) -> View:
    rng = np.random.default_rng(seed)
    return View(
        rgb=rng.integers(0, 255, (h, w, 3), dtype=np.uint8),
        depth=rng.uniform(0.5, 5.0, (h, w)).astype(np.float32),
        intrinsics=Intrinsics.from_hfov(w, h, 79.0),
        camera_to_world=camera_to_world([1.0, 0.0, -2.0], 0.4, pitch, 0.88),
        heading_offset=0.3,
    )


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def shift_server():
    server = serve_synthesizer(ShiftSynthesizer())
    yield server
    server.shutdown()


def test_remote_matches_in_process(shift_server):
    client = RemoteViewSynthesizer(shift_server.url, timeout_s=10.0, batch_size=2)
    assert isinstance(client, ViewSynthesizer)
    assert client.has_semantics and client.model == "shift"
    local = ShiftSynthesizer()
    views = [_view(i) for i in range(5)]
    poses = [RelativePose(0.3 * i, 1.0 + i, 0.1 * i) for i in range(5)]
    remote = client.imagine_batch(views, poses)  # 3 HTTP requests of <= 2
    assert len(remote) == 5
    for view, pose, got in zip(views, poses, remote):
        want = local.imagine(view, pose)
        np.testing.assert_array_equal(got.rgb, want.rgb)
        np.testing.assert_array_equal(got.semantic, want.semantic)
        np.testing.assert_array_equal(got.category, want.category)
        assert got.intrinsics == view.intrinsics
        assert got.heading_offset == view.heading_offset
        np.testing.assert_allclose(got.camera_to_world, target_camera_to_world(view.camera_to_world, pose))
    single = client.imagine(views[0], poses[0])
    np.testing.assert_array_equal(single.rgb, remote[0].rgb)


def test_imagined_camera_pose_moves_as_the_relative_pose_says():
    view = _view(pitch=0.2)
    pose = RelativePose(0.5, 2.0, math.radians(30))
    c2w = target_camera_to_world(view.camera_to_world, pose)
    src = view.camera_to_world
    # Moved 2 m along the source's horizontal forward and 0.5 m along its right; same height.
    fwd = -src[:3, 2].copy()
    fwd[1] = 0.0
    fwd /= np.linalg.norm(fwd)
    right = src[:3, 0]
    np.testing.assert_allclose(c2w[:3, 3], src[:3, 3] + 2.0 * fwd + 0.5 * right, atol=1e-9)
    # Same pitch, heading turned 30° CCW.
    f_new = -c2w[:3, 2]
    assert math.asin(f_new[1]) == pytest.approx(0.2)
    yaw_src = math.atan2(-fwd[0], -fwd[2])
    yaw_new = math.atan2(-f_new[0], -f_new[2])
    assert yaw_new - yaw_src == pytest.approx(math.radians(30))


def test_server_image_of_another_size_is_resized_to_the_source():
    with serve_synthesizer(SmallOutputSynthesizer()) as server:
        client = RemoteViewSynthesizer(server.url)
        assert not client.has_semantics
        view = _view(3)
        got = client.imagine(view, RelativePose(0.0, 1.0))
    assert got.rgb.shape == view.rgb.shape
    assert np.all(got.rgb == view.rgb[0, 0])
    assert got.semantic is None and got.depth.shape == (48, 64)
    assert got.meta["valid_box"] == [0, 0, 32, 48]


def test_down_server_fails_fast_with_one_line():
    port = _free_port()
    t0 = time.monotonic()
    with pytest.raises(SynthesizerServerError, match="not reachable") as err:
        RemoteViewSynthesizer(f"http://127.0.0.1:{port}", timeout_s=2.0)
    assert time.monotonic() - t0 < 2.5
    assert "\n" not in str(err.value)
    client = RemoteViewSynthesizer(f"http://127.0.0.1:{port}", timeout_s=2.0, check_health=False)
    with pytest.raises(SynthesizerServerError, match="not reachable"):
        client.imagine(_view(), RelativePose(0.0, 1.0))


def test_slow_server_times_out_within_the_limit():
    with serve_synthesizer(SlowSynthesizer(3.0)) as server:
        client = RemoteViewSynthesizer(server.url, timeout_s=0.5)  # health answers at once
        t0 = time.monotonic()
        with pytest.raises(SynthesizerServerError, match=r"did not answer within 0.5 s"):
            client.imagine(_view(), RelativePose(0.0, 1.0))
        assert time.monotonic() - t0 < 0.5 + 0.5


def test_synthesizer_failure_is_reported_in_one_line():
    with serve_synthesizer(FailingSynthesizer()) as server:
        client = RemoteViewSynthesizer(server.url)
        with pytest.raises(SynthesizerServerError, match="HTTP 500.*CUDA out of memory") as err:
            client.imagine(_view(), RelativePose(0.0, 1.0))
    assert "\n" not in str(err.value)


def _post(url: str, body: bytes) -> tuple[int, dict]:
    req = urllib.request.Request(url + "/v1/imagine", data=body, headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=5) as resp:
            return resp.status, json.loads(resp.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


def test_bad_requests_get_400_with_the_reason(shift_server):
    status, reply = _post(shift_server.url, b"not json")
    assert status == 400 and reply["error"]
    status, reply = _post(shift_server.url, json.dumps({"nope": []}).encode())
    assert status == 400 and "requests" in reply["error"]
    view = _view()
    good = {
        "image": encode_png(view.rgb),
        "intrinsics": view.intrinsics.to_dict(),
        "pose": {"dx": 0, "dy": 1, "theta": 0},
    }
    status, reply = _post(shift_server.url, json.dumps({"requests": [dict(good, pose={"dx": 0})]}).encode())
    assert status == 400 and "'dy'" in reply["error"]
    status, reply = _post(shift_server.url, json.dumps({"requests": [dict(good, image="AAAA")]}).encode())
    assert status == 400 and "PNG" in reply["error"]
    bad_intr = dict(view.intrinsics.to_dict(), width=10)
    status, reply = _post(shift_server.url, json.dumps({"requests": [dict(good, intrinsics=bad_intr)]}).encode())
    assert status == 400 and "intrinsics" in reply["error"]
    status, reply = _post(shift_server.url, json.dumps({"requests": [good]}).encode())
    assert status == 200 and len(reply["images"]) == 1
    assert decode_npy(reply["semantic"][0]["semantic"]).shape == (48, 64)
    # Depth travels as float16 .npy and is checked against the image size.
    bad_depth = base64.b64encode(b"garbage").decode()
    status, reply = _post(shift_server.url, json.dumps({"requests": [dict(good, depth=bad_depth)]}).encode())
    assert status == 400 and "depth" in reply["error"]


def test_health_endpoint_and_unknown_paths(shift_server):
    with urllib.request.urlopen(shift_server.url + "/v1/health", timeout=5) as resp:
        assert json.loads(resp.read()) == {"ok": True, "model": "shift", "has_semantics": True}
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(shift_server.url + "/v2/health", timeout=5)
    assert err.value.code == 404


def test_client_url_forms(shift_server):
    for url in (
        shift_server.url,
        shift_server.url + "/",
        shift_server.url + "/v1",
        shift_server.url.replace("http://", ""),
    ):
        assert RemoteViewSynthesizer(url).model == "shift"
    with pytest.raises(ValueError, match="http://host:port"):
        RemoteViewSynthesizer("ftp://example", check_health=False)


class ImagineOnly:
    """Has ``imagine`` but declares neither ``has_semantics`` nor ``imagine_batch``: not a ViewSynthesizer."""

    def imagine(self, view: View, pose: RelativePose) -> View:  # pragma: no cover - never served
        return view


def test_server_refuses_what_is_not_a_view_synthesizer_and_batches_through_the_default():
    with pytest.raises(TypeError, match="not a ViewSynthesizer.*imagine_batch"):
        serve_synthesizer(ImagineOnly())
    # A subclass of the Protocol that writes only `imagine` gets the default `imagine_batch`.
    assert ShiftSynthesizer.imagine_batch is ViewSynthesizer.imagine_batch
    with serve_synthesizer(FailingSynthesizer()) as server:
        client = RemoteViewSynthesizer(server.url)
        assert client.has_semantics is False


def test_server_cli_serves_a_class():
    port = _free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "imaginenav.synthesizers.server",
            "--synthesizer",
            "tests_remote_helper:Nothing",
            "--port",
            str(port),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 2 and "cannot create tests_remote_helper:Nothing" in err
    bad = subprocess.run(
        [sys.executable, "-m", "imaginenav.synthesizers.server", "--synthesizer", "x:y", "--kwargs", "[1]"],
        capture_output=True,
        text=True,
        timeout=20,
    )
    assert bad.returncode == 2 and "--kwargs" in bad.stderr


def test_server_cli_serves_and_answers_health(tmp_path):
    import os
    from pathlib import Path

    port = _free_port()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "imaginenav.synthesizers.server",
            "--synthesizer",
            "test_remote:ShiftSynthesizer",
            "--port",
            str(port),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        line = proc.stdout.readline()
        assert f"127.0.0.1:{port}/v1" in line
        client = RemoteViewSynthesizer(f"http://127.0.0.1:{port}", timeout_s=5.0)
        assert client.model == "shift" and client.has_semantics
        got = client.imagine(_view(), RelativePose(1.0, 1.0))
        np.testing.assert_array_equal(got.rgb, ShiftSynthesizer().imagine(_view(), RelativePose(1.0, 1.0)).rgb)
    finally:
        proc.terminate()
        proc.wait(timeout=10)
