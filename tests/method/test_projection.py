import math

import numpy as np

from vlmnav_app.method import geometry as G
from vlmnav_app.method import projection
from vlmnav_app.method.proposer import Candidate, turn_around_candidate
from vlmnav_app.method.settings import ProjectionSettings
from vlmnav_app.types import Pose2D

from . import synthetic as S

P = ProjectionSettings()


def scene_obs(size=(640, 360)):
    return S.render(S.open_floor(), Pose2D(0, 0, 0), S.intrinsics(*size))


def test_drawable_excludes_the_4_percent_border():
    pixels = np.array([[10.0, 100.0], [30.0, 100.0], [320.0, 350.0], [320.0, 200.0]])
    ok = projection.drawable(pixels, np.ones(4, bool), 640, 360, P)
    assert ok.tolist() == [False, True, False, True]  # 4% of 640 = 25.6 px, of 360 = 14.4 px
    assert not projection.drawable(pixels[3:], np.zeros(1, bool), 640, 360, P)[0]


def test_annotate_draws_numbered_circles_at_endpoints_and_keeps_input():
    obs = scene_obs()
    pixels, _ = G.floor_point_pixel(obs.pose, np.radians([30.0, -30.0]), 1.5, obs.intrinsics, obs.cam_to_world)
    candidates = [
        Candidate(1, "move", math.radians(30), 1.5, pixel=tuple(pixels[0])),
        Candidate(2, "move", math.radians(-30), 1.5, pixel=tuple(pixels[1])),
        turn_around_candidate(),
    ]
    before = obs.rgb.copy()
    foot = G.foot_pixel(obs.pose, obs.intrinsics, obs.cam_to_world)
    image = projection.annotate(obs.rgb, candidates, foot, P, chosen=2)
    assert np.array_equal(obs.rgb, before)
    radius = projection.circle_radius(360, "1")
    for candidate, fill in ((candidates[0], (255, 255, 255)), (candidates[1], (0, 255, 0))):
        u, v = (int(round(c)) for c in candidate.pixel)
        ring = image[v - radius + 3, u]  # inside the circle, off the number
        assert tuple(ring) == fill
        assert tuple(image[v - radius, u]) != tuple(obs.rgb[v - radius, u])  # the red outline
    # the red line from the foot pixel runs to each endpoint: halfway down is red-ish
    u, v = (int(round(c)) for c in candidates[0].pixel)
    mid = ((u + foot[0]) / 2, min((v + foot[1]) / 2, 359))
    patch = image[int(mid[1]) - 2 : int(mid[1]) + 3, int(mid[0]) - 2 : int(mid[0]) + 3].reshape(-1, 3)
    assert any(p[0] > 200 and p[1] < 80 and p[2] < 80 for p in patch)


def test_turn_around_marker_at_the_left_edge():
    obs = scene_obs()
    plain = projection.annotate(obs.rgb, [], np.array([320.0, 500.0]), P)
    marked = projection.annotate(obs.rgb, [turn_around_candidate()], np.array([320.0, 500.0]), P)
    assert np.array_equal(plain, obs.rgb)
    changed = np.any(marked != obs.rgb, axis=-1)
    columns = np.flatnonzero(changed.any(axis=0))
    assert columns.max() < 640 * 0.35  # circle + "TURN AROUND" stay at the left
    rows = np.flatnonzero(changed.any(axis=1))
    assert rows.min() < 180 < rows.max()


def test_sizes_scale_with_image_height():
    small, large = projection.circle_radius(360, "3"), projection.circle_radius(1080, "3")
    assert 2.5 < large / small < 3.5


def test_pipeline_images():
    obs = scene_obs()
    mask = np.zeros((360, 640), bool)
    mask[200:, :] = True
    overlay = projection.floor_overlay(obs.rgb, mask)
    assert np.array_equal(overlay[:200], obs.rgb[:200]) and not np.array_equal(overlay[200:], obs.rgb[200:])
    rays = projection.draw_rays(obs.rgb, np.array([[[320.0, 400.0], [320.0, 250.0]], [[np.nan, np.nan], [0, 0]]]))
    r, g, b = rays[300, 320]
    assert g > 150 and r < 100 and b < 100  # green (anti-aliased)
    banner = projection.draw_banner(obs.rgb, "TERMINATING EPISODE")
    assert not np.array_equal(banner, obs.rgb)
    labelled = projection.annotate_points(obs.rgb, [(1, (100.0, 100.0)), (2, (500.0, 120.0))], (320.0, 359.0))
    assert tuple(labelled[100, 100]) != tuple(obs.rgb[100, 100])
