import math

import numpy as np
import pytest

from vlmnav_app.method import geometry as G
from vlmnav_app.types import Pose2D

from . import synthetic as S

POSES = [Pose2D(0.0, 0.0, 0.0), Pose2D(3.2, -1.5, 2.1), Pose2D(-250.0, 1e3, -1.0)]


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("size", [(640, 360), (640, 480), (1920, 1080)])
def test_floor_pixel_floor_round_trip_within_one_pixel(pose, size):
    k = S.intrinsics(*size)
    c2w = G.camera_to_world(pose, 1.5, math.radians(25))
    thetas = np.radians(np.linspace(-60, 60, 25))
    for r in (0.8, 1.5, 3.0):
        pixels, in_front = G.floor_point_pixel(pose, thetas, r, k, c2w)
        assert in_front.all()
        rounded = np.rint(pixels)  # what a drawing or a mask lookup uses
        floor, hits = G.pixel_to_floor(rounded, k, c2w)
        assert hits.all()
        assert np.allclose(floor[:, 2], 0.0, atol=1e-9)
        again, _ = G.world_to_pixel(floor, k, c2w)
        assert np.abs(again - pixels).max() <= 1.0
        # and the floor point is recovered to within the ground size of a pixel
        expected = G.polar_to_world(pose, thetas, r)
        assert np.abs(floor[:, :2] - expected).max() < 0.05 * r


def test_backprojection_recovers_the_synthetic_scene():
    obs = S.render(S.room_corner(front=2.0, left=1.5), Pose2D(0, 0, 0))
    points = G.backproject(obs.depth, obs.intrinsics, obs.cam_to_world)
    floor = obs.instance_mask == 0
    assert np.abs(points[floor][:, 2]).max() < 1e-4
    front_wall = obs.instance_mask == 1
    assert np.allclose(points[front_wall][:, 0], 2.0, atol=1e-3)
    heights = G.heights(obs.depth, obs.intrinsics, obs.cam_to_world)
    assert np.allclose(heights[floor], 0.0, atol=1e-4)


def test_backprojection_leaves_missing_depth_non_finite():
    obs = S.render(S.open_floor(), Pose2D(0, 0, 0))
    sky = ~np.isfinite(obs.depth)
    assert sky.any()
    points = G.backproject(obs.depth, obs.intrinsics, obs.cam_to_world)
    assert not np.isfinite(points[sky]).all(axis=-1).any()


def test_polar_world_round_trip_and_conventions():
    pose = Pose2D(1.0, 2.0, math.pi / 2)  # facing +y
    x, y = G.polar_to_world(pose, math.radians(90), 1.0)  # + theta = left = -x here
    assert (x, y) == pytest.approx((0.0, 2.0))
    theta, r = G.world_to_polar(pose, x, y)
    assert (theta, r) == pytest.approx((math.pi / 2, 1.0))
    assert G.wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert G.wrap_angle(-math.pi) == pytest.approx(math.pi)


def test_foot_pixel_is_below_the_image_and_bearing_of_centre_is_zero():
    pose = Pose2D(0, 0, 0.3)
    k = S.intrinsics()
    c2w = G.camera_to_world(pose, 1.5, math.radians(25))
    foot = G.foot_pixel(pose, k, c2w)
    assert foot[1] > k.height and abs(foot[0] - k.cx) < 1e-6
    assert G.pixel_bearing((k.cx, k.cy + 50), pose, k, c2w) == pytest.approx(0.0, abs=1e-9)
    assert G.pixel_bearing((0, k.cy), pose, k, c2w) > 1.0  # the left edge is far left
