"""Occupancy grid and geodesics on small scenes with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vlmnav_app.scenes.parts import scene_parts
from vlmnav_app.sim.motion import AgentBody
from vlmnav_app.sim.occupancy import GeodesicField, OccupancyGrid, link_offsets, segment_cells

from .small_scenes import box_room, l_corridor, two_rooms_with_door

RADIUS, WALL_HALF = 0.17, 0.05


def l_corridor_length(a, b, corner, radius):
    """Shortest path from a to b round a convex corner inflated to a circle of `radius`:
    tangent, arc, tangent (computed by hand; the path turns by the arc's angle)."""
    ca, cb = np.subtract(a, corner), np.subtract(b, corner)
    la, lb = np.linalg.norm(ca), np.linalg.norm(cb)
    between = math.acos(ca @ cb / (la * lb))
    wrap = 2 * math.pi - between  # the path passes on the free side of the corner
    arc = wrap - math.acos(radius / la) - math.acos(radius / lb)
    return math.sqrt(la**2 - radius**2) + math.sqrt(lb**2 - radius**2) + radius * arc


def test_l_corridor_geodesic_within_3_percent():
    grid = OccupancyGrid(scene_parts(l_corridor(arm=6.0, width=1.2)))
    a, b = (1.0, 0.6), (5.4, 5.0)
    # the inner corner's wall boxes end at (4.8 + 0.05, 1.2 - 0.05)
    expected = l_corridor_length(a, b, (4.85, 1.15), RADIUS)
    measured = grid.geodesic_distance(a, b)
    assert abs(measured / expected - 1) < 0.03, (measured, expected)
    assert measured > math.dist(a, b) * 1.02  # it really goes round the corner


@pytest.mark.parametrize("target", [(9.0, 9.0), (9.0, 3.0), (9.0, 1.9), (5.55, 7.77)])
def test_open_space_geodesic_is_nearly_euclidean(target):
    grid = OccupancyGrid(scene_parts(box_room(10.0, 10.0)))
    d = grid.geodesic_distance((1.0, 1.0), target)
    straight = math.dist((1.0, 1.0), target)
    assert straight <= d + 1e-6 and d / straight - 1 < 0.014  # 32-connected: <= 1.3 % + interp.


def test_free_cells_are_inflated_by_the_radius():
    grid = OccupancyGrid(scene_parts(box_room(6.0, 5.0)))
    xs, ys = grid.cell_centers()
    inner = (xs > WALL_HALF + RADIUS + 0.001) & (xs < 6 - WALL_HALF - RADIUS - 0.001)
    inner &= (ys > WALL_HALF + RADIUS + 0.001) & (ys < 5 - WALL_HALF - RADIUS - 0.001)
    assert np.array_equal(grid.free, inner)


def test_grid_agrees_with_the_motion_check():
    parts = scene_parts(two_rooms_with_door())
    grid, body = OccupancyGrid(parts), AgentBody(parts)
    rng = np.random.default_rng(3)
    for _ in range(300):
        x, y = rng.uniform(0, 8), rng.uniform(0, 5)
        assert grid.is_navigable(x, y) == body.is_free(*grid.cell_to_world(*grid.world_to_cell(x, y)))


def test_door_connects_the_rooms_and_a_closed_wall_does_not():
    open_grid = OccupancyGrid(scene_parts(two_rooms_with_door(door_offset=2.0, door_width=1.0)))
    a, b = (3.0, 0.6), (5.0, 0.6)
    # Up to the door's lower jamb (corners (4 -+ 0.05, 2.0), inflated to circles of RADIUS),
    # over both corners, and down again: tangent + arc to the top of the first circle, 0.1 m
    # across, and the mirror image.
    corner = np.array([4.0 - WALL_HALF, 2.0])
    offset = np.subtract(a, corner)
    la = np.linalg.norm(offset)
    tangent_angle = math.atan2(offset[1], offset[0]) % (2 * math.pi) - math.acos(RADIUS / la)
    arc = RADIUS * (tangent_angle - math.pi / 2)
    expected = 2 * (math.sqrt(la**2 - RADIUS**2) + arc) + 2 * WALL_HALF
    d = open_grid.geodesic_distance(a, b)
    assert abs(d / expected - 1) < 0.02, (d, expected)
    closed = OccupancyGrid(scene_parts(two_rooms_with_door(door_width=0.3)))  # narrower than 0.34
    assert math.isinf(closed.geodesic_distance(a, b))
    assert closed.components[closed.world_to_cell(*a)] != closed.components[closed.world_to_cell(*b)]


def test_world_cell_round_trip():
    grid = OccupancyGrid(scene_parts(box_room(6.0, 5.0)))
    row, col = grid.world_to_cell(2.51, 1.26)
    x, y = grid.cell_to_world(row, col)
    assert abs(x - 2.51) <= grid.cell / 2 and abs(y - 1.26) <= grid.cell / 2
    assert grid.world_to_cell(x, y) == (row, col)


def test_geodesic_field_region():
    grid = OccupancyGrid(scene_parts(box_room(6.0, 5.0)))
    xs, ys = grid.cell_centers()
    region = np.hypot(xs - 4.0, ys - 2.5) <= 0.5
    field = GeodesicField.to_region(grid, region)
    assert field.in_region(4.0, 2.5) and field.distance(4.0, 2.5) == 0.0
    assert not field.in_region(1.0, 2.5)
    assert abs(field.distance(1.0, 2.5) - 2.5) < 0.06  # to the disc's edge, within a cell


def test_sampling_is_seeded_and_navigable():
    grid = OccupancyGrid(scene_parts(two_rooms_with_door()))
    a = [grid.sample_pose(np.random.default_rng(7)) for _ in range(3)]
    b = [grid.sample_pose(np.random.default_rng(7)) for _ in range(3)]
    assert a == b
    rng = np.random.default_rng(1)
    for _ in range(50):
        pose = grid.sample_pose(rng)
        assert grid.is_navigable(pose.x, pose.y) and -math.pi <= pose.yaw <= math.pi


def test_link_geometry():
    assert len(link_offsets()) == 32
    assert set(segment_cells(1, 1)) == {(0, 0), (0, 1), (1, 0), (1, 1)}  # no corner cutting
    assert segment_cells(1, 0) == [(0, 0), (1, 0)]
