"""Text that UTF-8 can carry: a lone surrogate becomes U+FFFD.

Python strings may hold lone surrogates (U+D800..U+DFFF on their own), and outside text brings
them in: `json.loads('"\\ud800"')` makes one from a model's answer, a scene, episode, study or
run file, and a command-line argument that is not UTF-8 arrives with some (surrogateescape).
UTF-8 cannot encode them, so the first encode of such a string raises UnicodeEncodeError:
viser's websocket sender died on one for every tab, and for every tab that connected after,
since the message stays in the server's buffer (the whole console stopped serving); a
recording line or a CSV row failed to be written. So text leaves for a wire or a file through
`utf8_safe` (the JSON-lines writer escapes them instead, losslessly: jsonl.dumps_line), and
text from a model is cleaned where it arrives (vlm/remote.py).
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from typing import Any

REPLACEMENT = "\ufffd"
_SURROGATE = re.compile("[\ud800-\udfff]")


def has_surrogates(text: str) -> bool:
    return not text.isascii() and _SURROGATE.search(text) is not None


def utf8_text(text: str) -> str:
    """`text` with every lone surrogate replaced by U+FFFD (the same object when it has none)."""
    return _SURROGATE.sub(REPLACEMENT, text) if has_surrogates(text) else text


def utf8_safe(value: Any) -> Any:
    """`value` with every string in it `utf8_text`, through dicts, lists, tuples and dataclass
    instances (a changed dataclass is copied with `dataclasses.replace`; one with nothing to
    change is returned as it is, as is everything else: numbers, bytes, arrays). Every message
    viser sends goes through it: nothing is copied unless something changes."""
    kind = type(value)
    if kind is str:
        return utf8_text(value)
    if kind in _LEAVES:
        return value
    if kind is dict:
        return _safe_dict(value)
    if kind is list or kind is tuple:
        items = None
        for index, item in enumerate(value):
            cleaned = utf8_safe(item)
            if items is None and cleaned is not item:
                items = list(value[:index])
            if items is not None:
                items.append(cleaned)
        return value if items is None else kind(items)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        changes = {}
        for field in dataclasses.fields(value):
            if not field.init:
                continue
            current = getattr(value, field.name)
            cleaned = utf8_safe(current)
            if cleaned is not current:
                changes[field.name] = cleaned
        return dataclasses.replace(value, **changes) if changes else value
    return value


# Exact types that hold no text: returned at once (most of a message's leaves).
_LEAVES = frozenset({int, float, bool, bytes, bytearray, type(None)})


def _safe_dict(value: dict) -> dict:
    out: dict | None = None  # made at the first key or value that changes
    for index, (key, item) in enumerate(value.items()):
        safe_key, safe_item = utf8_safe(key), utf8_safe(item)
        if out is None and (safe_key is not key or safe_item is not item):
            out = dict(itertools.islice(value.items(), index))
        if out is not None:
            out[safe_key] = safe_item
    return value if out is None else out
