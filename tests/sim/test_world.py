"""The pybullet world against itself: rendered depth vs ray casts, masks, determinism, with
both renderers (TinyRenderer and OpenGL; test_render_gl.py compares the two directly)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vlmnav_app.errors import UserError
from vlmnav_app.scenes.parts import scene_parts
from vlmnav_app.sim import CameraConfig, PybulletWorld
from vlmnav_app.sim.camera import unproject
from vlmnav_app.types import Pose2D

from .gl_support import skip_without_gl
from .small_scenes import furnished_room

PIXELS = [(5, 5), (320, 180), (100, 300), (600, 340), (450, 120), (33, 250), (639, 359), (0, 200)]


@pytest.fixture(scope="module", params=["tiny", "gl"])
def world(request):
    """Every test on the world runs with both renderers: same depth, intrinsics and masks."""
    renderer = request.param
    skip_without_gl(renderer)
    with PybulletWorld(scene_parts(furnished_room()), camera=CameraConfig(width=640, height=360), renderer=renderer) as w:
        assert w.renderer == renderer
        yield w


def _ray_range(world, obs, u, v):
    """Distance from the camera centre to the first hit through pixel (u, v)'s unprojected point."""
    cam_point = unproject(obs.intrinsics, u, v, 1.0)
    direction = obs.cam_to_world[:3, :3] @ cam_point
    direction /= np.linalg.norm(direction)
    origin = obs.cam_to_world[:3, 3]
    hits = world.cast_rays(origin[None], (origin + 40.0 * direction)[None])
    assert hits.hit[0]
    return float(np.linalg.norm(hits.position[0] - origin)), direction


def obs_floor_id(obs):
    return next(i for i, c in obs.instance_categories.items() if c == "floor")


def _hit_pixels(obs):
    pixels = [(u, v) for u, v in PIXELS if obs.instance_mask[v, u] >= 0]  # the ceiling is no body
    assert len(pixels) >= 6
    return pixels


def test_depth_agrees_with_ray_casts(world):
    obs = world.render(Pose2D(0.8, 0.8, 0.6))
    for u, v in _hit_pixels(obs):
        z = float(obs.depth[v, u])
        ray_range, direction = _ray_range(world, obs, u, v)
        # depth is along the optical axis: range * cos(angle to the axis)
        ray_depth = ray_range * float(direction @ obs.cam_to_world[:3, 2])
        assert abs(ray_depth - z) < 0.01, (u, v, ray_depth, z)


def test_unprojected_depth_lands_on_surfaces(world):
    """World points from depth + intrinsics lie where the rays hit (checks cx, cy, fx, fy)."""
    obs = world.render(Pose2D(3.0, 1.2, 2.0))
    for u, v in _hit_pixels(obs):
        cam = unproject(obs.intrinsics, u, v, obs.depth[v, u])
        point = obs.cam_to_world[:3, :3] @ cam + obs.cam_to_world[:3, 3]
        origin = obs.cam_to_world[:3, 3]
        direction = (point - origin) / np.linalg.norm(point - origin)
        hit = world.cast_rays(origin[None], (origin + 40 * direction)[None]).position[0]
        assert np.linalg.norm(hit - point) < 0.01, (u, v, hit, point)


def test_half_pixel_centres_would_be_wrong(world):
    """The intrinsics' cy = H/2 - 1 is what the renderer does: the usual (H-1)/2 misses."""
    obs = world.render(Pose2D(0.8, 0.8, 0.6))
    v, u = np.nonzero(obs.instance_mask == obs_floor_id(obs))
    z = obs.depth[v, u].astype(float)
    errors = {}
    for name, cy in (("tiny", obs.intrinsics.cy), ("usual", obs.intrinsics.height / 2 - 0.5)):
        cam = np.stack([(u - obs.intrinsics.cx) / obs.intrinsics.fx * z, (v - cy) / obs.intrinsics.fy * z, z], 1)
        points = cam @ obs.cam_to_world[:3, :3].T + obs.cam_to_world[:3, 3]
        errors[name] = float(np.abs(points[:, 2]).max())  # floor pixels must lie on z = 0
    assert errors["tiny"] < 0.002 and errors["usual"] > 0.01


def test_no_hit_is_inf_and_background_without_a_ceiling(world):
    with PybulletWorld(world.parts, camera=world.camera, renderer=world.renderer, ceiling=None) as raw:
        obs = raw.render(Pose2D(0.8, 0.8, 0.6))  # sees over the walls
    background = obs.instance_mask == -1
    assert background.any()
    assert np.isinf(obs.depth[background]).all() and (obs.rgb[background] == 255).all()
    assert np.isfinite(obs.depth[~background]).all()


def test_no_hit_above_the_walls_is_ceiling(world):
    """With the ceiling (the default) the same pixels keep mask -1 and get the ceiling plane's
    depth (tests/sim/test_ceiling.py checks it against the plane)."""
    obs = world.render(Pose2D(0.8, 0.8, 0.6))
    background = obs.instance_mask == -1
    assert background.any()
    assert np.isfinite(obs.depth).all() and (obs.rgb[background] < 255).all()


def test_instance_mask_maps_to_categories(world):
    obs = world.render(Pose2D(0.8, 0.8, 0.6))
    ids = set(np.unique(obs.instance_mask)) - {-1}
    categories = {obs.instance_categories[i] for i in ids}
    assert {"floor", "wall", "sofa", "tv", "plant", "chair"} <= categories
    sofa = [i for i in ids if obs.instance_names[i] == "sofa_1"]
    assert len(sofa) == 1 and obs.instance_categories[sofa[0]] == "sofa"
    # The sofa's pixels are reddish: per-part colours reach the image
    mean = obs.rgb[obs.instance_mask == sofa[0]].mean(axis=0)
    assert mean[0] > mean[1] + 30 and mean[0] > mean[2] + 30


@pytest.mark.parametrize("renderer", ["tiny", "gl"])
def test_rendering_is_deterministic(renderer):
    skip_without_gl(renderer)
    parts = scene_parts(furnished_room())
    with PybulletWorld(parts, renderer=renderer) as a, PybulletWorld(parts, renderer=renderer) as b:  # two worlds in one process
        pose = Pose2D(2.0, 2.5, -0.3)
        first, second, other = a.render(pose), a.render(pose), b.render(pose)
        for o in (second, other):
            assert np.array_equal(first.rgb, o.rgb)
            assert np.array_equal(first.depth, o.depth)
            assert np.array_equal(first.instance_mask, o.instance_mask)


def test_observation_shapes_and_types(world):
    camera = CameraConfig(width=160, height=120, hfov_deg=90)
    obs = world.render(Pose2D(1.0, 1.0, 0.0), camera=camera)
    assert obs.rgb.shape == (120, 160, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (120, 160) and obs.depth.dtype == np.float32
    assert obs.instance_mask.dtype == np.int32
    assert math.isclose(obs.intrinsics.hfov_rad, math.radians(90))
    assert math.isclose(obs.camera_height, 1.5)


@pytest.mark.parametrize("hfov", [59.9, 150.1, -10, 200])
def test_hfov_out_of_range_is_a_user_error(hfov):
    with pytest.raises(UserError, match="hfov"):
        CameraConfig(hfov_deg=hfov)


@pytest.mark.parametrize("hfov", [60, 131, 150])
def test_hfov_in_range(hfov):
    camera = CameraConfig(width=1920, height=1080, hfov_deg=hfov)
    assert math.isclose(camera.intrinsics().hfov_rad, math.radians(hfov))
    expected_vfov = 2 * math.atan(math.tan(math.radians(hfov) / 2) * 1080 / 1920)
    assert math.isclose(camera.vfov_rad, expected_vfov)


def test_paper_vfov():
    assert abs(CameraConfig(width=1920, height=1080).vfov_deg - 101.97) < 0.01


def test_cam_to_world_axes():
    camera = CameraConfig(pitch_deg=25.0, height_m=1.5)
    t = camera.cam_to_world(Pose2D(1.0, 2.0, math.pi / 2))  # looking along +y
    forward, right, down = t[:3, 2], t[:3, 0], t[:3, 1]
    assert np.allclose(forward, [0, math.cos(math.radians(25)), -math.sin(math.radians(25))])
    assert np.allclose(right, [1, 0, 0])
    assert down[2] < 0 and np.allclose(np.cross(right, down), forward)
    assert np.allclose(t[:3, 3], [1.0, 2.0, 1.5])


def test_ray_batches_beyond_pybullets_limit(world):
    """More rays than one rayTestBatch takes: all answered, in order."""
    n = 20000
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    starts = np.tile([3.0, 2.5, 0.5], (n, 1))
    ends = starts + 20 * np.stack([np.cos(angles), np.sin(angles), np.zeros(n)], axis=1)
    hits = world.cast_rays(starts, ends)
    assert hits.hit.all()
    # every horizontal ray at 0.5 m from the room's middle ends on a wall or a piece of furniture
    reached = np.linalg.norm(hits.position[:, :2] - starts[:, :2], axis=1)
    assert (reached <= np.hypot(3.0, 2.5) + 0.01).all()
    east = np.argmin(np.abs(angles - 0.0))
    assert abs(hits.position[east, 0] - 5.95) < 1e-3  # nothing between the middle and the east wall
    assert world.instance_categories[int(hits.body[east])] == "wall"


@pytest.mark.skipif(
    __import__("os").environ.get("VLMNAV_TEST_EGL") != "1",
    reason="EGL needs libEGL (Mesa); set VLMNAV_TEST_EGL=1 to run",
)
def test_egl_renderer_depth_agrees_with_ray_casts():
    with PybulletWorld(scene_parts(furnished_room()), renderer="egl") as egl:
        obs = egl.render(Pose2D(0.8, 0.8, 0.6))
        assert obs.intrinsics.cy == obs.intrinsics.height / 2 - 0.5  # OpenGL's pixel centres
        for u, v in _hit_pixels(obs):
            cam = unproject(obs.intrinsics, u, v, obs.depth[v, u])
            point = obs.cam_to_world[:3, :3] @ cam + obs.cam_to_world[:3, 3]
            origin = obs.cam_to_world[:3, 3]
            direction = (point - origin) / np.linalg.norm(point - origin)
            hit = egl.cast_rays(origin[None], (origin + 40 * direction)[None]).position[0]
            assert np.linalg.norm(hit - point) < 0.01, (u, v)


@pytest.mark.parametrize("renderer", ["tiny", "gl"])
def test_only_pybullets_own_renderers_get_visual_shapes_made(renderer, monkeypatch):
    """The GL renderer draws the parts itself: its world makes no pybullet visual shape (ray
    casts and moves use the collision shapes: the tests above, with both renderers);
    TinyRenderer's world makes one a part."""
    import pybullet as pb

    skip_without_gl(renderer)
    made = []
    real = pb.createVisualShape
    monkeypatch.setattr(pb, "createVisualShape", lambda *a, **k: made.append(1) or real(*a, **k))
    parts = scene_parts(furnished_room())
    with PybulletWorld(parts, renderer=renderer) as world:
        assert world.renderer == renderer
        hits = world.cast_rays(np.array([[0.0, 0.0, 0.5]]), np.array([[0.0, 0.0, -1.0]]))
        assert hits.hit[0]  # the floor, by its collision shape
    assert (len(made) == 0) == (renderer == "gl"), (renderer, len(made))
