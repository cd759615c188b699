"""Semantic checks of a parsed scene: names, references, geometry and reachability.

`validate_scene` raises the first problem found as `SceneError(source, field, problem)`, checking
in the order a person would fix things: vocabulary and references, then room and wall geometry,
then each object against its room, the walls and the objects before it, then reachability.
"""

from __future__ import annotations

import difflib
import math
import re

from ..errors import SceneError
from .categories import CATEGORIES
from .geometry import inside_bounds, object_footprint, part_footprint, penetration, OVERLAP_TOLERANCE
from .parts import wall_parts
from .reachability import (
    ReachabilitySettings,
    distance_to_reachable,
    free_space,
    object_approach_distance,
    room_is_reachable,
)
from .schema import ROOM_TYPES, Scene

_ID = re.compile(r"^[A-Za-z0-9_.-]+$")
MIN_ROOM_SIDE_M = 0.8
# The reachability check rasterises the rooms at 5 cm: 100 m is 2000 x 2000 cells (a few MB),
# while 10 km would ask for gigabytes. Walls may reach a little past the rooms (outer walls do).
MAX_SCENE_SIDE_M = 100.0
WALL_MARGIN_M = 5.0
# Generous limits that keep the geometry's arithmetic finite (a 1e300 m thick wall overflowed).
MAX_WALL_THICKNESS_M = 2.0
MAX_HEIGHT_M = 20.0


def validate_scene(scene: Scene, settings: ReachabilitySettings = ReachabilitySettings()) -> None:
    source = scene.source or scene.name or "<scene>"
    _check_rooms(scene, source)
    _check_extent(scene, source)
    _check_walls(scene, source)
    _check_objects(scene, source)
    _check_reachability(scene, source, settings)


def _unknown(kind: str, value: str, known) -> str:
    close = difflib.get_close_matches(value, list(known), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown {kind} {value!r}{hint}; known: {', '.join(known)}"


def _check_id(source: str, field: str, value: str, seen: dict[str, int], section: str) -> None:
    if not _ID.match(value):
        raise SceneError(source, field, f"id {value!r} may hold only letters, digits, '_', '-' and '.'")
    if value in seen:
        raise SceneError(source, field, f"duplicate id {value!r} (also {section}[{seen[value]}])")


def _check_rooms(scene: Scene, source: str) -> None:
    seen: dict[str, int] = {}
    for i, room in enumerate(scene.rooms):
        _check_id(source, f"rooms[{i}].id", room.id, seen, "rooms")
        seen[room.id] = i
        if room.type not in ROOM_TYPES:
            raise SceneError(source, f"rooms[{i}].type", _unknown("room type", room.type, ROOM_TYPES))
        x0, y0, x1, y1 = room.bounds
        if x1 - x0 < MIN_ROOM_SIDE_M or y1 - y0 < MIN_ROOM_SIDE_M:
            raise SceneError(
                source, f"rooms[{i}].bounds",
                f"expected [xmin, ymin, xmax, ymax] with each side at least {MIN_ROOM_SIDE_M} m, got {list(room.bounds)}",
            )
        for j, other in enumerate(scene.rooms[:i]):
            ox0, oy0, ox1, oy1 = other.bounds
            overlap_x, overlap_y = min(x1, ox1) - max(x0, ox0), min(y1, oy1) - max(y0, oy0)
            if overlap_x > OVERLAP_TOLERANCE and overlap_y > OVERLAP_TOLERANCE:
                raise SceneError(
                    source, f"rooms[{i}].bounds",
                    f"overlaps rooms[{j}] ({other.id!r}) by {overlap_x:.2f} x {overlap_y:.2f} m",
                )


def _check_extent(scene: Scene, source: str) -> None:
    x0, y0, x1, y1 = scene.bounds()
    if x1 - x0 > MAX_SCENE_SIDE_M or y1 - y0 > MAX_SCENE_SIDE_M:
        first = scene.rooms[0].bounds
        # Name the room farthest from the first one: that is the one to fix (or a typo).
        farthest = max(
            range(len(scene.rooms)),
            key=lambda i: max(abs(a - b) for a, b in zip(scene.rooms[i].bounds, first)),
        )
        raise SceneError(
            source, f"rooms[{farthest}].bounds",
            f"the rooms span {x1 - x0:.4g} x {y1 - y0:.4g} m; a scene may span at most {MAX_SCENE_SIDE_M:g} m per side",
        )
    for i, wall in enumerate(scene.walls):
        if wall.thickness > MAX_WALL_THICKNESS_M:
            raise SceneError(source, f"walls[{i}].thickness", f"{wall.thickness:.4g} m; a wall is at most {MAX_WALL_THICKNESS_M:g} m thick")
        if wall.height > MAX_HEIGHT_M:
            raise SceneError(source, f"walls[{i}].height", f"{wall.height:.4g} m; a wall is at most {MAX_HEIGHT_M:g} m high")
        for key, (x, y) in (("start", wall.start), ("end", wall.end)):
            if not (x0 - WALL_MARGIN_M <= x <= x1 + WALL_MARGIN_M and y0 - WALL_MARGIN_M <= y <= y1 + WALL_MARGIN_M):
                raise SceneError(
                    source, f"walls[{i}].{key}",
                    f"[{x:.4g}, {y:.4g}] lies more than {WALL_MARGIN_M:g} m outside the rooms "
                    f"(they span [{x0:g}, {y0:g}, {x1:g}, {y1:g}])",
                )
    for i, obj in enumerate(scene.objects):
        if obj.size[2] > MAX_HEIGHT_M:
            raise SceneError(source, f"objects[{i}].size[2]", f"{obj.size[2]:.4g} m; an object is at most {MAX_HEIGHT_M:g} m high")


def _check_walls(scene: Scene, source: str) -> None:
    for i, wall in enumerate(scene.walls):
        length = math.hypot(wall.end[0] - wall.start[0], wall.end[1] - wall.start[1])
        if length < 1e-3:
            raise SceneError(source, f"walls[{i}].end", "a wall needs different start and end points")
        previous_end = -math.inf
        for k, door in sorted(enumerate(wall.doors), key=lambda item: item[1].offset):
            field = f"walls[{i}].doors[{k}]"
            if door.offset < -1e-6 or door.offset + door.width > length + 1e-6:
                raise SceneError(
                    source, f"{field}.offset",
                    f"opening {door.offset:g}..{door.offset + door.width:g} m lies outside the wall (length {length:.2f} m)",
                )
            if door.offset < previous_end - 1e-6:
                raise SceneError(source, f"{field}.offset", "overlaps another door of the same wall")
            previous_end = door.offset + door.width


def _check_objects(scene: Scene, source: str) -> None:
    rooms = {room.id: room for room in scene.rooms}
    walls = [(int(p.owner.split(":")[1]), p.position[2] - p.size[2] / 2, part_footprint(p)) for p in wall_parts(scene)]
    seen: dict[str, int] = {}
    footprints = []
    for i, obj in enumerate(scene.objects):
        field = f"objects[{i}]"
        _check_id(source, f"{field}.id", obj.id, seen, "objects")
        seen[obj.id] = i
        if obj.category not in CATEGORIES:
            raise SceneError(source, f"{field}.category", _unknown("category", obj.category, CATEGORIES))
        if obj.room not in rooms:
            raise SceneError(source, f"{field}.room", _unknown("room", obj.room, rooms))
        footprint = object_footprint(obj)
        room = rooms[obj.room]
        if not inside_bounds(footprint, room.bounds):
            raise SceneError(
                source, f"{field}.position",
                f"{obj.id!r} sticks out of its room {room.id!r} (bounds {list(room.bounds)})",
            )
        for wall_index, bottom, wall_footprint in walls:
            depth = penetration(footprint, wall_footprint)
            if bottom < obj.size[2] and depth > OVERLAP_TOLERANCE:
                raise SceneError(
                    source, f"{field}.position", f"{obj.id!r} cuts {depth:.2f} m into walls[{wall_index}]"
                )
        for j, other in enumerate(footprints):
            depth = penetration(footprint, other)
            if depth > OVERLAP_TOLERANCE:
                raise SceneError(
                    source, f"{field}.position",
                    f"{obj.id!r} overlaps objects[{j}] ({scene.objects[j].id!r}) by {depth:.2f} m "
                    "(objects stand on the floor and may not intersect)",
                )
        footprints.append(footprint)


def _check_reachability(scene: Scene, source: str, settings: ReachabilitySettings) -> None:
    space = free_space(scene, settings)
    first = scene.rooms[0]
    if not space.reachable.any():
        raise SceneError(
            source, "rooms[0]",
            f"room {first.id!r} has no floor where an agent of radius {settings.agent_radius_m} m can stand",
        )
    for i, room in enumerate(scene.rooms[1:], start=1):
        if not room_is_reachable(space, room.bounds):
            raise SceneError(
                source, f"rooms[{i}]",
                f"room {room.id!r} cannot be reached from {first.id!r} by an agent of radius "
                f"{settings.agent_radius_m} m (add a door of at least 0.8 m or move furniture out of the way)",
            )
    to_reachable = distance_to_reachable(space)
    for i, obj in enumerate(scene.objects):
        distance = object_approach_distance(space, object_footprint(obj), to_reachable)
        if distance > settings.approach_distance_m:
            raise SceneError(
                source, f"objects[{i}].position",
                f"{obj.id!r} cannot be approached: the nearest reachable floor is {distance:.2f} m away "
                f"(at most {settings.approach_distance_m} m)",
            )
