"""A mesh home's footprint for the agent's cylinder: obstacle and floor rasters from triangles.

Boxes, cylinders and spheres have exact 2D footprints (`footprint.py`); a triangle mesh gets a
raster instead, on `RASTER_CELL_M` cells:

- obstacles: every point of a triangle within the agent's height band (from `STEP_M` above the
  floor, so the floor itself, rugs and thresholds are stepped on, up to the agent's height) marks
  its cell: walls, furniture, low overhangs (a shelf at 1.2 m blocks, a ceiling at 2.5 m does
  not); points are sampled on each triangle under a cell apart, so no wall leaks;
- floor: the cells under upward-facing triangles at the floor level (|z| < `STEP_M`), with
  one-cell gaps of a scan closed. Stairs and upper storeys are not floor: stairs are obstacles.

Both become signed distance fields sampled bilinearly, with the gradient of that bilinear
surface (what sliding follows), so `Footprints.clearance` - and with it the moves (`motion.py`)
and the occupancy grid (`occupancy.py`) - reads a mesh exactly as it reads boxes:

- obstacles: each free cell holds its centre's distance to the nearest sampled surface point
  itself (a k-d tree of the band's points seen from above, on a 1/64-cell grid), not to the
  nearest marked cell's edge, which was 0 to 1 cell short depending on where in its cell the
  surface ran (issue 24). Sampled points are under 0.6 cell apart along a surface, so a wall's
  distance is exact to well under a millimetre at 0.1 m; a plane's distance is linear and its
  bilinear reading exact. Marked cells hold -(depth in the marked cells - half a cell), so
  inside values stay negative (at most -half a cell) and the field continuous;
- floor: scipy's exact Euclidean distance transform of the floor cells, measured to the cells'
  boundary (positive inside, negative outside): the floor's edge is not a sampled line, and in
  a home it runs under the walls, so the obstacle distance binds before it does.

Rasters are made once per (triangles, band) in a process, and kept in the disk cache
(`raster_for`, keyed with `RASTER_VERSION` and this file's text).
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
from scipy.spatial import cKDTree

from vlmnav_app.scenes.cache_folder import read_entry, write_entry

CACHE_KIND = "mesh_rasters"  # on disk beside the scene maps (scenes/cache_folder.py)
RASTER_VERSION = 2  # 2: obstacle distance to the sampled surface points (issue 24), not to cell edges

RASTER_CELL_M = 0.025
STEP_M = 0.10  # surfaces lower than this above the floor are walked over (scans are not flat)
PAD_M = 2.5  # raster margin around the triangles: obstacle distances are exact out to here
UPWARD_NZ = 0.7
MAX_POINTS_PER_BATCH = 2_000_000
SAMPLE_SPACING = 0.6  # of a cell: points closer than a cell never skip a cell a surface crosses
Z_SPACING_M = 0.04  # the height band's edges are this exact
POINT_QUANTUM = 1 / 64  # of a cell: surface points seen from above are kept on this grid (deduplicated)


@dataclass(frozen=True)
class Field:
    """A signed distance field on a raster: value and gradient at any point.

    Without `nearest`, the cells' values read bilinearly (the floor). With it (the obstacles),
    each free cell also names its centre's nearest surface point (`points[nearest]`; -1 for a
    marked cell), and a point reads the bilinear blend, over its four surrounding cells, of each
    cell's distance function "to the nearest of the points named by this cell and its eight
    neighbours" (a marked cell: its value). Each of those functions is the distance to the
    surface wherever the point's own nearest surface point is among them - a wall, a corner's
    two walls, a wall's end - so the blend is that distance (its ridges included, which a
    bilinear reading of cell values cut by up to a quarter cell), continuous across cells,
    and the gradient returned is the blend's own: a step along it raises the value read back.
    """

    origin: np.ndarray  # (2,) x, y of cell (0, 0)'s centre
    cell: float
    value: np.ndarray  # (H, W) float32, rows follow y
    outside: float  # the value beyond the raster
    nearest: np.ndarray | None = None  # (H, W) int32: index into `points`, -1 in a marked cell
    points: np.ndarray | None = None  # (K, 2) float32: the surface points seen from above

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
        if self.nearest is None:
            corners = [self.value[r, c].astype(float) for r, c in ((r0, c0), (r0, c1), (r1, c0), (r1, c1))]
            slopes = [np.zeros((len(points), 2))] * 4
        else:
            corners, slopes = self._corner_distances(points, r0, c0, h, w)
        v00, v01, v10, v11 = corners
        top, bottom = v00 * (1 - tx) + v01 * tx, v10 * (1 - tx) + v11 * tx
        value = top * (1 - ty) + bottom * ty
        # the blend's own slope: a step along the gradient always raises the value read back
        # (an interpolated np.gradient did not, and the agent stuck at corners)
        grad = np.stack([((v01 - v00) * (1 - ty) + (v11 - v10) * ty) / self.cell,
                         (bottom - top) / self.cell], axis=1)
        weights = ((1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty)
        for weight, slope in zip(weights, slopes):
            grad += weight[:, None] * slope
        value = np.where(inside, value, self.outside)
        grad = np.where(inside[:, None], grad, 0.0)
        norm = np.linalg.norm(grad, axis=1, keepdims=True)
        return value, grad / np.maximum(norm, 1e-12)

    def _corner_distances(self, points, r0, c0, h, w):
        """For the four cells around each point (00, 01, 10, 11): the distance from the point to
        the nearest of the surface points named in that cell's 3x3 block, and its gradient; a
        marked cell gives its own value and no slope."""
        rows = np.clip(r0[:, None] + np.arange(-1, 3), 0, h - 1)  # the 4x4 block round the patch
        cols = np.clip(c0[:, None] + np.arange(-1, 3), 0, w - 1)
        index = self.nearest[rows[:, :, None], cols[:, None, :]]  # (N, 4, 4)
        offset = points[:, None, None, :] - self.points[np.maximum(index, 0)].astype(float)
        distance = np.where(index >= 0, np.hypot(offset[..., 0], offset[..., 1]), np.inf)
        n = len(points)
        flat_distance, flat_offset = distance.reshape(n, 16), offset.reshape(n, 16, 2)
        every = np.arange(n)
        corners, slopes = [], []
        for a, b in ((0, 0), (0, 1), (1, 0), (1, 1)):
            block = (np.arange(a, a + 3)[:, None] * 4 + np.arange(b, b + 3)[None]).ravel()
            pick = block[np.argmin(flat_distance[:, block], axis=1)]
            d = flat_distance[every, pick]
            slope = flat_offset[every, pick] / np.maximum(d, 1e-12)[:, None]
            marked = index[:, 1 + a, 1 + b] < 0
            own = self.value[rows[:, 1 + a], cols[:, 1 + b]].astype(float)
            corners.append(np.where(marked, own, d))
            slopes.append(np.where(marked[:, None], 0.0, slope))
        return corners, slopes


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
    digest = hashlib.sha256(repr((RASTER_VERSION, key)).encode())
    digest.update(Path(__file__).read_bytes())
    return digest.hexdigest()[:24]


def _write(name: str, raster: MeshRaster) -> None:
    arrays: dict[str, np.ndarray] = {}
    for label, field in (("obstacle", raster.obstacle), ("floor", raster.floor)):
        if field is not None:
            arrays[f"{label}_value"] = field.value
            arrays[f"{label}_frame"] = np.array([*field.origin, field.cell, field.outside])
            if field.nearest is not None and field.points is not None:  # set together (_obstacle_field)
                arrays[f"{label}_nearest"], arrays[f"{label}_points"] = field.nearest, field.points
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
                                                         data[f"{label}_value"], float(frame[3]),
                                                         data.get(f"{label}_nearest"), data.get(f"{label}_points"))
    bounds = data.get("floor_bounds")
    return MeshRaster(fields["obstacle"], fields["floor"], None if bounds is None else _bounds_tuple(bounds))


def _bounds_tuple(bounds: np.ndarray) -> tuple[float, float, float, float]:
    """The floor bounds read back: the four floats `_bounds` wrote."""
    x0, y0, x1, y1 = (float(v) for v in bounds)
    return x0, y0, x1, y1


def build_raster(triangles: np.ndarray, z_min: float, z_max: float, cell: float = RASTER_CELL_M) -> MeshRaster:
    lo = triangles[..., :2].reshape(-1, 2).min(axis=0) - PAD_M
    hi = triangles[..., :2].reshape(-1, 2).max(axis=0) + PAD_M
    shape = (int(math.ceil((hi[1] - lo[1]) / cell)) + 1, int(math.ceil((hi[0] - lo[0]) / cell)) + 1)
    origin = lo + cell / 2
    band_lo = max(z_min, STEP_M) if math.isfinite(z_min) else -np.inf
    obstacle, surface = _mark(triangles, origin, cell, shape, band_lo, z_max, keep_points=True)
    assert surface is not None  # keep_points=True: _mark always returns the points
    floor_tris = triangles[_upward(triangles) & (np.abs(triangles[..., 2]).max(axis=1) < STEP_M)]
    floor = _mark(floor_tris, origin, cell, shape, -np.inf, np.inf)[0] if len(floor_tris) else np.zeros(shape, bool)
    if floor.any():
        floor = ndimage.binary_closing(floor, iterations=1) | floor
    return MeshRaster(
        obstacle=_obstacle_field(obstacle, surface, origin, cell) if obstacle.any() else None,
        floor=_field(floor, origin, cell, outside=-np.inf) if floor.any() else None,
        floor_bounds=_bounds(floor, origin, cell) if floor.any() else None,
    )


def _upward(triangles: np.ndarray) -> np.ndarray:
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    normal = np.cross(b - a, c - a)
    norm = np.linalg.norm(normal, axis=1)
    return (norm > 0) & (np.abs(normal[:, 2]) / np.maximum(norm, 1e-12) > UPWARD_NZ)


def _mark(triangles: np.ndarray, origin, cell: float, shape, z_lo: float, z_hi: float,
          keep_points: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
    """Cells holding a point of some triangle between z_lo and z_hi; with `keep_points`, also
    those points seen from above (K, 2), on a grid of POINT_QUANTUM cell, each once."""
    marked = np.zeros(shape, bool)
    zmin, zmax = triangles[..., 2].min(axis=1), triangles[..., 2].max(axis=1)
    triangles = triangles[(zmax > z_lo) & (zmin < z_hi)]
    if not len(triangles):
        return marked, (np.zeros((0, 2)) if keep_points else None)
    quantum = POINT_QUANTUM * cell
    across = int(round(shape[1] / POINT_QUANTUM)) + 2  # grid columns of the kept points
    kept = []
    for points in _surface_points(triangles, SAMPLE_SPACING * cell, Z_SPACING_M):
        points = points[(points[:, 2] > z_lo) & (points[:, 2] < z_hi)]
        col = np.rint((points[:, 0] - origin[0]) / cell).astype(np.int64)
        row = np.rint((points[:, 1] - origin[1]) / cell).astype(np.int64)
        ok = (row >= 0) & (row < shape[0]) & (col >= 0) & (col < shape[1])
        marked[row[ok], col[ok]] = True
        if keep_points:
            # grid indices from half a cell before cell (0, 0)'s centre: all non-negative
            qx = np.rint((points[ok, 0] - origin[0] + cell / 2) / quantum).astype(np.int64)
            qy = np.rint((points[ok, 1] - origin[1] + cell / 2) / quantum).astype(np.int64)
            kept.append(np.unique(qy * across + qx))
    if not keep_points:
        return marked, None
    keys = np.unique(np.concatenate(kept)) if kept else np.zeros(0, np.int64)
    surface = np.stack([origin[0] - cell / 2 + (keys % across) * quantum,
                        origin[1] - cell / 2 + (keys // across) * quantum], axis=1)
    return marked, surface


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


def _obstacle_field(mask: np.ndarray, surface: np.ndarray, origin, cell: float) -> Field:
    """Signed distance to the obstacles: + outside, each free cell its centre's distance to the
    nearest surface point (`surface`, from `_mark`; at least half a cell, since that point lies in a
    marked cell); each marked cell -(its distance transform inside the mask - half a cell)."""
    value = -(ndimage.distance_transform_edt(mask) * cell - cell / 2)
    nearest = np.full(mask.shape, -1, np.int32)
    rows, cols = np.nonzero(~mask)
    if len(rows) and len(surface):
        centres = np.stack([origin[0] + cols * cell, origin[1] + rows * cell], axis=1)
        distance, index = cKDTree(surface).query(centres, workers=-1)
        value[rows, cols] = distance
        nearest[rows, cols] = index
    return Field(np.asarray(origin, float), cell, value.astype(np.float32), np.inf,
                 nearest, surface.astype(np.float32))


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
