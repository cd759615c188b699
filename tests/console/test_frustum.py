"""Item 8 of issue 11: the agent's camera frustum in the 3D view poked through walls. Checked on
the real scene: the agent stands beside a wall, and the frustum the browser draws (from the
handle's own fov, aspect, scale and pose, as viser's client builds it) stays on this side."""

from __future__ import annotations

import math

import numpy as np
import viser.transforms as vtf

from vlmnav_app.types import Pose2D


def drawn_corners(frustum) -> np.ndarray:
    """viser's client (CameraFrustumVariants.tsx): half-height tan(fov / 2), half-width that
    times the aspect, depth 1, all times the scale, in OpenCV camera axes."""
    y = math.tan(frustum.fov / 2.0)
    x = y * frustum.aspect
    local = np.array([(sx * x, sy * y, 1.0) for sx in (-1, 1) for sy in (-1, 1)]) * frustum.scale
    return local @ vtf.SO3(np.asarray(frustum.wxyz)).as_matrix().T + np.asarray(frustum.position)


def pose_beside_a_wall(env, rng) -> Pose2D:
    """A free pose whose left or right side is at most 0.25 m from something tall (a wall) at the
    camera's height, facing along it."""
    height = env.camera.height_m
    for _ in range(5000):
        pose = env.occupancy.sample_pose(rng)
        for yaw in (0.0, math.pi / 2, math.pi, -math.pi / 2):
            if not env.body.is_free(pose.x, pose.y):
                continue
            side = np.array([(-math.sin(yaw), math.cos(yaw)), (math.sin(yaw), -math.cos(yaw))])
            starts = np.array([(pose.x, pose.y, height)] * 2)
            ends = starts + np.hstack([0.25 * side, np.zeros((2, 1))])
            if env.world.cast_rays(starts, ends).hit.any():
                return Pose2D(pose.x, pose.y, yaw)
    raise AssertionError("no pose beside a wall found")


def test_the_frustum_stays_on_this_side_of_a_wall_beside_the_agent(make_app):
    app = make_app(scene="compact_flat")
    env = app.session.stepper.env
    pose = pose_beside_a_wall(env, np.random.default_rng(0))
    app.session._begin(start=pose)  # the agent placed there, as a new episode from that start
    app.publish()
    frustum = app.scene_view._frustum
    corners = drawn_corners(frustum)
    camera = np.asarray(frustum.position)
    assert np.allclose(camera[:2], (pose.x, pose.y))
    hits = env.world.cast_rays(np.repeat(camera[None], 4, axis=0), corners)
    assert not hits.hit.any(), f"a frustum corner is behind a wall: {corners[hits.hit]}"
    assert frustum.scale >= 0.02  # shortened, not gone


def test_at_random_starts_the_frustum_is_clear_and_full_size_in_the_open(make_app):
    from vlmnav_app.web.scene_view import FRUSTUM_MAX_SCALE_M

    app = make_app(scene="compact_flat")
    env = app.session.stepper.env
    rng = np.random.default_rng(1)
    scales = []
    for _ in range(12):
        app.session._begin(start=env.occupancy.sample_pose(rng))
        app.publish()
        frustum = app.scene_view._frustum
        camera = np.asarray(frustum.position)
        assert not env.world.cast_rays(np.repeat(camera[None], 4, axis=0), drawn_corners(frustum)).hit.any()
        scales.append(frustum.scale)
    assert max(scales) == FRUSTUM_MAX_SCALE_M, scales  # in the open it keeps its size
