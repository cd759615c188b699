"""Which files make a mesh home, from the one path a user gives.

    path/NAME.glb                  the render mesh (or .gltf, .obj, .ply)
    path/NAME.semantic.glb         HM3D-Semantics: the same surfaces coloured per object
    path/NAME.semantic.txt         HM3D-Semantics: id,HEXCOLOUR,"raw category",region per object
    path/NAME.annotation.json      this project's annotation of a plain mesh (annotation.py)
    path/NAME.scene_instance.json  a habitat scene instance (HSSD, ReplicaCAD): a stage and object
                                   instances from the scene dataset above it (habitat_scene.py)

`--scene path/NAME.glb` finds its siblings; giving `NAME.semantic.glb` itself means its render
mesh beside it. A reference may end in `#up=y` or `#up=z` (what `--up` adds), so that an episode
file naming the home keeps the axis it was made with.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ...errors import SceneError
from .axis import UP_CHOICES

MESH_SUFFIXES = (".glb", ".gltf", ".obj", ".ply")
SCENE_INSTANCE_SUFFIX = ".scene_instance.json"
UP_MARK = "#up="


@dataclass(frozen=True)
class HomeFiles:
    name: str
    render: Path
    semantic_mesh: Path | None = None
    semantic_table: Path | None = None
    annotation: Path | None = None
    scene_instance: bool = False  # `render` is a habitat NAME.scene_instance.json


def is_mesh_reference(text: str) -> bool:
    """A scene reference that names a mesh home (a mesh file, maybe with `#up=`)."""
    path, _ = split_up(str(text))
    lower = path.lower()
    return lower.endswith(MESH_SUFFIXES) or lower.endswith(SCENE_INSTANCE_SUFFIX)


def split_up(text: str) -> tuple[str, str | None]:
    """"home.glb#up=z" -> ("home.glb", "z")."""
    if UP_MARK in text:
        path, _, up = text.rpartition(UP_MARK)
        if up not in UP_CHOICES:
            raise SceneError(text, "up", f"{up!r}; choose one of {', '.join(UP_CHOICES)}")
        return path, up
    return text, None


def with_up(text: str, up: str | None) -> str:
    """The reference with `#up=` set (None: as it is)."""
    path, old = split_up(str(text))
    chosen = up or old
    return f"{path}{UP_MARK}{chosen}" if chosen else path


def home_files(path: Path) -> HomeFiles:
    source = str(path)
    if not path.is_file():
        raise SceneError(source, "file", "not found")
    if path.name.lower().endswith(SCENE_INSTANCE_SUFFIX):
        return HomeFiles(path.name[: -len(SCENE_INSTANCE_SUFFIX)], path, scene_instance=True)
    name = path.name
    for suffix in MESH_SUFFIXES:
        if name.lower().endswith(suffix):
            name = name[: -len(suffix)]
            break
    if name.lower().endswith(".semantic"):  # the semantic mesh given: its render mesh is beside it
        name = name[: -len(".semantic")]
        render = path.with_name(name + path.suffix)
        if not render.is_file():
            raise SceneError(source, "file", f"a semantic mesh; its render mesh {render.name} is not beside it")
        path = render
    folder = path.parent
    semantic_mesh = _first(folder, name + ".semantic", MESH_SUFFIXES)
    table = folder / f"{name}.semantic.txt"
    annotation = folder / f"{name}.annotation.json"
    if semantic_mesh is not None and not table.is_file():
        raise SceneError(str(semantic_mesh), "semantic.txt", f"{table.name} is missing beside it (HM3D-Semantics layout)")
    if table.is_file() and semantic_mesh is None:
        raise SceneError(str(table), "semantic mesh", f"{name}.semantic.glb is missing beside it (HM3D-Semantics layout)")
    return HomeFiles(name, path, semantic_mesh, table if table.is_file() else None,
                     annotation if annotation.is_file() else None)


def _first(folder: Path, stem: str, suffixes) -> Path | None:
    for suffix in suffixes:
        candidate = folder / f"{stem}{suffix}"
        if candidate.is_file():
            return candidate
    return None
