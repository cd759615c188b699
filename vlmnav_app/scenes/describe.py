"""One-sentence descriptions of object instances, from colour, room, placement and neighbours.

"A grey three-seat sofa against a wall of the living room, next to the small plant in a blue pot
and the brown coffee table." The generator and the hand-made scenes' descriptions come from
`describe`. Descriptions only name neighbours that really stand close by in the same room
(`NEIGHBOUR_DISTANCE_M`, or `NEAR_DISTANCE_M` for "near").
"""

from __future__ import annotations

import math
from typing import Sequence

from .categories import describable
from .colors import color_name
from .geometry import gap, object_footprint
from .schema import ObjectInstance, Room

NEIGHBOUR_DISTANCE_M = 0.8  # gap between footprints for "next to"
NEAR_DISTANCE_M = 1.5  # gap for "near", used when nothing is next to it
WALL_DISTANCE_M = 0.25  # gap to a room edge for "against a wall"
MAX_NEIGHBOURS = 2


def article(phrase: str) -> str:
    return "an" if phrase[:1].lower() in "aeiou" else "a"


def object_name(obj: ObjectInstance, objects: Sequence[ObjectInstance] = ()) -> str:
    """"grey three-seat sofa"; with a size word when another instance of its category in the
    same room shares its colour, so that the name (with the room) singles it out."""
    word = color_name(obj.color)
    name = describable(obj.category).named(word)
    kind = _kind_word(obj)
    twins = [
        o for o in objects
        if o.id != obj.id and o.room == obj.room and o.category == obj.category and color_name(o.color) == word
    ]
    size = _size_word(obj, twins) if twins else ""
    if kind and obj.category != "plant":  # "grey three-seat sofa": the kind goes after the colour
        name = name.replace(word, f"{word} {kind}", 1)
    elif kind:
        size = size or kind
    return f"{size} {name}" if size else name


def _kind_word(obj: ObjectInstance) -> str:
    """A word that a person would use for this instance's build."""
    w, _, h = obj.size
    if obj.category == "sofa":
        return "three-seat" if w >= 1.9 else "two-seat"
    if obj.category == "bed":
        return "double" if w >= 1.3 else "single"
    if obj.category == "plant":
        return "tall" if h >= 1.3 else "small" if h <= 0.7 else ""
    return ""


def _size_word(obj: ObjectInstance, twins: Sequence[ObjectInstance]) -> str:
    heights = [o.size[2] for o in twins]
    if all(obj.size[2] > 1.15 * h for h in heights):
        return "tall"
    if all(obj.size[2] < h / 1.15 for h in heights):
        return "short"
    area = obj.size[0] * obj.size[1]
    areas = [o.size[0] * o.size[1] for o in twins]
    if all(area > 1.2 * a for a in areas):
        return "large"
    if all(area < a / 1.2 for a in areas):
        return "small"
    return ""


def placement(obj: ObjectInstance, room: Room) -> str:
    """"against a wall of", "in a corner of" or "in the middle of" (the room follows)."""
    footprint = object_footprint(obj)
    x0, y0, x1, y1 = room.bounds
    near_x = min(footprint[:, 0].min() - x0, x1 - footprint[:, 0].max()) < WALL_DISTANCE_M
    near_y = min(footprint[:, 1].min() - y0, y1 - footprint[:, 1].max()) < WALL_DISTANCE_M
    if near_x and near_y:
        return "in a corner of"
    if near_x or near_y:
        return "against a wall of"
    return "in the middle of"


def neighbours(obj: ObjectInstance, objects: Sequence[ObjectInstance], limit: float) -> list[tuple[float, ObjectInstance]]:
    """Other objects in the same room whose footprint is within `limit` metres, nearest first."""
    own = object_footprint(obj)
    reach = math.hypot(obj.size[0], obj.size[1]) / 2 + limit
    found = []
    for other in objects:
        if other.id == obj.id or other.room != obj.room:
            continue
        # footprints lie within their half diagonals of their centres: farther apart, the gap is over `limit`
        apart = math.hypot(other.position[0] - obj.position[0], other.position[1] - obj.position[1])
        if apart - math.hypot(other.size[0], other.size[1]) / 2 > reach:
            continue
        distance = gap(own, object_footprint(other))
        if distance <= limit:
            found.append((distance, other))
    found.sort(key=lambda item: (item[0], item[1].id))
    return found


def describe(obj: ObjectInstance, objects: Sequence[ObjectInstance], rooms: Sequence[Room]) -> str:
    room = next(r for r in rooms if r.id == obj.room)
    name = object_name(obj, objects)
    sentence = f"{article(name).capitalize()} {name} {placement(obj, room)} the {room.name}"
    close = neighbours(obj, objects, NEIGHBOUR_DISTANCE_M)
    relation = "next to"
    if not close:
        close, relation = neighbours(obj, objects, NEAR_DISTANCE_M), "near"
    named: list[str] = []
    for _, other in close:
        other_name = object_name(other, objects)
        if other_name != name and other_name not in named and not (
            other.category == obj.category and other_name == name
        ):
            named.append(other_name)
        if len(named) == MAX_NEIGHBOURS:
            break
    if named:
        sentence += f", {relation} " + " and ".join(f"the {n}" for n in named)
    return sentence + "."
