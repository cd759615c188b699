"""One of our apartments -> the HM3D-Semantics v0.2 layout, so it opens in habitat-sim, Blender
or any glTF viewer (and comes back through the mesh-home loader).

    DIR/NAME/NAME.glb            the render mesh: one node per owner (floor, wall, object), vertex colours
    DIR/NAME/NAME.semantic.glb   the same surfaces as one mesh, each object's in its id's flat colour
    DIR/NAME/NAME.semantic.txt   "HM3D Semantic Annotations", then id,HEXCOLOUR,"raw category",region

The geometry is `scenes/meshes.py`'s, the solids the simulator collides with and renders; glTF is
Y-up metres, so every vertex goes through `habitat_frame.points_to_habitat` (the one conversion).
Floors and walls are annotated objects of their own ("floor", "wall"), as HM3D annotates them;
a region is the index of the room in the scene file (a wall's: the first room its midpoint
touches). Procedural textures are not written: a textured part has its base colour.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np
import trimesh

from ..errors import UserError
from .habitat_frame import points_to_habitat
from .meshes import owner_meshes
from .parts import scene_parts
from .schema import Scene

SEMANTIC_HEADER = "HM3D Semantic Annotations"
NO_REGION = -1  # a wall that touches no room (never for a valid scene)
# Semantic colours: id * an odd number, modulo 2**24, is a bijection on 24-bit colours, so every
# id has its own colour, never black (id 0 is HM3D's "unannotated"), and neighbouring ids differ.
_COLOR_MULTIPLIER = 2654435761 % (1 << 24) | 1
SUFFIXES = (".glb", ".semantic.glb", ".semantic.txt")


@dataclass(frozen=True)
class SemanticObject:
    """One row of NAME.semantic.txt."""

    id: int  # 1, 2, ... in the order the owners' meshes come
    owner: str  # the part owner: "floor:kitchen", "wall:3", "sofa_1"
    raw_category: str  # what an annotator would write: "floor", "wall", "coffee table"
    region: int  # index of the room in scene.rooms

    @property
    def color(self) -> tuple[int, int, int]:
        return semantic_color(self.id)

    def row(self) -> str:
        r, g, b = self.color
        return f'{self.id},{r:02X}{g:02X}{b:02X},"{self.raw_category}",{self.region}'


@dataclass(frozen=True)
class ExportResult:
    folder: Path
    paths: tuple[Path, ...]
    objects: tuple[SemanticObject, ...]
    triangles: int


def semantic_color(object_id: int) -> tuple[int, int, int]:
    value = (object_id * _COLOR_MULTIPLIER) % (1 << 24)
    return (value >> 16) & 255, (value >> 8) & 255, value & 255


def export_name(name_or_path: str) -> str:
    """The files' stem: a bundled scene's name, or a scene file's stem, made file-name safe."""
    text = str(name_or_path)
    stem = Path(text).name[: -len(".json")] if text.endswith(".json") else Path(text).name
    safe = re.sub(r"[^A-Za-z0-9_-]+", "_", stem).strip("_")
    if not safe:
        raise UserError(f"cannot name the export after {text!r}; rename the scene file")
    return safe


def semantic_objects(scene: Scene, owners: list[str]) -> list[SemanticObject]:
    rooms = {room.id: index for index, room in enumerate(scene.rooms)}
    objects = {obj.id: obj for obj in scene.objects}
    rows = []
    for number, owner in enumerate(owners, start=1):
        kind, _, rest = owner.partition(":")
        if kind == "floor" and rest in rooms:
            rows.append(SemanticObject(number, owner, "floor", rooms[rest]))
        elif kind == "wall" and rest.isdigit():
            rows.append(SemanticObject(number, owner, "wall", _wall_region(scene, int(rest))))
        else:
            obj = objects[owner]
            rows.append(SemanticObject(number, owner, obj.category.replace("_", " "), rooms[obj.room]))
    return rows


def _wall_region(scene: Scene, index: int) -> int:
    wall = scene.walls[index]
    mid_x = (wall.start[0] + wall.end[0]) / 2
    mid_y = (wall.start[1] + wall.end[1]) / 2
    for number, room in enumerate(scene.rooms):
        if room.contains(mid_x, mid_y):
            return number
    return NO_REGION


def _y_up(mesh: trimesh.Trimesh, rgba: np.ndarray | None = None) -> trimesh.Trimesh:
    """A copy in glTF's frame; `rgba` repaints every vertex (the semantic mesh)."""
    if rgba is None:  # owner_meshes' meshes are coloured per vertex (meshes.part_mesh)
        colors = cast(trimesh.visual.ColorVisuals, mesh.visual).vertex_colors
    else:
        colors = np.tile(rgba, (len(mesh.vertices), 1))
    return trimesh.Trimesh(vertices=points_to_habitat(mesh.vertices), faces=mesh.faces.copy(),
                           vertex_colors=colors, process=False)


def render_glb(meshes: dict[str, trimesh.Trimesh]) -> bytes:
    scene = trimesh.Scene()
    for owner, mesh in meshes.items():
        scene.add_geometry(_y_up(mesh), node_name=owner, geom_name=owner)
    return scene.export(file_type="glb")


def semantic_glb(meshes: dict[str, trimesh.Trimesh], objects: list[SemanticObject]) -> bytes:
    painted = [_y_up(meshes[o.owner], np.array([*o.color, 255], dtype=np.uint8)) for o in objects]
    merged = trimesh.util.concatenate(painted)
    scene = trimesh.Scene()
    scene.add_geometry(merged, node_name="semantic", geom_name="semantic")
    return scene.export(file_type="glb")


def semantic_txt(objects: list[SemanticObject]) -> str:
    return "\n".join([SEMANTIC_HEADER, *(o.row() for o in objects)]) + "\n"


def export_scene(scene: Scene, out_dir: Path, name: str, *, force: bool = False,
                 meshes: dict[str, trimesh.Trimesh] | None = None) -> ExportResult:
    """Write the three files into out_dir/name/ (refusing to overwrite without `force`).
    `meshes`: the scene's `owner_meshes`, when the caller has built them already (they are
    most of an export's time)."""
    if scene.mesh is not None:  # its own files are already a mesh layout; its parts are not primitives
        raise UserError(f"{scene.source or name} is a mesh home: only apartments made of parts (scene JSON) "
                        "are exported")
    if not out_dir.is_dir():
        raise UserError(f"--out: folder {out_dir} does not exist")
    folder = out_dir / name
    paths = tuple(folder / f"{name}{suffix}" for suffix in SUFFIXES)
    existing = [p for p in paths if p.exists()]
    if existing and not force:
        raise UserError(f"{existing[0]} exists; pass --force to overwrite it")
    meshes = meshes if meshes is not None else owner_meshes(scene_parts(scene))
    objects = semantic_objects(scene, list(meshes))
    contents = (render_glb(meshes), semantic_glb(meshes, objects), semantic_txt(objects).encode("utf-8"))
    folder.mkdir(exist_ok=True)
    for path, data in zip(paths, contents):
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_bytes(data)
        tmp.replace(path)
    triangles = sum(len(mesh.faces) for mesh in meshes.values())
    return ExportResult(folder, paths, tuple(objects), triangles)
