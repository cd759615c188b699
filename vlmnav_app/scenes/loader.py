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
from typing import Annotated, Any, Mapping

import msgspec
from msgspec import UNSET, Meta, Struct, UnsetType
from msgspec.inspect import FloatType, IntType, ListType, LiteralType, StrType, TupleType, UnionType

from ..errors import SceneError
from ..file_schema import MISSING, UNKNOWN, key_type, locate, table_of
from .schema import Door, Material, ObjectInstance, Room, Scene, Wall
from .textures import TEXTURES, Texture  # TEXTURES re-exported: schema.Material names loader.TEXTURES
from .categories import room_label

FORMAT_VERSION = 1
DEFAULT_WALL_MATERIAL = Material(color=(236, 232, 224), texture="plaster", texture_scale=1.0)
DEFAULT_WALL_THICKNESS = 0.1
DEFAULT_WALL_HEIGHT = 2.5
MAX_FILE_BYTES = 20_000_000  # the bundled scenes are ~20 KB; a bigger file is not a scene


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
# What is checked where. The file's shape is a schema, the msgspec structs below, decoded in one
# strict `msgspec.convert` (no "5" for 5, no true for 1; an int is taken as a float): types,
# unknown and missing fields, non-blank strings, positive numbers, the lengths of number lists,
# RGB colours 0..255, known textures, at least one room. Its error is said in this file's words
# from `file_schema.locate`. Code checks the version (before the schema: a later version's new
# fields are not named as unknown ones), finite numbers, and fills in the defaults that depend
# on other values (a room's name, the scene's name); `validation.py` checks the geometry.

NonBlank = Annotated[str, Meta(pattern=r"\S")]  # re's \s is the whitespace str.strip() strips
Positive = Annotated[float, Meta(gt=0)]
Byte = Annotated[int, Meta(ge=0, le=255)]
Color = tuple[Byte, Byte, Byte]
Point = tuple[float, float]


class MaterialTable(Struct, forbid_unknown_fields=True, kw_only=True):
    color: Color
    texture: Texture | None = None  # null: no texture
    texture_scale: Positive = 1.0


class RoomTable(Struct, forbid_unknown_fields=True, kw_only=True):
    id: NonBlank
    type: NonBlank  # one of ROOM_TYPES: validation says which
    name: NonBlank | UnsetType = UNSET  # UNSET: the room type's label
    bounds: tuple[float, float, float, float]
    floor: MaterialTable


class DoorTable(Struct, forbid_unknown_fields=True, kw_only=True):
    offset: float
    width: Positive


class WallTable(Struct, forbid_unknown_fields=True, kw_only=True):
    start: Point
    end: Point
    thickness: Positive = DEFAULT_WALL_THICKNESS
    height: Positive = DEFAULT_WALL_HEIGHT
    material: MaterialTable | None = None  # null or left out: DEFAULT_WALL_MATERIAL
    doors: list[DoorTable] = []


class ObjectTable(Struct, forbid_unknown_fields=True, kw_only=True):
    id: NonBlank
    category: NonBlank  # a known category: validation says which
    room: NonBlank
    position: Point
    yaw_deg: float = 0.0
    size: tuple[Positive, Positive, Positive]
    color: Color
    description: NonBlank


class SceneFile(Struct, forbid_unknown_fields=True, kw_only=True):
    version: int = FORMAT_VERSION  # checked by code before the schema
    name: NonBlank | UnsetType = UNSET  # UNSET: the file's stem, or "scene"
    description: str = ""
    rooms: Annotated[list[RoomTable], Meta(min_length=1)]
    walls: list[WallTable]
    objects: list[ObjectTable]


def parse_scene(data: Any, source: str = "<scene>") -> Scene:
    """Decoded JSON -> Scene, checking types and required fields only (no geometry)."""
    if isinstance(data, Mapping):
        version = data.get("version", FORMAT_VERSION)
        if not isinstance(version, int) or isinstance(version, bool) or version != FORMAT_VERSION:
            raise SceneError(source, "version",
                             f"unsupported format version {_short(version)} (this program reads {FORMAT_VERSION})")
    try:
        file = msgspec.convert(data, SceneFile)
    except msgspec.ValidationError as error:
        raise _schema_error(source, error, data) from None
    _check_finite(source, file, "")
    default_name = Path(source).stem if source.endswith(".json") else "scene"
    return Scene(
        name=default_name if file.name is UNSET else file.name,
        description=file.description,
        version=FORMAT_VERSION,
        rooms=tuple(_room(room) for room in file.rooms),
        walls=tuple(_wall(wall) for wall in file.walls),
        objects=tuple(_object(obj) for obj in file.objects),
        source=source,
    )


def _material(table: MaterialTable) -> Material:
    return Material(color=table.color, texture=table.texture, texture_scale=table.texture_scale)


def _room(table: RoomTable) -> Room:
    name = room_label(table.type) if table.name is UNSET else table.name
    return Room(id=table.id, type=table.type, bounds=table.bounds, floor=_material(table.floor), name=name)


def _wall(table: WallTable) -> Wall:
    return Wall(
        start=table.start,
        end=table.end,
        material=DEFAULT_WALL_MATERIAL if table.material is None else _material(table.material),
        thickness=table.thickness,
        height=table.height,
        doors=tuple(Door(offset=door.offset, width=door.width) for door in table.doors),
    )


def _object(table: ObjectTable) -> ObjectInstance:
    return ObjectInstance(id=table.id, category=table.category, room=table.room, position=table.position,
                          yaw_deg=table.yaw_deg, size=table.size, color=table.color, description=table.description)


def _check_finite(source: str, value: Any, path: str) -> None:
    """No NaN or Infinity: json.loads reads them (and 1e400 as Infinity); a scene has no use for them."""
    if isinstance(value, float):
        if not math.isfinite(value):
            raise SceneError(source, path, f"expected a number, got {value}")
    elif isinstance(value, Struct):
        for name in value.__struct_fields__:
            _check_finite(source, getattr(value, name), f"{path}.{name}" if path else name)
    elif isinstance(value, (list, tuple)):
        for index, item in enumerate(value):
            _check_finite(source, item, f"{path}[{index}]")


def _schema_error(source: str, error: msgspec.ValidationError, data: Any) -> SceneError:
    """msgspec's error in this file's words: `objects[3].size: expected 3 numbers, got 2`."""
    at = locate(error, SceneFile)
    if at.text.startswith(MISSING):
        return SceneError(source, at.dotted, "missing")
    value = at.value_in(data)
    if at.text.startswith(UNKNOWN) or (at.key is None and isinstance(value, Mapping)):  # or a key not a string
        known = sorted(field.name for field in at.table.fields)
        unknown = sorted(set(map(str, value)) - set(known))  # the first, sorted, as the reader always named it
        field = ".".join(filter(None, [at.dotted, unknown[0] if unknown else at.text[len(UNKNOWN):-1]]))
        return SceneError(source, field, f"unknown field (known: {', '.join(known)})")
    if at.key is None:  # the table itself (the document, or one of a list's tables)
        return SceneError(source, at.dotted or "(document)", f"expected an object {{...}}, got {_kind(value)}")
    info = key_type(at.table, at.key)[0]
    if isinstance(at.path[-1], int) and isinstance(info, TupleType):  # one number of a fixed-length list
        info = info.item_types[at.path[-1]]
    return SceneError(source, at.dotted, _problem(info, value, at.text))


def _problem(info: Any, value: Any, text: str) -> str:
    """What is wrong with `value` where the schema wants `info` (msgspec's `text` says which check)."""
    if table_of(info) is not None:
        return f"expected an object {{...}}, got {_kind(value)}"
    if isinstance(info, ListType):
        if isinstance(value, (list, tuple)):  # only rooms has a minimum length
            return "a scene needs at least one room"
        return f"expected a list, got {_kind(value)}"
    if isinstance(info, TupleType) and isinstance(info.item_types[0], IntType):
        return f"expected [r, g, b] with values 0..255, got {_short(value)}"
    if isinstance(info, TupleType):
        count = len(info.item_types)
        if not isinstance(value, (list, tuple)):
            return f"expected a list of {count} numbers, got {_kind(value)}"
        return f"expected {count} numbers, got {len(value)}"
    if isinstance(info, IntType):
        return f"expected an integer 0..255, got {_short(value)}"
    if isinstance(info, FloatType):
        if info.gt is not None and _is_finite(value):  # else NaN, or an int too large for a float
            return f"must be greater than 0, got {value}"
        return f"expected a number, got {_short(value)}"
    if isinstance(info, StrType):
        return "must not be empty" if isinstance(value, str) else f"expected a string, got {_kind(value)}"
    if isinstance(info, (LiteralType, UnionType)):  # the texture: a known one, or null
        return f"unknown texture {_short(value)}; known: {', '.join(TEXTURES)} or null"
    return f"unexpected value {_short(value)} ({text})"


def _is_finite(value: Any) -> bool:
    try:
        return not isinstance(value, bool) and math.isfinite(value)
    except (TypeError, OverflowError):  # not a number, or an int beyond any float
        return False


def _kind(value: Any) -> str:
    names = {dict: "an object", list: "a list", str: "a string", bool: "true/false", type(None): "null"}
    for kind, name in names.items():
        if isinstance(value, kind):
            return name
    return "a number" if isinstance(value, (int, float)) else type(value).__name__


def _short(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, float) or math.isfinite(value) else str(value)
    return text if len(text) <= 40 else text[:37] + "..."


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
