"""A mesh home's triangles and annotations -> the one `Scene` the product consumes.

Every triangle belongs to one owner: an annotated object ("sofa_12"), the floor ("floor:mesh")
or the rest of the structure ("wall:mesh": walls, ceiling, doors, unlabelled surfaces). Each
owner becomes one `Part(shape="mesh")` carrying its triangles (`MeshGeometry`) and its oriented
box; `Scene.mesh` (a `MeshHome`) holds those parts, and `scenes.parts.scene_parts` hands them to
pybullet (a static concave triangle mesh per owner), the GL camera (one instance id per owner),
the footprint raster (collisions, occupancy) and the console's 3D view. The annotated objects
are also the scene's `ObjectInstance`s (category, room, box, colour, description) for goals,
descriptions and success regions: the box is read from the same triangles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np

from ..describe import describe
from ..parts import Part
from ..primitive import rgb01, triple
from ..schema import ObjectInstance, Scene
from .boxes import OrientedBox, oriented_box
from .rooms import region_rooms
from .soup import MeshSoup, sample_texture

FLOOR_OWNER, STRUCTURE_OWNER = "floor:mesh", "wall:mesh"
FLOOR_BAND_M = 0.10  # upward surfaces this close to the floor level count as floor
CEILING_CUT_M = 0.15  # the console's 3D view drops what lies above the ceiling level less this


@dataclass(eq=False)
class MeshGeometry:
    """One owner's triangles; `key` (home digest + owner) names what is cached of them."""

    soup: MeshSoup
    key: str


@dataclass(frozen=True)
class OwnerSpec:
    """What the annotations say of one object (`faces` index the home's soup)."""

    owner: str
    category: str
    faces: np.ndarray
    room: str = ""
    raw_category: str = ""
    description: str = ""
    box: OrientedBox | None = None  # read from its triangles by `measure` unless annotated
    colour: tuple[int, int, int] | None = None  # set by `measure`


@dataclass(eq=False)
class MeshHome:
    digest: str  # content digest of the files and options it was loaded from
    source: str
    up: str
    parts: tuple[Part, ...]
    ceiling_cut_m: float | None
    triangles: int
    notes: tuple[str, ...] = field(default=())  # what `scenes validate` reports beside OK

    def __eq__(self, other) -> bool:
        return isinstance(other, MeshHome) and other.digest == self.digest

    def __hash__(self) -> int:
        return hash(self.digest)


def face_colours(soup: MeshSoup) -> np.ndarray:
    """(F, 3) float 0..1: each triangle's colour as drawn (texel at its centroid x tint)."""
    colour = soup.colours.mean(axis=1)
    for layer, image in enumerate(soup.textures):
        faces = np.nonzero(soup.texture == layer)[0]
        if len(faces):
            colour[faces] = colour[faces] * sample_texture(image, soup.uvs[faces].mean(axis=1)) / 255.0
    return colour


@dataclass(frozen=True)
class Measures:
    """What the scene reads of the triangles beyond the annotations, measured once per home
    (`measure`) and kept in its cache entry: a cached load does no arithmetic over them."""

    floor_faces: np.ndarray  # (F,) bool: the floor's triangles (not an object's)
    ceiling_cut_m: float | None
    floor_colour: tuple[int, int, int]
    structure_colour: tuple[int, int, int]


def measure(soup: MeshSoup, objects: Sequence[OwnerSpec]) -> tuple[list[OwnerSpec], Measures]:
    """Each object's box (unless annotated) and colour; the floor, ceiling and mean colours."""
    areas = _areas(soup.positions)
    colours = face_colours(soup)
    owned = np.zeros(soup.triangles, bool)
    done = []
    for spec in objects:
        owned[spec.faces] = True
        done.append(replace(spec, box=spec.box or oriented_box(soup.positions[spec.faces]),
                            colour=_mean_colour(colours[spec.faces], areas[spec.faces])))
    floor = floor_faces_of(soup) & ~owned
    rest = ~owned & ~floor
    return done, Measures(floor, ceiling_cut(soup), _mean_colour(colours[floor], areas[floor]),
                          _mean_colour(colours[rest], areas[rest]))


def build_scene(name: str, soup: MeshSoup, objects: Sequence[OwnerSpec], measures: Measures,
                digest: str, source: str, up: str, notes: Sequence[str] = ()) -> Scene:
    """The scene from measured objects (`measure`): rooms, descriptions, one mesh part per owner."""
    owned = np.zeros(soup.triangles, bool)
    instances: list[ObjectInstance] = []
    boxes: dict[str, OrientedBox] = {}
    for spec in objects:
        box, colour = _measured(spec)
        boxes[spec.owner] = box
        owned[spec.faces] = True
        instances.append(ObjectInstance(spec.owner, spec.category, spec.room, box.center[:2],
                                        math.degrees(box.yaw), box.size, colour, spec.description))
    floor_faces = measures.floor_faces
    rooms = region_rooms(_members(instances, boxes), _floor_bounds(soup, floor_faces))
    room_ids = {room.id for room in rooms}
    instances = [o if o.room in room_ids else _with(o, room=rooms[0].id) for o in instances]
    instances = [o if o.description else _with(o, description=describe(o, instances, rooms)) for o in instances]
    parts = [_part(o, boxes[o.id], soup.subset(spec.faces), digest) for o, spec in zip(instances, objects)]
    rest = ~owned & ~floor_faces
    for owner, category, mask, rgb in ((FLOOR_OWNER, "floor", floor_faces, measures.floor_colour),
                                       (STRUCTURE_OWNER, "wall", rest, measures.structure_colour)):
        faces = np.nonzero(mask)[0]
        if len(faces):
            parts.append(_structure_part(owner, category, soup.subset(faces), rgb, digest))
    home = MeshHome(digest, source, up, tuple(parts), measures.ceiling_cut_m, soup.triangles, tuple(notes))
    return Scene(name=name, rooms=tuple(rooms), walls=(), objects=tuple(instances),
                 description=f"mesh home {name}", source=source, mesh=home)


def _measured(spec: OwnerSpec) -> tuple[OrientedBox, tuple[int, int, int]]:
    """The box and colour that `measure` (or the cache of its result) set on every spec."""
    if spec.box is None or spec.colour is None:
        raise ValueError(f"{spec.owner}: build_scene takes the specs `measure` returns (box and colour set)")
    return spec.box, spec.colour


def floor_faces_of(soup: MeshSoup) -> np.ndarray:
    """(F,) bool: upward-facing triangles at the floor level (z = 0 after `axis.py`)."""
    normals = _normals(soup.positions)
    z = soup.positions[..., 2]
    return (normals[:, 2] > 0.7) & (np.abs(z).max(axis=1) < FLOOR_BAND_M)


def ceiling_cut(soup: MeshSoup) -> float | None:
    """Height above which the 3D view shows nothing: just under the lowest large level of
    downward-facing surface above head height (the ceiling); None when there is none."""
    normals, areas = _normals(soup.positions), _areas(soup.positions)
    heights = soup.positions.mean(axis=1)[:, 2]
    down = (normals[:, 2] < -0.9) & (heights > 1.8)
    if areas[down].sum() < 1.0:
        return None
    bins = np.floor(heights[down] / 0.05).astype(np.int64)
    totals = np.bincount(bins - bins.min(), weights=areas[down])
    level = int(np.nonzero(totals >= 0.25 * totals.max())[0][0]) + bins.min()
    return float(level * 0.05 - CEILING_CUT_M)


def _part(obj: ObjectInstance, box: OrientedBox, soup: MeshSoup, digest: str) -> Part:
    return Part(shape="mesh", size=box.size, position=box.center, yaw=box.yaw,
                color=rgb01(obj.color), owner=obj.id, category=obj.category,
                mesh=MeshGeometry(soup, f"{digest}:{obj.id}"))


def _structure_part(owner, category, soup: MeshSoup, rgb, digest: str) -> Part:
    points = soup.positions.reshape(-1, 3)
    lo, hi = points.min(axis=0), points.max(axis=0)
    return Part(shape="mesh", size=triple(float(v) for v in np.maximum(hi - lo, 0.01)),
                position=triple(float(v) for v in (lo + hi) / 2), yaw=0.0,
                color=rgb01(rgb), owner=owner, category=category,
                mesh=MeshGeometry(soup, f"{digest}:{owner}"))


def _members(instances, boxes):
    members: dict[str, list] = {}
    for obj in instances:
        if obj.room:
            box = boxes[obj.id]
            half = max(box.size[0], box.size[1]) / 2
            members.setdefault(obj.room, []).append(
                (obj.category, (box.center[0] - half, box.center[1] - half, box.center[0] + half, box.center[1] + half)))
    return members


def _floor_bounds(soup: MeshSoup, floor_faces: np.ndarray):
    points = soup.positions[floor_faces].reshape(-1, 3) if floor_faces.any() else soup.positions.reshape(-1, 3)
    lo, hi = points.min(axis=0), points.max(axis=0)
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def _mean_colour(colours: np.ndarray, areas: np.ndarray) -> tuple[int, int, int]:
    if not len(colours):
        return (128, 128, 128)
    mean = np.average(colours, axis=0, weights=areas + 1e-12)
    return triple(int(v) for v in np.clip(np.rint(mean * 255), 0, 255))


def _with(obj: ObjectInstance, **changes) -> ObjectInstance:
    return replace(obj, **changes)


def _normals(positions: np.ndarray) -> np.ndarray:
    a, b, c = (positions[:, k].astype(float) for k in range(3))
    cross = np.cross(b - a, c - a)
    return cross / np.maximum(np.linalg.norm(cross, axis=1), 1e-12)[:, None]


def _areas(positions: np.ndarray) -> np.ndarray:
    a, b, c = (positions[:, k].astype(float) for k in range(3))
    return np.linalg.norm(np.cross(b - a, c - a), axis=1) / 2.0
