"""What both layouts of the generator share (generate.py's classic treemap and variety.py's
varied one): the settings, the room programme, the slicing of a rectangle into rooms, which rooms
can share a door, and the doors themselves. Below both, so that neither imports the other."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .layout import DoorRequest, shared_edge
from .variety_settings import LAYOUTS, VarietySettings

Bounds = tuple[float, float, float, float]


@dataclass(frozen=True)
class GeneratorSettings:
    door_width_m: float = 0.9
    door_margin_m: float = 0.25  # an opening starts at least this far from a wall's corner
    door_clearance_m: float = 0.9  # kept free of furniture on both sides of a door
    min_area_m2: float = 50.0
    max_area_m2: float = 120.0
    aspect_range: tuple[float, float] = (1.0, 1.6)  # apartment outline, long side / short side
    max_room_aspect: float = 2.6
    grid_m: float = 0.05  # room coordinates snap to this
    attempts: int = 60
    wall_color: tuple[int, int, int] = (236, 232, 224)
    # target area ranges per room type, m^2
    areas: dict[str, tuple[float, float]] = field(
        default_factory=lambda: {
            "living_room": (22.0, 30.0),
            "kitchen": (9.0, 14.0),
            "bathroom": (5.0, 8.0),
            "bedroom": (11.0, 16.0),
            "dining_room": (10.0, 14.0),
            "office": (7.0, 10.0),
        }
    )
    min_side_m: dict[str, float] = field(
        default_factory=lambda: {"bathroom": 1.9, "office": 2.4, "kitchen": 2.5}
    )
    # "classic": the treemap above, unchanged since the first generator (same seed, same file);
    # "varied": hallways, hub rooms with several doors, open plans and rooms of very different
    # proportions (`variety.py`, tuned by `variety`).
    layout: str = "classic"
    variety: VarietySettings = field(default_factory=VarietySettings)

    def __post_init__(self) -> None:
        if self.layout not in LAYOUTS:
            raise ValueError(f"layout: expected one of {', '.join(LAYOUTS)}, got {self.layout!r}")


DEFAULT_MIN_SIDE_M = 2.8
OPTIONAL_ROOMS = ("bedroom", "dining_room", "office")


class Retry(Exception):
    """This draw did not work out; draw again."""


def programme(rng: np.random.Generator, settings: GeneratorSettings) -> list[tuple[str, float]]:
    rooms = ["living_room", "kitchen", "bathroom", "bedroom"]
    extra = int(rng.integers(0, 4))
    rooms += [str(t) for t in rng.choice(OPTIONAL_ROOMS, size=extra, replace=False)]
    return [(t, float(rng.uniform(*settings.areas[t]))) for t in rooms]


def split_rooms(rect: Bounds, items: list[tuple], settings: GeneratorSettings, badness=None) -> tuple[float, list[tuple[str, Bounds]]]:
    """The slicing of `rect` for `items` ((room type, area, ...) in this order) whose worst room
    is best: every cut (between items[:k] and items[k:], across x or y) is tried, recursively.
    `badness(rect, item)` scores one room (default: `_room_badness`). Returns (badness of its
    worst room, rooms)."""
    if badness is None:
        badness = lambda rect, item: _room_badness(rect, item[0], settings)  # noqa: E731
    if len(items) == 1:
        return badness(rect, items[0]), [(items[0][0], rect)]
    total = sum(item[1] for item in items)
    best: tuple[float, list[tuple[str, Bounds]]] = (math.inf, [])
    for k in range(1, len(items)):
        share = sum(item[1] for item in items[:k]) / total
        for vertical in (True, False):
            first, second = _cut(rect, share, vertical, settings.grid_m)
            left = split_rooms(first, items[:k], settings, badness)
            if left[0] >= best[0]:
                continue
            right = split_rooms(second, items[k:], settings, badness)
            score = max(left[0], right[0])
            if score < best[0]:
                best = (score, left[1] + right[1])
    return best


def _cut(rect: Bounds, share: float, vertical: bool, grid: float) -> tuple[Bounds, Bounds]:
    x0, y0, x1, y1 = rect
    if vertical:
        cut = x0 + round(share * (x1 - x0) / grid) * grid
        return (x0, y0, cut, y1), (cut, y0, x1, y1)
    cut = y0 + round(share * (y1 - y0) / grid) * grid
    return (x0, y0, x1, cut), (x0, cut, x1, y1)


def _room_badness(rect: Bounds, room_type: str, settings: GeneratorSettings) -> float:
    """1 for a square room, more the more elongated; +100 when too narrow for its type."""
    short, long = sorted((rect[2] - rect[0], rect[3] - rect[1]))
    if short <= 0:
        return math.inf
    narrow = short < settings.min_side_m.get(room_type, DEFAULT_MIN_SIDE_M)
    return long / short + (100.0 if narrow or long / short > settings.max_room_aspect else 0.0)


def door_need_m(settings: GeneratorSettings) -> float:
    """The shortest shared wall that takes a door (its width and a margin at both corners)."""
    return settings.door_width_m + 2 * settings.door_margin_m


def adjacency(rooms: list[dict[str, Any]], settings: GeneratorSettings) -> dict[int, list[tuple[int, tuple]]]:
    """For each room index, the rooms it shares a wall long enough for a door with, and that wall."""
    need = door_need_m(settings)
    adjacent: dict[int, list[tuple[int, tuple]]] = {i: [] for i in range(len(rooms))}
    for i in range(len(rooms)):
        for j in range(i + 1, len(rooms)):
            edge = shared_edge(tuple(rooms[i]["bounds"]), tuple(rooms[j]["bounds"]))
            if edge is not None and edge[3] - edge[2] >= need:
                adjacent[i].append((j, edge))
                adjacent[j].append((i, edge))
    return adjacent


def door_requests(rooms: list[dict[str, Any]], pairs, rng, settings: GeneratorSettings) -> list[DoorRequest]:
    """A door of ordinary width (sometimes 20 cm wider) at a random point of each pair's wall."""
    need = door_need_m(settings)
    doors = []
    for i, j, (_, _, lo, hi) in pairs:
        wide = rng.random() < 0.2 and hi - lo >= need + 0.2
        width = settings.door_width_m + (0.2 if wide else 0.0)
        margin = settings.door_margin_m + width / 2
        at = round(float(rng.uniform(lo + margin, hi - margin)) / settings.grid_m) * settings.grid_m
        doors.append(DoorRequest(rooms[i]["id"], rooms[j]["id"], round(width, 3), round(at, 3)))
    return doors
