"""The scene description: typed dataclasses mirroring the JSON format in `scenes/README.md`.

A scene is rooms (axis-aligned floor rectangles), walls (segments with door openings) and object
instances. Everything else - pybullet bodies, trimesh meshes, occupancy grids - is derived from it
through `vlmnav_app.scenes.parts.scene_parts`. Loading and validation live in `loader.py`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

ROOM_TYPES = ("living_room", "bedroom", "bathroom", "kitchen", "dining_room", "hallway", "office")

# The six ObjectNav categories, then the rest of the furniture vocabulary.
OBJECTNAV_CATEGORIES = ("sofa", "toilet", "tv", "plant", "chair", "bed")

RGB = tuple[int, int, int]  # 0..255


@dataclass(frozen=True)
class Material:
    """A surface colour, optionally with a procedural texture (see scenes/README.md)."""

    color: RGB
    texture: str | None = None  # None, or one of loader.TEXTURES
    texture_scale: float = 1.0  # metres per texture repeat


@dataclass(frozen=True)
class Room:
    id: str
    type: str  # one of ROOM_TYPES
    bounds: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax (metres)
    floor: Material
    name: str = ""  # human-readable, e.g. "living room"

    @property
    def center(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.bounds
        return ((x0 + x1) / 2.0, (y0 + y1) / 2.0)

    def contains(self, x: float, y: float) -> bool:
        x0, y0, x1, y1 = self.bounds
        return x0 <= x <= x1 and y0 <= y <= y1


@dataclass(frozen=True)
class Door:
    """An opening in a wall: `offset` metres from the wall's start to the opening's start."""

    offset: float
    width: float


@dataclass(frozen=True)
class Wall:
    start: tuple[float, float]
    end: tuple[float, float]
    material: Material
    thickness: float = 0.1
    height: float = 2.5
    doors: tuple[Door, ...] = ()


@dataclass(frozen=True)
class ObjectInstance:
    """One piece of furniture. `position` is the centre of its floor footprint; `size` is
    (width along its local x, depth along its local y, height), in metres, after yaw."""

    id: str
    category: str
    room: str
    position: tuple[float, float]
    yaw_deg: float
    size: tuple[float, float, float]
    color: RGB
    description: str


@dataclass(frozen=True)
class Scene:
    name: str
    rooms: tuple[Room, ...]
    walls: tuple[Wall, ...]
    objects: tuple[ObjectInstance, ...]
    description: str = ""
    version: int = 1
    source: str = field(default="", compare=False)  # file it was loaded from, for messages
    # A mesh home's geometry (`scenes.mesh_home.home.MeshHome`): its parts replace the ones
    # rooms, walls and objects would give; None for the JSON apartments. Compared (and hashed)
    # by its content digest, so two homes with the same annotations are still two scenes.
    mesh: Any = field(default=None, repr=False)

    def room(self, room_id: str) -> Room:
        for room in self.rooms:
            if room.id == room_id:
                return room
        raise KeyError(room_id)

    def object(self, object_id: str) -> ObjectInstance:
        for obj in self.objects:
            if obj.id == object_id:
                return obj
        raise KeyError(object_id)

    def bounds(self) -> tuple[float, float, float, float]:
        xs = [v for r in self.rooms for v in (r.bounds[0], r.bounds[2])]
        ys = [v for r in self.rooms for v in (r.bounds[1], r.bounds[3])]
        return (min(xs), min(ys), max(xs), max(ys))
