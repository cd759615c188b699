"""A mesh file -> a `MeshSoup` in the file's own frame (the up axis is applied later, `axis.py`).

trimesh reads the file (glTF/GLB, OBJ, PLY) and its scene graph's transforms are applied here.
This is the only module that imports trimesh (seconds to import): a home found in the disk
cache is built without it.
"""

from __future__ import annotations

import warnings
from typing import cast
from pathlib import Path

import numpy as np
import trimesh

from ...errors import SceneError
from .container import check_images, gltf_document, triangle_count
from .limits import MESH_LIMITS, MeshLimits
from .soup import MeshSoup, check_soup


def read_soup(path: Path, limits: MeshLimits = MESH_LIMITS) -> MeshSoup:
    """The file's triangles in its own frame; SceneError (one line) for anything unreadable."""
    source = str(path)
    if not path.is_file():
        raise SceneError(source, "file", "not found")
    size = path.stat().st_size
    if size > limits.max_file_bytes:
        raise SceneError(source, "file", f"{size} bytes; at most {limits.max_file_bytes} are read")
    document = gltf_document(path)
    if document is not None:
        check_images(path, document)
        declared = triangle_count(document)
        if declared > limits.max_triangles:
            raise SceneError(source, "triangles", f"{declared} declared; at most {limits.max_triangles}")
    loaded = _load(path)
    pieces = [_piece(geometry, transform) for geometry, transform in _geometries(loaded)]
    pieces = [p for p in pieces if p is not None]
    if not pieces:
        raise SceneError(source, "triangles", "the file holds no triangles")
    soup = _join(pieces)
    check_soup(soup, source, limits)
    return soup


def _load(path: Path):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return trimesh.load(str(path), force="scene", process=False)
    except SceneError:
        raise
    except Exception as error:  # trimesh raises many kinds for a damaged file
        raise SceneError(str(path), "file", f"cannot be read as a mesh ({type(error).__name__}: {_first_line(error)})") from None


def _first_line(error: Exception) -> str:
    text = str(error).strip()
    return text.splitlines()[0][:200] if text else "no message"


def _geometries(loaded):
    """(Trimesh, 4x4 world transform) for every mesh instance in the scene graph."""
    if isinstance(loaded, trimesh.Trimesh):
        yield loaded, np.eye(4)
        return
    for node in loaded.graph.nodes_geometry:
        transform, name = loaded.graph[node]
        geometry = loaded.geometry.get(name)
        if isinstance(geometry, trimesh.Trimesh):
            yield geometry, np.asarray(transform, float)


def _piece(mesh: trimesh.Trimesh, transform: np.ndarray):
    faces = np.asarray(mesh.faces, np.int64)
    if not len(faces):
        return None
    vertices = np.asarray(mesh.vertices, float) @ transform[:3, :3].T + transform[:3, 3]
    positions = vertices[faces].astype(np.float32)
    n = len(faces)
    colours = np.ones((n, 3, 3), np.float32)
    uvs = np.zeros((n, 3, 2), np.float32)
    image = None
    visual = mesh.visual
    kind = getattr(visual, "kind", None)
    # kinds "vertex" and "face" are ColorVisuals' (TextureVisuals' kind is "texture")
    if kind == "vertex":
        colours = (np.asarray(cast(trimesh.visual.ColorVisuals, visual).vertex_colors)[:, :3].astype(np.float32) / 255.0)[faces]
    elif kind == "face":
        colours = np.repeat((np.asarray(cast(trimesh.visual.ColorVisuals, visual).face_colors)[:, :3].astype(np.float32) / 255.0)[:, None], 3, axis=1)
    elif isinstance(visual, trimesh.visual.TextureVisuals):
        material = visual.material
        factor = _base_colour_factor(material)
        colours[:] = factor
        image = _base_colour_image(material)
        uv = getattr(visual, "uv", None)
        if image is not None and uv is not None and len(uv) == len(vertices):
            uvs = np.asarray(uv, np.float32)[faces]
        else:
            image = None
    return positions, colours, uvs, image


def _base_colour_factor(material) -> np.ndarray:
    factor = getattr(material, "baseColorFactor", None)
    if factor is None:
        factor = getattr(material, "diffuse", None)
    if factor is None:
        return np.ones(3, np.float32)
    factor = np.asarray(factor, float).ravel()[:3]
    return (factor / 255.0 if factor.max() > 1.0 else factor).astype(np.float32)


def _base_colour_image(material):
    image = getattr(material, "baseColorTexture", None)
    if image is None:
        image = getattr(material, "image", None)
    return image  # a PIL image; converted once per image in `_join`


def _join(pieces) -> MeshSoup:
    textures: list[np.ndarray] = []
    index_of: dict[int, int] = {}
    positions, colours, uvs, texture = [], [], [], []
    for p, c, u, image in pieces:
        layer = -1
        if image is not None:
            key = id(image)
            if key not in index_of:
                index_of[key] = len(textures)
                textures.append(np.asarray(image.convert("RGB"), np.uint8))
            layer = index_of[key]
        positions.append(p)
        colours.append(c)
        uvs.append(u)
        texture.append(np.full(len(p), layer, np.int32))
    return MeshSoup(np.concatenate(positions), np.concatenate(colours), np.concatenate(uvs),
                    np.concatenate(texture), tuple(textures))
