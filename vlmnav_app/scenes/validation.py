"""Semantic checks of a parsed scene: names, references, geometry and reachability.

`validate_scene` raises the first problem found as `SceneError(source, field, problem)`, checking
in the order a person would fix things: vocabulary and references, then room and wall geometry,
then each object against its room, the walls and the objects before it, then reachability.
"""

from __future__ import annotations

import difflib
import math
import re

import numpy as np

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
from .limits import SCENE_LIMITS, SceneLimits
from .schema import ROOM_TYPES, Scene
from .spatial import SpatialHash, bounding_box

_ID = re.compile(r"^[A-Za-z0-9_.-]+$")
HASH_CELL_M = 1.0  # the spatial hash's cell: about one piece of furniture


def validate_scene(scene: Scene, settings: ReachabilitySettings = ReachabilitySettings(),
                   limits: SceneLimits = SCENE_LIMITS) -> None:
    source = scene.source or scene.name or "<scene>"
    _check_counts(scene, source, limits)  # first: everything after grows with these
    _check_rooms(scene, source, limits)
    _check_extent(scene, source, limits)
    _check_walls(scene, source, limits)
    _check_objects(scene, source, limits)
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


def _check_counts(scene: Scene, source: str, limits: SceneLimits) -> None:
    for section, count, most in (("rooms", len(scene.rooms), limits.max_rooms),
                                 ("walls", len(scene.walls), limits.max_walls),
                                 ("objects", len(scene.objects), limits.max_objects)):
        if count > most:
            raise SceneError(source, section, f"{count} {section}; a scene may have at most {most}")
    for i, wall in enumerate(scene.walls):
        if len(wall.doors) > limits.max_doors_per_wall:
            raise SceneError(source, f"walls[{i}].doors",
                             f"{len(wall.doors)} doors; a wall may have at most {limits.max_doors_per_wall}")


def _check_rooms(scene: Scene, source: str, limits: SceneLimits) -> None:
    seen: dict[str, int] = {}
    placed = SpatialHash(HASH_CELL_M)
    for i, room in enumerate(scene.rooms):
        _check_id(source, f"rooms[{i}].id", room.id, seen, "rooms")
        seen[room.id] = i
        if room.type not in ROOM_TYPES:
            raise SceneError(source, f"rooms[{i}].type", _unknown("room type", room.type, ROOM_TYPES))
        x0, y0, x1, y1 = room.bounds
        if x1 - x0 < limits.min_room_side_m or y1 - y0 < limits.min_room_side_m:
            raise SceneError(
                source, f"rooms[{i}].bounds",
                f"expected [xmin, ymin, xmax, ymax] with each side at least {limits.min_room_side_m} m, got {list(room.bounds)}",
            )
        if x1 - x0 > limits.max_scene_side_m or y1 - y0 > limits.max_scene_side_m:
            raise SceneError(source, f"rooms[{i}].bounds",
                             f"a side of {max(x1 - x0, y1 - y0):.4g} m; a scene may span at most {limits.max_scene_side_m:g} m per side")
        for j in placed.near(room.bounds):
            ox0, oy0, ox1, oy1 = scene.rooms[j].bounds
            overlap_x, overlap_y = min(x1, ox1) - max(x0, ox0), min(y1, oy1) - max(y0, oy0)
            if overlap_x > OVERLAP_TOLERANCE and overlap_y > OVERLAP_TOLERANCE:
                raise SceneError(
                    source, f"rooms[{i}].bounds",
                    f"overlaps rooms[{j}] ({scene.rooms[j].id!r}) by {overlap_x:.2f} x {overlap_y:.2f} m",
                )
        placed.add(i, room.bounds)


def _check_extent(scene: Scene, source: str, limits: SceneLimits) -> None:
    x0, y0, x1, y1 = scene.bounds()
    if x1 - x0 > limits.max_scene_side_m or y1 - y0 > limits.max_scene_side_m:
        first = scene.rooms[0].bounds
        # Name the room farthest from the first one: that is the one to fix (or a typo).
        farthest = max(
            range(len(scene.rooms)),
            key=lambda i: max(abs(a - b) for a, b in zip(scene.rooms[i].bounds, first)),
        )
        raise SceneError(
            source, f"rooms[{farthest}].bounds",
            f"the rooms span {x1 - x0:.4g} x {y1 - y0:.4g} m; a scene may span at most {limits.max_scene_side_m:g} m per side",
        )
    area = sum((r.bounds[2] - r.bounds[0]) * (r.bounds[3] - r.bounds[1]) for r in scene.rooms)
    if area > limits.max_floor_area_m2:
        raise SceneError(source, "rooms", f"{area:.0f} m^2 of floor; a scene may have at most {limits.max_floor_area_m2:g} m^2")
    cells = math.ceil((x1 - x0) / limits.grid_cell_m) * math.ceil((y1 - y0) / limits.grid_cell_m)
    if cells > limits.max_grid_cells:
        raise SceneError(
            source, "rooms",
            f"the rooms span {x1 - x0:.4g} x {y1 - y0:.4g} m, {cells:,} grid cells of {limits.grid_cell_m:g} m; "
            f"a scene may span at most {limits.max_grid_cells:,} (e.g. {math.sqrt(limits.max_grid_cells) * limits.grid_cell_m:g} m square)",
        )
    margin = limits.wall_margin_m
    for i, wall in enumerate(scene.walls):
        if wall.thickness > limits.max_wall_thickness_m:
            raise SceneError(source, f"walls[{i}].thickness", f"{wall.thickness:.4g} m; a wall is at most {limits.max_wall_thickness_m:g} m thick")
        if wall.thickness < limits.min_wall_thickness_m:
            raise SceneError(source, f"walls[{i}].thickness", f"{wall.thickness:.4g} m; a wall is at least {limits.min_wall_thickness_m:g} m thick")
        if wall.height > limits.max_height_m:
            raise SceneError(source, f"walls[{i}].height", f"{wall.height:.4g} m; a wall is at most {limits.max_height_m:g} m high")
        for key, (x, y) in (("start", wall.start), ("end", wall.end)):
            if not (x0 - margin <= x <= x1 + margin and y0 - margin <= y <= y1 + margin):
                raise SceneError(
                    source, f"walls[{i}].{key}",
                    f"[{x:.4g}, {y:.4g}] lies more than {margin:g} m outside the rooms "
                    f"(they span [{x0:g}, {y0:g}, {x1:g}, {y1:g}])",
                )
    for i, obj in enumerate(scene.objects):
        _check_object_size(source, i, obj.size, limits)


def _check_object_size(source: str, index: int, size: tuple[float, float, float], limits: SceneLimits) -> None:
    for axis, value in enumerate(size):
        field = f"objects[{index}].size[{axis}]"
        if value < limits.min_object_side_m:
            raise SceneError(source, field, f"{value:.4g} m; each side of an object is at least {limits.min_object_side_m:g} m")
        most = limits.max_height_m if axis == 2 else limits.max_object_side_m
        if value > most:
            raise SceneError(source, field, f"{value:.4g} m; an object is at most {most:g} m "
                             + ("high" if axis == 2 else "wide or deep"))


def _check_walls(scene: Scene, source: str, limits: SceneLimits) -> None:
    for i, wall in enumerate(scene.walls):
        length = math.hypot(wall.end[0] - wall.start[0], wall.end[1] - wall.start[1])
        if length < limits.min_wall_length_m:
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


def _check_objects(scene: Scene, source: str, limits: SceneLimits) -> None:
    rooms = {room.id: room for room in scene.rooms}
    walls = [(int(p.owner.split(":")[1]), p.position[2] - p.size[2] / 2, part_footprint(p)) for p in wall_parts(scene)]
    wall_hash = SpatialHash(HASH_CELL_M)
    for k, (_, _, wall_footprint) in enumerate(walls):
        wall_hash.add(k, bounding_box(wall_footprint))
    seen: dict[str, int] = {}
    footprints: list[np.ndarray] = []
    placed = SpatialHash(HASH_CELL_M)  # the objects before this one
    for i, obj in enumerate(scene.objects):
        field = f"objects[{i}]"
        _check_id(source, f"{field}.id", obj.id, seen, "objects")
        seen[obj.id] = i
        if obj.category not in CATEGORIES:
            raise SceneError(source, f"{field}.category", _unknown("category", obj.category, CATEGORIES))
        if obj.room not in rooms:
            raise SceneError(source, f"{field}.room", _unknown("room", obj.room, rooms))
        footprint = object_footprint(obj)
        box = bounding_box(footprint)
        room = rooms[obj.room]
        if not inside_bounds(footprint, room.bounds):
            raise SceneError(
                source, f"{field}.position",
                f"{obj.id!r} sticks out of its room {room.id!r} (bounds {list(room.bounds)})",
            )
        for k in wall_hash.near(box):
            wall_index, bottom, wall_footprint = walls[k]
            if bottom >= obj.size[2]:
                continue  # a lintel above the object
            depth = penetration(footprint, wall_footprint)
            if depth > OVERLAP_TOLERANCE:
                raise SceneError(
                    source, f"{field}.position", f"{obj.id!r} cuts {depth:.2f} m into walls[{wall_index}]"
                )
        for j in placed.near(box):
            depth = penetration(footprint, footprints[j])
            if depth > OVERLAP_TOLERANCE:
                raise SceneError(
                    source, f"{field}.position",
                    f"{obj.id!r} overlaps objects[{j}] ({scene.objects[j].id!r}) by {depth:.2f} m "
                    "(objects stand on the floor and may not intersect)",
                )
        footprints.append(footprint)
        placed.add(i, box)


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
