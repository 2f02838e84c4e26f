"""The scripted OpenAI-compatible server itself: entries of each kind, exhaustion, recording, errors."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

from imaginenav.vlm.client import VLMClient, VLMConfig, encode_image
from imaginenav.vlm.testing import Reply, ScriptedChatServer, decode_data_url, image_urls, message_texts


def post(url: str, body: dict, path: str = "/chat/completions", timeout: float = 5.0) -> tuple[int, dict, dict]:
    """(status, JSON body, headers) of one POST, error statuses included."""
    request = urllib.request.Request(url + path, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(request, timeout=timeout) as response:
            return response.status, json.loads(response.read()), dict(response.headers)
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read()), dict(error.headers)


def chat_body(text: str = "hi", model: str = "m") -> dict:
    return {"model": model, "messages": [{"role": "user", "content": text}]}


def test_script_entries_answer_in_order_then_when_exhausted():
    echo = lambda body: f"you said {body['messages'][0]['content']}"  # noqa: E731
    script = [
        "first",
        429,
        Reply("slow", delay_s=0.2, usage={"prompt_tokens": 7, "completion_tokens": 3, "total_tokens": 10}),
        Reply(status=503, error="overloaded", headers={"Retry-After": "2"}),
        Reply(body="not json", status=200),
        echo,
    ]
    with ScriptedChatServer(replies=script, when_exhausted="again") as server:
        assert server.url.startswith("http://127.0.0.1:") and server.url.endswith("/v1")
        status, body, _ = post(server.url, chat_body(model="my-model"))
        assert status == 200 and body["choices"][0]["message"]["content"] == "first" and body["model"] == "my-model"
        assert body["usage"] == {"prompt_tokens": 1000, "completion_tokens": 50, "total_tokens": 1050}
        status, body, _ = post(server.url, chat_body())
        assert status == 429 and "429" in body["error"]["message"]
        start = time.perf_counter()
        status, body, _ = post(server.url, chat_body())
        assert time.perf_counter() - start >= 0.2
        assert body["choices"][0]["message"]["content"] == "slow" and body["usage"]["total_tokens"] == 10
        status, body, headers = post(server.url, chat_body())
        assert (status, body["error"]["message"], headers["Retry-After"]) == (503, "overloaded", "2")
        with pytest.raises(json.JSONDecodeError):
            post(server.url, chat_body())
        assert post(server.url, chat_body("ping"))[1]["choices"][0]["message"]["content"] == "you said ping"
        for _ in range(2):
            assert post(server.url, chat_body())[1]["choices"][0]["message"]["content"] == "again"
        assert not server.script and len(server.requests) == 8
        assert server.requests[0] == chat_body(model="my-model")
        assert server.received[0].path == "/v1/chat/completions"
        assert server.received[0].headers["content-type"] == "application/json"


def test_exhausted_script_and_unknown_route_are_errors():
    with ScriptedChatServer() as server:
        status, body, _ = post(server.url, chat_body())
        assert status == 500 and body["error"]["message"] == "script exhausted"
        server.reply("ok")
        status, body, _ = post(server.url, chat_body(), path="/completions")
        assert status == 404 and "no route /v1/completions" in body["error"]["message"]
        assert len(server.requests) == 2 and not server.script  # the 404 used up the entry


def test_bad_entries_are_refused_up_front_and_a_failing_function_answers_500():
    with pytest.raises(TypeError, match="not float"):
        ScriptedChatServer(replies=[1.5])
    server = ScriptedChatServer()
    with pytest.raises(TypeError, match="not bool"):
        server.add(True)
    with pytest.raises(RuntimeError, match="not started"):
        _ = server.url
    with server.add(lambda body: body["no such key"]):
        status, body, _ = post(server.url, chat_body())
        assert status == 500 and "script function failed" in body["error"]["message"]


def test_vlm_client_round_trip_and_reading_back_what_it_sent():
    image = np.random.default_rng(0).integers(0, 256, size=(8, 12, 3), dtype=np.uint8)
    with ScriptedChatServer(replies=["fine"]) as server:
        client = VLMClient(VLMConfig(base_url=server.url, model="scripted", api_key_env="IMAGINENAV_UNSET_TEST_KEY"))
        assert client.chat("look", [image], system="sys").text == "fine"
        (body,) = server.requests
    assert message_texts(body) == ["sys", "look"]
    (url,) = image_urls(body)
    assert url == encode_image(image, "png")
    assert np.array_equal(np.asarray(decode_data_url(url).convert("RGB")), image)
    with pytest.raises(ValueError, match="not a base64 image data URL"):
        decode_data_url("https://example.com/a.png")
    with pytest.raises(RuntimeError, match="not started"):
        _ = server.url  # closed on leaving the block
