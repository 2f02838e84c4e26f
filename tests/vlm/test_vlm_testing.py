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


# -- misbehaving modes ---------------------------------------------------------------------------------


def test_trickled_response_is_a_whole_valid_response_sent_byte_by_byte():
    with ScriptedChatServer([Reply(text="slow", trickle_s=0.001, headers={"X-Mode": "trickle"})]) as server:
        status, body, headers = post(server.url, chat_body())
    assert status == 200 and headers["X-Mode"] == "trickle"
    assert body["choices"][0]["message"]["content"] == "slow"


def test_echo_puts_the_bearer_token_into_the_reply_and_the_error():
    script = [Reply(text="key=$api_key", echo_key=True), Reply(status=500, error="bad $api_key", echo_key=True)]
    with ScriptedChatServer(script) as server:
        request = urllib.request.Request(
            server.url + "/chat/completions",
            data=json.dumps(chat_body()).encode(),
            headers={"Content-Type": "application/json", "Authorization": "Bearer sk-echo-123"},
        )
        with urllib.request.urlopen(request, timeout=5) as response:
            assert json.loads(response.read())["choices"][0]["message"]["content"] == "key=sk-echo-123"
        with pytest.raises(urllib.error.HTTPError) as info:
            urllib.request.urlopen(request, timeout=5)
        assert json.loads(info.value.read())["error"]["message"] == "bad sk-echo-123"


def test_dropped_and_hanging_requests_get_no_response_and_close_ends_a_hang():
    from imaginenav.vlm.testing import DROP, HANG

    with ScriptedChatServer([DROP, HANG]) as server:
        with pytest.raises((urllib.error.URLError, ConnectionError)):
            post(server.url, chat_body())
        with pytest.raises((TimeoutError, urllib.error.URLError)):
            post(server.url, chat_body(), timeout=0.3)
    assert len(server.requests) == 2


def test_model_list_is_answered_apart_from_the_script():
    with ScriptedChatServer(["only entry"]) as server:
        with urllib.request.urlopen(server.url + "/models", timeout=5) as response:
            listed = json.loads(response.read())
        assert [m["id"] for m in listed["data"]] == ["scripted"]
        assert server.script == ["only entry"] and len(server.model_list_requests) == 1 and server.requests == []


def test_refused_url_refuses_connections():
    from imaginenav.vlm.testing import refused_url

    with pytest.raises(urllib.error.URLError):
        urllib.request.urlopen(refused_url() + "/models", timeout=5)
