"""The VLM detector against a real (scripted) OpenAI-compatible HTTP server on 127.0.0.1."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from imaginenav.core.protocols import TargetDetector
from imaginenav.core.types import Intrinsics, View
from imaginenav.detectors.vlm import DetectorInputError, VLMDetector, VLMDetectorConfig
from imaginenav.vlm.client import VLMConfig
from imaginenav.vlm.testing import decode_data_url, image_urls, message_texts

# Every test runs with the fake key in KEY_ENV (the ``fake_key`` fixture of tests/conftest.py).
pytestmark = pytest.mark.usefixtures("fake_key")


def make_views(n: int = 6, size: int = 64) -> list[View]:
    rng = np.random.default_rng(3)
    return [
        View(
            rgb=rng.integers(0, 256, size=(size, size, 3), dtype=np.uint8),
            depth=rng.uniform(0.5, 5.0, size=(size, size)).astype(np.float32),
            intrinsics=Intrinsics.from_hfov(size, size, 79),
            camera_to_world=np.eye(4),
        )
        for _ in range(n)
    ]


@pytest.fixture
def make_detector(server, key_env):
    """``make_detector(tile=None, **vlm_overrides)``: a VLMDetector on the scripted server."""

    def make(tile=None, **vlm_overrides) -> VLMDetector:
        settings = dict(
            base_url=server.url,
            model="test-vlm",
            api_key_env=key_env,
            timeout_s=2.0,
            max_retries=1,
            backoff_base_s=0.01,
            backoff_max_s=0.02,
        )
        settings.update(vlm_overrides)
        return VLMDetector(VLMDetectorConfig(vlm=VLMConfig(**settings), tile=tile))

    return make


def test_one_stitched_request_and_a_detection_in_view_coordinates(server, make_detector):
    server.reply('The chair is in view 2. {"Reason": "a chair", "Visible": true, "View": 2, "Pixel": [10, 40]}')
    detector = make_detector()
    assert isinstance(detector, TargetDetector)
    views = make_views()
    detections = detector.detect("chair", views)
    assert len(detections) == 1
    assert (detections[0].view_index, detections[0].pixel) == (1, (10, 40))
    assert len(server.requests) == 1
    request = server.requests[0]
    assert request["model"] == "test-vlm"
    (prompt,) = message_texts(request)
    assert "chair" in prompt and "6 camera views" in prompt and "64 pixels wide" in prompt
    assert '"Visible"' in prompt and '"View"' in prompt and '"Pixel"' in prompt
    (url,) = image_urls(request)
    stitched = detector.stitch(views)
    assert decode_data_url(url).size == (stitched.shape[1], stitched.shape[0])
    record = detector.last_record
    assert record.reason == "a chair" and not record.failed and record.usage["calls"] == 1


def test_pixel_is_scaled_from_the_tile_to_the_view(server, make_detector):
    server.reply('{"Visible": true, "View": 3, "Pixel": [127, 0]}')
    detector = make_detector(tile=(128, 128))
    (detection,) = detector.detect("bed", make_views(size=64))
    assert detection.view_index == 2 and detection.pixel == (63, 0)
    assert "128 pixels wide" in message_texts(server.requests[0])[0]


def test_not_visible_is_no_detection(server, make_detector):
    server.reply('{"Reason": "only walls", "Visible": false, "View": 0, "Pixel": [0, 0]}')
    detector = make_detector()
    assert detector.detect("toilet", make_views()) == []
    assert not detector.last_record.failed and detector.failures == 0


def test_bad_reply_is_asked_again_then_recorded_as_no_detection(server, caplog, make_detector):
    server.reply('{"Visible": true, "View": 9, "Pixel": [1, 1]}').reply("a plant, top left")
    detector = make_detector()
    with caplog.at_level(logging.WARNING):
        assert detector.detect("plant", make_views()) == []
    record = detector.last_record
    assert record.failed and detector.failures == 1 and len(record.errors) == 2
    assert "out of range" in record.errors[0] and "no JSON object" in record.errors[1]
    assert record.replies == ['{"Visible": true, "View": 9, "Pixel": [1, 1]}', "a plant, top left"]
    correction = server.requests[1]["messages"][2]["content"]
    assert "out of range" in correction and "1 to 6" in correction
    assert "no usable answer" in caplog.text


def test_bad_reply_then_good_one(server, make_detector):
    server.reply("yes!").reply('{"Visible": true, "View": 1, "Pixel": [5, 6]}')
    detections = make_detector().detect("sofa", make_views())
    assert [(d.view_index, d.pixel) for d in detections] == [(0, (5, 6))]


def test_timeout_and_server_errors_are_recorded_not_raised(server, make_detector, fake_key):
    server.reply("{}", delay_s=1.5).reply("{}", delay_s=1.5)
    detector = make_detector(timeout_s=0.3, max_retries=1)
    assert detector.detect("bed", make_views()) == []
    assert detector.last_record.failed and "timeout" in detector.last_record.errors[0]
    server.fail(500, f"oops {fake_key}").fail(500, "oops")
    assert detector.detect("bed", make_views()) == []
    assert fake_key not in " ".join(detector.last_record.errors) + repr(detector)


def test_no_views_is_a_clear_error(make_detector):
    with pytest.raises(DetectorInputError, match="no views"):
        make_detector().detect("bed", [])


def test_the_check_before_stop_asks_one_narrow_yes_or_no_question(server, make_detector):
    from imaginenav.core.protocols import ConfirmsTarget

    server.reply('{"Reason": "a bed right ahead", "Answer": "yes"}').reply('{"Reason": "a sofa", "Answer": "no"}')
    detector = make_detector()
    assert isinstance(detector, ConfirmsTarget)
    views = make_views(n=3)
    assert detector.confirm("bed", views) is True
    assert detector.confirm("bed", views) is False
    first = server.requests[0]
    (prompt,) = message_texts(first)
    assert "about to stop" in prompt and "within about 1.5 metres" in prompt and '"Answer"' in prompt
    (url,) = image_urls(first)  # the forward view alone, as it is
    assert decode_data_url(url).size == (64, 64)
    assert detector.last_record.reason == "a sofa" and detector.failures == 0


def test_an_unusable_confirmation_is_a_no_and_is_recorded(server, make_detector):
    server.reply("sure, looks like one").fail(500, "down").fail(500, "down")
    detector = make_detector(max_retries=1)
    assert detector.confirm("toilet", make_views(n=1)) is False
    assert detector.last_record.failed and "no JSON object" in detector.last_record.errors[0]
    assert detector.confirm("toilet", make_views(n=1)) is False
    assert detector.failures == 2
