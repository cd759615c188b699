"""Procedural surface textures on TinyRenderer boxes (wood, tiles, carpet, ...).

The images come from `vlmnav_app.scenes.textures.texture_image`, the same ones the console's 3D
view uses, so the agent's camera and the human's view agree.

pybullet's primitive boxes carry no usable texture coordinates, so a textured box is drawn as a
raw-vertex mesh whose UVs run in metres / texture_scale; TinyRenderer wraps UVs, so one small
image repeats across a floor at the material's scale. (pybullet's EGL renderer does not draw
raw-vertex meshes: the world turns textures off with EGL.)

Each texture image is written once per (texture, colour) as a PNG (pybullet loads textures
from files only): in the shared cache folder (`disk_cache.py`), so every world, worker and later
run only loads it; without a cache folder, in a private temporary folder per world.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import threading
from pathlib import Path

import numpy as np
import pybullet as pb

from vlmnav_app.scenes import textures as patterns
from vlmnav_app.scenes.parts import Part
from vlmnav_app.scenes.textures import TEXTURES, texture_image

from .disk_cache import cache_dir

TEXTURE_PIXELS = 128  # one repeat, as drawn by scenes.textures
UPSAMPLE = 4  # TinyRenderer samples the nearest texel: bilinear upsampling here smooths it


# (outward normal, u axis, v axis) per face of a unit box centred at the origin
BOX_FACES = (  # (normal, u axis, v axis) of each face, as box_mesh builds them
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
    vertices: list[list[float]] = []
    uvs: list[list[float]] = []
    normals: list[list[float]] = []
    indices: list[int] = []
    for normal, u_axis, v_axis in BOX_FACES:
        n, u, v = (np.asarray(a, float) for a in (normal, u_axis, v_axis))
        base = len(vertices)
        for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            corner = (n + su * u + sv * v) * half
            vertices.append(corner.tolist())
            uvs.append([float(corner @ u) / scale, float(corner @ v) / scale])
            normals.append(n.tolist())
        indices += [base, base + 1, base + 2, base, base + 2, base + 3]
    return vertices, indices, uvs, normals


def _smooth(image: np.ndarray, factor: int) -> np.ndarray:
    """Bilinear upsampling of a tiling image, wrapping at the edges so the tiles still meet."""
    import cv2

    n = image.shape[0]
    padded = np.pad(image, ((1, 1), (1, 1), (0, 0)), mode="wrap")
    big = cv2.resize(padded, None, fx=factor, fy=factor, interpolation=cv2.INTER_LINEAR)
    return np.ascontiguousarray(big[factor : factor + n * factor, factor : factor + n * factor])


def part_texture_key(part: Part) -> tuple[str, tuple[int, int, int]] | None:
    """(pattern, 0..255 colour) of a textured box; None for a part drawn in its flat colour."""
    if part.texture is None or not TextureCache.supports(part):  # supports() already refuses None
        return None
    r, g, b = (int(round(c * 255)) for c in part.color)
    return part.texture, (r, g, b)


def texture_pixels(texture: str, color: tuple[int, int, int]) -> np.ndarray:
    """The (512, 512, 3) uint8 image both renderers sample, nearest texel, wrapping."""
    return _smooth(texture_image(texture, color, TEXTURE_PIXELS), UPSAMPLE).astype(np.uint8)
_PNG_PATHS: dict[tuple[str, str, tuple[int, int, int]], Path] = {}  # (folder, texture, colour) -> PNG
_PNG_LOCK = threading.Lock()


def _texture_folder() -> Path | None:
    """The shared folder of texture PNGs (disk_cache.py's cache dir), named by the code that
    draws them, so a changed pattern never reads an old image; None when the cache is off."""
    folder = cache_dir()
    if folder is None:
        return None
    import hashlib

    digest = hashlib.sha256(Path(patterns.__file__).read_bytes() + Path(__file__).read_bytes()).hexdigest()[:12]
    return folder / "textures" / digest


def texture_png(texture: str, color: tuple[int, int, int], private: Path) -> Path:
    """The PNG of one (pattern, colour): drawn and encoded once per cache folder (or per process
    without one), then only loaded - encoding was 60% of building an environment."""
    folder = _texture_folder() or private
    key = (str(folder), texture, color)
    with _PNG_LOCK:
        known = _PNG_PATHS.get(key)
    if known is not None and known.is_file():
        return known
    path = folder / f"{texture}_{color[0]}_{color[1]}_{color[2]}.png"
    if not path.is_file():
        from PIL import Image

        image = texture_pixels(texture, color)
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=folder, suffix=".png")
            with os.fdopen(fd, "wb") as handle:
                Image.fromarray(image.astype(np.uint8)).save(handle, format="PNG")
            os.replace(tmp, path)  # whole files only: another process may be reading it
        except OSError:  # an unwritable cache folder: this world's own private one
            path = private / path.name
            Image.fromarray(image.astype(np.uint8)).save(path)
            return path
    if folder != private:
        with _PNG_LOCK:
            _PNG_PATHS[key] = path
    return path


class TextureCache:
    """Textures of one pybullet client, loaded once per (pattern, colour)."""

    def __init__(self, client: int):
        self.client = client
        self._folder = Path(tempfile.mkdtemp(prefix="vlmnav_textures_"))
        self._ids: dict[tuple[str, tuple[int, int, int]], int] = {}

    @staticmethod
    def supports(part: Part) -> bool:
        return part.shape == "box" and part.texture in TEXTURES

    def get(self, part: Part) -> int | None:
        key = part_texture_key(part)
        if key is None:
            return None
        texture, color = key  # the part's texture, narrowed to str
        if key not in self._ids:
            path = texture_png(texture, color, self._folder)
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
