"""The ceiling drawn into the no-hit pixels (sim/ceiling.py), with both renderers: its depth is
the ceiling plane's analytic depth, it covers exactly the pixels that hit no body, it changes
nothing else in the image, and navigability does not move."""

from __future__ import annotations

import numpy as np
import pytest

from vlmnav_app.method.navigability import compute_navigability
from vlmnav_app.method.settings import NavigabilitySettings
from vlmnav_app.scenes.catalog import load_named
from vlmnav_app.scenes.parts import scene_parts
from vlmnav_app.sim import CameraConfig, PybulletWorld
from vlmnav_app.sim.camera import unproject
from vlmnav_app.sim.ceiling import CeilingSettings, apply_ceiling, ceiling_colour, ceiling_height
from vlmnav_app.sim.motion import AgentConfig
from vlmnav_app.sim.occupancy import OccupancyGrid
from vlmnav_app.types import Pose2D

from .gl_support import skip_without_gl
from .small_scenes import box_room, furnished_room

CAMERAS = [CameraConfig(), CameraConfig(pitch_deg=0.0), CameraConfig(width=320, height=240, hfov_deg=90, pitch_deg=20)]


def _worlds(parts, renderer):
    return PybulletWorld(parts, renderer=renderer), PybulletWorld(parts, renderer=renderer, ceiling=None)


@pytest.fixture(scope="module", params=[(s, r) for s in ("furnished_room", "family_flat") for r in ("tiny", "gl")],
                ids=lambda p: f"{p[0]}-{p[1]}")
def pairs(request):
    """(with ceiling, without) observations of the same poses, one renderer."""
    scene_name, renderer = request.param
    skip_without_gl(renderer)
    scene = furnished_room() if scene_name == "furnished_room" else load_named(scene_name)
    parts = scene_parts(scene)
    rng = np.random.default_rng(3)
    grid = OccupancyGrid(parts, AgentConfig())
    poses = [grid.sample_pose(rng) for _ in range(3)]
    with_ceiling, without = _worlds(parts, renderer)
    try:
        assert with_ceiling.renderer == without.renderer == renderer
        yield [(with_ceiling.render(p, c), without.render(p, c)) for c in CAMERAS for p in poses], with_ceiling
    finally:
        with_ceiling.close()
        without.close()


def _ceiling_pixels(obs):
    return (obs.instance_mask == -1) & np.isfinite(obs.depth)


def test_ceiling_is_at_the_walls_height(pairs):
    _, world = pairs
    assert world.ceiling_height == pytest.approx(2.5)


def test_ceiling_depth_is_the_planes_analytic_depth(pairs):
    """Back-projected ceiling pixels lie on z = 2.5 (within 1 cm), in front of the camera."""
    observations, world = pairs
    seen = 0
    for obs, _ in observations:
        v, u = np.nonzero(_ceiling_pixels(obs))
        seen += len(u)
        if not len(u):
            continue
        depth = obs.depth[v, u].astype(float)
        points = unproject(obs.intrinsics, u, v, depth) @ obs.cam_to_world[:3, :3].T + obs.cam_to_world[:3, 3]
        assert (depth > 0).all()
        assert np.abs(points[:, 2] - world.ceiling_height).max() < 0.01
    assert seen > 1000  # the pitch-0 camera sees plenty of ceiling


def test_ceiling_covers_exactly_the_former_no_hit_pixels(pairs):
    """Enclosed scenes: every pixel that hits no body shows ceiling; every other pixel (and the
    whole mask) is what the renderer drew without a ceiling."""
    observations, _ = pairs
    for obs, raw in observations:
        no_hit = raw.instance_mask == -1
        assert np.isinf(raw.depth[no_hit]).all()
        assert np.array_equal(_ceiling_pixels(obs), no_hit)
        assert np.array_equal(obs.instance_mask, raw.instance_mask)
        assert np.array_equal(obs.depth[~no_hit], raw.depth[~no_hit])
        assert np.array_equal(obs.rgb[~no_hit], raw.rgb[~no_hit])


def test_ceiling_colour_is_neither_void_white_nor_dark(pairs):
    observations, world = pairs
    settings = world.ceiling
    for obs, _ in observations:
        colours = obs.rgb[_ceiling_pixels(obs)].astype(int)
        if len(colours):
            assert (colours <= np.array(settings.near_rgb)).all()
            assert (colours >= np.array(settings.far_rgb)).all()


@pytest.mark.parametrize("mode", ["footprint", "ray", "floor-seg"])
@pytest.mark.parametrize("renderer", ["tiny", "gl"])
def test_navigability_is_unchanged_by_the_ceiling(mode, renderer):
    """Ceiling points lie above the agent (2.5 m > 1.5 m) and off the floor band: neither an
    obstacle nor free floor, exactly as the no-hit pixels were."""
    skip_without_gl(renderer)
    scene = load_named("family_flat")
    parts = scene_parts(scene)
    grid = OccupancyGrid(parts, AgentConfig())
    rng = np.random.default_rng(11)
    poses = [grid.sample_pose(rng) for _ in range(4)]
    settings = NavigabilitySettings(mode=mode)
    with_ceiling, without = _worlds(parts, renderer)
    try:
        for pose in poses:
            obs, raw = with_ceiling.render(pose), without.render(pose)
            assert _ceiling_pixels(obs).any(), pose
            a, b = compute_navigability(obs, settings), compute_navigability(raw, settings)
            assert np.array_equal(a.usable, b.usable)
            assert np.array_equal(a.r, b.r, equal_nan=True), pose
            assert np.array_equal(a.floor_mask, b.floor_mask)
            if mode == "footprint":
                assert np.array_equal(a.grid.free, b.grid.free) and np.array_equal(a.grid.obstacle, b.grid.obstacle)
    finally:
        with_ceiling.close()
        without.close()


def test_ceiling_follows_the_walls_height():
    scene = box_room()
    parts = [p if p.category != "wall" else _taller(p, 3.2) for p in scene_parts(scene)]
    assert ceiling_height(parts) == pytest.approx(3.2)
    with PybulletWorld(parts, renderer="tiny") as world:
        obs = world.render(Pose2D(3.0, 2.5, 0.0), CameraConfig(pitch_deg=0.0))
    v, u = np.nonzero(_ceiling_pixels(obs))
    points = unproject(obs.intrinsics, u, v, obs.depth[v, u]) @ obs.cam_to_world[:3, :3].T + obs.cam_to_world[:3, 3]
    assert len(u) > 1000 and np.abs(points[:, 2] - 3.2).max() < 0.01


def test_no_walls_no_ceiling_and_downward_void_stays_void():
    """Without walls there is no ceiling height; with one wall, a ray that goes down past the
    floor's edge still hits nothing (inf depth, background), while rising rays meet the plane."""
    floor_only = [p for p in scene_parts(box_room()) if p.category == "floor"]
    assert ceiling_height(floor_only) is None
    with PybulletWorld(floor_only, renderer="tiny") as world:
        obs = world.render(Pose2D(3.0, 2.5, 0.0), CameraConfig(pitch_deg=0.0))
    assert not _ceiling_pixels(obs).any() and np.isinf(obs.depth[obs.instance_mask == -1]).all()

    one_wall = floor_only + [p for p in scene_parts(box_room()) if p.owner == "wall:0"][:1]
    with PybulletWorld(one_wall, renderer="tiny") as world:
        obs = world.render(Pose2D(3.0, 2.5, 0.0), CameraConfig(pitch_deg=0.0))
    no_hit = obs.instance_mask == -1
    rows = np.arange(obs.depth.shape[0])[:, None] * np.ones(obs.depth.shape[1], bool)
    below = rows > obs.intrinsics.cy + 1  # rays that go down (pitch 0)
    assert (no_hit & below).any() and np.isinf(obs.depth[no_hit & below]).all()
    assert (obs.rgb[no_hit & below] == 255).all()
    assert _ceiling_pixels(obs)[~below].any()


def test_ceiling_settings_change_the_colour():
    scene = box_room()
    dark = CeilingSettings(near_rgb=(100, 0, 0), far_rgb=(100, 0, 0))
    with PybulletWorld(scene_parts(scene), renderer="tiny", ceiling=dark) as world:
        obs = world.render(Pose2D(3.0, 2.5, 0.0), CameraConfig(pitch_deg=0.0))
    assert (obs.rgb[_ceiling_pixels(obs)] == (100, 0, 0)).all()


def test_ceiling_draws_the_same_into_strided_images_and_pixel_by_pixel(pairs):
    """The renderers' images are C-contiguous and are drawn into through flat views; a strided
    image (a view into a larger one) gets the same drawing, and every ceiling pixel's depth and
    colour are the plane's, computed here one pixel at a time."""
    observations, world = pairs
    checked = 0
    for obs, raw in observations:
        args = (raw.intrinsics, raw.cam_to_world, world.ceiling_height, 10.0, world.ceiling)
        rgb, depth = raw.rgb.copy(), raw.depth.copy()
        drawn = apply_ceiling(rgb, depth, raw.instance_mask, *args)
        wide_rgb, wide_depth = np.zeros((*raw.depth.shape, 2, 3), np.uint8), np.zeros((*raw.depth.shape, 2), np.float32)
        strided_rgb, strided_depth = wide_rgb[:, :, 1], wide_depth[:, :, 1]
        strided_rgb[...], strided_depth[...] = raw.rgb, raw.depth
        assert not strided_rgb.flags.c_contiguous and not strided_depth.flags.c_contiguous
        assert np.array_equal(apply_ceiling(strided_rgb, strided_depth, raw.instance_mask, *args), drawn)
        assert np.array_equal(strided_rgb, rgb) and np.array_equal(strided_depth, depth)
        k, rotation, origin = raw.intrinsics, raw.cam_to_world[:3, :3], raw.cam_to_world[:3, 3]
        v, u = np.nonzero(drawn)
        rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones(len(u))], axis=1) @ rotation.T
        t = (world.ceiling_height - origin[2]) / rays[:, 2]
        assert np.allclose(depth[v, u], t, rtol=1e-6)
        expected = ceiling_colour(np.hypot(rays[:, 0] * t, rays[:, 1] * t), world.ceiling).astype(int)
        assert (np.abs(rgb[v, u].astype(int) - expected) <= 1).all()  # another order of operations
        checked += len(u)
    assert checked > 1000


def _taller(part, top):
    from dataclasses import replace

    z0 = part.position[2] - part.size[2] / 2
    if part.position[2] + part.size[2] / 2 < 2.5 - 1e-6:  # a door's jambs stay as they are
        return part
    return replace(part, size=(part.size[0], part.size[1], top - z0), position=(*part.position[:2], (z0 + top) / 2))
