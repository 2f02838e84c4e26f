"""Reply parsing: wrappers stripped, first balanced object taken, fields validated, never eval."""

from __future__ import annotations

import pytest

from imaginenav.vlm.parsing import (
    ReplyParseError,
    extract_json_object,
    parse_choice_reply,
    parse_detection_reply,
    strip_reply_wrappers,
)


@pytest.mark.parametrize(
    "text, choice, reason",
    [
        ('{"Reason": "door", "Choice": 3}', 2, "door"),
        ('```json\n{"Reason": "door", "Choice": 3}\n```', 2, "door"),
        ('```\n{"Reason":"door","Choice":1}```', 0, "door"),
        ('Sure! After looking: {"Reason": "door", "Choice": 6}. Good luck.', 5, "door"),
        ('{"reason": "door", "choice": "4"}', 3, "door"),
        ('{"REASON": "door", "CHOICE": "Option 2"}', 1, "door"),
        ('{"Reason": "door", "Choice": 2.0}', 1, "door"),
        ('{"Reason": "door", "Choice": "#5"}', 4, "door"),
        ('<think>maybe {"Choice": 1}?</think>{"Reason": "bed seen", "Choice": 5}', 4, "bed seen"),
        ('{"Reason": "a {curly} \\"quoted\\" }reason{", "Choice": 2}', 1, 'a {curly} "quoted" }reason{'),
        ('{"Reason": "nested", "Choice": 2, "Extra": {"a": {"b": 1}}}', 1, "nested"),
        ('{not json} then {"Reason": "second object", "Choice": 1}', 0, "second object"),
        ('{"Choice": 3}', 2, ""),
        ('{"Reason": ["a", "b"], "Choice": 3}', 2, '["a", "b"]'),
    ],
)
def test_choice_replies_that_parse(text, choice, reason):
    parsed = parse_choice_reply(text, 6)
    assert (parsed.choice, parsed.reason) == (choice, reason)


@pytest.mark.parametrize(
    "text, message",
    [
        ('{"Reason": "r", "Choice": 7}', "out of range"),
        ('{"Reason": "r", "Choice": 0}', "out of range"),
        ('{"Reason": "r", "Choice": -1}', "out of range"),
        ('{"Reason": "r", "Choice": 2.5}', "not a whole number"),
        ('{"Reason": "r", "Choice": true}', "boolean"),
        ('{"Reason": "r", "Choice": "left"}', "not a number"),
        ('{"Reason": "r", "Choice": null}', "expected a number"),
        ('{"Reason": "r"}', "no 'Choice' key"),
        ("I choose option 3.", "no JSON object"),
        ('{"Reason": "r", "Choice": 3', "unbalanced"),
        ("{'Reason': 'r', 'Choice': 3}", "no valid JSON"),  # Python literal: not JSON, and never eval'd
        ('{"Choice": __import__("os").getcwd()}', "no valid JSON"),
        ("", "no JSON object"),
        ('<think>{"Choice": 2}', "no JSON object"),  # cut off while thinking: the thought is no answer
    ],
)
def test_choice_replies_that_fail_with_a_reason(text, message):
    with pytest.raises(ReplyParseError, match=message) as info:
        parse_choice_reply(text, 6)
    assert "\n" not in str(info.value) and len(str(info.value)) < 300


def test_non_text_and_bad_num_options():
    with pytest.raises(ReplyParseError, match="not text"):
        extract_json_object(None)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        parse_choice_reply('{"Choice": 1}', 0)


def test_strip_wrappers_keeps_the_answer_after_a_stray_closing_think_tag():
    assert "{" not in strip_reply_wrappers("<think>{x}</think>")
    assert strip_reply_wrappers('reasoning {x} </think> {"Choice": 1}').strip() == '{"Choice": 1}'
    assert extract_json_object('```json\n{"a": [1, {"b": "}"}]}\n```') == {"a": [1, {"b": "}"}]}


@pytest.mark.parametrize(
    "text, expected",
    [
        ('{"Visible": true, "View": 2, "Pixel": [10, 20]}', (True, 1, (10.0, 20.0))),
        ('```json\n{"visible": "yes", "view": "View 6", "pixel": ["3", 4.5]}\n```', (True, 5, (3.0, 4.5))),
        ('{"Visible": true, "View": 1, "Pixel": {"x": 5, "y": 6}}', (True, 0, (5.0, 6.0))),
        ('{"Visible": true, "View": 1, "Pixel": "(7, 8)"}', (True, 0, (7.0, 8.0))),
        ('{"Visible": false, "View": 0, "Pixel": [0, 0]}', (False, None, None)),
        ('{"Visible": false}', (False, None, None)),
        ('no luck: {"Reason": "none", "Visible": "false", "View": 9}', (False, None, None)),
    ],
)
def test_detection_replies_that_parse(text, expected):
    parsed = parse_detection_reply(text, num_views=6, width=64, height=48)
    assert (parsed.visible, parsed.view, parsed.pixel) == expected


@pytest.mark.parametrize(
    "text, message",
    [
        ('{"Visible": true, "View": 7, "Pixel": [1, 1]}', "out of range"),
        ('{"Visible": true, "Pixel": [1, 1]}', "no 'View'"),
        ('{"Visible": true, "View": 1}', "no 'Pixel'"),
        ('{"Visible": true, "View": 1, "Pixel": [64, 1]}', "outside the 64x48"),
        ('{"Visible": true, "View": 1, "Pixel": [1, -1]}', "outside"),
        ('{"Visible": true, "View": 1, "Pixel": [1, 2, 3]}', "not a pair"),
        ('{"Visible": true, "View": 1, "Pixel": [1, "x"]}', "not a pair of numbers"),
        ('{"Visible": "maybe", "View": 1, "Pixel": [1, 1]}', "not true or false"),
        ('{"View": 1, "Pixel": [1, 1]}', "no 'Visible'"),
        ("I see a chair in view 2", "no JSON object"),
    ],
)
def test_detection_replies_that_fail(text, message):
    with pytest.raises(ReplyParseError, match=message):
        parse_detection_reply(text, num_views=6, width=64, height=48)


@pytest.mark.parametrize(
    "reply",
    [
        '{"Reason": "x", "Choice": ' + "9" * 5001 + "}",  # more digits than int() takes
        '{"Reason": "x", "Choice": "' + "7" * 400 + '"}',
        '{"Reason": "x", "Choice": 1e308}',
        '{"a": ' * 50_000 + "1" + "}" * 50_000,  # json.loads would recurse past the limit
        '{"Reason": [' * 40 + "]" * 40 + ', "Choice": 2}',
        "x" * 300_000,
    ],
    ids=["5001-digit-int", "400-digit-string", "1e308", "50000-deep", "brackets-40-deep", "300k-chars"],
)
def test_hostile_replies_are_a_parse_error_not_a_crash(reply):
    with pytest.raises(ReplyParseError) as err:
        parse_choice_reply(reply, 6)
    assert "\n" not in str(err.value) and len(str(err.value)) < 600


def test_a_deep_object_is_skipped_and_a_later_shallow_one_still_read():
    deep = '{"a": ' * 100 + "1" + "}" * 100
    parsed = parse_choice_reply(deep + ' then {"Reason": "door", "Choice": 2}', 6)
    assert parsed.choice == 1 and parsed.reason == "door"
