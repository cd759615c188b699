"""json_safe's fast paths for plain dicts, lists, tuples and floats give what the general walk gives."""

import dataclasses
import math
from collections import OrderedDict
from pathlib import Path

import numpy as np

from vlmnav_app.jsonsafe import json_safe


def general_walk(value):
    """json_safe as it was before its fast paths: the general checks only."""
    if type(value) in {str, int, bool, type(None)}:
        return value
    if isinstance(value, dict) or isinstance(value, OrderedDict):
        return {str(k): general_walk(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [general_walk(v) for v in value]
    if isinstance(value, np.ndarray):
        return general_walk(value.tolist())
    if isinstance(value, np.generic):
        return general_walk(value.item())
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: general_walk(getattr(value, f.name)) for f in dataclasses.fields(value)}
    return value


@dataclasses.dataclass
class Point:
    x: float
    tags: tuple


def test_fast_paths_give_what_the_general_walk_gives():
    value = {
        "a": [1.5, float("inf"), -float("inf"), float("nan"), 0.0, -0.0, 1e308, True, None, "s"],
        3: (np.float64("nan"), np.float32(2.5), np.int64(7), np.bool_(True), np.str_("x")),
        2.5: {"nested": OrderedDict([(1, Point(float("nan"), (1, 2.0)))])},
        None: np.array([[1.0, np.inf], [np.nan, 3.0]]),
        "path": Path("/tmp/x"),
        "empty": [[], {}, ()],
    }
    got = json_safe(value)
    assert repr(got) == repr(general_walk(value))
    assert got["None"] == [[1.0, None], [None, 3.0]] and got["3"][0] is None and got["2.5"]["nested"]["1"]["x"] is None
    assert all(type(k) is str for k in got)
