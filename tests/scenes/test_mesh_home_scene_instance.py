"""Habitat scene instances (HSSD / ReplicaCAD layout) as mesh homes: a scene dataset written here
with trimesh and json alone, in habitat's published layout, independently of the reader:

    ds/x.scene_dataset_config.json
    ds/stages/flat.stage_config.json + flat.glb      floor, walls, a door gap, a ceiling
    ds/objects/NAME.object_config.json + NAME.glb    couch_2, tv_monitor, a hashed chair, bed_01, window_1
    ds/semantics/lexicon.json                        {"classes": [{"name": "chair", "id": 7}]}
    ds/scenes/flat.scene_instance.json               the stage and the objects, rotated, one scaled

Habitat is Y-up: a simulator point (x, y, z) is habitat (x, z, -y), and a yaw phi about the
simulator's z is habitat's quaternion [w, x, y, z] = [cos(phi/2), 0, sin(phi/2), 0] about +Y.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from tests.conftest import run_cli
from vlmnav_app.errors import SceneError
from vlmnav_app.scenes.catalog import load_named
from vlmnav_app.scenes.mesh_home import load_mesh_home
from vlmnav_app.scenes.parts import scene_parts

WALL_H, T = 2.5, 0.1
HASHED_CHAIR = "5e1f0c3a9b2d4e6f8a7c"


def to_habitat(point):
    x, y, z = point
    return [x, z, -y]


def yaw_quaternion(deg: float) -> list[float]:
    half = math.radians(deg) / 2
    return [math.cos(half), 0.0, math.sin(half), 0.0]


def _box(center_sim, size_sim, rgb) -> trimesh.Trimesh:
    """A box given in the simulator frame, returned in habitat's (Y-up) frame."""
    mesh = trimesh.creation.box(extents=size_sim, transform=trimesh.transformations.translation_matrix(center_sim))
    v = mesh.vertices.copy()
    mesh.vertices = np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1)
    mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=np.tile([*rgb, 255], (len(v), 1)).astype(np.uint8))
    return mesh


def _local_box(extents_habitat, offset=(0.0, 0.0, 0.0), rgb=(128, 128, 128)) -> trimesh.Trimesh:
    """An object in its own habitat frame (y up), its base on y = 0 (plus `offset`)."""
    w, h, d = extents_habitat
    mesh = trimesh.creation.box(extents=(w, h, d),
                                transform=trimesh.transformations.translation_matrix(np.add((0, h / 2, 0), offset)))
    mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=np.tile([*rgb, 255], (len(mesh.vertices), 1)).astype(np.uint8))
    return mesh


def _glb(meshes, path: Path) -> None:
    scene = trimesh.Scene()
    for k, mesh in enumerate(meshes):
        scene.add_geometry(mesh, geom_name=f"g{k}", node_name=f"n{k}")
    path.write_bytes(scene.export(file_type="glb"))


def _stage_meshes():
    wall, top = (225, 220, 210), (235, 235, 235)
    floor = trimesh.Trimesh([[0, 0, 0], [8, 0, 0], [8, 0, -5], [0, 0, -5]], [[0, 1, 2], [0, 2, 3]], process=False)
    floor.visual = trimesh.visual.ColorVisuals(floor, vertex_colors=np.tile([200, 170, 130, 255], (4, 1)).astype(np.uint8))
    return [floor] + [_box(c, s, wall) for c, s in (
        ((4.0, -T / 2, WALL_H / 2), (8.0 + 2 * T, T, WALL_H)),
        ((4.0, 5.0 + T / 2, WALL_H / 2), (8.0 + 2 * T, T, WALL_H)),
        ((-T / 2, 2.5, WALL_H / 2), (T, 5.0, WALL_H)),
        ((8.0 + T / 2, 2.5, WALL_H / 2), (T, 5.0, WALL_H)),
        ((5.0, 1.0, WALL_H / 2), (T, 2.0, WALL_H)),  # the inner wall, a door gap at y 2..3
        ((5.0, 4.0, WALL_H / 2), (T, 2.0, WALL_H)),
        ((5.0, 2.5, (2.05 + WALL_H) / 2), (T, 1.0, WALL_H - 2.05)),
    )] + [_box((4.0, 2.5, WALL_H + 0.05), (8.0 + 2 * T, 5.0 + 2 * T, 0.1), top)]


# name -> (config extras, local habitat extents, local offset, colour)
OBJECTS = {
    "couch_2": ({}, (2.0, 0.85, 0.9), (0, 0, 0), (180, 40, 40)),
    "tv_monitor": ({}, (1.0, 1.2, 0.3), (0.4, 0.3, 0.1), (25, 25, 25)),
    HASHED_CHAIR: ({"semantic_id": 7}, (0.5, 0.9, 0.5), (0, 0, 0), (120, 80, 45)),
    "bed_01": ({}, (2.0, 0.6, 1.6), (0, 0, 0), (40, 80, 190)),
    "window_1": ({}, (1.0, 1.0, 0.05), (0, 0, 0), (200, 220, 240)),
}
# (template, simulator x, y of the placement, yaw deg, instance extras); the sofa is scaled 1.2 along its length
PLACED = [
    ("objects/couch_2", (2.2, 1.3, 0.0), 30.0, {"non_uniform_scale": [1.2, 1.0, 1.0]}),
    ("tv_monitor", (2.0, 4.6, 0.6), 180.0, {"translation_origin": "COM"}),  # the box's centre is placed
    (HASHED_CHAIR, (0.9, 3.2, 0.0), -135.0, {}),
    ("objects/bed_01", (6.9, 1.2, 0.0), 90.0, {"motion_type": "STATIC"}),
    ("window_1", (3.0, 0.03, 1.0), 0.0, {}),
]


def write_dataset(root: Path) -> Path:
    """The published layout; returns the scene instance's path."""
    for folder in ("stages", "objects", "scenes", "semantics"):
        (root / folder).mkdir(parents=True, exist_ok=True)
    (root / "x.scene_dataset_config.json").write_text(json.dumps({
        "stages": {"paths": {".json": ["stages"]}},
        "objects": {"paths": {".json": ["objects"]}},
        "scene_instances": {"paths": {".json": ["scenes"]}, "default_attributes": {"semantic_scene_instance": "lex"}},
        "semantic_scene_descriptor_instances": {"lex": "semantics/lexicon.json"},
    }))
    (root / "semantics" / "lexicon.json").write_text(json.dumps({"classes": [{"name": "unknown", "id": 0},
                                                                             {"name": "chair", "id": 7}]}))
    _glb(_stage_meshes(), root / "stages" / "flat.glb")
    (root / "stages" / "flat.stage_config.json").write_text(json.dumps(
        {"render_asset": "flat.glb", "up": [0, 1, 0], "front": [0, 0, -1]}))
    for name, (extras, extents, offset, rgb) in OBJECTS.items():
        _glb([_local_box(extents, offset, rgb)], root / "objects" / f"{name}.glb")
        (root / "objects" / f"{name}.object_config.json").write_text(json.dumps({"render_asset": f"{name}.glb", **extras}))
    instances = [{"template_name": template, "translation": to_habitat(where), "rotation": yaw_quaternion(yaw),
                  "motion_type": "STATIC", **extras} for template, where, yaw, extras in PLACED]
    path = root / "scenes" / "flat.scene_instance.json"
    path.write_text(json.dumps({
        "stage_instance": {"template_name": "stages/flat"},
        "translation_origin": "asset_local",
        "object_instances": instances,
        "articulated_object_instances": [{"template_name": "fridge", "translation": [6, 0, -4], "fixed_base": True}],
        "default_lighting": "lighting/flat",
    }))
    return path


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    return write_dataset(tmp_path_factory.mktemp("habitat") / "ds")


def test_scene_instance_objects_land_where_the_instances_say(dataset):
    scene = load_named(str(dataset))
    assert scene.mesh is not None and scene.mesh.up == "y"
    by_category = {o.category: o for o in scene.objects}
    assert sorted(by_category) == ["bed", "chair", "sofa", "tv"]  # couch_2, tv_monitor, the lexicon's 7
    assert by_category["sofa"].id == "sofa_0" and by_category["chair"].id == "chair_2"
    expected = {  # category: (footprint centre, height, footprint sides sorted)
        "sofa": ((2.2, 1.3), 0.85, (0.9, 2.4)),
        "tv": ((2.0, 4.6), 1.2, (0.3, 1.0)),  # COM: the translation is the box's centre, at z 0.6
        "chair": ((0.9, 3.2), 0.9, (0.5, 0.5)),
        "bed": ((6.9, 1.2), 0.6, (1.6, 2.0)),
    }
    for category, (centre, height, sides) in expected.items():
        obj = by_category[category]
        assert obj.position == pytest.approx(centre, abs=0.02), category
        assert obj.size[2] == pytest.approx(height, abs=0.02), category
        assert tuple(sorted(obj.size[:2])) == pytest.approx(sides, abs=0.02), category
    tv = next(p for p in scene_parts(scene) if p.owner == by_category["tv"].id)
    assert tv.position[2] == pytest.approx(0.6, abs=0.02)
    # the sofa is turned 30 degrees: its long side (local x) lies along yaw 30 (or 30 + 180)
    sofa = by_category["sofa"]
    long_axis = sofa.yaw_deg if sofa.size[0] > sofa.size[1] else sofa.yaw_deg + 90
    assert math.isclose((long_axis - 30.0) % 180.0, 0.0, abs_tol=1.0) or math.isclose((long_axis - 30.0) % 180.0, 180.0, abs_tol=1.0)
    assert by_category["sofa"].color == (180, 40, 40)
    owners = {p.owner for p in scene_parts(scene)}
    assert {"floor:mesh", "wall:mesh"} <= owners and not any("window" in o for o in owners)  # a window is structure
    assert any("articulated" in note for note in scene.mesh.notes)


def test_the_digest_covers_configs_and_meshes(tmp_path):
    path = write_dataset(tmp_path / "ds")
    first = load_mesh_home(path).mesh.digest
    config = tmp_path / "ds" / "objects" / "bed_01.object_config.json"
    config.write_text(json.dumps({"render_asset": "bed_01.glb", "scale": [1.0, 1.0, 1.1]}))
    second = load_mesh_home(path).mesh.digest
    assert second != first
    bed = next(o for o in load_mesh_home(path).objects if o.category == "bed")
    assert tuple(sorted(bed.size[:2])) == pytest.approx((1.6 * 1.1, 2.0), abs=0.02)
    _glb([_local_box((2.0, 0.7, 1.6))], tmp_path / "ds" / "objects" / "bed_01.glb")
    assert load_mesh_home(path).mesh.digest not in (first, second)
    lexicon = tmp_path / "ds" / "semantics" / "lexicon.json"
    lexicon.write_text(json.dumps({"classes": [{"name": "armchair", "id": 7}]}))
    assert {o.category for o in load_mesh_home(path).objects} == {"sofa", "tv", "armchair", "bed"}


def test_a_stage_config_up_and_front_turn_its_mesh(tmp_path):
    """A stage stored Z-up (up [0, 0, 1], front [0, 1, 0]) is turned into habitat's frame first."""
    path = write_dataset(tmp_path / "ds")
    stage = tmp_path / "ds" / "stages"
    meshes = []
    for mesh in _stage_meshes():  # habitat (x, y, z) -> the Z-up file's (x, -z, y)
        v = mesh.vertices.copy()
        mesh.vertices = np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)
        meshes.append(mesh)
    _glb(meshes, stage / "flat.glb")
    (stage / "flat.stage_config.json").write_text(json.dumps({"render_asset": "flat.glb", "up": [0, 0, 1], "front": [0, 1, 0]}))
    scene = load_mesh_home(path)
    walls = next(p for p in scene_parts(scene) if p.owner == "wall:mesh")
    assert walls.size[2] == pytest.approx(WALL_H + 0.1, abs=0.02)  # upright: the walls and the ceiling slab
    assert next(o for o in scene.objects if o.category == "bed").position == pytest.approx((6.9, 1.2), abs=0.02)


def test_hssd_flavour_sharded_objects_and_the_objects_table(tmp_path):
    """HSSD: hashed templates in `objects/<first character>/`, listed by `objects/*`, named by
    `semantics/objects.csv`; a hash no table names is structure, and a note says so."""
    path = write_dataset(tmp_path / "ds")
    root = tmp_path / "ds"
    shard = root / "objects" / HASHED_CHAIR[0]
    shard.mkdir()
    for suffix in (".glb", ".object_config.json"):
        (root / "objects" / f"{HASHED_CHAIR}{suffix}").rename(shard / f"{HASHED_CHAIR}{suffix}")
    (shard / f"{HASHED_CHAIR}.object_config.json").write_text(json.dumps({"render_asset": f"{HASHED_CHAIR}.glb"}))
    nameless = "0123456789abcdef0123"
    _glb([_local_box((0.4, 0.4, 0.4))], shard / f"{nameless}.glb")
    (shard / f"{nameless}.object_config.json").write_text(json.dumps({"render_asset": f"{nameless}.glb"}))
    config = json.loads((root / "x.scene_dataset_config.json").read_text())
    config["objects"]["paths"][".json"] = ["objects", "objects/*"]
    del config["semantic_scene_descriptor_instances"]
    (root / "x.scene_dataset_config.json").write_text(json.dumps(config))
    (root / "semantics" / "lexicon.json").unlink()
    (root / "semantics" / "objects.csv").write_text(
        f"id,wnsynsetkey,name,main_category\n{HASHED_CHAIR},chair.n.01,Dining Chair,dining chair\n")
    data = json.loads(path.read_text())
    data["object_instances"].append({"template_name": nameless, "translation": to_habitat((7.5, 4.5, 0.0))})
    path.write_text(json.dumps(data))
    scene = load_mesh_home(path)
    assert sorted(o.category for o in scene.objects) == ["bed", "chair", "sofa", "tv"]
    assert next(o for o in scene.objects if o.category == "chair").position == pytest.approx((0.9, 3.2), abs=0.02)
    assert any("1 object instances have no category" in note for note in scene.mesh.notes)


def _bad_inputs(root: Path) -> dict[str, Path]:
    """One file per bad input, each in its own folder or beside the good dataset's."""
    good = write_dataset(root / "ds")
    scenes = good.parent
    data = json.loads(good.read_text())
    lonely = root / "lonely" / "scenes" / "alone.scene_instance.json"
    lonely.parent.mkdir(parents=True)
    lonely.write_text(good.read_text())
    cases = {"no *.scene_dataset_config.json": lonely}
    (scenes / "ghost.scene_instance.json").write_text(json.dumps(
        {**data, "object_instances": [{"template_name": "objects/no_such_thing", "translation": [1, 0, -1]}]}))
    cases["'objects/no_such_thing' resolves to no .object_config.json"] = scenes / "ghost.scene_instance.json"
    (root / "ds" / "objects" / "hollow.object_config.json").write_text(json.dumps({"render_asset": "hollow.glb"}))
    (scenes / "hollow.scene_instance.json").write_text(json.dumps(
        {**data, "object_instances": [{"template_name": "hollow", "translation": [1, 0, -1]}]}))
    cases["render_asset: 'hollow.glb' is missing"] = scenes / "hollow.scene_instance.json"
    (scenes / "broken.scene_instance.json").write_text('{"stage_instance": {"template_name": "stages/flat"}, ')
    cases["not JSON"] = scenes / "broken.scene_instance.json"
    crowd = [{"template_name": "couch_2", "translation": [1, 0, -1]}] * 5001
    (scenes / "crowd.scene_instance.json").write_text(json.dumps({**data, "object_instances": crowd}))
    cases["5001 instances; at most 5000"] = scenes / "crowd.scene_instance.json"
    (scenes / "twisted.scene_instance.json").write_text(json.dumps(
        {**data, "object_instances": [{"template_name": "couch_2", "rotation": [0, 0, 0, 0]}]}))
    cases["object_instances[0].rotation: a zero quaternion"] = scenes / "twisted.scene_instance.json"
    return cases


def test_bad_scene_instances_are_one_line_each(tmp_path):
    cases = _bad_inputs(tmp_path)
    for expected, path in cases.items():
        with pytest.raises(SceneError, match=expected.replace("*", r"\*").replace("[", r"\[")):
            load_mesh_home(path)
    result = run_cli("scenes", "validate", *[str(p) for p in cases.values()], timeout=120)
    assert result.returncode == 2, result.stdout
    lines = result.stderr.strip().splitlines()
    assert len(lines) == len(cases) and "Traceback" not in result.stderr, result.stderr
    hollow = tmp_path / "ds" / "objects" / "hollow.object_config.json"  # the config is what is wrong
    for line, (expected, path) in zip(lines, cases.items()):
        named = hollow if "hollow" in path.name else path
        assert line.startswith(f"error: {named}: ") and expected in line, line


def test_a_5000_digit_number_is_not_json_as_in_the_scene_loader(tmp_path):
    """Python's JSON decoder refuses a 5,000-digit integer with a ValueError, not a
    JSONDecodeError: the same one line as a broken file (scenes/loader.py words it alike)."""
    root = tmp_path / "ds"
    write_dataset(root)
    path = root / "scenes" / "digits.scene_instance.json"
    path.write_text('{"stage_instance": {"template_name": "stages/flat"}, "x": ' + "9" * 5000 + "}")
    with pytest.raises(SceneError) as error:
        load_mesh_home(path)
    assert str(error.value) == f"{path}: file: not JSON (Exceeds the limit (4300 digits) for integer string conversion)"


def test_validate_generate_and_eval_oracle_on_a_scene_instance(tmp_path):
    path = write_dataset(tmp_path / "ds")
    result = run_cli("scenes", "validate", str(path), timeout=300)
    assert result.returncode == 0, result.stderr
    assert f"OK {path}: 1 rooms, 4 objects in 4 categories" in result.stdout
    assert "4 of 4 objects reachable" in result.stdout
    episodes = tmp_path / "eps.json"
    result = run_cli("episodes", "generate", "--task", "objectnav", "--per-scene", "3", "--scenes", str(path),
                     "--out", str(episodes), timeout=300)
    assert result.returncode == 0, result.stderr
    data = json.loads(episodes.read_text())
    assert len(data["episodes"]) == 3
    assert {e["scene"] for e in data["episodes"]} == {"ds/scenes/flat.scene_instance.json"}
    run = tmp_path / "run"
    result = run_cli("eval", "--episode-file", str(episodes), "--vlm", "oracle", "--method", "vlmnav",
                     "--width", "192", "--height", "108", "--no-replay-images", "--out", str(run), timeout=600)
    assert result.returncode == 0, result.stderr
    summary = json.loads((run / "summary.json").read_text())
    assert summary["episodes_run"] == 3 and summary["episodes_failed"] == 0
    assert summary["sr"] >= 0.9
    assert not any("changed since" in note for note in summary.get("notes", []))
