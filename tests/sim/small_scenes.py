"""Small scenes built in code for the simulator's tests: a box room, a corridor, an L-shaped
corridor and a room split by a wall with a door."""

from __future__ import annotations

from vlmnav_app.scenes.schema import Door, Material, ObjectInstance, Room, Scene, Wall

WALL = Material(color=(200, 195, 185))
FLOOR = Material(color=(150, 120, 90), texture="wood", texture_scale=1.0)


def _box_walls(x0: float, y0: float, x1: float, y1: float, doors=None) -> list[Wall]:
    doors = doors or {}
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    return [
        Wall(start=corners[i], end=corners[(i + 1) % 4], material=WALL, doors=tuple(doors.get(i, ())))
        for i in range(4)
    ]


def obj(id: str, category: str, room: str, x: float, y: float, size, yaw_deg: float = 0.0, color=(60, 90, 160)):
    return ObjectInstance(
        id=id, category=category, room=room, position=(x, y), yaw_deg=yaw_deg,
        size=tuple(size), color=color, description=f"a {category}",
    )


def box_room(width: float = 6.0, depth: float = 5.0, objects=()) -> Scene:
    """One room [0, width] x [0, depth] with four walls (centre lines on the bounds)."""
    room = Room(id="room", type="living_room", bounds=(0.0, 0.0, width, depth), floor=FLOOR)
    return Scene(name="box_room", rooms=(room,), walls=tuple(_box_walls(0, 0, width, depth)), objects=tuple(objects))


def furnished_room() -> Scene:
    return box_room(
        objects=[
            obj("sofa_1", "sofa", "room", 4.5, 1.0, (2.0, 0.9, 0.8), color=(160, 60, 60)),
            obj("tv_1", "tv", "room", 5.7, 3.5, (0.15, 1.2, 1.3), color=(30, 30, 30)),
            obj("plant_1", "plant", "room", 1.0, 4.0, (0.5, 0.5, 1.2), color=(40, 140, 50)),
            obj("chair_1", "chair", "room", 3.0, 3.0, (0.5, 0.5, 0.9), yaw_deg=30, color=(120, 80, 40)),
        ]
    )


def corridor(length: float = 8.0, width: float = 1.2) -> Scene:
    room = Room(id="hall", type="hallway", bounds=(0.0, 0.0, length, width), floor=FLOOR)
    return Scene(name="corridor", rooms=(room,), walls=tuple(_box_walls(0, 0, length, width)), objects=())


def l_corridor(arm: float = 6.0, width: float = 1.2) -> Scene:
    """An L: a horizontal arm [0, arm] x [0, width] and a vertical arm [arm - width, arm] x
    [0, arm], walls on the outline (wall centre lines on the outline)."""
    a, w = arm, width
    rooms = (
        Room(id="east", type="hallway", bounds=(0.0, 0.0, a, w), floor=FLOOR),
        Room(id="north", type="hallway", bounds=(a - w, w, a, a), floor=FLOOR),
    )
    outline = [(0, 0), (a, 0), (a, a), (a - w, a), (a - w, w), (0, w)]
    walls = tuple(
        Wall(start=outline[i], end=outline[(i + 1) % len(outline)], material=WALL) for i in range(len(outline))
    )
    return Scene(name="l_corridor", rooms=rooms, walls=walls, objects=())


def two_rooms_with_door(door_offset: float = 2.0, door_width: float = 1.0) -> Scene:
    """[0, 8] x [0, 5] split at x = 4 by a wall with a door; a sofa in the east room."""
    rooms = (
        Room(id="west", type="bedroom", bounds=(0.0, 0.0, 4.0, 5.0), floor=FLOOR),
        Room(id="east", type="living_room", bounds=(4.0, 0.0, 8.0, 5.0), floor=FLOOR),
    )
    walls = _box_walls(0, 0, 8, 5) + [
        Wall(start=(4.0, 0.0), end=(4.0, 5.0), material=WALL, doors=(Door(offset=door_offset, width=door_width),))
    ]
    objects = (obj("sofa_1", "sofa", "east", 6.5, 1.0, (2.0, 0.9, 0.8), color=(160, 60, 60)),)
    return Scene(name="two_rooms", rooms=rooms, walls=tuple(walls), objects=objects)
