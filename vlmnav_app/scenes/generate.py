"""Procedural apartments from a seed.

1. A room programme (living room, kitchen, bathroom, bedroom, and up to three of a second
   bedroom, a dining room, an office) with target areas drawn per room type.
2. Layout: the apartment's rectangle is split recursively (a treemap): the room list is cut in
   two groups of about equal area and the rectangle along its longer side in proportion, until
   each rectangle holds one room. Layouts with rooms that are too narrow are drawn again.
3. Doors: a spanning tree over rooms that share enough wall, grown from the living room, so every
   room is reachable; sometimes an extra door (an open kitchen, a second way round).
4. Furniture by room type, backs against walls (or in corners, or as a table with chairs in the
   middle), never overlapping each other or a clear zone on both sides of every door.
5. Descriptions from colour, room and neighbours (`describe.py`); then the whole scene goes
   through `load_scene`'s validation. Any failed step draws again from the same generator, so
   the same seed always gives the same file, and every file validates.

That is the "classic" layout (the default; its draws are unchanged since the first version, so
a seed gives the file it always gave). `GeneratorSettings(layout="varied")` replaces steps 2-3
by `variety.py`: corridors and entrance halls, hallways with a door to every room along them,
open plans and rooms of very different proportions; steps 4-5 are shared.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import SceneError
from . import variety
from .categories import CATEGORIES, room_label
from .colors import PALETTE
from .describe import describe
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
from .geometry import overlaps, rectangle
from .layout import DoorRequest, build_walls, shared_edge
from .loader import dumps_scene, load_scene

WALL_HALF = 0.05  # half the wall thickness: furniture stands this far inside a room's bounds

FLOORS = {
    "living_room": ("wood", [(150, 110, 70), (165, 125, 85), (130, 95, 60), (175, 135, 90)]),
    "bedroom": ("carpet", [(200, 185, 160), (185, 190, 200), (190, 175, 155), (205, 190, 170)]),
    "bathroom": ("tiles", [(195, 215, 225), (210, 225, 230), (215, 220, 225)]),
    "kitchen": ("tiles", [(205, 205, 200), (215, 210, 200), (190, 190, 185)]),
    "dining_room": ("wood", [(170, 130, 90), (140, 100, 65)]),
    "office": ("carpet", [(150, 150, 140), (175, 170, 160)]),
    "hallway": ("wood", [(150, 110, 70)]),
}

# Colour choices per category (palette words).
COLORS = {
    "sofa": ["grey", "navy", "beige", "green", "red", "dark grey", "light grey", "teal", "brown"],
    "armchair": ["red", "yellow", "teal", "green", "blue", "orange", "light blue", "grey"],
    "chair": ["red", "blue", "black", "white", "yellow", "green", "orange", "teal", "purple", "brown"],
    "plant": ["terracotta", "white", "blue", "black", "yellow", "grey", "pink", "teal", "green"],
    "bed": ["blue", "teal", "red", "pink", "beige", "white", "grey", "purple", "green"],
    "tv": ["black", "dark grey"],
    "table": ["brown", "dark brown", "white", "black", "beige"],
    "coffee_table": ["brown", "dark brown", "white", "black"],
    "counter": ["white", "navy", "dark green", "light grey", "beige"],
    "fridge": ["white", "light grey", "black"],
    "sink": ["white"],
    "oven": ["light grey", "black", "white"],
    "bookshelf": ["brown", "white", "black", "dark brown"],
    "lamp": ["cream", "white", "black"],
    "bathtub": ["white"],
    "shower": ["light grey", "white"],
    "desk": ["white", "brown", "black"],
    "wardrobe": ["white", "beige", "dark brown", "light grey"],
    "nightstand": ["white", "brown", "dark brown"],
    "dresser": ["white", "light blue", "brown", "beige"],
    "washing_machine": ["white"],
    "toilet": ["white"],
}
PLANT_HEIGHTS = (0.5, 0.7, 1.0, 1.3, 1.6, 1.8)


# --- 1-2. programme and layout ----------------------------------------------------------------


def _layout(rng, settings: GeneratorSettings) -> list[tuple[str, Bounds]]:
    """Rooms of a random programme tiling a rectangle; orders of the rooms are tried until
    every room is wide enough and not too elongated."""
    items = programme(rng, settings)
    total = min(settings.max_area_m2, max(settings.min_area_m2, sum(a for _, a in items)))
    aspect = rng.uniform(*settings.aspect_range)
    grid = settings.grid_m
    width = round(math.sqrt(total * aspect) / grid) * grid
    depth = round(total / width / grid) * grid
    best: tuple[float, list[tuple[str, Bounds]]] = (math.inf, [])
    for _ in range(4):  # a few room orders; the living room stays first (it is rooms[0])
        order = [items[0]] + [items[i] for i in rng.permutation(len(items) - 1) + 1]
        found = split_rooms((0.0, 0.0, width, depth), order, settings)
        if found[0] < best[0]:
            best = found
    problem = _layout_problem(best[1], settings)
    if problem:
        raise Retry(problem)
    # Pieces come out in the order of `order`, so the living room is rooms[0].
    return [(t, tuple(round(v, 3) for v in b)) for t, b in best[1]]  # type: ignore[misc]


def _layout_problem(rooms: list[tuple[str, Bounds]], settings: GeneratorSettings) -> str:
    for room_type, (x0, y0, x1, y1) in rooms:
        short, long = sorted((x1 - x0, y1 - y0))
        if short < settings.min_side_m.get(room_type, DEFAULT_MIN_SIDE_M) or long / short > settings.max_room_aspect:
            return f"{room_type} of {long:.2f} x {short:.2f} m"
    return ""


def _room_dicts(rooms: list[tuple[str, Bounds]], rng) -> list[dict[str, Any]]:
    counts: dict[str, int] = {}
    out = []
    bedrooms = sorted((i for i, (t, _) in enumerate(rooms) if t == "bedroom"), key=lambda i: -_area(rooms[i][1]))
    for i, (room_type, bounds) in enumerate(rooms):
        counts[room_type] = counts.get(room_type, 0) + 1
        base = "living" if room_type == "living_room" else room_type
        room_id = base if counts[room_type] == 1 else f"{base}_{counts[room_type]}"
        texture, colors = FLOORS[room_type]
        color = colors[int(rng.integers(len(colors)))]
        name = room_label(room_type)
        if len(bedrooms) > 1 and i in bedrooms:
            name = "main bedroom" if i == bedrooms[0] else "small bedroom"
        out.append({
            "id": room_id, "type": room_type, "name": name, "bounds": list(bounds),
            "floor": {"color": list(color), "texture": texture, "texture_scale": 1.0 if texture != "wood" else 1.5},
        })
    return out


def _area(b: Bounds) -> float:
    return (b[2] - b[0]) * (b[3] - b[1])


# --- 3. doors -----------------------------------------------------------------------------------


def _doors(rooms: list[dict[str, Any]], rng, settings: GeneratorSettings) -> list[DoorRequest]:
    adjacent = adjacency(rooms, settings)
    connected, frontier, pairs = {0}, [0], []
    while frontier:  # random spanning tree grown from the living room
        i = frontier.pop(int(rng.integers(len(frontier))))
        for k in rng.permutation(len(adjacent[i])):
            j, edge = adjacent[i][int(k)]
            if j not in connected:
                connected.add(j)
                frontier.append(j)
                pairs.append((i, j, edge))
    if len(connected) != len(rooms):
        raise Retry("a room shares no wall long enough for a door")
    tree = {frozenset((i, j)) for i, j, _ in pairs}
    for i in adjacent:  # an open kitchen or a second way round, sometimes
        for j, edge in adjacent[i]:
            if i < j and frozenset((i, j)) not in tree and rng.random() < 0.25:
                pairs.append((i, j, edge))
    return door_requests(rooms, pairs, rng, settings)


def _door_keepouts(rooms: list[dict[str, Any]], doors: list[DoorRequest], settings: GeneratorSettings) -> list[Bounds]:
    """Rectangles on both sides of every door that furniture must leave free."""
    bounds = {r["id"]: tuple(r["bounds"]) for r in rooms}
    keep = []
    clear, extra = settings.door_clearance_m, 0.15
    for door in doors:
        axis, coordinate, _, _ = shared_edge(bounds[door.a], bounds[door.b])  # type: ignore[misc]
        lo, hi = door.at - door.width / 2 - extra, door.at + door.width / 2 + extra  # type: ignore[operator]
        if axis == "x":
            keep.append((coordinate - clear, lo, coordinate + clear, hi))
        else:
            keep.append((lo, coordinate - clear, hi, coordinate + clear))
    return keep


# --- 4. furniture -------------------------------------------------------------------------------


class _Furnisher:
    """Places objects in one room, checking each against what is already there."""

    def __init__(self, room: dict[str, Any], keepouts: list[Bounds], placed: list[dict], rng, counts: dict[str, int]):
        self.room, self.rng, self.placed, self.counts = room, rng, placed, counts
        self.bounds: Bounds = tuple(room["bounds"])  # type: ignore[assignment]
        self.keepouts = [rectangle(((k[0] + k[2]) / 2, (k[1] + k[3]) / 2), k[2] - k[0], k[3] - k[1], 0.0) for k in keepouts]
        self.used_colors: dict[str, set[str]] = {}

    def color(self, category: str) -> tuple[int, int, int]:
        """A colour for `category`, different from the others of its kind in this room."""
        choices = COLORS[category]
        used = self.used_colors.setdefault(category, set())
        free = [c for c in choices if c not in used] or choices
        word = free[int(self.rng.integers(len(free)))]
        used.add(word)
        return PALETTE[word]

    def size(self, category: str, jitter: float = 0.08) -> tuple[float, float, float]:
        w, d, h = CATEGORIES[category].size
        scale = lambda v: round(v * float(self.rng.uniform(1 - jitter, 1 + jitter)), 2)  # noqa: E731
        if category == "plant":
            height = float(self.rng.choice(PLANT_HEIGHTS))
            side = round(min(0.6, max(0.35, 0.3 + 0.15 * height)), 2)
            return (side, side, height)
        return (scale(w), scale(d), scale(h))

    def fits(self, obj: dict) -> bool:
        footprint = _footprint(obj)
        x0, y0, x1, y1 = self.bounds
        inner = (x0 + WALL_HALF, y0 + WALL_HALF, x1 - WALL_HALF, y1 - WALL_HALF)
        if footprint[:, 0].min() < inner[0] - 1e-6 or footprint[:, 0].max() > inner[2] + 1e-6:
            return False
        if footprint[:, 1].min() < inner[1] - 1e-6 or footprint[:, 1].max() > inner[3] + 1e-6:
            return False
        if any(overlaps(footprint, keep, tolerance=0.0) for keep in self.keepouts):
            return False
        return not any(overlaps(footprint, _footprint(other), tolerance=0.0) for other in self.placed)

    def make(self, category: str, x: float, y: float, yaw: float, size, color) -> dict:
        return {
            "id": "", "category": category, "room": self.room["id"], "position": [round(x, 3), round(y, 3)],
            "yaw_deg": float(yaw), "size": list(size), "color": list(color), "description": "(written below)",
        }

    def commit(self, obj: dict) -> dict:
        n = self.counts.get(obj["category"], 0) + 1
        self.counts[obj["category"]] = n
        obj["id"] = f"{obj['category']}_{n}"
        self.placed.append(obj)
        return obj

    def against_wall(self, category: str, side: str, along: float, size, color, gap: float = 0.02) -> dict:
        x, y, yaw = _wall_pose(self.bounds, side, along, size, gap)
        return self.make(category, x, y, yaw, size, color)

    def place_on_wall(self, category: str, tries: int = 30, size=None, color=None, sides=None, corner=False) -> dict | None:
        size = size or self.size(category)
        color = color or self.color(category)
        for _ in range(tries):
            side = str(self.rng.choice(sides or ("s", "n", "w", "e")))
            lo, hi = _side_range(self.bounds, side)
            half = size[0] / 2 + 0.03
            if hi - lo < 2 * half:
                continue
            if corner:
                along = lo + half if self.rng.random() < 0.5 else hi - half
            else:
                along = float(self.rng.uniform(lo + half, hi - half))
            obj = self.against_wall(category, side, along, size, color)
            if self.fits(obj):
                return self.commit(obj)
        return None

    def place_free(self, category: str, x: float, y: float, yaw: float, size=None, color=None) -> dict | None:
        obj = self.make(category, x, y, yaw, size or self.size(category), color or self.color(category))
        return self.commit(obj) if self.fits(obj) else None


def _footprint(obj: dict):
    return rectangle(tuple(obj["position"]), obj["size"][0], obj["size"][1], math.radians(obj["yaw_deg"]))


def _side_range(bounds: Bounds, side: str) -> tuple[float, float]:
    x0, y0, x1, y1 = bounds
    return (x0 + WALL_HALF, x1 - WALL_HALF) if side in ("s", "n") else (y0 + WALL_HALF, y1 - WALL_HALF)


def _wall_pose(bounds: Bounds, side: str, along: float, size, gap: float) -> tuple[float, float, float]:
    """Centre and yaw of an object of `size` whose back touches wall `side` (front into the room)."""
    x0, y0, x1, y1 = bounds
    depth = size[1]
    offset = WALL_HALF + gap + depth / 2
    if side == "s":
        return (along, y0 + offset, 0.0)
    if side == "n":
        return (along, y1 - offset, 180.0)
    if side == "w":
        return (x0 + offset, along, -90.0)
    return (x1 - offset, along, 90.0)


def _front(obj: dict, distance: float) -> tuple[float, float]:
    """A point `distance` metres in front of the object's front face, on its centre line."""
    yaw = math.radians(obj["yaw_deg"])
    reach = obj["size"][1] / 2 + distance
    return (obj["position"][0] - math.sin(yaw) * reach, obj["position"][1] + math.cos(yaw) * reach)


OPPOSITE = {"s": "n", "n": "s", "w": "e", "e": "w"}
YAW_SIDE = {0.0: "s", 180.0: "n", -90.0: "w", 90.0: "e"}


def _table_with_chairs(f: _Furnisher, size=None, chairs: int = 4) -> list[dict]:
    x0, y0, x1, y1 = f.bounds
    size = size or f.size("table")
    long_x = (x1 - x0) >= (y1 - y0)
    yaw = 0.0 if long_x else 90.0
    along = size[0] / 2 if long_x else size[1] / 2
    across = size[1] / 2 if long_x else size[0] / 2
    margin_x = (along if long_x else across) + 0.8
    margin_y = (across if long_x else along) + 0.8
    if x1 - x0 < 2 * margin_x or y1 - y0 < 2 * margin_y:
        return []
    for _ in range(20):
        cx = float(f.rng.uniform(x0 + margin_x, x1 - margin_x))
        cy = float(f.rng.uniform(y0 + margin_y, y1 - margin_y))
        table = f.make("table", cx, cy, yaw, size, f.color("table"))
        if f.fits(table):
            break
    else:
        return []
    f.commit(table)
    placed = [table]
    chair_size = f.size("chair", jitter=0.04)
    spots = []
    half_w, half_d = size[0] / 2, size[1] / 2
    offsets = (-half_w / 2, half_w / 2) if size[0] >= 1.2 else (0.0,)
    for side in (-1, 1):  # along the table's long sides, facing the table
        for u in offsets:
            v = side * (half_d + chair_size[1] / 2 + 0.01)
            chair_yaw = yaw + (180.0 if side > 0 else 0.0)
            spots.append((u, v, chair_yaw))
    order = f.rng.permutation(len(spots))[:chairs]
    c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    for k in order:
        u, v, chair_yaw = spots[int(k)]
        x, y = cx + c * u - s * v, cy + s * u + c * v
        chair = f.place_free("chair", x, y, _norm(chair_yaw), chair_size)
        if chair:
            placed.append(chair)
    return placed


def _norm(yaw: float) -> float:
    yaw = (yaw + 180.0) % 360.0 - 180.0
    return 180.0 if yaw == -180.0 else yaw


def _furnish_living(f: _Furnisher) -> None:
    sofa = f.place_on_wall("sofa", size=(round(float(f.rng.uniform(1.7, 2.3)), 2), 0.9, 0.85))
    if sofa:
        f.place_free("coffee_table", *_front(sofa, 0.4 + 0.55 / 2), sofa["yaw_deg"])
        side = YAW_SIDE[sofa["yaw_deg"]]
        along = sofa["position"][0] if side in ("s", "n") else sofa["position"][1]
        tv_size = f.size("tv")
        tv = f.against_wall("tv", OPPOSITE[side], along, tv_size, f.color("tv"))
        if f.fits(tv):
            f.commit(tv)
    if "tv" not in [o["category"] for o in f.placed if o["room"] == f.room["id"]]:
        f.place_on_wall("tv")
    if f.rng.random() < 0.7:
        f.place_on_wall("armchair")
    for _ in range(int(f.rng.integers(1, 3))):
        f.place_on_wall("plant", corner=True)
    if f.rng.random() < 0.7:
        f.place_on_wall("lamp", corner=True)
    if f.rng.random() < 0.6:
        f.place_on_wall("bookshelf")
    if f.rng.random() < 0.3:
        f.place_on_wall("chair")


def _furnish_bedroom(f: _Furnisher) -> None:
    main = f.room.get("name") != "small bedroom"
    width = 1.6 if main else 1.0
    bed = f.place_on_wall("bed", size=(width, 2.05, 1.0))
    if bed:
        side = YAW_SIDE[bed["yaw_deg"]]
        along = bed["position"][0] if side in ("s", "n") else bed["position"][1]
        stand_size, stand_color = f.size("nightstand", jitter=0.0), f.color("nightstand")
        for sign in (-1, 1):
            stand = f.against_wall("nightstand", side, along + sign * (width / 2 + 0.06 + stand_size[0] / 2), stand_size, stand_color)
            if f.fits(stand):
                f.commit(stand)
    f.place_on_wall("wardrobe")
    if f.rng.random() < 0.5:
        f.place_on_wall("dresser")
    if f.rng.random() < 0.6:
        f.place_on_wall("plant", corner=True)
    if f.rng.random() < 0.3:
        f.place_on_wall("tv")
    if f.rng.random() < 0.3:
        f.place_on_wall("armchair")


def _furnish_bathroom(f: _Furnisher) -> None:
    if f.rng.random() < 0.5:
        f.place_on_wall("bathtub", size=(0.75, 1.7, 0.58))
    else:
        f.place_on_wall("shower", corner=True)
    f.place_on_wall("toilet")
    f.place_on_wall("sink")
    if f.rng.random() < 0.4:
        f.place_on_wall("washing_machine")
    if f.rng.random() < 0.4:
        f.place_on_wall("plant", corner=True, size=(0.35, 0.35, 0.5))


def _furnish_kitchen(f: _Furnisher) -> None:
    counter_color = f.color("counter")
    f.place_on_wall("counter", size=(round(float(f.rng.uniform(1.8, 2.6)), 1), 0.6, 0.9), color=counter_color)
    f.place_on_wall("fridge")
    f.place_on_wall("oven")
    f.place_on_wall("sink")
    if f.rng.random() < 0.4:
        f.place_on_wall("washing_machine")
    _table_with_chairs(f, size=(1.2, 0.8, 0.75), chairs=int(f.rng.integers(2, 5)))
    if f.rng.random() < 0.4:
        f.place_on_wall("plant", corner=True)


def _furnish_dining(f: _Furnisher) -> None:
    _table_with_chairs(f, chairs=4)
    for _ in range(int(f.rng.integers(1, 3))):
        f.place_on_wall("plant", corner=True)


def _furnish_office(f: _Furnisher) -> None:
    desk = f.place_on_wall("desk")
    if desk:
        chair_size = f.size("chair", jitter=0.0)
        f.place_free("chair", *_front(desk, 0.1 + chair_size[1] / 2), _norm(desk["yaw_deg"] + 180.0), chair_size)
    f.place_on_wall("bookshelf")
    if f.rng.random() < 0.5:
        f.place_on_wall("lamp", corner=True)
    if f.rng.random() < 0.5:
        f.place_on_wall("plant", corner=True)
    if f.rng.random() < 0.3:
        f.place_on_wall("sofa", size=(1.5, 0.85, 0.8))


def _furnish_hallway(f: _Furnisher) -> None:
    """Little in a hallway: it is for walking through (only the varied layout makes one)."""
    x0, y0, x1, y1 = f.bounds
    if min(x1 - x0, y1 - y0) >= 1.6 and f.rng.random() < 0.5:
        f.place_on_wall(str(f.rng.choice(("dresser", "bookshelf"))))
    if f.rng.random() < 0.5:
        f.place_on_wall("plant", corner=True, size=(0.4, 0.4, float(f.rng.choice(PLANT_HEIGHTS))))


FURNISH = {
    "living_room": _furnish_living,
    "bedroom": _furnish_bedroom,
    "bathroom": _furnish_bathroom,
    "kitchen": _furnish_kitchen,
    "dining_room": _furnish_dining,
    "office": _furnish_office,
    "hallway": _furnish_hallway,
}
REQUIRED = {"living_room": ("sofa", "tv"), "bedroom": ("bed",), "bathroom": ("toilet",)}


def _furnish(rooms, doors, rng, settings: GeneratorSettings) -> list[dict]:
    keepouts = _door_keepouts(rooms, doors, settings)
    placed: list[dict] = []
    counts: dict[str, int] = {}
    for room in rooms:
        FURNISH[room["type"]](_Furnisher(room, keepouts, placed, rng, counts))
        present = {o["category"] for o in placed if o["room"] == room["id"]}
        missing = [c for c in REQUIRED.get(room["type"], ()) if c not in present]
        if missing:
            raise Retry(f"no room for a {missing[0]} in the {room['name']}")
    for needed in ("chair", "plant"):  # every ObjectNav category somewhere in the apartment
        for room in rooms:
            if any(o["category"] == needed for o in placed):
                break
            if room["type"] in CATEGORIES[needed].rooms:
                _Furnisher(room, keepouts, placed, rng, counts).place_on_wall(needed, corner=needed == "plant")
        else:
            raise Retry(f"no room for a {needed}")
    return placed


# --- 5. assembly --------------------------------------------------------------------------------


def _attempt(seed: int, rng, settings: GeneratorSettings, plan=None) -> dict[str, Any]:
    if plan is not None:  # the varied layout
        rooms = _room_dicts(variety.varied_layout(rng, settings, plan), rng)
        doors = variety.varied_doors(rooms, rng, settings, plan.open_plan)
        name, kind = f"varied_{seed}", "varied layout, "
    else:
        rooms = _room_dicts(_layout(rng, settings), rng)
        doors = _doors(rooms, rng, settings)
        name, kind = f"generated_{seed}", ""
    objects = _furnish(rooms, doors, rng, settings)
    walls = build_walls(rooms, doors, material={"color": list(settings.wall_color), "texture": "plaster", "texture_scale": 1.0})
    area = sum(_area(tuple(r["bounds"])) for r in rooms)
    data = {
        "version": 1,
        "name": name,
        "description": f"Generated apartment ({kind}seed {seed}): {len(rooms)} rooms, {area:.0f} m^2.",
        "rooms": rooms,
        "walls": walls,
        "objects": objects,
    }
    scene = load_scene(data)  # the same validation as every other scene
    for obj, raw in zip(scene.objects, objects):
        raw["description"] = describe(obj, scene.objects, scene.rooms)
    return data


def generate_scene_dict(seed: int, settings: GeneratorSettings = GeneratorSettings()) -> dict[str, Any]:
    """A valid apartment as a scene-file dict; the same seed always gives the same dict."""
    rng = np.random.default_rng(seed)
    plan = None
    if settings.layout == "varied":
        plan = variety.flat_plan(seed, settings)
    last_error: Exception | None = None
    for _ in range(settings.attempts):
        try:
            return _attempt(seed, rng, settings, plan)
        except Retry as error:
            last_error = error
        except SceneError as error:  # e.g. furniture that cuts a room off: draw again
            last_error = error
    raise RuntimeError(f"no valid apartment for seed {seed} in {settings.attempts} attempts ({last_error})")


def generate_scene_json(seed: int, settings: GeneratorSettings = GeneratorSettings()) -> str:
    return dumps_scene(generate_scene_dict(seed, settings))


__all__ = ["GeneratorSettings", "generate_scene_dict", "generate_scene_json"]
