"""Procedural surface textures for TinyRenderer: checker, stripes, wood, tiles.

pybullet's primitive boxes carry no usable texture coordinates, so a textured box is drawn as a
raw-vertex mesh whose UVs run in metres / texture_scale; TinyRenderer wraps UVs, so one small
image repeats across a floor at the material's scale. (pybullet's EGL renderer does not draw
raw-vertex meshes: the world turns textures off with EGL.)

Each texture is the part's colour modulated by a grey pattern, written once per (texture,
colour) as a PNG in a private temporary folder (pybullet loads textures from files only).
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np
import pybullet as pb

from vlmnav_app.scenes.parts import Part

TEXTURE_PIXELS = 64  # one repeat


def _checker(n: int) -> np.ndarray:
    ij = np.indices((n, n)) // (n // 2)
    return np.where((ij[0] + ij[1]) % 2 == 0, 1.0, 0.72)


def _stripes(n: int) -> np.ndarray:
    rows = (np.arange(n) // (n // 4)) % 2
    return np.repeat(np.where(rows == 0, 1.0, 0.8)[None, :], n, axis=0)


def _wood(n: int) -> np.ndarray:
    """Planks along u with a fine, deterministic grain."""
    v, u = np.indices((n, n)) / n
    grain = 0.92 + 0.06 * np.sin(2 * np.pi * (v * 9 + 0.35 * np.sin(2 * np.pi * u * 2)))
    seams = np.where((np.arange(n) % (n // 4)) == 0, 0.7, 1.0)[:, None]
    return grain * seams


def _tiles(n: int) -> np.ndarray:
    grout = np.ones((n, n))
    width = max(1, n // 24)
    grout[:width, :] = 0.65
    grout[:, :width] = 0.65
    return grout


PATTERNS = {"checker": _checker, "stripes": _stripes, "wood": _wood, "tiles": _tiles}

# (outward normal, u axis, v axis) per face of a unit box centred at the origin
_FACES = (
    ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    ((-1, 0, 0), (0, -1, 0), (0, 0, 1)),
    ((0, 1, 0), (-1, 0, 0), (0, 0, 1)),
    ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((0, 0, -1), (1, 0, 0), (0, -1, 0)),
)


def box_mesh(size: tuple[float, float, float], scale: float):
    """Vertices, indices, UVs (metres / scale) and normals of a box of full extents `size`."""
    half = np.asarray(size, float) / 2
    vertices, indices, uvs, normals = [], [], [], []
    for normal, u_axis, v_axis in _FACES:
        n, u, v = (np.asarray(a, float) for a in (normal, u_axis, v_axis))
        base = len(vertices)
        for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            corner = (n + su * u + sv * v) * half
            vertices.append(corner.tolist())
            uvs.append([float(corner @ u) / scale, float(corner @ v) / scale])
            normals.append(n.tolist())
        indices += [base, base + 1, base + 2, base, base + 2, base + 3]
    return vertices, indices, uvs, normals


class TextureCache:
    """Textures of one pybullet client, loaded once per (pattern, colour)."""

    def __init__(self, client: int):
        self.client = client
        self._folder = Path(tempfile.mkdtemp(prefix="vlmnav_textures_"))
        self._ids: dict[tuple[str, tuple[int, int, int]], int] = {}

    @staticmethod
    def supports(part: Part) -> bool:
        return part.shape == "box" and part.texture in PATTERNS

    def get(self, part: Part) -> int | None:
        if not self.supports(part):
            return None
        color = tuple(int(round(c * 255)) for c in part.color)
        key = (part.texture, color)
        if key not in self._ids:
            from PIL import Image

            pattern = PATTERNS[part.texture](TEXTURE_PIXELS)
            image = np.clip(pattern[:, :, None] * np.asarray(color)[None, None, :], 0, 255)
            path = self._folder / f"{part.texture}_{color[0]}_{color[1]}_{color[2]}.png"
            Image.fromarray(image.astype(np.uint8)).save(path)
            self._ids[key] = pb.loadTexture(str(path), physicsClientId=self.client)
        return self._ids[key]

    def textured_box(self, part: Part, common: dict) -> int:
        """A raw-vertex box with metric UVs; its colour comes from the texture (white tint)."""
        vertices, indices, uvs, normals = box_mesh(part.size, max(part.texture_scale, 1e-3))
        kw = dict(common, rgbaColor=(1.0, 1.0, 1.0, 1.0))
        return pb.createVisualShape(
            pb.GEOM_MESH, vertices=vertices, indices=indices, uvs=uvs, normals=normals, **kw
        )

    def close(self) -> None:
        shutil.rmtree(self._folder, ignore_errors=True)
