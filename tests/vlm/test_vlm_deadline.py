"""The total deadline per VLM call, enforced on the socket (``imaginenav.vlm.deadline``)."""

from __future__ import annotations

import threading

import pytest

from imaginenav.vlm.client import VLMClient, VLMConfig, VLMRequestError
from imaginenav.vlm.deadline import CallDeadline, DeadlineUnsupported, deadline_http_client
from imaginenav.vlm.testing import HANG, Reply

pytestmark = pytest.mark.usefixtures("fake_key")
ANSWER = '{"Reason": "a door", "Choice": 2}'


class Timeout(Exception):
    pass


def test_clamp_shortens_timeouts_to_the_time_left_and_raises_once_it_has_passed(monkeypatch):
    now = [100.0]
    monkeypatch.setattr("imaginenav.vlm.deadline.time.monotonic", lambda: now[0])
    deadline = CallDeadline()
    assert deadline.remaining() is None and deadline.clamp(5.0, Timeout) == 5.0  # no deadline: untouched
    with deadline.until(102.0):
        assert deadline.clamp(5.0, Timeout) == pytest.approx(2.0)
        assert deadline.clamp(None, Timeout) == pytest.approx(2.0)
        assert deadline.clamp(0.5, Timeout) == 0.5
        now[0] = 102.0
        with pytest.raises(Timeout):
            deadline.clamp(5.0, Timeout)
    assert deadline.remaining() is None  # restored after the block


def test_a_deadline_belongs_to_its_thread():
    deadline = CallDeadline()
    seen = []
    with deadline.until(0.0):  # long passed, on this thread only
        worker = threading.Thread(target=lambda: seen.append(deadline.remaining()))
        worker.start()
        worker.join()
        assert deadline.remaining() < 0
    assert seen == [None]


def test_an_http_client_without_a_pool_to_bound_is_refused(monkeypatch):
    import httpx2
    import openai

    monkeypatch.setattr(openai, "DefaultHttpxClient", lambda **kw: httpx2.Client(transport=httpx2.MockTransport(lambda r: None)))
    with pytest.raises(DeadlineUnsupported, match="cannot be enforced"):
        deadline_http_client(CallDeadline(), 2.0)


def _client(server, key_env, **overrides) -> VLMClient:
    settings = dict(base_url=server.url, model="m", api_key_env=key_env, timeout_s=2.0, max_retries=3, backoff_base_s=0.01)
    settings.update(overrides)
    return VLMClient(VLMConfig(**settings))


def test_a_trickling_server_cannot_stretch_a_call_past_its_deadline(server, key_env):
    # One byte every 0.2 s never trips the 2 s read timeout: without the call's deadline this call
    # would succeed after about a minute (the response is ~300 bytes). With it, it ends as a timeout.
    server.add(Reply(text=ANSWER, trickle_s=0.2))
    server.when_exhausted = ANSWER  # a retry would get an answer at once
    client = _client(server, key_env, call_deadline_s=1.0)
    with pytest.raises(VLMRequestError) as info:
        client.chat("where now?")
    assert info.value.kind == "timeout" and info.value.attempts == 1  # no time left for a retry
    assert "deadline" in str(info.value)
    assert len(server.requests) == 1


def test_a_hanging_server_costs_one_deadline_not_every_retry_of_the_read_timeout(server, key_env):
    server.when_exhausted = HANG
    client = _client(server, key_env, timeout_s=30.0, max_retries=3, call_deadline_s=0.5)
    with pytest.raises(VLMRequestError) as info:
        client.chat("where now?")
    assert (info.value.kind, info.value.attempts) == ("timeout", 1)
    assert client.stats.failed_calls == 1 and client.stats.attempts == 1


def test_the_deadline_covers_retries_and_their_waits(server, key_env):
    # 503 at once, and the wait before a retry (1 to 2 s, equal jitter) would end past the 1 s deadline:
    # the call fails now rather than sleep and retry after it.
    server.when_exhausted = 503
    sleeps = []
    client = VLMClient(
        VLMConfig(
            base_url=server.url,
            model="m",
            api_key_env=key_env,
            max_retries=3,
            backoff_base_s=2.0,
            backoff_max_s=2.0,
            call_deadline_s=1.0,
        ),
        sleep=sleeps.append,
    )
    with pytest.raises(VLMRequestError) as info:
        client.chat("q")
    assert info.value.kind == "server" and info.value.attempts == 1 and sleeps == []
    assert "no time left before the call's deadline" in str(info.value)


def test_without_a_deadline_a_slow_answer_within_the_read_timeout_still_arrives(server, key_env):
    server.add(Reply(text=ANSWER, trickle_s=0.001))
    reply = _client(server, key_env, call_deadline_s=None).chat("q")
    assert reply.text == ANSWER
