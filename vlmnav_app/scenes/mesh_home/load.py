"""`load_mesh_home`: the files of a mesh home -> one `Scene` (see the package docstring)."""

from __future__ import annotations

import hashlib
import os
import re
from functools import lru_cache
from pathlib import Path

import numpy as np

from ...errors import SceneError
from ..goals import category_of_phrase
from ..schema import Scene
from .annotation import Annotation, faces_in_box, read_annotation
from .axis import apply, face_normals, frame_to_sim
from .cache import load_home, save_home
from .home import OwnerSpec, build_scene, measure
from .habitat_scene import ScenePlan, read_plan
from .layout import HomeFiles, home_files, split_up
from .limits import MESH_LIMITS, MeshLimits
from .semantic import SemanticObject, read_table, semantic_ids, transfer_ids
from .soup import MeshSoup, check_soup
from .instances import build_soup

LOADER_VERSION = "1"  # part of the digest: a changed reading of the same files is another home
# Raw categories that are the building, not things in it: they join the floor or the structure.
FLOOR_WORDS = frozenset({"floor", "flooring", "floor covering", "ground"})
STRUCTURE_WORDS = frozenset({
    "wall", "walls", "ceiling", "door frame", "doorframe", "door", "doorway", "window", "window frame",
    "beam", "column", "pillar", "stair", "stairs", "staircase", "step", "steps", "railing", "banister",
    "baseboard", "molding", "moulding", "wall panel", "unknown", "misc", "void", "object", "objects", "",
})


def load_mesh_home(path: str | Path, up: str | None = None, limits: MeshLimits = MESH_LIMITS) -> Scene:
    """The mesh home at `path` (a reference may carry `#up=y|z`; `up` overrides it)."""
    text, marked = split_up(str(path))
    files = home_files(Path(text))
    if files.scene_instance:
        plan = read_plan(files.render, limits)
        return _load(files, up or marked, limits, _digest(files, up or marked, plan), plan)
    return _load(files, up or marked, limits, _digest(files, up or marked))


@lru_cache(maxsize=4)
def _load(files: HomeFiles, up: str | None, limits: MeshLimits, digest: str, plan: ScenePlan | None = None) -> Scene:
    """Scenes are immutable: one load per content digest per process (the digest is in the key)."""
    source = str(files.render)
    entry = f"{digest}-{_code_digest()}"  # the cache entry: these files read by this code
    cached = load_home(entry)
    if cached is not None:
        soup, specs, measures, chosen, notes = cached
        check_soup(soup, source, limits)
        _check_extent(soup, source, limits)
        return build_scene(files.name, soup, specs, measures, digest, source, chosen, notes)
    if plan is not None:
        soup, specs, chosen, notes = _read_scene_instance(plan, up, limits)
        specs, measures = measure(soup, specs)
        save_home(entry, soup, specs, measures, chosen, notes)
        return build_scene(files.name, soup, specs, measures, digest, source, chosen, notes)
    from .reader import read_soup  # trimesh: only when the home is read, not found in the cache

    annotation = read_annotation(files.annotation, limits.max_objects) if files.annotation else None
    soup = read_soup(files.render, limits)
    rotation, chosen, floor = frame_to_sim(soup.positions, up or (annotation.up if annotation else None),
                                           source, limits.min_floor_area_m2)
    soup = _moved(soup, rotation, floor)
    _check_extent(soup, source, limits)
    notes = []
    if files.semantic_mesh is not None:
        specs, semantic_notes = _semantic_specs(files, soup, rotation, floor, limits)
        notes += semantic_notes
    elif annotation is not None:
        specs = _annotated_specs(annotation, soup)
    else:
        specs = []
        notes.append("no annotations (no NAME.semantic.txt + NAME.semantic.glb, no NAME.annotation.json): "
                     "the home has no objects to navigate to")
    notes += _level_notes(soup)
    specs, measures = measure(soup, specs)
    save_home(entry, soup, specs, measures, chosen, notes)
    return build_scene(files.name, soup, specs, measures, digest, source, chosen, notes)


def _read_scene_instance(plan: ScenePlan, up: str | None, limits: MeshLimits):
    """A habitat scene instance: the stage and every object instance in one soup, in habitat's
    Y-up world frame, converted as any Y-up file (`--up z` overrides: the world taken as Z-up)."""
    source = str(plan.source)
    soup, owned = build_soup(plan, limits)
    rotation, chosen, floor = frame_to_sim(soup.positions, up or "y", source, limits.min_floor_area_m2)
    soup = _moved(soup, rotation, floor)
    _check_extent(soup, source, limits)
    specs = []
    for placement, faces in owned:
        raw = placement.raw_category
        if not raw or raw in FLOOR_WORDS or raw in STRUCTURE_WORDS:
            continue  # the building (a door, a window) or nameless: structure
        category = category_of_phrase(raw) or _slug(raw)
        specs.append(OwnerSpec(f"{category}_{placement.index}", category, faces, raw_category=raw))
    return soup, specs, chosen, list(plan.notes) + _level_notes(soup)


def _moved(soup: MeshSoup, rotation: np.ndarray, floor: float) -> MeshSoup:
    return MeshSoup(apply(soup.positions, rotation, floor), soup.colours, soup.uvs, soup.texture, soup.textures)


def _check_extent(soup: MeshSoup, source: str, limits: MeshLimits) -> None:
    points = soup.positions.reshape(-1, 3)
    side = max(float(points[:, k].max() - points[:, k].min()) for k in range(3))  # a column at a time: ~10x faster
    if side > limits.max_extent_m:
        raise SceneError(source, "extent", f"{side:.1f} m across; at most {limits.max_extent_m:g} m "
                         "(is it in metres? centimetre files are 100 times too large)")


def _semantic_specs(files: HomeFiles, soup: MeshSoup, rotation, floor, limits: MeshLimits):
    from .reader import read_soup

    mesh_path, table_path = files.semantic_mesh, files.semantic_table
    assert mesh_path is not None and table_path is not None  # layout.py finds both or refuses the home
    table = read_table(table_path, limits.max_objects)
    semantic = _moved(read_soup(mesh_path, limits), rotation, floor)
    ids = transfer_ids(soup, semantic, semantic_ids(semantic, table, str(mesh_path)), str(mesh_path))
    specs, notes = [], []
    order = np.argsort(ids, kind="stable")
    present, starts = np.unique(ids[order], return_index=True)
    groups = np.split(order, starts[1:])
    for object_id, faces in zip(present.tolist(), groups):
        obj = table.get(object_id)
        if obj is None:
            continue
        raw = obj.raw_category.lower()
        if raw in FLOOR_WORDS or raw in STRUCTURE_WORDS:
            if "stair" in raw:
                notes.append(f"stairs (object {object_id}) are obstacles: only the ground floor is navigable")
            continue
        specs.append(_spec(obj, faces))
    return specs, notes


def _spec(obj: SemanticObject, faces: np.ndarray) -> OwnerSpec:
    category = category_of_phrase(obj.raw_category) or _slug(obj.raw_category)
    room = f"region_{obj.region}" if obj.region is not None else ""
    return OwnerSpec(f"{category}_{obj.id}", category, faces, room=room, raw_category=obj.raw_category)


def _annotated_specs(annotation: Annotation, soup: MeshSoup) -> list[OwnerSpec]:
    centroids = soup.positions.mean(axis=1)
    taken = np.zeros(len(centroids), bool)
    rooms: dict[str, str] = {}  # the annotation's room name -> room_N
    specs = []
    for obj in annotation.objects:
        faces = faces_in_box(centroids, obj.box)
        faces = faces[~taken[faces]]
        taken[faces] = True
        category = category_of_phrase(obj.raw_category) or _slug(obj.raw_category)
        room = rooms.setdefault(obj.room, f"room_{len(rooms) + 1}") if obj.room else ""
        if len(faces):
            specs.append(OwnerSpec(obj.id, category, faces, room=room, raw_category=obj.raw_category,
                                   description=obj.description, box=obj.box))
    return specs


def _level_notes(soup: MeshSoup) -> list[str]:
    """Upward surfaces 2 m or more up with a storey's headroom above them: an upper floor the
    agent is not given (one storey per home). A ceiling slab's top has nothing above it."""
    normals, areas = face_normals(soup.positions)
    heights = soup.positions.mean(axis=1)[:, 2]
    top = float(soup.positions[..., 2].max())
    upper = (normals[:, 2] > 0.9) & (heights > 2.0) & (heights < top - 1.5)
    if areas[upper].sum() > 10.0:
        return [f"{areas[upper].sum():.0f} m^2 of floor-like surface lies 2 m or more above the ground floor: "
                "upper storeys are not navigable (one storey per home)"]
    return []


def _slug(text: str) -> str:
    slug = re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")
    return slug[:40] or "object"


def _digest(files: HomeFiles, up: str | None, plan: ScenePlan | None = None) -> str:
    """The files' bytes and the options; a scene instance's: every file its plan read and every
    mesh it places, each by its path too (a template resolved to another config is another home)."""
    digest = hashlib.sha256(f"mesh-home:{LOADER_VERSION}:{up}".encode())
    paths: list[Path | None]
    if plan is not None:
        paths = [files.render, *plan.files, *plan.meshes]
    else:
        paths = [files.render, files.semantic_mesh, files.semantic_table, files.annotation]
    for path in paths:
        if path is None:
            digest.update(b"-")
            continue
        if plan is not None:  # where it lies beside the scene instance (a moved dataset is the same home)
            digest.update(os.path.relpath(path.resolve(), files.render.resolve().parent).encode())
        with open(path, "rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
        digest.update(b"|")
    for mesh in plan.meshes if plan is not None else [files.render]:
        _hash_gltf_resources(mesh, digest)
    return digest.hexdigest()[:16]


@lru_cache(maxsize=1)
def _code_digest() -> str:
    """The loader's own code: a cache entry made by other code is not read."""
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).resolve().parent.glob("*.py")):
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def _hash_gltf_resources(render: Path, digest) -> None:
    """A .gltf's buffers and images are files beside it: they are its content too."""
    if render.suffix.lower() != ".gltf":
        return
    for sibling in sorted(render.parent.iterdir()):
        if sibling.suffix.lower() in (".bin", ".png", ".jpg", ".jpeg"):
            digest.update(sibling.name.encode())
            digest.update(sibling.read_bytes())
