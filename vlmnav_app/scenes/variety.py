"""The generator's varied layout: more of the shapes real homes have than the classic treemap.

- **Corridor flats.** A hallway strip runs between two rows of rooms (and, in half of them, ends
  at a living room that spans the flat's full depth); every room along it opens onto it.
- **Entrance halls.** Otherwise a small hallway is one more room of the treemap.
- **Hub rooms.** A hallway gets a door to every room it shares enough wall with, so it has
  several; further pairs of neighbours get a second door more often than in the classic layout.
- **Open plans.** The kitchen or the dining room is often open to the living room through an
  opening of 1.8-4 m instead of a door.
- **Proportions.** Each room draws the long/short ratio it would like (1-3), and rooms may be up
  to 3.6 times longer than wide, so square rooms, long through-rooms and narrow galleys mix.

Every number is in `VarietySettings`. The randomness comes from the generator's own `rng`, so
a seed still gives one file; the classic layout draws nothing from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .floorplan import (
    DEFAULT_MIN_SIDE_M,
    Bounds,
    GeneratorSettings,
    Retry,
    adjacency,
    door_requests,
    programme,
    split_rooms,
)
from .layout import DoorRequest

Item = tuple[str, float, float]  # room type, target area, preferred long/short ratio
PLAN_STREAM = 0x7A11  # second seed word of the per-seed plan's generator


@dataclass(frozen=True)
class FlatPlan:
    """What kind of flat a seed makes, drawn once per seed (not per draw): corridor draws are
    rejected more often than treemap ones, and drawing the kind again with every retry would
    make corridor flats rarer than `corridor_probability` says."""

    corridor: bool
    entrance_hall: bool
    open_plan: bool  # asked for; made when the walls allow it


def flat_plan(seed: int, settings: GeneratorSettings) -> FlatPlan:
    v = settings.variety
    rng = np.random.default_rng([seed, PLAN_STREAM])  # its own stream: the draws below stay put
    corridor = bool(rng.random() < v.corridor_probability)
    entrance_hall = bool(rng.random() < v.entrance_hall_probability) and not corridor
    return FlatPlan(corridor, entrance_hall, bool(rng.random() < v.open_plan_probability))


def varied_layout(rng, settings: GeneratorSettings, plan: FlatPlan) -> list[tuple[str, Bounds]]:
    """Room rectangles (living room first) of a corridor flat or a treemap with varied rooms;
    for an open plan, the kitchen or the dining room is put beside the living room."""
    v = settings.variety
    local = replace(settings, max_room_aspect=v.max_room_aspect,
                    min_side_m={**settings.min_side_m, "hallway": v.hallway_min_side_m})
    items: list[Item] = [(t, a, float(rng.uniform(*v.room_aspect_targets))) for t, a in programme(rng, settings)]
    open_plan = plan.open_plan
    if open_plan:  # the partner goes second: the orders below keep it beside the living room
        partners = [k for k, item in enumerate(items) if item[0] in ("kitchen", "dining_room")]
        partner = partners[int(rng.integers(len(partners)))]
        items = [items[0], items[partner]] + [item for k, item in enumerate(items) if k not in (0, partner)]
    if plan.corridor:
        rooms, corridor = _corridor_layout(rng, items, local, open_plan), True
    else:
        if plan.entrance_hall:
            items.append(("hallway", float(rng.uniform(*v.hall_area_m2)), float(rng.uniform(1.0, 2.5))))
        rooms, corridor = _treemap_layout(rng, items, local, open_plan), False
    checked = rooms[:-1] if corridor else rooms  # a corridor is long by design
    problem = _problem(checked, local)
    if problem:
        raise Retry(problem)
    if rng.random() < v.transpose_probability:
        rooms = [(t, (b[1], b[0], b[3], b[2])) for t, b in rooms]
    return [(t, tuple(round(c, 3) for c in b)) for t, b in rooms]  # type: ignore[misc]


def _snap(value: float, grid: float) -> float:
    return round(value / grid) * grid


def _badness(settings: GeneratorSettings):
    """How far a room is from the proportions it wanted; +100 when too narrow or too long."""

    def score(rect: Bounds, item: Item) -> float:
        short, long = sorted((rect[2] - rect[0], rect[3] - rect[1]))
        if short <= 0:
            return math.inf
        aspect, target = long / short, item[2]
        narrow = short < settings.min_side_m.get(item[0], DEFAULT_MIN_SIDE_M)
        return max(aspect / target, target / aspect) + (100.0 if narrow or aspect > settings.max_room_aspect else 0.0)

    return score


def _problem(rooms: list[tuple[str, Bounds]], settings: GeneratorSettings) -> str:
    for room_type, (x0, y0, x1, y1) in rooms:
        short, long = sorted((x1 - x0, y1 - y0))
        if short < settings.min_side_m.get(room_type, DEFAULT_MIN_SIDE_M) - 1e-6 or long / short > settings.max_room_aspect:
            return f"{room_type} of {long:.2f} x {short:.2f} m"
    return ""


def _outline(rng, area: float, aspect_range: tuple[float, float], settings: GeneratorSettings) -> tuple[float, float]:
    total = min(settings.max_area_m2, max(settings.min_area_m2, area))
    aspect = float(rng.uniform(*aspect_range))
    width = _snap(math.sqrt(total * aspect), settings.grid_m)
    return width, _snap(total / width, settings.grid_m)


def _shuffled(rng, items: list, keep: int) -> list:
    """`items` with all but the first `keep` in a random order."""
    return items[:keep] + [items[keep + int(i)] for i in rng.permutation(len(items) - keep)]


def _treemap_layout(rng, items: list[Item], settings: GeneratorSettings, open_plan: bool) -> list[tuple[str, Bounds]]:
    width, depth = _outline(rng, sum(i[1] for i in items), settings.variety.aspect_range, settings)
    score = _badness(settings)
    best: tuple[float, list] = (math.inf, [])
    for _ in range(4):  # a few room orders; the living room (and an open-plan partner) first
        order = _shuffled(rng, items, 2 if open_plan else 1)
        found = split_rooms((0.0, 0.0, width, depth), order, settings, score)
        if found[0] < best[0]:
            best = found
    return best[1]


def _corridor_layout(rng, items: list[Item], settings: GeneratorSettings, open_plan: bool) -> list[tuple[str, Bounds]]:
    """Two rows of rooms with a hallway strip between them (the hallway comes last). Rows fill
    from the west; a row's last room touches a living room at the east end."""
    v, grid = settings.variety, settings.grid_m
    corridor = _snap(float(rng.uniform(*v.corridor_width_m)), grid)
    room_area = sum(i[1] for i in items)
    # Deep enough outlines for two rows of rooms and the strip between them.
    width, depth = _outline(rng, room_area + corridor * math.sqrt(room_area * 1.3), (1.0, 1.6), settings)
    score = _badness(settings)
    rooms: list[tuple[str, Bounds]] = []
    row_items, row_end, end_score = items, width, 0.0
    if rng.random() < v.end_room_probability:  # the living room across the full depth, at the end
        living = items[0]
        share = living[1] / room_area * (width * depth - corridor * width) / depth
        row_end = _snap(width - share, grid)
        rooms.append((living[0], (row_end, 0.0, width, depth)))
        end_score = score(rooms[0][1], living)
        row_items = items[1:]
    end_room = bool(rooms)
    best: tuple[float, list, float] = (math.inf, [], 0.0)
    for _ in range(4):
        # Open plan: the partner leads (beside the living room that leads its row) or, with a
        # living room at the end, closes the south row (reversed below), next to it.
        order = _shuffled(rng, row_items, 1 if end_room else 2) if open_plan else _shuffled(rng, row_items, 0)
        total = sum(i[1] for i in order)
        for k in range(1, len(order)):
            south_depth = _snap(sum(i[1] for i in order[:k]) / total * (depth - corridor), grid)
            south_items = order[:k][::-1] if end_room and open_plan else order[:k]
            south = split_rooms((0.0, 0.0, row_end, south_depth), south_items, settings, score)
            north = split_rooms((0.0, south_depth + corridor, row_end, depth), order[k:], settings, score)
            worst = max(south[0], north[0], end_score)
            if worst < best[0]:
                best = (worst, south[1] + north[1], south_depth)
    if not best[1]:
        raise Retry("no two rows of rooms")
    rooms += best[1]
    rooms.sort(key=lambda room: room[0] != "living_room")  # reachability starts in the living room
    return rooms + [("hallway", (0.0, best[2], row_end, best[2] + corridor))]


# --- doors ---------------------------------------------------------------------------------------


def varied_doors(rooms: list[dict[str, Any]], rng, settings: GeneratorSettings, open_plan: bool) -> list[DoorRequest]:
    """An open plan first (when asked for and the walls allow), then a door from every hallway
    to each room along it, then a random spanning tree over what is still apart, then extra
    doors between further neighbours."""
    v = settings.variety
    adjacent = adjacency(rooms, settings)
    openings = _open_plan(rooms, adjacent, rng, settings) if open_plan else []
    linked = {frozenset((i, j)) for i, j, _ in openings}
    pairs: list[tuple[int, int, tuple]] = []
    for hub in (i for i, room in enumerate(rooms) if room["type"] == "hallway"):
        for j, edge in adjacent[hub]:
            if frozenset((hub, j)) not in linked:
                pairs.append((hub, j, edge))
                linked.add(frozenset((hub, j)))
    pairs += _spanning_tree(adjacent, linked, rng)
    linked |= {frozenset((i, j)) for i, j, _ in pairs}
    for i in adjacent:
        for j, edge in adjacent[i]:
            if i < j and frozenset((i, j)) not in linked and rng.random() < v.extra_door_probability:
                pairs.append((i, j, edge))
    return [DoorRequest(rooms[i]["id"], rooms[j]["id"], w, at) for i, j, (w, at) in openings] + door_requests(rooms, pairs, rng, settings)


def _components(count: int, linked: set[frozenset]) -> list[set[int]]:
    parent = list(range(count))

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for pair in linked:
        a, b = sorted(pair)
        parent[root(b)] = root(a)
    groups: dict[int, set[int]] = {}
    for i in range(count):
        groups.setdefault(root(i), set()).add(i)
    return list(groups.values())


def _spanning_tree(adjacent, linked: set[frozenset], rng) -> list[tuple[int, int, tuple]]:
    """Doors that join the groups of rooms `linked` already connects into one, grown from the
    living room's group."""
    group_of = {i: g for g in _components(len(adjacent), linked) for i in g}
    connected = set(group_of[0])
    frontier, pairs = sorted(connected), []
    while frontier:
        i = frontier.pop(int(rng.integers(len(frontier))))
        for k in rng.permutation(len(adjacent[i])):
            j, edge = adjacent[i][int(k)]
            if j not in connected:
                pairs.append((i, j, edge))
                connected |= group_of[j]
                frontier += sorted(group_of[j])
    if len(connected) != len(adjacent):
        raise Retry("a room shares no wall long enough for a door")
    return pairs


def _open_plan(rooms, adjacent, rng, settings: GeneratorSettings) -> list[tuple[int, int, tuple[float, float]]]:
    """At most one wide opening from the living room (room 0) to a kitchen or dining room:
    (0, j, (width, centre))."""
    v, grid = settings.variety, settings.grid_m
    shortest = v.open_plan_width_m[0] + 2 * v.open_plan_margin_m
    candidates = [(j, edge) for j, edge in adjacent[0]
                  if rooms[j]["type"] in ("kitchen", "dining_room") and edge[3] - edge[2] >= shortest]
    if not candidates:
        return []
    j, (_, _, lo, hi) = candidates[int(rng.integers(len(candidates)))]
    room = hi - lo - 2 * v.open_plan_margin_m
    width = math.floor(min(room, float(rng.uniform(*v.open_plan_width_m))) / grid) * grid
    slack = (room - width) / 2
    centre = (lo + hi) / 2 + _snap(float(rng.uniform(-slack, slack)), grid) if slack >= grid else (lo + hi) / 2
    return [(0, j, (round(width, 3), round(centre, 3)))]

