"""Loading, round trips, and one clear line for every kind of bad scene file."""

from __future__ import annotations

import json
import math

import pytest

from vlmnav_app.errors import SceneError
from vlmnav_app.scenes.catalog import list_scenes, scene_path
from vlmnav_app.scenes.categories import room_label
from vlmnav_app.scenes.generate import GeneratorSettings, generate_scene_dict
from vlmnav_app.scenes.loader import DEFAULT_WALL_MATERIAL, dumps_scene, load_scene, loads_scene, parse_scene, scene_to_dict

from tests.conftest import REPO, delete_at, run_cli, set_at

from .helpers import mutated, two_rooms


def test_the_small_scene_is_valid():
    scene = load_scene(two_rooms())
    assert [room.id for room in scene.rooms] == ["living", "bedroom"]
    assert scene.objects[0].size == (2.0, 0.9, 0.85)


@pytest.mark.parametrize("name", list_scenes())
def test_round_trip_dict_scene_dict(name):
    scene = load_scene(scene_path(name))
    data = scene_to_dict(scene)
    again = load_scene(data)
    assert again == scene
    assert scene_to_dict(again) == data
    assert loads_scene(dumps_scene(scene)) == scene  # and through JSON text


def test_bundled_files_are_written_as_dumps_scene_writes_them():
    # Hand edits keep the canonical layout, so a regenerated file diffs cleanly.
    for name in list_scenes():
        path = scene_path(name)
        assert dumps_scene(json.loads(path.read_text())) == path.read_text(), name


SCENE_FILES = [scene_path(name) for name in list_scenes()] + sorted((REPO / "scenes" / "generalisation").glob("*.json"))


def _number_types(scene) -> set[tuple[str, type]]:
    """What the reader made of each number: floats where metres are, ints in colours."""
    found = set()
    for room in scene.rooms:
        found |= {("metres", type(v)) for v in (*room.bounds, room.floor.texture_scale)}
        found |= {("colour", type(v)) for v in room.floor.color}
    for wall in scene.walls:
        found |= {("metres", type(v)) for v in (*wall.start, *wall.end, wall.thickness, wall.height, wall.material.texture_scale)}
        found |= {("metres", type(v)) for door in wall.doors for v in (door.offset, door.width)}
        found |= {("colour", type(v)) for v in wall.material.color}
    for obj in scene.objects:
        found |= {("metres", type(v)) for v in (*obj.position, obj.yaw_deg, *obj.size)}
        found |= {("colour", type(v)) for v in obj.color}
    return found


@pytest.mark.parametrize("path", SCENE_FILES, ids=lambda p: p.stem)
def test_every_bundled_scene_reads_to_what_its_file_says(path):
    # Compared with the file's own JSON, its defaults filled in as scenes/README.md says, through
    # the writer: not with another reading. A file's 3.0 is the writer's 3.
    scene = load_scene(path)
    assert _numbers_as_floats(scene_to_dict(scene)) == _numbers_as_floats(_with_defaults(json.loads(path.read_text())))
    assert _number_types(scene) == {("metres", float), ("colour", int)}


@pytest.mark.parametrize("seed, layout", [(3, "classic"), (9101, "varied")])
def test_a_generated_scene_reads_to_the_generators_dict(seed, layout):
    data = generate_scene_dict(seed, GeneratorSettings(layout=layout))
    scene = load_scene(data)
    assert _numbers_as_floats(scene_to_dict(scene)) == _numbers_as_floats(_with_defaults(data))


def _with_defaults(data: dict) -> dict:
    data = json.loads(json.dumps(data))
    data.setdefault("description", "")
    for room in data["rooms"]:
        room.setdefault("name", room_label(room["type"]))
    for wall in data["walls"]:
        wall.setdefault("material", {"color": [236, 232, 224], "texture": "plaster", "texture_scale": 1})
        wall.update({"thickness": 0.1, "height": 2.5, "doors": []} | wall)
    for material in [room["floor"] for room in data["rooms"]] + [wall["material"] for wall in data["walls"]]:
        if material.get("texture") is not None:
            material.setdefault("texture_scale", 1)
    for obj in data["objects"]:
        obj.setdefault("yaw_deg", 0)
    return data


def _numbers_as_floats(data: dict) -> dict:
    return json.loads(json.dumps(data), parse_int=float)


def _room_a(**change) -> dict:
    return {"id": "a", "type": "bedroom", "bounds": [0, 0, 3, 3], "floor": {"color": [1, 2, 3]}, **change}


def _scene(rooms=None, walls=(), objects=(), **top) -> dict:
    return {"rooms": [_room_a()] if rooms is None else rooms, "walls": list(walls), "objects": list(objects), **top}


def test_defaults_and_null_meaning_left_out():
    wall = {"start": [0, 0], "end": [3, 0], "material": None, "doors": [{"offset": 1, "width": 1}]}
    scene = parse_scene(_scene(rooms=[_room_a(floor={"color": [1, 2, 3], "texture": None})], walls=[wall]), "flat.json")
    assert scene.name == "flat" and scene.description == "" and scene.version == 1
    assert scene.rooms[0].name == "bedroom" and scene.rooms[0].floor.texture is None
    assert scene.walls[0].material == DEFAULT_WALL_MATERIAL and (scene.walls[0].thickness, scene.walls[0].height) == (0.1, 2.5)
    assert parse_scene(_scene()).name == "scene"


# The whole line, for the checks the schema makes (and the ones code still makes around it).
MESSAGES = [
    (_scene(rooms=[_room_a(id="  ")]), "rooms[0].id: must not be empty"),
    (_scene(rooms=[_room_a(id=7)]), "rooms[0].id: expected a string, got a number"),
    (_scene(rooms=[_room_a(name=None)]), "rooms[0].name: expected a string, got null"),
    (_scene(rooms=[_room_a(bounds=[0, 0, True, 3])]), "rooms[0].bounds[2]: expected a number, got true"),
    (_scene(rooms=[_room_a(bounds=[0, 0, math.nan, 3])]), "rooms[0].bounds[2]: expected a number, got nan"),
    (_scene(rooms=[_room_a(bounds=[0, 0, 10**400, 3])]), "rooms[0].bounds[2]: expected a number, got 1000000000000000000000000000000000000..."),
    (_scene(rooms=[_room_a(bounds=[0, 0, 3])]), "rooms[0].bounds: expected 4 numbers, got 3"),
    (_scene(rooms=[_room_a(bounds="square")]), "rooms[0].bounds: expected a list of 4 numbers, got a string"),
    (_scene(rooms=[_room_a(floor={"color": [1, 2, 3.0]})]), "rooms[0].floor.color[2]: expected an integer 0..255, got 3.0"),
    (_scene(rooms=[_room_a(floor={"color": [1, 2]})]), "rooms[0].floor.color: expected [r, g, b] with values 0..255, got [1, 2]"),
    (_scene(rooms=[_room_a(floor={"color": [1, 2, 3], "texture_scale": 0})]), "rooms[0].floor.texture_scale: must be greater than 0, got 0"),
    (_scene(rooms=[_room_a(floor={"color": [1, 2, 3], "texture_scale": math.inf})]),
     "rooms[0].floor.texture_scale: expected a number, got inf"),
    (_scene(rooms=[_room_a(floor={"color": [1, 2, 3], "texture": 5})]),
     "rooms[0].floor.texture: unknown texture 5; known: wood, tiles, carpet, checker, stripes, plaster or null"),
    (_scene(rooms=[_room_a(floor=None)]), "rooms[0].floor: expected an object {...}, got null"),
    (_scene(rooms=[_room_a(zz=1, aa=2)]), "rooms[0].aa: unknown field (known: bounds, floor, id, name, type)"),
    (_scene(walls=[{"start": [0, 0], "end": [3, 0], "material": {}}]), "walls[0].material.color: missing"),
    (_scene(walls=[{"start": [0, 0], "end": [3, 0], "material": 3}]), "walls[0].material: expected an object {...}, got a number"),
    (_scene(walls=[{"start": [0, 0], "end": [3, 0], "doors": [{"offset": 1, "width": -1}]}]),
     "walls[0].doors[0].width: must be greater than 0, got -1"),
    (_scene(walls=[{"start": [0, 0], "end": [3, 0], "doors": None}]), "walls[0].doors: expected a list, got null"),
    (_scene(walls=[5]), "walls[0]: expected an object {...}, got a number"),
    (_scene(rooms=[]), "rooms: a scene needs at least one room"),
    (_scene(description=None), "description: expected a string, got null"),
    (_scene(name=" "), "name: must not be empty"),
    (_scene(version=2, layers=[]), "version: unsupported format version 2 (this program reads 1)"),  # not: layers unknown
    (_scene(version=True), "version: unsupported format version true (this program reads 1)"),
    ({1: 2}, "1: unknown field (known: description, name, objects, rooms, version, walls)"),
    ([], "(document): expected an object {...}, got a list"),
]


@pytest.mark.parametrize("data, message", MESSAGES, ids=[m for _, m in MESSAGES])
def test_each_shape_error_is_one_line_in_the_loaders_words(data, message):
    with pytest.raises(SceneError) as caught:
        parse_scene(data, "flat.json")
    assert str(caught.value) == f"flat.json: {message}"


def _no_doors(data):
    for wall in data["walls"]:
        wall["doors"] = []


def _duplicate_id(data):
    data["objects"][1]["id"] = data["objects"][0]["id"]


# (kind, file text or a change to the small scene, field named, words of the problem)
BAD_DICTS = [
    ("missing field", delete_at(["objects", 1, "category"]), "objects[1].category", "missing"),
    ("mistyped field", set_at(["objects", 0, "size"], "big"), "objects[0].size", "expected a list of 3 numbers"),
    ("wrong count", set_at(["objects", 0, "size"], [1.0, 2.0]), "objects[0].size", "expected 3 numbers, got 2"),
    ("negative size", set_at(["objects", 0, "size"], [1.0, -2.0, 1.0]), "objects[0].size[1]", "greater than 0"),
    ("bad colour", set_at(["objects", 2, "color"], [300, 0, 0]), "objects[2].color[0]", "integer 0..255"),
    ("unknown field", set_at(["objects", 0, "yaw"], 90), "objects[0].yaw", "unknown field"),
    ("unknown category", set_at(["objects", 0, "category"], "couch"), "objects[0].category", "unknown category 'couch'"),
    ("unknown room type", set_at(["rooms", 1, "type"], "garage"), "rooms[1].type", "unknown room type 'garage'"),
    ("unknown texture", set_at(["rooms", 0, "floor", "texture"], "marble"), "rooms[0].floor.texture", "unknown texture"),
    ("unknown room reference", set_at(["objects", 2, "room"], "attic"), "objects[2].room", "unknown room 'attic'"),
    ("duplicate ids", _duplicate_id, "objects[1].id", "duplicate id 'sofa_1'"),
    ("overlapping objects", set_at(["objects", 2, "position"], [2.0, 1.0]), "objects[2].position", "overlaps objects[0]"),
    ("object outside its room", set_at(["objects", 0, "position"], [-0.5, 0.52]), "objects[0].position", "sticks out of its room"),
    ("object in a wall", set_at(["objects", 0, "position"], [2.0, 0.45]), "objects[0].position", "cuts 0.05 m into walls["),
    ("door outside its wall", set_at(["walls", 0, "doors"], [{"offset": 2.8, "width": 0.9}]), "walls[0].doors[0].offset", "outside the wall"),
    ("unreachable room", _no_doors, "rooms[1]", "cannot be reached from 'living'"),
    ("overlapping rooms", set_at(["rooms", 1, "bounds"], [3, 0, 7, 3]), "rooms[1].bounds", "overlaps rooms[0]"),
]

VALID_TEXT = json.dumps(two_rooms(), indent=2)
BAD_TEXTS = [
    ("not JSON", "this is not a scene", "line 1 column 1", "not valid JSON"),
    ("truncated file", VALID_TEXT[: len(VALID_TEXT) // 2], "line ", "file ends early (truncated?)"),
    ("empty file", "", "(file)", "empty file"),
    ("wrong top-level type", "[1, 2, 3]", "(document)", "expected an object"),
    ("rooms not a list", json.dumps({"rooms": {}, "walls": [], "objects": []}), "rooms", "expected a list"),
]


@pytest.mark.parametrize("kind, change, field, problem", BAD_DICTS, ids=[c[0] for c in BAD_DICTS])
def test_bad_scene_dicts_name_field_and_problem(kind, change, field, problem):
    with pytest.raises(SceneError) as caught:
        load_scene(mutated(change))
    assert caught.value.field == field
    assert problem in caught.value.problem
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("kind, text, field, problem", BAD_TEXTS, ids=[c[0] for c in BAD_TEXTS])
def test_bad_scene_texts_name_field_and_problem(kind, text, field, problem, tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(SceneError) as caught:
        load_scene(path)
    assert caught.value.source == str(path)
    assert caught.value.field.startswith(field)
    assert problem in caught.value.problem


def test_missing_file_and_binary_file(tmp_path):
    with pytest.raises(SceneError, match="no such file"):
        load_scene(tmp_path / "nope.json")
    binary = tmp_path / "image.json"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(SceneError, match="not a text file"):
        load_scene(binary)


# --- the same through the command line: exit 2, one line naming file and field, no traceback ---

CLI_CASES = [(kind, json.dumps(mutated(change)), field, problem) for kind, change, field, problem in BAD_DICTS
             if kind in {"missing field", "mistyped field", "unknown category", "unknown room type",
                         "unknown room reference", "duplicate ids", "overlapping objects",
                         "object outside its room", "unreachable room"}] + BAD_TEXTS[:4]


def _write_cases(tmp_path):
    paths = []
    for kind, text, field, problem in CLI_CASES:
        path = tmp_path / f"{kind.replace(' ', '_')}.json"
        path.write_text(text)
        paths.append((path, field, problem))
    return paths


def test_cli_validate_names_file_field_and_problem_for_each_bad_file(tmp_path):
    cases = _write_cases(tmp_path)
    result = run_cli("scenes", "validate", *(str(path) for path, _, _ in cases))
    assert result.returncode == 2
    assert "Traceback" not in result.stderr + result.stdout
    lines = result.stderr.strip().splitlines()
    assert len(lines) == len(cases), result.stderr  # one line per bad file
    for line, (path, field, problem) in zip(lines, cases):
        assert line.startswith(f"error: {path}: ") and field in line and problem in line, line


@pytest.mark.parametrize("kind", ["not JSON", "overlapping objects", "unreachable room"])
def test_cli_validate_exits_2_on_a_single_bad_file(kind, tmp_path):
    text = next(text for k, text, _, _ in CLI_CASES if k == kind)
    path = tmp_path / "bad.json"
    path.write_text(text)
    result = run_cli("scenes", "validate", str(path))
    assert result.returncode == 2
    assert result.stdout == "" and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and str(path) in result.stderr


def test_cli_validate_accepts_good_files(tmp_path):
    path = tmp_path / "good.json"
    path.write_text(VALID_TEXT)
    result = run_cli("scenes", "validate", str(path), str(scene_path("compact_flat")))
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 2 and all(line.startswith("OK ") for line in lines)
    assert "2 rooms, 3 objects" in lines[0]
