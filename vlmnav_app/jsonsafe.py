"""The one JSON sanitiser: what strict JSON (allow_nan=False) can hold."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import PurePath
from typing import Any

import numpy as np


# Exactly these types (not subclasses such as numpy's str_) are JSON as they are.
_PLAIN = frozenset({str, int, bool, type(None)})


def json_safe(value: Any) -> Any:
    """inf/nan -> None, numpy -> Python, tuples -> lists, paths -> str, keys -> str, dataclass
    instances -> dicts of their fields (recursively). For a dataclass, the same as
    `json_safe(dataclasses.asdict(value))` in one walk: asdict deep-copies every field first
    (a step's record: 0.7 against 0.3 ms)."""
    kind = type(value)
    if kind in _PLAIN:  # most of a line's values: done before the checks below
        return value
    # the plain containers and floats by their exact type (the ABC check of Mapping is slow)
    if kind is float:
        return value if math.isfinite(value) else None
    if kind is dict:
        return {(k if type(k) is str else str(k)): json_safe(v) for k, v in value.items()}
    if kind is list or kind is tuple:
        return [json_safe(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, np.generic):
        return json_safe(value.item())
    if isinstance(value, PurePath):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {field.name: json_safe(getattr(value, field.name)) for field in dataclasses.fields(value)}
    return value
