"""Rooms of a mesh home: one per annotated region (HM3D's `region` column), its type guessed from
what stands in it (a bed makes a bedroom, a toilet a bathroom ...), its bounds the rectangle
around its objects. A home without regions is one room around its whole floor."""

from __future__ import annotations

from collections import Counter
from typing import Sequence

from ..categories import room_label
from ..schema import Material, Room

FLOOR_MATERIAL = Material(color=(150, 150, 150))
ROOM_MARGIN_M = 0.5
# The first category found decides; the order goes from the most telling object to the least.
ROOM_EVIDENCE = (
    ("toilet", "bathroom"), ("bathtub", "bathroom"), ("shower", "bathroom"),
    ("bed", "bedroom"), ("wardrobe", "bedroom"), ("nightstand", "bedroom"),
    ("oven", "kitchen"), ("fridge", "kitchen"), ("counter", "kitchen"),
    ("sofa", "living_room"), ("tv", "living_room"), ("coffee_table", "living_room"), ("armchair", "living_room"),
    ("desk", "office"), ("table", "dining_room"), ("chair", "dining_room"),
)


def room_type(categories: Sequence[str]) -> str:
    present = set(categories)
    for category, kind in ROOM_EVIDENCE:
        if category in present:
            return kind
    return "hallway"


def region_rooms(members: dict[str, list[tuple[str, tuple[float, float, float, float]]]],
                 floor_bounds: tuple[float, float, float, float]) -> list[Room]:
    """`members`: room id -> [(category, footprint bounds)] of the objects in it."""
    if not members:
        return [Room("home", "living_room", floor_bounds, FLOOR_MATERIAL, name="home")]
    kinds = {room_id: room_type([c for c, _ in items]) for room_id, items in members.items()}
    counts = Counter(kinds.values())
    seen: Counter = Counter()
    rooms = []
    for room_id in sorted(members, key=_natural):
        kind = kinds[room_id]
        seen[kind] += 1
        name = room_label(kind) if counts[kind] == 1 else f"{room_label(kind)} {seen[kind]}"
        boxes = [b for _, b in members[room_id]]
        bounds = (min(b[0] for b in boxes) - ROOM_MARGIN_M, min(b[1] for b in boxes) - ROOM_MARGIN_M,
                  max(b[2] for b in boxes) + ROOM_MARGIN_M, max(b[3] for b in boxes) + ROOM_MARGIN_M)
        rooms.append(Room(room_id, kind, bounds, FLOOR_MATERIAL, name=name))
    return rooms


def _natural(text: str):
    digits = "".join(ch for ch in text if ch.isdigit())
    return (int(digits) if digits else -1, text)
