"""Parsing model answers: the action number, the stop answer, PIVOT's labels.

Accepted: a dict anywhere in the text - JSON or a Python literal, single or double quotes, in a
code fence or not, with any text before or after - and, when no dict holds the key, a plain
"Action: 3" / "action = 3". The LAST well-formed answer wins (models often restate options
before answering). Anything else is `ParseResult(valid=False, reason=...)`, never an exception.

Bounded work: only the last `MAX_CHARS` characters are read, and every pattern is a single
bounded character class (no nested quantifiers), so a 100 KB answer of garbage costs a few
milliseconds. Digits are ASCII only: int() would accept other scripts' digits.
"""

from __future__ import annotations

import ast
import json
import re
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

MAX_CHARS = 200_000
MAX_DICT_CHARS = 4_000
_FRAGMENT = re.compile(r"\{[^{}]{0,%d}\}" % MAX_DICT_CHARS)
_LIST = re.compile(r"\[[^\[\]{}]{0,400}\]")
_INT_TEXT = re.compile(r"[-+]?[0-9]{1,9}(?:\.0*)?")
_APOSTROPHE = re.compile(r"(?<=[A-Za-z])'(?=[A-Za-z])")
_QUOTES = "\"'`"


def _key_value(key: str, value: str) -> re.Pattern:
    # `key` (maybe quoted / in **bold**), then ':' or '=', then the value (maybe quoted).
    return re.compile(
        r"(?<![A-Za-z_])%s[\s\"'`*_]{0,6}[:=][\s\"'`*_]{0,6}(%s)" % (key, value), re.IGNORECASE
    )


# Not the start of a longer number, a decimal, an exponent (1e309) or a hex/octal/binary literal
# (0x10): reading "1" out of "1e309" would turn an out-of-range answer into a valid action.
_INTEGER = r"[-+]?[0-9]{1,9}(?![0-9]|\.[0-9]|[eE][-+]?[0-9]|[xXoObB][0-9a-fA-F])"
_ACTION_KV = _key_value("action", _INTEGER)
_DONE_KV = _key_value("done", _INTEGER + r"|(?:yes|no|true|false)\b")
_TRUE_WORDS = {"1", "yes", "true", "y"}
_FALSE_WORDS = {"0", "no", "false", "n"}


# Why an answer is invalid (`ParseResult.kind`), one word per case so that records can count them.
# CALL_FAILED: the call itself failed (its record's error_kind says how); the agent sets it.
EMPTY, NO_ANSWER, OUT_OF_RANGE, CALL_FAILED = "empty", "no_answer", "out_of_range", "call_failed"


@dataclass(frozen=True)
class ParseResult:
    """value: int (action), bool (stop) or tuple of ints (labels); None when invalid.
    source: "dict", "key-value" or "list"; fragment: the text the value came from (<= 200 chars).
    kind (invalid results): EMPTY, NO_ANSWER (nothing well-formed found), OUT_OF_RANGE or CALL_FAILED."""

    valid: bool
    value: Any = None
    reason: str = ""
    source: str = ""
    fragment: str = ""
    kind: str = ""

    def to_json(self) -> dict:
        value = list(self.value) if isinstance(self.value, tuple) else self.value
        data = {"valid": self.valid, "value": value, "reason": self.reason, "source": self.source, "fragment": self.fragment}
        if self.kind:
            data["kind"] = self.kind
        return data


def _invalid(reason: str, kind: str) -> ParseResult:
    return ParseResult(valid=False, reason=reason, kind=kind)


def _tail(text: str | None) -> str:
    if not text:
        return ""
    return text[-MAX_CHARS:]


def dict_fragments(text: str) -> list[str]:
    """Every innermost {...} of bounded length, in order of appearance."""
    return [match.group(0) for match in _FRAGMENT.finditer(text)]


def literal_dict(fragment: str) -> dict | None:
    """A {...} fragment as a dict (keys lower-cased), via JSON, then a Python literal."""
    attempts = (
        lambda: json.loads(fragment),
        lambda: ast.literal_eval(fragment),
        lambda: ast.literal_eval(_APOSTROPHE.sub("\\'", fragment)),
    )
    for attempt in attempts:
        try:
            value = attempt()
        except Exception:  # any malformed literal: try the next way
            continue
        if isinstance(value, dict):
            return {str(k).strip().lower(): v for k, v in value.items()}
    return None


def as_int(value: Any) -> int | None:
    """3, 3.0, "3", " '3' " -> 3; bools, other floats and other text -> None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return int(value) if value.is_integer() else None
    if isinstance(value, str):
        text = value.strip().strip(_QUOTES).strip()
        if _INT_TEXT.fullmatch(text):
            return int(float(text))
    return None


def as_bool(value: Any) -> bool | None:
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)) and value in (0, 1):
        return bool(value)
    if isinstance(value, str):
        word = value.strip().strip(_QUOTES).strip().lower()
        if word in _TRUE_WORDS:
            return True
        if word in _FALSE_WORDS:
            return False
    return None


def _short(fragment: str) -> str:
    return fragment if len(fragment) <= 200 else fragment[:197] + "..."


def _last_keyed(text: str, key: str, convert, pattern: re.Pattern) -> tuple[Any, str, str] | None:
    """The last well-formed value for `key`: (value, source, fragment), or None."""
    for fragment in reversed(dict_fragments(text)):
        parsed = literal_dict(fragment)
        if parsed is not None and key in parsed:
            value = convert(parsed[key])
            if value is not None:
                return value, "dict", fragment
        for match in reversed(list(pattern.finditer(fragment))):
            value = convert(match.group(1))
            if value is not None:
                return value, "dict", fragment
    for match in reversed(list(pattern.finditer(text))):
        value = convert(match.group(1))
        if value is not None:
            return value, "key-value", match.group(0)
    return None


def parse_action(text: str | None, valid: Sequence[int] | None = None) -> ParseResult:
    """The action number; invalid when missing or not among `valid` (when given)."""
    body = _tail(text)
    if not body.strip():
        return _invalid("empty answer", EMPTY)
    found = _last_keyed(body, "action", as_int, _ACTION_KV)
    if found is None:
        return _invalid("no {'action': <number>} in the answer", NO_ANSWER)
    number, source, fragment = found
    if valid is not None and number not in valid:
        allowed = ", ".join(str(n) for n in sorted(valid))
        reason = f"action {number} is not one of the valid actions ({allowed})"
        return ParseResult(False, number, reason, source, _short(fragment), OUT_OF_RANGE)
    return ParseResult(True, number, "", source, _short(fragment))


def parse_stop(text: str | None) -> ParseResult:
    """The stop answer: {'done': 1|0|yes|no|true|false}."""
    body = _tail(text)
    if not body.strip():
        return _invalid("empty answer", EMPTY)
    found = _last_keyed(body, "done", as_bool, _DONE_KV)
    if found is None:
        return _invalid("no {'done': <1 or 0>} in the answer", NO_ANSWER)
    value, source, fragment = found
    return ParseResult(True, value, "", source, _short(fragment))


LABEL_KEYS = ("points", "labels", "point", "label", "answer", "actions", "action")


def _int_list(value: Any) -> list[int] | None:
    if isinstance(value, (list, tuple)):
        numbers = [as_int(v) for v in value]
        return [n for n in numbers if n is not None] if any(n is not None for n in numbers) else None
    single = as_int(value)
    return [single] if single is not None else None


def parse_labels(text: str | None, valid: Iterable[int], k: int | None = None) -> ParseResult:
    """PIVOT's answer: a list of labels ({'points': [3, 1]}, or a bare [3, 1]). Keeps the valid
    ones, in order, without repeats, at most k; invalid when none is valid."""
    body = _tail(text)
    if not body.strip():
        return _invalid("empty answer", EMPTY)
    allowed = set(valid)
    found: tuple[list[int], str, str] | None = None
    for fragment in reversed(dict_fragments(body)):
        parsed = literal_dict(fragment)
        if parsed is None:
            continue
        for key in LABEL_KEYS:
            if key in parsed and (numbers := _int_list(parsed[key])) is not None:
                found = (numbers, "dict", fragment)
                break
        if found:
            break
    if found is None:
        for match in reversed(list(_LIST.finditer(body))):
            try:
                numbers = _int_list(ast.literal_eval(match.group(0)))
            except Exception:
                numbers = None
            if numbers:
                found = (numbers, "list", match.group(0))
                break
    if found is None:
        return _invalid("no list of labels in the answer", NO_ANSWER)
    numbers, source, fragment = found
    kept: list[int] = []
    for n in numbers:
        if n in allowed and n not in kept:
            kept.append(n)
    dropped = [n for n in numbers if n not in allowed]
    if k is not None:
        kept = kept[:k]
    if not kept:
        return ParseResult(False, tuple(numbers), f"no valid label among {numbers}", source, _short(fragment), OUT_OF_RANGE)
    reason = f"ignored invalid labels {dropped}" if dropped else ""
    return ParseResult(True, tuple(kept), reason, source, _short(fragment))
