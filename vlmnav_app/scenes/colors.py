"""Colour names: the words descriptions use for an object's colour.

Scenes should pick colours from `PALETTE` so that the word a description uses is unambiguous;
`color_name` gives the nearest palette word for any RGB triple.
"""

from __future__ import annotations

from functools import lru_cache

from .schema import RGB

PALETTE: dict[str, RGB] = {
    "white": (245, 245, 245),
    "cream": (240, 230, 200),
    "light grey": (190, 190, 190),
    "grey": (128, 128, 128),
    "dark grey": (70, 70, 70),
    "black": (30, 30, 30),
    "beige": (215, 195, 160),
    "brown": (120, 80, 45),
    "dark brown": (75, 50, 30),
    "red": (190, 40, 40),
    "orange": (230, 130, 40),
    "terracotta": (190, 100, 60),
    "yellow": (230, 200, 50),
    "olive": (120, 120, 50),
    "green": (50, 140, 60),
    "dark green": (30, 80, 40),
    "teal": (30, 130, 130),
    "light blue": (140, 180, 230),
    "blue": (40, 80, 190),
    "navy": (25, 35, 90),
    "purple": (120, 60, 150),
    "pink": (230, 140, 170),
}


def _distance(a: RGB, b: RGB) -> float:
    # "Redmean" weighting: a cheap perceptual approximation, good enough to name a colour.
    rmean = (a[0] + b[0]) / 2.0
    dr, dg, db = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return (2 + rmean / 256) * dr * dr + 4 * dg * dg + (2 + (255 - rmean) / 256) * db * db


def color_name(rgb: RGB) -> str:
    """The palette word nearest to `rgb`."""
    return _nearest(tuple(rgb))


@lru_cache(maxsize=65536)
def _nearest(rgb: RGB) -> str:
    """Cached: a mesh home's descriptions name the colours of hundreds of objects many times."""
    return min(PALETTE, key=lambda name: _distance(PALETTE[name], rgb))
