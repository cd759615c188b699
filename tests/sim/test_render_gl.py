"""The OpenGL renderer against TinyRenderer on the same parts and poses: masks, depth, colour;
and the fallback to TinyRenderer where no EGL context can be made."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from vlmnav_app.errors import UserError
from vlmnav_app.scenes.catalog import load_named
from vlmnav_app.scenes.parts import scene_parts
from vlmnav_app.sim import CameraConfig, PybulletWorld
from vlmnav_app.sim.occupancy import OccupancyGrid
from vlmnav_app.sim.motion import AgentConfig
from vlmnav_app.sim.renderers import RENDERER_ENV, resolve_renderer

from .gl_support import skip_without_gl
from .small_scenes import furnished_room

ROOT = Path(__file__).resolve().parents[2]
MIN_MASK_AGREEMENT = 0.99
CAMERAS = [CameraConfig(), CameraConfig(width=320, height=240, hfov_deg=90)]


@pytest.fixture(scope="module", params=["furnished_room", "family_flat"])
def worlds(request):
    skip_without_gl()
    scene = furnished_room() if request.param == "furnished_room" else load_named(request.param)
    parts = scene_parts(scene)
    grid = OccupancyGrid(parts, AgentConfig())
    rng = np.random.default_rng(7)
    poses = [grid.sample_pose(rng) for _ in range(6)]
    with PybulletWorld(parts, renderer="tiny") as tiny, PybulletWorld(parts, renderer="gl") as gl:
        assert (tiny.renderer, gl.renderer) == ("tiny", "gl")
        yield tiny, gl, poses


def _pairs(worlds):
    tiny, gl, poses = worlds
    for camera in CAMERAS:
        for pose in poses:
            yield camera, tiny.render(pose, camera), gl.render(pose, camera)


def test_masks_agree_with_tinyrenderer(worlds):
    """At least 99% of all pixels; per image too, apart from where two walls meet with
    coplanar faces (an exact depth tie that each renderer breaks its own way: wall vs wall)."""
    tiny = worlds[0]
    category = np.vectorize(lambda body: tiny.instance_categories.get(int(body), "background"))
    agree = total = 0
    for camera, a, b in _pairs(worlds):
        assert b.instance_mask.shape == (camera.height, camera.width)
        assert set(np.unique(b.instance_mask)) <= set(tiny.instance_categories) | {-1}
        differ = a.instance_mask != b.instance_mask
        agree, total = agree + int((~differ).sum()), total + differ.size
        wall_tie = differ & (category(a.instance_mask) == "wall") & (category(b.instance_mask) == "wall")
        assert (differ & ~wall_tie).mean() <= 1 - MIN_MASK_AGREEMENT, (camera.width, a.pose)
    assert agree / total >= MIN_MASK_AGREEMENT


def test_depth_agrees_with_tinyrenderer_where_masks_do(worlds):
    """Within 1 cm except at a few edge pixels where one body hides another part of itself
    (depth jumps there; which side a pixel falls on differs by rounding). Ray casts check
    depth exactly: test_world.py, with both renderers."""
    for _camera, a, b in _pairs(worlds):
        same = a.instance_mask == b.instance_mask
        hit = same & (a.instance_mask >= 0)
        assert np.isfinite(b.depth).all()  # no-hit pixels show the ceiling (test_ceiling.py)
        assert (np.abs(a.depth[hit] - b.depth[hit]) < 0.01).mean() > 0.999


def test_intrinsics_are_the_same(worlds):
    for _camera, a, b in _pairs(worlds):
        assert a.intrinsics == b.intrinsics
        assert np.array_equal(a.cam_to_world, b.cam_to_world)


def test_colours_match_per_instance(worlds):
    """Same shading and textures: 98% of the pixels where the masks agree are within 2 levels
    (of 255), and the mean colour of every instance seen by both (50+ pixels) within 10. The
    rest is exact depth ties between coplanar parts of one object (a washing machine's door
    in its front), which each renderer breaks its own way."""
    for _camera, a, b in _pairs(worlds):
        same = a.instance_mask == b.instance_mask
        for body in np.unique(a.instance_mask[same]):
            pixels = same & (a.instance_mask == body)
            if pixels.sum() < 50:
                continue
            gap = np.abs(a.rgb[pixels].mean(axis=0) - b.rgb[pixels].mean(axis=0))
            assert gap.max() < 10.0, (body, gap)
        close = np.abs(a.rgb.astype(int) - b.rgb.astype(int)).max(axis=2) <= 2
        assert close[same].mean() > 0.98


def test_the_welded_flat_list_draws_the_same_pixels(worlds):
    """An index buffer over the flat list's equal corners: the same triangles in the same order
    from the same numbers, so every RGB, depth and mask value is the same."""
    from vlmnav_app.sim.render_gl import GLRenderer

    _tiny, gl, poses = worlds
    welded = gl._gl
    every_corner = GLRenderer(gl.parts, gl.body_of_owner, gl.lighting, welded=False)
    try:
        assert len(welded._buffers) == 3 and len(every_corner._buffers) == 2  # the index buffer
        assert welded._buffers[0].size < every_corner._buffers[0].size / 2  # fewer vertices to shade
        for camera in CAMERAS:
            for pose in poses:
                matrix = camera.cam_to_world(pose)
                for a, b in zip(every_corner.render(camera, matrix), welded.render(camera, matrix)):
                    assert np.array_equal(a, b)
    finally:
        every_corner.close()


def test_a_box_built_scenes_welded_list_comes_back_from_the_disk_cache_the_same(worlds, tmp_path, monkeypatch):
    """A bundled apartment's welded flat list is kept in the disk cache: a renderer built from
    the entry has the same vertices, ints and indices (bits and dtypes) and draws the same pixels
    as one that built them; another part, body or layer is another entry; a damaged entry is
    built again, never an error."""
    from vlmnav_app.scenes.cache_folder import entry_path
    from vlmnav_app.sim import gl_indexed, render_gl

    _tiny, gl, poses = worlds
    monkeypatch.setenv("VLMNAV_CACHE_DIR", str(tmp_path))
    layers = render_gl._texture_layers(gl.parts)
    layer_of = lambda part: render_gl._part_layer(layers, part)  # noqa: E731
    name = gl_indexed.flat_entry_name(gl.parts, gl.body_of_owner, render_gl.tie_rank, layer_of)
    path = entry_path(gl_indexed.CACHE_KIND, name)
    built = render_gl._welded_flat_list(gl.parts, gl.body_of_owner, layer_of)
    assert path.is_file()
    read = render_gl._welded_flat_list(gl.parts, gl.body_of_owner, layer_of)
    expected = render_gl.welded_corners(render_gl.scene_mesh(gl.parts, gl.body_of_owner, layer_of, render_gl.tie_rank))
    for a, b, c in zip(built, read, expected):
        assert a.dtype == b.dtype == c.dtype and np.array_equal(a, b) and np.array_equal(a, c)
    cached = render_gl.GLRenderer(gl.parts, gl.body_of_owner, gl.lighting)
    try:
        for camera in CAMERAS:
            for pose in poses:
                matrix = camera.cam_to_world(pose)
                for a, b in zip(gl._gl.render(camera, matrix), cached.render(camera, matrix)):
                    assert np.array_equal(a, b)
    finally:
        cached.close()
    moved = list(gl.parts)
    moved[0] = dataclasses.replace(moved[0], position=(moved[0].position[0] + 1e-6, *moved[0].position[1:]))
    assert gl_indexed.flat_entry_name(moved, gl.body_of_owner, render_gl.tie_rank, layer_of) != name
    assert gl_indexed.flat_entry_name(gl.parts, gl.body_of_owner, render_gl.tie_rank, lambda part: -1) != name
    other = dict(gl.body_of_owner)
    a, b = list(other)[:2]
    other[a], other[b] = other[b], other[a]
    assert gl_indexed.flat_entry_name(gl.parts, other, render_gl.tie_rank, layer_of) != name
    path.write_bytes(b"not an npz")
    again = render_gl._welded_flat_list(gl.parts, gl.body_of_owner, layer_of)
    assert all(np.array_equal(x, y) for x, y in zip(again, expected))


def test_the_flat_lists_entry_name_hashes_every_sim_module_that_builds_the_list():
    """The flat list is built by gl_meshes.py from what it imports of sim/ (the boxes' faces are
    textures.py's): a change there must name another entry, never read a stale one."""
    import ast

    from vlmnav_app.sim import gl_indexed

    here = ROOT / "vlmnav_app" / "sim"
    builders = {"gl_meshes.py", "render_gl.py", "gl_indexed.py"}
    for name in sorted(builders):
        for node in ast.walk(ast.parse((here / name).read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module in ("gl_meshes", "textures"):
                assert f"{node.module}.py" in gl_indexed._FLAT_CODE, (name, node.module)
    assert builders <= set(gl_indexed._FLAT_CODE)


def test_the_texture_array_holds_each_layers_pixels_flipped_as_pybullet_flips_them(worlds):
    from vlmnav_app.sim import render_gl
    from vlmnav_app.sim.textures import texture_pixels

    _tiny, gl, _poses = worlds
    layers = render_gl._texture_layers(gl.parts)
    with render_gl.context_lock(), gl._gl.ctx:
        uploaded = np.frombuffer(gl._gl._textures.read(), np.uint8)
    if not layers:
        pytest.skip("this scene has no textured part")
    keys = sorted(layers, key=layers.__getitem__)
    side = texture_pixels(*keys[0]).shape[0]
    uploaded = uploaded.reshape(len(keys), side, side, 4)
    for layer, key in enumerate(keys):
        rgb = texture_pixels(*key)
        for row in (0, side // 3, side - 1):
            assert np.array_equal(uploaded[layer, row, :, :3], rgb[side - 1 - row])
        assert (uploaded[layer, ..., 3] == 255).all()


def test_resolution_can_change_between_renders(worlds):
    _tiny, gl, poses = worlds
    small = gl.render(poses[0], CameraConfig(width=64, height=48, hfov_deg=90))
    large = gl.render(poses[0], CameraConfig())
    again = gl.render(poses[0], CameraConfig(width=64, height=48, hfov_deg=90))
    assert small.rgb.shape == (48, 64, 3) and large.rgb.shape == (288, 512, 3)
    assert np.array_equal(small.rgb, again.rgb) and np.array_equal(small.instance_mask, again.instance_mask)


def test_renders_from_several_threads_are_safe(worlds):
    """The console renders from viser's threads: each render takes the shared context in turn."""
    _tiny, gl, poses = worlds
    expected = [gl.render(pose).rgb for pose in poses]
    results: dict[int, list] = {}

    def worker(index: int) -> None:
        results[index] = [gl.render(pose).rgb for pose in poses]

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    assert len(results) == 3
    for frames in results.values():
        assert all(np.array_equal(x, y) for x, y in zip(frames, expected))


def test_unknown_renderer_is_a_user_error(monkeypatch):
    with pytest.raises(UserError, match="unknown renderer"):
        resolve_renderer("vulkan")
    monkeypatch.setenv(RENDERER_ENV, "raytracer")
    with pytest.raises(UserError, match=RENDERER_ENV):
        resolve_renderer(None)
    monkeypatch.setenv(RENDERER_ENV, "tiny")
    assert resolve_renderer(None) == "tiny"


_FALLBACK_SCRIPT = """
from vlmnav_app.scenes.parts import scene_parts
from vlmnav_app.sim import PybulletWorld
from vlmnav_app.types import Pose2D
from tests.sim.small_scenes import furnished_room
parts = scene_parts(furnished_room())
for _ in range(2):
    with PybulletWorld(parts, renderer="gl") as world:
        obs = world.render(Pose2D(0.8, 0.8, 0.6))
        print(world.renderer, obs.rgb.shape, int((obs.instance_mask >= 0).sum() > 0))
"""


def test_falls_back_to_tinyrenderer_with_one_notice_without_egl():
    """A libEGL that cannot be loaded (a real failed EGL start, in a fresh process): the world
    renders with TinyRenderer and says so once, on one line."""
    env = dict(os.environ, VLMNAV_EGL_LIBRARY="/nonexistent/libEGL.so.1", PYTHONPATH=str(ROOT))
    done = subprocess.run(
        [sys.executable, "-c", _FALLBACK_SCRIPT], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n")[:2] == ["tiny (288, 512, 3) 1"] * 2
    notices = [line for line in done.stderr.splitlines() if "OpenGL renderer unavailable" in line]
    assert len(notices) == 1 and "TinyRenderer" in notices[0], done.stderr
    assert "Traceback" not in done.stderr


_THREADS_SCRIPT = """
import os, sys
from vlmnav_app.sim.render_gl import draw_in_calling_thread
if sys.argv[1] == "caller":
    draw_in_calling_thread()
from vlmnav_app.scenes.catalog import load_named
from vlmnav_app.scenes.parts import scene_parts
from vlmnav_app.sim import PybulletWorld
from vlmnav_app.types import Pose2D
with PybulletWorld(scene_parts(load_named("compact_flat")), renderer="gl") as world:
    world.render(Pose2D(1.0, 1.0, 0.0))
    names = [open(f"/proc/self/task/{task}/comm").read().strip() for task in os.listdir("/proc/self/task")]
print(os.environ.get("LP_NUM_THREADS"), sum(name.startswith("llvmpipe") for name in names))
"""


def _llvmpipe_threads(how: str, env: dict) -> tuple[str, int]:
    result = subprocess.run([sys.executable, "-c", _THREADS_SCRIPT, how], capture_output=True, text=True,
                            cwd=ROOT, env=env, timeout=120)
    assert result.returncode == 0, result.stderr
    value, threads = result.stdout.split()[-2:]
    return value, int(threads)


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="counts threads in Linux's /proc")
def test_an_eval_worker_per_core_has_llvmpipe_draw_in_its_own_thread():
    """`eval --workers W` with W at least the cores: each worker's draws run in the thread that
    asks (no llvmpipe draw threads), unless the user chose LP_NUM_THREADS."""
    skip_without_gl()
    from vlmnav_app.evaluation.calling_threads import workers_compute_in_caller

    env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
    if _llvmpipe_threads("default", env)[1] == 0:  # llvmpipe's own threads, one a core
        pytest.skip("no llvmpipe draw threads here (a GPU driver, or one core)")
    assert _llvmpipe_threads("caller", env) == ("0", 0)
    assert _llvmpipe_threads("caller", {**env, "LP_NUM_THREADS": "1"}) == ("1", 1)  # the user's choice
    assert workers_compute_in_caller(2, 2) and workers_compute_in_caller(8, 8) and workers_compute_in_caller(3, 1)
    assert not workers_compute_in_caller(1, 2) and not workers_compute_in_caller(2, 8)
