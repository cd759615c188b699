"""The 3D view's scene file: the simulator's geometry, an unlit material, light baked into colours."""

from __future__ import annotations

import io
import json
import struct

import numpy as np
import pytest
import trimesh

from vlmnav_app.web.scene_glb import UNLIT, BakedLight, shaded_glb, with_unlit_material
from vlmnav_app.web.scene_view import scene_glb
from vlmnav_app.scenes.catalog import load_named
from vlmnav_app.scenes.meshes import scene_mesh


def _document(glb: bytes) -> dict:
    length, kind = struct.unpack_from("<I4s", glb, 12)
    assert glb[:4] == b"glTF" and kind == b"JSON"
    assert struct.unpack_from("<I", glb, 8)[0] == len(glb)
    return json.loads(glb[20:20 + length])


def _load(glb: bytes) -> trimesh.Trimesh:
    loaded = trimesh.load(io.BytesIO(glb), file_type="glb", process=False)
    (mesh,) = loaded.geometry.values()  # one mesh, at the identity
    return mesh


def _face_colors(mesh: trimesh.Trimesh) -> np.ndarray:
    """(F, 3) colours of a loaded GLB: trimesh keeps COLOR_0 of a textured (here: unlit)
    material as a vertex attribute; faces are flat, so a face's first corner is its colour."""
    return np.asarray(mesh.visual.vertex_attributes["color"], dtype=float)[mesh.faces[:, 0], :3]


def _box(color=(200, 100, 50, 255)) -> trimesh.Trimesh:
    box = trimesh.creation.box(extents=(1.0, 2.0, 0.5))
    box.visual.vertex_colors = np.tile(np.array(color, np.uint8), (len(box.vertices), 1))
    return box


def test_every_primitive_is_unlit():
    document = _document(scene_glb(load_named("compact_flat")))
    assert UNLIT in document["extensionsUsed"]
    (material,) = document["materials"]
    assert UNLIT in material["extensions"]
    primitives = [p for mesh in document["meshes"] for p in mesh["primitives"]]
    assert primitives and all(p["material"] == 0 and "COLOR_0" in p["attributes"] for p in primitives)


def test_scene_geometry_is_the_simulators():
    scene = load_named("compact_flat")
    source = scene_mesh(scene)
    shown = _load(scene_glb(scene))
    assert len(shown.faces) == len(source.faces)
    np.testing.assert_allclose(shown.bounds, source.bounds, atol=1e-5)
    assert shown.area == pytest.approx(source.area, rel=1e-5)


def test_light_from_above_makes_tops_brighter_than_sides():
    shown = _load(shaded_glb(_box()))
    colors = _face_colors(shown)
    normals = shown.face_normals
    top = colors[normals[:, 2] > 0.9].mean(axis=0)
    bottom = colors[normals[:, 2] < -0.9].mean(axis=0)
    side = colors[np.abs(normals[:, 0]) > 0.9].mean(axis=0)
    assert top.sum() > side.sum() > bottom.sum()
    assert np.allclose(top / top.max(), np.array([200, 100, 50]) / 200, atol=0.02)  # hue kept


def test_faces_are_flat_and_corners_shared_only_where_colours_agree():
    shown = _load(shaded_glb(_box()))
    corners = np.asarray(shown.visual.vertex_attributes["color"])[shown.faces]  # (F, 3, 4)
    assert np.all(corners == corners[:, :1])  # one colour per face
    # Sides lit differently need corners of their own (a box has 8 positions, 6 sides x 4 corners).
    assert 8 < len(shown.vertices) <= 24


def test_no_light_keeps_the_base_colour():
    shown = _load(shaded_glb(_box((10, 20, 30, 255)), BakedLight(ambient=1.0, diffuse=0.0)))
    assert np.all(_face_colors(shown) == (10, 20, 30))
    assert len(shown.vertices) == 8  # one colour everywhere: every corner is shared again


def test_not_a_glb_is_refused():
    with pytest.raises(ValueError, match="binary glTF"):
        with_unlit_material(b"PK\x03\x04" + b"\0" * 32)
