"""The category vocabulary: every kind of object a scene may hold.

For each category: the noun used in descriptions and prompts, a default size, the room types
where it belongs, how it is usually placed, and what its `color` paints (a sofa's upholstery,
a plant's pot). The six ObjectNav categories come first.

Sizes are (width along the object's local x, depth along local y, height) in metres. An object's
front (the seat of a sofa, the screen of a TV, the door of a fridge) faces its local +y; its back
is at local -y, which is the side that goes against a wall.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from .schema import OBJECTNAV_CATEGORIES, ROOM_TYPES, RGB

Placement = Literal["wall", "center", "corner"]

ROOM_LABELS = {
    "living_room": "living room",
    "bedroom": "bedroom",
    "bathroom": "bathroom",
    "kitchen": "kitchen",
    "dining_room": "dining room",
    "hallway": "hallway",
    "office": "office",
}

# Everyday words for a room type that a person types ("the sofa in the lounge").
ROOM_SYNONYMS = {
    "lounge": "living_room",
    "sitting room": "living_room",
    "hall": "hallway",
    "corridor": "hallway",
    "study": "office",
    "bath room": "bathroom",
}

ALL_ROOMS = ROOM_TYPES


@dataclass(frozen=True)
class Category:
    name: str
    noun: str  # as said in a description: "TV", "coffee table"
    size: tuple[float, float, float]  # default (width, depth, height), metres
    rooms: tuple[str, ...]  # room types where it belongs
    color: RGB  # default main colour
    color_role: str  # which parts `color` paints, for people editing scenes
    phrase: str = "{color} {noun}"  # how a description names one instance
    placement: Placement = "wall"  # where a generator puts it: back to a wall, free, in a corner
    synonyms: tuple[str, ...] = ()  # everyday words for it that a person types ("couch", "fridge")

    @property
    def objectnav(self) -> bool:
        return self.name in OBJECTNAV_CATEGORIES

    def named(self, color_word: str) -> str:
        """"grey sofa", "plant in a blue pot"."""
        return self.phrase.format(color=color_word, noun=self.noun)


_LIVING = ("living_room",)
_SEATING_ROOMS = ("living_room", "dining_room", "kitchen", "office", "bedroom")

CATEGORIES: dict[str, Category] = {
    c.name: c
    for c in (
        # --- the six ObjectNav categories ---
        Category("sofa", "sofa", (2.0, 0.9, 0.85), _LIVING + ("office",), (128, 128, 128), "upholstery",
                 synonyms=("couch", "settee", "sectional", "sectional sofa", "loveseat", "love seat")),
        Category("toilet", "toilet", (0.4, 0.68, 0.8), ("bathroom",), (245, 245, 245), "bowl and tank",
                 synonyms=("wc", "loo")),
        Category("tv", "TV", (1.1, 0.4, 1.3), ("living_room", "bedroom", "office"), (30, 30, 30), "frame and stand",
                 synonyms=("television", "tv set", "telly", "tv monitor", "tv screen", "flat screen tv")),
        Category("plant", "plant", (0.5, 0.5, 1.2), ALL_ROOMS, (190, 100, 60), "pot",
                 phrase="plant in a {color} pot", placement="corner",
                 synonyms=("houseplant", "potted plant", "pot plant", "plant pot", "indoor plant")),
        Category("chair", "chair", (0.45, 0.5, 0.9), _SEATING_ROOMS, (120, 80, 45), "seat and back",
                 placement="center"),
        Category("bed", "bed", (1.6, 2.05, 1.0), ("bedroom",), (40, 80, 190), "blanket"),
        # --- the rest of the furniture ---
        Category("table", "table", (1.6, 0.9, 0.75), ("dining_room", "kitchen", "living_room"), (120, 80, 45),
                 "top and legs", placement="center", synonyms=("dining table", "kitchen table")),
        Category("coffee_table", "coffee table", (1.0, 0.55, 0.42), _LIVING, (120, 80, 45), "top and legs",
                 placement="center"),
        Category("counter", "kitchen counter", (2.4, 0.6, 0.9), ("kitchen",), (245, 245, 245), "cabinet doors",
                 synonyms=("worktop", "countertop")),
        Category("fridge", "fridge", (0.7, 0.7, 1.85), ("kitchen",), (245, 245, 245), "body",
                 synonyms=("refrigerator", "fridge freezer")),
        Category("sink", "sink", (0.6, 0.48, 0.9), ("bathroom", "kitchen"), (245, 245, 245), "cabinet",
                 synonyms=("basin", "washbasin")),
        Category("oven", "oven", (0.6, 0.6, 0.9), ("kitchen",), (190, 190, 190), "body",
                 synonyms=("stove", "cooker")),
        Category("bookshelf", "bookshelf", (0.9, 0.35, 1.9), ("living_room", "office", "bedroom", "hallway"),
                 (120, 80, 45), "frame", synonyms=("bookcase", "book shelf", "shelf", "shelves")),
        Category("lamp", "floor lamp", (0.4, 0.4, 1.6), ("living_room", "bedroom", "office"), (240, 230, 200),
                 "shade", placement="corner",
                 synonyms=("standing lamp", "standard lamp")),
        Category("bathtub", "bathtub", (0.75, 1.7, 0.58), ("bathroom",), (245, 245, 245), "tub",
                 synonyms=("bath", "tub")),
        Category("shower", "shower", (0.9, 0.9, 2.1), ("bathroom",), (190, 190, 190), "frame",
                 placement="corner"),
        Category("desk", "desk", (1.2, 0.6, 0.75), ("office", "bedroom", "living_room"), (120, 80, 45),
                 "top and drawers"),
        Category("wardrobe", "wardrobe", (1.2, 0.6, 2.0), ("bedroom", "hallway"), (215, 195, 160), "doors",
                 synonyms=("closet",)),
        Category("nightstand", "nightstand", (0.45, 0.4, 0.55), ("bedroom",), (120, 80, 45), "body",
                 synonyms=("night stand", "bedside table", "bedside cabinet")),
        Category("armchair", "armchair", (0.85, 0.85, 0.9), ("living_room", "bedroom", "office"), (190, 40, 40),
                 "upholstery", synonyms=("arm chair", "easy chair", "sofa chair", "recliner")),
        Category("dresser", "dresser", (1.0, 0.5, 0.85), ("bedroom", "hallway"), (245, 245, 245), "drawers",
                 synonyms=("chest of drawers",)),
        Category("washing_machine", "washing machine", (0.6, 0.6, 0.85), ("bathroom", "kitchen"),
                 (245, 245, 245), "body", synonyms=("washer",)),
    )
}


class UnknownCategory(KeyError):
    pass


def category(name: str) -> Category:
    try:
        return CATEGORIES[name]
    except KeyError:
        raise UnknownCategory(name) from None


def describable(name: str) -> Category:
    """The category, or for a name outside the vocabulary (a scanned home's "picture", "towel")
    a plain one that only names it: such an object can be described and found, not generated."""
    if name in CATEGORIES:
        return CATEGORIES[name]
    return Category(name, name.replace("_", " "), (0.5, 0.5, 0.5), ALL_ROOMS, (128, 128, 128), "body")


def room_label(room_type: str) -> str:
    return ROOM_LABELS.get(room_type, room_type.replace("_", " "))
