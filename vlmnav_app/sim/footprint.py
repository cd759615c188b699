"""2D footprints of the scene's parts and the agent's clearance to them.

The agent is a vertical cylinder, and every part is a box, a vertical cylinder or a sphere
rotated only about z. So the 3D question "does the agent's cylinder overlap a part" is exact in
2D: a part overlaps the agent's height band iff its z range does, and then the agent collides
iff its centre is closer than its radius to the part's footprint (a rotated rectangle or a
circle; for a sphere, its cross-section at the band's nearest height).

Motion (`motion.py`) and occupancy (`occupancy.py`) both use `Footprints`, so the grid the
geodesics run on and the moves the agent makes agree.

Floors are not obstacles; instead the agent's centre must stay on some floor rectangle: a scene
whose walls leave a gap does not let the agent walk off into the void.

A mesh home's parts (shape "mesh") are triangles: their obstacles and floor come from a raster
(`mesh_raster.py`), merged here with the exact footprints, so every caller stays as it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from vlmnav_app.scenes.parts import Part

from .mesh_raster import MeshRaster, raster_for

# Rooms that should touch may be a rounding error apart in a scene file; the centre may be this
# far off every floor.
FLOOR_TOLERANCE = 0.02


@dataclass(frozen=True)
class Footprints:
    """Rotated rectangles and circles, plus the floor rectangles the centre must stay on.

    Rectangles: centre (N, 2), half extents (N, 2), unit x axis (N, 2). Circles: centre (M, 2),
    radius (M,). `rect_owner` / `circle_owner` name each footprint's part owner.
    """

    rect_center: np.ndarray
    rect_half: np.ndarray
    rect_axis: np.ndarray
    rect_owner: tuple[str, ...]
    circle_center: np.ndarray
    circle_radius: np.ndarray
    circle_owner: tuple[str, ...]
    floor_center: np.ndarray
    floor_half: np.ndarray
    floor_axis: np.ndarray
    raster: MeshRaster | None = None  # a mesh home's triangles (mesh_raster.py)

    # ----------------------------------------------------------------- building
    @classmethod
    def from_parts(
        cls, parts: Sequence[Part], z_min: float = -math.inf, z_max: float = math.inf
    ) -> "Footprints":
        """Footprints of the non-floor parts whose z range overlaps (z_min, z_max), and the floors."""
        rects, circles, floors, meshes = [], [], [], []
        for part in parts:
            if part.shape == "mesh":
                meshes.append(part)
                continue
            if part.category == "floor":
                if part.shape == "box":
                    floors.append(part)
                continue
            section = _footprint_radius_or_none(part, z_min, z_max)
            if part.shape == "box":
                if _overlaps(part, z_min, z_max):
                    rects.append(part)
            elif section is not None:
                circles.append((part, section))
        return cls(
            rect_center=np.array([p.position[:2] for p in rects], float).reshape(-1, 2),
            rect_half=np.array([(p.size[0] / 2, p.size[1] / 2) for p in rects], float).reshape(-1, 2),
            rect_axis=np.array([(math.cos(p.yaw), math.sin(p.yaw)) for p in rects], float).reshape(-1, 2),
            rect_owner=tuple(p.owner for p in rects),
            circle_center=np.array([p.position[:2] for p, _ in circles], float).reshape(-1, 2),
            circle_radius=np.array([r for _, r in circles], float),
            circle_owner=tuple(p.owner for p, _ in circles),
            floor_center=np.array([p.position[:2] for p in floors], float).reshape(-1, 2),
            floor_half=np.array([(p.size[0] / 2, p.size[1] / 2) for p in floors], float).reshape(-1, 2),
            floor_axis=np.array([(math.cos(p.yaw), math.sin(p.yaw)) for p in floors], float).reshape(-1, 2),
            raster=raster_for(meshes, z_min, z_max) if meshes else None,
        )

    def bounds(self) -> tuple[float, float, float, float]:
        """xmin, ymin, xmax, ymax of the floors (what the agent can ever reach)."""
        c, h, a = self.floor_center, self.floor_half, self.floor_axis
        extent = np.abs(a) * h[:, :1] + np.abs(a[:, ::-1]) * h[:, 1:]
        lo, hi = (c - extent), (c + extent)
        if self.raster is not None and self.raster.floor_bounds is not None:
            x0, y0, x1, y1 = self.raster.floor_bounds
            lo, hi = np.vstack([lo, [[x0, y0]]]), np.vstack([hi, [[x1, y1]]])
        lo, hi = lo.min(axis=0), hi.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    def select(self, lo: np.ndarray, hi: np.ndarray, margin: float) -> "Footprints":
        """Only the footprints whose bounding circle comes within `margin` of the box [lo, hi]."""
        lo, hi = np.asarray(lo) - margin, np.asarray(hi) + margin
        r_rect = np.linalg.norm(self.rect_half, axis=1)
        keep_r = _circle_meets_box(self.rect_center, r_rect, lo, hi)
        keep_c = _circle_meets_box(self.circle_center, self.circle_radius, lo, hi)
        return Footprints(
            rect_center=self.rect_center[keep_r],
            rect_half=self.rect_half[keep_r],
            rect_axis=self.rect_axis[keep_r],
            rect_owner=tuple(o for o, k in zip(self.rect_owner, keep_r) if k),
            circle_center=self.circle_center[keep_c],
            circle_radius=self.circle_radius[keep_c],
            circle_owner=tuple(o for o, k in zip(self.circle_owner, keep_c) if k),
            floor_center=self.floor_center,
            floor_half=self.floor_half,
            floor_axis=self.floor_axis,
            raster=self.raster,
        )

    # ----------------------------------------------------------------- queries
    def obstacle_distance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance from each point (K, 2) to the nearest footprint (negative inside),
        and the unit gradient there (pointing away from that footprint). inf when none."""
        points = np.asarray(points, float).reshape(-1, 2)
        best = np.full(len(points), np.inf)
        grad = np.zeros((len(points), 2))
        if len(self.rect_center):
            best, grad = _nearest_rect(points, self.rect_center, self.rect_half, self.rect_axis)
        if len(self.circle_center):
            offset = points[:, None, :] - self.circle_center[None]
            norm = np.linalg.norm(offset, axis=2)
            d = norm - self.circle_radius[None]
            g = offset / np.maximum(norm, 1e-12)[..., None]
            i = np.argmin(d, axis=1)
            rows = np.arange(len(points))
            closer = d[rows, i] < best
            best = np.where(closer, d[rows, i], best)
            grad = np.where(closer[:, None], g[rows, i], grad)
        if self.raster is not None:
            d, g = self.raster.obstacle_distance(points)
            closer = d < best
            best = np.where(closer, d, best)
            grad = np.where(closer[:, None], g, grad)
        return best, grad

    def floor_depth(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """How far inside the floors each point is (negative off every floor), and the unit
        gradient of that depth (pointing into the floor). -inf when the scene has no floor."""
        points = np.asarray(points, float).reshape(-1, 2)
        depth, grad = np.full(len(points), -np.inf), np.zeros((len(points), 2))
        if len(self.floor_center):
            d, g = _nearest_rect(points, self.floor_center, self.floor_half, self.floor_axis)  # the floor it is deepest in
            depth, grad = -d, -g
        if self.raster is not None:
            d, g = self.raster.floor_depth(points)
            deeper = d > depth
            depth, grad = np.where(deeper, d, depth), np.where(deeper[:, None], g, grad)
        return depth, grad

    def clearance(self, points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Margin of an agent of `radius` centred at each point: >= 0 is free. With the unit
        normal of the binding constraint (the direction that increases the margin)."""
        obstacle, obstacle_grad = self.obstacle_distance(points)
        floor, floor_grad = self.floor_depth(points)
        floor = floor + FLOOR_TOLERANCE
        margin = obstacle - radius
        use_floor = floor < margin
        return (
            np.where(use_floor, floor, margin),
            np.where(use_floor[:, None], floor_grad, obstacle_grad),
        )

    def clearance_grid(self, xs: np.ndarray, ys: np.ndarray, radius: float) -> np.ndarray:
        """`clearance` at every (x, y) of the grid xs (W,) x ys (H,), as an (H, W) array.
        Computed footprint by footprint over the cells near each one, so it stays fast."""
        xs, ys = np.asarray(xs, float), np.asarray(ys, float)
        obstacle = np.full((len(ys), len(xs)), np.inf)
        reach = radius + 2 * max(_spacing(xs), _spacing(ys))
        for center, half, axis in zip(self.rect_center, self.rect_half, self.rect_axis):
            extent = np.abs(axis) * half[0] + np.abs(axis[::-1]) * half[1] + reach
            self._paint(obstacle, xs, ys, center, extent, lambda p: _rect_sdf(p, center[None], half[None], axis[None])[0][:, 0])
        for center, r in zip(self.circle_center, self.circle_radius):
            extent = np.array([r + reach, r + reach])
            self._paint(obstacle, xs, ys, center, extent, lambda p: np.linalg.norm(p - center, axis=1) - r)
        grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
        if self.raster is not None:
            meshed, _ = self.raster.obstacle_distance(grid)
            np.minimum(obstacle, meshed.reshape(obstacle.shape), out=obstacle)
        floor, _ = self.floor_depth(grid)
        return np.minimum(obstacle - radius, floor.reshape(obstacle.shape) + FLOOR_TOLERANCE)

    @staticmethod
    def _paint(target, xs, ys, center, extent, sdf) -> None:
        i0, i1 = np.searchsorted(xs, center[0] - extent[0]), np.searchsorted(xs, center[0] + extent[0])
        j0, j1 = np.searchsorted(ys, center[1] - extent[1]), np.searchsorted(ys, center[1] + extent[1])
        if i1 <= i0 or j1 <= j0:
            return
        gx, gy = np.meshgrid(xs[i0:i1], ys[j0:j1])
        d = sdf(np.stack([gx.ravel(), gy.ravel()], axis=1)).reshape(gx.shape)
        np.minimum(target[j0:j1, i0:i1], d, out=target[j0:j1, i0:i1])


def _spacing(values: np.ndarray) -> float:
    return float(values[1] - values[0]) if len(values) > 1 else 0.0


def _overlaps(part: Part, z_min: float, z_max: float) -> bool:
    bottom, top = part.position[2] - part.size[2] / 2, part.position[2] + part.size[2] / 2
    if part.shape == "sphere":
        bottom, top = part.position[2] - part.size[0] / 2, part.position[2] + part.size[0] / 2
    return top > z_min and bottom < z_max


def _footprint_radius_or_none(part: Part, z_min: float, z_max: float) -> float | None:
    """Radius of a cylinder's or sphere's footprint within the band, None if outside it."""
    if not _overlaps(part, z_min, z_max):
        return None
    radius = part.size[0] / 2
    if part.shape == "sphere":
        z = min(max(part.position[2], z_min), z_max)  # the band's height nearest the centre
        return math.sqrt(max(radius**2 - (z - part.position[2]) ** 2, 0.0))
    return radius


def _circle_meets_box(center: np.ndarray, radius: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    nearest = np.clip(center, lo, hi)
    return np.linalg.norm(center - nearest, axis=1) <= radius


def _rect_sdf(points: np.ndarray, center: np.ndarray, half: np.ndarray, axis: np.ndarray):
    """Signed distance (K, N) from points (K, 2) to rotated rectangles, and its gradient (K, N, 2)."""
    distance, local, q, outside, outside_norm = _rect_distance(points, center, half, axis)
    return distance, _rect_gradient(local, q, outside, outside_norm, axis[None, :, 0], axis[None, :, 1])


def _nearest_rect(points: np.ndarray, center: np.ndarray, half: np.ndarray, axis: np.ndarray):
    """`_rect_sdf`'s distance (K,) to each point's nearest rectangle and the gradient (K, 2)
    there: the same numbers, the gradient worked out for that rectangle only (it was two
    thirds of a collision-checked move's CPU, for all K x N pairs)."""
    distance, local, q, outside, outside_norm = _rect_distance(points, center, half, axis)
    i = np.argmin(distance, axis=1)
    rows = np.arange(len(points))
    grad = _rect_gradient(local[rows, i], q[rows, i], outside[rows, i], outside_norm[rows, i], axis[i, 0], axis[i, 1])
    return distance[rows, i], grad


def _rect_distance(points: np.ndarray, center: np.ndarray, half: np.ndarray, axis: np.ndarray):
    """Signed distance (K, N) from points (K, 2) to rotated rectangles, with the pieces of its
    gradient: the points in each rectangle's frame and their excess over its half sizes."""
    offset = points[:, None, :] - center[None]  # (K, N, 2)
    ux, uy = axis[None, :, 0], axis[None, :, 1]
    local = np.stack([offset[..., 0] * ux + offset[..., 1] * uy, -offset[..., 0] * uy + offset[..., 1] * ux], -1)
    q = np.abs(local) - half[None]
    outside = np.maximum(q, 0.0)
    outside_norm = np.linalg.norm(outside, axis=-1)
    inside = np.minimum(np.max(q, axis=-1), 0.0)
    return outside_norm + inside, local, q, outside, outside_norm


def _rect_gradient(local, q, outside, outside_norm, ux, uy):
    """The distance's unit gradient in the world frame, element by element (any leading shape;
    ux, uy: the rectangles' axes broadcast to it)."""
    sign = np.where(local >= 0, 1.0, -1.0)
    grad_out = outside / np.maximum(outside_norm, 1e-12)[..., None]
    along_x = (q[..., 0] >= q[..., 1])[..., None]
    grad_in = np.where(along_x, np.array([1.0, 0.0]), np.array([0.0, 1.0]))
    local_grad = np.where((outside_norm > 0)[..., None], grad_out, grad_in) * sign
    world_grad = np.stack(
        [local_grad[..., 0] * ux - local_grad[..., 1] * uy, local_grad[..., 0] * uy + local_grad[..., 1] * ux], -1
    )
    return world_grad
