"""A mesh home drawn from an index buffer over welded vertices (sim/gl_indexed.py): the welded
mesh holds, corner for corner, the numbers of the flat triangle list; the weld's collision
fallback; the GL camera draws the same RGB, depth and mask both ways; the disk cache gives
back what was built, and ignores a damaged entry. Fixture: tests/scenes/mesh_home_fixtures.py."""

from __future__ import annotations

import numpy as np
import pytest

from tests.scenes.mesh_home_fixtures import write_hm3d_home
from tests.sim.gl_support import skip_without_gl
from vlmnav_app.scenes.cache_folder import entry_path
from vlmnav_app.scenes.mesh_home import load_mesh_home
from vlmnav_app.scenes.parts import scene_parts
from vlmnav_app.sim import gl_indexed, render_gl
from vlmnav_app.sim.camera import CameraConfig
from vlmnav_app.sim.gl_meshes import scene_mesh
from vlmnav_app.sim.world import PybulletWorld
from vlmnav_app.types import Pose2D

SMALL = CameraConfig(width=160, height=96)
POSES = [Pose2D(2.0 + 0.5 * k, 2.5, 0.9 * k) for k in range(7)]


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    return load_mesh_home(write_hm3d_home(tmp_path_factory.mktemp("gl_indexed"), semantic="texture"))


@pytest.fixture(scope="module")
def world(home):
    with PybulletWorld(scene_parts(home), camera=SMALL, renderer="tiny") as world:
        yield world


def _layers(world):
    images = render_gl._mesh_images(world.parts, first=0)
    return lambda image: images.get(id(image), (None, -1))[1]


def _expanded(mesh: gl_indexed.IndexedMesh):
    """The flat list's (V, 11) floats and (V, 3) ints back from the indexed mesh."""
    floats = np.empty((len(mesh.indices), 11), np.float32)
    corner = mesh.floats[mesh.indices]
    floats[:, 0:3], floats[:, 6:8], floats[:, 8:11] = corner[:, 0:3], corner[:, 3:5], corner[:, 5:8]
    floats[:, 3:6] = np.repeat(mesh.face_normals, 3, axis=0)
    return floats, mesh.ints[mesh.indices]


def test_welded_mesh_holds_the_flat_lists_numbers(world):
    layer = _layers(world)
    flat = scene_mesh(world.parts, world.body_of_owner, lambda part: -1, render_gl.tie_rank, image_layer=layer)
    faces = gl_indexed.face_arrays(world.parts, world.body_of_owner, render_gl.tie_rank, layer)
    order, _ = render_gl.chunk_order(faces.positions, render_gl.INDEXED_CHUNK_M, vertical=True)
    mesh = gl_indexed.weld(faces, order)
    corners = (order[:, None] * 3 + np.arange(3)).ravel()
    floats, ints = _expanded(mesh)
    assert np.array_equal(floats.view(np.uint32), flat.floats[corners].view(np.uint32))  # bit for bit
    assert np.array_equal(ints, flat.ints[corners])
    assert len(mesh.floats) < len(mesh.indices) / 2  # corners are shared: fewer vertices to shade
    assert mesh.indices.max() < len(mesh.floats)
    # vertices numbered by first use along the index buffer
    firsts = np.unique(mesh.indices, return_index=True)[1]
    assert np.all(np.diff(firsts) > 0)


def test_weld_falls_back_to_the_exact_way_on_a_hash_collision(monkeypatch):
    rng = np.random.default_rng(0)
    rows = rng.integers(0, 3, (500, 4)).astype(np.uint32)
    words = [rows[:, k].copy() for k in range(4)]
    expected = gl_indexed._groups(words)
    monkeypatch.setattr(gl_indexed, "_PRIME", np.uint64(0))  # every row hashes to 0: all collide
    group, first = gl_indexed._groups(words)
    assert np.array_equal(group, expected[0]) and np.array_equal(first, expected[1])
    assert np.array_equal(rows[first][group], rows)  # each row is its group's first row
    assert len(first) == len(np.unique(rows, axis=0))


def test_indexed_draws_the_same_pixels_as_the_flat_list(world):
    skip_without_gl()
    flat = render_gl.GLRenderer(world.parts, world.body_of_owner, world.lighting, indexed=False)
    indexed = render_gl.GLRenderer(world.parts, world.body_of_owner, world.lighting)
    try:
        assert indexed.indexed and not flat.indexed and indexed.triangles == flat.triangles
        drawn = 0
        for pose in POSES:
            matrix = SMALL.cam_to_world(pose)
            a, b = flat.render(SMALL, matrix), indexed.render(SMALL, matrix)
            for x, y in zip(a, b):
                assert np.array_equal(x, y)
            drawn += int((a[2] >= 0).sum())
        assert drawn > 0.5 * len(POSES) * SMALL.width * SMALL.height
    finally:
        flat.close()
        indexed.close()


def test_disk_cache_gives_back_what_was_built(world, tmp_path, monkeypatch):
    monkeypatch.setenv("VLMNAV_CACHE_DIR", str(tmp_path))
    layer = _layers(world)
    built, built_chunks = render_gl._indexed_mesh(world.parts, world.body_of_owner, layer)
    name = render_gl.indexed_entry_name(world.parts, world.body_of_owner, layer)
    path = entry_path(gl_indexed.CACHE_KIND, name)
    assert path.is_file()
    read, read_chunks = render_gl._indexed_mesh(world.parts, world.body_of_owner, layer)
    for field in ("floats", "ints", "indices", "face_normals"):
        assert np.array_equal(getattr(read, field), getattr(built, field))
        assert getattr(read, field).dtype == getattr(built, field).dtype
    for field in ("first", "count", "corners"):
        assert np.array_equal(getattr(read_chunks, field), getattr(built_chunks, field))
    # another body numbering is another entry
    other = dict(world.body_of_owner)
    a, b = list(other)[:2]
    other[a], other[b] = other[b], other[a]
    assert render_gl.indexed_entry_name(world.parts, other, layer) != name
    # a damaged entry is rebuilt, never an error
    path.write_bytes(b"not an npz")
    again, _ = render_gl._indexed_mesh(world.parts, world.body_of_owner, layer)
    assert np.array_equal(again.indices, built.indices)


def test_visible_runs_merge_neighbouring_chunks_as_a_loop_would():
    rng = np.random.default_rng(1)
    count = rng.integers(1, 50, 300) * 3
    first = np.concatenate([[0], np.cumsum(count)[:-1]])
    centres = rng.uniform(-10, 10, (300, 3))
    corners = np.concatenate([centres[:, None, :] + rng.uniform(-0.3, 0.3, (300, 8, 3)), np.ones((300, 8, 1))], axis=2)
    chunks = render_gl.Chunks(first, count, corners)
    for pose in POSES:
        matrix = render_gl.world_to_clip(SMALL, SMALL.cam_to_world(pose))
        clip = corners @ matrix.T
        x, y, z, w = (clip[..., k] for k in range(4))
        inside = ~((x < -w).all(1) | (x > w).all(1) | (y < -w).all(1) | (y > w).all(1) | (z < -w).all(1) | (z > w).all(1))
        runs = []
        for a, b in zip(first[inside].tolist(), count[inside].tolist()):
            if runs and runs[-1][0] + runs[-1][1] == a:
                runs[-1][1] += b
            else:
                runs.append([a, b])
        assert chunks.visible(matrix) == [tuple(r) for r in runs]
        assert 0 < len(runs) < inside.sum()  # some visible, some merged


def test_cube_side_keeps_the_number_of_cubes_bounded():
    small = np.array([[0, 0, 0], [8, 5, 2.6]], np.float32).reshape(-1, 1, 3).repeat(3, axis=1)
    large = np.array([[0, 0, 0], [60, 40, 3]], np.float32).reshape(-1, 1, 3).repeat(3, axis=1)
    assert render_gl.cube_side(small) == render_gl.INDEXED_CHUNK_M
    side = render_gl.cube_side(large)
    assert side > render_gl.INDEXED_CHUNK_M
    assert np.prod(np.floor(np.array([60, 40, 3]) / side) + 1) <= render_gl.MAX_CHUNK_CELLS
