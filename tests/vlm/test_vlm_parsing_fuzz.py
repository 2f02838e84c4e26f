"""Property-based fuzzing of the reply parser: whatever a server sends, a valid answer or a
``ReplyParseError``, never another exception (random text, JSON of any shape, huge numbers, deep
nesting, unicode, partial code fences). Bounded examples, no deadline: part of the default suite."""

from __future__ import annotations

import json

import pytest

hypothesis = pytest.importorskip("hypothesis", reason="pip install -e '.[test]' brings hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from imaginenav.vlm.parsing import (  # noqa: E402
    MAX_JSON_DEPTH,
    ReplyParseError,
    extract_json_object,
    parse_choice_reply,
    parse_detection_reply,
)

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

json_scalars = st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True) | st.text(max_size=30)
json_values = st.recursive(
    json_scalars,
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=20,
)
choice_values = (
    json_values
    | st.integers(min_value=-(10**40), max_value=10**40)
    | st.integers(min_value=1, max_value=6).map(str)
    | st.sampled_from(["9" * 5001, "1e999", "-0", " 3 ", "Option 2", "#4", "٣", "NaN", "Infinity", "3.0", "2.5"])
)
reason_keys = st.sampled_from(["Reason", "reason", "REASON", "Reasoning", "why"])
choice_keys = st.sampled_from(["Choice", "choice", "CHOICE", "Option", "answer"])


@st.composite
def choice_objects(draw) -> str:
    """A JSON object that looks like an answer, with any values, as text."""
    obj = draw(st.dictionaries(st.text(max_size=8), json_values, max_size=3))
    if draw(st.booleans()):
        obj[draw(reason_keys)] = draw(json_values)
    obj[draw(choice_keys)] = draw(choice_values)
    return json.dumps(obj, ensure_ascii=draw(st.booleans()), allow_nan=True)


@st.composite
def deep_nesting(draw) -> str:
    depth = draw(st.integers(min_value=MAX_JSON_DEPTH - 2, max_value=60_000))
    opener, closer = draw(st.sampled_from([('{"a":', "}"), ("[", "]"), ('{"Choice":', "}")]))
    closed = draw(st.booleans())
    return opener * depth + "1" + (closer * depth if closed else "")


@st.composite
def wrapped(draw, inner) -> str:
    """``inner`` in prose, code fences (maybe unclosed), think blocks, or cut short."""
    text = draw(inner)
    prefix = draw(st.sampled_from(["", "Sure! ", "```json\n", "```", "<think>hmm</think>", "<think>", "\u202e", "🙂 "]))
    suffix = draw(st.sampled_from(["", "\n```", "``", " and that is all.", "}", "{", '"']))
    if draw(st.booleans()):
        text = text[: draw(st.integers(min_value=0, max_value=len(text)))]
    return prefix + text + suffix


replies = (
    st.text(max_size=300)
    | wrapped(choice_objects())
    | wrapped(json_values.map(lambda v: json.dumps(v, allow_nan=True)))
    | deep_nesting()
    | st.text(alphabet='{}[]":,\\ 0123456789`', max_size=400)
)


@FUZZ
@given(text=replies, num_options=st.integers(min_value=1, max_value=8))
def test_choice_parser_gives_a_valid_choice_or_a_parse_error(text, num_options):
    try:
        parsed = parse_choice_reply(text, num_options)
    except ReplyParseError as exc:
        assert exc.reason and "\n" not in exc.reason and len(exc.reason) < 1000
        return
    assert isinstance(parsed.choice, int) and 0 <= parsed.choice < num_options
    assert isinstance(parsed.reason, str)


@FUZZ
@given(
    text=replies
    | wrapped(st.fixed_dictionaries({"Visible": json_values, "View": choice_values, "Pixel": json_values}).map(json.dumps)),
    num_views=st.integers(min_value=1, max_value=6),
)
def test_detection_parser_gives_a_valid_detection_or_a_parse_error(text, num_views):
    try:
        parsed = parse_detection_reply(text, num_views, 64, 48)
    except ReplyParseError:
        return
    if parsed.visible and parsed.view is not None:
        assert 0 <= parsed.view < num_views
    if parsed.pixel is not None:
        u, v = parsed.pixel
        assert 0 <= u <= 63 and 0 <= v <= 47


@FUZZ
@given(text=replies)
def test_extracting_an_object_returns_a_dict_or_a_parse_error(text):
    try:
        obj = extract_json_object(text)
    except ReplyParseError:
        return
    assert isinstance(obj, dict)
