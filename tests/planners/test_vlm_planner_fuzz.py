"""Property-based fuzzing of the VLM planner: whatever the model answers (twice, with the re-ask) or
however the call fails, ``choose`` returns a valid choice, either the model's own or a recorded
fallback with its reason, and never raises. The client is a stand-in that answers from the drawn
script (no HTTP: hypothesis runs many examples), with the real client's redaction."""

from __future__ import annotations

import json

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis", reason="pip install -e '.[test]' brings hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from imaginenav.planners.vlm import VLMPlanner, VLMPlannerConfig  # noqa: E402
from imaginenav.vlm.client import VLMClient, VLMConfig, VLMReply, VLMRequestError, VLMUnavailable  # noqa: E402

from .test_vlm_planner import make_options  # noqa: E402

FUZZ = settings(
    max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
KEY = "sk-fuzz-0123456789abcdefSECRET"


class ScriptedClient(VLMClient):
    """A ``VLMClient`` that answers ``chat`` from a list (texts, or exceptions to raise) and sends nothing."""

    def __init__(self, script: list) -> None:
        super().__init__(VLMConfig(base_url="http://127.0.0.1:9/v1", model="fuzz"))
        self._secret = KEY  # as if read from the environment: redaction masks it
        self.script = list(script)
        self.sent = 0

    def chat(self, prompt, images=(), *, system=None, followups=()):
        self.sent += 1
        entry = self.script.pop(0)
        if isinstance(entry, Exception):
            raise entry
        return VLMReply(text=self.redact(entry), usage={"prompt_tokens": 1, "completion_tokens": 1, "total_tokens": 2})


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20),
    lambda children: st.lists(children, max_size=3) | st.dictionaries(st.text(max_size=6), children, max_size=3),
    max_leaves=12,
)
answers = st.builds(
    lambda reason, choice, fence, cut: (lambda t: t[:cut] if cut is not None else t)(
        ("```json\n" if fence else "") + json.dumps({"Reason": reason, "Choice": choice})
    ),
    reason=json_values | st.just(f"the key is {KEY}"),
    choice=json_values | st.integers(min_value=-3, max_value=9) | st.just("9" * 5001) | st.integers(min_value=10**30),
    fence=st.booleans(),
    cut=st.none() | st.integers(min_value=0, max_value=40),
)
failures = st.sampled_from(
    [
        VLMRequestError("VLM request failed after 4 attempt(s): timeout", kind="timeout", attempts=4),
        VLMRequestError("VLM request failed after 1 attempt(s): server (HTTP 503)", kind="server", status_code=503),
        VLMUnavailable("VLM call not sent: circuit open", kind="circuit_open"),
        VLMUnavailable("VLM call not sent: budget", kind="episode_time_budget"),
    ]
)
# The key spelt with a JSON escape: the raw text does not hold it, the parsed reason does.
escaped_key_answer = '{"Reason": "the key is ' + KEY.replace("s", "\\u0073", 1) + '", "Choice": 2}'
entries = answers | st.text(max_size=200) | st.just("{" * 50_000 + "1") | st.just(escaped_key_answer) | failures


def test_a_key_spelt_with_json_escapes_is_redacted_after_parsing():
    assert KEY not in escaped_key_answer
    decision = VLMPlanner(client=ScriptedClient([escaped_key_answer])).choose("bed", make_options(np.random.default_rng(3)))
    assert (decision.choice, decision.fallback) == (1, False)
    assert decision.reason == "the key is ***"


@FUZZ
@given(first=entries, second=entries, num_options=st.integers(min_value=2, max_value=6), reask=st.booleans())
def test_planner_gives_a_choice_or_a_recorded_fallback_whatever_the_model_does(first, second, num_options, reask):
    client = ScriptedClient([first, second])
    planner = VLMPlanner(VLMPlannerConfig(reask=reask), client=client)
    options = make_options(np.random.default_rng(3))[:num_options]

    decision = planner.choose("bed", options)

    assert isinstance(decision.choice, int) and 0 <= decision.choice < num_options
    assert client.sent in (1, 2)
    record = json.dumps({"reason": decision.reason, "raw": decision.raw})
    assert KEY not in record  # neither the raw text nor the parsed (unescaped) reason carries the key
    if decision.fallback:
        assert decision.reason.startswith("fallback: ") and decision.raw["errors"]
    else:
        assert not decision.reason.startswith("fallback")
    if isinstance(first, VLMUnavailable):
        assert client.sent == 1 and decision.fallback and first.reason in decision.reason
        assert decision.usage["api_calls"] == 0  # refused before sending: no call counted
