"""The bundled apartments: valid, furnished as a home, with true descriptions."""

from __future__ import annotations

import math
from collections import defaultdict

import pytest

from vlmnav_app.scenes.catalog import list_scenes, load_named
from vlmnav_app.scenes.categories import CATEGORIES, category
from vlmnav_app.scenes.colors import color_name
from vlmnav_app.scenes.schema import OBJECTNAV_CATEGORIES

from .helpers import assert_descriptions_true

NAMES = list_scenes()
HOME_ROOMS = {"living_room", "bedroom", "bathroom", "kitchen", "dining_room", "hallway", "office"}


def _area(room) -> float:
    x0, y0, x1, y1 = room.bounds
    return (x1 - x0) * (y1 - y0)


def test_at_least_five_bundled_apartments():
    assert len(NAMES) >= 5


@pytest.mark.parametrize("name", NAMES)
def test_apartment_size_rooms_and_doors(name):
    scene = load_named(name)
    assert len(scene.rooms) >= 3
    assert {room.type for room in scene.rooms} <= HOME_ROOMS
    assert 50 <= sum(_area(room) for room in scene.rooms) <= 120
    for room in scene.rooms:
        x0, y0, x1, y1 = room.bounds
        assert min(x1 - x0, y1 - y0) >= 1.2 and _area(room) >= 4.0, room.id
    doors = [door for wall in scene.walls for door in wall.doors]
    assert len(doors) >= len(scene.rooms) - 1
    assert all(door.width >= 0.8 for door in doors)


@pytest.mark.parametrize("name", NAMES)
def test_every_objectnav_category_in_a_room_where_it_belongs(name):
    scene = load_named(name)
    rooms = {room.id: room for room in scene.rooms}
    present = {obj.category for obj in scene.objects}
    assert set(OBJECTNAV_CATEGORIES) <= present
    for obj in scene.objects:  # toilet in the bathroom, bed in the bedroom, ...
        assert rooms[obj.room].type in category(obj.category).rooms, obj.id
    assert any(o.category == "toilet" and rooms[o.room].type == "bathroom" for o in scene.objects)
    assert any(o.category == "bed" and rooms[o.room].type == "bedroom" for o in scene.objects)


def test_at_least_fifteen_categories_across_the_bundled_scenes():
    used = {obj.category for name in NAMES for obj in load_named(name).objects}
    assert len(used) >= 15
    assert used <= set(CATEGORIES)


def _differ(a, b) -> bool:
    return color_name(a.color) != color_name(b.color) or any(
        abs(x - y) > 0.05 for x, y in zip(a.size, b.size)
    )


@pytest.mark.parametrize("name", NAMES)
def test_instances_that_a_goal_must_single_out_differ(name):
    scene = load_named(name)
    by_category = defaultdict(list)
    for obj in scene.objects:
        by_category[obj.category].append(obj)
    several = {c: objs for c, objs in by_category.items() if len(objs) > 1}
    # some categories come in several colours, some in several sizes
    assert any(len({color_name(o.color) for o in objs}) > 1 for objs in several.values())
    assert any(len({o.size for o in objs}) > 1 for objs in several.values())
    # chairs and plants sharing a room can each be told apart by colour or size
    for cat in ("chair", "plant"):
        by_room = defaultdict(list)
        for obj in by_category.get(cat, []):
            by_room[obj.room].append(obj)
        for objs in by_room.values():
            for i, a in enumerate(objs):
                for b in objs[i + 1:]:
                    assert _differ(a, b), (a.id, b.id)


# --- descriptions --------------------------------------------------------------------------

@pytest.mark.parametrize("name", NAMES)
def test_descriptions_name_colour_room_and_real_neighbours(name):
    assert_descriptions_true(load_named(name))


@pytest.mark.parametrize("name", NAMES)
def test_descriptions_are_one_sentence(name):
    for obj in load_named(name).objects:
        assert obj.description.endswith(".") and obj.description.count(".") == 1, obj.description
        assert obj.description[0].isupper()


def test_objects_face_into_their_rooms():
    """Wall-standing furniture has its back, not its front, to the nearest wall."""
    for name in NAMES:
        scene = load_named(name)
        rooms = {room.id: room for room in scene.rooms}
        for obj in scene.objects:
            if category(obj.category).placement != "wall" or obj.category in ("bathtub",):
                continue
            x0, y0, x1, y1 = rooms[obj.room].bounds
            yaw = math.radians(obj.yaw_deg)
            back = (obj.position[0] + math.sin(yaw) * obj.size[1] / 2, obj.position[1] - math.cos(yaw) * obj.size[1] / 2)
            front = (obj.position[0] - math.sin(yaw) * obj.size[1] / 2, obj.position[1] + math.cos(yaw) * obj.size[1] / 2)
            to_wall = lambda p: min(p[0] - x0, x1 - p[0], p[1] - y0, y1 - p[1])  # noqa: E731
            assert to_wall(back) <= to_wall(front) + 1e-6, (name, obj.id)
