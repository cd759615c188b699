"""Procedural surface textures named in scene files (`"texture": "wood"`).

A texture is drawn from the material's colour, so a scene file only names it. Images are
deterministic (same name, colour and size -> same pixels) so renders are reproducible. The
simulator and the 3D view may both use `texture_image`; one texture image covers
`texture_scale` metres of surface.
"""

from __future__ import annotations

import zlib
from typing import Literal, get_args

import numpy as np

Texture = Literal["wood", "tiles", "carpet", "checker", "stripes", "plaster"]  # a scene file's "texture"
TEXTURES: tuple[str, ...] = get_args(Texture)


def _rng(name: str, color) -> np.random.Generator:
    return np.random.default_rng(zlib.crc32(f"{name}:{tuple(color)}".encode()))


def _shade(color, factor: np.ndarray) -> np.ndarray:
    base = np.asarray(color, dtype=np.float32)
    return np.clip(base[None, None, :] * factor[..., None], 0, 255).astype(np.uint8)


def _wood(color, n: int, rng) -> np.ndarray:
    """Planks along x: a shade per plank, darker seams, soft grain."""
    y, x = np.mgrid[0:n, 0:n] / n
    planks = 4
    plank = np.floor(y * planks).astype(int)
    plank_shade = 0.88 + 0.2 * rng.random(planks)[plank]
    grain = 0.05 * np.sin(2 * np.pi * (x * 3 + 9 * y + 0.6 * np.sin(6 * np.pi * x)))
    seam = (np.abs((y * planks) % 1.0) < 0.04) * 0.3
    return _shade(color, plank_shade + grain - seam)


def _tiles(color, n: int, rng) -> np.ndarray:
    y, x = np.mgrid[0:n, 0:n] / n
    count = 4
    grout = (((x * count) % 1.0) < 0.05) | (((y * count) % 1.0) < 0.05)
    per_tile = 0.95 + 0.08 * rng.random((count, count))
    tile = per_tile[np.minimum((y * count).astype(int), count - 1), np.minimum((x * count).astype(int), count - 1)]
    return _shade(color, np.where(grout, 0.7, tile))


def _carpet(color, n: int, rng) -> np.ndarray:
    return _shade(color, 0.9 + 0.15 * rng.random((n, n)))


def _checker(color, n: int, rng) -> np.ndarray:
    y, x = np.mgrid[0:n, 0:n] / n
    squares = ((np.floor(x * 4) + np.floor(y * 4)) % 2).astype(np.float32)
    return _shade(color, 0.65 + 0.4 * squares)


def _stripes(color, n: int, rng) -> np.ndarray:
    x = np.mgrid[0:n, 0:n][1] / n
    return _shade(color, 0.9 + 0.12 * (np.floor(x * 8) % 2))


def _plaster(color, n: int, rng) -> np.ndarray:
    from scipy.ndimage import gaussian_filter

    # Smooth, seamless mottling: blurred noise with wrap-around so the texture tiles.
    smooth = gaussian_filter(rng.random((n, n)), sigma=n / 32, mode="wrap")
    smooth = (smooth - smooth.min()) / max(float(np.ptp(smooth)), 1e-9)
    return _shade(color, 0.95 + 0.07 * smooth)


_DRAW = {"wood": _wood, "tiles": _tiles, "carpet": _carpet, "checker": _checker, "stripes": _stripes,
         "plaster": _plaster}


def texture_image(name: str, color, size: int = 128) -> np.ndarray:
    """(size, size, 3) uint8 image of texture `name` in `color` (0..255 RGB)."""
    if name not in _DRAW:
        raise ValueError(f"unknown texture {name!r}; known: {', '.join(TEXTURES)}")
    return _DRAW[name](color, size, _rng(name, color))
