"""One triangle soup: every triangle's corners, corner colours and texture (`reader.py` makes
one from a mesh file; the disk cache keeps it, `cache.py`).

The soup is the one geometry of a mesh home: collisions, the footprint raster, the camera's
triangles and the console's 3D view are all cut from it (per owner, `home.py`).

Appearance, per triangle: a base-colour texture (`texture` >= 0, sampled at `uv`, tinted by
`colour`), else per-corner colours (vertex colours, face colours or the material's base
colour factor; white where the file says nothing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import SceneError
from .limits import MeshLimits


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


def sample_texture(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Nearest texel of (N, 2) uvs (trimesh's convention: v = 1 is the image's top row), wrapping."""
    h, w = image.shape[:2]
    col = np.floor(np.mod(uv[:, 0], 1.0) * w).astype(np.int64).clip(0, w - 1)
    row = np.floor((1.0 - np.mod(uv[:, 1], 1.0)) * h).astype(np.int64).clip(0, h - 1)
    return image[row, col]
