import math

import numpy as np
import pytest

from vlmnav_app.method.navigability import compute_navigability, corrupt_depth
from vlmnav_app.method.settings import NavigabilitySettings
from vlmnav_app.types import Pose2D

from . import synthetic as S

MODES = ["footprint", "ray", "floor-seg"]


def nav_for(scene, mode, pose=Pose2D(0, 0, 0), **settings):
    return compute_navigability(S.render(scene, pose), NavigabilitySettings(mode=mode, **settings))


def r_at(nav, degrees, safe=False):
    index = int(np.argmin(np.abs(nav.thetas - math.radians(degrees))))
    assert nav.usable[index]
    return float((nav.safe if safe else nav.r)[index])


@pytest.mark.parametrize("mode", MODES)
def test_usable_directions_cover_about_80_degrees_each_side(mode):
    nav = nav_for(S.open_floor(), mode)
    assert len(nav.thetas) == 60
    usable = np.degrees(nav.thetas[nav.usable])
    assert 70 < usable.max() < 90 and -90 < usable.min() < -70
    assert np.isnan(nav.r[~nav.usable]).all()


@pytest.mark.parametrize("mode", MODES)
def test_corridor_is_free_ahead_and_blocked_by_the_side_walls(mode):
    half = 0.6
    nav = nav_for(S.corridor(half_width=half), mode)
    assert r_at(nav, 0) > 3.5
    for degrees in (30, -30, 45, -45):
        wall = half / math.sin(math.radians(abs(degrees)))  # centre line meets the wall
        assert r_at(nav, degrees) < wall + 0.1


def test_footprint_keeps_the_body_off_the_walls_where_rays_do_not():
    half, clearance = 0.6, 0.17 + 0.03
    ray, footprint = nav_for(S.corridor(half_width=half), "ray"), nav_for(S.corridor(half_width=half), "footprint")
    for degrees in (20, -20, 30, -30):
        body_limit = (half - clearance) / math.sin(math.radians(abs(degrees)))
        assert r_at(footprint, degrees, safe=True) <= body_limit + 0.05
        assert r_at(ray, degrees, safe=True) > body_limit + 0.2  # one-pixel rays run to the wall itself
        # footprint's r is what a ray would measure there: the body's limit plus its clearance
        assert r_at(footprint, degrees) == pytest.approx(r_at(footprint, degrees, safe=True) + clearance)


@pytest.mark.parametrize("mode", MODES)
def test_room_corner_bounds_every_direction_by_its_walls(mode):
    nav = nav_for(S.room_corner(front=2.0, left=1.5), mode)
    for degrees in (-20, 0, 20):
        assert r_at(nav, degrees) == pytest.approx(2.0 / math.cos(math.radians(degrees)), abs=0.3 if mode != "footprint" else 0.45)
    assert r_at(nav, 60) < 1.8  # the left wall
    assert r_at(nav, -50) > 2.5  # open to the right


def test_open_floor_footprint_is_free_to_its_range():
    nav = nav_for(S.open_floor(), "footprint")
    ahead = nav.safe[nav.usable & (np.abs(nav.thetas) < math.radians(45))]
    assert np.allclose(ahead, NavigabilitySettings().max_range_m)
    assert np.array_equal(nav_for(S.open_floor(), "ray").safe, nav_for(S.open_floor(), "ray").r, equal_nan=True)


def test_obstacle_ahead_blocks_footprint_before_the_body_touches_it():
    box = S.Box((1.5, -0.3, 0.0), (2.0, 0.3, 0.5), "box")
    nav = nav_for(S.Scene([box]), "footprint")
    assert 1.0 < r_at(nav, 0, safe=True) <= 1.5 - 0.17
    assert r_at(nav, 40, safe=True) > 3.0


def test_low_obstacle_is_floor_for_rays_but_an_obstacle_for_footprint():
    step = S.Box((1.0, -0.5, 0.0), (1.4, 0.5, 0.1), "step")  # 10 cm: inside the paper's band
    assert r_at(nav_for(S.Scene([step]), "ray"), 0) > 3.0
    assert r_at(nav_for(S.Scene([step]), "footprint"), 0, safe=True) < 1.0 - 0.17


def test_floor_seg_uses_the_instance_mask_not_depth():
    obs = S.render(S.corridor(), Pose2D(0, 0, 0))
    broken = type(obs)(**{**obs.__dict__, "depth": np.full_like(obs.depth, np.nan)})
    seg = compute_navigability(broken, NavigabilitySettings(mode="floor-seg"))
    assert seg.floor_mask.sum() == (obs.instance_mask == 0).sum()
    assert r_at(seg, 0) > 3.5 and r_at(seg, 45) < 1.0


def test_depth_noise_is_seeded_and_changes_the_depth():
    depth = S.render(S.open_floor(), Pose2D(0, 0, 0)).depth
    settings = NavigabilitySettings(depth_noise_std=0.05, depth_dropout=0.1, depth_noise_seed=3)
    a, b = corrupt_depth(depth, settings, (3, 0)), corrupt_depth(depth, settings, (3, 0))
    c = corrupt_depth(depth, settings, (3, 1))
    assert np.array_equal(a, b, equal_nan=True)
    assert not np.array_equal(a, c, equal_nan=True)
    finite = np.isfinite(depth)
    assert 0.05 < np.isnan(a[finite]).mean() < 0.15
    assert corrupt_depth(depth, NavigabilitySettings(), 0) is depth


def test_depth_noise_needs_a_taller_floor_band_for_footprint():
    clean = nav_for(S.corridor(), "footprint")
    noisy = nav_for(S.corridor(), "footprint", depth_noise_std=0.01)
    assert r_at(noisy, 0) < r_at(clean, 0) - 1.0  # noisy floor points read as obstacles
    tolerant = nav_for(S.corridor(), "footprint", depth_noise_std=0.01, footprint_floor_max_height=0.08)
    assert abs(r_at(tolerant, 0) - r_at(clean, 0)) < 1.0


def test_outputs_for_the_pipeline_view():
    nav = nav_for(S.corridor(), "footprint")
    assert nav.floor_mask.shape == (360, 640) and nav.floor_mask.dtype == bool
    assert nav.ray_pixels.shape == (60, 2, 2)
    assert np.isfinite(nav.ray_pixels[nav.usable]).all()
    grid = nav.grid.image()
    assert grid.ndim == 3 and grid.dtype == np.uint8
    assert len(nav.usable_actions()) == int(nav.usable.sum())


SCENES = {"open floor": S.open_floor, "corridor": S.corridor, "room corner": S.room_corner, "demo room": S.demo_room}
VARIANTS = [{}, {"window": 1}, {"window": 9, "min_free_samples": 30}, {"max_floor_in_window": 0}, {"num_directions": 7},
            {"depth_dropout": 0.3, "depth_noise_std": 0.05}]


@pytest.mark.parametrize("scene", SCENES.values(), ids=SCENES.keys())
def test_the_rays_at_once_give_the_one_by_one_distances_bit_for_bit(scene):
    from dataclasses import replace

    from vlmnav_app.method import navigability as N

    compared = 0
    for pose in (Pose2D(0, 0, 0), Pose2D(0.4, -0.3, 0.7), Pose2D(1.0, 0.5, -2.5)):
        obs = S.render(scene(), pose)
        for variant in VARIANTS:
            settings = NavigabilitySettings(mode="ray", **variant)
            depth = N.corrupt_depth(obs.depth, settings, seed=(settings.depth_noise_seed, 3))
            thetas = N.direction_thetas(obs.intrinsics.hfov_rad, settings)
            probes, usable = N.probe_directions(obs, thetas, settings)
            floor = N.floor_mask_from_depth(depth, obs, settings)
            start = N.geometry.foot_pixel(obs.pose, obs.intrinsics, obs.cam_to_world)
            one, at_once = usable.copy(), usable.copy()
            a = N._ray_distances_one_by_one(obs, depth, floor, start, probes, one, replace(settings))
            b = N._ray_distances_at_once(obs, depth, floor, start, probes, at_once, settings)
            assert np.array_equal(a, b, equal_nan=True) and np.array_equal(one, at_once)
            compared += int(np.isfinite(a).sum())
    assert compared > 200
