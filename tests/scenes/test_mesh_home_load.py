"""Mesh homes load into the one Scene: HM3D-Semantics layout (semantic mesh by vertex colour and
by texture), a plain mesh with this project's annotation, the up axis, and bad input as one-line
SceneErrors. Fixtures are written with trimesh alone (mesh_home_fixtures.py)."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
import trimesh

from tests.scenes.mesh_home_fixtures import items, write_hm3d_home, write_plain_home
from vlmnav_app.errors import SceneError
from vlmnav_app.scenes.catalog import is_scene_file, load_named
from vlmnav_app.scenes.mesh_home import load_mesh_home, with_up
from vlmnav_app.scenes.mesh_home.limits import MeshLimits
from vlmnav_app.scenes.mesh_home.load import _load
from vlmnav_app.scenes.mesh_home.load import load_mesh_home as load_home_with_limits
from vlmnav_app.scenes.parts import scene_parts

EXPECTED = {"couch": "sofa", "tv_monitor": "tv", "potted plant": "plant", "dining chair": "chair",
            "picture": "picture", "bed": "bed", "wall shelf": "bookshelf"}


@pytest.mark.parametrize("semantic", ["vertex", "texture"])
def test_hm3d_layout_objects_rooms_and_frame(tmp_path, semantic):
    path = write_hm3d_home(tmp_path, semantic=semantic)
    scene = load_named(str(path))  # the general scene resolution takes the path
    assert scene.mesh is not None and scene.mesh.up == "y"
    by_category = {o.category: o for o in scene.objects}
    assert sorted(by_category) == sorted(EXPECTED.values())
    for item in items():
        if item.raw not in EXPECTED:
            continue
        obj = by_category[EXPECTED[item.raw]]
        # the file is Y-up (x, z, -y): back in the simulator frame the object is where it was built
        assert obj.position == pytest.approx(item.center[:2], abs=0.02)
        assert obj.size[2] == pytest.approx(item.size[2], abs=0.02)
        assert obj.color == item.rgb  # the render mesh's colour, not the semantic one
    assert {r.name for r in scene.rooms} == {"living room", "bedroom"}
    assert by_category["bed"].room != by_category["sofa"].room
    owners = {p.owner: p.category for p in scene_parts(scene)}
    assert owners["floor:mesh"] == "floor" and owners["wall:mesh"] == "wall"
    assert all(p.shape == "mesh" for p in scene_parts(scene))
    assert "red" in by_category["sofa"].description and "living room" in by_category["sofa"].description


def test_up_axis_detected_and_overridden(tmp_path):
    z_up = write_hm3d_home(tmp_path / "z", up="z")
    assert load_mesh_home(z_up).mesh.up == "z"
    sofa = next(o for o in load_mesh_home(z_up).objects if o.category == "sofa")
    assert sofa.position == pytest.approx((2.0, 0.6), abs=0.02)
    forced = load_named(with_up(str(z_up), "y"))  # the override wins over the detection
    assert forced.mesh.up == "y"
    assert forced.mesh.digest != load_mesh_home(z_up).mesh.digest


def test_plain_mesh_with_annotation(tmp_path):
    for fmt in ("glb", "obj", "ply"):
        scene = load_mesh_home(write_plain_home(tmp_path / fmt, fmt=fmt))
        assert sorted(o.category for o in scene.objects) == sorted(EXPECTED.values()), fmt
        assert {o.room for o in scene.objects if o.category == "bed"} != {o.room for o in scene.objects if o.category == "sofa"}
        assert is_scene_file(f"x.{fmt}")


def _write(path, data: bytes):
    path.write_bytes(data)
    return path


def test_bad_input_is_one_line(tmp_path):
    good = write_hm3d_home(tmp_path / "good")
    cases = {
        "not a GLB": _write(tmp_path / "a.glb", b"hello world, not a mesh at all"),
        "truncated": _write(tmp_path / "b.glb", good.read_bytes()[:-40]),
    }
    for expected, path in cases.items():
        with pytest.raises(SceneError, match=expected):
            load_mesh_home(path)
    # a semantic table whose colours the semantic mesh does not use
    bad = write_hm3d_home(tmp_path / "bad")
    table = bad.with_name("flat.semantic.txt")
    lines = table.read_text().splitlines()
    table.write_text("\n".join([lines[0]] + [f'{k},ABCD{k:02X},"thing",0' for k in range(1, len(lines))]) + "\n")
    with pytest.raises(SceneError, match="disagree"):
        load_mesh_home(bad)
    table.unlink()
    with pytest.raises(SceneError, match="semantic.txt is missing"):
        load_mesh_home(bad)
    annotation = write_plain_home(tmp_path / "plain")
    note = annotation.with_name("blender_flat.annotation.json")
    note.write_text(json.dumps({"objects": [{"id": "x", "category": "sofa", "center": [0, 0], "size": [1, 1, 1]}]}))
    with pytest.raises(SceneError, match=r"objects\[0\].center"):
        load_mesh_home(annotation)
    for error in _all_errors(tmp_path):
        assert "\n" not in str(error)


def _all_errors(tmp_path):
    errors = []
    for name, data in (("c.glb", b"glTF" + b"\x02\x00\x00\x00" + b"\x00" * 12), ("d.obj", b"v 0 0 0\n")):
        try:
            load_mesh_home(_write(tmp_path / name, data))
        except SceneError as error:
            errors.append(error)
    assert len(errors) == 2
    return errors


def test_missing_texture_is_named(tmp_path):
    files = trimesh.load(str(write_hm3d_home(tmp_path / "src"))).export(file_type="gltf")
    document = json.loads(files.pop("model.gltf"))
    document["images"] = [{"uri": "floor_checker.png", "mimeType": "image/png"}]  # not written
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    path = tmp_path / "flat.gltf"
    path.write_text(json.dumps(document))
    with pytest.raises(SceneError, match="missing texture 'floor_checker.png'"):
        load_mesh_home(path)


def test_second_load_reads_the_disk_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VLMNAV_CACHE_DIR", str(tmp_path / "cache"))
    path = write_hm3d_home(tmp_path / "home")
    first = load_mesh_home(path)
    entries = list((tmp_path / "cache" / "mesh_homes").glob("*.npz"))
    assert len(entries) == 1
    # the entry is what a second load builds from: moved by a metre in it, the home moves
    with np.load(entries[0], allow_pickle=False) as data:
        arrays = {key: data[key] for key in data.files}
    arrays["boxes"][:, 0] += 1.0  # the objects' measured boxes: not measured again
    np.savez(entries[0], **arrays)
    _load.cache_clear()
    moved = load_mesh_home(path)
    sofa = [o for o in first.objects if o.category == "sofa"][0]
    assert moved.object(sofa.id).position[0] == pytest.approx(sofa.position[0] + 1.0, abs=1e-3)
    entries[0].write_bytes(b"damaged")  # a damaged entry is recomputed, never an error
    _load.cache_clear()
    again = load_mesh_home(path)
    assert again.object(sofa.id).position == pytest.approx(sofa.position, abs=1e-4)
    assert again == first


def _repacked(path, change):
    """The GLB at `path` with its JSON chunk changed by `change(document)`."""
    data = path.read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    document = json.loads(data[20:20 + length])
    change(document)
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<I4s", len(text), b"JSON") + text + data[20 + length:]
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
    return path


def test_limits_and_missing_floor(tmp_path):
    path = write_hm3d_home(tmp_path / "home")
    for limits, expected in ((MeshLimits(max_triangles=100), "triangles"), (MeshLimits(max_extent_m=5.0), "extent"),
                             (MeshLimits(max_texture_pixels=100), "textures")):
        with pytest.raises(SceneError, match=expected):
            load_home_with_limits(path, limits=limits)
    # a file declaring a billion triangles is refused before anything is read
    huge = _repacked(write_hm3d_home(tmp_path / "huge"), lambda d: d["accessors"][0].update(count=3_000_000_000))
    with pytest.raises(SceneError, match="declared"):
        load_mesh_home(huge)
    # a wall alone (a quad facing +x, either up axis): nothing to stand on
    walls = trimesh.Trimesh([[0, 0, 0], [0, 4, 0], [0, 4, 2.5], [0, 0, 2.5]], [[0, 1, 2], [0, 2, 3]], process=False)
    only = tmp_path / "walls.ply"
    walls.export(str(only))
    with pytest.raises(SceneError, match="no floor found"):
        load_mesh_home(only)
