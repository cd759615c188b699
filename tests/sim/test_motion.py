"""Collision-checked moves of the agent's cylinder against real scene parts."""

from __future__ import annotations

import math

import numpy as np

import pytest

from vlmnav_app.scenes.parts import scene_parts
from vlmnav_app.sim.motion import AgentBody, AgentConfig
from vlmnav_app.types import Pose2D

from .small_scenes import box_room, two_rooms_with_door

RADIUS = 0.17
WALL_HALF = 0.05  # walls are 0.1 m thick, centred on the room bounds


@pytest.fixture(scope="module")
def room_body():
    return AgentBody(scene_parts(box_room(6.0, 5.0)))


def test_straight_into_a_wall_stops_at_the_radius(room_body):
    # The east wall's inner face is at x = 6 - 0.05; the centre must stop 0.17 m before it.
    result = room_body.move(Pose2D(3.0, 2.5, 0.0), 0.0, 5.0)
    assert result.collided
    face = 6.0 - WALL_HALF
    assert abs((face - result.pose.x) - RADIUS) < 0.01
    assert abs(result.pose.y - 2.5) < 1e-9
    assert math.isclose(result.distance_travelled, result.pose.x - 3.0, abs_tol=1e-9)


def test_straight_into_a_wall_stops_even_with_sliding_off(room_body):
    result = room_body.move(Pose2D(3.0, 2.5, 0.0), 0.0, 5.0, allow_slide=False)
    assert result.collided and abs((6.0 - WALL_HALF - result.pose.x) - RADIUS) < 0.01


def test_free_move_goes_the_whole_way(room_body):
    result = room_body.move(Pose2D(1.0, 1.0, 0.0), math.pi / 4, 2.0)
    assert not result.collided
    assert math.isclose(result.pose.x, 1.0 + math.sqrt(2), abs_tol=1e-9)
    assert math.isclose(result.pose.y, 1.0 + math.sqrt(2), abs_tol=1e-9)
    assert math.isclose(result.distance_travelled, 2.0)
    assert math.isclose(result.pose.yaw, math.pi / 4)


def test_diagonal_into_a_wall_slides_with_sliding(room_body):
    # 45 degrees towards the east wall from 0.5 m before contact: 0.5*sqrt(2) to the contact,
    # then the rest's tangential part (cos 45) carries it along +y.
    contact_x = 6.0 - WALL_HALF - RADIUS
    start = Pose2D(contact_x - 0.5, 1.0, math.pi / 4)
    r = 2.0
    result = room_body.move(start, 0.0, r, allow_slide=True)
    assert result.collided
    to_contact = 0.5 * math.sqrt(2)
    slide = (r - to_contact) * math.cos(math.pi / 4)
    assert abs(result.pose.x - contact_x) < 0.01
    assert abs(result.pose.y - (1.0 + 0.5 + slide)) < 0.01
    assert abs(result.distance_travelled - (to_contact + slide)) < 0.01
    assert math.isclose(result.pose.yaw, math.pi / 4)  # sliding does not turn the agent


def test_diagonal_into_a_wall_stops_without_sliding(room_body):
    contact_x = 6.0 - WALL_HALF - RADIUS
    start = Pose2D(contact_x - 0.5, 1.0, math.pi / 4)
    result = room_body.move(start, 0.0, 2.0, allow_slide=False)
    assert result.collided
    assert abs(result.pose.x - contact_x) < 0.01
    assert abs(result.pose.y - 1.5) < 0.01
    assert abs(result.distance_travelled - 0.5 * math.sqrt(2)) < 0.01


def test_sliding_stops_in_a_corner(room_body):
    contact = 6.0 - WALL_HALF - RADIUS  # both the east and the north walls (5 - ...)
    start = Pose2D(contact - 0.5, 5.0 - WALL_HALF - RADIUS - 1.0, math.pi / 4)
    result = room_body.move(start, 0.0, 5.0)
    assert result.collided
    assert abs(result.pose.x - contact) < 0.01
    assert abs(result.pose.y - (5.0 - WALL_HALF - RADIUS)) < 0.01


def test_turn_is_in_place(room_body):
    result = room_body.move(Pose2D(2.0, 2.0, 3.0), 0.5, 0.0)
    assert not result.collided and result.distance_travelled == 0.0
    assert (result.pose.x, result.pose.y) == (2.0, 2.0)
    assert math.isclose(result.pose.yaw, 3.5 - 2 * math.pi)  # wrapped into (-pi, pi]


def _room_with_column(radius: float = 0.4):
    """The box room plus one round column (an explicit part, independent of furniture builders)."""
    from vlmnav_app.scenes.parts import Part

    column = Part("cylinder", (2 * radius, 2 * radius, 0.75), (3.0, 2.5, 0.375), 0.0, (0.5, 0.4, 0.3), "table_1", "table")
    return AgentBody(scene_parts(box_room(6.0, 5.0)) + [column])


def test_sliding_follows_a_round_obstacle():
    # A round table in the way, hit well off-centre: the agent slides off it along the tangent
    # and gets past, keeping the tangential part of the rest of the motion.
    body = _room_with_column()
    offset, reach = 0.45, 0.4 + RADIUS
    start = Pose2D(1.5, 2.5 + offset, 0.0)
    slid = body.move(start, 0.0, 3.0)
    stopped = body.move(start, 0.0, 3.0, allow_slide=False)
    assert slid.collided and stopped.collided
    contact_x = 3.0 - math.sqrt(reach**2 - offset**2)
    assert abs(stopped.pose.x - contact_x) < 0.01
    rest = 3.0 - (contact_x - 1.5)
    normal_x = (contact_x - 3.0) / reach  # the motion (+x) against the contact normal
    tangential = rest * math.sqrt(1 - normal_x**2)
    assert abs(slid.distance_travelled - (contact_x - 1.5 + tangential)) < 0.01
    assert slid.pose.x > 3.0 and body.is_free(slid.pose.x, slid.pose.y)


def test_head_on_hit_keeps_only_the_tangential_part():
    """A hit near the centre of a round obstacle leaves little tangential motion."""
    body = _room_with_column()
    result = body.move(Pose2D(1.5, 2.6, 0.0), 0.0, 3.0)
    contact_x = 3.0 - math.sqrt((0.4 + RADIUS) ** 2 - 0.1**2)
    to_contact = contact_x - 1.5
    sin_angle = 0.1 / (0.4 + RADIUS)
    # at most the tangential part of the rest, (3 - to_contact) * sin, is added
    assert result.collided
    assert to_contact + 0.01 < result.distance_travelled <= to_contact + (3.0 - to_contact) * sin_angle + 0.01


def test_door_lets_the_agent_through_and_walls_do_not():
    body = AgentBody(scene_parts(two_rooms_with_door(door_offset=2.0, door_width=1.0)))
    through = body.move(Pose2D(3.0, 2.5, 0.0), 0.0, 2.0)
    assert not through.collided and math.isclose(through.pose.x, 5.0)
    blocked = body.move(Pose2D(3.0, 1.0, 0.0), 0.0, 2.0)
    assert blocked.collided and abs((4.0 - WALL_HALF - blocked.pose.x) - RADIUS) < 0.01


def _slab(owner, z0, z1, x):
    from vlmnav_app.scenes.parts import Part

    return Part("box", (0.4, 4.0, z1 - z0), (x, 2.5, (z0 + z1) / 2), 0.0, (0.5, 0.5, 0.5), owner, "shelf")


def test_thin_low_parts_block_and_parts_above_the_agent_do_not():
    """A 1 cm slab on the floor blocks (physical: the cylinder overlaps it); a shelf at head
    height blocks; a part entirely above the agent's 1.5 m does not."""
    base = scene_parts(box_room(6.0, 5.0))
    body = AgentBody(base + [_slab("rug", 0.0, 0.01, 2.0), _slab("shelf", 1.3, 1.45, 3.0), _slab("high", 1.55, 1.9, 4.0)])
    assert abs((2.0 - 0.2 - body.move(Pose2D(1.0, 2.5, 0.0), 0.0, 4.5).pose.x) - RADIUS) < 0.01
    shelf = body.move(Pose2D(2.5, 2.5, 0.0), 0.0, 4.5)
    assert abs((3.0 - 0.2 - shelf.pose.x) - RADIUS) < 0.01
    past = body.move(Pose2D(3.5, 2.5, 0.0), 0.0, 1.5)
    assert not past.collided


def test_ground_clearance_setting_passes_over_low_parts():
    base = scene_parts(box_room(6.0, 5.0))
    body = AgentBody(base + [_slab("rug", 0.0, 0.01, 2.0)], AgentConfig(ground_clearance_m=0.02))
    assert not body.move(Pose2D(1.0, 2.5, 0.0), 0.0, 2.0).collided


def test_custom_radius():
    body = AgentBody(scene_parts(box_room(6.0, 5.0)), AgentConfig(radius_m=0.3))
    result = body.move(Pose2D(3.0, 2.5, 0.0), 0.0, 5.0)
    assert abs((6.0 - WALL_HALF - result.pose.x) - 0.3) < 0.01


def test_the_nearest_rectangle_gives_the_all_pairs_numbers_bit_for_bit():
    """`_nearest_rect` works out the gradient for each point's nearest rectangle only: the same
    distance and gradient as `_rect_sdf` over every pair, then the nearest."""
    from vlmnav_app.sim import footprint as F

    rng = np.random.default_rng(0)
    for trial in range(200):
        k, n = int(rng.integers(1, 40)), int(rng.integers(1, 80))
        points, centres = rng.uniform(-5, 5, (k, 2)), rng.uniform(-5, 5, (n, 2))
        halves, angles = rng.uniform(0.05, 2, (n, 2)), rng.uniform(-np.pi, np.pi, n)
        axes = np.stack([np.cos(angles), np.sin(angles)], 1)
        if trial % 5 == 0:  # axis-aligned, some points on centres and edges (the gradient's ties)
            axes[:] = (1.0, 0.0)
            m = min(k, n)
            points[:m] = centres[:m] + (halves[:m] if trial % 10 == 0 else 0.0)
        d, g = F._rect_sdf(points, centres, halves, axes)
        nearest = np.argmin(d, axis=1)
        rows = np.arange(k)
        distance, gradient = F._nearest_rect(points, centres, halves, axes)
        assert np.array_equal(distance, d[rows, nearest]) and np.array_equal(gradient, g[rows, nearest])
