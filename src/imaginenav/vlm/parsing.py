"""Robust parsing of a VLM's JSON answer.

Models wrap their JSON in code fences, prose or ``<think>`` blocks, change the case of keys and write
numbers as strings. The parser strips the wrappers, takes the first *balanced* ``{...}`` object (a
brace-matching scan that knows about JSON strings and escapes), decodes it with :func:`json.loads`
(never ``eval``) and validates the fields. Anything it cannot make sense of raises
:class:`ReplyParseError` with a one-line reason the planner can send back to the model.

Options and views are numbered ``1..N`` for the model; the parsed results are 0-based.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "ReplyParseError",
    "ParsedChoice",
    "ParsedDetection",
    "strip_reply_wrappers",
    "extract_json_object",
    "parse_choice_reply",
    "parse_detection_reply",
    "parse_yes_no_reply",
]

# A closed think block, or an unclosed one running to the end (a reply cut at max_tokens).
_THINK_BLOCK = re.compile(r"<think>.*?(?:</think>|\Z)", re.DOTALL | re.IGNORECASE)
_FENCE = re.compile(r"```[A-Za-z0-9_+-]*[ \t]*\n?|```")
_OPTION_NUMBER = re.compile(r"^\s*(?:option|view|choice|image|no\.?|number|#)?\s*#?\s*([+-]?\d+)\s*[.)]?\s*$", re.IGNORECASE)
_MAX_QUOTED_CHARS = 120
MAX_REPLY_CHARS = 200_000
"""A reply longer than this is refused before any scanning (the prompts ask for a few lines)."""
MAX_JSON_DEPTH = 32
"""Objects nested deeper than this are refused before ``json.loads`` (which recurses on them)."""
MAX_NUMBER_DIGITS = 18
"""Option and view numbers, and pixels, longer than this are refused (Python's int() of a
several-thousand-digit string raises, and no option has such a number)."""


class ReplyParseError(ValueError):
    """A model reply that does not hold a valid answer; the message says what is wrong."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True)
class ParsedChoice:
    """A planner answer: the chosen option (0-based) and the model's reason."""

    choice: int
    reason: str


@dataclass(frozen=True)
class ParsedDetection:
    """A detector answer. ``view`` (0-based) and ``pixel`` are set only when ``visible``."""

    visible: bool
    view: int | None
    pixel: tuple[float, float] | None
    reason: str = ""


def _quote(text: str) -> str:
    text = " ".join(text.split())
    if len(text) > _MAX_QUOTED_CHARS:
        text = text[: _MAX_QUOTED_CHARS - 3] + "..."
    return repr(text)


def strip_reply_wrappers(text: str) -> str:
    """The reply without ``<think>...</think>`` blocks and without code-fence markers."""
    text = _THINK_BLOCK.sub(" ", text)
    # A stray closing tag (the opening one was in a previous turn or cut off) leaves its preamble.
    closing = text.lower().rfind("</think>")
    if closing >= 0:
        text = text[closing + len("</think>") :]
    return _FENCE.sub("\n", text)


def extract_json_object(text: str) -> dict[str, Any]:
    """The first balanced ``{...}`` object in ``text`` that decodes as JSON.

    The scan matches braces outside JSON strings (respecting backslash escapes), so braces inside a
    reason such as ``"the {red} door"`` do not end the object early. A balanced candidate that is not
    valid JSON is skipped and the scan goes on from the next ``{``.
    """
    if not isinstance(text, str):
        raise ReplyParseError(f"reply is not text but {type(text).__name__}")
    if len(text) > MAX_REPLY_CHARS:
        raise ReplyParseError(f"reply of {len(text)} characters is longer than {MAX_REPLY_CHARS}: {_quote(text)}")
    cleaned = strip_reply_wrappers(text)
    start = cleaned.find("{")
    saw_unbalanced = False
    last_decode_error = ""
    while start >= 0:
        end, depth = _matching_brace(cleaned, start)
        if end is None:
            saw_unbalanced = True
            break
        candidate = cleaned[start : end + 1]
        if depth > MAX_JSON_DEPTH:
            last_decode_error = f"objects nested {depth} deep (at most {MAX_JSON_DEPTH})"
            start = cleaned.find("{", end + 1)
            continue
        try:
            value = json.loads(candidate)
        except json.JSONDecodeError as exc:
            last_decode_error = f"{exc.msg} at char {exc.pos}"
        except (ValueError, RecursionError) as exc:  # e.g. an integer of more digits than int() takes
            last_decode_error = " ".join(str(exc).split())[:_MAX_QUOTED_CHARS]
        else:
            if isinstance(value, dict):
                return value
        start = cleaned.find("{", start + 1)
    if last_decode_error:
        raise ReplyParseError(f"no valid JSON object in reply ({last_decode_error}): {_quote(text)}")
    if saw_unbalanced:
        raise ReplyParseError(f"unbalanced braces (truncated JSON?) in reply: {_quote(text)}")
    raise ReplyParseError(f"no JSON object in reply: {_quote(text)}")


def _matching_brace(text: str, start: int) -> tuple[int | None, int]:
    """Index of the brace closing the one at ``start`` (None if the object never closes), and the
    deepest nesting of braces and brackets inside it."""
    depth = 0
    deepest = 0
    brackets = 0
    in_string = False
    escaped = False
    for index in range(start, len(text)):
        char = text[index]
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char == "{":
            depth += 1
            deepest = max(deepest, depth + brackets)
        elif char == "[":
            brackets += 1
            deepest = max(deepest, depth + brackets)
        elif char == "]":
            brackets = max(0, brackets - 1)
        elif char == "}":
            depth -= 1
            if depth == 0:
                return index, deepest
    return None, deepest


def _get_key(obj: Mapping[str, Any], *names: str) -> tuple[bool, Any]:
    """Look a key up case-insensitively (and ignoring spaces/underscores); first name found wins."""
    normalised = {str(k).replace("_", "").replace(" ", "").lower(): v for k, v in obj.items()}
    for name in names:
        key = name.replace("_", "").lower()
        if key in normalised:
            return True, normalised[key]
    return False, None


def _as_number(value: Any, what: str) -> int:
    """An option/view number written as an int, an integral float, ``"3"`` or ``"Option 3"``."""
    if isinstance(value, bool):
        raise ReplyParseError(f"{what} is a boolean ({value}), expected a number")
    if isinstance(value, int):
        if abs(value) >= 10**MAX_NUMBER_DIGITS:
            raise ReplyParseError(f"{what} has {len(str(abs(value)))} digits, not an option's number")
        return value
    if isinstance(value, float):
        if math.isfinite(value) and value == int(value):
            return int(value)
        raise ReplyParseError(f"{what} {value!r} is not a whole number")
    if isinstance(value, str):
        match = _OPTION_NUMBER.match(value)
        if match:
            if len(match.group(1).lstrip("+-")) > MAX_NUMBER_DIGITS:
                raise ReplyParseError(f"{what} has {len(match.group(1))} digits, not an option's number")
            return int(match.group(1))
        raise ReplyParseError(f"{what} {_quote(value)} is not a number")
    if isinstance(value, list) and len(value) == 1:
        return _as_number(value[0], what)
    raise ReplyParseError(f"{what} has type {type(value).__name__}, expected a number")


def _reason_text(obj: Mapping[str, Any]) -> str:
    found, reason = _get_key(obj, "Reason", "Reasoning", "Explanation", "Rationale")
    if not found or reason is None:
        return ""
    return reason if isinstance(reason, str) else json.dumps(reason, ensure_ascii=False)


def parse_choice_reply(text: str, num_options: int) -> ParsedChoice:
    """Parse ``{"Reason": ..., "Choice": k}`` with ``k`` in ``1..num_options``; returns 0-based."""
    if num_options < 1:
        raise ValueError(f"num_options must be at least 1, got {num_options}")
    obj = extract_json_object(text)
    found, value = _get_key(obj, "Choice", "Option", "Answer")
    if not found:
        raise ReplyParseError(f"JSON has no 'Choice' key (keys: {sorted(map(str, obj))})")
    number = _as_number(value, "Choice")
    if not 1 <= number <= num_options:
        raise ReplyParseError(f"Choice {number} is out of range; options are numbered 1 to {num_options}")
    return ParsedChoice(choice=number - 1, reason=_reason_text(obj))


def parse_yes_no_reply(text: str) -> tuple[bool, str]:
    """Parse ``{"Reason": ..., "Answer": "yes" | "no"}`` (or true/false); returns (answer, reason)."""
    obj = extract_json_object(text)
    found, value = _get_key(obj, "Answer", "Confirmed", "Visible")
    if not found:
        raise ReplyParseError(f"JSON has no 'Answer' key (keys: {sorted(map(str, obj))})")
    try:
        return _as_bool(value), _reason_text(obj)
    except ReplyParseError:
        raise ReplyParseError(f"Answer {_quote(str(value))} is not yes or no") from None


def _as_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)) and value in (0, 1):
        return bool(value)
    if isinstance(value, str):
        word = value.strip().lower()
        if word in ("true", "yes", "y", "1", "visible"):
            return True
        if word in ("false", "no", "n", "0", "none", "not visible"):
            return False
    raise ReplyParseError(f"Visible {value!r} is not true or false")


def parse_detection_reply(text: str, num_views: int, width: int, height: int) -> ParsedDetection:
    """Parse ``{"Visible": bool, "View": k, "Pixel": [u, v]}`` from a detector reply.

    ``k`` is in ``1..num_views`` (returned 0-based); ``(u, v)`` is a column and row inside a
    ``width`` x ``height`` view. ``View``/``Pixel`` are ignored when ``Visible`` is false.
    """
    if num_views < 1:
        raise ValueError(f"num_views must be at least 1, got {num_views}")
    obj = extract_json_object(text)
    found, visible_value = _get_key(obj, "Visible", "Found", "Detected")
    if not found:
        raise ReplyParseError(f"JSON has no 'Visible' key (keys: {sorted(map(str, obj))})")
    reason = _reason_text(obj)
    if not _as_bool(visible_value):
        return ParsedDetection(visible=False, view=None, pixel=None, reason=reason)
    found, view_value = _get_key(obj, "View", "Image", "Option")
    if not found:
        raise ReplyParseError("Visible is true but the JSON has no 'View' key")
    view = _as_number(view_value, "View")
    if not 1 <= view <= num_views:
        raise ReplyParseError(f"View {view} is out of range; views are numbered 1 to {num_views}")
    found, pixel_value = _get_key(obj, "Pixel", "Point", "Center", "Centre")
    if not found:
        raise ReplyParseError("Visible is true but the JSON has no 'Pixel' key")
    pixel = _as_pixel(pixel_value)
    u, v = pixel
    if not (0.0 <= u < width and 0.0 <= v < height):
        raise ReplyParseError(
            f"Pixel [{u:g}, {v:g}] is outside the {width}x{height} view (columns 0..{width - 1}, rows 0..{height - 1})"
        )
    return ParsedDetection(visible=True, view=view - 1, pixel=pixel, reason=reason)


def _as_pixel(value: Any) -> tuple[float, float]:
    if isinstance(value, Mapping):
        found_u, u = _get_key(value, "u", "x", "column", "col")
        found_v, v = _get_key(value, "v", "y", "row")
        if not (found_u and found_v):
            raise ReplyParseError(f"Pixel {value!r} has no u/v (or x/y) fields")
        value = [u, v]
    if isinstance(value, str):
        numbers = re.findall(r"[+-]?\d+(?:\.\d+)?", value)
        value = [float(n) for n in numbers]
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ReplyParseError(f"Pixel {value!r} is not a pair [u, v]")
    coords: list[float] = []
    for item in value:
        if isinstance(item, bool) or not isinstance(item, (int, float, str)):
            raise ReplyParseError(f"Pixel {value!r} is not a pair of numbers")
        try:
            number = float(item)
        except ValueError:
            raise ReplyParseError(f"Pixel {value!r} is not a pair of numbers") from None
        if not math.isfinite(number):
            raise ReplyParseError(f"Pixel {value!r} is not finite")
        coords.append(number)
    return coords[0], coords[1]
