"""This project's annotation of a plain mesh (a home made in Blender): `NAME.annotation.json`.

    {"version": 1,
     "up": "y",                                   # optional: the mesh's up axis (else detected)
     "objects": [
       {"id": "sofa_1", "category": "couch",      # any word: mapped through the goal synonyms
        "description": "a grey corner sofa ...",  # optional (else written from the annotations)
        "room": "living room",                    # optional: objects with the same room share one
        "center": [x, y, z], "size": [w, d, h], "yaw_deg": 30}]}

Boxes are in the simulator's frame: metres, z up from the floor (z = 0 is the floor the agent
stands on), x and y as the mesh shows them after its up axis is applied (for a glTF exported
from Blender with "+Y up": Blender's own x and y). `size` is along the box's local x, local y
and z; `yaw_deg` turns local x from +x towards +y. The triangles whose centroids lie inside an
object's box (2 cm of slack) are that object's: its instance id, collisions and success region.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import SceneError
from ..primitive import triple
from .axis import UP_CHOICES
from .boxes import OrientedBox

BOX_SLACK_M = 0.02
MAX_ANNOTATION_BYTES = 5_000_000


@dataclass(frozen=True)
class AnnotatedObject:
    id: str
    raw_category: str
    box: OrientedBox
    description: str = ""
    room: str = ""


@dataclass(frozen=True)
class Annotation:
    up: str | None
    objects: tuple[AnnotatedObject, ...]


def read_annotation(path: Path, max_objects: int) -> Annotation:
    source = str(path)
    if path.stat().st_size > MAX_ANNOTATION_BYTES:
        raise SceneError(source, "file", f"over {MAX_ANNOTATION_BYTES} bytes")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise SceneError(source, "file", f"not JSON ({error})") from None
    if not isinstance(data, dict):
        raise SceneError(source, "file", "the top level is not an object")
    up = data.get("up")
    if up is not None and up not in UP_CHOICES:
        raise SceneError(source, "up", f"{up!r}; choose one of {', '.join(UP_CHOICES)}")
    items = data.get("objects", [])
    if not isinstance(items, list):
        raise SceneError(source, "objects", "not a list")
    if len(items) > max_objects:
        raise SceneError(source, "objects", f"{len(items)}; at most {max_objects}")
    objects, seen = [], set()
    for index, item in enumerate(items):
        obj = _object(item, f"objects[{index}]", source)
        if obj.id in seen:
            raise SceneError(source, f"objects[{index}].id", f"{obj.id!r} appears twice")
        seen.add(obj.id)
        objects.append(obj)
    return Annotation(up, tuple(objects))


def _object(item: Any, where: str, source: str) -> AnnotatedObject:
    if not isinstance(item, dict):
        raise SceneError(source, where, "not an object")
    text = {key: item.get(key, "") for key in ("id", "category", "description", "room")}
    for key, value in text.items():
        if not isinstance(value, str):
            raise SceneError(source, f"{where}.{key}", "not text")
    if not re.fullmatch(r"[A-Za-z0-9_.-]{1,64}", text["id"]):
        raise SceneError(source, f"{where}.id", "1-64 letters, digits, '_', '-' or '.'")
    if not text["category"].strip():
        raise SceneError(source, f"{where}.category", "empty")
    center = _numbers(item.get("center"), 3, f"{where}.center", source)
    size = _numbers(item.get("size"), 3, f"{where}.size", source)
    if min(size) <= 0:
        raise SceneError(source, f"{where}.size", "every side must be positive")
    yaw = _numbers([item.get("yaw_deg", 0.0)], 1, f"{where}.yaw_deg", source)[0]
    box = OrientedBox(triple(center), triple(size), math.radians(yaw))
    return AnnotatedObject(text["id"], " ".join(text["category"].split())[:80], box,
                           " ".join(text["description"].split())[:500], " ".join(text["room"].split())[:80])


def _numbers(value: Any, count: int, where: str, source: str) -> list[float]:
    if not isinstance(value, list) or len(value) != count or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value
    ):
        raise SceneError(source, where, f"expected {count} finite numbers")
    return [float(v) for v in value]


def faces_in_box(centroids: np.ndarray, box: OrientedBox) -> np.ndarray:
    return np.nonzero(box.contains(centroids, BOX_SLACK_M))[0]
