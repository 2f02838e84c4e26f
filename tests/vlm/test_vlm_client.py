"""VLMClient against a real (scripted) OpenAI-compatible HTTP server: retries, counters, caps, cache, secrecy."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from PIL import Image

from imaginenav.vlm.cache import VLMCache
from imaginenav.vlm.client import (
    KEY_PLACEHOLDER,
    VLMBudgetExceeded,
    VLMClient,
    VLMConfig,
    VLMConfigError,
    VLMRequestError,
    VLMUnavailable,
    encode_image,
    estimate_cost,
    estimate_image_tokens,
    load_prompt,
)
from imaginenav.vlm.testing import DROP, HANG, Reply, decode_data_url, image_urls, refused_url

# Every test runs with the fake key in KEY_ENV (the ``fake_key`` fixture of tests/conftest.py).
pytestmark = pytest.mark.usefixtures("fake_key")


@pytest.fixture
def make_client(server, key_env):
    """``make_client(cache=None, **overrides)``: a VLMClient on the scripted server."""

    def make(cache: VLMCache | None = None, **overrides) -> VLMClient:
        settings = dict(
            base_url=server.url,
            model="test-vlm",
            api_key_env=key_env,
            timeout_s=2.0,
            max_retries=2,
            backoff_base_s=0.01,
            backoff_max_s=0.05,
        )
        settings.update(overrides)
        return VLMClient(VLMConfig(**settings), cache=cache)

    return make


def rgb(seed: int = 0, shape=(24, 32, 3)) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, size=shape, dtype=np.uint8)


def test_chat_sends_text_and_images_and_counts_usage_and_cost(server, make_client):
    server.reply("hello", usage={"prompt_tokens": 2000, "completion_tokens": 100, "total_tokens": 2100})
    server.reply("again", usage={"prompt_tokens": 1000, "completion_tokens": 50, "total_tokens": 1050})
    client = make_client(temperature=0.3, max_tokens=77, image_detail="low")
    reply = client.chat("describe", [rgb(1), Image.fromarray(rgb(2, (10, 12, 3)))], system="be brief")
    assert (reply.text, reply.cached, reply.attempts) == ("hello", False, 1)
    assert reply.usage == {"prompt_tokens": 2000, "completion_tokens": 100, "total_tokens": 2100}
    body = server.requests[0]
    assert body["model"] == "test-vlm" and body["temperature"] == 0.3 and body["max_tokens"] == 77
    assert body["messages"][0] == {"role": "system", "content": "be brief"}
    parts = body["messages"][1]["content"]
    assert parts[0] == {"type": "text", "text": "describe"}
    assert [p["image_url"]["detail"] for p in parts[1:]] == ["low", "low"]
    decoded = [decode_data_url(url) for url in image_urls(server.requests[0])]
    assert [im.size for im in decoded] == [(32, 24), (12, 10)]
    assert np.array_equal(np.asarray(decoded[0].convert("RGB")), rgb(1))  # PNG is lossless
    client.chat("more")
    stats = client.stats
    assert (stats.calls, stats.attempts, stats.prompt_tokens, stats.completion_tokens) == (2, 2, 3000, 150)
    # gpt-4o-mini's prices by default: $0.15 / 1M input, $0.60 / 1M output.
    assert stats.cost_usd == pytest.approx(3000 * 0.15e-6 + 150 * 0.60e-6)
    assert reply.cost_usd == pytest.approx(2000 * 0.15e-6 + 100 * 0.60e-6)


def test_followups_become_assistant_and_user_turns(server, make_client):
    server.reply("fixed")
    client = make_client()
    client.chat("q", [rgb()], followups=[("bad answer", "please answer in JSON")])
    messages = server.requests[0]["messages"]
    assert [m["role"] for m in messages] == ["user", "assistant", "user"]
    assert messages[1]["content"] == "bad answer" and messages[2]["content"] == "please answer in JSON"


def test_rate_limit_is_retried_with_backoff_then_succeeds(server, key_env):
    server.fail(429, "slow down", headers={"Retry-After": "0.01"}).fail(429, "slow down").reply("ok")
    sleeps: list[float] = []
    client = VLMClient(
        VLMConfig(base_url=server.url, api_key_env=key_env, max_retries=3, backoff_base_s=0.01, backoff_max_s=0.05),
        sleep=sleeps.append,
    )
    reply = client.chat("q")
    assert reply.text == "ok" and reply.attempts == 3 and len(server.requests) == 3
    assert len(sleeps) == 2
    assert 0.01 <= sleeps[0] <= 0.05  # at least Retry-After, at most backoff_max_s
    assert 0.01 <= sleeps[1] <= 0.02  # second retry: nominal 0.02 s, equal jitter in [0.01, 0.02]


def test_backoff_doubles_with_jitter_and_is_capped(server, make_client):
    client = make_client(backoff_base_s=1.0, backoff_max_s=5.0)
    for attempt, nominal in [(1, 1.0), (2, 2.0), (3, 4.0), (4, 5.0), (9, 5.0)]:
        delays = [client._backoff(attempt, None) for _ in range(200)]
        assert min(delays) >= nominal / 2 and max(delays) <= nominal
        assert max(delays) - min(delays) > nominal / 10  # jittered, not constant
    assert client._backoff(1, 60.0) == 5.0  # a server's Retry-After, capped


def test_no_retry_on_4xx_other_than_429(server, make_client):
    server.fail(400, "invalid image").reply("never sent")
    client = make_client()
    with pytest.raises(VLMRequestError, match="HTTP 400") as info:
        client.chat("q", [rgb()])
    assert (info.value.kind, info.value.status_code, info.value.attempts) == ("client", 400, 1)
    assert len(server.requests) == 1 and client.stats.failed_calls == 1


def test_5xx_retried_until_retries_are_spent(server, make_client):
    for _ in range(3):
        server.fail(502, "bad gateway")
    client = make_client(max_retries=2)
    with pytest.raises(VLMRequestError) as info:
        client.chat("q")
    assert (info.value.kind, info.value.status_code, info.value.attempts) == ("server", 502, 3)
    assert len(server.requests) == 3


def test_timeout_is_retried_then_raised(server, make_client):
    server.reply("late", delay_s=1.5).reply("late", delay_s=1.5)
    client = make_client(timeout_s=0.3, max_retries=1)
    with pytest.raises(VLMRequestError, match="timeout") as info:
        client.chat("q")
    assert info.value.attempts == 2 and len(server.requests) == 2


def test_missing_content_and_usage_are_tolerated(server, make_client):
    server.add(
        Reply(
            body=json.dumps(
                {
                    "id": "x",
                    "object": "chat.completion",
                    "created": 0,
                    "model": "m",
                    "choices": [{"index": 0, "message": {"role": "assistant", "content": None}, "finish_reason": "stop"}],
                }
            )
        )
    )
    reply = make_client().chat("q")
    assert reply.text == "" and reply.usage == {"prompt_tokens": 0, "completion_tokens": 0, "total_tokens": 0}


def test_call_cap_and_cost_cap(server, make_client):
    for _ in range(3):
        server.reply("ok", usage={"prompt_tokens": 100000, "completion_tokens": 0, "total_tokens": 100000})
    client = make_client(max_calls=2)
    client.chat("a")
    client.chat("b")
    with pytest.raises(VLMBudgetExceeded, match="max_calls=2"):
        client.chat("c")
    assert len(server.requests) == 2
    capped = make_client(max_cost_usd=0.01)  # one call costs $0.015
    capped.chat("a")
    with pytest.raises(VLMBudgetExceeded, match="cost cap"):
        capped.chat("b")
    assert len(server.requests) == 3


def test_cache_hit_costs_nothing_and_any_changed_input_misses(server, tmp_path, make_client):
    cache = VLMCache(tmp_path / "cache")
    for index in range(6):
        server.reply(f"reply {index}")
    client = make_client(cache=cache)
    image = rgb(3)
    first = client.chat("prompt", [image])
    hit = client.chat("prompt", [image.copy()])
    assert (hit.text, hit.cached, hit.cost_usd, hit.attempts) == (first.text, True, 0.0, 0)
    assert hit.usage == first.usage and len(server.requests) == 1
    # Each changed input is a miss and goes to the server.
    changed_image = image.copy()
    changed_image[0, 0, 0] ^= 1
    assert not client.chat("prompt", [changed_image]).cached
    assert not client.chat("prompt 2", [image]).cached
    assert not make_client(cache=cache, model="other-model").chat("prompt", [image]).cached
    assert not make_client(cache=cache, temperature=0.7).chat("prompt", [image]).cached
    assert not client.chat("prompt", [image], system="sys").cached
    assert len(server.requests) == 6
    assert cache.hits == 1 and cache.misses == 6
    # The cache persists across clients (a second run replays the first).
    replay = make_client(cache=cache)
    assert replay.chat("prompt", [image]).text == "reply 0" and len(server.requests) == 6


def test_cache_only_client_needs_no_key_until_a_miss(monkeypatch, tmp_path):
    monkeypatch.delenv("IMAGINENAV_UNSET_KEY_VAR", raising=False)
    with pytest.raises(VLMConfigError, match="IMAGINENAV_UNSET_KEY_VAR is not set"):
        VLMClient(VLMConfig(api_key_env="IMAGINENAV_UNSET_KEY_VAR"))
    client = VLMClient(VLMConfig(api_key_env="IMAGINENAV_UNSET_KEY_VAR", cache_dir=str(tmp_path)))
    with pytest.raises(VLMConfigError, match="not set"):
        client.chat("q")


def test_local_server_without_key_sends_a_placeholder(server, monkeypatch, make_client, key_env):
    monkeypatch.delenv(key_env)
    server.reply("ok")
    assert make_client().chat("q").text == "ok"
    assert server.received[0].headers["authorization"] == f"Bearer {KEY_PLACEHOLDER}"


def test_key_absent_from_reprs_logs_and_errors(server, caplog, make_client, fake_key):
    caplog.set_level(logging.DEBUG)
    server.fail(401, f"Incorrect API key provided: {fake_key}")
    server.fail(500, f"internal error for key {fake_key}").fail(500, "again")
    client = make_client(max_retries=1)
    errors = []
    for _ in range(2):
        with pytest.raises(VLMRequestError) as info:
            client.chat("q", [rgb()])
        errors.append(info.value)
    assert server.received[0].headers["authorization"] == f"Bearer {fake_key}"  # the key was used ...
    texts = [caplog.text, repr(client), str(client), repr(client.config), str(client.config)]
    texts += [str(e) + repr(e) + repr(e.__cause__) + repr(e.__context__) for e in errors]
    assert "Incorrect API key provided: ***" in str(errors[0])
    for text in texts:  # ... and shown nowhere
        assert fake_key not in text and "FAKEKEY-0123" not in text


def test_config_rejects_a_key_in_place_of_the_variable_name_without_echoing_it(fake_key):
    with pytest.raises(VLMConfigError) as info:
        VLMConfig(api_key_env=fake_key)
    assert fake_key not in str(info.value)
    with pytest.raises(VLMConfigError, match="image_detail"):
        VLMConfig(image_detail="ultra")


def test_cost_and_image_token_estimates():
    assert estimate_cost(1000, 10000, 100) == pytest.approx(1000 * (10000 * 0.15e-6 + 100 * 0.60e-6))
    priced = VLMConfig(price_per_1k_input_tokens=0.005, price_per_1k_output_tokens=0.015)
    assert estimate_cost(2, 1000, 1000, config=priced) == pytest.approx(0.04)
    assert estimate_image_tokens(1000, 1000, detail="low") == 2833
    assert estimate_image_tokens(512, 512, detail="high") == 2833 + 5667
    assert estimate_image_tokens(512, 512, detail="high", model="gpt-4o") == 85 + 170
    # 2048x4096 -> fits 1024x2048 -> short side 768: 768x1536 -> 2x3 tiles (OpenAI's worked example).
    assert estimate_image_tokens(2048, 4096, detail="high", model="gpt-4o") == 85 + 170 * 6


def test_encode_image_formats_and_bad_images():
    png = encode_image(rgb(), "png")
    jpeg = encode_image(rgb(), "jpeg")
    assert png.startswith("data:image/png;base64,") and jpeg.startswith("data:image/jpeg;base64,")
    assert decode_data_url(jpeg).format == "JPEG"
    with pytest.raises(ValueError, match="dtype float32"):
        encode_image(np.zeros((4, 4, 3), np.float32))
    with pytest.raises(ValueError, match="shape"):
        encode_image(np.zeros((4, 4, 5), np.uint8))


def test_load_prompt_shipped_and_from_path(tmp_path):
    assert "$goal" in load_prompt("choose_view.txt")
    path = tmp_path / "mine.txt"
    path.write_text("find the $goal")
    assert load_prompt(str(path)) == "find the $goal"
    with pytest.raises(FileNotFoundError, match="choose_view.txt"):
        load_prompt("no_such_prompt.txt")


# -- time bounds and hostile servers ------------------------------------------------------------------


def test_circuit_opens_after_consecutive_failures_and_refuses_without_a_request(server, make_client):
    server.when_exhausted = 503
    client = make_client(max_retries=0, circuit_failures=2, circuit_cooldown_s=600.0)
    for _ in range(2):
        with pytest.raises(VLMRequestError) as info:
            client.chat("q")
        assert not isinstance(info.value, VLMUnavailable) and info.value.kind == "server"
    with pytest.raises(VLMUnavailable) as info:
        client.chat("q")
    assert (info.value.kind, info.value.reason, info.value.attempts) == ("circuit_open", "circuit open", 0)
    assert "2 failed calls in a row" in str(info.value)
    assert len(server.requests) == 2 and client.stats.refused_calls == 1 and client.stats.failed_calls == 2
    # Another client of the endpoint (the next episode's) finds it open too.
    with pytest.raises(VLMUnavailable):
        make_client(max_retries=0, circuit_failures=2, circuit_cooldown_s=600.0).chat("q")
    assert len(server.requests) == 2
    # After the cool-down one trial call goes; its success closes the circuit.
    client.guard.breaker.opened_at -= 601.0
    server.when_exhausted = "fine"
    assert client.chat("q").text == "fine" and client.chat("q").text == "fine"
    assert len(server.requests) == 4


def test_episode_time_budget_cuts_the_call_then_refuses_the_next(server, make_client):
    server.when_exhausted = HANG
    client = make_client(timeout_s=30.0, max_retries=3, call_deadline_s=60.0, episode_time_budget_s=0.4)
    with pytest.raises(VLMRequestError) as info:
        client.chat("q")
    assert info.value.kind == "timeout" and info.value.attempts == 1  # the call got what was left: 0.4 s
    assert client.episode_budget.exhausted()
    with pytest.raises(VLMUnavailable) as info:
        client.chat("q")
    assert info.value.kind == "episode_time_budget" and "budget" in info.value.reason
    assert len(server.requests) == 1
    # A new client (the next episode) has a budget of its own.
    fresh = make_client(timeout_s=30.0, call_deadline_s=60.0, episode_time_budget_s=0.4)
    server.when_exhausted = "ok"
    assert fresh.chat("q").text == "ok"


def test_run_time_budget_is_shared_by_the_processes_clients_of_the_endpoint(server, make_client):
    server.when_exhausted = HANG
    first = make_client(timeout_s=30.0, max_retries=0, run_time_budget_s=0.3, circuit_failures=None)
    with pytest.raises(VLMRequestError):
        first.chat("q")
    second = make_client(timeout_s=30.0, max_retries=0, run_time_budget_s=0.3, circuit_failures=None)
    with pytest.raises(VLMUnavailable) as info:
        second.chat("q")
    assert info.value.kind == "run_time_budget"
    assert len(server.requests) == 1


def test_budget_settings_are_checked():
    for field, value in (("call_deadline_s", 0), ("episode_time_budget_s", -1.0), ("run_time_budget_s", "1")):
        with pytest.raises(VLMConfigError, match=field):
            VLMConfig(base_url="http://x/v1", **{field: value})
    with pytest.raises(VLMConfigError, match="circuit_failures"):
        VLMConfig(base_url="http://x/v1", circuit_failures=0)


def test_a_reply_echoing_the_key_is_redacted_before_anyone_sees_it(server, caplog, make_client, fake_key):
    caplog.set_level(logging.DEBUG)
    server.add(Reply(text='{"Reason": "I was called with $api_key", "Choice": 1}', echo_key=True))
    server.add(Reply(status=500, error="bad key $api_key", echo_key=True))
    client = make_client(max_retries=0)
    reply = client.chat(f"a prompt quoting {fake_key}", followups=[(f"my {fake_key}", "again")])
    assert reply.text == '{"Reason": "I was called with ***", "Choice": 1}'
    sent = json.dumps(server.requests[0])
    assert fake_key not in sent and "a prompt quoting ***" in sent  # the prompts are redacted too
    with pytest.raises(VLMRequestError) as info:
        client.chat("q")
    assert "bad key ***" in str(info.value)
    assert server.received[0].headers["authorization"] == f"Bearer {fake_key}"  # the key did go out ...
    assert fake_key not in caplog.text + str(info.value)  # ... and came back nowhere


def test_a_refused_connection_and_a_dropped_one_are_connection_failures(server, make_client, key_env):
    refused = VLMClient(VLMConfig(base_url=refused_url(), model="m", api_key_env=key_env, max_retries=1, backoff_base_s=0.01))
    with pytest.raises(VLMRequestError) as info:
        refused.chat("q")
    assert (info.value.kind, info.value.attempts) == ("connection", 2)
    server.when_exhausted = DROP
    with pytest.raises(VLMRequestError) as info:
        make_client(max_retries=0).chat("q")
    assert info.value.kind == "connection"


def test_probe_asks_for_the_model_list_once_and_says_when_the_endpoint_cannot_be_used(server, make_client, key_env):
    client = make_client()
    client.probe()
    assert [r.path for r in server.model_list_requests] == ["/v1/models"] and server.requests == []
    server.models_reply = Reply(status=404)  # a server that lists no models is still up
    client.probe()
    for reply, kind in ((Reply(status=401, error="bad key"), "client"), (Reply(status=503), "server"), (HANG, "timeout")):
        server.models_reply = reply
        with pytest.raises(VLMRequestError) as info:
            client.probe(timeout_s=0.3)
        assert info.value.kind == kind
    down = VLMClient(VLMConfig(base_url=refused_url(), model="m", api_key_env=key_env))
    with pytest.raises(VLMRequestError) as info:
        down.probe()
    assert info.value.kind == "connection"
