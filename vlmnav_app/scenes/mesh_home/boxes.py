"""An object's oriented box from its triangles: the smallest-area rectangle around its floor
projection (rotating calipers over the convex hull's edges), yaw about z, and its z range.
The box is what the rest of the product reads of an object (position, yaw, size: its footprint
for descriptions, the goal picker, the success region's reach); the triangles stay its shape."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..primitive import triple

MIN_SIDE_M = 0.05  # scenes' smallest object side (scenes/limits.py)


@dataclass(frozen=True)
class OrientedBox:
    center: tuple[float, float, float]
    size: tuple[float, float, float]  # along the box's local x, local y, and z
    yaw: float  # radians, local x's direction

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        offset = np.asarray(points, float) - np.asarray(self.center)
        local = np.stack([offset[:, 0] * c + offset[:, 1] * s, -offset[:, 0] * s + offset[:, 1] * c, offset[:, 2]], 1)
        return np.all(np.abs(local) <= np.asarray(self.size) / 2 + margin, axis=1)


def oriented_box(points: np.ndarray) -> OrientedBox:
    points = np.asarray(points, float).reshape(-1, 3)
    z0, z1 = float(points[:, 2].min()), float(points[:, 2].max())
    xy = _hull(points[:, :2])
    best = None
    for angle in _candidate_angles(xy):
        c, s = math.cos(angle), math.sin(angle)
        u = xy[:, 0] * c + xy[:, 1] * s
        v = -xy[:, 0] * s + xy[:, 1] * c
        area = (u.max() - u.min()) * (v.max() - v.min())
        if best is None or area < best[0] - 1e-9:
            best = (area, angle, u.min(), u.max(), v.min(), v.max())
    assert best is not None  # _candidate_angles gives at least one angle
    _, angle, u0, u1, v0, v1 = best
    cu, cv = (u0 + u1) / 2, (v0 + v1) / 2
    c, s = math.cos(angle), math.sin(angle)
    center = (cu * c - cv * s, cu * s + cv * c, (z0 + z1) / 2)
    size = triple(max(MIN_SIDE_M, float(v)) for v in (u1 - u0, v1 - v0, z1 - z0))
    return OrientedBox(triple(float(v) for v in center), size, _wrap_half_turn(angle))


def _hull(xy: np.ndarray) -> np.ndarray:
    """The floor projection's convex hull, counter-clockwise (all points where it is degenerate)."""
    if len(xy) < 3:
        return xy
    try:
        return xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):  # collinear points: a flat strip
        return xy


def _candidate_angles(hull: np.ndarray) -> list[float]:
    if len(hull) < 3:
        return [0.0]
    edges = np.roll(hull, -1, axis=0) - hull
    angles = np.mod(np.arctan2(edges[:, 1], edges[:, 0]), math.pi / 2)
    return sorted(set(np.round(angles, 6).tolist())) or [0.0]


def _wrap_half_turn(angle: float) -> float:
    """A box is the same turned by a half turn: keep yaw in [0, pi)."""
    return float(np.mod(angle, math.pi))
