"""A mesh file -> one triangle soup: every triangle's corners, corner colours and texture.

The soup is the one geometry of a mesh home: collisions, the footprint raster, the camera's
triangles and the console's 3D view are all cut from it (per owner, `home.py`). trimesh reads
the file (glTF/GLB, OBJ, PLY); its scene graph's transforms are applied here, so the soup is in
the file's own frame (the up axis is applied later, `axis.py`).

Appearance, per triangle: a base-colour texture (`texture` >= 0, sampled at `uv`, tinted by
`colour`), else per-corner colours (vertex colours, face colours or the material's base
colour factor; white where the file says nothing).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from ...errors import SceneError
from .container import check_images, gltf_document, triangle_count
from .limits import MESH_LIMITS, MeshLimits


@dataclass(eq=False)
class MeshSoup:
    positions: np.ndarray  # (F, 3, 3) float32, metres
    colours: np.ndarray  # (F, 3, 3) float32 0..1 per corner (a texture's tint where textured)
    uvs: np.ndarray  # (F, 3, 2) float32; 0 where untextured
    texture: np.ndarray  # (F,) int32 index into `textures`, -1: none
    textures: tuple[np.ndarray, ...]  # (H, W, 3) uint8 images

    @property
    def triangles(self) -> int:
        return len(self.positions)

    def subset(self, faces: np.ndarray) -> "MeshSoup":
        return MeshSoup(self.positions[faces], self.colours[faces], self.uvs[faces], self.texture[faces], self.textures)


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


def check_soup(soup: MeshSoup, source: str, limits: MeshLimits) -> None:
    """The limits a soup must keep, read or cached alike."""
    if soup.triangles > limits.max_triangles:
        raise SceneError(source, "triangles", f"{soup.triangles}; at most {limits.max_triangles}")
    if not np.isfinite(soup.positions).all():
        raise SceneError(source, "positions", "not all finite (NaN or infinity in the vertices)")
    pixels = sum(t.shape[0] * t.shape[1] for t in soup.textures)
    if pixels > limits.max_texture_pixels or len(soup.textures) > limits.max_texture_layers:
        raise SceneError(source, "textures", f"{len(soup.textures)} textures, {pixels} pixels; at most "
                         f"{limits.max_texture_layers} and {limits.max_texture_pixels}")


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
    if kind == "vertex":
        colours = (np.asarray(visual.vertex_colors)[:, :3].astype(np.float32) / 255.0)[faces]
    elif kind == "face":
        colours = np.repeat((np.asarray(visual.face_colors)[:, :3].astype(np.float32) / 255.0)[:, None], 3, axis=1)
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


def sample_texture(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Nearest texel of (N, 2) uvs (trimesh's convention: v = 1 is the image's top row), wrapping."""
    h, w = image.shape[:2]
    col = np.floor(np.mod(uv[:, 0], 1.0) * w).astype(np.int64).clip(0, w - 1)
    row = np.floor((1.0 - np.mod(uv[:, 1], 1.0)) * h).astype(np.int64).clip(0, h - 1)
    return image[row, col]
