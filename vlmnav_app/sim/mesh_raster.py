"""A mesh home's footprint for the agent's cylinder: obstacle and floor rasters from triangles.

Boxes, cylinders and spheres have exact 2D footprints (`footprint.py`); a triangle mesh gets a
raster instead, on `RASTER_CELL_M` cells:

- obstacles: every point of a triangle within the agent's height band (from `STEP_M` above the
  floor, so the floor itself, rugs and thresholds are stepped on, up to the agent's height) marks
  its cell: walls, furniture, low overhangs (a shelf at 1.2 m blocks, a ceiling at 2.5 m does
  not); points are sampled on each triangle under a cell apart, so no wall leaks;
- floor: the cells under upward-facing triangles at the floor level (|z| < `STEP_M`), with
  one-cell gaps of a scan closed. Stairs and upper storeys are not floor: stairs are obstacles.

Both become signed distance fields (scipy's exact Euclidean distance transform; positive
outside, negative inside, zero on the cells' boundary), sampled bilinearly, with the gradient
of that bilinear surface (what sliding follows), so `Footprints.clearance` - and with it the moves (`motion.py`) and the occupancy
grid (`occupancy.py`) - reads a mesh exactly as it reads boxes. Rasters are made once per
(triangles, band) in a process, and kept in the disk cache (`raster_for`).
"""

from __future__ import annotations

import hashlib
import math
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from scipy import ndimage

from vlmnav_app.scenes.cache_folder import read_entry, write_entry

CACHE_KIND = "mesh_rasters"  # on disk beside the scene maps (scenes/cache_folder.py)

RASTER_CELL_M = 0.025
STEP_M = 0.10  # surfaces lower than this above the floor are walked over (scans are not flat)
PAD_M = 2.5  # raster margin around the triangles: obstacle distances are exact out to here
UPWARD_NZ = 0.7
MAX_POINTS_PER_BATCH = 2_000_000
SAMPLE_SPACING = 0.6  # of a cell: points closer than a cell never skip a cell a surface crosses
Z_SPACING_M = 0.04  # the height band's edges are this exact


@dataclass(frozen=True)
class Field:
    """A signed distance field on a raster: value and gradient at any point (bilinear)."""

    origin: np.ndarray  # (2,) x, y of cell (0, 0)'s centre
    cell: float
    value: np.ndarray  # (H, W) float32, rows follow y
    outside: float  # the value beyond the raster

    def sample(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        points = np.asarray(points, float).reshape(-1, 2)
        fx = (points[:, 0] - self.origin[0]) / self.cell
        fy = (points[:, 1] - self.origin[1]) / self.cell
        h, w = self.value.shape
        inside = (fx >= 0) & (fy >= 0) & (fx <= w - 1) & (fy <= h - 1)
        c0 = np.clip(np.floor(fx).astype(np.int64), 0, max(w - 2, 0))
        r0 = np.clip(np.floor(fy).astype(np.int64), 0, max(h - 2, 0))
        tx, ty = np.clip(fx - c0, 0, 1), np.clip(fy - r0, 0, 1)
        c1, r1 = np.minimum(c0 + 1, w - 1), np.minimum(r0 + 1, h - 1)
        v00, v01 = self.value[r0, c0].astype(float), self.value[r0, c1].astype(float)
        v10, v11 = self.value[r1, c0].astype(float), self.value[r1, c1].astype(float)
        top, bottom = v00 * (1 - tx) + v01 * tx, v10 * (1 - tx) + v11 * tx
        value = top * (1 - ty) + bottom * ty
        # the bilinear surface's own slope: a step along the gradient always raises the value
        # read back (an interpolated np.gradient did not, and the agent stuck at corners)
        grad = np.stack([((v01 - v00) * (1 - ty) + (v11 - v10) * ty) / self.cell,
                         (bottom - top) / self.cell], axis=1)
        value = np.where(inside, value, self.outside)
        grad = np.where(inside[:, None], grad, 0.0)
        norm = np.linalg.norm(grad, axis=1, keepdims=True)
        return value, grad / np.maximum(norm, 1e-12)


@dataclass(frozen=True)
class MeshRaster:
    obstacle: Field | None  # distance to the nearest obstacle (None: no obstacle in the band)
    floor: Field | None  # depth inside the floor (None: no floor among these triangles)
    floor_bounds: tuple[float, float, float, float] | None

    def obstacle_distance(self, points) -> tuple[np.ndarray, np.ndarray]:
        if self.obstacle is None:
            n = len(np.asarray(points).reshape(-1, 2))
            return np.full(n, np.inf), np.zeros((n, 2))
        return self.obstacle.sample(points)

    def floor_depth(self, points) -> tuple[np.ndarray, np.ndarray]:
        n = len(np.asarray(points).reshape(-1, 2))
        if self.floor is None:
            return np.full(n, -np.inf), np.zeros((n, 2))
        return self.floor.sample(points)


_CACHE: dict[tuple, MeshRaster] = {}
_LOCK = threading.Lock()


def raster_for(parts: Sequence, z_min: float, z_max: float) -> MeshRaster:
    """The raster of these mesh parts' triangles for the band (z_min, z_max), made once."""
    key = (tuple(sorted(p.mesh.key for p in parts)), float(z_min), float(z_max))
    with _LOCK:
        found = _CACHE.get(key)
    if found is not None:
        return found
    name = _entry_name(key)
    raster = _read(name)
    if raster is None:
        triangles = np.concatenate([p.mesh.soup.positions for p in parts]).astype(np.float64)
        raster = build_raster(triangles, z_min, z_max)
        _write(name, raster)
    with _LOCK:
        if len(_CACHE) > 64:
            _CACHE.clear()
        _CACHE[key] = raster
    return raster


def _entry_name(key: tuple) -> str:
    """The disk-cache entry of a raster: its parts' keys (home digest + owner), band and code."""
    digest = hashlib.sha256(repr(key).encode())
    digest.update(Path(__file__).read_bytes())
    return digest.hexdigest()[:24]


def _write(name: str, raster: MeshRaster) -> None:
    arrays = {}
    for label, field in (("obstacle", raster.obstacle), ("floor", raster.floor)):
        if field is not None:
            arrays[f"{label}_value"] = field.value
            arrays[f"{label}_frame"] = np.array([*field.origin, field.cell, field.outside])
    if raster.floor_bounds is not None:
        arrays["floor_bounds"] = np.asarray(raster.floor_bounds, float)
    write_entry(CACHE_KIND, name, arrays)


def _read(name: str) -> MeshRaster | None:
    data = read_entry(CACHE_KIND, name)
    if data is None:
        return None
    fields = {}
    for label in ("obstacle", "floor"):
        frame = data.get(f"{label}_frame")
        fields[label] = None if frame is None else Field(frame[:2].astype(float), float(frame[2]),
                                                         data[f"{label}_value"], float(frame[3]))
    bounds = data.get("floor_bounds")
    return MeshRaster(fields["obstacle"], fields["floor"], None if bounds is None else tuple(float(v) for v in bounds))


def build_raster(triangles: np.ndarray, z_min: float, z_max: float, cell: float = RASTER_CELL_M) -> MeshRaster:
    lo = triangles[..., :2].reshape(-1, 2).min(axis=0) - PAD_M
    hi = triangles[..., :2].reshape(-1, 2).max(axis=0) + PAD_M
    shape = (int(math.ceil((hi[1] - lo[1]) / cell)) + 1, int(math.ceil((hi[0] - lo[0]) / cell)) + 1)
    origin = lo + cell / 2
    band_lo = max(z_min, STEP_M) if math.isfinite(z_min) else -np.inf
    obstacle = _mark(triangles, origin, cell, shape, band_lo, z_max)
    floor_tris = triangles[_upward(triangles) & (np.abs(triangles[..., 2]).max(axis=1) < STEP_M)]
    floor = _mark(floor_tris, origin, cell, shape, -np.inf, np.inf) if len(floor_tris) else np.zeros(shape, bool)
    if floor.any():
        floor = ndimage.binary_closing(floor, iterations=1) | floor
    return MeshRaster(
        obstacle=_field(obstacle, origin, cell, outside=np.inf) if obstacle.any() else None,
        floor=_field(floor, origin, cell, outside=-np.inf) if floor.any() else None,
        floor_bounds=_bounds(floor, origin, cell) if floor.any() else None,
    )


def _upward(triangles: np.ndarray) -> np.ndarray:
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    normal = np.cross(b - a, c - a)
    norm = np.linalg.norm(normal, axis=1)
    return (norm > 0) & (np.abs(normal[:, 2]) / np.maximum(norm, 1e-12) > UPWARD_NZ)


def _mark(triangles: np.ndarray, origin, cell: float, shape, z_lo: float, z_hi: float) -> np.ndarray:
    """Cells holding a point of some triangle between z_lo and z_hi."""
    marked = np.zeros(shape, bool)
    zmin, zmax = triangles[..., 2].min(axis=1), triangles[..., 2].max(axis=1)
    triangles = triangles[(zmax > z_lo) & (zmin < z_hi)]
    if not len(triangles):
        return marked
    for points in _surface_points(triangles, SAMPLE_SPACING * cell, Z_SPACING_M):
        points = points[(points[:, 2] > z_lo) & (points[:, 2] < z_hi)]
        col = np.rint((points[:, 0] - origin[0]) / cell).astype(np.int64)
        row = np.rint((points[:, 1] - origin[1]) / cell).astype(np.int64)
        ok = (row >= 0) & (row < shape[0]) & (col >= 0) & (col < shape[1])
        marked[row[ok], col[ok]] = True
    return marked


def _surface_points(triangles: np.ndarray, spacing: float, z_spacing: float):
    """Points on the triangles, a grid along both edges from the corner opposite the longest
    edge (a long thin triangle - a wall box's side - gets points in proportion to its area, not
    to its length squared): at most `spacing` apart seen from above (no cell a surface covers is
    missed) and `z_spacing` apart in height (the band's edges are that exact), in batches of at
    most MAX_POINTS_PER_BATCH."""
    opposite = np.stack([np.linalg.norm(triangles[:, (k + 1) % 3] - triangles[:, (k + 2) % 3], axis=1)
                         for k in range(3)], axis=1)
    first = np.argmax(opposite, axis=1)
    rows = np.arange(len(triangles))
    a = triangles[rows, first]
    u = triangles[rows, (first + 1) % 3] - a
    v = triangles[rows, (first + 2) % 3] - a
    n1 = _steps(u, spacing, z_spacing)
    n2 = _steps(v, spacing, z_spacing)
    counts = (n1 + 1) * (n2 + 1)
    start = 0
    while start < len(triangles):
        total = np.cumsum(counts[start:])
        stop = start + max(1, int(np.searchsorted(total, MAX_POINTS_PER_BATCH, side="right")))
        k = np.arange(start, stop)
        owner = np.repeat(k, counts[k])
        local = np.arange(len(owner)) - np.repeat(np.cumsum(counts[k]) - counts[k], counts[k])
        i, j = local // (n2[owner] + 1), local % (n2[owner] + 1)
        s_, t_ = i / n1[owner], j / n2[owner]
        keep = s_ + t_ <= 1.0 + 1e-9
        owner, s_, t_ = owner[keep], s_[keep], t_[keep]
        yield a[owner] + s_[:, None] * u[owner] + t_[:, None] * v[owner]
        start = stop


def _steps(edge: np.ndarray, spacing: float, z_spacing: float) -> np.ndarray:
    across = np.linalg.norm(edge[:, :2], axis=1) / spacing
    up = np.abs(edge[:, 2]) / z_spacing
    return np.maximum(1, np.ceil(np.maximum(across, up))).astype(np.int64)


def _field(mask: np.ndarray, origin, cell: float, outside: float) -> Field:
    """Signed distance to the mask's boundary: + outside the mask for obstacles (`outside` inf),
    + inside it for the floor (`outside` -inf), cells taken as squares."""
    out = ndimage.distance_transform_edt(~mask) * cell  # to the nearest marked cell centre
    inside = ndimage.distance_transform_edt(mask) * cell
    distance = np.where(mask, -(inside - cell / 2), out - cell / 2)  # + away from the mask
    value = distance if outside > 0 else -distance
    return Field(np.asarray(origin, float), cell, value.astype(np.float32), outside)


def _bounds(mask: np.ndarray, origin, cell: float) -> tuple[float, float, float, float]:
    rows, cols = np.nonzero(mask)
    return (float(origin[0] + (cols.min() - 0.5) * cell), float(origin[1] + (rows.min() - 0.5) * cell),
            float(origin[0] + (cols.max() + 0.5) * cell), float(origin[1] + (rows.max() + 0.5) * cell))
