"""A mesh home in the simulator: collisions, occupancy and geodesics from its triangles (door
open, walls and a low shelf blocking, the lintel and ceiling not), pybullet rays on the concave
mesh, instance masks per annotated object, vertex colours and base-colour textures in the GL
camera (and the TinyRenderer fallback), success regions. Fixture: tests/scenes/mesh_home_fixtures.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.scenes.mesh_home_fixtures import write_hm3d_home
from tests.sim.gl_support import skip_without_gl
from vlmnav_app.scenes.mesh_home import load_mesh_home
from vlmnav_app.scenes.parts import scene_parts
from vlmnav_app.sim import mesh_raster
from vlmnav_app.sim.camera import CameraConfig
from vlmnav_app.sim.env import NavEnv
from vlmnav_app.sim.motion import AgentBody
from vlmnav_app.sim.occupancy import OccupancyGrid
from vlmnav_app.sim.world import PybulletWorld
from vlmnav_app.types import Goal, Pose2D

SMALL = CameraConfig(width=160, height=96)


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    return load_mesh_home(write_hm3d_home(tmp_path_factory.mktemp("mesh_world"), semantic="texture"))


def _owner(scene, category):
    return next(o.id for o in scene.objects if o.category == category)


def test_moves_and_grid_follow_the_triangles(home):
    body = AgentBody(scene_parts(home))
    through = body.move(Pose2D(4.0, 2.5, 0.0), 0.0, 2.0)  # east through the door opening
    assert not through.collided and through.pose.x == pytest.approx(6.0)
    blocked = body.move(Pose2D(4.0, 1.0, 0.0), 0.0, 2.0)  # east into the inner wall
    assert blocked.collided and 4.7 < blocked.pose.x < 4.85
    grid = OccupancyGrid(scene_parts(home))
    assert grid.is_navigable(5.0, 2.5)  # under the lintel (2.05 m, above the agent's 1.5 m)
    assert not grid.is_navigable(5.0, 1.0)  # in the wall
    assert not grid.is_navigable(2.0, 0.6)  # in the sofa
    assert not grid.is_navigable(7.7, 4.3)  # under the shelf hanging at 1.0-1.2 m
    assert grid.is_navigable(6.5, 3.5) and grid.is_navigable(2.0, 2.5)
    assert not grid.is_navigable(9.0, 2.5)  # outside: no floor
    # the way into the bedroom goes through the door: longer than straight, shorter than round
    geodesic = grid.geodesic_distance((3.0, 4.0), (6.5, 4.0))
    assert 3.5 + 0.3 < geodesic < 3.5 + 2.5
    assert grid.components[grid.world_to_cell(2.0, 2.5)] == grid.components[grid.world_to_cell(6.5, 3.5)]


def test_rays_hit_the_concave_mesh(home):
    with PybulletWorld(scene_parts(home), camera=SMALL, renderer="tiny") as world:
        hits = world.cast_rays(np.array([[2.0, 2.5, 1.0], [2.0, 2.5, 0.5]]), np.array([[2.0, 2.5, 4.0], [2.0, -1.0, 0.5]]))
        assert world.instance_names[int(hits.body[0])] == "wall:mesh"  # the ceiling
        assert hits.position[0, 2] == pytest.approx(2.5, abs=1e-3)
        assert world.instance_names[int(hits.body[1])] == _owner(home, "sofa")  # the couch, front side
        assert hits.position[1, 1] == pytest.approx(1.05, abs=1e-3)


@pytest.mark.parametrize("renderer", ["gl", "tiny"])
def test_camera_masks_colours_and_textures(home, renderer):
    skip_without_gl(renderer)
    with PybulletWorld(scene_parts(home), camera=SMALL, renderer=renderer) as world:
        assert world.renderer == renderer
        obs = world.render(Pose2D(2.0, 2.9, -math.pi / 2))  # looking south at the couch
        sofa = world.body_of_owner[_owner(home, "sofa")]
        floor = world.body_of_owner["floor:mesh"]
        on_sofa, on_floor = obs.instance_mask == sofa, obs.instance_mask == floor
        assert on_sofa.sum() > 500 and on_floor.sum() > 500
        red = obs.rgb[on_sofa].astype(int).mean(axis=0)
        assert red[0] > 2 * red[1] and red[0] > 2 * red[2]  # the couch's vertex colour, lit
        assert obs.instance_categories[sofa] == "sofa"
        depth = obs.depth[on_sofa]
        assert np.isfinite(depth).all() and depth.min() > 0.5
        if renderer == "gl":  # the floor's checker texture: its two colours, not one flat one
            shades = obs.rgb[on_floor].astype(int).sum(axis=1)
            assert np.percentile(shades, 90) - np.percentile(shades, 10) > 60


def test_success_region_of_an_annotated_object(home):
    env = NavEnv(home, camera=SMALL)
    try:
        field = env.goal_field(Goal(kind="object", text="tv", category="tv"))
        assert not field.empty
        assert field.distance(2.0, 4.0) == 0.0  # in front of the TV, within 1 m, seeing it
        assert field.distance(6.5, 4.0) > 1.5  # the bedroom: round through the door
        obs, info = env.reset(seed=0, start=Pose2D(2.0, 2.5, math.pi / 2), goal=Goal(kind="object", text="bed", category="bed"))
        assert info["distance_to_goal"] > 1.0 and obs.rgb.shape == (96, 160, 3)
    finally:
        env.close()


def test_raster_kept_in_the_disk_cache(home, tmp_path, monkeypatch):
    monkeypatch.setenv("VLMNAV_CACHE_DIR", str(tmp_path))
    parts = [p for p in scene_parts(home) if p.owner == "wall:mesh"]
    mesh_raster._CACHE.clear()
    made = mesh_raster.raster_for(parts, 0.0, 1.5)
    assert len(list((tmp_path / mesh_raster.CACHE_KIND).glob("*.npz"))) == 1
    mesh_raster._CACHE.clear()
    read = mesh_raster.raster_for(parts, 0.0, 1.5)
    assert read is not made and np.array_equal(read.obstacle.value, made.obstacle.value)
    points = np.array([[4.0, 2.5], [5.0, 1.0]])
    assert np.allclose(read.obstacle_distance(points)[0], made.obstacle_distance(points)[0])
