"""Success regions: distance, line of sight, categories."""

from __future__ import annotations

import numpy as np
import pytest

from vlmnav_app.scenes.parts import scene_parts
from vlmnav_app.sim import OccupancyGrid, PybulletWorld, SuccessRegions
from vlmnav_app.sim.regions import RegionConfig

from .small_scenes import box_room, obj, two_rooms_with_door


@pytest.fixture(scope="module")
def split_room():
    """Two rooms with a door at y in [2, 3]; a plant against the dividing wall on the east
    side, well away from the door, and a second plant in the west room."""
    scene = two_rooms_with_door(door_offset=2.0, door_width=1.0)
    from dataclasses import replace

    scene = replace(
        scene,
        objects=scene.objects
        + (
            obj("plant_1", "plant", "east", 4.3, 0.6, (0.4, 0.4, 1.0), color=(40, 140, 50)),
            obj("plant_2", "plant", "west", 1.0, 4.0, (0.4, 0.4, 1.0), color=(40, 140, 50)),
        ),
    )
    parts = scene_parts(scene)
    world, grid = PybulletWorld(parts), OccupancyGrid(parts)
    yield SuccessRegions(world, grid), grid
    world.close()


def test_region_is_within_the_success_distance(split_room):
    regions, grid = split_room
    region = regions.instance("plant_2")
    xs, ys = grid.cell_centers()
    # the plant's footprint is within [0.8, 1.2] x [3.8, 4.2] (furniture stays inside its box)
    dx = np.maximum(np.abs(xs - 1.0) - 0.2, 0)
    dy = np.maximum(np.abs(ys - 4.0) - 0.2, 0)
    assert region.any()
    assert (np.hypot(dx, dy)[region] <= 1.0 + 1e-9).all()
    assert (grid.free[region]).all()


def test_walls_block_the_view(split_room):
    regions, grid = split_room
    region = regions.instance("plant_1")
    xs, ys = grid.cell_centers()
    east = region & (xs > 4.0)
    west = region & (xs < 4.0)
    assert east.sum() > 100
    # cells in the west room within 1 m of the plant, but behind the dividing wall (y < 1.5)
    behind = grid.free & (xs < 4.0) & (xs > 3.4) & (ys < 1.5)
    assert behind.any() and not (region & behind).any()
    assert not west.any()  # the door (y >= 2) is more than 1 m from the plant's footprint


def test_success_distance_setting(split_room):
    _, grid = split_room
    regions_small = SuccessRegions(split_room[0].world, grid, RegionConfig(success_distance_m=0.5))
    assert regions_small.instance("plant_2").sum() < split_room[0].instance("plant_2").sum()


def test_category_is_the_union(split_room):
    regions, _ = split_room
    both = regions.category("plant")
    assert np.array_equal(both, regions.instance("plant_1") | regions.instance("plant_2"))
    assert sorted(regions.instance_ids("plant")) == ["plant_1", "plant_2"]
    assert "wall:0" not in regions.instance_ids() and "floor:east" not in regions.instance_ids()


def test_an_object_hidden_inside_another_has_no_region():
    """A small box entirely inside a cabinet cannot be seen from anywhere."""
    from vlmnav_app.scenes.parts import Part

    parts = scene_parts(box_room(6.0, 5.0))
    cabinet = Part("box", (1.0, 1.0, 1.0), (3.0, 2.5, 0.5), 0.0, (0.4, 0.3, 0.2), "cabinet_1", "cabinet")
    hidden = Part("box", (0.2, 0.2, 0.2), (3.0, 2.5, 0.5), 0.0, (0.9, 0.1, 0.1), "cup_1", "cup")
    parts = parts + [cabinet, hidden]
    with PybulletWorld(parts) as world:
        regions = SuccessRegions(world, OccupancyGrid(parts))
        assert not regions.instance("cup_1").any()
        assert regions.instance("cabinet_1").any()
