"""Scene files: JSON -> `Scene` (parse, then validate) and back.

`load_scene` is the only way in: whether a scene comes from a bundled file, an upload or a
generator, it goes through the same checks (`validation.validate_scene`). Every problem raises
`SceneError(source, field, problem)`, whose message is one line such as
`scenes/flat.json: objects[3].size: expected 3 numbers, got 2`. The format is documented in
`scenes/README.md`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Mapping

from ..errors import SceneError
from .schema import Door, Material, ObjectInstance, Room, Scene, Wall
from .textures import TEXTURES  # noqa: F401  (re-exported: schema.Material names loader.TEXTURES)
from .categories import room_label

FORMAT_VERSION = 1
DEFAULT_WALL_MATERIAL = Material(color=(236, 232, 224), texture="plaster", texture_scale=1.0)
DEFAULT_WALL_THICKNESS = 0.1
DEFAULT_WALL_HEIGHT = 2.5
MAX_FILE_BYTES = 20_000_000  # the bundled scenes are ~20 KB; a bigger file is not a scene

_TOP_FIELDS = {"version", "name", "description", "rooms", "walls", "objects"}
_ROOM_FIELDS = {"id", "type", "name", "bounds", "floor"}
_WALL_FIELDS = {"start", "end", "thickness", "height", "material", "doors"}
_DOOR_FIELDS = {"offset", "width"}
_MATERIAL_FIELDS = {"color", "texture", "texture_scale"}
_OBJECT_FIELDS = {"id", "category", "room", "position", "yaw_deg", "size", "color", "description"}


def load_scene(source: str | Path | Mapping[str, Any]) -> Scene:
    """Read a scene from a JSON file path or an already-decoded dict, and validate it."""
    if isinstance(source, Mapping):
        name = source.get("name")
        label = name if isinstance(name, str) and name else "<scene>"
        data: Any = source
    else:
        label = str(source)
        data = _read_json(Path(source))
    scene = parse_scene(data, label)
    from .validation import validate_scene  # imports scipy: kept out of `vlmnav-app --help`

    validate_scene(scene)
    return scene


def loads_scene(text: str, source: str = "<upload>") -> Scene:
    """Parse and validate scene JSON text (an upload, say); `source` names it in messages."""
    scene = parse_scene(_decode_json(text, source), source)
    from .validation import validate_scene

    validate_scene(scene)
    return scene


def _read_json(path: Path) -> Any:
    try:
        # Checked before reading: a device (/dev/zero) or a huge file would never finish.
        if path.exists() and not path.is_dir() and not path.is_file():
            raise SceneError(str(path), "(file)", "not a regular file")
        if path.is_file() and path.stat().st_size > MAX_FILE_BYTES:
            raise SceneError(str(path), "(file)", f"larger than {MAX_FILE_BYTES // 1_000_000} MB (not a scene file)")
        raw = path.read_bytes()
    except FileNotFoundError:
        raise SceneError(str(path), "(file)", "no such file") from None
    except IsADirectoryError:
        raise SceneError(str(path), "(file)", "is a directory, not a scene file") from None
    except OSError as error:
        raise SceneError(str(path), "(file)", f"cannot be read ({error.strerror})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise SceneError(str(path), "(file)", "not a text file (expected UTF-8 JSON)") from None
    return _decode_json(text, str(path))


def _decode_json(text: str, source: str) -> Any:
    if not text.strip():
        raise SceneError(source, "(file)", "empty file (expected a JSON object)")
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        where = f"line {error.lineno} column {error.colno}"
        if error.pos >= len(text.rstrip()):
            raise SceneError(source, where, "file ends early (truncated?)") from None
        raise SceneError(source, where, f"not valid JSON: {error.msg}") from None
    except RecursionError:
        raise SceneError(source, "(file)", "not a scene: nested too deeply") from None
    except ValueError as error:  # an integer literal with thousands of digits
        raise SceneError(source, "(file)", f"not valid JSON: {str(error).split(':')[0]}") from None


# --- parsing: JSON values -> dataclasses, naming the JSON path of every problem ---------------


class _Fields:
    """Typed access to one JSON object's fields, raising SceneError with the field's path."""

    def __init__(self, source: str, path: str, value: Any, allowed: set[str]):
        self.source, self.path = source, path
        if not isinstance(value, dict):
            raise SceneError(source, path or "(document)", f"expected an object {{...}}, got {_kind(value)}")
        unknown = sorted(set(value) - allowed)
        if unknown:
            raise SceneError(source, self._at(unknown[0]), f"unknown field (known: {', '.join(sorted(allowed))})")
        self.value = value

    def _at(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str, problem: str) -> SceneError:
        return SceneError(self.source, self._at(key), problem)

    def has(self, key: str) -> bool:
        return key in self.value and self.value[key] is not None

    def raw(self, key: str, default: Any = ...) -> Any:
        if key not in self.value:
            if default is ...:
                raise self.error(key, "missing")
            return default
        return self.value[key]

    def string(self, key: str, default: Any = ..., allow_empty: bool = False) -> str:
        value = self.raw(key, default)
        if value is default and default is not ...:
            return value
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {_kind(value)}")
        if not allow_empty and not value.strip():
            raise self.error(key, "must not be empty")
        return value

    def number(self, key: str, default: Any = ..., positive: bool = False) -> float:
        value = self.raw(key, default)
        if value is default and default is not ...:
            return value
        return _number(self.error, key, value, positive)

    def numbers(self, key: str, count: int, positive: bool = False) -> tuple[float, ...]:
        value = self.raw(key)
        if not isinstance(value, list):
            raise self.error(key, f"expected a list of {count} numbers, got {_kind(value)}")
        if len(value) != count:
            raise self.error(key, f"expected {count} numbers, got {len(value)}")
        return tuple(_number(self.error, f"{key}[{i}]", v, positive) for i, v in enumerate(value))

    def color(self, key: str) -> tuple[int, int, int]:
        value = self.raw(key)
        if not (isinstance(value, list) and len(value) == 3):
            raise self.error(key, f"expected [r, g, b] with values 0..255, got {_short(value)}")
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 255:
                raise self.error(f"{key}[{i}]", f"expected an integer 0..255, got {_short(v)}")
        return (value[0], value[1], value[2])

    def items(self, key: str, default: Any = ...) -> list[Any]:
        value = self.raw(key, default)
        if value is default and default is not ...:
            return value
        if not isinstance(value, list):
            raise self.error(key, f"expected a list, got {_kind(value)}")
        return value


def _number(error, key: str, value: Any, positive: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise error(key, f"expected a number, got {_short(value)}")
    if positive and value <= 0:
        raise error(key, f"must be greater than 0, got {value}")
    return float(value)


def _kind(value: Any) -> str:
    names = {dict: "an object", list: "a list", str: "a string", bool: "true/false", type(None): "null"}
    for kind, name in names.items():
        if isinstance(value, kind):
            return name
    return "a number" if isinstance(value, (int, float)) else type(value).__name__


def _short(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, float) or math.isfinite(value) else str(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _material(source: str, path: str, value: Any) -> Material:
    fields = _Fields(source, path, value, _MATERIAL_FIELDS)
    texture = fields.raw("texture", None)
    if texture is not None and (not isinstance(texture, str) or texture not in TEXTURES):
        raise fields.error("texture", f"unknown texture {_short(texture)}; known: {', '.join(TEXTURES)} or null")
    return Material(
        color=fields.color("color"),
        texture=texture,
        texture_scale=fields.number("texture_scale", 1.0, positive=True),
    )


def _room(source: str, path: str, value: Any) -> Room:
    fields = _Fields(source, path, value, _ROOM_FIELDS)
    room_type = fields.string("type")
    return Room(
        id=fields.string("id"),
        type=room_type,
        bounds=fields.numbers("bounds", 4),  # type: ignore[arg-type]
        floor=_material(source, f"{path}.floor", fields.raw("floor")),
        name=fields.string("name", room_label(room_type)),
    )


def _wall(source: str, path: str, value: Any) -> Wall:
    fields = _Fields(source, path, value, _WALL_FIELDS)
    doors = []
    for i, item in enumerate(fields.items("doors", [])):
        door = _Fields(source, f"{path}.doors[{i}]", item, _DOOR_FIELDS)
        doors.append(Door(offset=door.number("offset"), width=door.number("width", positive=True)))
    material = fields.raw("material", None)
    return Wall(
        start=fields.numbers("start", 2),  # type: ignore[arg-type]
        end=fields.numbers("end", 2),  # type: ignore[arg-type]
        material=DEFAULT_WALL_MATERIAL if material is None else _material(source, f"{path}.material", material),
        thickness=fields.number("thickness", DEFAULT_WALL_THICKNESS, positive=True),
        height=fields.number("height", DEFAULT_WALL_HEIGHT, positive=True),
        doors=tuple(doors),
    )


def _object(source: str, path: str, value: Any) -> ObjectInstance:
    fields = _Fields(source, path, value, _OBJECT_FIELDS)
    return ObjectInstance(
        id=fields.string("id"),
        category=fields.string("category"),
        room=fields.string("room"),
        position=fields.numbers("position", 2),  # type: ignore[arg-type]
        yaw_deg=fields.number("yaw_deg", 0.0),
        size=fields.numbers("size", 3, positive=True),  # type: ignore[arg-type]
        color=fields.color("color"),
        description=fields.string("description"),
    )


def parse_scene(data: Any, source: str = "<scene>") -> Scene:
    """Decoded JSON -> Scene, checking types and required fields only (no geometry)."""
    top = _Fields(source, "", data, _TOP_FIELDS)
    version = top.raw("version", FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise top.error("version", f"unsupported format version {_short(version)} (this program reads {FORMAT_VERSION})")
    default_name = Path(source).stem if source.endswith(".json") else "scene"
    sections = {key: top.items(key) for key in ("rooms", "walls", "objects")}
    if not sections["rooms"]:
        raise top.error("rooms", "a scene needs at least one room")
    return Scene(
        name=top.string("name", default_name),
        description=top.string("description", "", allow_empty=True),
        version=FORMAT_VERSION,
        rooms=tuple(_room(source, f"rooms[{i}]", v) for i, v in enumerate(sections["rooms"])),
        walls=tuple(_wall(source, f"walls[{i}]", v) for i, v in enumerate(sections["walls"])),
        objects=tuple(_object(source, f"objects[{i}]", v) for i, v in enumerate(sections["objects"])),
        source=source,
    )


# --- writing ----------------------------------------------------------------------------------


def _round(value: float) -> float | int:
    rounded = round(float(value), 4)
    return int(rounded) if rounded == int(rounded) else rounded


def _material_dict(material: Material) -> dict[str, Any]:
    out: dict[str, Any] = {"color": list(material.color)}
    if material.texture is not None:
        out["texture"] = material.texture
        out["texture_scale"] = _round(material.texture_scale)
    return out


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """Scene -> the JSON-ready dict `load_scene` reads back to an equal Scene."""
    return {
        "version": scene.version,
        "name": scene.name,
        "description": scene.description,
        "rooms": [
            {
                "id": room.id,
                "type": room.type,
                "name": room.name,
                "bounds": [_round(v) for v in room.bounds],
                "floor": _material_dict(room.floor),
            }
            for room in scene.rooms
        ],
        "walls": [
            {
                "start": [_round(v) for v in wall.start],
                "end": [_round(v) for v in wall.end],
                "thickness": _round(wall.thickness),
                "height": _round(wall.height),
                "material": _material_dict(wall.material),
                "doors": [{"offset": _round(d.offset), "width": _round(d.width)} for d in wall.doors],
            }
            for wall in scene.walls
        ],
        "objects": [
            {
                "id": obj.id,
                "category": obj.category,
                "room": obj.room,
                "position": [_round(v) for v in obj.position],
                "yaw_deg": _round(obj.yaw_deg),
                "size": [_round(v) for v in obj.size],
                "color": list(obj.color),
                "description": obj.description,
            }
            for obj in scene.objects
        ],
        **({"mesh": {"digest": scene.mesh.digest}} if scene.mesh is not None else {}),
    }


def dumps_scene(data: Scene | Mapping[str, Any]) -> str:
    """Deterministic JSON text: same scene -> same bytes. Short lists stay on one line."""
    if isinstance(data, Scene):
        data = scene_to_dict(data)
    text = json.dumps(data, indent=2, ensure_ascii=False)
    return _inline_number_lists(text) + "\n"


def _inline_number_lists(text: str) -> str:
    """Put lists of numbers ([x, y], [r, g, b]) on one line, which keeps files readable."""
    import re

    pattern = re.compile(r"\[\s*(-?[\d.eE+-]+(?:,\s*-?[\d.eE+-]+)*)\s*\]")
    return pattern.sub(lambda m: "[" + ", ".join(v.strip() for v in m.group(1).split(",")) + "]", text)


def save_scene(data: Scene | Mapping[str, Any], path: str | Path) -> Path:
    path = Path(path)
    path.write_text(dumps_scene(data), encoding="utf-8")
    return path
